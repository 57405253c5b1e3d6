"""Independent check against a multibody engine: the basic case rebuilt in Exudyn.

The paper's authors checked their model in RecurDyn; this is the equivalent with the open engine
Exudyn. The machine is rebuilt from the case *values* (masses, inertia, pad points and normals,
springs, driver), not from xtalk's assembled matrices: Exudyn's own planar rigid body for the
table (exact rotations), guided 1-D masses for the armatures, the four opposed film pairs as
user-defined Cartesian connectors between the exact pad points with the full Eq. (2) law
W(h0 + d) - W(h0 - d) (the law itself comes from :func:`xtalk.machine.bearing.load`, which
tests/test_oracle.py checks against sympy), the suspension and the mounts as coordinate
spring-dampers to ground. Paper z is Exudyn's y, the pitch is the rotation about Exudyn's z.

The builder is split in two so that a three-axis case can reuse it: :func:`planar_machine` turns
a case into a plain description (bodies, film pairs, springs, drivers, sensors) and
:func:`build` turns any such description into an Exudyn system.

What is compared (issue 10 §3):

(a) the undamped mechanical eigenfrequencies (Exudyn's ComputeODE2Eigenvalues) and the linearised
    M, K, D (ComputeLinearizedSystem) with xtalk's ``model.matrices`` and mass matrix;
(b) the steady-state sensor accelerations at a high drive level (side films swinging by ~32 % of
    h0), Exudyn's explicit RK4 against ``timedomain.check``. Exudyn has no coil circuit, so (b)
    uses the case with a current-mode amplifier, whose coil current does not depend on the
    mechanics (no back-EMF path, ``Electrical.V == 0``) and is a first-order lag of the drive;
    its steady-state phasor is written down from the case values and applied in Exudyn as a
    prescribed force on the horizontal armature;
(c) the coil circuits on their own: the voltage-mode FRFs (currents and sensors per drive volt)
    against the textbook shaker equations (L di/dt + R i + Gamma v = u, force Gamma i) closed
    around Exudyn's linearised mechanics.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np
import pytest
import scipy.linalg as sl

from xtalk.analysis import checkresult, frequency, timedomain
from xtalk.machine import bearing, case, model

#: Undamped mechanical eigenfrequencies and linearised matrices, Exudyn vs xtalk. Issue 10 §3 a asks
#: 0.1 %; they agree to 3e-10 (Exudyn differentiates the film user functions numerically), and
#: 0.1 % would let a lost 7.8 mm force height through (it moves the frequencies by only 1.5e-4) [1].
EIGEN_RTOL = 1e-6
#: Steady-state sensor amplitude at the drive frequency, Exudyn vs xtalk (issue 10 §3 b) [1].
STEADY_RTOL = 1e-2
#: Drive frequency of (b): just above the pitch mode (90 Hz), where the horizontal drive leaks into
#: the vertical edge sensor most and the film nonlinearity shows in that channel [Hz].
DRIVE_HZ = 100.0
#: Drive level of (b), a multiple of the case's e_d; the side films then swing by about 32 % of h0 [1].
DRIVE_LEVEL = 30.0


# --- the machine as a plain description (what issue 10 §1 will put in the case file) -----------


@dataclass(frozen=True)
class Body:
    """A rigid body: ``planar`` (x, z, pitch about its mass centre) or guided along ``axis``."""

    name: str
    mass: float  # [kg]
    inertia: float  # pitch inertia about the mass centre, 0 for a guided body [kg*m^2]
    axis: tuple[float, float] | None  # unit line of a guided body in (x, z), None for a planar one


@dataclass(frozen=True)
class FilmPair:
    """An opposed film pair between a point of ``body`` and ``other`` along ``normal``.

    The closing displacement is ``d = (p_body - p_other) . normal``; the film whose gap is
    ``h0 - d`` lies on the +normal side of the point.
    """

    name: str
    body: str
    point: tuple[float, float]  # in body coordinates relative to the mass centre (x, z) [m]
    other: str
    normal: tuple[float, float]


@dataclass(frozen=True)
class Spring:
    """A linear spring-damper from a guided body to ground along its axis."""

    name: str
    body: str
    stiffness: float  # [N/m]
    damping: float  # [N*s/m]


@dataclass(frozen=True)
class Sensor:
    """An accelerometer on ``body`` at ``point`` along ``direction``."""

    name: str
    body: str
    point: tuple[float, float]  # [m]
    direction: tuple[float, float]


@dataclass(frozen=True)
class Machine:
    """Bodies, film pairs (with their pad and h0), springs, driven bodies and sensors."""

    bodies: tuple[Body, ...]
    films: tuple[FilmPair, ...]
    pad: bearing.Pad
    h0: float  # [m]
    film_damping: float  # viscous damping of one pair (both films) [N*s/m]
    springs: tuple[Spring, ...]
    drivers: dict[str, str]  # drive input -> guided body the coil force acts on (along its axis)
    sensors: tuple[Sensor, ...]


def planar_machine(c: case.Case) -> Machine:
    """The paper's two-axis table from the case values (a case with effects is refused: not modelled here)."""
    if c.effects:
        raise ValueError(f"planar_machine: effects {sorted(c.effects)} are not modelled in the Exudyn rebuild")
    z_s = c["geometry.force_height"] + c["geometry.force_line_shift"]
    b = c["geometry.side_pad_half_span"]
    x_b, a = c["geometry.base_pad_offset"], c["geometry.base_pad_half_span"]
    return Machine(
        bodies=(
            Body("table", c["table.mass"] + c["table.balance_mass"], c["table.inertia"], None),
            Body("h_armature", c["h_armature.mass"], 0.0, (1.0, 0.0)),
            Body("v_armature", c["v_armature.mass"], 0.0, (0.0, 1.0)),
        ),
        films=(
            FilmPair("side_upper", "table", (0.0, z_s + b), "h_armature", (1.0, 0.0)),
            FilmPair("side_lower", "table", (0.0, z_s - b), "h_armature", (1.0, 0.0)),
            FilmPair("base_left", "table", (x_b - a, 0.0), "v_armature", (0.0, 1.0)),
            FilmPair("base_right", "table", (x_b + a, 0.0), "v_armature", (0.0, 1.0)),
        ),
        pad=model.pad(c),
        h0=c["bearing.h0"],
        film_damping=2.0 * c["bearing.damping"],  # the case value is per film, a pair has two
        springs=(
            Spring(
                "h_suspension",
                "h_armature",
                c["h_armature.suspension_stiffness"],
                c["h_armature.suspension_damping"],
            ),
            Spring("mounts", "v_armature", c["v_armature.mount_stiffness"], c["v_armature.mount_damping"]),
        ),
        drivers={"e_h": "h_armature", "e_v": "v_armature"},
        sensors=(
            Sensor("a_h_center", "table", (0.0, c["table.top_height"]), (1.0, 0.0)),
            Sensor("a_v_edge", "table", (c["table.half_length"], 0.0), (0.0, 1.0)),
        ),
    )


