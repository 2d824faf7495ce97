"""Controller blocks against their equations on a single-joint double integrator theta'' = b tau + d."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from udesmc.config import load_gains
from udesmc.control import (PDUDE, SMC, SMCUDE, Estimator, observer_gain, observer_matrices, smc_feedback,
                            ude_matrices)
from udesmc.errors import DesignError

B, D_CONST, TF = 2.0, 0.7, 0.05
TIGHT = dict(method="DOP853", rtol=1e-11, atol=1e-12)


def test_ude_fed_true_rate_converges_with_time_constant_tf():
    """Eq. (35): with the true rate, d_hat = G_f d, so d_hat(t) = d (1 - exp(-t / t_f)) for a constant d."""
    a_u, b_u, c_u, d_u = ude_matrices(B, TF)
    tau = lambda t: 0.3 * np.sin(5 * t)                  # any input: the UDE removes b tau

    def rhs(t, x):                                       # x = theta, theta_dot, z
        u = np.array([x[1], tau(t)])
        return [x[1], B * tau(t) + D_CONST, (a_u @ x[2:] + b_u @ u)[0]]

    t = np.linspace(0, 0.4, 81)
    sol = solve_ivp(rhs, (0, 0.4), [0.1, -0.2, -0.2], t_eval=t, **TIGHT)   # z(0) = rate(0): d_hat(0) = 0
    d_hat = (c_u @ sol.y[2:] + d_u @ np.vstack([sol.y[1], tau(t)]))[0]
    assert_allclose(d_hat, D_CONST * (1 - np.exp(-t / TF)), atol=1e-8)
    # at t = t_f the estimate has reached 1 - 1/e of d
    assert abs(np.interp(TF, t, d_hat) / D_CONST - (1 - np.exp(-1))) < 1e-6


def _plant_and_estimator(poles, tf):
    est = Estimator.from_poles([B], [poles], [tf])
    t_end = 10.0 / np.min(np.abs(np.roots(est.charpoly(0)).real))     # ten slowest time constants
    tau = lambda t: 0.3 * np.sin(5 * t)

    def rhs(t, x):
        dx_est = est.derivative(x[2:].reshape(3, 1), np.array([x[0]]), np.array([tau(t)]))[:, 0]
        return np.concatenate([[x[1], B * tau(t) + D_CONST], dx_est])

    t = np.linspace(0, t_end, 401)
    sol = solve_ivp(rhs, (0, t_end), [0.05, 0.0, 0.0, 0.0, 0.0], t_eval=t, **TIGHT)
    x = sol.y
    e_o = np.vstack([x[0] - x[2], x[1] - x[3]])
    d_tilde = D_CONST - (x[3] - x[4]) / tf
    return est, t, e_o, d_tilde


@pytest.mark.parametrize("poles", [(-20.0, -55.0), (-45.0, -90.0), (-20.0, -20.0)])
def test_ude_fed_observer_rate_follows_the_cubic(poles):
    """Fed the observer's rate, (e_o, d_tilde) obey the 3x3 system derived in udesmc.control.estimator,
    with characteristic polynomial s^3 + beta1 s^2 + beta2 s + beta2/t_f, not a first-order t_f decay."""
    est, t, e_o, d_tilde = _plant_and_estimator(poles, TF)
    beta1, beta2 = est.observer_gain[0]
    m = np.array([[-beta1, 1, 0], [-beta2, 0, 1], [-beta2 / TF, 0, 0]])
    x0 = np.array([e_o[0, 0], e_o[1, 0], d_tilde[0]])
    pred = np.array([expm(m * ti) @ x0 for ti in t]).T
    assert_allclose(np.vstack([e_o, d_tilde]), pred, atol=1e-7 * max(1, np.abs(pred).max()))
    assert_allclose(np.poly(m), est.charpoly(0), rtol=1e-9)
    assert abs(d_tilde[-1]) < 1e-2 * D_CONST                      # still converges to d
    first_order = D_CONST * np.exp(-t / TF)
    assert np.max(np.abs(d_tilde - first_order)) > 0.05 * D_CONST  # but not with the single time constant t_f
    # its slowest modes are a lightly damped complex pair, slower than both 1/t_f and the observer poles
    roots = np.roots(est.charpoly(0))
    assert np.min(np.abs(roots.real)) < min(1 / TF, *np.abs(poles))


@pytest.mark.parametrize("poles", [(-20.0, -55.0), (-30.0, -70.0), (-25.0, -25.0), (-3 + 4j, -3 - 4j)])
def test_observer_error_decays_at_placed_poles(poles):
    """Eq. (34) with d_tilde = 0 (the observer given the true d): e_o' = (A - L C) e_o."""
    gain = observer_gain(poles)[0]
    a_o, b_o, _ = observer_matrices(B, gain)

    def rhs(t, x):
        tau = 0.2
        return np.concatenate([[x[1], B * tau + D_CONST], a_o @ x[2:] + b_o @ np.array([x[0], tau, D_CONST])])

    t = np.linspace(0, 0.5, 51)
    sol = solve_ivp(rhs, (0, 0.5), [0.1, -0.3, 0, 0], t_eval=t, **TIGHT)
    e_o = sol.y[:2] - sol.y[2:]
    pred = np.array([expm(a_o * ti) @ e_o[:, 0] for ti in t]).T
    assert_allclose(e_o, pred, atol=1e-9)
    assert_allclose(np.poly(a_o), np.real(np.poly(poles)), rtol=1e-12)


