"""The SMC law against Eq. (22) and (24)-(25) written out by hand, with the bound D > 0 and large |s|.

Every closed-loop reference of the suite uses ``conftest.reference_law``; this file checks the package's own
``feedback_law``, ``smc_feedback`` and ``switching_gain`` against it and against scalar arithmetic, joint by
joint, at random states whose surface values reach |s| = 50 rad/s, where k -> D + eta0, so that a lost D, a lost
eta0 or a flipped sign changes v by at least min(D) = 0.5 rad/s^2 (the tolerance is 1e-12 relative).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import reference_law
from udesmc.control.smc import feedback_law, sliding_surface, smc_feedback, switching_gain

K = 6


def _random_state(seed):
    rng = np.random.default_rng(seed)
    theta, rate = rng.normal(0.0, 2.0, K), rng.normal(0.0, 20.0, K)
    rp, rv, ra = rng.normal(0.0, 1.0, K), rng.normal(0.0, 1.0, K), rng.normal(0.0, 5.0, K)
    lam = rng.uniform(1.0, 30.0, K)
    D, eta0 = rng.uniform(0.5, 5.0, K), rng.uniform(0.1, 3.0, K)
    return theta, rate, rp, rv, ra, lam, D, eta0


def _scalar_law(theta, rate, rp, rv, ra, lam, D, eta0):
    """One joint, plain floats: Eq. (20) s, Eq. (24)-(25) k, Eq. (22) v (kp = 0, kv = lam)."""
    s = (rate - rv) + lam * (theta - rp)
    k = D + eta0 * abs(1.0 - math.exp(-abs(s)))
    sgn = 0.0 if s == 0.0 else math.copysign(1.0, s)
    return ra - lam * (rate - rv) - k * sgn, s


@pytest.mark.parametrize("seed", range(8))
def test_smc_law_equals_eq22_24_25_by_hand_with_a_bound_and_large_s(seed):
    theta, rate, rp, rv, ra, lam, D, eta0 = _random_state(seed)
    v, s = smc_feedback(theta, rate, rp, rv, ra, lam, D, eta0)
    assert np.abs(s).max() > 10.0                                   # the saturated part of k is exercised
    for j in range(K):
        vj, sj = _scalar_law(theta[j], rate[j], rp[j], rv[j], ra[j], lam[j], D[j], eta0[j])
        assert s[j] == pytest.approx(sj, rel=1e-12, abs=1e-12)
        assert v[j] == pytest.approx(vj, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(sliding_surface(theta, rate, rp, rv, lam), s, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(switching_gain(s, D, eta0), D + eta0 * (1.0 - np.exp(-np.abs(s))), rtol=1e-12)
    # where |s| is large k is within 1e-4 of D + eta0, so v + (D + eta0) sgn(s) is the linear part alone
    big = np.abs(s) > 10.0
    np.testing.assert_allclose((v + (D + eta0) * np.sign(s))[big], (ra - lam * (rate - rv))[big], rtol=0,
                               atol=1e-3 * np.max(D + eta0))


@pytest.mark.parametrize("seed", range(4))
def test_feedback_law_with_a_pd_part_equals_the_written_out_law(seed):
    theta, rate, rp, rv, ra, lam, D, eta0 = _random_state(seed)
    rng = np.random.default_rng(100 + seed)
    kp, kv = rng.uniform(1.0, 20.0, K), rng.uniform(1.0, 20.0, K)
    v, s = feedback_law(theta, rate, rp, rv, ra, kp, kv, lam, D, eta0)
    v_ref, s_ref = reference_law(theta, rate, rp, rv, ra, kp, kv, lam, D, eta0)
    np.testing.assert_allclose(s, s_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(v, v_ref, rtol=1e-12, atol=1e-12)
    # the PD law of Table 4 (lam = D = eta0 = 0) is v = ra - kv e_rate - kp e
    v_pd, _ = feedback_law(theta, rate, rp, rv, ra, kp, kv, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(v_pd, ra - kv * (rate - rv) - kp * (theta - rp), rtol=1e-12, atol=1e-12)


def test_reference_law_is_the_scalar_law():
    """The tests' shared reference against the scalar arithmetic (so both cannot be wrong the same way)."""
    for seed in range(4):
        theta, rate, rp, rv, ra, lam, D, eta0 = _random_state(seed)
        v, s = reference_law(theta, rate, rp, rv, ra, 0.0, lam, lam, D, eta0)
        for j in range(K):
            vj, sj = _scalar_law(theta[j], rate[j], rp[j], rv[j], ra[j], lam[j], D[j], eta0[j])
            assert (v[j], s[j]) == (pytest.approx(vj, rel=1e-12, abs=1e-12), pytest.approx(sj, rel=1e-12, abs=1e-12))


def test_on_the_surface_the_switching_term_vanishes_and_d_decides_the_jump():
    """s = 0: v is the linear part (sgn(0) = 0); just off it, v jumps by D sgn(s) (k(0+) = D, Eq. 24)."""
    lam, D, eta0 = np.full(2, 7.0), np.array([0.5, 2.0]), np.array([0.1, 1.0])
    e = np.array([0.01, -0.02])
    rate = -lam * e                                                  # s = 0 exactly
    v0, s0 = smc_feedback(e, rate, 0.0, 0.0, 0.0, lam, D, eta0)
    np.testing.assert_array_equal(s0, 0.0)
    np.testing.assert_allclose(v0, -lam * rate, rtol=1e-15)
    eps = 1e-9
    v_plus, _ = smc_feedback(e, rate + eps, 0.0, 0.0, 0.0, lam, D, eta0)
    v_minus, _ = smc_feedback(e, rate - eps, 0.0, 0.0, 0.0, lam, D, eta0)
    np.testing.assert_allclose(v_minus - v_plus, 2.0 * D, rtol=1e-6)
