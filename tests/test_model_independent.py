"""A second, independent derivation (sympy.physics.mechanics, Lagrange's method) against the generated model."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from numpy.testing import assert_allclose
from sympy.physics import mechanics as me


def mechanics_model(params, full_lagrange=True):
    """H(q) and c(q, qd) of the robot built from frames, points and rigid bodies (no shared code).

    With `full_lagrange`, sympy's LagrangesMethod forms the equations; otherwise (faster on
    the 9-coordinate robot) only the Lagrangian T comes from sympy.physics.mechanics and
    Lagrange's equations are formed numerically: H = d^2T/dqd^2 (symbolic) and
    c = (d/dq dT/dqd) qd - dT/dq, the first term as a central directional difference.
    """
    n = params.n_dof
    q = me.dynamicsymbols(f"q0:{n}")
    qd = [sp.diff(qi, me.dynamicsymbols._t) for qi in q]
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    B = N.orientnew("B", "Axis", [q[2], N.z])
    C0 = O.locatenew("C0", q[0] * N.x + q[1] * N.y)
    C0.set_vel(N, qd[0] * N.x + qd[1] * N.y)
    B.set_ang_vel(N, qd[2] * N.z)
    bodies = [me.RigidBody("base", C0, B, params.base.mass, (me.inertia(B, 0, 0, params.base.inertia), C0))]
    idx = 3
    for a, arm in enumerate(params.arms):
        joint = C0.locatenew(f"J{a}", arm.mount[0] * B.x + arm.mount[1] * B.y)
        joint.v2pt_theory(C0, N, B)
        prev = N.orientnew(f"M{a}", "Axis", [q[2] + arm.mount_angle, N.z])
        for k, link in enumerate(arm.links):
            F = prev.orientnew(f"F{a}{k}", "Axis", [q[idx], prev.z])
            F.set_ang_vel(N, _abs_rate(qd, arm_index=a, link=k, params=params) * N.z)
            com = joint.locatenew(f"G{a}{k}", link.com * F.x)
            com.v2pt_theory(joint, N, F)
            bodies.append(me.RigidBody(f"L{a}{k}", com, F, link.mass, (me.inertia(F, 0, 0, link.inertia), com)))
            nxt = joint.locatenew(f"J{a}{k}", link.length * F.x)
            nxt.v2pt_theory(joint, N, F)
            joint, prev = nxt, F
            idx += 1
    L = me.Lagrangian(N, *bodies)
    qs = sp.symbols(f"a0:{n}")
    qds = sp.symbols(f"b0:{n}")
    sub = dict(zip(qd, qds))
    sub.update(dict(zip(q, qs)))
    if full_lagrange:
        lm = me.LagrangesMethod(L, q)
        lm.form_lagranges_equations()
        M = lm.mass_matrix.subs(sub)
        c = (-lm.forcing).subs(sub)
        return sp.lambdify([qs, qds], M, cse=True), sp.lambdify([qs, qds], c, cse=True)
    T = L.subs(sub)
    p = sp.Matrix([sp.diff(T, v) for v in qds])
    M = p.jacobian(qds)
    Mf = sp.lambdify([qs, qds], M, cse=True)
    pf = sp.lambdify([qs, qds], p, cse=True)
    dTf = sp.lambdify([qs, qds], [sp.diff(T, v) for v in qs], cse=True)

    def cf(qv, qdv, h=1e-6):
        dp = (np.array(pf(qv + h * qdv, qdv), float) - np.array(pf(qv - h * qdv, qdv), float)).ravel() / (2 * h)
        return dp - np.array(dTf(qv, qdv), float).ravel()

    return Mf, cf


def _abs_rate(qd, arm_index, link, params):
    """Absolute angular rate of link `link` of arm `arm_index`: base rate plus that arm's joint rates up to it."""
    start = 3 + sum(params.structure[:arm_index])
    return qd[2] + sum(qd[start:start + link + 1])


@pytest.mark.parametrize("name, full, c_rtol", [("one_arm_two_links", True, 1e-9), ("varied_one_by_two", True, 1e-9),
                                                 ("dual_arm", False, 1e-7)])
