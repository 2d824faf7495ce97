"""Robustness: b mismatch (exact range against a sweep), sampling (against control.sample_system), the
coupled robot (against the per-joint loops), and the design search."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from udesmc.config import load_gains, load_scenario
from udesmc.errors import DesignError
from udesmc.linear import LoopParameters, implemented_loop, mismatch_sweep, propose_design, stable_r_range
from udesmc.linear.robustness import (coupled_loop, input_gain_spread, max_stable_sample_time, reference_phasors,
                                      sampled_r_range, tracking_error_amplitude)
from test_linear_loop import feedback_row, implemented_matrix


def sampled_loop_matrix(p, j, r, ts, hold="zoh"):
    """The composer's sampled loop of joint j (r batched)."""
    return implemented_loop(p.joint(j), r=np.asarray(r, dtype=float)[..., None], sample_time=ts, hold=hold).A[..., 0, :, :]


def coupled_matrix(p, M):
    return implemented_loop(p, M).A


def coupled_sampled_matrix(p, M, ts, hold="zoh"):
    return implemented_loop(p, M, sample_time=ts, hold=hold).A

G = load_gains().smc_ude
B = np.array([0.056, 0.19, 1.5, 0.057, 0.19, 1.5])


@pytest.fixture(scope="module")
def lin():
    return LoopParameters.from_gains(G, B, linearise_switching=True)


@pytest.fixture(scope="module")
def robots():
    import udesmc.model

    robot = udesmc.model.load()
    sc = load_scenario()
    p = sc.plant
    true = robot.with_params(robot.params.scaled(link_mass=p.link_mass_scale, link_inertia=p.link_inertia_scale,
                                                 base_mass=p.base_mass_scale, base_inertia=p.base_inertia_scale))
    from udesmc.config.reference import reference

    t = np.linspace(0.0, sc.reference.stop_time, 25)
    return robot, true, reference(sc.reference, t)[0], t, sc


def _max_real(p, j, r):
    return np.linalg.eigvals(implemented_matrix(p.kp[j], p.kv[j], p.beta1[j], p.beta2[j], p.tf[j], r)).real.max()


def test_exact_r_range_against_a_dense_sweep(lin):
    lo, hi = stable_r_range(lin.kp, lin.kv, lin.beta1, lin.beta2, lin.tf)
    for j in range(6):
        assert _max_real(lin, j, hi[j] * (1 - 1e-6)) < 0 < _max_real(lin, j, hi[j] * (1 + 1e-6))
        assert _max_real(lin, j, lo[j] * (1 + 1e-6)) < 0 < _max_real(lin, j, lo[j] * (1 - 1e-6))
        r = np.geomspace(lo[j] * 1.001, hi[j] * 0.999, 300)
        assert all(_max_real(lin, j, x) < 0 for x in r[::10])
    assert_allclose(hi, [5.5174, 2.9543, 3.3166, 4.1863, 3.7119, 3.7119], rtol=1e-4)


def test_printed_k_is_marginal_for_every_r():
    p = LoopParameters.from_gains(G, B)
    for r in (0.1, 1.0, 2.0):
        assert abs(_max_real(p, 0, r)) < 1e-9           # the eigenvalue at 0 stays
    assert np.all(np.isnan(stable_r_range(p.kp, p.kv, p.beta1, p.beta2, p.tf)[0]))


def test_sampled_loop_against_control_sample_system(lin):
    ct = pytest.importorskip("control")
    from udesmc.control import Estimator
    from udesmc.linear import plant_system

    ts, j, r = 2e-3, 2, 1.7
    plant_d = ct.sample_system(plant_system(r * lin.b[j]), ts, method="zoh")
    est = Estimator(lin.b[j:j + 1], lin.observer_gain()[j:j + 1], lin.tf[j:j + 1])
    est_d = ct.sample_system(est.linear_system(0), ts, method="zoh")
    f = feedback_row(lin)[j]
    M = np.zeros((5, 5))
    M[:2, :2] = plant_d.A
    M[:2, :] += plant_d.B[:, :1] @ f[None, :]
    M[2:, 2:] = est_d.A
    M[2:, 0] += est_d.B[:, 0]
    M[2:, :] += est_d.B[:, 1:2] @ f[None, :]
    assert_allclose(sampled_loop_matrix(lin, j, r, ts), M, rtol=1e-9, atol=1e-12)


def test_sampled_range_tends_to_continuous_and_largest_sample_time(lin):
    lo, hi = stable_r_range(lin.kp, lin.kv, lin.beta1, lin.beta2, lin.tf)
    s_lo, s_hi = sampled_r_range(lin, 1, 1e-5)
    assert_allclose([s_lo, s_hi], [lo[1], hi[1]], rtol=2e-3)
    s_lo, s_hi = sampled_r_range(lin, 1, 1e-3)
    assert s_hi < hi[1]                                   # sampling costs gain margin
    ts = max_stable_sample_time(lin, 0)
    rho = lambda t: np.abs(np.linalg.eigvals(sampled_loop_matrix(lin, 0, 1.0, t))).max()
    assert rho(ts * 0.999) < 1 < rho(ts * 1.001)
    assert 0.02 < ts < 0.05
    sweep = mismatch_sweep(lin, r=np.geomspace(0.5, 8, 30), sample_time=1e-3)
    assert_allclose(sweep.r_range[:, 1], hi)
    assert sweep.r_range_sampled.shape == (6, 2) and sweep.plot().axes[-1].get_xlabel().startswith("r =")


