"""The one composer of the loop as implemented (udesmc.linear.loop) against independent constructions.

The references below are the constructions the library used to keep beside the composer: the loop
written out by hand (its closed form, states and error coordinates), ``control.interconnect`` of the
python-control blocks, the coupled matrix assembled from the hand-written joint loop and the
controller's output re-derived by hand, and the SMC baseline's 2 x 2 loop with its own ``expm``.
Other test modules import them from here.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import expm

from udesmc.config import load_gains
from udesmc.control import PDUDE, SMC, SMCUDE, Estimator
from udesmc.control.estimator import discretise_matrices, estimator_matrices
from udesmc.errors import DesignError
from udesmc.linear import LoopParameters, implemented_loop
from udesmc.linear.error_system import _stack, to_error_system
from udesmc.linear.loop import realisation
from udesmc.linear.robustness import coupled_eigenvalues, tracking_error_amplitude

GAINS = load_gains()
G = GAINS.smc_ude
B = np.array([0.056, 0.19, 1.5, 0.057, 0.19, 1.5])


# --- independent references ------------------------------------------------------------------------------

def implemented_matrix(kp, kv, beta1, beta2, tf, r=1.0):
    """The loop by hand, states (theta, theta_dot, x_hat1, x_hat2, z), plant gain r b (b cancels)."""
    kp, kv, beta1, beta2, tf, r = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                                         for x in (kp, kv, beta1, beta2, tf, r)))
    z, o = np.zeros(kp.shape), np.ones(kp.shape)
    return _stack([[z, o, z, z, z],
                   [-r * kp, z, z, -r * (kv + 1.0 / tf), r / tf],
                   [beta1, z, -beta1, o, z],
                   [beta2 - kp, z, -beta2, -kv, z],
                   [-kp, z, z, -kv, z]], kp.shape)


def implemented_error_matrix(kp, kv, beta1, beta2, tf):
    """The loop by hand in error coordinates (e_c1, e_c2, e_o1, e_o2, d_tilde), b_true = b."""
    kp, kv, beta1, beta2, tf = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (kp, kv, beta1, beta2, tf)))
    z, o = np.zeros(kp.shape), np.ones(kp.shape)
    return _stack([[z, o, z, z, z],
                   [-kp, -kv, z, -kv, -o],
                   [z, z, -beta1, o, z],
                   [z, z, -beta2, z, o],
                   [z, z, -beta2 / tf, z, z]], kp.shape)


def feedback_row(p):
    """tau = f . (theta, theta_dot, x_hat1, x_hat2, z) per joint, re-derived by hand: (-kp theta - kv x_hat2 - d_hat) / b."""
    f = np.zeros((p.n_joints, 5))
    f[:, 0] = -p.kp
    f[:, 3] = -(p.kv + 1.0 / p.tf)
    f[:, 4] = 1.0 / p.tf
    return f / p.b[:, None]


def coupled_reference(p, M):
    """The joints' hand-written loops (r = 0) plus theta'' = M tau with the hand-derived tau."""
    M = np.asarray(M, dtype=float)
    K = p.n_joints
    base = implemented_matrix(p.kp, p.kv, p.beta1, p.beta2, p.tf, 0.0)
    A = np.zeros(M.shape[:-2] + (5 * K, 5 * K))
    f = feedback_row(p)
    for i in range(K):
        A[..., 5 * i:5 * i + 5, 5 * i:5 * i + 5] = base[i]
        for k in range(K):
            A[..., 5 * i + 1, 5 * k:5 * k + 5] += M[..., i, k, None] * f[k]
    return A


