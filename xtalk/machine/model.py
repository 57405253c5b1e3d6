"""The electro-mechanical model of a machine: one assembly, its nonlinear right-hand side, its linearisation.

The machine comes from the case's ``[machine]`` table (:mod:`xtalk.machine.topology`): its bodies give the
mechanical coordinates (three per free body in the plane, six in space, one per guided
armature), its films, springs, drivers and sensors one row each. The linearisation is about equal
film gaps h0 (or the equilibrium under a preload).

Every connection is written once as a row vector ``g`` that maps the generalised coordinates to
the connection's closing displacement ``d = g q``. The nonlinear force of an oil-film pair is
``W(h0 + d) - W(h0 - d)`` (Eq. 2), its tangent ``-2 k(h0) d``; both the right-hand side and
the matrices below are built from the same rows, so they cannot drift apart. For the paper's
table (docs/physics.md §Coordinates and degrees of freedom) the coordinates are ``x_t``, ``z_t``,
``theta_t`` of the table, ``x_h`` of the horizontal and ``z_v`` of the vertical armature, and a
point (X, Z) of the table moves by ``(x_t - Z theta_t, z_t + X theta_t)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from . import bearing, topology
from .case import Case
from .coils import Electrical, circuits, electrical_states
from .linear import Linear, output_signals, row_sum, state_space

if TYPE_CHECKING:  # control is slow to import; only statespace() needs it
    import control

__all__ = [
    "DOFS",
    "DOF_UNITS",
    "INPUTS",
    "PAD_FIELDS",
    "Connection",
    "Linear",
    "Plant",
    "assemble",
    "builder",
    "film_tangent",
    "gaps",
    "generalised_forces",
    "jacobian_fd",
    "linearize",
    "matrices",
    "pad",
    "parts",
    "rhs",
    "rhs_many",
    "signals",
    "statespace",
]

#: Coordinates, their units and the inputs of the paper's two-axis table (the shipped basic case);
#: a plant's own are :attr:`Plant.dofs`, :attr:`Plant.dof_units` and :attr:`Plant.inputs`.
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
class Plant:
    """Assembled model of one case; pure data, evaluated by functions of this module.

    Attributes
    ----------
    case : Case
        The case it was built from (after parameter effects).
    dofs : tuple of str
        Names of the mechanical coordinates (the machine's bodies in order, plus any an effect adds).
    mass : numpy.ndarray
        Mass matrix of the generalised coordinates [kg, kg*m^2].
    connections : tuple of Connection
        Films, springs and effect connections.
    pad : bearing.Pad
        Pad geometry of the first pad type (the one summaries describe).
    h0 : float
        Smallest initial film thickness of the films (the scale of gap checks) [m].
    electrical : Electrical
        Coil circuits and amplifiers.
    force_factor : numpy.ndarray
        Gamma of each driver's coil, in input order [T*m].
    sensors : dict
        Output name -> row mapping coordinates to the sensor's displacement [m per unit DOF].
    preload : numpy.ndarray
        Constant external generalised force (gravity preload effect) [N, N*m].
    q0 : numpy.ndarray
        Static equilibrium of the coordinates under the preload (zero without it) [m, rad].
    effects : tuple of str
        Active effects, in the order they were applied.
    machine : topology.Machine or None
        The machine description it was assembled from.
    inputs : tuple of str
        Drive input names, one per driver [V].
    dof_units : tuple of str
        Unit of each coordinate (``m`` or ``rad``).
    quantities : dict
        Output name -> ``acceleration``, ``velocity`` or ``displacement``.
    film_pad : bearing.Pad or None
        Pad geometry per film pair, as arrays in the order of :attr:`films` (None: :attr:`pad` for all).
    film_h0 : numpy.ndarray or None
        Initial film thickness per film pair (None: :attr:`h0` for all) [m].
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
    machine: topology.Machine | None = None
    inputs: tuple[str, ...] = INPUTS
    dof_units: tuple[str, ...] = DOF_UNITS
    quantities: dict[str, str] = field(default_factory=dict)
    film_pad: bearing.Pad | None = None
    film_h0: np.ndarray | None = None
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
        if self.film_pad is None:
            object.__setattr__(self, "film_pad", self.pad)
        if self.film_h0 is None:
            object.__setattr__(self, "film_h0", np.full(int(self.is_film.sum()), self.h0))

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

    def film_force(self, d: np.ndarray) -> np.ndarray:
        """Eq. (2) force of every film pair for closing displacements d (rows: films) [N].

        Parameters
        ----------
        d : numpy.ndarray
            Closing displacement of each film pair, shape (n_film,) or (n_film, m) [m].

        """
        pad, h0 = self.film_pad, self.film_h0
        if d.ndim == 2:
            pad = _column_pad(pad)
            h0 = h0[:, None]
        return bearing.pair_force(pad, h0, d)


def _column_pad(pad: bearing.Pad) -> bearing.Pad:
    """A per-film pad as column arrays, to broadcast against (n_film, m) displacements."""
    fields = ("supply_pressure", "outer_radius", "inner_radius", "capillary_radius", "capillary_length")
    if all(np.ndim(getattr(pad, f)) == 0 for f in fields):
        return pad
    return bearing.Pad(**{f: np.asarray(getattr(pad, f))[:, None] for f in fields})


def pad(case: Case) -> bearing.Pad:
    """The pad geometry of a case's first pad type.

    Parameters
    ----------
    case : Case
        The case.

    """
    return next(iter(topology.describe(case).pads.values())).pad


@dataclass
class _Builder:
    """The plant under construction; effects edit it (rows as {dof: coefficient} dicts).

    Film connections carry the part they come from (``group``, ``at``, ``normal``, ``bodies``,
    ``pad``) so an effect can act on a named film group.
    """

    case: Case
    machine: topology.Machine
    dofs: list[str]
    masses: list[float]
    units: list[str]
    connections: list[dict]
    sensors: dict[str, dict[str, float]]
    forces: dict[str, float] = field(default_factory=dict)
    amplifier_bandwidth: float | None = None
    eddy: tuple[float, float] | None = None
    squeeze_viscosity: float | None = None

    def add_dof(self, name: str, mass: float, unit: str = "m") -> None:
        self.dofs.append(name)
        self.masses.append(mass)
        self.units.append(unit)

    def add_connection(
        self, name: str, g: dict[str, float], stiffness: float, damping: float, film: bool = False, **part: object
    ) -> None:
        self.connections.append(
            {"name": name, "g": dict(g), "stiffness": stiffness, "damping": damping, "film": film, **part}
        )

    def films_of(self, group: str) -> list[dict]:
        """The film connections of a group (``base``), or an error naming the machine's groups."""
        films = [c for c in self.connections if c["film"] and c.get("group") == group]
        if not films:
            groups = sorted({c.get("group") for c in self.connections if c["film"]})
            raise InputError(
                f"{self.machine.file}: no film of group {group!r} for the effect; expected a group of {groups} "
                "in [machine.targets]."
            )
        return films

    def target(self, role: str, eid: str) -> str:
        """The part name an effect acts on, from ``[machine.targets]``."""
        name = self.machine.targets.get(role)
        if not name:
            raise InputError(
                f"{self.machine.file}: effects.{eid} needs machine.targets.{role} ({topology.TARGETS[role]}); "
                f'expected {role} = "..." in [machine.targets].'
            )
        return name

    def row(self, entries: dict[str, float]) -> np.ndarray:
        row = np.zeros(len(self.dofs))
        for name, value in entries.items():
            row[self.dofs.index(name)] = value
        return row


def _electrical(b: _Builder, p: dict[str, np.ndarray]) -> Electrical:
    """The electrical part of a built plant (:func:`circuits` with the effects' options)."""
    current = b.case.get("amplifier.mode") == "current"
    if current and b.eddy is not None:
        raise InputError(
            f"{b.case.chain[-1]}: effects.coil_eddy_inductance has no effect with amplifier.mode = current (the current "
            "loop sets the coil current whatever the coil impedance); expected amplifier.mode = voltage or no "
            "[effects.coil_eddy_inductance]."
        )
    names = electrical_states(b.machine.drivers, current, b.eddy is not None, b.amplifier_bandwidth is not None)
    return Electrical(names, *circuits(p, current, b.eddy, b.amplifier_bandwidth))


#: Fields of a pad type, in the order of the last axis of ``parts(...)["pad"]``.
PAD_FIELDS = ("supply_pressure", "outer_radius", "inner_radius", "capillary_radius", "capillary_length")


def parts(b: _Builder) -> dict[str, np.ndarray]:
    """The numbers of a built machine as arrays, in coordinate order: what the matrices are made of.

    Each is affine in the case's parameter keys while no effect acts (the machine description
    allows only sums of keys times numbers, :mod:`xtalk.machine.topology`), which is what lets
    :mod:`xtalk.machine.batchmodel` evaluate them for many points at once.

    Parameters
    ----------
    b : _Builder
        The machine under construction (after any effects).

    Returns
    -------
    dict
        ``mass`` (n_dof x n_dof) [kg, kg*m^2]; ``rows`` (n_conn x n_dof) [m per unit DOF];
        ``stiffness`` of the springs (0 for films) [N/m]; ``damping`` (films: both films)
        [N*s/m]; per film ``pad`` (n_film x 5, :data:`PAD_FIELDS`) [Pa, m] and ``h0`` [m];
        ``sensors`` rows (n_sensor x n_dof); per driver ``coil`` rows, ``force_factor`` [T*m],
        ``inductance`` [H], ``resistance`` [ohm], ``gain`` [V/V], ``transconductance`` [A/V];
        ``current_bandwidth`` [Hz] (0 in voltage mode).

    """
    m, c = b.machine, b.case
    n, nc, nd = len(b.dofs), len(b.connections), len(m.drivers)
    mass = np.diag(b.masses)
    k = 0
    for body in m.bodies:  # a spatial body's full inertia tensor (off-diagonal products of inertia)
        if body.free and m.space == "spatial":
            mass[k + 3 : k + 6, k + 3 : k + 6] = body.inertia
        k += len(body.coordinates)
    pads = [m.pads[con["pad"]] for con in b.connections if con["film"]]
    current = c.get("amplifier.mode") == "current"
    return {
        "mass": mass,
        "rows": np.array([b.row(con["g"]) for con in b.connections]).reshape(nc, n),
        "stiffness": np.array([con["stiffness"] for con in b.connections], dtype=float),
        "damping": np.array([con["damping"] for con in b.connections], dtype=float),
        "pad": np.array([[getattr(pt.pad, f) for f in PAD_FIELDS] for pt in pads]).reshape(len(pads), 5),
        "h0": np.array([pt.h0 for pt in pads], dtype=float),
        "sensors": np.array([b.row(r) for r in b.sensors.values()]).reshape(len(b.sensors), n),
        "coil": np.array([b.row(m.point_row(d.body, d.at, d.direction)) for d in m.drivers]).reshape(nd, n),
        **{
            f: np.array([getattr(d, f) for d in m.drivers], dtype=float)
            for f in ("force_factor", "inductance", "resistance", "gain", "transconductance")
        },
        "current_bandwidth": np.array(float(c["amplifier.current_bandwidth"]) if current else 0.0),
    }


def film_tangent(
    pad: bearing.Pad, h0: np.ndarray, d0: np.ndarray, viscosity: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Tangent stiffness [N/m] and squeeze damping [N*s/m] of opposed film pairs at closing displacements d0.

    Elementwise, so it serves one model's films or a batch's (:mod:`xtalk.machine.batchmodel`).

    Parameters
    ----------
    pad : bearing.Pad
        Pad geometry (scalars or arrays broadcasting with h0).
    h0 : numpy.ndarray
        Initial film thickness of each pair [m].
    d0 : numpy.ndarray
        Closing displacement of each pair at the equilibrium [m].
    viscosity : float, optional
        Oil viscosity of the squeeze-film effect [Pa*s]; None: no squeeze damping.

    """
    k = bearing.stiffness(pad, h0 - d0) + bearing.stiffness(pad, h0 + d0)
    if viscosity is None:
        return k, np.zeros_like(k)
    c = bearing.squeeze_damping(pad, h0 - d0, viscosity) + bearing.squeeze_damping(pad, h0 + d0, viscosity)
    return k, c


def _body_units(m: topology.Machine) -> list[str]:
    units = []
    for body in m.bodies:
        if not body.free:
            units.append("m")
        else:
            units += ["m", "m", "rad"] if m.space == "planar" else ["m"] * 3 + ["rad"] * 3
    return units


def builder(case: Case, machine: topology.Machine) -> _Builder:
    """The machine's bodies, films, springs and sensors, before any effect edits them.

    Parameters
    ----------
    case : Case
        The case.
    machine : topology.Machine
        Its machine (:func:`xtalk.machine.topology.describe`).

    """
    m = machine
    masses: list[float] = []
    for body in m.bodies:
        masses += [body.mass] if not body.free else [body.mass] * (2 if m.space == "planar" else 3)
        if body.free:
            masses += list(np.diag(body.inertia))
    b = _Builder(case, m, list(m.coordinates), masses, _body_units(m), [], {})
    for film in m.films:
        pt = m.pads[film.pad]
        g = m.connection_row(film.bodies, film.at, film.normal)
        b.add_connection(
            film.name, g, 0.0, 2.0 * pt.damping, True, group=film.group, at=film.at, normal=film.normal,
            bodies=film.bodies, pad=film.pad,
        )  # fmt: skip
    for s in m.springs:
        if s.rotation is not None:
            g = m.rotation_row(s.bodies[0], s.rotation)
            for k, val in m.rotation_row(s.bodies[1], s.rotation).items():
                g[k] = g.get(k, 0.0) - val
        else:
            g = m.connection_row(s.bodies, s.at, s.direction)
        b.add_connection(s.name, g, s.stiffness, s.damping)
    b.sensors = {s.output: m.point_row(s.body, s.at, s.direction) for s in m.sensors}
    return b


def assemble(case: Case) -> Plant:
    """Build the plant of a case (bodies, connections, coils, sensors), applying its effects.

    Parameters
    ----------
    case : Case
        The case; its ``[machine]`` table says what to build (:func:`xtalk.topology.describe`).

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
    m = topology.describe(case)
    b = builder(case, m)
    for eid, params in active.items():
        effect = fx.LIBRARY[eid]
        if effect.apply is not None:
            effect.apply(b, params)
    p = parts(b)
    elec = _electrical(b, p)
    rows = list(p["rows"])
    preload = b.row(b.forces)
    film_idx = [j for j, c in enumerate(b.connections) if c["film"]]
    pads = [m.pads[b.connections[j]["pad"]] for j in film_idx]
    film_pad = _stack([pt.pad for pt in pads])
    film_h0 = p["h0"]
    q0 = _equilibrium(case, film_pad, film_h0, rows, b.connections, preload)
    # tangent stiffness (and squeeze damping) of every film at its equilibrium gaps, in one call
    d0 = np.array([rows[j] @ q0 for j in film_idx])
    k_film, c_film = film_tangent(film_pad, film_h0, d0, b.squeeze_viscosity)
    stiff, damp = p["stiffness"].copy(), p["damping"].copy()
    stiff[film_idx] = k_film
    damp[film_idx] += c_film
    connections = [
        Connection(c["name"], g, float(k), float(cd), c["film"])
        for c, g, k, cd in zip(b.connections, rows, stiff, damp, strict=True)
    ]
    first = next(iter(m.pads.values()))
    return Plant(
        case=case,
        dofs=tuple(b.dofs),
        mass=p["mass"],
        connections=tuple(connections),
        pad=first.pad,
        h0=float(film_h0.min()),
        electrical=elec,
        force_factor=p["force_factor"],
        sensors=dict(zip(b.sensors, p["sensors"], strict=True)),
        preload=preload,
        q0=q0,
        effects=tuple(active),
        machine=m,
        inputs=m.inputs,
        dof_units=tuple(b.units),
        quantities={s.output: s.quantity for s in m.sensors},
        film_pad=film_pad,
        film_h0=film_h0,
    )


def _stack(pads: list[bearing.Pad]) -> bearing.Pad:
    """One pad of per-film arrays, or the shared pad itself when every film has it (the common case)."""
    if all(p == pads[0] for p in pads):
        return pads[0]
    fields = ("supply_pressure", "outer_radius", "inner_radius", "capillary_radius", "capillary_length")
    return bearing.Pad(**{f: np.array([getattr(p, f) for p in pads]) for f in fields})


def _equilibrium(
    case: Case, p: bearing.Pad, h0: np.ndarray, rows: list[np.ndarray], conns: list[dict], preload: np.ndarray
) -> np.ndarray:
    """Static equilibrium under a constant load, by Newton on the film and spring forces [m, rad]."""
    q = np.zeros(len(rows[0]))
    if not np.any(preload):
        return q
    g = np.array(rows)
    film = np.array([c["film"] for c in conns])
    k_lin = np.array([c["stiffness"] for c in conns])
    # what the vertical pairs carry with one film of each closed: p_s A_e 8 beta / (1 + 8 beta) each
    vertical = np.array([abs(c["normal"][2]) for c in conns if c["film"]])
    b0 = bearing.beta(p, h0)
    capacity = float(np.sum(vertical * p.supply_pressure * p.effective_area * 8 * b0 / (1 + 8 * b0)))
    refused = InputError(
        f"{case.chain[-1]}: effects.gravity_preload.load = {-preload.sum():.4g} N closes a film; the "
        f"{np.count_nonzero(vertical)} vertical pairs carry at most about {capacity:.4g} N; expected a smaller load."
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
            if np.all(np.abs(g[film] @ (q + step)) < 0.999 * h0):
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
    spring[plant.is_film] = plant.film_force(d[plant.is_film])
    return plant.rows.T @ (spring - plant.damping * d_dot) + plant.electrical.F @ z + plant.preload


def rhs(plant: Plant, x: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Nonlinear state derivative for the drive signals e, one per input (``e_h, e_v``) [V].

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
        Drive signals in the order of :attr:`Plant.inputs` [V].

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
    return row_sum(plant.rows, plant.stiffness), row_sum(plant.rows, plant.damping)


def linearize(plant: Plant) -> Linear:
    """Linearise the plant about its equilibrium (equal film gaps h0 unless preloaded).

    Parameters
    ----------
    plant : Plant
        The plant (:func:`assemble`).

    """
    el = plant.electrical
    k, c = matrices(plant)
    quantities = {name: plant.quantities.get(name, "acceleration") for name in plant.sensors}
    sensors = np.array(list(plant.sensors.values())).reshape(len(plant.sensors), plant.n_dof)
    film_rows = plant.film_rows.reshape(len(plant.films), plant.n_dof)
    a, b, cm, d = state_space(
        plant.mass_inv, k, c, (el.A, el.V, el.B, el.F), sensors, tuple(quantities.values()), plant.force_factor,
        film_rows,
    )  # fmt: skip
    names, units = output_signals(quantities, plant.inputs, tuple(f.name for f in plant.films))
    return Linear(a, b, cm, d, plant.states, plant.inputs, names, units, *signals(plant))


def signals(plant: Plant) -> tuple[tuple[str, ...], tuple[str, ...], tuple[tuple[str, str], ...], tuple]:
    """State units, sensor outputs, (drive, own-axis sensor) pairs and sensor directions of a plant's linear model.

    Parameters
    ----------
    plant : Plant
        The plant.

    """
    electrical = tuple("V" if e.startswith("u_") else "A" for e in plant.electrical.states)
    state_units = (*plant.dof_units, *(f"{u}/s" for u in plant.dof_units), *electrical)
    axes = tuple((d.input, d.sensor) for d in plant.machine.drivers if d.sensor) if plant.machine else ()
    known = {s.output: tuple(float(x) for x in s.direction) for s in plant.machine.sensors} if plant.machine else {}
    directions = tuple(known[s] for s in plant.sensors) if all(s in known for s in plant.sensors) else ()
    return state_units, tuple(plant.sensors), axes, directions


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
    ni = len(plant.inputs)
    x0, e0 = plant.x0, np.zeros(ni)
    a = np.zeros((nx, nx))
    for j in range(nx):
        dx = np.zeros(nx)
        dx[j] = step * scale[j]
        a[:, j] = (rhs(plant, x0 + dx, e0) - rhs(plant, x0 - dx, e0)) / (2 * dx[j])
    b = np.zeros((nx, ni))
    for j in range(ni):
        de = np.zeros(ni)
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
        Drive signals in the order of :attr:`Plant.inputs`, shape (n_inputs, m) [V].

    Returns
    -------
    numpy.ndarray
        State derivatives, shape (n_states, m) [state units / s].

    """
    n = plant.n_dof
    q, v, z = x[:n], x[n : 2 * n], x[2 * n :]
    d, d_dot = plant.rows @ q, plant.rows @ v
    spring = -plant.stiffness[:, None] * d
    spring[plant.is_film] = plant.film_force(d[plant.is_film])
    forces = plant.rows.T @ (spring - plant.damping[:, None] * d_dot) + plant.electrical.F @ z + plant.preload[:, None]
    acc = plant.mass_inv @ forces
    el = plant.electrical
    return np.concatenate([v, acc, el.A @ z + el.V @ v + el.B @ e])
