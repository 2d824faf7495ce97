"""Eq. (37)-(39): the printed error system, the loop as implemented, and the verification."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose

from udesmc.config import load_gains
from udesmc.control import observer_gain
from udesmc.control._spectra import charpoly, poly_from_roots, spectrum_match
from udesmc.control.observer import plant_matrices
from udesmc.linear import LoopParameters, implemented_loop, implemented_system, printed_matrix, verify_eq39
from test_linear_loop import implemented_error_matrix, implemented_matrix, interconnect_loop

G = load_gains().smc_ude
B = np.array([0.056, 0.19, 1.5, 0.057, 0.19, 1.5])


def table2(linearise=False):
    return LoopParameters.from_gains(G, B, linearise_switching=linearise)


def test_printed_matrix_is_the_block_matrix_of_eq38():
    p = table2()
    for j in range(6):
        A, Bm, Bd, C = plant_matrices(p.b[j])
        K = np.array([[0.0, p.lam[j] / p.b[j]]])                 # Eq. (31)
        L = observer_gain(G.observer_poles[j])[0].reshape(2, 1)
        z = np.zeros((2, 1))
        blk = np.block([[A - Bm @ K, -Bm @ K, z], [np.zeros((2, 2)), A - L @ C, Bd],
                        [np.zeros((1, 4)), np.array([[-1 / p.tf[j]]])]])
        assert_allclose(printed_matrix(p.kp[j], p.kv[j], p.beta1[j], p.beta2[j], p.tf[j]), blk, rtol=1e-15)


def test_eq39_verified_for_table2_with_the_defective_double_eigenvalue():
    v = verify_eq39(table2())
    assert v.ok
    for jv in v.joints:
        assert jv.zero_eigenvalue and jv.stability == "marginal"
        assert jv.charpoly_error <= jv.charpoly_tolerance
        assert np.all(jv.errors <= jv.tolerance)
        assert not jv.implemented_matches_eq39                    # the loop as implemented differs
        assert jv.linearised_stability == "asymptotic"
        assert_allclose(np.max(jv.linearised.real), -0.1, rtol=1e-9)   # -eta0
    for j in (2, 4, 5):                                           # joints 3, 5, 6: observer pole -20 = -1/t_f
        assert v.joints[j].multiplicity.max() == 2
    assert [jv.multiplicity.max() for jv in v.joints] == [1, 1, 2, 1, 2, 2]
    d = v.to_dict()
    assert set(d) == {"ok", "joints"} and {"joint", "predicted", "computed", "max_error", "charpoly_error",
                                           "zero_eigenvalue", "implemented", "verdict"} <= set(d["joints"][0])


def test_defective_eigenvalue_is_only_good_to_sqrt_eps_after_a_similarity_transform():
    """A random similarity transform spoils the double root to ~sqrt(eps) but the verification still passes,
    while a genuine 1e-3 change of one eigenvalue is detected."""
    p = table2()
    A = printed_matrix(p.kp[2], p.kv[2], p.beta1[2], p.beta2[2], p.tf[2])
    pred = [0.0, -6.5, -20.0, -20.0, -55.0]
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(20):
        T = rng.normal(size=(5, 5))
        m = spectrum_match(T @ A @ np.linalg.inv(T), pred)
        assert m.ok
        worst = max(worst, m.errors[np.array(pred) == -20.0].max())
    assert worst > 1e3 * np.finfo(float).eps * 55                # far beyond a simple eigenvalue's accuracy
    bad = spectrum_match(A, [0.0, -6.5, -20.0, -20.001, -55.0])
    assert not bad.ok


@settings(max_examples=60, deadline=None)
@given(lam=st.floats(0.5, 30), p1=st.floats(1, 200), p2=st.floats(1, 200), tf=st.floats(0.002, 0.5),
       case=st.sampled_from(["distinct", "repeated_observer", "observer_equals_filter", "triple"]))
def test_eq39_holds_for_random_stable_gains(lam, p1, p2, tf, case):
    if case == "repeated_observer":
        p2 = p1
    elif case == "observer_equals_filter":
        p1 = 1.0 / tf
    elif case == "triple":
        p1 = p2 = 1.0 / tf
    poles = [-p1, -p2]
    beta = observer_gain(poles)[0]
    one = np.ones(1)
    p = LoopParameters(b=one, kp=0 * one, kv=lam * one, beta1=beta[:1], beta2=beta[1:], tf=tf * one, lam=lam * one,
                       eta0=0.1 * one, D=0 * one)
    jv = verify_eq39(p).joints[0]
    assert jv.ok, jv.verdict
    assert_allclose(np.sort(jv.predicted.real), np.sort([0.0, -lam, -p1, -p2, -1 / tf]), rtol=1e-6, atol=1e-9)


def test_implemented_charpoly_is_the_cubic_times_the_controller_quadratic():
    p = table2()
    for j in range(6):
        A = implemented_error_matrix(p.kp[j], p.kv[j], p.beta1[j], p.beta2[j], p.tf[j])
        expected = np.polymul([1.0, p.kv[j], p.kp[j]], [1.0, p.beta1[j], p.beta2[j], p.beta2[j] / p.tf[j]])
        assert_allclose(charpoly(A), expected, rtol=1e-12)
        printed = np.polymul(np.polymul([1.0, p.kv[j], p.kp[j]], [1.0, p.beta1[j], p.beta2[j]]), [1.0, 1 / p.tf[j]])
        assert not np.allclose(expected, printed, rtol=1e-3)


@pytest.mark.parametrize("linearise", [False, True])
def test_construction_b_matches_interconnect_and_hand_assembly(linearise):
    pytest.importorskip("control")
    p = table2(linearise)
    for j in range(6):
        sys_b = implemented_system(p, j)
        assert list(sys_b.state_labels) == ["e_c1", "e_c2", "e_o1", "e_o2", "d_tilde"]
        assert list(sys_b.input_labels) == ["d_dot"]
        hand = implemented_error_matrix(p.kp[j], p.kv[j], p.beta1[j], p.beta2[j], p.tf[j])
        assert_allclose(sys_b.A, hand, rtol=1e-10, atol=1e-9)
        assert_allclose(np.ravel(sys_b.B), [0, 0, 0, 0, 1], atol=1e-12)
        loop = implemented_system(p, j, in_error_coordinates=False)
        A_ct, _ = interconnect_loop(p, j)
        assert_allclose(loop.A, A_ct, rtol=1e-12, atol=1e-9)
        assert_allclose(loop.A, implemented_matrix(p.kp[j], p.kv[j], p.beta1[j], p.beta2[j], p.tf[j]),
                        rtol=1e-12, atol=1e-9)


def test_construction_b_decay_rate_from_a_time_response():
    """Independent of any eigenvalue routine: the e_c1 tail of the linearised loop decays at -eta0."""
    ct = pytest.importorskip("control")
    p = table2(linearise=True)
    sys_b = implemented_system(p, 2)
    t = np.linspace(0, 40, 4001)
    resp = ct.initial_response(sys_b, T=t, X0=[1e-3, 0, 0, 0, 0])
    e = np.asarray(resp.outputs)[0]
    rate = np.log(abs(e[-1]) / abs(e[2000])) / (t[-1] - t[2000])
    assert_allclose(rate, -0.1, rtol=1e-3)


def test_plot_returns_a_figure():
    from matplotlib.figure import Figure

    out = verify_eq39(table2()).plot()
    assert isinstance(out.figure, Figure) and out.axes[0].get_xlabel() == "real part (1/s)"


def test_a_badly_scaled_matrix_keeps_a_meaningful_eigenvalue_tolerance():
    """Observer gains of 1e5 scale the error system's matrix badly; its eigenvalues stay well conditioned, so
    the check must still tell -3 from -3.001 (with ||A||_2 as the scale it allowed hundreds of 1/s)."""
    from udesmc.control._spectra import spectrum_match

    m = np.array([[-1.0, 2.0, 0.5], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
    t = np.diag([1.0, 1e5, 1e10])
    a = np.linalg.solve(t, m @ t)                       # similar to m: same eigenvalues, ||a|| ~ 1e10
    assert np.linalg.norm(a, 2) > 1e9
    good = spectrum_match(a, [-1.0, -2.0, -3.0])
    assert good.ok and np.all(good.tolerance < 1e-8), good.tolerance
    assert not spectrum_match(a, [-1.0, -2.0, -3.001]).ok
    # a double root keeps its sqrt(eps)-sized tolerance (good to about sqrt(eps) relative)
    d = spectrum_match(np.array([[-2.0, 1.0], [0.0, -2.0]]), [-2.0, -2.0])
    assert d.ok and d.multiplicity.tolist() == [2, 2] and d.tolerance.min() > 1e-7