def test_tracking_prediction_against_a_time_response(lin):
    """One joint, r = 1.3: the steady-state amplitude the phasor computation predicts is the one a
    time simulation of the same linear loop settles to."""
    from dataclasses import replace

    p = lin.joint(0)
    p = replace(p, kp=p.lam * 1.0, kv=p.lam + 1.0, eta0=np.ones(1))    # eta0 = 1: transients die in seconds
    sc = load_scenario()
    spec = sc.reference
    comps = [(w, P[:1]) for w, P in reference_phasors(spec)]
    M = np.array([[1.3 * p.b[0]]])
    amp = tracking_error_amplitude(p, M, comps)[0]
    A = coupled_matrix(p, M)
    w, A0 = spec.frequency, spec.amplitude[0]
    g = np.array([p.kp[0], p.kv[0], 1.0]) / p.b[0]

    def rhs(t, x):
        u = g @ [A0 * np.sin(w * t), A0 * w * np.cos(w * t), -A0 * w * w * np.sin(w * t)]
        return A @ x + np.array([0, M[0, 0] * u, 0, p.b[0] * u, p.b[0] * u])

    t = np.linspace(25, 40, 3001)
    sol = solve_ivp(rhs, (0, 40), np.zeros(5), t_eval=t, method="LSODA", rtol=1e-9, atol=1e-12)
    e = sol.y[0] - A0 * np.sin(w * t)
    assert_allclose(np.abs(e).max(), amp, rtol=2e-3)


def test_paper_b_gives_an_unstable_coupled_loop(robots, lin):
    robot, true, angles, t, sc = robots
    from udesmc.model.nominal import nominal_model

    b_paper = nominal_model(robot, sc.reference, method="paper").b
    p = LoopParameters.from_gains(G, b_paper, linearise_switching=True)
    spread = input_gain_spread(true, b_paper, angles, t, "paper")
    assert np.all(spread.r_max > stable_r_range(p.kp, p.kv, p.beta1, p.beta2, p.tf)[1][[0, 1, 3, 4]].min())
    c = coupled_loop(p, true, angles, t)
    assert not c.stable and c.worst > 1.0
    # independent check of one configuration: the same matrix assembled from the joint blocks and H*^-1
    from udesmc.model.nominal import joint_trajectory_configurations
    Minv = np.linalg.inv(true.generalized_inertia(joint_trajectory_configurations(true, angles[:1])))[0]
    assert_allclose(np.linalg.eigvals(coupled_matrix(p, Minv)).real.max(), c.max_real[0], rtol=1e-9)
    assert c.plot().axes[0].get_ylabel() == "largest real part (1/s)"


def test_propose_design_meets_its_margin(robots):
    robot, true, angles, t, sc = robots
    grid = {"b_scale": (0.5, 1.0), "lam": (10.0,), "eta0": (1.0,), "slowest_pole": (60.0, 120.0), "spacing": (2.0,)}
    d = propose_design(robot, angles, plants=(true,), margin=0.5, grid=grid, n_configurations=9,
                       reference_spec=sc.reference)
    assert d.margin >= 0.5 and d.sampled_margin >= 0.5 and d.candidates == 4
    c = coupled_loop(d.loop_parameters(), true, angles, t)      # recomputed on more configurations
    assert c.stable and -c.worst > 0.4
    assert np.all(np.isfinite(d.predicted_ratio))
    with pytest.raises(DesignError, match="no candidate of the grid gives a coupled-loop margin of 50"):
        propose_design(robot, angles, plants=(true,), margin=50.0, grid=grid, n_configurations=5)


def test_sampled_tracking_prediction_against_a_discrete_simulation(lin):
    """The z-domain prediction equals what the sampled loop (controller and estimator as the simulation
    runs them, plant ZOH) settles to; sampling at 1 ms costs this high-gain design accuracy."""
    from dataclasses import replace

    from udesmc.control import Estimator

    p = replace(lin.joint(1), kp=np.array([15.0]), kv=np.array([16.0]), eta0=np.ones(1), lam=np.array([15.0]),
                beta1=np.array([840.0]), beta2=np.array([201600.0]), tf=np.array([201600.0 / 13824000.0]))
    spec = load_scenario().reference
    comps = [(w, P[1:2]) for w, P in reference_phasors(spec)]
    ts, M = 1e-3, np.array([[1.3 * p.b[0]]])
    pred = tracking_error_amplitude(p, M, comps, ts)[0]
    A = coupled_sampled_matrix(p, M, ts)
    bd = Estimator(p.b, p.observer_gain(), p.tf).discretise(ts).Bd[0][:, 1]
    g = np.array([p.kp[0], p.kv[0], 1.0]) / p.b[0]
    w, a0 = spec.frequency, spec.amplitude[1]
    x, err = np.zeros(5), []
    for k in range(12000):
        t = k * ts
        rp = a0 * np.sin(w * t)
        u = g @ [rp, a0 * w * np.cos(w * t), -a0 * w * w * np.sin(w * t)]
        err.append(x[0] - rp)
        x = A @ x + np.r_[0.5 * ts * ts * M[0, 0] * u, ts * M[0, 0] * u, bd * u]
    assert_allclose(np.abs(err[7000:]).max(), pred, rtol=2e-3)
    assert pred > 2 * tracking_error_amplitude(p, M, comps)[0]
