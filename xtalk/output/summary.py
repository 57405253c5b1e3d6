"""Machine-readable summaries of the analyses (the `--json` contracts), shared by CLI and reports."""

from __future__ import annotations

import numpy as np

from ..analysis.frequency import ZERO_REASON, Peak, crosstalk, frf, grid, peaks
from ..analysis.modes import modes
from ..machine import bearing
from ..machine.case import Case
from ..machine.convert import as_plant
from ..machine.model import Linear, Plant, linearize, matrices

__all__ = ["PAPER_FORCE_N", "bode", "crosstalk_summary", "info", "modes_summary", "nominal_force", "peak_entry"]

#: The force the paper quotes for e_d = 0.02 V (§5.1) [N].
PAPER_FORCE_N = 1328.0


def nominal_force(model: Case | Plant) -> float:
    """Blocked-coil force of the horizontal driver at the drive level [N].

    Voltage amplifier: Gamma A_m e_d / R (the coil force at zero velocity, and also at the
    electro-mechanical series resonance where back-EMF and inductive drop cancel). Current
    amplifier: Gamma G_i e_d.

    Parameters
    ----------
    model : Case or Plant
        The case, or its assembled plant.

    Returns
    -------
    float
        The force [N].

    """
    case = model.case if isinstance(model, Plant) else model
    if not isinstance(case, Case):
        raise TypeError(f"nominal_force: got {type(model).__name__}; expected a Case or a Plant.")
    gamma, e_d = case["coil_h.force_factor"], case["drive.level"]
    if case.get("amplifier.mode") == "voltage":
        return gamma * case["amplifier.gain"] * e_d / case["coil_h.resistance"]
    return gamma * case["amplifier.transconductance"] * e_d


def info(model: Case | Plant) -> dict:
    """Derived quantities and the parameter table of a case.

    Parameters
    ----------
    model : Case or Plant
        The case, or its assembled plant.

    Returns
    -------
    dict
        The ``xtalk info --json`` contract.

    """
    plant = as_plant(model, "info")
    case = model if isinstance(model, Case) else plant.case
    k, _ = matrices(plant)
    h0 = plant.h0
    theta = 2
    return {
        "case": case.name,
        "title": case.title,
        "chain": list(case.chain),
        "film": {
            "h0_m": h0,
            "stiffness_N_per_m": float(bearing.stiffness(plant.pad, h0)),
            "pressure_ratio": float(bearing.pressure_ratio(plant.pad, h0)),
            "load_N": float(bearing.load(plant.pad, h0)),
            "beta": float(bearing.beta(plant.pad, h0)),
            "effective_area_m2": float(plant.pad.effective_area),
        },
        "nominal_force_N": nominal_force(case),
        "nominal_force_convention": "blocked-coil force Gamma*A_m*e_d/R of the horizontal driver",
        "paper_force_N": PAPER_FORCE_N,
        "pitch_stiffness_N_m_per_rad": float(k[theta, theta]),
        "moving_mass_h_kg": float(plant.mass[0, 0] + plant.mass[3, 3]),
        "parameters": {
            key: {"value": v.si, "unit": v.unit, "source": v.source, "file": v.file} for key, v in case.values.items()
        },
    }


def peak_entry(p: Peak) -> dict:
    """One channel of a ``peaks`` table in JSON: frequency and amplitude, or null with the reason.

    A structurally zero channel keeps the keys ``freq_hz`` and ``accel_mps2`` (as null), so
    readers of the numbers do not break, and says why: ``"zero_by_symmetry": true`` and
    ``"reason": "no coupling: zero by symmetry"``.

    Parameters
    ----------
    p : Peak
        The channel's peak (:func:`xtalk.analysis.frequency.peaks`).

    """
    if p.zero_by_symmetry:
        return {"freq_hz": None, "accel_mps2": None, "zero_by_symmetry": True, "reason": ZERO_REASON}
    return {"freq_hz": p.freq_hz, "accel_mps2": p.amplitude, "zero_by_symmetry": False}


