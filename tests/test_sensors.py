"""Sign and size of the sensor rows against a hand derivation.

A point of the table at body coordinates (X, Z) moves by (x_t - Z theta, z_t + X theta) (theta
positive from x to z). The vertical sensor sits on the top surface at the edge X = +X_e, the
horizontal one at the centre of the top surface Z = +Z_top:

    a_v_edge   = z_t'' + X_e theta''
    a_h_center = x_t'' - Z_top theta''

Pushing the resting table with a vertical force F at the edge (X_e, Z_top) gives z_t'' = F/m
and theta'' = F X_e / J, so a_v_edge = F (1/m + X_e^2/J) > 0; a horizontal push F at the top
centre (0, Z_top) gives x_t'' = F/m, theta'' = -F Z_top / J, so a_h_center = F (1/m + Z_top^2/J).
A sign error in either row changes the sum into a difference.
"""

from __future__ import annotations

import numpy as np
import pytest

from xtalk.machine import case, model

#: Closed-form values from the same floating-point inputs: only rounding differs.
HAND_REL_TOL = 1e-12


@pytest.fixture(scope="module", params=["basic", "afl"])
def plant(request):
    return model.assemble(case.load(request.param))


def _push(plant: model.Plant, fx: float, fz: float, x: float, z: float) -> dict[str, float]:
    """Sensor accelerations of the resting table under a point force (fx, fz) at body point (x, z)."""
    q_force = np.zeros(plant.n_dof)
    q_force[plant.dof("x_t")] = fx
    q_force[plant.dof("z_t")] = fz
    q_force[plant.dof("theta_t")] = -z * fx + x * fz  # moment about the mass centre, x towards z
    acc = plant.mass_inv @ q_force
    return {name: float(row @ acc) for name, row in plant.sensors.items()}


def test_vertical_push_at_the_edge_lifts_the_edge_sensor(plant):
    c = plant.case
    m = c["table.mass"] + c["table.balance_mass"]
    j, x_e, z_top = c["table.inertia"], c["table.half_length"], c["table.top_height"]
    f = 100.0
    a = _push(plant, 0.0, f, x_e, z_top)
    assert a["a_v_edge"] == pytest.approx(f * (1 / m + x_e**2 / j), rel=HAND_REL_TOL)
    assert a["a_v_edge"] > f / m  # the pitch adds to the heave at the pushed edge
    # the same push at the opposite edge: heave minus pitch at the sensor's edge
    b = _push(plant, 0.0, f, -x_e, z_top)
    assert b["a_v_edge"] == pytest.approx(f * (1 / m - x_e**2 / j), rel=HAND_REL_TOL)
    # a vertical push tilts the table, and the tilt moves the top centre horizontally
    assert a["a_h_center"] == pytest.approx(-z_top * f * x_e / j, rel=HAND_REL_TOL)


def test_horizontal_push_at_the_top_centre(plant):
    c = plant.case
    m = c["table.mass"] + c["table.balance_mass"]
    j, x_e, z_top = c["table.inertia"], c["table.half_length"], c["table.top_height"]
    f = 100.0
    a = _push(plant, f, 0.0, 0.0, z_top)
    assert a["a_h_center"] == pytest.approx(f * (1 / m + z_top**2 / j), rel=HAND_REL_TOL)
    # pushing +x above the mass centre pitches the table z-towards-x: the +X edge goes down
    assert a["a_v_edge"] == pytest.approx(-x_e * f * z_top / j, rel=HAND_REL_TOL)
    assert a["a_v_edge"] < 0


def test_linear_outputs_are_the_sensor_kinematics(plant):
    # y = C x + D e must equal the kinematic combination of the state derivative x' = A x + B e
    lin = model.linearize(plant)
    c = plant.case
    x_e, z_top = c["table.half_length"], c["table.top_height"]
    rng = np.random.default_rng(7)
    x, e = rng.standard_normal(lin.A.shape[0]), rng.standard_normal(2)
    xdot = lin.A @ x + lin.B @ e
    y = lin.C @ x + lin.D @ e
    n = plant.n_dof
    acc = dict(zip(plant.dofs, xdot[n : 2 * n], strict=True))
    scale = np.abs(xdot[n : 2 * n]).max() * max(1.0, x_e, z_top)
    assert y[lin.output("a_v_edge")] == pytest.approx(acc["z_t"] + x_e * acc["theta_t"], abs=HAND_REL_TOL * scale)
    assert y[lin.output("a_h_center")] == pytest.approx(acc["x_t"] - z_top * acc["theta_t"], abs=HAND_REL_TOL * scale)
