"""Size checks before allocating: estimate memory and time of a run and refuse what would not fit.

A frequency grid (``analysis.points``, ``--points``), a sweep grid (``--param``), a Monte Carlo
(``--samples``) or a nonlinear check (``check --points``/``--freqs`` x ``--levels``) is estimated
from the per-item costs below before anything is allocated. A run whose memory estimate exceeds
:data:`MEMORY_SHARE` of the memory available now (``MemAvailable`` of ``/proc/meminfo``, else
``os.sysconf``), or whose time estimate exceeds :data:`TIME_LIMIT_S`, raises
:class:`~xtalk.errors.InputError` with the estimate and the option :data:`FORCE_OPTION`, which
runs it anyway. The costs were measured on the project's 2-core test machine; they are
deliberately pessimistic (a refused run that would have fitted costs the user one option, a run
that swaps or fails after an hour costs more).
"""

from __future__ import annotations

import os

from ..errors import InputError
from ..machine.case import Case

__all__ = [
    "FORCE_OPTION",
    "MEMORY_SHARE",
    "TIME_LIMIT_S",
    "available_memory",
    "check_frequencies",
    "check_grid",
    "check_points",
    "check_study",
    "require",
]

#: The option that runs a refused size anyway (the same for every command).
FORCE_OPTION = "--force-large"

#: Share of the available memory one run may plan to use [1].
MEMORY_SHARE = 0.5

#: Longest estimated run accepted without :data:`FORCE_OPTION` [s].
TIME_LIMIT_S = 3600.0

#: Memory per frequency of a single-case analysis [B]: measured 0.84 KiB peak RSS per frequency for
#: ``xtalk bode`` (232 MB at 2e5, 561 MB at 6e5 frequencies); x5 for commands holding several FRFs
#: (crosstalk: both drives; report: every figure's curves).
FRF_BYTES_PER_FREQUENCY = 4096

#: Time per frequency of one FRF evaluation with its peaks [s]: measured 2.5 us (bode: 1.0 s at 2e5,
#: 2.0 s at 6e5 frequencies), x2.
FRF_SECONDS_PER_FREQUENCY = 5e-6

#: Time per sweep point or Monte Carlo sample [s] = fixed + per frequency: model building ~0.2 ms
#: per point and ~0.3 ms per 1000 frequencies (README's sweep cost table), x2.
STUDY_SECONDS_FIXED = 4e-4
STUDY_SECONDS_PER_FREQUENCY = 6e-7

#: Memory per sweep point or Monte Carlo sample and per column (metrics and keys) [B]: the float64
#: result column, the grid/draw column and the CSV table's copy.
STUDY_BYTES_PER_VALUE = 3 * 8

#: Time per (frequency, level) point of ``xtalk check`` [s]: measured ~60 ms (basic case, 4 x 2 points
#: in 0.5 s after imports); the collocation takes 6-26 ms, a time-domain fallback seconds.
CHECK_SECONDS_PER_POINT = 0.1

#: Memory per point of ``xtalk check`` [B]: a point keeps its periodic orbit (64 samples per period x
#: up to 18 states x 8 B, ~10 KiB) and harmonic tables; x6.
CHECK_BYTES_PER_POINT = 64 * 1024

#: FRF evaluations of a diagnosis against a peak table on the case's grid [1]: 519-1263 measured for
#: the full library (README, diagnosis benchmark), rounded up.
DIAGNOSIS_EVALUATIONS = 1300