# --- the description in Exudyn -----------------------------------------------------------------


@dataclass
class Built:
    """An assembled Exudyn system of a machine and the handles the tests read."""

    sc: exu.SystemContainer  # kept: the system lives only as long as its container
    mbs: exu.MainSystem
    sensors: dict[str, int]  # machine sensor name -> Exudyn sensor (acceleration, 3-D)
    film_sensors: dict[str, int]  # film pair name -> Exudyn sensor of the connector displacement
    coordinates: dict[str, list[int]]  # body name -> its indices in Exudyn's ODE2 coordinate vector


def _xyz(v: tuple[float, float]) -> list[float]:
    return [v[0], v[1], 0.0]  # paper (x, z) -> Exudyn (x, y)


def build(m: Machine, forces: dict[str, Callable[[float], float]] | None = None) -> Built:
    """Exudyn system of a machine; ``forces`` maps drive inputs to prescribed coil forces f(t) [N]."""
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground_node = mbs.AddNode(eii.NodePointGround())
    ground_coord = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
    objects, nodes = {}, {}
    for body in m.bodies:  # every body's mass centre at the origin in the reference configuration
        if body.axis is None:
            nodes[body.name] = mbs.AddNode(eii.NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, 0.0]))
            objects[body.name] = mbs.AddObject(
                eii.ObjectRigidBody2D(mass=body.mass, inertia=body.inertia, nodeNumber=nodes[body.name])
            )
        else:
            ux, uz = body.axis
            rotation = [[ux, -uz, 0.0], [uz, ux, 0.0], [0.0, 0.0, 1.0]]  # local x along the guide
            nodes[body.name] = mbs.AddNode(eii.Node1D(referenceCoordinates=[0.0]))
            objects[body.name] = mbs.AddObject(
                eii.ObjectMass1D(mass=body.mass, nodeNumber=nodes[body.name], referenceRotation=rotation)
            )
    film_sensors = {}
    for film in m.films:
        on_body = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=objects[film.body], localPosition=_xyz(film.point)))
        on_other = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=objects[film.other], localPosition=[0.0, 0.0, 0.0]))
        normal = np.array(_xyz(film.normal))
        d_ref = float(normal @ _xyz(film.point))  # closing displacement of the reference configuration

        # Exudyn applies +f to marker 0 (the other body) and -f to marker 1 (the pad point): the
        # pair's force on the point, W(h0 + d) - W(h0 - d) along the normal, is -f
        def film_force(mbs, t, item, disp, vel, k, c, offset, n=normal, d_ref=d_ref):
            d = float(n @ disp) - d_ref
            w = bearing.load(m.pad, m.h0 - d) - bearing.load(m.pad, m.h0 + d)
            return list((w + m.film_damping * float(n @ vel)) * n)

        connector = mbs.AddObject(
            eii.ObjectConnectorCartesianSpringDamper(
                markerNumbers=[on_other, on_body], springForceUserFunction=film_force
            )
        )
        film_sensors[film.name] = mbs.AddSensor(
            eii.SensorObject(
                objectNumber=connector,
                outputVariableType=exu.OutputVariableType.Displacement,
                storeInternal=True,
                writeToFile=False,
            )
        )
    coordinate = {
        b.name: mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=nodes[b.name], coordinate=0))
        for b in m.bodies
        if b.axis is not None
    }
    for s in m.springs:
        mbs.AddObject(
            eii.ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[ground_coord, coordinate[s.body]], stiffness=s.stiffness, damping=s.damping
            )
        )
    for name, f in (forces or {}).items():
        mbs.AddLoad(
            eii.LoadCoordinate(
                markerNumber=coordinate[m.drivers[name]], loadUserFunction=lambda mbs, t, load, f=f: f(t)
            )
        )
    sensors = {
        s.name: mbs.AddSensor(
            eii.SensorBody(
                bodyNumber=objects[s.body],
                localPosition=_xyz(s.point),
                outputVariableType=exu.OutputVariableType.Acceleration,
                storeInternal=True,
                writeToFile=False,
            )
        )
        for s in m.sensors
    }
    mbs.Assemble()
    coordinates = {
        body.name: [mbs.GetNodeODE2Index(nodes[body.name]) + k for k in range(3 if body.axis is None else 1)]
        for body in m.bodies
    }
    return Built(sc, mbs, sensors, film_sensors, coordinates)


