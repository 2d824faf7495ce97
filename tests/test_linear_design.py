"""Gain design: placement (repeated poles included), round trips, the estimator placed as implemented."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose

from udesmc.control._spectra import charpoly, charpoly_error
from udesmc.errors import DesignError
from udesmc.linear import design_estimator, design_joint, evaluate_designs
from test_linear_loop import implemented_error_matrix
from udesmc.linear.robustness import stable_r_range


@pytest.mark.parametrize("poles", [(-20.0, -55.0), (-20.0, -20.0), (-20.0, -20.0 - 1e-7), (-3 + 4j, -3 - 4j)])
def test_observer_placement_round_trip(poles):
    d = design_joint(poles, lam=6.5, tf=0.05, b=0.19)
    a_lc = np.array([[-d.L[0], 1.0], [-d.L[1], 0.0]])
    assert_allclose(charpoly(a_lc), np.real(np.poly(poles)), rtol=1e-12)
    assert_allclose(np.sort_complex(d.observer_poles), np.sort_complex(np.asarray(poles, complex)), atol=1e-6)
    assert_allclose(d.K, [0.0, 6.5 / 0.19])
    assert_allclose(np.sort(d.poles.real), np.sort(np.r_[0.0, -6.5, np.real(poles), -20.0]), atol=1e-4)
    assert d.k_max == pytest.approx(0.105)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(1.0, 300.0), min_size=3, max_size=3), st.floats(0.5, 20))
def test_estimator_placement_round_trip(mags, lam):
    poles = -np.array(mags)
    d = design_estimator(poles, lam=lam)
    # the loop as implemented has exactly these poles (and 0, -lam from the printed K)
    A = implemented_error_matrix(0.0, lam, d.L[0], d.L[1], d.tf)
    scale = max(1.0, np.abs(poles).max(), lam)
    assert charpoly_error(charpoly(A), np.polymul([1.0, lam, 0.0], np.poly(poles)), scale) < 1e-12
    assert d.tf > 0 and np.all(d.L > 0)
    # and the design fed back through the paper's form gives the same gains
    again = design_joint(d.observer_poles, lam, d.tf)
    assert_allclose(again.L, d.L, rtol=1e-9)


def test_table2_joint3_estimator_as_implemented():
    """Table 2's joint 3 (-20, -55) with t_f = 0.05 places the estimator at the cubic's roots, not at
    (-20, -55, -20): placing (-20, -55, -20) as implemented needs other gains."""
    d = design_joint([-20.0, -55.0], lam=6.5, tf=0.05)
    cubic = np.roots([1, 75.0, 1100.0, 22000.0])
    assert_allclose(np.sort_complex(d.implemented), np.sort_complex(np.r_[0.0, -6.5, cubic]), atol=1e-8)
    e = design_estimator([-20.0, -55.0, -20.0], lam=6.5)
    assert_allclose(e.L, [95.0, 2600.0])                 # (s + 20)(s + 55)(s + 20) = s^3 + 95 s^2 + 2600 s + 22000
    assert_allclose(e.tf, 2600.0 / 22000.0)


@pytest.mark.parametrize("call, message", [
    (lambda: design_joint([-20.0, 3.0], 6.5, 0.05), "pole 3 is not in the open left half-plane"),
    (lambda: design_joint([-20.0, np.nan], 6.5, 0.05), "poles must be finite"),
    (lambda: design_joint([-20.0, -55.0], 6.5, 0.0), "tf = 0.0: must be finite and > 0"),
    (lambda: design_joint([-20.0, -55.0], 6.5, -1.0), "tf = -1.0: must be finite and > 0"),
    (lambda: design_joint([-20.0, -55.0], -6.5, 0.05), "lam = -6.5: must be finite and > 0"),
    (lambda: design_joint([-20.0, -55.0], np.inf, 0.05), "lam = inf: must be finite and > 0"),
    (lambda: design_joint([-20.0, -55.0], 6.5, 0.05, eta0=-1), r"eta0\[joint 1\] = -1.0: must be >= 0"),
    (lambda: design_joint([-20.0, -55.0], 6.5, 0.05, b=0.0), "b = 0.0: must be finite and > 0"),
    (lambda: design_joint([-2 + 1j, -2 + 1j], 6.5, 0.05), "conjugate pairs"),
    (lambda: design_joint([-20.0], 6.5, 0.05), "expected 2 poles"),
    (lambda: design_estimator([1.0, 2.0, 3.0], 6.5), "no t_f > 0 can place them"),
    (lambda: design_estimator([-1.0, -2.0, 3.0], 6.5), "no t_f > 0 can place them"),
    (lambda: design_estimator([1 + 5j, 1 - 5j, -10.0], 6.5), "not in the open left half-plane"),
    (lambda: design_estimator([-1.0, -2.0], 6.5), "expected 3 poles"),
])
def test_bad_design_inputs_are_refused(call, message):
    with pytest.raises(DesignError, match=message):
        call()


def test_evaluate_designs_matches_one_by_one():
    rng = np.random.default_rng(0)
    n = 200
    lam, eta0 = rng.uniform(1, 20, n), rng.uniform(0.05, 3, n)
    poles = -rng.uniform(5, 200, (n, 3))
    c = np.array([np.poly(p) for p in poles])
    beta1, beta2, tf = c[:, 1], c[:, 2], c[:, 2] / c[:, 3]
    batch = evaluate_designs(lam, eta0, beta1, beta2, tf)
    for i in range(0, n, 17):
        eig = np.linalg.eigvals(implemented_error_matrix(eta0[i] * lam[i], lam[i] + eta0[i], beta1[i], beta2[i], tf[i]))
        assert_allclose(batch.margin[i], -eig.real.max(), rtol=1e-9)
        assert_allclose(np.sort_complex(batch.spectra[i]), np.sort_complex(eig), rtol=1e-9)
        lo, hi = stable_r_range(eta0[i] * lam[i], lam[i] + eta0[i], beta1[i], beta2[i], tf[i])
        assert_allclose([batch.r_min[i], batch.r_max[i]], [lo, hi])
    assert_allclose(batch.margin, np.minimum(eta0, np.minimum(lam, -poles.max(axis=1))), rtol=1e-7)
