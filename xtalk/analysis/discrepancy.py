"""The measurement as a diagnosis target, its noise, and how far a model is from it.

A :class:`Target` is a measured FRF or a table of peaks, with the noise of every point. The noise
comes, in this order of preference, from:

1. ``noise`` given by the user (``--noise``): relative RMS error of the complex FRF, as
   :func:`xtalk.analysis.synthetic.synthesize` adds it, so log-magnitude and phase each carry
   ``noise / sqrt(2)``;
2. coherence and the number of averages n (``--averages`` or the file's ``averages``): the
   random error of the H1 estimate, ``var(H) = (1 - gamma^2) / (2 n gamma^2) |H|^2`` (Bendat &
   Piersol, *Random Data*, 4th ed., Table 9.6), i.e. a relative standard deviation
   ``sqrt((1 - gamma^2) / (2 n gamma^2))`` in log-magnitude and in phase [rad];
3. the data themselves: second differences of the log FRF along frequency, robust median; only
   with at least :data:`MIN_NOISE_POINTS` points per channel, because on a coarse grid the
   curvature of the response swamps the noise (4 points gave "331 % noise"). Coherence without a
   number of averages then weights the points by sqrt(gamma^2) (a heuristic).

Below :data:`MIN_NOISE_POINTS` without 1 or 2 the target is refused with a message that says so.
A peak table's noise is an assumption (its stated resolution) and is labelled as one.

**One gap measure** ranks and reports: the noise-weighted RMS of the complex log ratio
``ln(H_model / H_measured)`` (log magnitude and, where measured, phase; 1 rad counts as 8.69 dB),
in dB. chi^2 is the same sum unnormalised, so a step that lowers chi^2 lowers the gap shown. A peak
table has two: the amplitude gap [dB] and the frequency gap [Hz]; its chi^2 weighs both by the
table's resolution, so either one alone may grow while chi^2 falls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..machine.case import Case
from ..machine.model import Linear, assemble, linearize
from .frequency import frf

__all__ = [
    "DB",
    "MIN_NOISE_POINTS",
    "NOISE_FLOOR",
    "PEAK_AMP_SIGMA",
    "PEAK_FREQ_SIGMA_HZ",
    "ChannelGap",
    "Target",
    "check_band",
    "compare",
    "estimate_noise",
    "format_band",
    "gap_db",
    "gap_hz",
    "load_target",
    "model_response",
    "n_residuals",
    "pick_rows",
    "refuse_frf_options",
    "residual",
    "target_from_frf",
    "target_from_peaks",
    "within_noise",
]

#: dB per natural-log unit [dB].
DB = 20.0 / math.log(10.0)
#: Smallest noise level assumed in log-FRF units (0.017 dB, 0.1 % in magnitude): model-form precision [1].
NOISE_FLOOR = 2e-3
#: Fewest points per channel from which the noise is estimated from the data [1]. The estimate needs
#: the response to be smooth between neighbours: a resonance of 2 % damping at 50 Hz is 2 Hz wide,
#: so over the paper's 5-200 Hz band points ~4 Hz apart (50 points) are the coarsest that work.
MIN_NOISE_POINTS = 50
#: Peak-table resolution: frequency [Hz] and relative amplitude [1] (the paper quotes 2-3 digits).
PEAK_FREQ_SIGMA_HZ = 1.0
PEAK_AMP_SIGMA = 0.05
#: A phase residual this many noise levels wide, with magnitudes matching, counts as phase drift [1].
PHASE_DRIFT_NOISES = 30.0
#: A channel gap above this is never of kind "none", whatever the noise estimate says [dB].
VISIBLE_GAP_DB = 1.0


@dataclass(frozen=True)
class Target:
    """What the model is compared with: an FRF or a table of peaks.

    Attributes
    ----------
    kind : str
        ``frf`` or ``peaks``.
    channels : tuple of (str, str)
        (output, input) of each channel.
    omega : numpy.ndarray
        FRF frequencies [rad/s] (empty for peaks).
    response : numpy.ndarray
        Measured complex FRF (n_omega, n_channels) [output unit / V] (empty for peaks).
    has_phase : bool
        Whether the FRF phase is measured.
    weight : numpy.ndarray
        1 / noise of each FRF point (n_omega, n_channels); 0 leaves a point out [1].
    peak_freq_hz, peak_accel : numpy.ndarray
        Measured peak frequency [Hz] and amplitude [m/s^2] per channel (peaks only).
    drive : float
        Drive level of the peak table [V].
    source : str
        Where the data came from.
    noise : float
        Typical noise in natural-log units (median over the points) [1].
    noise_source : str
        How the noise was obtained (given, coherence, estimated, assumed).
    noise_assumed : bool
        True when the noise is an assumption, not a property of the data (peak tables).
    """

    kind: str
    channels: tuple[tuple[str, str], ...]
    omega: np.ndarray
    response: np.ndarray
    has_phase: bool
    weight: np.ndarray
    peak_freq_hz: np.ndarray
    peak_accel: np.ndarray
    drive: float
    source: str
    noise: float
    noise_source: str = "estimated from the data"
    noise_assumed: bool = False

    def masked(self, keep: np.ndarray) -> Target:
        """The same target with the points where ``keep`` is False left out (weight 0).

        Parameters
        ----------
        keep : numpy.ndarray
            Boolean (n_omega, n_channels): True for the points kept.

        Returns
        -------
        Target
            A copy with zero weight where ``keep`` is False.
        """
        return replace(self, weight=np.where(keep, self.weight, 0.0))


def estimate_noise(response: np.ndarray) -> float:
    """Noise of a measured FRF in log units, from second differences along frequency [1].

    For white noise of standard deviation s on a smooth curve, the second difference has standard
    deviation s*sqrt(6); a median estimate ignores the few points where the curve itself bends.
    Needs at least :data:`MIN_NOISE_POINTS` points (see the module docstring).

    Parameters
    ----------
    response : numpy.ndarray
        Measured complex FRF (n_omega, n_channels) [output unit / V].

    Returns
    -------
    float
        Standard deviation of the log FRF, at least :data:`NOISE_FLOOR` [1].
    """
    if response.shape[0] < MIN_NOISE_POINTS:
        raise InputError(
            f"{response.shape[0]} frequency points are too few to estimate the noise from the data (at least "
            f"{MIN_NOISE_POINTS} are needed); expected --noise (relative RMS error, e.g. 0.01) or coherence with "
            "--averages N."
        )
    logs = np.log(np.abs(response))
    d2 = np.diff(logs, n=2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return float(max(np.median(mad) / 0.6745 / math.sqrt(6.0), NOISE_FLOOR))


def target_from_frf(
    meas: Any, noise: float | None = None, averages: int | None = None, where: str | None = None
) -> Target:
    """Wrap a measured FRF (``xtalk.io.measurement.Measurement``) as a diagnosis target.

    Parameters
    ----------
    meas : Measurement
        The measured FRF.
    noise : float, optional
        Relative RMS error of the complex FRF (``--noise``) [1].
    averages : int, optional
        Number of averages of the H1 estimate (``--averages``; default: the file's) [1].
    where : str, optional
        What to name in error messages (default: the measurement's source).
    """
    where = where or str(meas.source)
    h = np.asarray(meas.response)
    if np.any(np.abs(h) == 0):
        raise InputError(f"{where}: the FRF has exact zeros; expected non-zero responses on every channel.")
    if noise is not None and not (math.isfinite(noise) and noise > 0):
        raise InputError(f"--noise {noise!r}: expected a positive relative noise level, e.g. 0.01 for 1 %.")
    if noise is not None and averages is not None:
        raise InputError(
            f"{where}: --noise {noise!r} and --averages {averages!r} both set the noise; expected one of them."
        )
    if averages is not None and meas.coherence is None:
        raise InputError(
            f"{where}: --averages {averages!r} needs the coherence of each point, which this file does not carry; "
            "expected a file with coherence (a :coh column or UFF function type 6), or --noise instead."
        )
    n_avg = averages if averages is not None else getattr(meas, "averages", None)
    if n_avg is not None and (isinstance(n_avg, bool) or int(n_avg) != n_avg or n_avg < 1):
        raise InputError(f"--averages {n_avg!r}: expected a whole number of averages >= 1.")
    coh = None if meas.coherence is None else np.asarray(meas.coherence)
    if noise is not None:
        sigma = max(noise / math.sqrt(2.0), NOISE_FLOOR)
        weight = np.full(h.shape, 1.0 / sigma)
        label = f"given: {100 * noise:.3g} % relative RMS (--noise)"
    elif coh is not None and n_avg is not None:
        g2 = np.clip(coh, 0.0, 1.0)
        with np.errstate(divide="ignore"):
            eps = np.sqrt((1.0 - g2) / (2.0 * n_avg * np.maximum(g2, 1e-300)))
        weight = np.where(g2 > 0, 1.0 / np.maximum(eps, NOISE_FLOOR), 0.0)
        sigma = float(np.median(1.0 / weight[weight > 0])) if np.any(weight > 0) else math.inf
        label = f"from coherence and {int(n_avg)} averages (H1 variance)"
    else:
        if h.shape[0] < MIN_NOISE_POINTS:
            raise InputError(
                f"{where}: {h.shape[0]} frequency points per channel are too few to estimate the noise from "
                f"the data (at least {MIN_NOISE_POINTS} are needed: on a coarser grid the response's own curvature "
                "looks like noise); expected --noise (relative RMS error, e.g. 0.01)"
                + (
                    " or --averages N with the file's coherence."
                    if coh is not None
                    else " or coherence with --averages N."
                )
            )
        sigma = estimate_noise(h)
        weight = np.full(h.shape, 1.0 / sigma)
        label = "estimated from the data (second differences)"
        if coh is not None:  # without the number of averages only a heuristic: low coherence counts less
            weight = np.where(coh >= 0.5, weight * np.sqrt(np.clip(coh, 0.5, 1.0)), 0.0)
            label += ", weighted by sqrt(coherence)"
    if not np.any(weight > 0):
        raise InputError(f"{where}: no point has non-zero coherence; expected a usable measurement.")
    lost = [f"{o}/{i}" for j, (o, i) in enumerate(meas.channels) if not np.any(weight[:, j] > 0)]
    if lost:  # the fit would silently ignore these channels
        raise InputError(
            f"{where}: channel(s) {', '.join(lost)} have coherence too low at every frequency, so the diagnosis "
            "could use none of their points; expected coherence >= 0.5 somewhere, or leave them out."
        )
    empty = np.zeros(0)
    return Target(
        "frf",
        tuple(meas.channels),
        np.asarray(meas.omega),
        h,
        bool(meas.has_phase),
        weight,
        empty,
        empty,
        0.0,
        str(meas.source),
        float(sigma),
        label,
        False,
    )


def target_from_peaks(rows: Sequence[Any], source: str) -> Target:
    """Wrap peak-table rows (``xtalk.io.paper.PeakRow``, one row label) as a diagnosis target.

    Parameters
    ----------
    rows : sequence of PeakRow
        Peak-table rows of one row label and one drive level, one per channel.
    source : str
        Where the rows came from (in messages and the target's ``source``).

    Returns
    -------
    Target
        A ``peaks`` target with the table's assumed resolution as noise.
    """
    if not rows:
        raise InputError(f"{source}: no peak rows to diagnose; expected at least one channel.")
    labels = {r.row for r in rows}
    if len(labels) != 1:
        raise InputError(f"{source}: rows {sorted(labels)} mixed; expected one row label (choose with --row).")
    drives = {r.drive_v for r in rows}
    if len(drives) != 1:
        raise InputError(f"{source}: different drive levels {sorted(drives)} in one row; expected one.")
    empty = np.zeros(0)
    return Target(
        "peaks",
        tuple((r.channel, r.input) for r in rows),
        empty,
        empty,
        False,
        empty,
        np.array([r.freq_hz for r in rows]),
        np.array([r.accel_mps2 for r in rows]),
        drives.pop(),
        f"{source} ({labels.pop()})",
        PEAK_AMP_SIGMA,
        f"assumed: the table's resolution, {PEAK_FREQ_SIGMA_HZ:g} Hz and {100 * PEAK_AMP_SIGMA:g} % in amplitude",
        True,
    )


def load_target(path: Path, row: str | None = None, noise: float | None = None, averages: int | None = None) -> Target:
    """Read a measured file as a diagnosis target.

    A peak table (``row`` picks its measurement row) or an FRF (CSV / UFF 58, through
    :func:`xtalk.io.measurement.load`; ``noise`` and ``averages`` as in :func:`target_from_frf`).

    Parameters
    ----------
    path : Path
        The measured file: a peak table (CSV) or an FRF (CSV or UFF type 58).
    row : str, optional
        Measurement row of a peak table; needed when the table has several.
    noise : float, optional
        Relative RMS error of the complex FRF (``--noise``) [1].
    averages : int, optional
        Number of averages of the H1 estimate (``--averages``) [1].

    Returns
    -------
    Target
        The diagnosis target.
    """
    from ..io import measurement, paper

    path = Path(path)
    if not path.is_file():
        raise InputError(
            f"--measured {path}: no such file; expected a measured FRF (CSV or UFF type 58) or a peak table."
        )
    if path.suffix.lower() == ".csv" and measurement.is_peak_table(path):
        refuse_frf_options(str(path), noise, averages)
        return target_from_peaks(pick_rows(paper.peak_table(path), row, str(path)), str(path))
    if row is not None:
        raise InputError(f"--row {row!r}: {path} is a measured FRF, not a peak table; expected no --row.")
    return target_from_frf(measurement.load(path), noise, averages, f"--measured {path}")


def refuse_frf_options(where: str, noise: float | None, averages: int | None) -> None:
    """Refuse noise options given with a peak table, which would otherwise be ignored.

    Parameters
    ----------
    where : str
        The table, named in the message.
    noise : float or None
        ``--noise`` [1].
    averages : int or None
        ``--averages`` [1].

    """
    given = [f"--{name} {v!r}" for name, v in (("noise", noise), ("averages", averages)) if v is not None]
    if given:
        raise InputError(
            f"{where}: {' and '.join(given)} apply to a measured FRF; a peak table's noise is an assumption "
            "(its resolution, xtalk.analysis.discrepancy.PEAK_FREQ_SIGMA_HZ and PEAK_AMP_SIGMA); expected neither."
        )


def pick_rows(rows: Sequence[Any], row: str | None, where: str) -> list[Any]:
    """The rows of one measurement row of a peak table: ``row``, else the table's only measurement row.

    Parameters
    ----------
    rows : sequence of xtalk.io.paper.PeakRow
        Every row of the table.
    row : str or None
        Row label (``--row``); None picks the only row that models no case.
    where : str
        The table, named in messages.

    Returns
    -------
    list of xtalk.io.paper.PeakRow
        The chosen rows.

    """
    labels = sorted({r.row for r in rows if not r.case}) if row is None else [row]
    if row is None and len(labels) != 1:
        raise InputError(f"{where}: the table has measurement rows {labels}; expected one, choose it with --row.")
    chosen = [r for r in rows if r.row == labels[0]]
    if not chosen:
        raise InputError(f"--row {row!r}: no such row in {where}; expected one of {sorted({r.row for r in rows})}.")
    return chosen


# --- model against target --------------------------------------------------------------------


def check_band(case: Case, target: Target) -> None:
    """Refuse measured peaks the model cannot be compared with.

    Peaks outside the analysis band, or of a channel that is zero by symmetry
    (:func:`xtalk.analysis.frequency.structural_zeros`), have no model peak to pair with.

    Parameters
    ----------
    case : Case
        The case diagnosed (its ``analysis.fmin`` / ``analysis.fmax``).
    target : Target
        The measurement; only a peak table is checked.

    """
    if target.kind != "peaks":
        return
    from .frequency import grid, structural_zeros

    lin = linearize(assemble(case))
    zero = structural_zeros(lin, frf(lin, grid(case)))
    for o, i in target.channels:
        if o in lin.outputs and i in lin.inputs and zero[lin.output(o), lin.input(i)]:
            raise InputError(
                f"{target.source}: a peak of {o}/{i}, a channel that is zero by symmetry in case {case.name} (no "
                "coupling, so no peak to compare); expected peaks of channels the model couples, or a case whose "
                "geometry couples it (e.g. an offset force line or base bearing)."
            )
    lo, hi = case["analysis.fmin"], case["analysis.fmax"]
    out = [(f"{o}/{i}", f) for (o, i), f in zip(target.channels, target.peak_freq_hz, strict=True) if not lo <= f <= hi]
    if out:
        listed = ", ".join(f"{name} at {f:g} Hz" for name, f in out)
        raise InputError(
            f"{target.source}: peak(s) {listed} outside the analysis band {lo:g}-{hi:g} Hz; expected peaks in the band "
            "(widen it with --set analysis.fmin=... / analysis.fmax=...)."
        )


def _channel_model(lin: Linear, channels: Sequence[tuple[str, str]], all_inputs: bool = False) -> Linear:
    """The linear model reduced to the outputs and inputs of some channels (a cheaper FRF)."""
    outs = list(dict.fromkeys(o for o, _ in channels))
    ins = list(lin.inputs) if all_inputs else list(dict.fromkeys(i for _, i in channels))
    ko, ki = [lin.output(o) for o in outs], [lin.input(i) for i in ins]
    return Linear(
        lin.A,
        lin.B[:, ki],
        lin.C[ko],
        lin.D[np.ix_(ko, ki)],
        lin.states,
        tuple(ins),
        tuple(outs),
        tuple(lin.output_units[k] for k in ko),
    )


def model_response(case: Case, target: Target) -> np.ndarray:
    """Model FRF on the target's channels and frequencies [output unit / V].

    Parameters
    ----------
    case : Case
        The model.
    target : Target
        The measurement whose channels and frequencies are used.

    Returns
    -------
    numpy.ndarray
        Complex FRF (n_omega, n_channels) [output unit / V].
    """
    lin = _channel_model(linearize(assemble(case)), target.channels)
    h = frf(lin, target.omega)
    return np.stack([h[:, lin.output(o), lin.input(i)] for o, i in target.channels], axis=1)


def _peak_values(case: Case, target: Target) -> tuple[np.ndarray, np.ndarray]:
    """Peak frequency [Hz] and amplitude at the table's drive [m/s^2] of the model per channel.

    The grid maximum is refined by two batched exact evaluations of 41 points each around it (to
    1/400 of a grid step, far below a peak table's resolution), not a sequential golden section:
    the diagnosis evaluates this hundreds of times.
    """
    from .frequency import grid, structural_zeros

    # all inputs kept: a channel zero by symmetry is recognised against the output's other inputs
    lin = _channel_model(linearize(assemble(case)), target.channels, all_inputs=True)
    w = grid(case)
    h = frf(lin, w)
    zero = structural_zeros(lin, h)  # the one definition, on the outputs the table measures
    f, a = [], []
    for o, i in target.channels:
        out, inp = lin.output(o), lin.input(i)
        mag = np.abs(h[:, out, inp])
        if zero[out, inp]:
            f.append(math.nan)
            a.append(0.0)
            continue
        k = int(np.argmax(mag))
        lo, hi, best_w, best = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)], w[k], mag[k]
        for _ in range(2):
            ws = np.linspace(lo, hi, 41)
            m = np.abs(frf(lin, ws, method="solve")[:, out, inp])
            j = int(np.argmax(m))
            if m[j] > best:
                best_w, best = ws[j], m[j]
            step = ws[1] - ws[0]
            lo, hi = ws[j] - step, ws[j] + step
        f.append(best_w / (2 * np.pi))
        a.append(best * target.drive)
    return np.array(f), np.array(a)


def _log_ratio(case: Case, target: Target) -> np.ndarray:
    """Complex log ratio model/measured (imaginary part 0 without measured phase) [1]."""
    ratio = model_response(case, target) / target.response
    z = np.log(np.abs(ratio)).astype(complex)
    if target.has_phase:
        z = z + 1j * np.angle(ratio)
    return z


def residual(case: Case, target: Target) -> np.ndarray:
    """Noise-normalised residual vector of a case against a target [1].

    Parameters
    ----------
    case : Case
        The model.
    target : Target
        The measurement.

    Returns
    -------
    numpy.ndarray
        For a peak table, frequency then log-amplitude residuals per channel over the table's
        resolution; for an FRF, the log-magnitude (and, where measured, phase) residual of every
        point times its weight [1].
    """
    if target.kind == "peaks":
        f, a = _peak_values(case, target)
        return np.concatenate(
            [(f - target.peak_freq_hz) / PEAK_FREQ_SIGMA_HZ, np.log(a / target.peak_accel) / PEAK_AMP_SIGMA]
        )
    z = _log_ratio(case, target) * target.weight
    parts = [z.real] + ([z.imag] if target.has_phase else [])
    return np.concatenate([p.ravel() for p in parts])


def n_residuals(target: Target) -> int:
    """Number of residuals that carry information (zero-weight points excluded) [1].

    Parameters
    ----------
    target : Target
        The measurement.

    Returns
    -------
    int
        Two per channel for a peak table; the non-zero-weight points, twice with phase, for an FRF.
    """
    if target.kind == "peaks":
        return 2 * len(target.channels)
    return int(np.count_nonzero(target.weight) * (2 if target.has_phase else 1))


def within_noise(chi2: float, m: int) -> bool:
    """Whether chi^2 over m residuals is what noise alone gives (chi^2/m within 5 sigma of 1).

    Parameters
    ----------
    chi2 : float
        Sum of squared noise-normalised residuals [1].
    m : int
        Number of residuals [1].

    Returns
    -------
    bool
        False when ``m`` is 0.
    """
    return m > 0 and chi2 / m < 1.0 + 5.0 * math.sqrt(2.0 / m)


def _weighted_gap(z: np.ndarray, w: np.ndarray) -> float:
    w2 = w**2
    total = float(np.sum(w2))
    return DB * math.sqrt(float(np.sum(w2 * np.abs(z) ** 2)) / total) if total > 0 else math.nan


def gap_db(case: Case, target: Target) -> float:
    """The gap between model and measurement [dB] (module docstring: one measure for all).

    For a peak table: the RMS of 20 log10 of the peak-amplitude ratios only; the frequency part of
    the gap is :func:`gap_hz`.

    Parameters
    ----------
    case : Case
        The model.
    target : Target
        The measurement.

    Returns
    -------
    float
        The gap [dB].
    """
    if target.kind == "peaks":
        _, a = _peak_values(case, target)
        return float(np.sqrt(np.mean((20 * np.log10(a / target.peak_accel)) ** 2)))
    return _weighted_gap(_log_ratio(case, target), target.weight)


def gap_hz(case: Case, target: Target) -> float:
    """RMS peak-frequency gap of a peak table [Hz] (0 for an FRF, whose gap_db holds it all).

    Parameters
    ----------
    case : Case
        The model.
    target : Target
        The measurement.

    Returns
    -------
    float
        The RMS frequency gap [Hz].
    """
    if target.kind != "peaks":
        return 0.0
    f, _ = _peak_values(case, target)
    return float(np.sqrt(np.mean((f - target.peak_freq_hz) ** 2)))


# --- compare and classify --------------------------------------------------------------------


@dataclass(frozen=True)
class ChannelGap:
    """The gap on one channel.

    Attributes
    ----------
    channel : str
        ``output/input``.
    gap_db : float
        Gap (module docstring) [dB].
    band_hz : tuple of float
        Band carrying most of the gap, edges half a grid step beyond its outer points [Hz].
    kind : str
        ``frequency shift``, ``amplitude only``, ``extra peak``, ``missing peak``, ``phase drift``
        or ``none``.
    peaks : list of dict
        Paired peaks: measured and model frequency [Hz], amplitude ratio model/measured [1];
        unpaired ones with the other side None.
    within_noise : bool
        Whether the channel's chi^2 is what its noise alone gives.
    """

    channel: str
    gap_db: float
    band_hz: tuple[float, float]
    kind: str
    peaks: list[dict]
    within_noise: bool = True


def format_band(band: tuple[float, float]) -> str:
    """A band with as many decimals as its edges need ("59.5–60.5 Hz", "40–120 Hz").

    Parameters
    ----------
    band : tuple of float
        Lower and upper edge [Hz].

    Returns
    -------
    str
        The band with its unit.
    """
    lo, hi = band
    width = abs(hi - lo) or max(abs(lo), 1.0)
    digits = max(0, min(4, -math.floor(math.log10(width / 2)) if width < 2 else 0))
    return f"{lo:.{digits}f}–{hi:.{digits}f} Hz"


def _local_peaks(mag: np.ndarray, prominence_db: float = 3.0) -> list[int]:
    from scipy.signal import find_peaks

    idx, _ = find_peaks(20 * np.log10(mag), prominence=prominence_db)
    return [int(k) for k in idx]


def _peak_table_gaps(case: Case, target: Target) -> list[ChannelGap]:
    f, a = _peak_values(case, target)
    out = []
    for k, (o, i) in enumerate(target.channels):
        shift = f[k] - target.peak_freq_hz[k]
        ratio = a[k] / target.peak_accel[k]
        kind = (
            "frequency shift"
            if abs(shift) > 2 * PEAK_FREQ_SIGMA_HZ
            else "amplitude only"
            if abs(math.log(ratio)) > 2 * PEAK_AMP_SIGMA
            else "none"
        )
        half = PEAK_FREQ_SIGMA_HZ / 2
        pair = {"measured_hz": float(target.peak_freq_hz[k]), "model_hz": float(f[k]), "amplitude_ratio": float(ratio)}
        fk = float(target.peak_freq_hz[k])
        out.append(
            ChannelGap(f"{o}/{i}", abs(20 * math.log10(ratio)), (fk - half, fk + half), kind, [pair], kind == "none")
        )
    return out


def compare(case: Case, target: Target) -> list[ChannelGap]:
    """Per-channel gap, paired peaks and the kind of discrepancy.

    Parameters
    ----------
    case : Case
        The model.
    target : Target
        The measurement.

    Returns
    -------
    list of ChannelGap
        One per channel of the target.
    """
    if target.kind == "peaks":
        return _peak_table_gaps(case, target)
    out = []
    f = target.omega / (2 * np.pi)
    model = model_response(case, target)
    z_all = _log_ratio(case, target)
    for k, (o, i) in enumerate(target.channels):
        meas, w = target.response[:, k], target.weight[:, k]
        z = z_all[:, k]
        gap = _weighted_gap(z, w)
        m_k = int(np.count_nonzero(w)) * (2 if target.has_phase else 1)
        quiet = within_noise(float(np.sum((w * np.abs(z)) ** 2)), m_k)
        pm, pd = _local_peaks(np.abs(meas)), _local_peaks(np.abs(model[:, k]))
        pairs, used = [], set()
        for jm in pm:
            cands = [jd for jd in pd if jd not in used]
            jd = min(cands, key=lambda j: abs(f[j] - f[jm])) if cands else None
            if jd is not None and abs(f[jd] - f[jm]) < 0.3 * f[jm]:
                used.add(jd)
                pairs.append(
                    {
                        "measured_hz": float(f[jm]),
                        "model_hz": float(f[jd]),
                        "amplitude_ratio": float(abs(model[jd, k]) / abs(meas[jm])),
                    }
                )
            else:
                pairs.append({"measured_hz": float(f[jm]), "model_hz": None, "amplitude_ratio": None})
        pairs += [
            {"measured_hz": None, "model_hz": float(f[jd]), "amplitude_ratio": None} for jd in pd if jd not in used
        ]
        # the band: the contiguous stretch around the worst point where the gap exceeds half its peak;
        # each point stands for half a grid step on either side
        err = np.abs(z) * DB
        worst = int(np.argmax(err))
        over = err > 0.5 * err[worst]
        lo = hi = worst
        while lo > 0 and over[lo - 1]:
            lo -= 1
        while hi < f.size - 1 and over[hi + 1]:
            hi += 1
        step_lo = (f[lo + 1] - f[lo]) if lo + 1 < f.size else (f[lo] - f[lo - 1] if lo > 0 else 0.0)
        step_hi = (f[hi] - f[hi - 1]) if hi > 0 else step_lo
        band = (float(f[lo] - step_lo / 2), float(f[hi] + step_hi / 2))
        kind = "none"
        if not quiet or gap > VISIBLE_GAP_DB:
            mag_gap = _weighted_gap(z.real.astype(complex), w)
            shifted = [
                p
                for p in pairs
                if p["model_hz"]
                and p["measured_hz"]
                and abs(p["model_hz"] - p["measured_hz"]) > max(0.5, 0.01 * p["measured_hz"])
            ]
            if any(p["model_hz"] is None for p in pairs):
                kind = "extra peak"
            elif any(p["measured_hz"] is None for p in pairs):
                kind = "missing peak"
            elif shifted:
                kind = "frequency shift"
            elif target.has_phase and mag_gap < 0.5 * gap:
                kind = "phase drift"
            else:
                kind = "amplitude only"
        elif target.has_phase:
            phase = np.unwrap(np.angle(model[:, k] / meas))
            if np.max(np.abs(phase)) > PHASE_DRIFT_NOISES * target.noise:
                kind = "phase drift"
        out.append(ChannelGap(f"{o}/{i}", gap, band, kind, pairs, quiet))
    return out
