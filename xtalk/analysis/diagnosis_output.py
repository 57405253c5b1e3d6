"""What a diagnosis shows: the JSON contract, the updated case file, the overlay data.

Pure data out of a :class:`xtalk.analysis.diagnose.Diagnosis`; the figure itself is drawn by
:func:`xtalk.output.plots.diagnosis_figure`.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..machine.case import CASES_DIR
from .discrepancy import gap_hz, model_response
from .fitting import folds

if TYPE_CHECKING:
    from .diagnose import Diagnosis

__all__ = ["Overlay", "overlay", "summary", "updated_case_text"]


def _extends(original_path: str, out_path: Path) -> str:
    """A portable ``extends``: the name of a shipped case, else a path relative to the new file."""
    orig = Path(original_path).resolve()
    if orig.parent == CASES_DIR.resolve():
        return orig.stem
    return Path(os.path.relpath(orig, out_path.resolve().parent)).as_posix()


def updated_case_text(result: Diagnosis, original_path: str, out_path: Path) -> str:
    """TOML of a case that ``extends`` the original and holds every value the diagnosis changed.

    Values set on top of the original file (``--set``) are written too, so the new file alone
    reproduces the diagnosed model.

    Parameters
    ----------
    result : Diagnosis
        The diagnosis; its original and updated case.
    original_path : str
        Path of the original case file, the one the new file ``extends``.
    out_path : Path
        Where the new file will be written (an ``extends`` path is relative to it).

    Returns
    -------
    str
        The TOML text.
    """

    def q(text: str) -> str:  # a TOML basic string: JSON's escapes are valid TOML escapes
        return json.dumps(text, ensure_ascii=False)

    named = ", ".join(result.named) or "no change"
    lines = [
        f"title = {q(result.case.title + ' + ' + named + ' (xtalk diagnose)')}",
        f"description = {q('Fitted by xtalk diagnose to ' + result.target.source + '.')}",
        f"extends = {q(_extends(original_path, out_path))}",
        "",
    ]
    files = set(result.case.chain)
    sections: dict[str, list[str]] = {}
    for key, v in result.updated.values.items():
        if v.file in files or v.file == "xtalk" or (key.count(".") == 1 and key.startswith("effects.")):
            continue
        section, name = key.rsplit(".", 1)
        value = q(v.si) if isinstance(v.si, str) else f"{v.si:.8g}"
        unit = "" if isinstance(v.si, str) else f", unit = {q(v.unit)}"
        sections.setdefault(section, []).append(f"{name} = {{ value = {value}{unit}, source = {q(v.source)} }}")
    for section, entries in sections.items():
        lines += [f"[{section}]", *entries, ""]
    return "\n".join(lines)


def _nan_none(x: float) -> float | None:
    return None if isinstance(x, float) and math.isnan(x) else x


def summary(result: Diagnosis, updated_path: str | None = None) -> dict:
    """The ``--json`` contract of ``xtalk diagnose``.

    Parameters
    ----------
    result : Diagnosis
        The diagnosis.
    updated_path : str, optional
        Path of the updated case file written, reported as ``updated_case`` (None when none).

    Returns
    -------
    dict
        JSON-serialisable summary.
    """
    t = result.target
    return {
        "case": result.case.name,
        "measured": t.source,
        "named": result.named,
        "verdict": result.verdict,
        "verdict_text": result.verdict_text,
        "steps": [
            {
                "effect": s.effect,
                "kind": s.kind,
                "parameters": s.parameters,
                "values_at_step": s.values_at_step,
                "fixed": s.fixed,
                "bounds": {k: list(b) for k, b in s.bounds.items()},
                "at_bound": s.at_bound,
                "plausible": s.plausible,
                "stand_in": s.stand_in,
                "gap_before_db": s.gap_before_db,
                "gap_after_db": s.gap_after_db,
                "holdout_gap_before_db": _nan_none(s.holdout_gap_before_db),
                "holdout_gap_db": _nan_none(s.holdout_gap_db),
                "holdout_gap_full_fit_db": _nan_none(s.holdout_gap_full_db),
                "holdout_informative_folds": list(s.holdout_informative),
                "delta_bic": s.delta_bic,
                "ambiguous_with": s.ambiguous,
                "candidates": s.candidates,  # every candidate of this round: effect, chi2, bic, parameters
            }
            for s in result.steps
        ],
        "gap_before_db": result.gap_before_db,
        "gap_after_db": result.gap_after_db,
        "gap_before_hz": gap_hz(result.case, t),
        "gap_after_hz": gap_hz(result.updated, t),
        "holdout": {"scheme": result.holdout_scheme, "why": result.holdout_why},
        "ambiguous": result.ambiguous,
        "updated_case": updated_path,
        "remaining": result.remaining,
        "noise": {"value": t.noise, "source": t.noise_source, "assumed": t.noise_assumed},
        "noise_estimate": t.noise,
        "chi2_per_point": result.chi2_per_point,
        "candidates": list(result.candidate_ids),
        "left_out": [{"id": e, "reason": why} for e, why in result.left_out.items()],
        "channels_left_out": list(t.left_out),
        "candidate_fits": result.fits,
        "model_evaluations": result.nfev,
        "seconds": result.seconds,
        "initial": [
            {
                "channel": g.channel,
                "gap_db": g.gap_db,
                "band_hz": list(g.band_hz),
                "kind": g.kind,
                "within_noise": g.within_noise,
                "peaks": g.peaks,
            }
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
        Model FRF before and after the named candidates (n_omega, n_channels) [output unit / V].
    peak_freq_hz, peak_accel : numpy.ndarray
        Measured peaks for a peak table [Hz, m/s^2] (empty for an FRF).
    drive : float
        Drive level to scale FRFs to accelerations for a peak table [V] (1 for an FRF).
    has_phase : bool
        Whether the measured phase is meaningful.
    predicted : numpy.ndarray or None
        Held-out prediction (n_omega, n_channels): each point from the fit that did not see it
        [output unit / V]; None without a hold-out.
    holdout_scheme : str
        How the data were split.
    """

    channels: tuple[tuple[str, str], ...]
    omega: np.ndarray
    measured: np.ndarray | None
    original: np.ndarray
    updated: np.ndarray
    peak_freq_hz: np.ndarray
    peak_accel: np.ndarray
    drive: float
    has_phase: bool = False
    predicted: np.ndarray | None = None
    holdout_scheme: str = "none"


def overlay(result: Diagnosis) -> Overlay:
    """Responses of the original and updated model next to the measurement.

    Parameters
    ----------
    result : Diagnosis
        The diagnosis; for a peak table the models are evaluated on the case's frequency grid.

    Returns
    -------
    Overlay
        The responses on common axes.
    """
    from dataclasses import replace

    from .frequency import grid

    t = result.target
    if t.kind == "frf":
        split = folds(t)
        predicted = None
        if result.holdout_cases and split.masks:
            predicted = np.zeros_like(t.response)
            for held, c in zip(split.masks, result.holdout_cases, strict=True):
                predicted = np.where(held, model_response(c, t), predicted)
        return Overlay(
            t.channels,
            t.omega,
            t.response,
            model_response(result.case, t),
            model_response(result.updated, t),
            t.peak_freq_hz,
            t.peak_accel,
            1.0,
            t.has_phase,
            predicted,
            split.scheme,
        )
    w = grid(result.case)
    ones = np.ones((w.size, len(t.channels)))
    probe = replace(t, kind="frf", omega=w, response=ones, weight=ones)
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