# --- (a) mechanical natural frequencies and matrices ------------------------------------------------------------


@pytest.mark.parametrize(
    "name, overrides",
    [("basic", {}), ("basic", {"geometry.base_pad_offset": 0.013}), ("afl", {}), ("oft", {})],
    ids=["basic", "basic-offset-base-pad", "afl", "oft"],
)
def test_mechanical_eigenfrequencies_match_exudyn(paper_cases, name, overrides):
    c = paper_cases[name].with_values(overrides)
    plant = model.assemble(c)
    k, _ = model.matrices(plant)
    ours = np.sqrt(sl.eigh(k, plant.mass, eigvals_only=True)) / (2 * np.pi)
    # Exudyn differentiates its own equations (films through the user functions) at rest
    built = build(planar_machine(c))
    theirs = np.sort(built.mbs.ComputeODE2Eigenvalues(convert2Frequencies=True)[0])
    assert len(theirs) == len(ours) == 5
    np.testing.assert_allclose(theirs, ours, rtol=EIGEN_RTOL)


def _order(built: Built, dofs: tuple[str, ...]) -> list[int]:
    """Exudyn's coordinate index of each xtalk coordinate (table x, z, pitch; armatures)."""
    table, h, v = built.coordinates["table"], built.coordinates["h_armature"], built.coordinates["v_armature"]
    where = {"x_t": table[0], "z_t": table[1], "theta_t": table[2], "x_h": h[0], "z_v": v[0]}
    return [where[d] for d in dofs]


