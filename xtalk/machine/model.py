"""The planar electro-mechanical model: one assembly, its nonlinear right-hand side, its linearisation.

The linearisation is about equal film gaps h0.

Degrees of freedom (docs/physics.md §Coordinates and degrees of freedom): table translation
``x_t`` and ``z_t`` and pitch ``theta_t`` about its mass centre, horizontal armature ``x_h``
(guided), vertical armature with the base-bearing housing ``z_v``; plus the two coil currents.
A point of the table at body coordinates (X, Z) moves by ``(x_t - Z theta_t, z_t + X theta_t)``
(small rotations; theta positive from x to z).

Every connection is written once as a row vector ``g`` that maps the generalised coordinates to
the connection's closing displacement ``d = g q``. The nonlinear force of an oil-film pair is
``W(h0 + d) - W(h0 - d)`` (Eq. 2), its tangent ``-2 k(h0) d``; both the right-hand side and
the matrices below are built from the same rows, so they cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from . import bearing
from .case import Case

if TYPE_CHECKING:  # control is slow to import; only statespace() needs it
    import control

__all__ = [
    "DOFS",
    "DOF_UNITS",
    "INPUTS",
    "Connection",
    "Electrical",
    "Linear",
    "Plant",
    "assemble",
    "gaps",
    "generalised_forces",
    "jacobian_fd",
    "linearize",
    "matrices",
    "pad",
    "rhs",
    "rhs_many",
    "statespace",
]

DOFS = ("x_t", "z_t", "theta_t", "x_h", "z_v")
DOF_UNITS = ("m", "m", "rad", "m", "m")
INPUTS = ("e_h", "e_v")


@dataclass(frozen=True)
class Connection:
    """A linear spring-damper between bodies, or an opposed oil-film pair.

    Attributes
    ----------
    name : str
        Name of the connection.
    g : numpy.ndarray
        Row mapping the generalised coordinates to the closing displacement [m per unit DOF].
    stiffness : float
        Tangent stiffness at the equilibrium; for a film pair k(h0 - d0) + k(h0 + d0) [N/m].
    damping : float
        Viscous damping; for a film pair, that of both films [N*s/m].
    film : bool
        True for an opposed film pair whose force follows Eq. (2) in the nonlinear model.
    """

    name: str
    g: np.ndarray
    stiffness: float
    damping: float
    film: bool


@dataclass(frozen=True)
class Electrical:
    """The linear electrical part: coil circuits and amplifiers, ``z' = A z + V v + B e``.

    Attributes
    ----------
    states : tuple of str
        Names of the electrical states (coil currents first: ``i_h``, ``i_v``).
    A : numpy.ndarray
        State matrix [1/s].
    V : numpy.ndarray
        Coupling from the mechanical velocities (back-EMF) [A/m or V/m per state unit].
    B : numpy.ndarray
        Input matrix from the drive signals e [state unit per V per s].
    F : numpy.ndarray
        Generalised force of each electrical state on the coordinates (n_dof x n_elec) [N/A].
    inductance : numpy.ndarray
        Inductance of each current state for the magnetic energy, 0 for other states [H].
    """

    states: tuple[str, ...]
    A: np.ndarray
    V: np.ndarray
    B: np.ndarray
    F: np.ndarray
    inductance: np.ndarray


@dataclass(frozen=True)
class Plant:
    """Assembled model of one case; pure data, evaluated by functions of this module.

    Attributes
    ----------
    case : Case
        The case it was built from (after parameter effects).
    dofs : tuple of str
        Names of the mechanical coordinates (the five of docs/physics.md §Coordinates and degrees of freedom, plus any an effect adds).
    mass : numpy.ndarray
        Mass matrix of the generalised coordinates [kg, kg*m^2].
    connections : tuple of Connection
        Films, suspensions, mounts and effect connections.
    pad : bearing.Pad
        Pad geometry of every film.
    h0 : float
        Initial film thickness [m].
    electrical : Electrical
        Coil circuits and amplifiers.
    force_factor : numpy.ndarray
        Gamma of the horizontal and vertical coils [T*m].
    sensors : dict
        Output name -> row mapping coordinates to the sensor's displacement [m per unit DOF].
    preload : numpy.ndarray
        Constant external generalised force (gravity preload effect) [N, N*m].
    q0 : numpy.ndarray
        Static equilibrium of the coordinates under the preload (zero without it) [m, rad].
    effects : tuple of str
        Active effects, in the order they were applied.
    """

    case: Case
    dofs: tuple[str, ...]
    mass: np.ndarray
    connections: tuple[Connection, ...]
    pad: bearing.Pad
    h0: float
    electrical: Electrical
    force_factor: np.ndarray
    sensors: dict[str, np.ndarray]
    preload: np.ndarray
    q0: np.ndarray
    effects: tuple[str, ...] = ()
    # stacked copies of the connections, so the nonlinear right-hand side is a few matrix products
    rows: np.ndarray = field(init=False, repr=False)
    stiffness: np.ndarray = field(init=False, repr=False)
    damping: np.ndarray = field(init=False, repr=False)
    is_film: np.ndarray = field(init=False, repr=False)
    mass_inv: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "rows", np.array([c.g for c in self.connections]))
        object.__setattr__(self, "stiffness", np.array([c.stiffness for c in self.connections]))
        object.__setattr__(self, "damping", np.array([c.damping for c in self.connections]))
        object.__setattr__(self, "is_film", np.array([c.film for c in self.connections]))
        object.__setattr__(self, "mass_inv", np.linalg.inv(self.mass))

    @property
    def n_dof(self) -> int:
        """Number of mechanical degrees of freedom [1]."""
        return self.mass.shape[0]

    @property
    def states(self) -> tuple[str, ...]:
        """State names: coordinates, their velocities, electrical states."""
        return (*self.dofs, *(f"v_{d}" for d in self.dofs), *self.electrical.states)

    @property
    def films(self) -> tuple[Connection, ...]:
        """The opposed oil-film pairs."""
        return tuple(c for c in self.connections if c.film)

    @property
    def film_rows(self) -> np.ndarray:
        """Rows of the film pairs stacked (n_film x n_dof) [m per unit DOF]."""
        return np.array([c.g for c in self.films])

    @property
    def x0(self) -> np.ndarray:
        """Equilibrium state (coordinates q0, zero velocities and currents)."""
        return np.concatenate([self.q0, np.zeros(self.n_dof + len(self.electrical.states))])

    def dof(self, name: str) -> int:
        """Index of a mechanical coordinate.

        Parameters
        ----------
        name : str
            Coordinate name, e.g. ``theta_t``.

        """
        return self.dofs.index(name)


def pad(case: Case) -> bearing.Pad:
    """The pad geometry of a case.

    Parameters
    ----------
    case : Case
        The case.

    """
    return bearing.Pad(
        supply_pressure=case["bearing.supply_pressure"],
        outer_radius=case["bearing.outer_radius"],
        inner_radius=case["bearing.inner_radius"],
        capillary_radius=case["bearing.capillary_radius"],
        capillary_length=case["bearing.capillary_length"],
    )


@dataclass
class _Builder:
    """The plant under construction; effects edit it (rows as {dof: coefficient} dicts)."""

    case: Case
    pad: bearing.Pad
    h0: float
    dofs: list[str]
    masses: list[float]
    connections: list[dict]
    sensors: dict[str, dict[str, float]]
    forces: dict[str, float] = field(default_factory=dict)
    amplifier_bandwidth: float | None = None
    eddy: tuple[float, float] | None = None
    squeeze_viscosity: float | None = None

    def add_dof(self, name: str, mass: float) -> None:
        self.dofs.append(name)
        self.masses.append(mass)

    def add_connection(
        self, name: str, g: dict[str, float], stiffness: float, damping: float, film: bool = False, x: float = 0.0
    ) -> None:
        self.connections.append(
            {"name": name, "g": dict(g), "stiffness": stiffness, "damping": damping, "film": film, "x": x}
        )

    def row(self, entries: dict[str, float]) -> np.ndarray:
        row = np.zeros(len(self.dofs))
        for name, value in entries.items():
            row[self.dofs.index(name)] = value
        return row


def _electrical(b: _Builder, dofs: tuple[str, ...]) -> tuple[Electrical, np.ndarray]:
    """Coil circuits (Eq. 5-7) with the amplifier and eddy-current options."""
    c = b.case
    gam = np.array([c["coil_h.force_factor"], c["coil_v.force_factor"]])
    ind = np.array([c["coil_h.inductance"], c["coil_v.inductance"]])
    res = np.array([c["coil_h.resistance"], c["coil_v.resistance"]])
    coil = np.zeros((2, len(dofs)))
    coil[0, dofs.index("x_h")] = coil[1, dofs.index("z_v")] = 1.0
    names = ["i_h", "i_v"]
    if b.eddy is not None and c.get("amplifier.mode") == "voltage":
        names += ["i2_h", "i2_v"]
    if b.amplifier_bandwidth is not None:
        names += ["u_h", "u_v"]
    ne = len(names)
    a = np.zeros((ne, ne))
    v = np.zeros((ne, len(dofs)))
    bm = np.zeros((ne, 2))
    f = np.zeros((len(dofs), ne))
    f[:, :2] = coil.T * gam
    weights = np.zeros(ne)
    weights[:2] = ind
    if c.get("amplifier.mode") == "current":
        if b.eddy is not None:
            raise InputError(
                f"{c.chain[-1]}: effects.coil_eddy_inductance has no effect with amplifier.mode = current (the current "
                "loop sets the coil current whatever the coil impedance); expected amplifier.mode = voltage or no "
                "[effects.coil_eddy_inductance]."
            )
        # a current loop of bandwidth w_c forces i -> G_i e and rejects back-EMF; a finite amplifier
        # bandwidth is a second lag in series: r' = w_a (G_i e - r), i' = w_c (r - i)
        w_c = 2 * np.pi * c["amplifier.current_bandwidth"]
        g_i = c["amplifier.transconductance"]
        a[:2, :2] = -w_c * np.eye(2)
        if b.amplifier_bandwidth is None:
            bm[:2, :] = w_c * g_i * np.eye(2)
        else:
            k = names.index("u_h")
            a[:2, k : k + 2] = w_c * np.eye(2)
            a[k : k + 2, k : k + 2] = -b.amplifier_bandwidth * np.eye(2)
            bm[k : k + 2, :] = b.amplifier_bandwidth * g_i * np.eye(2)
        return Electrical(tuple(names), a, v, bm, f, weights), gam
    # voltage drive: L di/dt = u - R i - Gamma xdot (- R2 (i - i2) with the eddy branch)
    a[:2, :2] = np.diag(-res / ind)
    v[:2] = -(coil.T * (gam / ind)).T
    if b.eddy is not None:
        l2, r2 = b.eddy
        a[:2, :2] += np.diag(-r2 / ind)
        a[:2, 2:4] = np.diag(r2 / ind)
        a[2:4, :2] = np.eye(2) * r2 / l2
        a[2:4, 2:4] = -np.eye(2) * r2 / l2
        weights[2:4] = l2
    gain = c["amplifier.gain"]
    if b.amplifier_bandwidth is not None:
        k = names.index("u_h")
        w_a = b.amplifier_bandwidth
        a[:2, k : k + 2] = np.diag(1 / ind)
        a[k : k + 2, k : k + 2] = -w_a * np.eye(2)
        bm[k : k + 2, :] = w_a * gain * np.eye(2)
    else:
        bm[:2, :] = np.diag(gain / ind)
    return Electrical(tuple(names), a, v, bm, f, weights), gam


def assemble(case: Case) -> Plant:
    """Build the plant of a case (bodies, connections, coils, sensors), applying its effects.

    Parameters
    ----------
    case : Case
        The case.

    """
    from . import effects as fx

    active = case.effects
    overrides: dict[str, float] = {}
    for eid, params in active.items():
        effect = fx.LIBRARY[eid]
        if effect.overrides is not None:
            overrides.update(effect.overrides(case, params))
    if overrides:
        case = case.with_values(overrides, source="effect", record=False)
    p = pad(case)
    h0 = case["bearing.h0"]
    c_pair = 2.0 * case["bearing.damping"]
    m_t = case["table.mass"] + case["table.balance_mass"]
    z_s = case["geometry.force_height"] + case["geometry.force_line_shift"]
    b_s = case["geometry.side_pad_half_span"]
    x_b, a = case["geometry.base_pad_offset"], case["geometry.base_pad_half_span"]
    z_top, x_e = case["table.top_height"], case["table.half_length"]
    b = _Builder(
        case,
        p,
        h0,
        list(DOFS),
        [m_t, m_t, case["table.inertia"], case["h_armature.mass"], case["v_armature.mass"]],
        [],
        {},
    )
    b.add_connection("side_upper", {"x_t": 1, "theta_t": -(z_s + b_s), "x_h": -1}, 0.0, c_pair, True)
    b.add_connection("side_lower", {"x_t": 1, "theta_t": -(z_s - b_s), "x_h": -1}, 0.0, c_pair, True)
    b.add_connection("base_left", {"z_t": 1, "theta_t": x_b - a, "z_v": -1}, 0.0, c_pair, True, x=x_b - a)
    b.add_connection("base_right", {"z_t": 1, "theta_t": x_b + a, "z_v": -1}, 0.0, c_pair, True, x=x_b + a)
    b.add_connection(
        "h_suspension", {"x_h": 1}, case["h_armature.suspension_stiffness"], case["h_armature.suspension_damping"]
    )
    b.add_connection("mounts", {"z_v": 1}, case["v_armature.mount_stiffness"], case["v_armature.mount_damping"])
    b.sensors = {"a_h_center": {"x_t": 1, "theta_t": -z_top}, "a_v_edge": {"z_t": 1, "theta_t": x_e}}
    for eid, params in active.items():
        effect = fx.LIBRARY[eid]
        if effect.apply is not None:
            effect.apply(b, params)
    dofs = tuple(b.dofs)
    elec, gam = _electrical(b, dofs)
    rows = [b.row(c["g"]) for c in b.connections]
    preload = b.row(b.forces)
    q0 = _equilibrium(case, p, h0, rows, b.connections, preload)
    # tangent stiffness (and squeeze damping) of every film at its equilibrium gaps, in one call
    film_idx = [j for j, c in enumerate(b.connections) if c["film"]]
    d0 = np.array([rows[j] @ q0 for j in film_idx])
    k_film = bearing.stiffness(p, h0 - d0) + bearing.stiffness(p, h0 + d0)
    c_film = np.zeros_like(d0)
    if b.squeeze_viscosity is not None:
        c_film = bearing.squeeze_damping(p, h0 - d0, b.squeeze_viscosity) + bearing.squeeze_damping(
            p, h0 + d0, b.squeeze_viscosity
        )
    stiff = [c["stiffness"] for c in b.connections]
    damp = [c["damping"] for c in b.connections]
    for n, j in enumerate(film_idx):
        stiff[j], damp[j] = float(k_film[n]), damp[j] + float(c_film[n])
    connections = [
        Connection(c["name"], g, k, cd, c["film"]) for c, g, k, cd in zip(b.connections, rows, stiff, damp, strict=True)
    ]
    return Plant(
        case=case,
        dofs=dofs,
        mass=np.diag(b.masses),
        connections=tuple(connections),
        pad=p,
        h0=h0,
        electrical=elec,
        force_factor=gam,
        sensors={name: b.row(r) for name, r in b.sensors.items()},
        preload=preload,
        q0=q0,
        effects=tuple(active),
    )


def _equilibrium(
    case: Case, p: bearing.Pad, h0: float, rows: list[np.ndarray], conns: list[dict], preload: np.ndarray
) -> np.ndarray:
    """Static equilibrium under a constant load, by Newton on the film and spring forces [m, rad]."""
    q = np.zeros(len(rows[0]))
    if not np.any(preload):
        return q
    g = np.array(rows)
    film = np.array([c["film"] for c in conns])
    k_lin = np.array([c["stiffness"] for c in conns])
    b0 = float(bearing.beta(p, h0))
    capacity = 2 * p.supply_pressure * p.effective_area * 8 * b0 / (1 + 8 * b0)  # two pairs, one film closed
    refused = InputError(
        f"{case.chain[-1]}: effects.gravity_preload.load = {-preload.sum():.4g} N closes a base film; the two "
        f"base pairs carry at most about {capacity:.4g} N; expected a smaller load."
    )
    scale = np.max(np.abs(preload))
    for _ in range(100):
        d = g @ q
        force = np.where(film, 0.0, -k_lin * d)
        force[film] = bearing.pair_force(p, h0, d[film])
        residual = g.T @ force + preload
        if np.max(np.abs(residual)) < 1e-10 * scale:
            return q
        tangent = np.where(film, 0.0, k_lin)
        tangent[film] = bearing.stiffness(p, h0 - d[film]) + bearing.stiffness(p, h0 + d[film])
        step = np.linalg.lstsq(g.T @ (tangent[:, None] * g), residual, rcond=None)[0]
        # keep Newton inside the films: halve a step that would close one
        for _ in range(60):
            if np.max(np.abs(g[film] @ (q + step))) < 0.999 * h0:
                break
            step = step / 2
        else:
            raise refused
        q = q + step
    raise refused


def _split(plant: Plant, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = plant.n_dof
    return x[:n], x[n : 2 * n], x[2 * n :]


def generalised_forces(plant: Plant, q: np.ndarray, v: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Nonlinear generalised forces of films, springs, coils and preload [N, N*m].

    Parameters
    ----------
    plant : Plant
        The plant.
    q : numpy.ndarray
        Generalised coordinates [m, rad].
    v : numpy.ndarray
        Their velocities [m/s, rad/s].
    z : numpy.ndarray
        Electrical states (coil currents first) [A].

    """
    d, d_dot = plant.rows @ q, plant.rows @ v
    spring = -plant.stiffness * d
    spring[plant.is_film] = bearing.pair_force(plant.pad, plant.h0, d[plant.is_film])
    return plant.rows.T @ (spring - plant.damping * d_dot) + plant.electrical.F @ z + plant.preload


