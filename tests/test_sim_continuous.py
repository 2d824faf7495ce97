"""The continuous closed loop with estimator states (udesmc.sim.continuous, engine.run_continuous).

* The loop's derivative against a second construction from the estimator's continuous MATRICES
  (``estimator_matrices``: x' = A x + B [theta, tau], outputs C x + D u), not its ``derivative``,
  with the plant's ``rhs`` and the law: 1e-11 relative on random states, for a diagonal and a
  coupled nominal model (the estimator then takes B0^T tau) and for either torque feed.
* The engine's own fixed-step RK4 against scipy's DOP853 on the same loop (0.3 s from rest, the start
  at the torque limit): within 3e-8 at h = 50 us, error falling more than 6-fold as h halves; a stable
  design of the design tools with the chattering-free law (D = 0).
* The sampled loop approaches the continuous one as T_s shrinks.
* Bad requests name the option.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from udesmc.control.estimator import estimator_matrices
from conftest import reference_law
from udesmc.errors import ConfigError
from udesmc.sim import engine, prepare
from udesmc.sim.continuous import EstimatorLoop


def _smc_ude(setup, b=None, sample_time=None, hold="zoh", D=0.0):
    """An SMC + UDE. The runs take D = 0, the chattering-free law: k(s) sgn(s) = eta0 (1 - e^-|s|) sgn(s)
    is Lipschitz, where D sgn(s) would make every adaptive integrator's step collapse on s = 0."""
    from udesmc.control.controllers import SMCUDE

    K = setup.n_joints
    b = setup.b if b is None else b
    return SMCUDE(np.full(K, 12.0), np.full(K, 2.0), np.full(K, D), np.full(K, 0.01), [-40.0, -60.0], b,
                  sample_time, hold)


def _matrix_derivative(setup, ctrl, y, rp, rv, ra, saturated=True):
    """y' from the estimator's continuous matrices, joint by joint (a second construction)."""
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    x, e = y[:2 * N], y[2 * N:].reshape(3, K)
    est = ctrl.estimator
    theta = x[N - K:N]
    outs = np.zeros((3, K))
    mats = [estimator_matrices(est.b[j], est.observer_gain[j], est.tf[j]) for j in range(K)]
    for j, (A, B, C, D) in enumerate(mats):
        outs[:, j] = C @ e[:, j]                       # D's torque column does not reach the outputs
    v, _ = reference_law(theta, outs[1], rp, rv, ra, *ctrl.law_gains())
    tau_cmd = ctrl.torque_matrix() @ (v - outs[2])
    tau_sat = np.clip(tau_cmd, -setup.saturation, setup.saturation)
    taken = tau_sat if saturated else tau_cmd
    if ctrl.input_matrix is not None:
        taken = ctrl.input_matrix.T @ taken
    Q = np.zeros(N)
    Q[N - K:] = tau_sat + setup.load_torque
    edot = np.zeros((3, K))
    for j, (A, B, C, D) in enumerate(mats):
        edot[:, j] = A @ e[:, j] + B @ np.array([theta[j], taken[j]])
    return np.concatenate([robot.rhs(x, Q, perturbation=setup.perturbation), edot.ravel()])


@pytest.fixture(scope="module")
def coupled_b(setup):
    from udesmc.model.nominal import nominal_model

    return np.linalg.inv(nominal_model(setup.robot, setup.scenario.reference, method="coupled").matrix)


@pytest.mark.parametrize("kind", ["diagonal", "coupled"])
@pytest.mark.parametrize("feed", ["saturated", "commanded"])
def test_loop_derivative_equals_the_estimator_matrices(setup, coupled_b, kind, feed):
    ctrl = _smc_ude(setup, None if kind == "diagonal" else coupled_b, D=0.01)
    loop = EstimatorLoop(setup, ctrl, estimator_torque=feed)
    N, K = setup.true_robot.n_dof, setup.n_joints
    rng = np.random.default_rng(3)
    hit_limit = False
    for _ in range(6):
        y = np.concatenate([rng.normal(0.0, 0.3, 2 * N), rng.normal(0.0, 2.0, 3 * K)])
        rp, rv, ra = rng.normal(0.0, 0.5, (3, K))
        got = loop.derivative(y, rp, rv, ra)
        want = _matrix_derivative(setup, ctrl, y, rp, rv, ra, saturated=feed == "saturated")
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-11 * np.abs(want).max())
        hit_limit |= bool(np.abs(loop.signals(y, rp, rv, ra)["tau_cmd"]).max() > setup.saturation)
        # a batch of states gives the rows of the single evaluations
        Y = np.vstack([y, 0.5 * y])
        np.testing.assert_allclose(loop.derivative(Y, rp, rv, ra)[1], loop.derivative(0.5 * y, rp, rv, ra),
                                   rtol=1e-11, atol=1e-11 * np.abs(want).max())
    assert hit_limit                                   # the saturation was exercised