def test_linearised_matrices_match_exudyn(paper_cases):
    # the coupling terms (force height, pad spans and offset) show in the matrices, not only in the frequencies
    c = paper_cases["afl"].with_values({"geometry.base_pad_offset": 0.013})
    plant = model.assemble(c)
    k, cd = model.matrices(plant)
    built = build(planar_machine(c))
    mass, stiff, damp = built.mbs.ComputeLinearizedSystem()
    idx = _order(built, plant.dofs)
    for ours, theirs in ((plant.mass, mass), (k, stiff), (cd, damp)):
        theirs = theirs[np.ix_(idx, idx)]
        np.testing.assert_allclose(theirs, ours, rtol=EIGEN_RTOL, atol=EIGEN_RTOL * np.abs(ours).max())


# --- (c) the coil circuits: voltage drive on Exudyn's mechanics, by hand -------------------------------

#: Voltage-mode FRFs (coil currents and sensor accelerations per drive volt), xtalk vs the hand
#: formula on Exudyn's linearised mechanics; rounding level of a 12-state solve [1].
COIL_RTOL = 1e-6


def test_voltage_drive_frf_matches_hand_derived_coil_circuits_on_exudyn_mechanics(paper_cases):
    # A shaker coil driven by u = A_m e: L di/dt + R i + Gamma v_coil = u, force Gamma i on its armature.
    # With the mechanics as a mobility Y(j omega) between the coil coordinates (velocity per force,
    # here from Exudyn's M, K, D), the currents are I = (Z_e + G Y G)^-1 A_m E, Z_e = diag(R + j omega L),
    # G = diag(Gamma), and the coordinates X = (K - omega^2 M + j omega D)^-1 P G I.
    c = paper_cases["basic"]
    m = planar_machine(c)
    built = build(m)
    mass, stiff, damp = built.mbs.ComputeLinearizedSystem()
    coil = [built.coordinates[m.drivers[e]][0] for e in model.INPUTS]
    pick = np.zeros((mass.shape[0], 2))
    pick[coil, [0, 1]] = 1.0
    gam = np.diag([c["coil_h.force_factor"], c["coil_v.force_factor"]])
    res = np.array([c["coil_h.resistance"], c["coil_v.resistance"]])
    ind = np.array([c["coil_h.inductance"], c["coil_v.inductance"]])
    table = built.coordinates["table"]
    rows = np.zeros((len(m.sensors), mass.shape[0]))
    for j, s in enumerate(m.sensors):
        (nx, nz), (px, pz) = s.direction, s.point
        rows[j, table] = [nx, nz, -pz * nx + px * nz]
    freqs = np.geomspace(1.0, 2000.0, 60)
    hand = np.empty((freqs.size, 2 + len(m.sensors), 2), dtype=complex)
    for k, f in enumerate(freqs):
        w = 2 * np.pi * f
        compliance = np.linalg.inv(stiff - w**2 * mass + 1j * w * damp)
        mobility = 1j * w * pick.T @ compliance @ pick
        current = np.linalg.solve(np.diag(res + 1j * w * ind) + gam @ mobility @ gam, c["amplifier.gain"] * np.eye(2))
        hand[k, :2] = current
        hand[k, 2:] = -(w**2) * rows @ compliance @ pick @ gam @ current
    lin = model.linearize(model.assemble(c))
    outs = [lin.output(n) for n in ("i_h", "i_v", *(s.name for s in m.sensors))]
    ours = frequency.frf(lin, 2 * np.pi * freqs, method="solve")[:, outs, :]
    for j in range(len(outs)):  # each output relative to its own largest value over the grid
        scale = np.abs(hand[:, j]).max()
        np.testing.assert_allclose(ours[:, j], hand[:, j], rtol=COIL_RTOL, atol=COIL_RTOL * scale)


