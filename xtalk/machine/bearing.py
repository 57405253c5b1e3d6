"""Capillary-compensated hydrostatic pad: the film load of Eq. (2) and its stiffness.

Pure functions of the pad geometry and the film thickness, after Tsukui et al. (2010),
Eq. (2)-(3), who cite Sasaki et al. (1958) and Yabe (1972). An *opposed pair* is two such films
acting on one guide from both sides; when the guide moves by ``d`` towards one film, that film's
gap becomes ``h0 - d`` and the other's ``h0 + d``. Equations and their linearisation:
docs/physics.md §Film law and §Linearisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["Pad", "beta", "load", "pair_force", "pressure_ratio", "squeeze_damping", "stiffness"]


@dataclass(frozen=True)
class Pad:
    """Geometry and supply of one cylindrical hydrostatic pad (Eq. 2-3 of the paper).

    Attributes
    ----------
    supply_pressure : float or numpy.ndarray
        Supply pressure p_s ahead of the capillary restrictor [Pa].
    outer_radius : float or numpy.ndarray
        Outer radius of the pad land r_o [m].
    inner_radius : float or numpy.ndarray
        Inner radius of the land (recess radius) r_i [m].
    capillary_radius : float or numpy.ndarray
        Radius of the capillary restrictor r_c [m].
    capillary_length : float or numpy.ndarray
        Length of the capillary restrictor l [m].

    """

    supply_pressure: float
    outer_radius: float
    inner_radius: float
    capillary_radius: float
    capillary_length: float

    def __post_init__(self) -> None:
        for name in ("supply_pressure", "outer_radius", "inner_radius", "capillary_radius", "capillary_length"):
            value = getattr(self, name)
            if not np.all(np.isfinite(value)) or np.any(np.asarray(value) <= 0):
                raise ValueError(f"Pad.{name} must be a positive number, got {value!r}")
        if np.any(np.asarray(self.inner_radius) >= self.outer_radius):
            raise ValueError(
                f"Pad.inner_radius ({self.inner_radius!r} m) must be smaller than "
                f"Pad.outer_radius ({self.outer_radius!r} m)"
            )

    @property
    def k_b(self) -> float:
        """Land flow factor K_B = pi / (6 ln(r_o/r_i)) [1]."""
        return np.pi / (6.0 * np.log(self.outer_radius / self.inner_radius))

    @property
    def k_c(self) -> float:
        """Capillary flow factor K_C = pi r_c^4 / (8 l) [m^3]."""
        return np.pi * self.capillary_radius**4 / (8.0 * self.capillary_length)

    @property
    def effective_area(self) -> float:
        """Effective pad area A_e = pi (r_o^2 - r_i^2) / (2 ln(r_o/r_i)) [m^2]."""
        ro, ri = self.outer_radius, self.inner_radius
        return np.pi * (ro**2 - ri**2) / (2.0 * np.log(ro / ri))


def beta(pad: Pad, h: ArrayLike) -> np.ndarray:
    """Ratio of land to capillary conductance, beta = K_B h^3 / K_C [1].

    Parameters
    ----------
    pad : Pad
        Pad and restrictor geometry.
    h : array_like
        Film thickness [m].

    """
    return pad.k_b * np.asarray(h, dtype=float) ** 3 / pad.k_c


def load(pad: Pad, h: ArrayLike) -> np.ndarray:
    """Film load of Eq. (2), W(h) = p_s A_e / (1 + K_B h^3 / K_C) [N].

    Parameters
    ----------
    pad : Pad
        Pad geometry and supply.
    h : array_like
        Film thickness; must be positive [m].

    """
    return pad.supply_pressure * pad.effective_area / (1.0 + beta(pad, h))


def stiffness(pad: Pad, h: ArrayLike) -> np.ndarray:
    """Film stiffness k = -dW/dh = 3 p_s A_e beta / (h (1 + beta)^2) [N/m].

    Parameters
    ----------
    pad : Pad
        Pad and restrictor geometry.
    h : array_like
        Film thickness [m].

    """
    h = np.asarray(h, dtype=float)
    b = beta(pad, h)
    return 3.0 * pad.supply_pressure * pad.effective_area * b / (h * (1.0 + b) ** 2)


def pressure_ratio(pad: Pad, h: ArrayLike) -> np.ndarray:
    """Recess to supply pressure ratio p_r / p_s = 1 / (1 + beta) [1].

    Parameters
    ----------
    pad : Pad
        Pad and restrictor geometry.
    h : array_like
        Film thickness [m].

    """
    return 1.0 / (1.0 + beta(pad, h))


def pair_force(pad: Pad, h0: float, d: ArrayLike) -> np.ndarray:
    """Net restoring force of an opposed pair when the guide moves by d [N].

    The film whose gap closes (``h0 - d``) pushes the guide back; the opposite film (``h0 + d``)
    pushes it the other way, less hard, so the net force on the guide is ``W(h0 + d) - W(h0 - d)``,
    which is ``-2 k(h0) d`` for small ``d``.

    Parameters
    ----------
    pad : Pad
        Pad and restrictor geometry.
    h0 : float
        Film thickness of both films at rest [m].
    d : array_like
        Closing displacement of the pair [m].

    """
    d = np.asarray(d, dtype=float)
    return load(pad, h0 + d) - load(pad, h0 - d)


def squeeze_damping(pad: Pad, h: ArrayLike, viscosity: float) -> np.ndarray:
    """Squeeze-film damping coefficient of one capillary-fed recessed pad [N*s/m].

    Radial Reynolds equation on the land with the recess at uniform pressure, whose perturbation
    drains through the capillary (conductance ratio beta):
    c = 3 pi mu / (2 h^3) [ (r_o^4 - r_i^4) - 2 (r_o^2 - r_i^2) A_e / (pi (1 + beta)) ].
    beta -> infinity (no capillary flow) gives the closed recess, 3 pi mu (r_o^4 - r_i^4)/(2 h^3);
    beta -> 0 (recess held at p_s) the plain annulus.

    Parameters
    ----------
    pad : Pad
        Pad geometry.
    h : array_like
        Film thickness [m].
    viscosity : float
        Dynamic viscosity of the oil [Pa*s].
    """
    h = np.asarray(h, dtype=float)
    ro, ri = pad.outer_radius, pad.inner_radius
    bracket = (ro**4 - ri**4) - 2 * (ro**2 - ri**2) * pad.effective_area / (np.pi * (1.0 + beta(pad, h)))
    return 3 * np.pi * viscosity / (2 * h**3) * bracket