def _backends(robot):
    from udesmc.sim import compiled
    from udesmc.sim.pyloop import PythonLibrary

    libs = [("python", PythonLibrary(robot))]
    if compiled.available(robot):
        libs.append(("compiled", compiled.library(robot)))
    return libs


@pytest.mark.parametrize("kind", ["diagonal", "coupled", "allocated"])
@pytest.mark.parametrize("feed", ["saturated", "commanded"])
def test_the_definition_equals_the_estimator_matrices_and_the_numpy_loop(setup, coupled_b, kind, feed):
    """The loop's one definition (udesmc_cle_rhs, both backends) against the second construction from the
    estimator's matrices and against EstimatorLoop.derivative (numpy, torque allocation by allocate_torque)."""
    from udesmc.control.controllers import SMCUDE
    from udesmc.sim import compiled

    robot = setup.true_robot
    if kind == "allocated":
        K = setup.n_joints
        ctrl = SMCUDE(np.full(K, 12.0), np.full(K, 2.0), np.full(K, 0.01), np.full(K, 0.01), [-40.0, -60.0],
                      coupled_b, None, torque_limit=4.0)
    else:
        ctrl = _smc_ude(setup, None if kind == "diagonal" else coupled_b, D=0.01)
    loop = EstimatorLoop(setup, ctrl, estimator_torque=feed)
    N, K = robot.n_dof, setup.n_joints
    rng = np.random.default_rng(5)
    allocated = False
    for name, lib in _backends(robot):
        field = compiled.LoopField(lib, "udesmc_cle_rhs", robot, loop.n_states, batch=2,
                                   perturbation=setup.perturbation, **loop.arguments())
        for _ in range(4):
            y = np.concatenate([rng.normal(0.0, 0.3, 2 * N), rng.normal(0.0, 2.0, 3 * K)])
            rp, rv, ra = rng.normal(0.0, 0.5, (3, K))
            field.ref[:] = np.concatenate([rp, rv, ra])
            got = field.batch(np.vstack([y, 0.5 * y]))
            ref = loop.derivative(y, rp, rv, ra)
            np.testing.assert_allclose(got[0], ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max(), err_msg=name)
            np.testing.assert_allclose(got[1], loop.derivative(0.5 * y, rp, rv, ra), rtol=1e-10,
                                       atol=1e-10 * np.abs(ref).max(), err_msg=name)
            np.testing.assert_array_equal(field(y), got[0])
            if kind != "allocated":
                want = _matrix_derivative(setup, ctrl, y, rp, rv, ra, saturated=feed == "saturated")
                np.testing.assert_allclose(got[0], want, rtol=1e-10, atol=1e-10 * np.abs(want).max(), err_msg=name)
            else:
                s = loop.signals(y, rp, rv, ra)
                allocated |= bool(np.abs(s["tau_cmd"]).max() <= 4.0 + 1e-12
                                  and np.abs(np.asarray(ctrl.torque_matrix()) @ _law_minus_dhat(loop, y, rp, rv, ra))
                                  .max() > 4.0)
    assert kind != "allocated" or allocated            # the allocation was exercised


def _law_minus_dhat(loop, y, rp, rv, ra):
    s = loop.signals(y, rp, rv, ra)
    v, _ = reference_law(y[loop.N - loop.K:loop.N], s["rate_hat"], rp, rv, ra, *loop._gains)
    return v - s["d_hat"]


