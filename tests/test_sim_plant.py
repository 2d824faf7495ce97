"""The engine on the full free-floating model: independent integrations, momentum, step halving, errors."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from udesmc.config import load_gains, load_scenario
from udesmc.errors import ConfigError, SimulationDiverged
from udesmc.sim import engine, prepare

from test_sim_standin import TruePD


def test_sampled_loop_matches_dop853_per_sample(setup):
    """Each sample's zero-order-hold interval integrated by scipy DOP853 (rtol 1e-10) instead of RK4."""
    gains, sc = load_gains(), setup.scenario
    n = 40
    study = engine.run(setup, engine.paper_controllers(gains, setup.b, sc.sample_time), duration=n * sc.sample_time)
    robot, N, K = setup.true_robot, setup.true_robot.n_dof, setup.n_joints
    t = np.arange(n + 1) * sc.sample_time
    rp, rv, ra = setup.reference(t)
    for ctrl in engine.paper_controllers(gains, setup.b, sc.sample_time):
        x = np.zeros(2 * N)
        Q = np.zeros(N)
        for k in range(n):
            th = x[N - K:N].copy()
            tau = np.clip(ctrl.output(th, rp[k], rv[k], ra[k], true_rate=x[2 * N - K:].copy()), -10.0, 10.0)
            Q[N - K:] = tau + setup.load_torque
            sol = solve_ivp(lambda _t, y: robot.rhs(y, Q, perturbation=setup.perturbation), (0.0, sc.sample_time), x,
                            method="DOP853", rtol=1e-10, atol=1e-12)
            x = sol.y[:, -1]
            ctrl.advance(th, tau)
        np.testing.assert_allclose(study[ctrl.name].x[-1], x, atol=1e-9, err_msg=ctrl.name)