# --- (b) nonlinear steady state at a high drive level ----------------------------------------------

#: Explicit RK4 step: 50 per drive period; the fastest mode (414 Hz) has omega*h = 0.52, well inside
#: RK4's stability limit, and halving the step changes the amplitudes by < 1e-4 (measured) [s].
STEP = 2e-4
#: Simulated drive periods. From rest the slowest pole (suspension mode, 7.1 Hz, time constant
#: 0.40 s) would need seconds; Exudyn starts instead from its *own* linear steady state (from its
#: linearised M, K, D), so only the nonlinear correction is a transient. That correction hardly
#: excites the slow modes, which show (7/100)^2 weaker in acceleration and are rejected further by
#: the whole-period projection: after 60 periods = 0.6 s the fundamentals move by 3e-4 over 10
#: periods and sit 1.4e-4 from xtalk (measured; 30 periods: 2e-3). SETTLE_RTOL asserts it [1].
PERIODS = 60
#: The last period's fundamental must agree with the one SETTLE_BACK periods earlier to this:
#: the run has reached its steady state to well within STEADY_RTOL [1].
SETTLE_RTOL = 2e-3
SETTLE_BACK = 10


@dataclass(frozen=True)
class SteadyRun:
    """Exudyn's and xtalk's steady states at one drive point."""

    exudyn: dict[str, complex]  # fundamental of the last period [m/s^2]
    exudyn_earlier: dict[str, complex]  # ... SETTLE_BACK periods earlier [m/s^2]
    exudyn_linear: dict[str, complex]  # Exudyn's linearised system at the same force [m/s^2]
    excursion: float  # largest film closing displacement over the last period / h0, in Exudyn [1]
    h0: float  # [m]
    xtalk: checkresult.Point


def _fundamental(t: np.ndarray, y: np.ndarray, omega: float) -> complex:
    """Complex amplitude at omega over whole periods, ``y = Re(Y exp(j omega t))`` [signal unit]."""
    return complex(2.0 / len(t) * np.sum(y * np.exp(-1j * omega * t)))


