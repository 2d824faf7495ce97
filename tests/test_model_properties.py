"""Property-based checks (hypothesis): any valid parameters of a structure give a physical model."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import udesmc
from udesmc.sim.integrate import step
from udesmc.config.robot import Arm, Base, Link, RobotParams

positive = st.floats(0.05, 50.0)


@st.composite
def robots(draw):
    structure = draw(st.sampled_from([(2,), (3, 3), (1, 2, 1)]))
    arms = []
    for n in structure:
        links = []
        for _ in range(n):
            length = draw(st.floats(0.1, 3.0))
            links.append(Link(draw(positive), length, draw(st.floats(0.0, 1.0)) * length, draw(positive)))
        arms.append(Arm((draw(st.floats(-1, 1)), draw(st.floats(-1, 1))), draw(st.floats(-4, 4)), tuple(links)))
    return RobotParams("hypothesis robot", Base(draw(positive), draw(positive)), tuple(arms))


_KERNELS = {}


def robot_for(params):
    base = _KERNELS.get(params.structure)
    if base is None:
        base = _KERNELS[params.structure] = udesmc.model.SpaceRobot(params)
    return base.with_params(params)


@settings(max_examples=60, deadline=None)
@given(robots(), st.integers(0, 2**32 - 1))
def test_any_valid_robot_has_a_symmetric_positive_definite_mass_matrix(params, seed):
    robot = robot_for(params)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, size=(8, robot.n_dof))
    H = robot.mass_matrix(q)
    assert_allclose(H, np.swapaxes(H, 1, 2), rtol=0, atol=1e-12 * np.abs(H).max())
    assert np.all(np.linalg.eigvalsh(H) > 0)
    assert_allclose(H[:, 0, 0], params.total_mass, rtol=1e-12)
    # the kinetic energy is the quadratic form and it is positive for nonzero rates
    qd = rng.normal(size=(8, robot.n_dof))
    T = robot.kinetic_energy(q, qd)
    assert np.all(T > 0)


@settings(max_examples=40, deadline=None)
@given(robots(), st.integers(0, 2**32 - 1))
def test_power_balance_of_the_equations_of_motion(params, seed):
    """dT/dt = qd . Q along a motion: checked by a central difference in time of T on an RK4 step."""
    robot = robot_for(params)
    rng = np.random.default_rng(seed)
    n = robot.n_dof
    x = np.concatenate([rng.uniform(-1, 1, n), rng.normal(size=n) * 0.3])
    Q = rng.normal(size=n)
    h = 1e-4
    xp = step(robot, x, Q, h, 4)
    T0 = robot.kinetic_energy(x[:n], x[n:])
    x2 = step(robot, xp, Q, h, 4)
    T1, T2 = robot.kinetic_energy(xp[:n], xp[n:]), robot.kinetic_energy(x2[:n], x2[n:])
    dTdt = (T2 - T0) / (2 * h)
    power = xp[n:] @ Q
    assert abs(dTdt - power) <= 1e-5 * (abs(power) + T1 + 1.0)