def test_continuous_mode_matches_dop853_on_a_smooth_case(robot):
    sc = dataclasses.replace(load_scenario(), duration=1.0)
    st = prepare(sc, robot, perturbation=False)
    law = TruePD(9.0, 6.0, st.b * 20.0)                    # gentle: no saturation, a smooth ODE
    r = engine.run_continuous(st, law, 0.002)
    assert np.max(np.abs(r.tau_cmd)) < st.saturation
    f = engine.closed_loop_rhs(st, law)
    ref = solve_ivp(f, (0.0, 1.0), np.zeros(18), method="DOP853", rtol=1e-10, atol=1e-12, t_eval=r.t)
    np.testing.assert_allclose(r.x, ref.y.T, atol=1e-8)
    # the engine's scipy path (its own fast model call) agrees with the same reference
    s = engine.run_continuous(st, law, 0.002, method="LSODA", rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(s.t, r.t)
    np.testing.assert_allclose(s.x, ref.y.T, atol=1e-6)


def test_fast_accelerations_equal_robot_rhs(setup):
    acc = setup.true_robot.accelerator(setup.perturbation)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x, Q = rng.normal(size=18) * 0.5, rng.normal(size=9)
        np.testing.assert_allclose(acc(x, Q), setup.true_robot.rhs(x, Q, perturbation=setup.perturbation)[9:],
                                   rtol=0, atol=1e-13)


def test_momentum_conserved_without_eq40_and_moved_with_it(robot):
    """Joint and load torques are internal: from rest the momentum stays zero to integration accuracy."""
    sc = load_scenario()
    gains = load_gains()
    off = prepare(sc, robot, perturbation=False)
    study = engine.run(off, engine.paper_controllers(gains, off.b, sc.sample_time), duration=1.0)
    for name in study:
        r = study[name]
        assert np.max(np.abs(r.qd[:, :3])) > 1e-3, "the base must move for the check to mean anything"
        assert np.max(r.metrics.momentum_drift) < 1e-7, name
    on = prepare(sc, robot)
    moved = engine.run(on, engine.paper_controllers(gains, on.b, sc.sample_time, names=["smc"]), duration=1.0)
    assert np.max(moved["smc"].metrics.momentum_drift) > 1e-3


def test_halving_the_step_changes_table5_by_less_than_one_percent(setup):
    gains, sc = load_gains(), setup.scenario
    a = engine.run(setup, engine.paper_controllers(gains, setup.b, sc.sample_time), duration=2.0)
    b = engine.run(setup, engine.paper_controllers(gains, setup.b, sc.sample_time), duration=2.0, substeps=2)
    for name in a:
        ra, rb = a[name].metrics.ratio_percent, b[name].metrics.ratio_percent
        assert np.all(np.abs(rb - ra) < 0.01 * ra), (name, ra, rb)


def test_d_true_is_eq8_from_the_true_plant(setup):
    gains, sc = load_gains(), setup.scenario
    r = engine.run(setup, engine.paper_controllers(gains, setup.b, sc.sample_time, names=["smc-ude"]),
                   duration=0.05)["smc-ude"]
    k = 30
    q, qd = r.q[k], r.qd[k]
    qdd = setup.true_robot.forward_dynamics(q, qd, r.tau[k] + setup.load_torque)
    amp, wn = setup.perturbation
    thdd = qdd[3:] + amp * np.sin(wn * q[3:])
    np.testing.assert_allclose(r.d_true[k], thdd - setup.b * r.tau_est[k], rtol=1e-10, atol=1e-10)


def test_b_ratio_is_diag_of_inverse_free_floating_inertia(setup):
    gains, sc = load_gains(), setup.scenario
    r = engine.run(setup, engine.paper_controllers(gains, setup.b, sc.sample_time, names=["smc"]),
                   duration=0.01)["smc"]
    Hs = setup.true_robot.generalized_inertia(r.q[-1])
    np.testing.assert_allclose(r.b_ratio()[-1], np.diag(np.linalg.inv(Hs)) / setup.b, rtol=1e-12)


def test_absurd_gains_diverge_with_time_and_partial_result(setup):
    from udesmc.control import PDUDE

    sc = setup.scenario
    g = load_gains().pd_ude
    wild = PDUDE(np.full(6, 1e7), np.full(6, 1e4), g.tf, g.observer_poles, setup.b, sc.sample_time)
    strong = dataclasses.replace(setup, saturation=1e9)    # an actuator without a limit: nothing bounds the loop
    with pytest.raises(SimulationDiverged) as info:
        engine.run(strong, [wild], duration=2.0)
    err = info.value
    assert "pd-ude" in str(err) and "at t = " in str(err)
    part = err.partial["pd-ude"]
    assert part.t[-1] == pytest.approx(err.time) and err.time < 2.0
    assert len(part.tau) == len(part.t) - 1


@pytest.mark.parametrize("text, key", [
    ("duration = -1.0", "duration"),
    ("sample_time = 0.0007", "sample_time"),
    ("[actuator]\nsaturation = 10.0\nload_torque = 12.0", "actuator.load_torque"),
    ("[controller]\nestimator_torque = 'both'", "controller.estimator_torque"),
    ("[bounds]\nrate = -5.0", "bounds.rate"),
    ("[plant]\nlink_mass_scale = 1.2\nlink_masss = 3", "plant.link_masss"),
])
def test_bad_scenario_files_name_the_key(tmp_path, text, key):
    base = (load_scenario().source)
    src = open(base, encoding="utf-8").read()
    # replace the table / key the case is about, keep the rest of the paper's file
    head = text.split("\n")[0]
    if head.startswith("[") and head not in src:     # a table the paper's file leaves out (the older [controller])
        src = src + "\n" + text + "\n"
    elif head.startswith("["):
        start = src.index(head)
        end = src.find("\n[", start + 1)
        src = src[:start] + text + "\n" + (src[end:] if end >= 0 else "")
    else:
        name = head.split("=")[0].strip()
        lines = [text if ln.split("=")[0].strip() == name else ln for ln in src.splitlines()]
        src = "\n".join(lines) + "\n"
    path = tmp_path / "bad.toml"
    path.write_text(src, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.key == key and str(path) in str(info.value)


def test_scenario_for_another_robot_is_refused(robot):
    sc = dataclasses.replace(load_scenario(), n_joints=4)
    with pytest.raises(ConfigError, match="n_joints"):
        prepare(sc, robot)


def test_figures_have_labelled_axes(setup):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gains, sc = load_gains(), setup.scenario
    study = engine.run(setup, engine.paper_controllers(gains, setup.b, sc.sample_time), duration=0.2)
    for kind in ("references", "errors", "estimate", "rates"):
        out = study.plot(kind)
        axes = [ax for ax in out.axes if ax.get_visible()]
        assert len(axes) == 6
        assert all(ax.get_ylabel() for ax in axes) and "(s)" in axes[-1].get_xlabel()
        assert all("(" in ax.get_ylabel() for ax in axes)
        plt.close(out.figure)
    with pytest.raises(ValueError, match="figure"):
        study.plot("bode")


def test_time_response_data_carries_the_run(setup):
    import control as ct

    gains, sc = load_gains(), setup.scenario
    r = engine.run(setup, engine.paper_controllers(gains, setup.b, sc.sample_time, names=["smc"]),
                   duration=0.05)["smc"]
    tr = r.time_response()
    assert isinstance(tr, ct.TimeResponseData)
    np.testing.assert_array_equal(tr.time, r.t)
    np.testing.assert_array_equal(tr.outputs, r.error.T)
    np.testing.assert_array_equal(tr.inputs[:, :-1], r.tau.T)
    assert tr.output_labels[0] == "e1"
