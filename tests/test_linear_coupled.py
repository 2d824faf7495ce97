"""The coupled nominal model and the first-order hold in the linear analysis, against the controllers themselves."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import udesmc
from udesmc.config import load_scenario
from udesmc.control import PDUDE
from udesmc.errors import DesignError
from udesmc.linear import LoopParameters, implemented_loop
from udesmc.linear.robustness import (effective_gain_range, effective_input_matrices, reference_phasors,
                                      tracking_error_amplitude)
from udesmc.linear.search import propose_design
from udesmc.model.nominal import nominal_model
from udesmc.config.reference import reference
from udesmc.sim.scenario import true_plant

K = 6


@pytest.fixture(scope="module")
def robots():
    robot = udesmc.model.load()
    sc = load_scenario()
    return robot, true_plant(robot, sc), sc


def _controller(B0, hold, ts):
    kp = np.linspace(20.0, 45.0, K)
    kv = np.linspace(9.0, 14.0, K)
    return PDUDE(kp, kv, 0.01, [-60.0, -150.0], B0, ts, hold)


def _transition_from_the_controller(ctrl, M_true, ts):
    """One sample of the real controller objects against theta'' = M_true tau (exact ZOH), column by column.

    States joint by joint (theta, theta_dot, x_hat1, x_hat2, z), references zero, FOH completed.
    """
    n = 5 * K
    Phi = np.zeros((n, n))
    for col in range(n):
        x = np.zeros(n)
        x[col] = 1.0
        th, thd = x[0::5].copy(), x[1::5].copy()
        ctrl.reset()
        d = ctrl._disc
        d.state = np.concatenate([x[2::5], x[3::5], x[4::5]])
        d._outputs()
        tau = ctrl.output(th, np.zeros(K), np.zeros(K), np.zeros(K))
        acc = M_true @ tau
        th1, thd1 = th + ts * thd + 0.5 * ts * ts * acc, thd + ts * acc
        ctrl.advance(th, tau)
        d.complete(th1)
        Phi[0::5, col], Phi[1::5, col] = th1, thd1
        Phi[2::5, col], Phi[3::5, col], Phi[4::5, col] = d.state[:K], d.state[K:2 * K], d.state[2 * K:]
    return Phi


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_coupled_sampled_loop_is_the_controller_it_describes(robots, hold):
    """The composed sampled loop with H*^-1 H0 and unit gains equals the one-sample map of the real controller
    (tau = H0 a, estimator fed B0 tau) on the true robot's H*(q)^-1, entry by entry and in its eigenvalues."""
    robot, true, sc = robots
    H0 = nominal_model(robot, sc.reference, "coupled").matrix
    ts = 1e-3
    ctrl = _controller(np.linalg.inv(H0), hold, ts)
    q = reference(sc.reference, np.array([3.7]))[0]
    Minv = effective_input_matrices(true, q)[0]
    Phi = _transition_from_the_controller(ctrl, Minv, ts)
    p = LoopParameters.from_controller(ctrl)
    assert np.all(p.b == 1.0)
    A = implemented_loop(p, effective_input_matrices(true, q, H0)[0], sample_time=ts, hold=hold).A
    # the controller itself, on H*^-1 (tau = H0 a, its estimator fed B0 tau), gives the same loop
    assert_allclose(implemented_loop(ctrl, Minv, sample_time=ts, hold=hold).A, A, rtol=1e-12, atol=1e-12 * np.abs(A).max())
    assert_allclose(A, Phi, rtol=1e-9, atol=1e-9 * np.abs(Phi).max())
    assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(np.linalg.eigvals(Phi)), rtol=1e-6)


def test_coupled_continuous_loop_is_the_limit_of_the_sampled_one(robots):
    """Continuous eigenvalues of the composed loop with H*^-1 H0 against ln(z)/T_s of the controller's own map at T_s = 1 us."""
    robot, true, sc = robots
    H0 = nominal_model(robot, sc.reference, "coupled").matrix
    ts = 1e-6
    ctrl = _controller(np.linalg.inv(H0), "zoh", ts)
    q = reference(sc.reference, np.array([8.0]))[0]
    Phi = _transition_from_the_controller(ctrl, effective_input_matrices(true, q)[0], ts)
    s_disc = np.log(np.linalg.eigvals(Phi).astype(complex)) / ts
    s_cont = implemented_loop(LoopParameters.from_controller(ctrl), effective_input_matrices(true, q, H0)[0]).eigenvalues()
    key = lambda z: (round(z.real, 1), round(abs(z.imag), 1))  # noqa: E731
    assert_allclose(sorted(s_disc, key=key), sorted(s_cont, key=key), rtol=2e-3, atol=0.02)
    assert np.max(s_cont.real) < 0


