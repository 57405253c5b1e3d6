"""What is computed from a model: FRFs, modes, the nonlinear check, virtual tests, sweeps, diagnosis.

Data in, frozen dataclasses out; no plotting and no printing (imports: :mod:`xtalk.io`, :mod:`xtalk.machine`).
"""
