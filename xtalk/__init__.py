"""xtalk: cross-talk analysis of two-axis electro-dynamic shake tables on hydrostatic oil bearings.

Entry points (imported on first use, so ``import xtalk`` stays fast):

==============================  ============================================================
``xtalk.load_case(name)``       a :class:`~xtalk.case.Case` by name (``"afl"``) or path
                                (:func:`xtalk.case.load`); ``case.with_values({"bearing.h0":
                                "52um"})`` changes values, with units as in case files
``xtalk.statespace(model)``     ``control.StateSpace`` named after the case, named signals,
                                units in ``.units`` (:func:`xtalk.convert.statespace`)
``xtalk.frd(model, freq_hz)``   ``control.FrequencyResponseData``, axis order [output, input,
                                frequency] (:func:`xtalk.frequency.frd`)
``xtalk.mode_table(model)``     the modes as a pandas DataFrame (:func:`xtalk.modes.table`;
                                the list of :class:`~xtalk.modes.Mode`: :func:`xtalk.modes.modes`)
``xtalk.check(model, f, lev)``  nonlinear check (:func:`xtalk.timedomain.check`); ``.table()``
                                gives a DataFrame
``xtalk.run_diagnosis(...)``    name the effects behind a measured disagreement
                                (:func:`xtalk.diagnose.diagnose`)
``xtalk.run_sweep(case, axes)`` parameter map (:func:`xtalk.sweep.run_sweep`); ``.table()``
                                gives a DataFrame
==============================  ============================================================

``model`` is a :class:`~xtalk.case.Case`, an assembled :class:`~xtalk.model.Plant`, a
:class:`~xtalk.model.Linear` or a ``control.StateSpace`` wherever a linear model is enough
(:mod:`xtalk.convert`); anything else is a ``TypeError`` naming the accepted types.

Why ``mode_table``, ``run_diagnosis`` and ``run_sweep`` rather than ``modes``, ``diagnose`` and
``sweep``: those are module names. Python sets ``xtalk.sweep`` to the submodule as soon as
anything imports ``xtalk.sweep``, so a function of that name would silently turn into a module
depending on import order. The entry points therefore never share a submodule's name, and every
submodule stays reachable as ``xtalk.<module>`` (imported on first access) or ``from xtalk import
<module>``.

Modules, in the one direction imports flow (``tests/test_imports.py``):

- ``errors``: the one exception type for bad input, ``InputError``.
- ``effects``: the library of candidate physical effects a case can switch on.
- ``case``: load, inherit and validate case files; the case search path; ``Case.with_values``.
- ``bearing``: Eq. (2) film load, stiffness, squeeze damping.
- ``topology``: the machine description of a case (bodies, films, springs, drivers, sensors).
- ``model``: assembly, nonlinear right-hand side, linearisation.
- ``batchmodel``: the linear models of many parameter points at once (batched assembly).
- ``convert``: standard types in and out (Case / Plant / Linear / ``control.StateSpace``).
- ``validate``: a case whose values make the model non-finite, with the keys responsible.
- ``budget``: memory and time estimates that refuse what would not fit (``--force-large``).
- ``frequency``: FRF, ``control.FrequencyResponseData``, peaks, cross-talk.
- ``modes``: eigenmodes, damping, energy shares, mode table.
- ``paper``: the paper's published tables.
- ``measurement``: measured FRFs (CSV, UFF 58), synthetic measurements, ``Measurement.to_frd``.
- ``calibrate``: fit the free parameters to the paper's model rows.
- ``summary``: the ``--json`` contracts of the analyses.
- ``timedomain``: the nonlinear check (periodic steady states, Floquet stability).
- ``integrator``: fixed-step exponential integrator of the nonlinear model (many records at once).
- ``virtualtest``: a virtual random-vibration test: H1 and coherence by Welch averaging.
- ``discrepancy``: the measurement as a diagnosis target, its noise, the one gap measure.
- ``candidates``: what may explain a gap: library effects and the case's assumed values.
- ``fitting``: fit candidates, rank them by BIC, hold-out folds.
- ``verdict``: stand-ins, plausibility and the verdict of a diagnosis.
- ``diagnosis_output``: the diagnosis JSON, the updated case file and the overlay data.
- ``diagnose``: compare with a measurement, name, fit and validate what explains it.
- ``export``: the linear model for MATLAB / Rattlesnake, the FRF as CSV.
- ``sweep``: batched parameter maps, design optimum, tolerance Monte Carlo.
- ``plots``: figures (optional ``ax``, return the figure, never change the backend).
- ``report``: HTML and PDF reports.
- ``cli``: the ``xtalk`` command (the only module that prints).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Entry point -> (module, attribute).
_ENTRY_POINTS: dict[str, tuple[str, str]] = {
    "load_case": ("case", "load"),
    "statespace": ("convert", "statespace"),
    "frd": ("frequency", "frd"),
    "mode_table": ("modes", "table"),
    "check": ("timedomain", "check"),
    "run_diagnosis": ("diagnose", "diagnose"),
    "run_sweep": ("sweep", "run_sweep"),
}

_MODULES = (
    "batchmodel",
    "bearing",
    "budget",
    "calibrate",
    "candidates",
    "case",
    "cli",
    "convert",
    "diagnose",
    "diagnosis_output",
    "discrepancy",
    "effects",
    "errors",
    "export",
    "fitting",
    "frequency",
    "integrator",
    "measurement",
    "model",
    "modes",
    "paper",
    "plots",
    "report",
    "summary",
    "sweep",
    "timedomain",
    "topology",
    "validate",
    "verdict",
    "virtualtest",
)

__all__ = ["__version__", *_ENTRY_POINTS]


def __getattr__(name: str) -> object:
    if name in _ENTRY_POINTS:
        module, attr = _ENTRY_POINTS[name]
        value = getattr(importlib.import_module(f".{module}", __name__), attr)
        globals()[name] = value  # later look-ups skip this function
        return value
    if name in _MODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'xtalk' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_ENTRY_POINTS, *_MODULES})