def test_effective_gains_of_the_coupled_model_are_near_one(robots):
    """eig(H*^-1 H0) for the +20 % plant lies in about 0.68 - 1.0, against > 100:1 for the paper's b."""
    robot, true, sc = robots
    nm = nominal_model(robot, sc.reference, "coupled")
    q = reference(sc.reference, np.linspace(0, sc.reference.stop_time, 31))[0]
    lo, hi = effective_gain_range(effective_input_matrices(true, q, nm.matrix))
    assert 0.6 < lo < hi < 1.05
    # independent: the generalised eigenvalues of (H0, H*) are the same numbers
    from scipy.linalg import eigh
    from udesmc.model.nominal import joint_trajectory_configurations
    Hs = true.generalized_inertia(joint_trajectory_configurations(true, q))
    ev = np.concatenate([eigh(nm.matrix, h, eigvals_only=True) for h in Hs])
    assert_allclose([ev.min(), ev.max()], [lo, hi], rtol=1e-10)
    b_paper = nominal_model(robot, sc.reference, "paper").b
    lo_p, hi_p = effective_gain_range(effective_input_matrices(true, q), b_paper)
    assert hi_p / lo_p > 100


def test_coupled_nominal_model_keeps_the_free_floating_diagonal(robots):
    robot, _, sc = robots
    nm = nominal_model(robot, sc.reference, "coupled")
    ff = nominal_model(robot, sc.reference, "free_floating")
    assert_allclose(np.diag(nm.matrix), ff.H0, rtol=1e-12)         # diag of the mean = mean of the diag
    assert_allclose(nm.matrix, nm.matrix.T)
    assert np.linalg.eigvalsh(nm.matrix).min() > 0
    assert_allclose(nm.controller_input @ nm.H0_matrix, np.eye(K), atol=1e-10)
    assert nm.is_coupled and not ff.is_coupled
    assert_allclose(ff.H0_matrix, np.diag(ff.H0))


def test_foh_tracking_prediction_against_a_sampled_simulation(robots):
    """The sampled steady-state error amplitude with FOH against a direct iteration of the sampled loop."""
    robot, true, sc = robots
    H0 = nominal_model(robot, sc.reference, "coupled").matrix
    ts = 1e-3
    ctrl = _controller(np.linalg.inv(H0), "foh", ts)
    p = LoopParameters.from_controller(ctrl)
    q = reference(sc.reference, np.array([2.0]))[0]
    M = effective_input_matrices(true, q, H0)
    comps = reference_phasors(sc.reference)
    amp = tracking_error_amplitude(p, M, comps, ts, "foh")
    Minv = effective_input_matrices(true, q)[0]
    # run the real controller on the frozen linear plant for 12 s of the references
    n = 12000
    t = np.arange(n + 1) * ts
    rp, rv, ra = reference(sc.reference, t)
    th, thd = np.zeros(K), np.zeros(K)
    err = np.zeros((n, K))
    ctrl.reset()
    for k in range(n):
        tau = ctrl.output(th, rp[k], rv[k], ra[k])
        acc = Minv @ tau
        ctrl.advance(th, tau)
        th, thd = th + ts * thd + 0.5 * ts * ts * acc, thd + ts * acc
        err[k] = th - rp[k + 1]
    late = np.abs(err[8000:]).max(axis=0)          # transients gone
    assert np.all(late <= amp * 1.02 + 1e-9)
    assert np.all(late >= 0.5 * amp)


def test_propose_coupled_design(robots):
    robot, true, sc = robots
    q = reference(sc.reference, np.linspace(0, sc.reference.stop_time, 41))[0]
    grid = {"lam": (10.0, 20.0), "eta0": (3.0, 10.0), "slowest_pole": (200.0,)}
    d = propose_design(robot, q, plants=(true,), margin=0.5, grid=grid, n_configurations=5,
                       reference_spec=sc.reference, nominal="coupled", holds=("zoh", "foh"))
    assert d.nominal == "coupled" and d.H0.shape == (K, K) and np.all(d.b == 1.0)
    assert 0.6 < d.gain_ratio_range[0] < d.gain_ratio_range[1] < 1.25
    assert min(d.margin, d.sampled_margin) >= 0.5
    assert len(d.alternatives) == 3                 # one per other (lam, eta0)
    ctrl = d.controller(1e-3, torque_limit=10.0)
    assert ctrl.input_matrix is not None and ctrl.hold == d.hold and ctrl.torque_limit == 10.0
    # the chosen one predicts no more error than any alternative
    assert np.max(d.predicted_ratio) <= min(np.max(a.predicted_ratio) for a in d.alternatives)
    with pytest.raises(DesignError, match="nominal"):
        propose_design(robot, q, nominal="full")
    with pytest.raises(DesignError, match="holds"):
        propose_design(robot, q, holds=("none",))