def coupled_sampled_reference(p, M, ts, hold="zoh"):
    """The sampled coupled loop: closed-form ZOH of theta'' = M tau, the estimators from Estimator.discretise."""
    M = np.asarray(M, dtype=float)
    K = p.n_joints
    est = Estimator(p.b, p.observer_gain(), p.tf).discretise(ts, hold)
    f = feedback_row(p)
    A = np.zeros(M.shape[:-2] + (5 * K, 5 * K))
    for i in range(K):
        blk = np.zeros((5, 5))
        blk[0, :2] = [1.0, ts]
        blk[1, 1] = 1.0
        blk[2:, 2:] = est.Ad[i]
        blk[2:, 0] += est.Bd[i][:, 0]
        blk[2:, :] += est.Bd[i][:, 1:2] @ f[i][None, :]
        A[..., 5 * i:5 * i + 5, 5 * i:5 * i + 5] = blk
        for k in range(K):
            A[..., 5 * i, 5 * k:5 * k + 5] += 0.5 * ts * ts * M[..., i, k, None] * f[k]
            A[..., 5 * i + 1, 5 * k:5 * k + 5] += ts * M[..., i, k, None] * f[k]
    if est.theta_next is not None:
        for i in range(K):
            A[..., 5 * i + 2:5 * i + 5, :] += est.theta_next[i][:, None] * A[..., 5 * i:5 * i + 1, :]
    return A


def interconnect_loop(p, j, r=1.0):
    """``control.interconnect`` of plant, estimator and controller of joint j: (A, E) in the composer's states."""
    import control as ct

    from udesmc.linear import controller_system, plant_system

    est = Estimator(p.b[j:j + 1], p.observer_gain()[j:j + 1], p.tf[j:j + 1])
    zero_ref = ct.ss(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((3, 0)), np.zeros((3, 0)),
                     outputs=["ref_pos", "ref_vel", "ref_acc"], name="reference")
    loop = ct.interconnect(
        [plant_system(r * p.b[j], name="plant"), est.linear_system(0, name="estimator"),
         controller_system(p, j, name="controller"), zero_ref],
        connections=[["plant.tau", "controller.tau"], ["estimator.tau", "controller.tau"],
                     ["estimator.theta", "plant.theta"], ["controller.theta", "plant.theta"],
                     ["controller.x_hat2", "estimator.x_hat2"], ["controller.d_hat", "estimator.d_hat"],
                     ["controller.ref_pos", "reference.ref_pos"], ["controller.ref_vel", "reference.ref_vel"],
                     ["controller.ref_acc", "reference.ref_acc"]],
        inplist=["plant.d"], inputs=["d"], outlist=["plant.theta"], outputs=["theta"],
        ignore_outputs=["plant.theta_dot", "estimator.x_hat1"])
    names = list(loop.state_labels)
    order = [next(i for i, n in enumerate(names) if n.endswith(s) and n.startswith(sys))
             for sys, s in (("plant", "theta"), ("plant", "theta_dot"), ("estimator", "x_hat1"),
                            ("estimator", "x_hat2"), ("estimator", "z"))]
    return np.asarray(loop.A)[np.ix_(order, order)], np.asarray(loop.B)[order]


def smc_reference(lam, eta0, r, ts=None):
    """The SMC baseline's 2 x 2 loop (true rates, switching term linearised); sampled with its own expm."""
    A = np.array([[0.0, 1.0], [-r * lam * eta0, -r * (lam + eta0)]])
    if ts is None:
        return A
    aug = np.zeros((3, 3))
    aug[0, 1], aug[1, 2] = 1.0, r
    E = expm(aug * ts)
    return E[:2, :2] - E[:2, 2:] @ np.array([[lam * eta0, lam + eta0]])


def table2(linearise=False):
    return LoopParameters.from_gains(G, B, linearise_switching=linearise)


def spd(seed, k=6, n=3):
    X = np.random.default_rng(seed).standard_normal((n, k, k))
    return X @ X.transpose(0, 2, 1) + k * np.eye(k)


# --- the composer against them -------------------------------------------------------------------------------

@pytest.mark.parametrize("linearise", [False, True])
def test_per_joint_loop_against_the_hand_written_loop_and_its_error_coordinates(linearise):
    p = table2(linearise)
    r = np.array([0.3, 1.0, 1.7])
    loop = implemented_loop(p, r=r[:, None])
    assert loop.A.shape == (3, 6, 5, 5) and loop.states == ["theta", "theta_dot", "x_hat1", "x_hat2", "z"]
    ref = implemented_matrix(p.kp, p.kv, p.beta1, p.beta2, p.tf, r[:, None])
    assert_allclose(loop.A, ref, rtol=1e-13, atol=1e-12)
    one = implemented_loop(p)
    for j in range(6):
        Ae, Be = to_error_system(one.A[j], one.E[j], p.tf[j])
        assert_allclose(Ae, implemented_error_matrix(p.kp[j], p.kv[j], p.beta1[j], p.beta2[j], p.tf[j]),
                        rtol=1e-12, atol=1e-10)
        assert_allclose(Be.ravel(), [0, 0, 0, 0, 1], atol=1e-12)


