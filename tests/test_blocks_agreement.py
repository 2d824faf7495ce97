"""control.input_output_response of the block-diagram loop against the engine.

* SMC baseline, the whole 16 s scenario: the blocks against the engine's continuous mode
  (``run_continuous`` with DOP853, rtol 1e-11), within 1e-5 rad.
* A stable SMC + UDE design from the design tools (``propose_design``), continuous estimator, over
  the first 0.1 s (the start at the torque limit): the blocks against an
  independent right-hand side assembled from the engine's pieces (the model's ``rhs``,
  the law written out from the paper (``conftest.reference_law``), the estimator's own ``derivative``, not its matrices) integrated by DOP853,
  within 1e-5 rad.
* A stable SMC + UDE design of the design tools with the chattering-free law (D = 0: k(s) sgn(s) =
  eta0 (1 - e^-|s|) sgn(s) is Lipschitz), continuous estimator, over the whole 16 s scenario: the
  blocks (RK45, rtol 1e-7) against the engine's continuous mode with estimator states
  (``run_continuous``, DOP853 rtol 1e-10), within 1e-5 rad (2.4e-7 rad seen). With D > 0 the
  D sgn(s) switching collapses every adaptive step on s = 0, which is why the run above is 0.1 s.
* The engine's sampled loop approaches the continuous blocks' response as T_s shrinks: first
  order (the zero-order hold delays the torque by T_s / 2), observed rate between 0.8 and 1.3 for
  T_s = 1.25, 0.625, 0.3125 ms over 2 s (1.4e-4, 6.9e-5, ... rad). Above about 2 ms the sampled
  SMC is not in that regime yet (6e-2 rad at 5 ms, 1.2e-2 rad at 2.5 ms).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

ct = pytest.importorskip("control")

from conftest import reference_law  # noqa: E402
from udesmc.blocks import closed_loop  # noqa: E402
from udesmc.config import load_gains  # noqa: E402
from udesmc.sim import engine, prepare  # noqa: E402

TOL = 1e-5       # rad
DT_OUT = 0.01    # s, output grid


def blocks_response(sys_, T, rtol, method="LSODA"):
    t = np.round(np.arange(0.0, T + 1e-9, DT_OUT), 10)
    res = ct.input_output_response(sys_, t, 0.0, X0=np.zeros(sys_.nstates), solve_ivp_method=method,
                                   solve_ivp_kwargs={"rtol": rtol, "atol": rtol * 1e-2})
    return t, np.asarray(res.outputs[:6]).T


@pytest.fixture(scope="module")
def smc_case(setup):
    smc = engine.paper_controllers(load_gains(), setup.b, setup.sample_time, ["smc"])[0]
    t, th = blocks_response(closed_loop(setup=setup, design=smc), setup.scenario.duration, 1e-6)
    ref = engine.run_continuous(setup, smc, DT_OUT / 10, record_every=10, method="DOP853", rtol=1e-11, atol=1e-13)
    return t, th, ref


def test_smc_blocks_equal_engine_continuous_over_the_scenario(smc_case, setup):
    t, th, ref = smc_case
    N, K = setup.true_robot.n_dof, setup.n_joints
    np.testing.assert_allclose(ref.t, t, atol=1e-12)
    err = np.max(np.abs(th - ref.x[:, N - K:N]))
    assert err <= TOL, err
    assert np.max(np.abs(ref.x[:, N - K:N])) > 0.1          # the joints did move


def test_sampled_engine_approaches_the_blocks_as_ts_shrinks(smc_case, setup, robot):
    t, th, _ = smc_case
    T = 2.0
    N, K = setup.true_robot.n_dof, setup.n_joints
    sel = t <= T + 1e-9
    errs = []
    steps = (0.00125, 0.000625, 0.0003125)        # each divides the 0.01 s output grid
    for ts in steps:
        sc = dataclasses.replace(setup.scenario, sample_time=ts)
        st = prepare(sc, robot, nominal=setup.nominal)
        smc = engine.paper_controllers(load_gains(), st.b, ts, ["smc"])[0]
        res = engine.run(st, [smc], duration=T)["smc"]
        every = int(round(DT_OUT / ts))
        errs.append(float(np.max(np.abs(res.x[::every, N - K:N] - th[sel]))))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[0] > errs[1] > errs[2]
    assert np.all((rates > 0.8) & (rates < 1.3)), (errs, rates)


def ude_field(setup, ctrl):
    """x' of the plant + continuous estimator, from the model's rhs, the law written out and Estimator.derivative."""
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    est = ctrl.estimator
    gains = [np.asarray(g, dtype=float) for g in ctrl.law_gains()]
    M = ctrl.torque_matrix()
    ref = engine.scalar_reference(setup.scenario.reference)
    Q = np.zeros(N)

    def f(t, y):
        x, e = y[:2 * N], y[2 * N:].reshape(3, K)
        theta = x[N - K:N]
        d_hat = (e[1] - e[2]) / est.tf
        rp, rv, ra = ref(t)
        v, _ = reference_law(theta, e[1], rp, rv, ra, *gains)
        ts = np.clip(M @ (v - d_hat), -setup.saturation, setup.saturation)
        Q[N - K:] = ts + setup.load_torque
        return np.concatenate([robot.rhs(x, Q, perturbation=setup.perturbation),
                               est.derivative(e, theta, ts).ravel()])

    return f


def test_stable_smc_ude_design_blocks_equal_independent_field(setup):
    from scipy.integrate import solve_ivp

    from udesmc.linear import propose_design

    sc = setup.scenario
    angles = setup.reference(np.linspace(0.0, sc.reference.stop_time, 61))[0]
    design = propose_design(setup.robot, angles, plants=(setup.true_robot,), sample_time=sc.sample_time,
                            margin=0.5, reference_spec=sc.reference)
    ctrl = design.controller(None)
    assert design.margin >= 0.5 and design.nominal == "diagonal"
    T = 0.1             # the start at the torque limit; longer runs cost minutes (the D sgn(s) switching is stiff)
    sys_ = closed_loop(setup=setup, design=ctrl)
    # RK45: LSODA's finite-difference Jacobians thrash on the D sgn(s) switching (130 000 evaluations for 0.5 s)
    t, th = blocks_response(sys_, T, 1e-7, "RK45")
    f = ude_field(setup, ctrl)
    sol = solve_ivp(f, (0.0, T), np.zeros(sys_.nstates), method="DOP853", rtol=1e-10, atol=1e-12, t_eval=t)
    N, K = setup.true_robot.n_dof, setup.n_joints
    err = np.max(np.abs(th - sol.y[N - K:N].T))
    assert err <= TOL, err
    assert np.max(np.abs(sol.y[N - K:N])) > 0.005


def test_stable_smc_ude_blocks_equal_engine_continuous_over_the_scenario(setup):
    from udesmc.linear import propose_design

    sc = setup.scenario
    angles = setup.reference(np.linspace(0.0, sc.reference.stop_time, 61))[0]
    design = propose_design(setup.robot, angles, plants=(setup.true_robot,), sample_time=sc.sample_time,
                            margin=0.5, reference_spec=sc.reference)
    assert design.margin >= 0.5
    ctrl = dataclasses.replace(design, D=np.zeros(setup.n_joints)).controller(None)
    t, th = blocks_response(closed_loop(setup=setup, design=ctrl), sc.duration, 1e-7, "RK45")
    ref = engine.run_continuous(setup, ctrl, DT_OUT, method="DOP853", rtol=1e-10, atol=1e-12)
    N, K = setup.true_robot.n_dof, setup.n_joints
    np.testing.assert_allclose(ref.t, t, atol=1e-12)
    err = np.max(np.abs(th - ref.x[:, N - K:N]))
    assert err <= TOL, err
    assert np.max(np.abs(ref.x[:, N - K:N])) > 0.1                # the joints did move
    assert np.abs(ref.tau_cmd).max() > setup.saturation           # the start is at the torque limit
