"""Diagnosis: from a disagreement between model and measurement to a named physical effect.

The workflow (docs/physics.md §Diagnosis):

1. **Compare** the model with the measurement per channel: log-magnitude gap in dB (phase where
   measured), paired peaks (frequency shift, amplitude ratio), peaks the model lacks or has extra.
2. **Localise and classify** the gap: the band that carries most of it, and its kind (frequency
   shift, amplitude only, extra peak, phase drift).
3. **Explain**: fit every candidate effect of :mod:`xtalk.effects` (bounded least squares on the
   weighted log-FRF residual, several starts), rank them by the Bayesian information criterion
   ``BIC = chi^2 + k ln(M)`` (chi^2 normalised by the noise, k fitted parameters, M residuals),
   and report candidates within :data:`TIE_BIC` of the best as ambiguous, with the measurement
   that would separate them.
4. **Add** the winner if it lowers the BIC by more than :data:`SIGNIFICANT_BIC` ("very strong"
   evidence on the Kass-Raftery scale), refit jointly, and repeat; stop with "no significant
   discrepancy" when nothing does, or when chi^2/M is within noise of 1.
5. **Show**: named effects, fitted values, gaps, the updated case (which ``extends`` the original).

The noise level is estimated from the measurement itself (second differences of the log FRF along
frequency, robust median estimate), floored at :data:`NOISE_FLOOR`, so "significant" means
"significant given the noise in these data".
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import effects as fx
from .case import Case
from .errors import InputError
from .frequency import frf, peaks
from .model import assemble, linearize

#: BIC improvement an effect must bring to be added [1].
SIGNIFICANT_BIC = 10.0
#: Candidates whose BIC lies within this of the best are reported as ambiguous [1].
TIE_BIC = 10.0
#: BIC differences below this are no evidence at all: such ties go to the earlier library entry [1].
EXACT_TIE_BIC = 0.1
#: Smallest noise level assumed in log-FRF units (0.017 dB, 0.1 % in magnitude): model-form precision [1].
NOISE_FLOOR = 2e-3
#: Peak-table resolution: frequency [Hz] and relative amplitude [1] (the paper quotes 10 Hz steps, 2-3 digits).
PEAK_FREQ_SIGMA_HZ = 1.0
PEAK_AMP_SIGMA = 0.05
#: A phase residual this many noise levels wide, with magnitudes matching, counts as phase drift [1].
PHASE_DRIFT_NOISES = 30.0
#: Largest number of effects named in one diagnosis.
MAX_EFFECTS = 4
#: Local starts per fitted parameter (plus the neutral/default start).
STARTS_PER_PARAM = 4


# --- data in ---------------------------------------------------------------------------------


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
        1 / noise of each FRF point (n_omega, n_channels) [1].
    peak_freq_hz, peak_accel : numpy.ndarray
        Measured peak frequency [Hz] and amplitude [m/s^2] per channel (peaks only).
    drive : float
        Drive level of the peak table [V].
    source : str
        Where the data came from.
    noise : float
        Estimated noise in natural-log units (relative magnitude error) [1].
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


def estimate_noise(response: np.ndarray) -> float:
    """Noise of a measured FRF in log units, from second differences along frequency [1].

    For white noise of standard deviation s on a smooth curve, the second difference has standard
    deviation s*sqrt(6); a median estimate ignores the few points where the curve itself bends.
    """
    logs = np.log(np.abs(response))
    d2 = np.diff(logs, n=2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return float(max(np.median(mad) / 0.6745 / math.sqrt(6.0), NOISE_FLOOR))


def target_from_frf(meas: Any) -> Target:
    """Wrap a measured FRF (``xtalk.measurement.Measurement``) as a diagnosis target."""
    h = np.asarray(meas.response)
    if np.any(np.abs(h) == 0):
        raise InputError(f"{meas.source}: the FRF has exact zeros; expected non-zero responses on every channel.")
    sigma = estimate_noise(h)
    weight = np.full(h.shape, 1.0 / sigma)
    if meas.coherence is not None:  # low-coherence points carry little information
        coh = np.asarray(meas.coherence)
        weight = np.where(coh >= 0.5, weight * np.sqrt(np.clip(coh, 0.5, 1.0)), 0.0)
        lost = [f"{o}/{i}" for j, (o, i) in enumerate(meas.channels) if not np.any(weight[:, j] > 0)]
        if lost:  # the fit would silently ignore these channels
            raise InputError(
                f"{meas.source}: channel(s) {', '.join(lost)} have coherence below 0.5 at every frequency, so the "
                "diagnosis could use none of their points; expected coherence >= 0.5 somewhere, or leave them out."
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
        sigma,
    )


def target_from_peaks(rows: Sequence[Any], source: str) -> Target:
    """Wrap peak-table rows (``xtalk.paper.PeakRow``, one row label) as a diagnosis target."""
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
    )


def load_target(path: Path, row: str | None = None) -> Target:
    """Read a measured file as a diagnosis target.

    A peak table (``row`` picks its measurement row) or an FRF (CSV / UFF 58, through
    :func:`xtalk.measurement.load`).
    """
    from . import measurement, paper

    path = Path(path)
    if not path.is_file():
        raise InputError(
            f"--measured {path}: no such file; expected a measured FRF (CSV or UFF type 58) or a peak table."
        )
    head = ""
    if path.suffix.lower() == ".csv":
        lines = [
            ln
            for ln in path.read_text(encoding="utf-8-sig", errors="replace").splitlines()
            if ln.strip() and not ln.startswith("#")
        ]
        head = lines[0].lstrip("\ufeff") if lines else ""
    if head.startswith("row,case,input,channel"):
        rows = paper.peak_table(path)
        labels = sorted({r.row for r in rows if not r.case}) if row is None else [row]
        if row is None and len(labels) != 1:
            raise InputError(
                f"--measured {path}: the table has measurement rows {labels}; expected one, choose it with --row."
            )
        chosen = [r for r in rows if r.row == labels[0]]
        if not chosen:
            raise InputError(f"--row {row!r}: no such row in {path}; expected one of {sorted({r.row for r in rows})}.")
        return target_from_peaks(chosen, str(path))
    return target_from_frf(measurement.load(path))


def check_band(case: Case, target: Target) -> None:
    """Refuse measured peaks outside the case's analysis band, where the model's peaks are not searched."""
    if target.kind != "peaks":
        return
    lo, hi = case["analysis.fmin"], case["analysis.fmax"]
    out = [(f"{o}/{i}", f) for (o, i), f in zip(target.channels, target.peak_freq_hz, strict=True) if not lo <= f <= hi]
    if out:
        listed = ", ".join(f"{name} at {f:g} Hz" for name, f in out)
        raise InputError(
            f"{target.source}: peak(s) {listed} outside the analysis band {lo:g}-{hi:g} Hz; expected peaks in the band "
            "(widen it with --set analysis.fmin=... / analysis.fmax=...)."
        )


# --- model against target --------------------------------------------------------------------


def model_response(case: Case, target: Target) -> np.ndarray:
    """Model FRF on the target's channels and frequencies [output unit / V]."""
    lin = linearize(assemble(case))
    h = frf(lin, target.omega)
    return np.stack([h[:, lin.output(o), lin.input(i)] for o, i in target.channels], axis=1)


