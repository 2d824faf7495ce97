"""The nominal input matrix (coupled H0), the first-order-hold estimator and torque allocation."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.optimize import lsq_linear

from udesmc.config import load_gains
from udesmc.control import PDUDE, SMC, SMCUDE, Estimator
from udesmc.control.controllers import allocate_torque
from udesmc.control.estimator import foh
from udesmc.errors import DesignError

TS = 1e-3
RNG = np.random.default_rng(11)


def _spd(k, rng):
    a = rng.normal(size=(k, k))
    return a @ a.T + k * np.eye(k)


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_diagonal_matrix_gives_exactly_the_vector_path(hold):
    """b as diag(b) (K, K) must command the same torques as the vector b, sample after sample."""
    g = load_gains().smc_ude
    b = np.array([0.6, 2.5, 4.5, 0.6, 2.4, 4.4])
    c_vec, c_mat = (SMCUDE.from_gains(g, x, TS, hold) for x in (b, np.diag(b)))
    assert c_mat.input_matrix is not None and np.all(c_mat.b == 1.0)
    for _ in range(40):
        th, (p, v, a) = RNG.normal(size=6) * 0.01, RNG.normal(size=(3, 6))
        t1, t2 = c_vec.output(th, p, v, a), c_mat.output(th, p, v, a)
        assert_allclose(t2, t1, rtol=1e-11, atol=1e-12)
        c_vec.advance(th, t1)
        c_mat.advance(th, t2)


def test_matrix_input_applies_H0_and_feeds_the_estimator_the_commanded_acceleration():
    H0 = _spd(3, RNG)
    B0 = np.linalg.inv(H0)
    c = PDUDE([4.0, 5.0, 6.0], [3.0, 3.0, 3.0], 0.05, [-20.0, -30.0], B0, TS)
    th, ref = np.array([0.01, -0.02, 0.03]), np.zeros(3)
    tau = c.output(th, ref, ref, ref)
    a = -np.array([4.0, 5.0, 6.0]) * th                    # v of the PD law (zero rate estimate, d_hat = 0)
    assert_allclose(tau, H0 @ a, rtol=1e-12)
    # the estimator with unit gain, fed a = B0 tau, must match one fed a directly
    ref_est = Estimator.from_poles(np.ones(3), [-20.0, -30.0], 0.05).discretise(TS)
    c.advance(th, tau)
    ref_est.step(th, a)
    assert_allclose(c._disc.state, ref_est.state, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("bad, msg", [(np.array([[1.0, 2.0], [0.0, 1.0]]), "symmetric"),
                                      (np.array([[1.0, 2.0], [2.0, 1.0]]), "positive definite"),
                                      (np.ones((2, 3)), "square")])
def test_bad_input_matrix_is_refused(bad, msg):
    with pytest.raises(DesignError, match=msg):
        SMC(1.0, 1.0, 0.0, bad, TS)


def test_bad_hold_is_refused():
    with pytest.raises(DesignError, match="hold"):
        SMCUDE(1.0, 1.0, 0.0, 0.05, [-20.0, -30.0], [1.0], TS, hold="cubic")


def test_foh_matrices_against_a_fine_step_reference():
    """x_{k+1} = Ad x_k + G0 u_k + G1 u_{k+1} for u linear over the sample (DOP853 reference)."""
    A = np.array([[-3.0, 1.0], [-2.0, -0.5]])
    B = np.array([[0.5], [1.0]])
    T, u0, u1, x0 = 0.2, 0.7, -1.3, np.array([0.3, -0.1])
    sol = solve_ivp(lambda t, x: A @ x + B[:, 0] * (u0 + (u1 - u0) * t / T), (0, T), x0, method="DOP853",
                    rtol=1e-12, atol=1e-14)
    Ad, G0, G1 = foh(A, B, T)
    assert_allclose(Ad @ x0 + G0[:, 0] * u0 + G1[:, 0] * u1, sol.y[:, -1], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_sampled_estimator_against_continuous_estimator(hold):
    """The controller's estimator over 30 samples: theta linear between samples (FOH) or held (ZOH),
    tau held, against the continuous estimator integrated by DOP853; FOH is completed by output()."""
    c = PDUDE([10.0], [5.0], 0.02, [-40.0, -90.0], [1.7], TS * 5, hold)
    ts = c.sample_time
    n = 30
    theta = 0.05 * np.sin(np.arange(n + 1) * ts * 40.0)
    tau = 0.2 * np.cos(np.arange(n) * ts * 25.0)
    est = c.estimator
    x = np.zeros(3)
    for k in range(n):
        if hold == "foh":
            th = lambda t, k=k: theta[k] + (theta[k + 1] - theta[k]) * (t - k * ts) / ts  # noqa: E731
        else:
            th = lambda t, k=k: theta[k]  # noqa: E731
        sol = solve_ivp(lambda t, s: est.derivative(s.reshape(3, 1), th(t), tau[k]).ravel(), (k * ts, (k + 1) * ts),
                        x, method="DOP853", rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
        c.output(np.array([theta[k]]), np.zeros(1), np.zeros(1), np.zeros(1))  # completes the previous update
        c.advance(np.array([theta[k]]), np.array([tau[k]]))
    c.output(np.array([theta[n]]), np.zeros(1), np.zeros(1), np.zeros(1))
    assert_allclose(c._disc.state, x, rtol=1e-8, atol=1e-11)


def test_foh_reduces_the_observer_lag_on_a_ramp():
    """On theta = v t (no torque) the ZOH estimator lags by about v T_s / 2 more than the FOH one."""
    v, ts, n = 0.3, 0.001, 3000
    lags = {}
    for hold in ("zoh", "foh"):
        c = PDUDE([1.0], [1.0], 0.05, [-20.0, -30.0], [1.0], ts, hold)
        for k in range(n):
            th = np.array([v * k * ts])
            c.output(th, np.zeros(1), np.zeros(1), np.zeros(1))
            c.advance(th, np.zeros(1))
        c.output(np.array([v * n * ts]), np.zeros(1), np.zeros(1), np.zeros(1))
        lags[hold] = v * n * ts - c._disc.x_hat1[0]
    assert abs(lags["foh"]) < 1e-6
    assert_allclose(lags["zoh"] - lags["foh"], v * ts / 2, rtol=0.05)


def test_allocation_against_bounded_least_squares():
    rng = np.random.default_rng(5)
    for _ in range(60):
        B0 = np.linalg.inv(_spd(6, rng))
        a = rng.normal(size=6) * 30.0
        tau = allocate_torque(B0, a, 10.0)
        ref = lsq_linear(B0, a, bounds=(-10.0, 10.0), method="bvls", tol=1e-14).x
        assert np.all(np.abs(tau) <= 10.0)
        assert np.linalg.norm(B0 @ tau - a) <= np.linalg.norm(B0 @ ref - a) * (1 + 1e-9) + 1e-12


def test_torque_limit_allocates_only_when_needed():
    H0 = np.array([[8.4, 4.6], [4.6, 3.0]])
    c = SMC([2.0, 2.0], [0.0, 0.0], [0.0, 0.0], np.linalg.inv(H0), TS, torque_limit=10.0)
    small = c.output(np.zeros(2), np.zeros(2), np.zeros(2), np.array([0.1, 0.2]), true_rate=np.zeros(2))
    assert_allclose(small, H0 @ [0.1, 0.2], rtol=1e-12)
    big = c.output(np.zeros(2), np.zeros(2), np.zeros(2), np.array([5.0, 5.0]), true_rate=np.zeros(2))
    assert np.max(np.abs(big)) <= 10.0 + 1e-12
    clipped = np.clip(H0 @ [5.0, 5.0], -10, 10)
    acc = np.linalg.solve(H0, big)
    assert np.linalg.norm(acc - 5.0) < np.linalg.norm(np.linalg.solve(H0, clipped) - 5.0)