@pytest.mark.parametrize("linearise", [False, True])
def test_per_joint_loop_against_control_interconnect(linearise):
    pytest.importorskip("control")
    p = table2(linearise)
    loop = implemented_loop(p, r=1.4)
    for j in range(6):
        A, E = interconnect_loop(p, j, 1.4)
        assert_allclose(loop.A[j], A, rtol=1e-12, atol=1e-9)
        assert_allclose(loop.E[j], E, atol=1e-15)


def test_coupled_loop_against_the_hand_assembly():
    p = table2(True)
    M = spd(1)
    loop = implemented_loop(p, M)
    assert loop.A.shape == (3, 30, 30) and loop.B.shape == (3, 30, 18) and loop.states[5] == "theta[2]"
    assert_allclose(loop.A, coupled_reference(p, M), rtol=1e-13, atol=1e-12 * np.abs(loop.A).max())
    for hold in ("zoh", "foh"):
        Ad = implemented_loop(p, M, sample_time=1e-3, hold=hold).A
        assert_allclose(Ad, coupled_sampled_reference(p, M, 1e-3, hold), rtol=1e-12, atol=1e-14)


def test_coupled_loop_reduces_to_the_joint_loops_for_a_diagonal_input_matrix():
    p = table2(True)
    r = np.array([0.5, 1.0, 1.5, 2.0, 0.8, 1.2])
    for ts in (None, 1e-3):
        for hold in ("zoh", "foh"):
            A = implemented_loop(p, np.diag(r * p.b), sample_time=ts, hold=hold).A
            per_joint = implemented_loop(p, r=r, sample_time=ts, hold=hold).A
            off = A.copy()
            for j in range(6):
                s = slice(5 * j, 5 * j + 5)
                assert_allclose(A[s, s], per_joint[j], rtol=1e-12, atol=1e-13)
                off[s, s] = 0
            assert not off.any()


def test_the_controller_is_read_not_re_derived():
    """A controller and the LoopParameters read from it give the same loop; a coupled nominal model's
    controller (tau = H0 a, estimator fed B0 tau) on H*^-1 equals the unit-gain parameters on H*^-1 H0."""
    M = spd(2)
    for ctrl in (SMCUDE.from_gains(G, B, None), PDUDE.from_gains(GAINS.pd_ude, B, None)):
        for lin in (False, True):
            p = LoopParameters.from_controller(ctrl, lin)
            assert_allclose(implemented_loop(ctrl, M, linearise_switching=lin).A, implemented_loop(p, M).A,
                            rtol=1e-14, atol=1e-12)
            assert_allclose(implemented_loop(ctrl, r=1.3, sample_time=1e-3, hold="foh", linearise_switching=lin).A,
                            implemented_loop(p, r=1.3, sample_time=1e-3, hold="foh").A, rtol=1e-14, atol=1e-15)
    H0 = np.linalg.inv(spd(3, n=1)[0])                  # a full nominal inertia
    ctrl = SMCUDE(np.full(6, 10.0), 3.0, 0.0, 0.01, [-60.0, -150.0], np.linalg.inv(H0), None)
    p = LoopParameters.from_controller(ctrl, True)
    assert np.all(p.b == 1.0)
    assert_allclose(implemented_loop(ctrl, M, linearise_switching=True).A, implemented_loop(p, M @ H0).A,
                    rtol=1e-12, atol=1e-10)


def test_smc_baseline_is_the_composer_with_an_empty_estimator():
    ctrl = SMC.from_gains(GAINS.smc, B)
    r = 1.3
    loop = implemented_loop(ctrl, r=r, linearise_switching=True)
    assert loop.A.shape == (6, 2, 2) and loop.states == ["theta", "theta_dot"]
    sampled = implemented_loop(ctrl, r=r, sample_time=2e-3, linearise_switching=True)
    for j in range(6):
        lam, eta0 = ctrl.lam[j], ctrl.eta0[j]
        assert_allclose(loop.A[j], smc_reference(lam, eta0, r), rtol=1e-15)
        assert_allclose(sampled.A[j], smc_reference(lam, eta0, r, 2e-3), rtol=1e-12, atol=1e-15)
    assert_allclose(np.sort(sampled.spectrum().real, axis=-1), np.sort(loop.eigenvalues().real, axis=-1), rtol=0.1)
    with pytest.raises(DesignError, match="hold"):
        implemented_loop(ctrl, sample_time=1e-3, hold="none")
    with pytest.raises(DesignError, match="input_matrix"):
        implemented_loop(ctrl, np.eye(5))