def test_generated_model_matches_lagranges_method(robots, name, full, c_rtol):
    robot = robots[name]
    Mf, cf = mechanics_model(robot.params, full_lagrange=full)
    rng = np.random.default_rng(11)
    for _ in range(4):
        q = rng.uniform(-3, 3, robot.n_dof)
        qd = rng.normal(size=robot.n_dof)
        H_ref = np.array(Mf(q, qd), dtype=float)
        c_ref = np.array(cf(q, qd), dtype=float).ravel()
        H, c = robot.mass_matrix_and_bias(q, qd)
        assert_allclose(H, H_ref, rtol=1e-10, atol=1e-10 * np.abs(H_ref).max())
        assert_allclose(c, c_ref, rtol=c_rtol, atol=c_rtol * np.abs(c_ref).max())


def test_mass_matrix_is_the_hessian_of_the_kinetic_energy():
    """H = d^2 T / d qd^2 symbolically (Eq. 2 from the Lagrangian), on a small structure."""
    from udesmc.model.symbolic import derive

    m = derive((2,))
    T = m.kinetic_energy
    hess = sp.hessian(T, list(m.qd))
    diff = (hess - m.mass_matrix).applyfunc(sp.expand)
    assert diff == sp.zeros(*diff.shape)


@pytest.mark.requires_c_kernel
def test_c_and_numpy_backends_agree(robots, monkeypatch, tmp_path):
    """The compiled kernel and the numpy module are generated from the same CSE; both must agree to rounding."""
    robot = robots["dual_arm"]
    assert robot.backend == "c"
    py = robot.kernel.py
    rng = np.random.default_rng(12)
    q = rng.normal(size=(30, 9))
    qd = rng.normal(size=(30, 9))
    H, c = robot.mass_matrix_and_bias(q, qd)
    H2, c2 = py.hc(robot.params.vector(), q, qd)
    assert_allclose(H, H2, rtol=1e-12, atol=1e-12)
    assert_allclose(c, c2, rtol=1e-12, atol=1e-12)
    # and the numpy forward dynamics (the fallback) matches the C one, for one plant and for plants each with
    # its own parameters in one evaluation of the generated module
    from udesmc.model.numeric import Kernel
    k = Kernel(robot.kernel.structure, py, lib=None)
    Q = rng.normal(size=(30, 9))
    amp = np.full(6, 0.01)
    p = robot.params.vector()
    assert_allclose(k.forward_dynamics(p, q, qd, Q, amp, 62.8),
                    robot.kernel.forward_dynamics(p, q, qd, Q, amp, 62.8), rtol=1e-10, atol=1e-10)
    P = p * rng.uniform(0.8, 1.2, size=(4, p.size))
    A = rng.uniform(0.0, 0.05, size=(4, 6))
    W = rng.uniform(10.0, 70.0, size=4)
    many = k.forward_dynamics_plants(P, q[:4], qd[:4], Q[:4], A, W)
    assert np.abs(many[0] - many[1]).max() > 1e-3          # the plants differ
    for b in range(4):
        assert_allclose(many[b], robot.kernel.forward_dynamics(np.ascontiguousarray(P[b]), q[b], qd[b], Q[b], A[b],
                                                               W[b]), rtol=1e-10, atol=1e-10)
    assert_allclose(robot.kernel.forward_dynamics_plants(P, q[:4], qd[:4], Q[:4], A, W), many, rtol=1e-10,
                    atol=1e-10)


def test_symbolic_matrices_with_values_equal_the_numeric_model(robots):
    """robot.symbolic with robot.symbolic_values() substituted gives the generated H at a configuration."""
    robot = robots["one_arm_two_links"]
    m = robot.symbolic
    q = np.array([0.3, -0.2, 0.7, 0.4, -1.1])
    subs = {**robot.symbolic_values(), **dict(zip(m.q, q))}
    H_sym = np.array(m.mass_matrix.subs(subs).evalf(), dtype=float)
    assert_allclose(H_sym, robot.mass_matrix(q), rtol=1e-12, atol=1e-12)
