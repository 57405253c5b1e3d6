"""Eigenmodes of the linear model: natural frequency, damping, shape, dominant motion."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..machine.case import Case
from ..machine.convert import as_linear
from ..machine.model import Plant, assemble, linearize

__all__ = ["CATEGORY", "Mode", "damping_ratio", "modes", "table"]

#: What each state's energy counts as when naming a mode's dominant motion.
CATEGORY = {
    "x_t": "horizontal",
    "z_t": "vertical",
    "theta_t": "pitch",
    "x_h": "h_armature",
    "z_v": "v_armature",
    "i_h": "electrical",
    "i_v": "electrical",
}


@dataclass(frozen=True)
class Mode:
    """One eigenmode (one of a complex-conjugate pair, or a real pole).

    Attributes
    ----------
    eigenvalue : complex
        Pole lambda of the linear model [rad/s].
    omega : float
        Undamped natural angular frequency |lambda| [rad/s].
    damping_ratio : float
        -Re(lambda) / |lambda| [1].
    shape : dict
        Complex amplitude of each mechanical coordinate, normalised so the largest kinetic-energy
        coordinate is 1 [m or rad per unit].
    energy : dict
        Share of the mode's kinetic plus magnetic energy by motion category [1].
    dominant : str
        Mechanical motion with the largest kinetic-energy share, or ``electrical`` when the
        coils hold more than 90 % of the energy. (Near an electro-mechanical resonance the
        energy swings between coil inductance and moving mass, so the magnetic share alone
        would mislabel the horizontal drive mode.)
    oscillatory : bool
        False for a real (overdamped) pole.

    """

    eigenvalue: complex
    omega: float
    damping_ratio: float
    shape: dict[str, complex]
    energy: dict[str, float]
    dominant: str
    oscillatory: bool

    @property
    def freq_hz(self) -> float:
        """Undamped natural frequency [Hz]."""
        return self.omega / (2 * np.pi)


def modes(model: Any) -> list[Mode]:
    """Eigenmodes of a model, sorted by natural frequency (one per conjugate pair).

    Parameters
    ----------
    model : Case, Plant, Linear or control.StateSpace
        The model (see :mod:`xtalk.machine.convert`). A linear model or state space has no mass matrix:
        its modes have eigenvalue, frequency and damping, shapes normalised to the largest
        coordinate (states ``q`` with a velocity state ``v_q``), and no energy shares (``energy``
        empty, ``dominant`` ``"unknown"``).

    Returns
    -------
    list of Mode
        Oscillatory modes and real poles, by increasing |lambda|.

    """
    if isinstance(model, (Case, Plant)):
        return _plant_modes(model if isinstance(model, Plant) else assemble(model))
    lin = as_linear(model, "modes")
    values, vectors = np.linalg.eig(lin.A)
    coords = [j for j, s in enumerate(lin.states) if f"v_{s}" in lin.states]
    out = []
    for lam, vec in zip(values, vectors.T, strict=True):
        if lam.imag < 0:
            continue
        q = vec[coords]
        ref = q[int(np.argmax(np.abs(q)))] if q.size and np.any(q != 0) else 1.0
        shape = {lin.states[j]: complex(x / ref) for j, x in zip(coords, q, strict=True)}
        out.append(_mode(lam, shape, {}, "unknown"))
    return sorted(out, key=lambda m: m.omega)


def _mode(lam: complex, shape: dict[str, complex], energy: dict[str, float], dominant: str) -> Mode:
    omega = float(abs(lam))
    return Mode(complex(lam), omega, damping_ratio(lam), shape, energy, dominant, bool(lam.imag > 0))


def damping_ratio(eigenvalue: complex) -> float:
    """Damping ratio of a pole, -Re(lambda) / |lambda| (1 for a pole at the origin).

    Parameters
    ----------
    eigenvalue : complex
        The pole lambda [rad/s].

    Returns
    -------
    float
        zeta [1]; a single-DOF pole -zeta w_n +- j w_n sqrt(1 - zeta^2) gives back zeta.

    """
    omega = abs(eigenvalue)
    return float(-eigenvalue.real / omega) if omega else 1.0


def _plant_modes(plant: Plant) -> list[Mode]:
    lin = linearize(plant)
    values, vectors = np.linalg.eig(lin.A)
    n = plant.n_dof
    m_diag = np.diag(plant.mass)
    out = []
    for lam, vec in zip(values, vectors.T, strict=True):
        if lam.imag < 0:
            continue
        q = vec[:n]
        el = plant.electrical
        kinetic = 0.5 * m_diag * np.abs(lam * q) ** 2
        magnetic = 0.5 * el.inductance * np.abs(vec[2 * n :]) ** 2
        energy: dict[str, float] = {}
        for name, e in zip((*plant.dofs, *el.states), np.concatenate([kinetic, magnetic]), strict=True):
            cat = CATEGORY.get(name, "electrical" if name in el.states else name)
            energy[cat] = energy.get(cat, 0.0) + float(e)
        total = sum(energy.values()) or 1.0
        energy = {k: v / total for k, v in energy.items()}
        ref = q[int(np.argmax(kinetic))] if np.any(kinetic > 0) else 1.0
        shape = {d: complex(x / ref) for d, x in zip(plant.dofs, q, strict=True)}
        mechanical = {k: v for k, v in energy.items() if k != "electrical"}
        dominant = "electrical" if energy.get("electrical", 0.0) > 0.9 else max(mechanical, key=mechanical.get)
        out.append(_mode(lam, shape, energy, dominant))
    return sorted(out, key=lambda m: m.omega)


def table(model: Any):  # -> pandas.DataFrame (pandas is imported only here)
    """The mode table as a pandas DataFrame, one row per mode (oscillatory first, by frequency).

    Parameters
    ----------
    model : Case, Plant, Linear or control.StateSpace
        The model, or a list of :class:`Mode` already computed.

    Returns
    -------
    pandas.DataFrame
        Columns ``freq_hz`` [Hz], ``damping_ratio`` [1], ``dominant``, ``oscillatory``, then one
        ``energy_<category>`` column per motion category (share [1], NaN without a mass matrix).
        Units are in the column names (suffix ``_hz``; ``damping_ratio`` and ``energy_*`` are
        dimensionless); ``df.attrs["units"]`` lists them too.

    """
    import pandas as pd

    ms = list(model) if isinstance(model, list) else modes(model)
    ms = [m for m in ms if m.oscillatory] + [m for m in ms if not m.oscillatory]
    cats = list(dict.fromkeys(k for m in ms for k in m.energy))
    rows = [
        {
            "freq_hz": float(m.freq_hz),
            "damping_ratio": float(m.damping_ratio),
            "dominant": m.dominant,
            "oscillatory": m.oscillatory,
            **{f"energy_{k}": float(m.energy.get(k, float("nan"))) for k in cats},
        }
        for m in ms
    ]
    frame = pd.DataFrame(
        rows, columns=["freq_hz", "damping_ratio", "dominant", "oscillatory", *(f"energy_{k}" for k in cats)]
    )
    frame.index.name = "mode"
    frame.attrs["units"] = {"freq_hz": "Hz", "damping_ratio": "1", **{f"energy_{k}": "1" for k in cats}}
    return frame