def _on_grid(model: Case | Plant, what: str) -> tuple[Case, Linear, np.ndarray, np.ndarray]:
    """The case, its linear model, the analysis grid [rad/s] and the FRF on it."""
    plant = as_plant(model, what)
    case = model if isinstance(model, Case) else plant.case
    lin = linearize(plant)
    omega = grid(case)
    return case, lin, omega, frf(lin, omega)


def bode(model: Case | Plant) -> tuple[dict, dict]:
    """Peak table under horizontal drive (and vertical drive) plus the arrays to plot.

    Parameters
    ----------
    model : Case or Plant
        The case, or its assembled plant.

    Returns
    -------
    (dict, dict)
        The ``xtalk bode --json`` contract, and the arrays the figures need.

    """
    case, lin, omega, h = _on_grid(model, "bode")
    e_d = case["drive.level"]
    pk = peaks(lin, omega, e_d, "e_h", response=h)
    pv = peaks(lin, omega, e_d, "e_v", response=h)

    def table(result):
        return {n: peak_entry(p) for n, p in result.items()}

    data = {
        "case": case.name,
        "drive_V": e_d,
        "peaks": table(pk),
        "peaks_vertical_drive": table(pv),
        "band_hz": [float(omega[0] / (2 * np.pi)), float(omega[-1] / (2 * np.pi))],
    }
    return data, {"lin": lin, "omega": omega, "response": h, "peaks": pk, "peaks_v": pv}


def crosstalk_summary(model: Case | Plant) -> tuple[dict, dict]:
    """Worst cross-axis ratio of both drive axes and the bands above the limit.

    Parameters
    ----------
    model : Case or Plant
        The case, or its assembled plant.

    Returns
    -------
    (dict, dict)
        The ``xtalk crosstalk --json`` contract, and the results the figures need.

    """
    case, lin, omega, h = _on_grid(model, "crosstalk_summary")
    limit = case["analysis.crosstalk_limit"]
    ch = crosstalk(lin, omega, limit, "e_h", response=h)
    cv = crosstalk(lin, omega, limit, "e_v", response=h)
    f = omega / (2 * np.pi)

    def part(ct):
        if ct.zero_by_symmetry:  # the same keys, null: its "worst ratio" would be rounding noise
            return {
                "peak_ratio": None,
                "peak_ratio_freq_hz": None,
                "peak_transfer_mps2_per_V": None,
                "exceeds_limit_hz": [],
                "zero_by_symmetry": True,
                "reason": ZERO_REASON,
            }
        k = ct.peak_index
        return {
            "peak_ratio": float(ct.ratio[k]),
            "peak_ratio_freq_hz": float(f[k]),
            "peak_transfer_mps2_per_V": float(np.abs(ct.transfer).max()),
            "exceeds_limit_hz": ct.exceeded_hz,
            "zero_by_symmetry": False,
        }

    data = {"case": case.name, **part(ch), "limit": limit, "vertical_drive": part(cv)}
    return data, {"results": [ch, cv]}


def modes_summary(model: Case | Plant) -> tuple[dict, dict]:
    """Mode table (oscillatory modes sorted by frequency; real poles listed apart).

    Parameters
    ----------
    model : Case or Plant
        The case, or its assembled plant.

    Returns
    -------
    (dict, dict)
        The ``xtalk modes --json`` contract, and the plant and modes the figures need.

    """
    plant = as_plant(model, "modes_summary")
    case = model if isinstance(model, Case) else plant.case
    ms = modes(plant)

    def row(m):
        return {
            "freq_hz": m.freq_hz,
            "damping_ratio": m.damping_ratio,
            "dominant": m.dominant,
            "energy": {k: round(v, 6) for k, v in m.energy.items()},
            "shape": {k: [v.real, v.imag] for k, v in m.shape.items()},
        }

    data = {
        "case": case.name,
        "modes": [row(m) for m in ms if m.oscillatory],
        "overdamped": [row(m) for m in ms if not m.oscillatory],
    }
    return data, {"plant": plant, "modes": ms}