def _steady_run(c: case.Case, freq_hz: float, level: float) -> SteadyRun:
    omega = 2 * np.pi * freq_hz
    # current-mode amplifier (xtalk's current loop): i' = w_c (G_i e - i) with e = level e_d sin(omega t);
    # steady state i = Re(I exp(j omega t)), I = G_i w_c / (w_c + j omega) * (-j level e_d) [A]
    w_c = 2 * np.pi * c["amplifier.current_bandwidth"]
    current = c["amplifier.transconductance"] * w_c / (w_c + 1j * omega) * (-1j * level * c["drive.level"])
    force = c["coil_h.force_factor"] * current  # [N]
    m = planar_machine(c)
    built = build(m, {"e_h": lambda t: (force * np.exp(1j * omega * t)).real})
    mbs = built.mbs
    mass, stiff, damp = mbs.ComputeLinearizedSystem()
    f = np.zeros(mass.shape[0], dtype=complex)
    f[built.coordinates["h_armature"][0]] = force
    x_lin = np.linalg.solve(stiff - omega**2 * mass + 1j * omega * damp, f)
    mbs.systemData.SetODE2Coordinates(list(x_lin.real), configuration=exu.ConfigurationType.Initial)
    mbs.systemData.SetODE2Coordinates_t(list((1j * omega * x_lin).real), configuration=exu.ConfigurationType.Initial)
    ss = exu.SimulationSettings()
    ss.timeIntegration.endTime = PERIODS / freq_hz
    ss.timeIntegration.numberOfSteps = round(PERIODS / freq_hz / STEP)
    ss.timeIntegration.verboseMode = 0
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = STEP
    mbs.SolveDynamic(ss, solverType=exu.DynamicSolverType.RK44)
    per = round(1 / (freq_hz * STEP))
    last, earlier = slice(-per - 1, -1), slice(-(SETTLE_BACK + 1) * per - 1, -SETTLE_BACK * per - 1)
    table = built.coordinates["table"]
    ours, before, linear = {}, {}, {}
    for s in m.sensors:
        data = mbs.GetSensorStoredData(built.sensors[s.name])
        t, y = data[:, 0], data[:, 1:4] @ _xyz(s.direction)
        ours[s.name], before[s.name] = (
            _fundamental(t[last], y[last], omega),
            _fundamental(t[earlier], y[earlier], omega),
        )
        # small-motion acceleration of the sensor point from the linear solution (x, z, pitch of the table)
        nx, nz = s.direction
        px, pz = s.point
        row = np.array([nx, nz, -pz * nx + px * nz])
        linear[s.name] = complex(-(omega**2) * row @ x_lin[table])
    excursion = 0.0
    for film in m.films:
        disp = mbs.GetSensorStoredData(built.film_sensors[film.name])[last, 1:4]
        d = disp @ _xyz(film.normal) - np.dot(_xyz(film.normal), _xyz(film.point))
        excursion = max(excursion, float(np.abs(d).max()) / m.h0)
    point = timedomain.check(c, [freq_hz], levels=[level], spot=False).points[0]
    return SteadyRun(ours, before, linear, excursion, m.h0, point)


@pytest.fixture(scope="module")
def high_drive(paper_cases) -> SteadyRun:
    c = paper_cases["basic"].with_values({"amplifier.mode": "current"})
    # the premise of prescribing the force: in current mode the coil current has no path from the mechanics
    assert not np.any(model.assemble(c).electrical.V)
    return _steady_run(c, DRIVE_HZ, DRIVE_LEVEL)


def test_high_drive_point_is_nonlinear_and_settled(high_drive):
    run = high_drive
    assert 0.2 <= run.excursion <= 0.4
    assert run.xtalk.converged and not run.xtalk.contact
    assert 1 - run.xtalk.min_gap_m / run.h0 == pytest.approx(run.excursion, rel=1e-2)  # same swing in both
    for name, y in run.exudyn.items():
        assert abs(y - run.exudyn_earlier[name]) / abs(y) < SETTLE_RTOL, name
    # the cross-talk channel is off its linear value by several times the tolerance, in Exudyn too
    y = run.exudyn["a_v_edge"]
    assert abs(abs(y) - abs(run.exudyn_linear["a_v_edge"])) / abs(y) > 3 * STEADY_RTOL


def test_high_drive_steady_state_matches_exudyn(high_drive):
    run = high_drive
    for name, y in run.exudyn.items():
        ref = run.xtalk.nonlinear[name]
        # amplitude and phase: the complex fundamental, both with t = 0 at a rising zero of the drive
        assert abs(y - ref) / abs(ref) < STEADY_RTOL, (name, y, ref)