def _peak_values(case: Case, target: Target) -> tuple[np.ndarray, np.ndarray]:
    from .frequency import grid

    lin = linearize(assemble(case))
    w = grid(case)
    h = frf(lin, w)
    f, a = [], []
    for o, i in target.channels:
        p = peaks(lin, w, target.drive, i, outputs=(o,), response=h)[o]
        f.append(p.freq_hz)
        a.append(p.amplitude)
    return np.array(f), np.array(a)


def residual(case: Case, target: Target) -> np.ndarray:
    """Noise-normalised residual vector of a case against a target [1]."""
    if target.kind == "peaks":
        f, a = _peak_values(case, target)
        return np.concatenate(
            [(f - target.peak_freq_hz) / PEAK_FREQ_SIGMA_HZ, np.log(a / target.peak_accel) / PEAK_AMP_SIGMA]
        )
    ratio = model_response(case, target) / target.response
    parts = [np.log(np.abs(ratio)) * target.weight]
    if target.has_phase:
        parts.append(np.angle(ratio) * target.weight)
    return np.concatenate([p.ravel() for p in parts])


def gap_db(case: Case, target: Target) -> float:
    """RMS log-magnitude gap between model and measurement [dB].

    For a peak table: the RMS of 20 log10 of the peak-amplitude ratios only; the frequency part of
    the gap is :func:`gap_hz`.
    """
    if target.kind == "peaks":
        _, a = _peak_values(case, target)
        return float(np.sqrt(np.mean((20 * np.log10(a / target.peak_accel)) ** 2)))
    ratio = model_response(case, target) / target.response
    mask = target.weight > 0
    return float(np.sqrt(np.mean((20 * np.log10(np.abs(ratio[mask]))) ** 2)))