def test_on_sliding_surface_error_decays_at_minus_lambda():
    """On s = 0 with the true rate, e' = -lam e (Eq. 20-23)."""
    lam = 7.0
    ctrl = SMC(lam=[lam], eta0=[0.1], D=[0.0], b=[B])

    def rhs(t, x):
        tau = ctrl.output(x[:1], np.zeros(1), np.zeros(1), np.zeros(1), true_rate=x[1:])[0]
        return [x[1], B * tau]

    e0 = 0.2
    t = np.linspace(0, 0.8, 41)
    sol = solve_ivp(rhs, (0, 0.8), [e0, -lam * e0], t_eval=t, **TIGHT)
    assert_allclose(sol.y[0], e0 * np.exp(-lam * t), atol=1e-9)


def test_smc_switching_linearises_to_eta0_s():
    """k sgn(s) = D sgn(s) + eta0 s + O(s^2) near s = 0 (Eq. 25)."""
    s = np.array([-1e-4, 1e-4])
    v, s_out = smc_feedback(np.zeros(2), s, 0.0, 0.0, 0.0, 7.0, 0.0, 0.1)
    assert_allclose(s_out, s)
    assert_allclose(v, -7.0 * s - 0.1 * s, rtol=1e-4)


@pytest.mark.parametrize("ts", [1e-3, 5e-3])
def test_discretisation_matches_control_sample_system(ts):
    ct = pytest.importorskip("control")
    g = load_gains().smc_ude
    est = Estimator.from_poles(np.full(6, B), g.observer_poles, g.tf)
    disc = est.discretise(ts)
    for j in range(6):
        sysd = ct.sample_system(est.linear_system(j), ts, method="zoh")
        assert_allclose(disc.Ad[j], sysd.A, rtol=1e-10, atol=1e-12)
        assert_allclose(disc.Bd[j], sysd.B, rtol=1e-10, atol=1e-12)
    rng = np.random.default_rng(1)
    x = np.zeros((6, 3))
    for _ in range(5):
        th, tau = rng.normal(size=6), rng.normal(size=6)
        disc.step(th, tau)
        x = np.einsum("kij,kj->ki", disc.Ad, x) + np.einsum("kij,kj->ki", disc.Bd, np.stack([th, tau], 1))
    assert_allclose(disc.state.reshape(3, 6).T, x, rtol=1e-12, atol=1e-12)
    assert_allclose(disc.d_hat, (x[:, 1] - x[:, 2]) / 0.05, rtol=1e-10)


