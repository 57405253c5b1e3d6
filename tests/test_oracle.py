"""Independent derivations: the linear model against sympy, the film stiffness against Eq. (2).

The oracle writes the table kinematics with exact rotations and derives stiffness and damping as
Hessians of energy and dissipation functions; xtalk assembles them from connection rows with
small-rotation kinematics. Agreement to 1e-9 relative shows both the rows and the assembly right.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from xtalk.machine import bearing
from xtalk.machine.model import assemble, linearize, matrices

#: Relative agreement required of independently derived matrices [1].
ORACLE_RTOL = 1e-9


def _oracle(c):
    xt, zt, th, xh, zv = q = sp.symbols("x_t z_t theta_t x_h z_v")
    r_o, r_i, r_c, ell, p_s, h = sp.symbols("r_o r_i r_c ell p_s h", positive=True)
    w = (
        p_s
        * sp.pi
        * (r_o**2 - r_i**2)
        / (2 * sp.log(r_o / r_i))
        / (1 + sp.pi / (6 * sp.log(r_o / r_i)) * h**3 / (sp.pi * r_c**4 / (8 * ell)))
    )
    subs = {
        r_o: c["bearing.outer_radius"],
        r_i: c["bearing.inner_radius"],
        r_c: c["bearing.capillary_radius"],
        ell: c["bearing.capillary_length"],
        p_s: c["bearing.supply_pressure"],
    }
    h0 = c["bearing.h0"]
    k_film = float(-sp.diff(w, h).subs(subs).subs(h, h0))

    def point(x_body, z_body):  # exact planar rigid-body kinematics of the table
        return (
            xt + x_body * sp.cos(th) - z_body * sp.sin(th) - x_body,
            zt + x_body * sp.sin(th) + z_body * sp.cos(th) - z_body,
        )

    z_s = c["geometry.force_height"] + c["geometry.force_line_shift"]
    b, a, x_b = c["geometry.side_pad_half_span"], c["geometry.base_pad_half_span"], c["geometry.base_pad_offset"]
    closing = [
        point(0, z_s + b)[0] - xh,
        point(0, z_s - b)[0] - xh,
        point(x_b - a, 0)[1] - zv,
        point(x_b + a, 0)[1] - zv,
    ]
    # each opposed pair: two films, each k_film; energy 1/2 k d^2 per film
    energy = sum(k_film * d**2 for d in closing)
    energy += sp.Rational(1, 2) * c["h_armature.suspension_stiffness"] * xh**2
    energy += sp.Rational(1, 2) * c["v_armature.mount_stiffness"] * zv**2
    zero = dict.fromkeys(q, 0)
    k = np.array(sp.hessian(energy, q).subs(zero), dtype=float)
    # Rayleigh dissipation with the same closing rates (linear in velocities about q = 0)
    qd = sp.symbols("vx_t vz_t vtheta_t vx_h vz_v")
    rates = [sum(sp.diff(d, qi).subs(zero) * vi for qi, vi in zip(q, qd, strict=True)) for d in closing]
    diss = sum(c["bearing.damping"] * r**2 for r in rates)
    diss += sp.Rational(1, 2) * c["h_armature.suspension_damping"] * qd[3] ** 2
    diss += sp.Rational(1, 2) * c["v_armature.mount_damping"] * qd[4] ** 2
    cm = np.array(sp.hessian(diss, qd), dtype=float)
    m_t = c["table.mass"] + c["table.balance_mass"]
    m = np.diag([m_t, m_t, c["table.inertia"], c["h_armature.mass"], c["v_armature.mass"]])
    # Eq. (5)-(7): L di/dt = A_m e - R i - Gamma xdot_coil, f = Gamma i
    g = np.array([c["coil_h.force_factor"], c["coil_v.force_factor"]])
    ind = np.array([c["coil_h.inductance"], c["coil_v.inductance"]])
    res = np.array([c["coil_h.resistance"], c["coil_v.resistance"]])
    coil = np.zeros((2, 5))
    coil[0, 3] = coil[1, 4] = 1.0
    a_mat = np.block(
        [
            [np.zeros((5, 5)), np.eye(5), np.zeros((5, 2))],
            [-np.linalg.solve(m, k), -np.linalg.solve(m, cm), np.linalg.solve(m, coil.T * g)],
            [np.zeros((2, 5)), -(coil.T * (g / ind)).T, np.diag(-res / ind)],
        ]
    )
    b_mat = np.zeros((12, 2))
    b_mat[10:, :] = np.diag(c["amplifier.gain"] / ind)
    return k_film, k, cm, a_mat, b_mat


@pytest.mark.parametrize("name", ["basic", "afl", "oft"])
def test_linear_model_matches_sympy_oracle(paper_cases, name):
    c = paper_cases[name].with_values({"geometry.base_pad_offset": 0.013})  # asymmetric: more terms checked
    k_film, k_ref, c_ref, a_ref, b_ref = _oracle(c)
    plant = assemble(c)
    k, cm = matrices(plant)
    lin = linearize(plant)
    assert float(bearing.stiffness(plant.pad, plant.h0)) == pytest.approx(k_film, rel=ORACLE_RTOL)
    for ours, ref in ((k, k_ref), (cm, c_ref), (lin.A, a_ref), (lin.B, b_ref)):
        np.testing.assert_allclose(ours, ref, rtol=ORACLE_RTOL, atol=ORACLE_RTOL * np.abs(ref).max())


def test_film_stiffness_closed_forms_agree(paper_cases):
    pad = assemble(paper_cases["basic"]).pad
    h = np.linspace(20e-6, 120e-6, 11)
    w = bearing.load(pad, h)
    pr = bearing.pressure_ratio(pad, h)
    # docs/physics.md §Film law: k = 3 W (1 - p_r/p_s) / h, and a central difference of W
    np.testing.assert_allclose(bearing.stiffness(pad, h), 3 * w * (1 - pr) / h, rtol=1e-12)
    dh = 1e-10
    fd = -(bearing.load(pad, h + dh) - bearing.load(pad, h - dh)) / (2 * dh)
    np.testing.assert_allclose(bearing.stiffness(pad, h), fd, rtol=1e-6)


def test_pair_force_is_odd_and_tangent(paper_cases):
    pad = assemble(paper_cases["basic"]).pad
    h0 = 45e-6
    k = float(bearing.stiffness(pad, h0))
    d = np.array([1e-9, 1e-6, 1e-5])
    f = bearing.pair_force(pad, h0, d)
    np.testing.assert_allclose(bearing.pair_force(pad, h0, -d), -f, rtol=1e-12)
    assert f[0] == pytest.approx(-2 * k * d[0], rel=1e-6)
    # the nonlinearity is real: at 10 um (22 % of h0) the pair is measurably off its tangent
    assert abs(f[2] / (-2 * k * d[2]) - 1) > 1e-3


def test_linear_model_matches_finite_difference_jacobian(paper_cases):
    from xtalk.machine.model import jacobian_fd

    for c in paper_cases.values():
        plant = assemble(c)
        lin = linearize(plant)
        a_fd, b_fd = jacobian_fd(plant)
        np.testing.assert_allclose(a_fd, lin.A, rtol=1e-5, atol=1e-6 * np.abs(lin.A).max())
        np.testing.assert_allclose(b_fd, lin.B, rtol=1e-9, atol=1e-9 * np.abs(lin.B).max())