def available_memory() -> int | None:
    """Memory available to a new allocation now [B], or None if the system does not say."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _size(n_bytes: float) -> str:
    for unit, factor in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if n_bytes >= factor:
            return f"{n_bytes / factor:.3g} {unit}"
    return f"{n_bytes / 2**10:.3g} KiB"


def _duration(seconds: float) -> str:
    if seconds >= 86400:
        return f"{seconds / 86400:.3g} days"
    if seconds >= 3600:
        return f"{seconds / 3600:.3g} h"
    return f"{seconds / 60:.3g} min" if seconds >= 60 else f"{seconds:.3g} s"


def require(what: str, n_bytes: float, seconds: float, force: bool = False) -> None:
    """Refuse a run whose estimated memory or time is too large, unless forced.

    Parameters
    ----------
    what : str
        The option and value that set the size, e.g. ``"--samples 100000000"``.
    n_bytes : float
        Estimated memory [B].
    seconds : float
        Estimated run time [s].
    force : bool
        Go ahead anyway (:data:`FORCE_OPTION`).

    """
    if force:
        return
    avail = available_memory()
    if avail is not None and n_bytes > MEMORY_SHARE * avail:
        raise InputError(
            f"{what}: needs about {_size(n_bytes)} of memory, more than {MEMORY_SHARE:.0%} of the {_size(avail)} "
            f"available; expected a smaller size, or add {FORCE_OPTION} to run it anyway."
        )
    if seconds > TIME_LIMIT_S:
        raise InputError(
            f"{what}: would take about {_duration(seconds)} (estimate); expected a run under "
            f"{_duration(TIME_LIMIT_S)}: use a smaller size, or add {FORCE_OPTION} to run it anyway."
        )


def _points_origin(case: Case) -> str:
    v = case.values["analysis.points"]
    return f"--set analysis.points={v.si:g}" if v.file == "--set" else f"{v.file}: analysis.points = {v.si:g}"


def check_grid(case: Case, force: bool = False, evaluations: int = 1) -> None:
    """Refuse an analysis band (``analysis.points``) too large for memory or time.

    Parameters
    ----------
    case : Case
        The case; its ``analysis.points`` sets the grid.
    force : bool
        Go ahead anyway.
    evaluations : int
        FRF evaluations the command makes on the grid (a diagnosis makes hundreds) [1].

    """
    n = float(case["analysis.points"])
    what = _points_origin(case) + (f" ({evaluations} model evaluations of a diagnosis)" if evaluations > 1 else "")
    require(what, n * FRF_BYTES_PER_FREQUENCY, evaluations * n * FRF_SECONDS_PER_FREQUENCY, force)


def check_frequencies(option: str, n: float, force: bool = False, evaluations: int = 1) -> None:
    """Refuse a frequency count (``--points``, a measurement's grid) too large for memory or time.

    Parameters
    ----------
    option : str
        What the count comes from, named in the message (e.g. ``--points 30000000``).
    n : float
        Number of frequencies [1].
    force : bool
        Go ahead anyway (``--force-large``).
    evaluations : int
        How many model evaluations use this grid (a diagnosis makes many) [1].

    """
    what = f"{option} {n:g} frequencies" + (f" x {evaluations} model evaluations" if evaluations > 1 else "")
    require(what, n * FRF_BYTES_PER_FREQUENCY, evaluations * n * FRF_SECONDS_PER_FREQUENCY, force)


def check_study(what: str, n: float, columns: int, frequencies: float, force: bool = False) -> None:
    """Refuse a sweep grid or Monte Carlo of ``n`` points too large for memory or time.

    Parameters
    ----------
    what : str
        The options that set the size.
    n : float
        Points or samples [1].
    columns : int
        Values kept per point (metrics and keys) [1].
    frequencies : float
        Frequencies of each point's FRF (``analysis.points``) [1].
    force : bool
        Go ahead anyway.

    """
    seconds = n * (STUDY_SECONDS_FIXED + STUDY_SECONDS_PER_FREQUENCY * frequencies)
    require(what, n * columns * STUDY_BYTES_PER_VALUE, seconds, force)


def check_points(what: str, n: float, force: bool = False) -> None:
    """Refuse a nonlinear check of ``n`` (frequency, level) points that would take too long.

    Parameters
    ----------
    what : str
        What the points come from, named in the message.
    n : float
        Number of (frequency, level) points [1].
    force : bool
        Go ahead anyway (``--force-large``).

    """
    require(what, n * CHECK_BYTES_PER_POINT, n * CHECK_SECONDS_PER_POINT, force)