def test_sampled_smc_ude_slow_mode_is_minus_eta0():
    """Sampled SMC + UDE on the double integrator with a constant d and D = 0: d_hat -> d,
    rate_hat -> rate, and the position error's tail decays at about -eta0 (the switching term
    linearised, k sgn(s) ~ eta0 s), not at -lam: Eq. (38) alone would leave it at 0."""
    eta0, ts = 0.1, 1e-3
    ctrl = SMCUDE(lam=[7.0], eta0=[eta0], D=[0.0], tf=[TF], observer_poles=[(-45.0, -90.0)], b=[B],
                  sample_time=ts)
    from udesmc.control import zoh
    ad, bd = zoh(np.array([[0, 1], [0, 0.0]]), np.array([[0, 0], [B, 1.0]]), ts)
    x = np.array([1e-3, 0.0])
    pos = []
    for _ in range(8000):
        tau = ctrl.output(x[:1], np.zeros(1), np.zeros(1), np.zeros(1))
        ctrl.advance(x[:1], tau)
        x = ad @ x + bd @ np.array([tau[0], D_CONST])
        pos.append(x[0])
    assert abs(ctrl.d_hat[0] - D_CONST) < 1e-5 and abs(ctrl.rate_hat[0] - x[1]) < 1e-6
    rate = np.log(pos[7999] / pos[3999]) / (4000 * ts)
    assert abs(rate + eta0) < 0.03 * eta0            # sampling and the fast modes shift it by ~1 %


@settings(max_examples=40, deadline=None)
@given(st.floats(0.5, 200), st.floats(0.5, 200), st.booleans())
def test_observer_gain_matches_acker(p1, p2, repeated):
    ct = pytest.importorskip("control")
    poles = [-p1, -p1] if repeated else [-p1, -p2]
    gain = observer_gain(poles)[0]
    acker = np.ravel(ct.place_acker(np.array([[0, 0], [1, 0.0]]), np.array([[1.0], [0.0]]), poles))
    assert_allclose(gain, acker, rtol=1e-9)


@pytest.mark.parametrize("kwargs, message", [
    (dict(b=[-1.0]), "b[joint 1] = -1.0: must be > 0"),
    (dict(b=[np.nan]), "b[joint 1] = nan: must be finite"),
    (dict(tf=[0.0]), "tf[joint 1] = 0.0: must be > 0"),
    (dict(observer_poles=[(-20.0, 5.0)]), "not in the open left half-plane"),
    (dict(observer_poles=[(-20.0, np.inf)]), "poles must be finite"),
    (dict(observer_poles=[(-2 + 1j, -3 - 1j)]), "conjugate pairs"),
    (dict(lam=[0.0]), "lam[joint 1] = 0.0: must be > 0"),
    (dict(eta0=[-0.1]), "eta0[joint 1] = -0.1: must be >= 0"),
    (dict(sample_time=0.0), "sample_time = 0.0: must be finite and > 0"),
])
def test_bad_inputs_are_refused(kwargs, message):
    args = dict(lam=[7.0], eta0=[0.1], D=[0.005], tf=[TF], observer_poles=[(-45.0, -90.0)], b=[B], sample_time=1e-3)
    args.update(kwargs)
    with pytest.raises(DesignError, match=message.replace("[", r"\[").replace("]", r"\]").replace("+", r"\+")):
        SMCUDE(**args)


def test_smc_needs_true_rate_and_pdude_validates():
    c = SMCUDE([7.0], [0.1], [0.0], [TF], [(-45.0, -90.0)], [B], sample_time=None)   # analysis only
    with pytest.raises(DesignError, match="no sample_time was given"):
        c.output(np.zeros(1), 0, 0, 0)
    with pytest.raises(DesignError, match="needs true_rate"):
        SMC([7.0], [0.1], [0.0], [B]).output(np.zeros(1), 0, 0, 0)
    with pytest.raises(DesignError, match=r"kd\[joint 2\] = -1.0: must be > 0"):
        PDUDE([1.0, 1.0], [1.0, -1.0], TF, [(-20.0, -55.0)] * 2, [B, B], 1e-3)
    with pytest.raises(DesignError, match="expected 2 values"):
        SMC([7.0, 1.0, 2.0], 0.1, 0.0, [B, B])