def test_modal_evaluation_equals_the_coupled_matrix():
    """Joints sharing one realisation: eigenvalues and the steady-state response through the modes of M T
    equal those of the 30 x 30 coupled loop, continuous and sampled with both holds."""
    from dataclasses import replace

    from udesmc.config import load_scenario
    from udesmc.linear.robustness import reference_phasors

    p = table2(True)
    p = replace(p, kp=np.full(6, 40.0), kv=np.full(6, 14.0), beta1=np.full(6, 300.0), beta2=np.full(6, 2.6e4),
                tf=np.full(6, 0.02))
    assert realisation(p).shared() and not realisation(table2(True)).shared()
    S = spd(4)
    S = S / np.linalg.eigvalsh(S).max(axis=-1)[:, None, None]          # effective gains r in (0, 1]
    M = np.sqrt(B)[:, None] * S * np.sqrt(B)[None, :]
    comps = reference_phasors(load_scenario().reference)
    for ts, hold in ((None, "zoh"), (1e-3, "zoh"), (1e-3, "foh")):
        modal = np.sort_complex(coupled_eigenvalues(p, M, ts, hold))
        full = np.sort_complex(implemented_loop(p, M, sample_time=ts, hold=hold).eigenvalues())
        assert_allclose(modal, full, rtol=1e-9)
        amp = tracking_error_amplitude(p, M, comps, ts, hold)
        # the same from the 30 x 30 coupled loop's own response
        A = implemented_loop(p, M, sample_time=ts, hold=hold)
        s = [1j * w if ts is None else np.exp(1j * w * ts) for w, _ in comps]
        total = 0.0
        for (w, P), z in zip(comps, s):
            if not np.any(P):
                continue
            ref = np.stack([P, 1j * w * P, -w * w * P], axis=-1).reshape(-1)
            X = np.linalg.solve(z * np.eye(30) - A.A, (A.B @ ref)[..., None])[..., 0]
            total = total + np.abs(X[..., 0::5] - P)
        assert np.all(np.isfinite(amp))
        assert_allclose(amp, total.max(axis=0), rtol=1e-9)


def test_batched_estimator_matrices_and_discretisation_are_the_simulation_s():
    est = Estimator.from_poles(B, G.observer_poles, G.tf)
    A, Bm, C, D = estimator_matrices(est.b, est.observer_gain, est.tf)
    for j in range(6):
        for batch, one in zip((A, Bm, C, D), est.matrices(j)):
            assert np.array_equal(batch[j], one)
    for hold in ("zoh", "foh"):
        d = est.discretise(1e-3, hold)
        ad, bd, g1 = discretise_matrices(A, Bm, 1e-3, hold)
        assert np.array_equal(d.Ad, ad) and np.array_equal(d.Bd, bd)
        assert (g1 is None) == (d.theta_next is None) and (g1 is None or np.array_equal(g1, d.theta_next))
        # a per-joint sample time batches like the joints
        ad2, _, _ = discretise_matrices(A, Bm, np.array([1e-3, 2e-3, 1e-3, 1e-3, 1e-3, 1e-3]), hold)
        assert_allclose(ad2[1], est.discretise(2e-3, hold).Ad[1], rtol=1e-15)


def test_small_matrix_work_limits_blas_to_one_thread_and_restores_it():
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from udesmc.linear._threads import single_blas_thread

    def blas_threads():
        return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]

    before = blas_threads()
    if not before:
        pytest.skip("no BLAS library loaded that threadpoolctl can see")
    with single_blas_thread():
        assert blas_threads() == [1] * len(before)
        with single_blas_thread():
            assert blas_threads() == [1] * len(before)
        assert blas_threads() == [1] * len(before)
    assert blas_threads() == before