def rhs(plant: Plant, x: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Nonlinear state derivative for drive signals ``e = (e_h, e_v)`` [V].

    The films keep their full Eq. (2) load; rotations are small (linear kinematics), which at
    film gaps of tens of micrometres is exact to far below the film nonlinearity. The rest state
    is :attr:`Plant.x0` (zero unless a preload shifts it).

    Parameters
    ----------
    plant : Plant
        The plant.
    x : numpy.ndarray
        State: coordinates, velocities, electrical states [state units].
    e : numpy.ndarray
        Drive signals (e_h, e_v) [V].

    """
    q, v, z = _split(plant, x)
    acc = plant.mass_inv @ generalised_forces(plant, q, v, z)
    el = plant.electrical
    return np.concatenate([v, acc, el.A @ z + el.V @ v + el.B @ e])


def gaps(plant: Plant, q: np.ndarray) -> dict[str, tuple[float, float]]:
    """Both film gaps (closing side, opening side) of every film pair at coordinates q [m].

    Parameters
    ----------
    plant : Plant
        The plant.
    q : numpy.ndarray
        Generalised coordinates [m, rad].

    """
    return {c.name: (plant.h0 - c.g @ q, plant.h0 + c.g @ q) for c in plant.films}


def matrices(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """Tangent stiffness K and damping C of the mechanical coordinates about the equilibrium q0.

    Parameters
    ----------
    plant : Plant
        The plant.

    """
    k = (plant.rows.T * plant.stiffness) @ plant.rows
    c = (plant.rows.T * plant.damping) @ plant.rows
    return k, c


@dataclass(frozen=True)
class Linear:
    """Linear state-space model ``x' = A x + B e``, ``y = C x + D e`` with named signals.

    States and outputs are deviations from the equilibrium :attr:`Plant.x0`.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        State-space matrices (SI units).
    states, inputs, outputs : tuple of str
        Signal names.
    output_units : tuple of str
        Unit of each output.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    output_units: tuple[str, ...]

    def output(self, name: str) -> int:
        """Index of a named output.

        Parameters
        ----------
        name : str
            Output name.

        """
        return self.outputs.index(name)

    def input(self, name: str) -> int:
        """Index of a named input.

        Parameters
        ----------
        name : str
            Input name.

        """
        return self.inputs.index(name)


def linearize(plant: Plant) -> Linear:
    """Linearise the plant about its equilibrium (equal film gaps h0 unless preloaded).

    Parameters
    ----------
    plant : Plant
        The plant (:func:`assemble`).

    """
    n = plant.n_dof
    el = plant.electrical
    ne = len(el.states)
    nx = 2 * n + ne
    k, c = matrices(plant)
    minv = plant.mass_inv
    a = np.zeros((nx, nx))
    b = np.zeros((nx, 2))
    a[:n, n : 2 * n] = np.eye(n)
    a[n : 2 * n, :n] = -minv @ k
    a[n : 2 * n, n : 2 * n] = -minv @ c
    a[n : 2 * n, 2 * n :] = minv @ el.F
    a[2 * n :, n : 2 * n] = el.V
    a[2 * n :, 2 * n :] = el.A
    b[2 * n :, :] = el.B
    rows, dee, names, units = [], [], [], []
    for name, s in plant.sensors.items():
        rows.append(s @ a[n : 2 * n])
        dee.append(s @ b[n : 2 * n])
        names.append(name)
        units.append("m/s^2")
    for j, axis in enumerate("hv"):
        cur = np.zeros(nx)
        cur[2 * n + j] = 1.0
        rows += [cur, plant.force_factor[j] * cur]
        dee += [np.zeros(2), np.zeros(2)]
        names += [f"i_{axis}", f"f_{axis}"]
        units += ["A", "N"]
    for film in plant.films:
        row = np.zeros(nx)
        row[:n] = film.g
        rows.append(row)
        dee.append(np.zeros(2))
        names.append(f"d_{film.name}")
        units.append("m")
    return Linear(a, b, np.array(rows), np.array(dee), plant.states, INPUTS, tuple(names), tuple(units))


def jacobian_fd(plant: Plant, step: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Central finite-difference Jacobians (A, B) of :func:`rhs` about the equilibrium.

    Coordinates and velocities are perturbed by ``step`` times h0 (gap changes stay well inside
    the films), electrical states by ``step`` [1].

    Parameters
    ----------
    plant : Plant
        The plant.
    step : float
        Relative perturbation [1].

    """
    nx = len(plant.states)
    scale = np.full(nx, plant.h0)
    scale[2 * plant.n_dof :] = 1.0
    x0, e0 = plant.x0, np.zeros(2)
    a = np.zeros((nx, nx))
    for j in range(nx):
        dx = np.zeros(nx)
        dx[j] = step * scale[j]
        a[:, j] = (rhs(plant, x0 + dx, e0) - rhs(plant, x0 - dx, e0)) / (2 * dx[j])
    b = np.zeros((nx, 2))
    for j in range(2):
        de = np.zeros(2)
        de[j] = 1e-3
        b[:, j] = (rhs(plant, x0, e0 + de) - rhs(plant, x0, e0 - de)) / 2e-3
    return a, b


def statespace(source: Case | Plant | Linear) -> control.StateSpace:
    """The linear model as a python-control ``StateSpace``; see :func:`xtalk.convert.statespace`.

    Parameters
    ----------
    source : Case, Plant or Linear
        The model.

    Returns
    -------
    control.StateSpace
        Named after the case, with named signals and their units in ``.units``.

    """
    from .convert import statespace as _statespace  # convert builds on this module

    return _statespace(source)


def rhs_many(plant: Plant, x: np.ndarray, e: np.ndarray) -> np.ndarray:
    """:func:`rhs` for many states at once (columns), for periodic and batched solvers.

    The same equations as :func:`rhs` (Eq. 2 films through :func:`bearing.pair_force`, springs,
    coil circuits and amplifiers of :class:`Electrical`, preload, bodies) written with
    broadcasting; ``tests/test_timedomain.py`` holds it to :func:`rhs` at 1e-12, and
    :mod:`xtalk.timedomain` checks it against :func:`rhs` on every plant before use.

    Parameters
    ----------
    plant : Plant
        The plant.
    x : numpy.ndarray
        States, shape (n_states, m) [state units].
    e : numpy.ndarray
        Drive signals (e_h, e_v), shape (2, m) [V].

    Returns
    -------
    numpy.ndarray
        State derivatives, shape (n_states, m) [state units / s].

    """
    n = plant.n_dof
    q, v, z = x[:n], x[n : 2 * n], x[2 * n :]
    d, d_dot = plant.rows @ q, plant.rows @ v
    spring = -plant.stiffness[:, None] * d
    spring[plant.is_film] = bearing.pair_force(plant.pad, plant.h0, d[plant.is_film])
    forces = plant.rows.T @ (spring - plant.damping[:, None] * d_dot) + plant.electrical.F @ z + plant.preload[:, None]
    acc = plant.mass_inv @ forces
    el = plant.electrical
    return np.concatenate([v, acc, el.A @ z + el.V @ v + el.B @ e])