@pytest.mark.requires_c_kernel
@pytest.mark.parametrize("method", ["rk4", "LSODA"])
def test_compiled_and_python_estimator_loops_agree(short_setup, stable, method):
    from udesmc.sim import compiled

    assert compiled.available(short_setup.true_robot)
    ctrl = stable.controller(None)
    h = 1e-3 if method == "rk4" else 1e-2
    a = engine.run_continuous(short_setup, ctrl, h, method=method, rtol=1e-9, compiled=True)
    b = engine.run_continuous(short_setup, ctrl, h, method=method, rtol=1e-9, compiled=False)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12 if method == "rk4" else 1e-7)
    assert np.abs(a.x[:, 3:9]).max() > 1e-3


@pytest.fixture(scope="module")
def short_setup(robot):
    from udesmc.config import load_scenario

    return prepare(dataclasses.replace(load_scenario(), duration=0.3), robot)


@pytest.fixture(scope="module")
def stable(short_setup):
    """A stable SMC + UDE of the design tools (margin 0.5 1/s on the full model), D = 0 (see `_smc_ude`)."""
    from udesmc.linear import propose_design

    sc = short_setup.scenario
    angles = short_setup.reference(np.linspace(0.0, sc.reference.stop_time, 61))[0]
    design = propose_design(short_setup.robot, angles, plants=(short_setup.true_robot,), sample_time=sc.sample_time,
                            margin=0.5, reference_spec=sc.reference)
    return dataclasses.replace(design, D=np.zeros(short_setup.n_joints))


def test_engine_rk4_equals_scipy_dop853(short_setup, stable):
    ctrl = stable.controller(None)
    ref = engine.run_continuous(short_setup, ctrl, 1e-3, method="DOP853", rtol=1e-11, atol=1e-13)
    errs = []
    for h in (1e-4, 5e-5):
        rk = engine.run_continuous(short_setup, ctrl, h, record_every=int(round(1e-3 / h)))
        np.testing.assert_allclose(rk.t, ref.t, atol=1e-12)
        errs.append(float(np.abs(rk.x - ref.x).max()))
    N, K = short_setup.true_robot.n_dof, short_setup.n_joints
    assert errs[1] <= 3e-8 and errs[0] / errs[1] > 6.0, errs      # fourth order but for the torque-limit kinks
    assert np.abs(ref.x[:, N - K:N]).max() > 1e-3                  # the joints moved
    assert np.abs(ref.tau_cmd).max() > short_setup.saturation      # through the torque limit
    # the logged signals are the loop's at the recorded states
    assert ref.options["estimator"] == "continuous"
    np.testing.assert_array_equal(ref.tau, np.clip(ref.tau_cmd, -short_setup.saturation, short_setup.saturation))
    assert np.abs(ref.d_hat).max() > 0 and ref.x.shape[1] == 2 * N


def test_sampled_loop_approaches_the_continuous_estimator(short_setup, robot, stable):
    """FOH sampled estimator against the continuous one: the error falls as T_s halves (first order, the
    torque's zero-order hold)."""
    from udesmc.config import load_scenario

    ctrl = stable.controller(None)
    ref = engine.run_continuous(short_setup, ctrl, 1e-3, method="DOP853", rtol=1e-11, atol=1e-13)
    N, K = short_setup.true_robot.n_dof, short_setup.n_joints
    errs = []
    for ts in (0.001, 0.0005, 0.00025):
        sc = dataclasses.replace(load_scenario(), duration=0.3, sample_time=ts)
        st = prepare(sc, robot)
        res = engine.run(st, [dataclasses.replace(stable, hold="foh").controller(ts)])
        every = int(round(0.001 / ts))
        errs.append(float(np.abs(res[ctrl.name].x[::every, N - K:N] - ref.x[:, N - K:N]).max()))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[0] > errs[1] > errs[2], errs
    assert np.all((rates > 0.7) & (rates < 1.4)), (errs, rates)


def test_bad_requests_name_the_option(short_setup):
    ctrl = _smc_ude(short_setup)
    with pytest.raises(ConfigError, match="estimator_torque"):
        engine.run_continuous(short_setup, ctrl, 1e-3, estimator_torque="both")

    class Bare:
        name = "bare"

    with pytest.raises(ConfigError, match="bare"):
        engine.run_continuous(short_setup, Bare(), 1e-3)