def gap_hz(case: Case, target: Target) -> float:
    """RMS peak-frequency gap of a peak table [Hz] (0 for an FRF, whose gap_db holds it all)."""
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
        RMS log-magnitude gap [dB].
    band_hz : tuple of float
        Band carrying most of the gap [Hz].
    kind : str
        ``frequency shift``, ``amplitude only``, ``extra peak``, ``missing peak``, ``phase drift``
        or ``none``.
    peaks : list of dict
        Paired peaks: measured and model frequency [Hz], amplitude ratio model/measured [1];
        unpaired ones with the other side None.
    """

    channel: str
    gap_db: float
    band_hz: tuple[float, float]
    kind: str
    peaks: list[dict]


def _local_peaks(mag: np.ndarray, prominence_db: float = 3.0) -> list[int]:
    from scipy.signal import find_peaks

    idx, _ = find_peaks(20 * np.log10(mag), prominence=prominence_db)
    return [int(k) for k in idx]


def compare(case: Case, target: Target) -> list[ChannelGap]:
    """Per-channel gap, paired peaks and the kind of discrepancy."""
    out = []
    if target.kind == "peaks":
        f, a = _peak_values(case, target)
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
            out.append(
                ChannelGap(
                    f"{o}/{i}",
                    abs(20 * math.log10(ratio)),
                    (float(target.peak_freq_hz[k]),) * 2,
                    kind,
                    [
                        {
                            "measured_hz": float(target.peak_freq_hz[k]),
                            "model_hz": float(f[k]),
                            "amplitude_ratio": float(ratio),
                        }
                    ],
                )
            )
        return out
    f = target.omega / (2 * np.pi)
    model = model_response(case, target)
    for k, (o, i) in enumerate(target.channels):
        meas = target.response[:, k]
        err_db = 20 * np.log10(np.abs(model[:, k] / meas))
        gap = float(np.sqrt(np.mean(err_db**2)))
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
        # the band: the contiguous stretch around the worst point where the gap exceeds half its peak
        worst = int(np.argmax(np.abs(err_db)))
        over = np.abs(err_db) > 0.5 * abs(err_db[worst])
        lo = hi = worst
        while lo > 0 and over[lo - 1]:
            lo -= 1
        while hi < f.size - 1 and over[hi + 1]:
            hi += 1
        noise_db = 20 / math.log(10) * target.noise
        kind = "none"
        if gap > 3 * noise_db:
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
            else:
                kind = "amplitude only"
        elif target.has_phase:
            phase = np.unwrap(np.angle(model[:, k] / meas))
            if np.max(np.abs(phase)) > PHASE_DRIFT_NOISES * target.noise:
                kind = "phase drift"
        out.append(ChannelGap(f"{o}/{i}", gap, (float(f[lo]), float(f[hi])), kind, pairs))
    return out


# --- explain ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Fit:
    """One candidate fitted on top of the current model.

    Attributes
    ----------
    effect : str
        Effect id.
    parameters : dict
        Fitted values by dotted key ``effects.<id>.<param>`` (joint refits of effects already
        named included) [SI].
    chi2 : float
        Sum of squared normalised residuals [1].
    bic : float
        chi2 + k ln(M) [1].
    k : int
        Number of fitted parameters [1].
    nfev : int
        Model evaluations spent [1].
    """

    effect: str
    parameters: dict[str, float]
    chi2: float
    bic: float
    k: int
    nfev: int


def _transform(p: fx.Param) -> tuple[Callable[[float], float], Callable[[float], float], float, float]:
    if p.log:
        return math.log, math.exp, math.log(p.bounds[0]), math.log(p.bounds[1])
    return (lambda x: x), (lambda u: u), p.bounds[0], p.bounds[1]


def fit(case: Case, target: Target, effect_ids: Sequence[str], base: dict[str, float] | None = None) -> Fit:
    """Fit the fitted parameters of some effects jointly on top of ``case`` (bounded, multi-start).

    ``base`` gives starting values for effects already named (from the previous step).
    """
    from scipy.optimize import least_squares

    keys, to_u, from_u, lo, hi, start = [], [], [], [], [], []
    fixed: dict[str, float] = {}
    for eid in effect_ids:
        effect = fx.LIBRARY[eid]
        neutral = effect.neutral(case)
        for name, p in effect.params.items():
            key = f"effects.{eid}.{name}"
            value = (base or {}).get(key, case.values[key].si if key in case.values else neutral[name])
            if not p.fit:
                fixed[key] = value
                continue
            t, inv, a, b = _transform(p)
            keys.append(key)
            to_u.append(t)
            from_u.append(inv)
            lo.append(a)
            hi.append(b)
            start.append(min(max(t(value), a), b))
    lo_a, hi_a = np.array(lo), np.array(hi)
    counter = {"n": 0}

    def values(u: np.ndarray) -> dict[str, float]:
        return {**fixed, **{k: f(x) for k, f, x in zip(keys, from_u, u, strict=True)}}

    def res(u: np.ndarray) -> np.ndarray:
        counter["n"] += 1
        try:
            return residual(case.with_values(values(u), source="diagnose"), target)
        except (InputError, np.linalg.LinAlgError, FloatingPointError):
            return np.full(_m(target), 1e6)  # a parameter set the model cannot build: far off

    # starts: the given/neutral point, plus a spread over the bounds for the newest effect's
    # parameters (multi-modal: a mode can be matched by more than one frequency)
    new = [j for j, k in enumerate(keys) if k.split(".")[1] == effect_ids[-1]]
    starts = [np.array(start)]
    for j in new:
        for q in np.linspace(0.1, 0.9, STARTS_PER_PARAM):
            s = np.array(start)
            s[j] = lo_a[j] + q * (hi_a[j] - lo_a[j])
            starts.append(s)
    scored = sorted(((float(np.sum(res(s) ** 2)), i) for i, s in enumerate(starts)))
    best = None
    for _, i in scored[:2]:
        sol = least_squares(
            res, starts[i], bounds=(lo_a - 1e-12, hi_a + 1e-12), x_scale="jac", max_nfev=60, diff_step=1e-5
        )
        if best is None or sol.cost < best.cost:
            best = sol
    chi2 = float(2 * best.cost)
    m = _m(target)
    return Fit(effect_ids[-1], values(best.x), chi2, chi2 + len(keys) * math.log(m), len(keys), counter["n"])


def _m(target: Target) -> int:
    """Number of residuals that carry information (zero-weight points excluded)."""
    if target.kind == "peaks":
        return 2 * len(target.channels)
    return int(np.count_nonzero(target.weight) * (2 if target.has_phase else 1))


# --- the workflow ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Step:
    """One named effect.

    Attributes
    ----------
    effect : str
        Effect id.
    parameters : dict
        All fitted values after this step, by dotted key [SI].
    gap_before_db, gap_after_db : float
        RMS gap before and after adding the effect [dB].
    delta_bic : float
        BIC improvement [1].
    candidates : list of dict
        Every candidate of this round: effect, chi2, bic, parameters.
    ambiguous : list of str
        Effects as good as the winner (within TIE_BIC).
    """

    effect: str
    parameters: dict[str, float]
    gap_before_db: float
    gap_after_db: float
    delta_bic: float
    candidates: list[dict]
    ambiguous: list[str]


@dataclass(frozen=True)
class Diagnosis:
    """Result of :func:`diagnose`.

    Attributes
    ----------
    case : Case
        The model diagnosed.
    target : Target
        The measurement.
    initial : list of ChannelGap
        Comparison before any effect.
    steps : list of Step
        Effects named, in order.
    final : list of ChannelGap
        Comparison after the last step.
    updated : Case
        The case with the named effects at their fitted values.
    ambiguous : list of dict
        ``{"effects": [...], "note": str}`` for every tie met on the way.
    verdict : str
        One-paragraph summary.
    remaining : list of str
        What the updated model still does not explain.
    chi2_per_point : float
        chi^2 / M of the updated model (about 1 when explained to the noise) [1].
    nfev : int
        Model evaluations in all [1].
    """

    case: Case
    target: Target
    initial: list[ChannelGap]
    steps: list[Step]
    final: list[ChannelGap]
    updated: Case
    ambiguous: list[dict]
    verdict: str
    remaining: list[str]
    chi2_per_point: float
    nfev: int = field(default=0)

    @property
    def named(self) -> list[str]:
        """Effect ids in the order they were added."""
        return [s.effect for s in self.steps]

    @property
    def gap_before_db(self) -> float:
        """RMS gap of the original model [dB]."""
        return self.steps[0].gap_before_db if self.steps else gap_db(self.case, self.target)

    @property
    def gap_after_db(self) -> float:
        """RMS gap of the updated model [dB]."""
        return self.steps[-1].gap_after_db if self.steps else self.gap_before_db


def _separation_note(case: Case, a: Fit, b: Fit, target: Target) -> str:
    """Say how two equally good explanations could be told apart."""
    ea, eb = fx.LIBRARY[a.effect], fx.LIBRARY[b.effect]
    if b.effect in ea.ties:
        return ea.ties[b.effect]
    if a.effect in eb.ties:
        return eb.ties[a.effect]
    # otherwise find where their fitted models differ most, on every output and input the model has
    la = linearize(assemble(case.with_values(a.parameters, source="diagnose")))
    lb = linearize(assemble(case.with_values(b.parameters, source="diagnose")))
    w = 2 * np.pi * np.geomspace(2.0, 2000.0, 600)
    ha, hb = frf(la, w), frf(lb, w)
    best = (0.0, "", "", 0.0)
    for o in ("a_h_center", "a_v_edge", "i_h", "i_v"):
        for i in ("e_h", "e_v"):
            x, y = ha[:, la.output(o), la.input(i)], hb[:, lb.output(o), lb.input(i)]
            # a channel that is zero by symmetry in both models holds rounding noise only
            floor = 1e-6 * max(np.abs(ha[:, la.output(o)]).max(), np.abs(hb[:, lb.output(o)]).max())
            ok = (np.abs(x) > floor) & (np.abs(y) > floor)
            if not ok.any():
                continue
            d = np.where(ok, np.abs(20 * np.log10(np.abs(x) / np.where(ok, np.abs(y), 1.0) + 1e-300)), 0.0)
            k = int(np.argmax(d))
            if d[k] > best[0]:
                best = (float(d[k]), o, i, float(w[k] / (2 * np.pi)))
    if best[0] < 0.5:
        return "No linear FRF measurement separates them (they differ by < 0.5 dB everywhere from 2 Hz to 2 kHz)."
    return (
        f"To tell them apart, measure {best[1]} under {best[2]} drive near {best[3]:.0f} Hz, where the two "
        f"fitted models differ by {best[0]:.1f} dB."
    )


def diagnose(
    case: Case, target: Target, candidates: Sequence[str] | None = None, progress: Callable[[str], None] | None = None
) -> Diagnosis:
    """Find, name and fit the effects that explain a measurement (see module docstring).

    Parameters
    ----------
    case : Case
        The model to diagnose (effects it already has stay, at their values).
    target : Target
        The measurement (:func:`target_from_frf` or :func:`target_from_peaks`).
    candidates : sequence of str, optional
        Effect ids to consider (default: the whole library minus those the case already has).
    progress : callable, optional
        Called with a short text as each candidate is fitted.
    """
    ids = list(candidates) if candidates else [e for e in fx.LIBRARY if e not in case.effects]
    unknown = [e for e in ids if e not in fx.LIBRARY]
    if unknown:
        raise InputError(f"--effects: unknown effect(s) {unknown}; expected ids from {sorted(fx.LIBRARY)}.")
    check_band(case, target)
    m = _m(target)
    initial = compare(case, target)
    current_chi2 = float(np.sum(residual(case, target) ** 2))
    current_bic = current_chi2
    named: list[str] = []
    values: dict[str, float] = {}
    steps: list[Step] = []
    ties: list[dict] = []
    nfev = 0
    gap_now = gap_db(case, target)
    while len(named) < MAX_EFFECTS:
        k_now = sum(len(fx.LIBRARY[e].fitted) for e in named)
        if current_chi2 / m < 1.0 + 5.0 * math.sqrt(2.0 / m):
            break  # explained to within the noise
        fits = []
        for eid in ids:
            if eid in named or k_now + len(fx.LIBRARY[eid].fitted) > m // 2:
                continue  # keep at least twice as many data as fitted parameters (a peak table has few)
            if progress:
                progress(f"round {len(named) + 1}: fitting {eid}")
            f = fit(case, target, [*named, eid], values)
            nfev += f.nfev
            fits.append(f)
        if not fits:
            break
        # exact ties (degenerate effects) go to the earlier library entry: parameter errors come
        # before missing physics, the simpler explanation first
        order = list(fx.LIBRARY)
        fits.sort(key=lambda f: (f.bic, order.index(f.effect)))
        near = [f for f in fits if f.bic - fits[0].bic <= EXACT_TIE_BIC]
        best = min(near, key=lambda f: order.index(f.effect))
        fits.remove(best)
        fits.insert(0, best)
        delta = current_bic - best.bic
        if delta <= SIGNIFICANT_BIC:
            break
        tied = [f for f in fits[1:] if f.bic - best.bic < TIE_BIC and current_bic - f.bic > SIGNIFICANT_BIC]
        for f in tied:
            ties.append(
                {
                    "effects": [best.effect, f.effect],
                    "note": f"{best.effect} and {f.effect} explain this equally well (BIC {best.bic:.1f} vs "
                    f"{f.bic:.1f}). {_separation_note(case, best, f, target)}",
                }
            )
        updated = case.with_values(best.parameters, source="diagnose")
        gap_after = gap_db(updated, target)
        steps.append(
            Step(
                best.effect,
                dict(best.parameters),
                gap_now,
                gap_after,
                float(delta),
                [{"effect": f.effect, "chi2": f.chi2, "bic": f.bic, "parameters": f.parameters} for f in fits],
                [f.effect for f in tied],
            )
        )
        named.append(best.effect)
        values = dict(best.parameters)
        current_chi2, current_bic, gap_now = best.chi2, best.bic, gap_after
    updated = case.with_values(values, source="diagnose") if values else case
    final = compare(updated, target)
    if target.kind == "peaks":
        remaining = [
            f"{g.channel}: peak {p['measured_hz']:.1f} Hz measured vs {p['model_hz']:.1f} Hz model, "
            f"amplitude model/measured {p['amplitude_ratio']:.2f}"
            + (" (within the table's resolution)" if g.kind == "none" else f" ({g.kind} remains)")
            for g in final
            for p in g.peaks
        ]
        k_all = sum(len(fx.LIBRARY[e].fitted) for e in named)
        remaining.append(
            f"a peak table gives {m} numbers; {k_all} fitted parameter(s) leave {m - k_all} to check "
            "them, so only a full FRF can confirm the explanation"
        )
    else:
        remaining = [
            f"{g.channel}: {g.kind}, {g.gap_db:.2f} dB RMS in {g.band_hz[0]:.0f}-{g.band_hz[1]:.0f} Hz"
            for g in final
            if g.kind != "none"
        ]
    explained = current_chi2 / m < 1.0 + 5.0 * math.sqrt(2.0 / m)
    if not steps:
        verdict = (
            "no significant discrepancy: the model explains the measurement to within its noise"
            if explained
            else "no effect in the library explains the discrepancy significantly; it remains unexplained"
        )
    else:
        verdict = (
            f"named {', '.join(named)}; gap {steps[0].gap_before_db:.2f} dB -> {steps[-1].gap_after_db:.2f} dB RMS; "
            + (
                "the data are now explained to within their noise"
                if explained
                else "a discrepancy remains that no further effect explains significantly"
            )
        )
    return Diagnosis(case, target, initial, steps, final, updated, ties, verdict, remaining, current_chi2 / m, nfev)


# --- show ------------------------------------------------------------------------------------


def updated_case_text(result: Diagnosis, original_path: str, out_path: Path) -> str:
    """TOML of a case that ``extends`` the original and adds the named effects at fitted values."""
    rel = Path(os.path.relpath(Path(original_path).resolve(), out_path.parent.resolve())).as_posix()

    def q(text: str) -> str:  # a TOML basic string: JSON's escapes are valid TOML escapes
        return json.dumps(text, ensure_ascii=False)

    named = ", ".join(result.named) or "no effect"
    lines = [
        f"title = {q(result.case.title + ' + ' + named + ' (xtalk diagnose)')}",
        f"description = {q('Fitted by xtalk diagnose to ' + result.target.source + '.')}",
        f"extends = {q(rel)}",
        "",
    ]
    for eid in result.named:
        lines.append(f"[effects.{eid}]")
        for name, p in fx.LIBRARY[eid].params.items():
            key = f"effects.{eid}.{name}"
            value = result.updated.values[key].si if key in result.updated.values else p.default
            src = f"fitted by xtalk diagnose to {result.target.source}" if p.fit else "effect default (not fitted)"
            lines.append(f"{name} = {{ value = {value:.8g}, unit = {q(p.unit)}, source = {q(src)} }}")
        lines.append("")
    return "\n".join(lines)


def summary(result: Diagnosis, updated_path: str | None = None) -> dict:
    """The ``--json`` contract of ``xtalk diagnose``."""
    return {
        "case": result.case.name,
        "measured": result.target.source,
        "named": result.named,
        "steps": [
            {
                "effect": s.effect,
                "parameters": s.parameters,
                "gap_before_db": s.gap_before_db,
                "gap_after_db": s.gap_after_db,
                "delta_bic": s.delta_bic,
                "ambiguous_with": s.ambiguous,
            }
            for s in result.steps
        ],
        "gap_before_db": result.gap_before_db,
        "gap_after_db": result.gap_after_db,
        "gap_before_hz": gap_hz(result.case, result.target),
        "gap_after_hz": gap_hz(result.updated, result.target),
        "ambiguous": result.ambiguous,
        "updated_case": updated_path,
        "verdict": result.verdict,
        "remaining": result.remaining,
        "noise_estimate": result.target.noise,
        "chi2_per_point": result.chi2_per_point,
        "model_evaluations": result.nfev,
        "initial": [
            {"channel": g.channel, "gap_db": g.gap_db, "band_hz": list(g.band_hz), "kind": g.kind, "peaks": g.peaks}
            for g in result.initial
        ],
    }


@dataclass(frozen=True)
class Overlay:
    """Measured, original and updated responses on common axes, for overlay figures.

    Attributes
    ----------
    channels : tuple of (str, str)
        (output, input) per channel.
    omega : numpy.ndarray
        Frequencies [rad/s] (the measurement's, or the case's grid for a peak table).
    measured : numpy.ndarray or None
        Measured FRF (n_omega, n_channels) [output unit / V]; None for a peak table.
    original, updated : numpy.ndarray
        Model FRF before and after the named effects (n_omega, n_channels) [output unit / V].
    peak_freq_hz, peak_accel : numpy.ndarray
        Measured peaks for a peak table [Hz, m/s^2] (empty for an FRF).
    drive : float
        Drive level to scale FRFs to accelerations for a peak table [V] (1 for an FRF).
    """

    channels: tuple[tuple[str, str], ...]
    omega: np.ndarray
    measured: np.ndarray | None
    original: np.ndarray
    updated: np.ndarray
    peak_freq_hz: np.ndarray
    peak_accel: np.ndarray
    drive: float


def overlay(result: Diagnosis) -> Overlay:
    """Responses of the original and updated model next to the measurement."""
    from .frequency import grid

    t = result.target
    if t.kind == "frf":
        return Overlay(
            t.channels,
            t.omega,
            t.response,
            model_response(result.case, t),
            model_response(result.updated, t),
            t.peak_freq_hz,
            t.peak_accel,
            1.0,
        )
    w = grid(result.case)
    probe = Target(
        "frf",
        t.channels,
        w,
        np.ones((w.size, len(t.channels))),
        False,
        np.ones((w.size, len(t.channels))),
        t.peak_freq_hz,
        t.peak_accel,
        t.drive,
        t.source,
        t.noise,
    )
    return Overlay(
        t.channels,
        w,
        None,
        model_response(result.case, probe),
        model_response(result.updated, probe),
        t.peak_freq_hz,
        t.peak_accel,
        t.drive,
    )
