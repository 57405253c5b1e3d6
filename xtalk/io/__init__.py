"""Files in and out: measured FRFs, the paper's tables, the chunk store of resumable runs.

Readers and writers only; they compute nothing from a model (imports: :mod:`xtalk.machine`, :mod:`xtalk.errors`).
"""
