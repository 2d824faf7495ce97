"""Physics checks of the generated model: symmetry and definiteness of H, c against H, conservation laws."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from udesmc.sim.integrate import step

ROBOTS = ["dual_arm", "one_arm_two_links", "three_arms_two_links", "varied_one_by_two"]


def random_states(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, size=(n, robot.n_dof))
    q[:, :2] = rng.normal(size=(n, 2))
    qd = rng.normal(size=(n, robot.n_dof))
    return q, qd


@pytest.mark.parametrize("name", ROBOTS)
def test_mass_matrix_symmetric_positive_definite(robots, name):
    robot = robots[name]
    q, _ = random_states(robot, 50)
    H = robot.mass_matrix(q)
    assert H.shape == (50, robot.n_dof, robot.n_dof)
    assert_allclose(H, np.swapaxes(H, 1, 2), rtol=0, atol=1e-12)
    eig = np.linalg.eigvalsh(H)
    assert np.all(eig > 1e-6), eig.min()
    # the translational block is the total mass times the identity (Eq. 2, first term)
    assert_allclose(H[:, :2, :2], np.broadcast_to(robot.params.total_mass * np.eye(2), (50, 2, 2)), rtol=1e-13)


@pytest.mark.parametrize("name", ROBOTS)
def test_bias_matches_christoffel_symbols_of_H(robots, name):
    """c_i = sum_jk (dH_ij/dq_k - 1/2 dH_jk/dq_i) qd_j qd_k, with dH/dq by central differences."""
    robot = robots[name]
    n = robot.n_dof
    q, qd = random_states(robot, 5, seed=1)
    h = 1e-5
    for qi, qdi in zip(q, qd):
        dH = np.empty((n, n, n))  # dH[k] = dH/dq_k
        for k in range(n):
            e = np.zeros(n)
            e[k] = h
            dH[k] = (robot.mass_matrix(qi + e) - robot.mass_matrix(qi - e)) / (2 * h)
        c_ref = np.einsum("kij,j,k->i", dH, qdi, qdi) - 0.5 * np.einsum("ijk,j,k->i", dH, qdi, qdi)
        c = robot.bias(qi, qdi)
        rel = np.linalg.norm(c - c_ref) / np.linalg.norm(c_ref)
        assert rel <= 1e-8, rel


def test_bias_is_quadratic_in_rates(robots):
    robot = robots["dual_arm"]
    q, qd = random_states(robot, 3, seed=2)
    assert_allclose(robot.bias(q, 3.0 * qd), 9.0 * robot.bias(q, qd), rtol=1e-12, atol=1e-12)
    assert_allclose(robot.bias(q, np.zeros_like(qd)), 0.0, atol=0)


@pytest.mark.parametrize("name", ["dual_arm", "three_arms_two_links"])
def test_free_floating_conserves_momentum_and_energy(robots, name):
    """Zero torques for 10 s (DOP853, rtol 1e-12): momentum and energy drift <= 1e-7 relative."""
    from scipy.integrate import solve_ivp

    robot = robots[name]
    n = robot.n_dof
    rng = np.random.default_rng(3)
    x0 = np.concatenate([rng.normal(size=n) * 0.5, rng.normal(size=n) * 0.5])
    Q = np.zeros(n)
    sol = solve_ivp(lambda t, x: robot.rhs(x, Q), (0.0, 10.0), x0, method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    q, qd = sol.y[:n].T, sol.y[n:].T
    p = robot.momentum(q, qd)
    T = robot.kinetic_energy(q, qd)
    scale_p = np.abs(p[0]).max()
    assert np.abs(p - p[0]).max() / scale_p <= 1e-7
    assert np.abs(T - T[0]).max() / T[0] <= 1e-7
    # the fixed-step RK4 (1 ms; udesmc.sim.integrate, the loop definition's) gives the same final state as DOP853 to 1e-7
    x = x0.copy()
    for _ in range(100):
        x = step(robot, x, Q, 0.1, n_sub=100)
    assert np.abs(x - sol.y[:, -1]).max() <= 1e-7


def test_forward_dynamics_solves_equation_of_motion(robots):
    robot = robots["dual_arm"]
    q, qd = random_states(robot, 20, seed=4)
    tau = np.random.default_rng(5).normal(size=(20, robot.n_joints))
    qdd = robot.forward_dynamics(q, qd, tau)
    H, c = robot.mass_matrix_and_bias(q, qd)
    assert_allclose(np.einsum("bij,bj->bi", H, qdd) + c, robot.generalized_force(tau), atol=1e-10)
    # one configuration gives the same as the batch
    assert_allclose(robot.forward_dynamics(q[3], qd[3], tau[3]), qdd[3], rtol=1e-13)


def test_generalized_inertia_is_the_joint_response_of_the_floating_robot(robots):
    """With zero base wrench and zero rates, qdd_joints = H*^-1 tau."""
    robot = robots["dual_arm"]
    q, _ = random_states(robot, 10, seed=6)
    tau = np.random.default_rng(7).normal(size=(10, robot.n_joints))
    qdd = robot.forward_dynamics(q, np.zeros_like(q), tau)
    Hs = robot.generalized_inertia(q)
    assert_allclose(np.einsum("bij,bj->bi", Hs, qdd[:, 3:]), tau, atol=1e-10)


def test_joint_block_does_not_depend_on_base_pose(robots):
    robot = robots["dual_arm"]
    q, _ = random_states(robot, 4, seed=8)
    q2 = q.copy()
    q2[:, :3] = np.random.default_rng(9).normal(size=(4, 3))
    assert_allclose(robot.mass_matrix(q)[:, 3:, 3:], robot.mass_matrix(q2)[:, 3:, 3:], rtol=1e-12)
    assert_allclose(robot.generalized_inertia(q), robot.generalized_inertia(q2), rtol=1e-10)


def test_batch_shapes(robots):
    robot = robots["dual_arm"]
    q = np.zeros((2, 3, robot.n_dof))
    assert robot.mass_matrix(q).shape == (2, 3, 9, 9)
    assert robot.bias(q, q).shape == (2, 3, 9)
    assert robot.momentum(q, q).shape == (2, 3, 3)
    assert robot.kinetic_energy(q, q).shape == (2, 3)
    assert robot.generalized_inertia(q).shape == (2, 3, 6, 6)
    with pytest.raises(ValueError, match="shape"):
        robot.mass_matrix(np.zeros(8))


def test_a_batch_of_plants_steps_as_each_plant_alone_on_both_backends(robots):
    """One call of the plant step (udesmc.sim.integrate.step: the loop definition's RK4) for 3 plants gives each
    plant's own step, compiled and in Python alike (the Python one to rounding)."""
    robot = robots["dual_arm"]
    rng = np.random.default_rng(13)
    pert = (np.full(6, 0.02), 62.8)
    x0 = rng.normal(size=(3, 18)) * 0.3
    Q = rng.normal(size=(3, 9))
    both = step(robot, x0, Q, 1e-3, 2, perturbation=pert)
    for b in range(3):
        assert_allclose(both[b], step(robot, x0[b], Q[b], 1e-3, 2, perturbation=pert), rtol=0, atol=1e-15)
    assert_allclose(step(robot, x0, Q, 1e-3, 2, perturbation=pert, compiled=False), both, rtol=0, atol=1e-12)
    assert not np.allclose(both, x0)
    with pytest.raises(ValueError, match="dt"):
        step(robot, x0, Q, 0.0)


def test_the_model_stepper_runs_the_same_rk4_as_the_plant_step(robots):
    """SpaceRobot.stepper (the one RK4 in Python around the kernel) advances as udesmc.sim.integrate.step."""
    robot = robots["dual_arm"]
    rng = np.random.default_rng(14)
    pert = (np.full(6, 0.02), 62.8)
    st = robot.stepper(3, 1e-3, 2, pert)
    st.x[:] = rng.normal(size=(3, 18)) * 0.3
    st.Q[:] = rng.normal(size=(3, 9))
    x0, Q = st.x.copy(), st.Q.copy()
    st()
    assert_allclose(st.x, step(robot, x0, Q, 1e-3, 2, perturbation=pert), rtol=0, atol=1e-15)
    assert not np.allclose(st.x, x0)
    with pytest.raises(ValueError, match="dt"):
        robot.stepper(1, 0.0)
