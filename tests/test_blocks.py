"""Each block of udesmc.blocks against the engine's corresponding function on random inputs (1e-12), the
closed loop's linearisation against the linear analysis's coupled matrix, the connection table, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

ct = pytest.importorskip("control")

from udesmc.blocks import (actuator_block, closed_loop, connection_rows, equilibrium_state, estimator_block,  # noqa: E402
                           law_block, observer_block, plant_block, reference_block, torque_block, ude_block)
from udesmc.config import load_gains  # noqa: E402
from udesmc.control import PDUDE, SMC, SMCUDE  # noqa: E402
from udesmc.sim import engine  # noqa: E402

RTOL = 1e-12


def close(a, b, rtol=RTOL):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * max(1.0, float(np.max(np.abs(b)))))


def controllers(setup, sample_time=0.001, hold="zoh"):
    g = load_gains()
    return {"smc": SMC.from_gains(g.smc, setup.b, sample_time),
            "pd-ude": PDUDE.from_gains(g.pd_ude, setup.b, sample_time, hold),
            "smc-ude": SMCUDE.from_gains(g.smc_ude, setup.b, sample_time, hold)}


def excite(ctrl, rng, steps=5):
    """Drive a controller's sampled estimator to a random state through its public update."""
    K = ctrl.n_joints
    for _ in range(steps):
        ctrl.output(rng.normal(scale=0.3, size=K), np.zeros(K), np.zeros(K), np.zeros(K))
        ctrl.advance(rng.normal(scale=0.3, size=K), rng.normal(scale=5.0, size=K))


def test_plant_block_is_the_models_forward_dynamics(setup):
    rng = np.random.default_rng(1)
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    blk = plant_block(robot, setup.perturbation)
    assert blk.nstates == 2 * N and blk.input_labels[:K] == [f"tau[{i}]" for i in range(K)]
    for _ in range(20):
        x = rng.normal(scale=0.5, size=2 * N)
        tau, wrench = rng.normal(scale=5.0, size=K), rng.normal(scale=2.0, size=N - K)
        Q = np.r_[wrench, tau]
        close(blk._rhs(0.0, x, np.r_[tau, wrench]), robot.rhs(x, Q, perturbation=setup.perturbation))
        close(blk._out(0.0, x, np.r_[tau, wrench]), x)


def test_actuator_block_clips_then_adds_the_load(setup):
    rng = np.random.default_rng(2)
    K = setup.n_joints
    blk = actuator_block(K, setup.saturation, setup.load_torque)
    for _ in range(20):
        u = rng.normal(scale=15.0, size=K)
        y = blk._out(0.0, np.zeros(0), u)
        close(y[:K], np.clip(u, -setup.saturation, setup.saturation))
        close(y[K:], np.clip(u, -setup.saturation, setup.saturation) + setup.load_torque)


@pytest.mark.parametrize("name", ["smc", "pd-ude", "smc-ude"])
def test_law_and_torque_blocks_are_the_controllers_output(setup, name):
    """law (feedback_law) then Eq. (11) equals the controller's own output() at its current estimator state."""
    rng = np.random.default_rng(3)
    ctrl = controllers(setup)[name]
    K = ctrl.n_joints
    has_ude = ctrl.estimator is not None
    law = law_block(ctrl, "x_hat2" if has_ude else "theta_dot")
    trq = torque_block(ctrl)
    for _ in range(10):
        th, rate = rng.normal(scale=0.3, size=K), rng.normal(scale=0.5, size=K)
        rp, rv, ra = (rng.normal(scale=0.2, size=K) for _ in range(3))
        if has_ude:
            ctrl.reset()
            excite(ctrl, rng)
            rate = ctrl.rate_hat.copy()
            expected = ctrl.output(th, rp, rv, ra)
            d_hat = ctrl.d_hat
        else:
            expected = ctrl.output(th, rp, rv, ra, true_rate=rate)
            d_hat = np.zeros(0)
        v = law._out(0.0, np.zeros(0), np.r_[th, rate, rp, rv, ra])[:K]
        close(trq._out(0.0, np.zeros(0), np.r_[v, d_hat]), expected)


@pytest.mark.parametrize("coupled", [False, True])
def test_observer_and_ude_blocks_are_the_estimator(setup, coupled):
    """The observer and UDE blocks joined equal the estimator block (estimator_matrices) and the
    estimator's own derivative, with a diagonal b and with a nominal input matrix."""
    rng = np.random.default_rng(4)
    K = setup.n_joints
    g = load_gains().smc_ude
    if coupled:
        A = rng.normal(size=(K, K))
        b = np.linalg.inv(A @ A.T + K * np.eye(K))           # a symmetric positive definite H0^-1
    else:
        b = setup.b
    ctrl = SMCUDE.from_gains(g, b, 0.001)
    obs, ude = observer_block(ctrl), ude_block(ctrl)
    est = estimator_block(ctrl)
    joined = ct.interconnect([obs, ude], inputs=[f"theta[{i}]" for i in range(K)] + [f"tau_sat[{i}]" for i in range(K)],
                             outputs=[f"x_hat1[{i}]" for i in range(K)] + [f"x_hat2[{i}]" for i in range(K)]
                             + [f"d_hat[{i}]" for i in range(K)], check_unused=False)
    for _ in range(10):
        x = rng.normal(size=3 * K)
        th, tau = rng.normal(scale=0.3, size=K), rng.normal(scale=5.0, size=K)
        a = tau if ctrl.input_matrix is None else tau @ ctrl.input_matrix
        ref = ctrl.estimator.derivative(x.reshape(3, K), th, a).ravel()
        close(est._rhs(0.0, x, np.r_[th, tau]), ref)
        close(joined._rhs(0.0, x, np.r_[th, tau]), ref)
        d_hat = (x[K:2 * K] - x[2 * K:]) / ctrl.estimator.tf
        close(est._out(0.0, x, np.r_[th, tau]), np.r_[x[:2 * K], d_hat])


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_discrete_estimator_block_is_the_sampled_estimator(setup, hold):
    """The discrete-time block (dt = T_s) stepped on random inputs reproduces the controller's sampled
    estimator (DiscreteEstimator, with FOH completed by the next sample's angle)."""
    rng = np.random.default_rng(5)
    ctrl = controllers(setup, 0.001, hold)["smc-ude"]
    K = ctrl.n_joints
    blk = estimator_block(ctrl, sample_time=0.001)
    assert blk.dt == pytest.approx(0.001) and blk.isdtime(strict=True)
    ctrl.reset()
    disc = ctrl._disc
    thetas = rng.normal(scale=0.3, size=(30, K))
    # FOH: the block's state is w = x - G1 theta, so the estimator's x_0 = 0 is w_0 = -G1 theta_0
    w = np.zeros(3 * K) if disc.theta_next is None else -(disc.theta_next * thetas[0][:, None]).T.ravel()
    taus = rng.normal(scale=5.0, size=(30, K))
    for k in range(29):
        y = blk._out(k, w, np.r_[thetas[k], taus[k]])
        disc.complete(thetas[k])
        close(y, np.r_[disc.x_hat1, disc.rate_hat, disc.d_hat])
        disc.step(thetas[k], taus[k])
        w = blk._rhs(k, w, np.r_[thetas[k], taus[k]])


def test_reference_block_is_the_scenarios_reference(setup):
    blk = reference_block(setup.scenario.reference)
    K = setup.n_joints
    for t in np.r_[np.random.default_rng(6).uniform(0.0, 16.0, 20), 0.0, setup.scenario.reference.stop_time]:
        rp, rv, ra = setup.reference(t)
        close(blk._out(t, np.zeros(0), np.zeros(0)), np.r_[rp, rv, ra])
    frozen = 3.0
    blk.params["freeze_time"] = frozen
    blk._update_params({"freeze_time": frozen})
    y = blk._out(7.0, np.zeros(0), np.zeros(0))
    close(y[:K], setup.reference(frozen)[0])
    assert not np.any(y[K:])


def test_closed_loop_rhs_is_the_engines_closed_loop(setup):
    """The interconnected SMC baseline's right-hand side equals engine.closed_loop_rhs at random (t, x)."""
    rng = np.random.default_rng(7)
    smc = controllers(setup)["smc"]
    sys_ = closed_loop(setup=setup, design=smc)
    f = engine.closed_loop_rhs(setup, smc)
    for t in rng.uniform(0.0, 16.0, 15):
        x = rng.normal(scale=0.3, size=sys_.nstates)
        close(sys_._rhs(t, x, np.zeros(3)), f(t, x))


def test_connection_rows_and_table(setup):
    sys_ = closed_loop(setup=setup)
    rows = connection_rows(sys_)
    pairs = {(r.source, r.destination) for r in rows}
    assert ("plant.theta[0:6]", "law.theta[0:6]") in pairs
    assert ("observer.x_hat2[0:6]", "law.x_hat2[0:6]") in pairs
    assert ("ude.d_hat[0:6]", "torque.d_hat[0:6]") in pairs
    assert ("actuator.tau_sat[0:6]", "ude.tau_sat[0:6]") in pairs     # the paper's estimators take the applied torque
    assert ("input", "plant.wrench[0:3]") in pairs
    # every nonzero of the connection map is in exactly one row
    n = sum(int(r.signal.split("[")[1].split(":")[1].rstrip("]")) - int(r.signal.split("[")[1].split(":")[0])
            if ":" in r.signal else 1 for r in rows if r.source != "input")
    assert n == int(np.count_nonzero(sys_.connect_map))


def test_closed_loop_refuses_bad_input(setup):
    from udesmc.errors import ConfigError

    with pytest.raises(ConfigError, match="estimator"):
        closed_loop(setup=setup, estimator="bogus")
    with pytest.raises(ConfigError, match="design"):
        closed_loop(setup=setup, design="bogus")
    with pytest.raises(ConfigError, match="torque allocation"):
        closed_loop(setup=setup, design=SMC(np.ones(6), 1.0, 0.0, setup.b, torque_limit=10.0))


@pytest.mark.parametrize("name", ["smc-ude", "pd-ude"])
def test_linearised_loop_is_the_coupled_matrix(robot, name):
    """control.linearize of the closed loop at rest at configurations along the reference equals the
    linear analysis's coupled loop (the one composer, udesmc.linear.loop) with the true H*(q)^-1 (switching term linearised: D = 0 there,
    k sgn(s) ~ eta0 s), relative 1e-8."""
    from udesmc.config import load_scenario
    from udesmc.linear import LoopParameters
    from udesmc.linear.loop import implemented_loop
    from udesmc.model.nominal import joint_trajectory_configurations
    from udesmc.sim import prepare

    setup = prepare(load_scenario(), robot, perturbation=False)        # Eq. (40) has no rest point
    ctrl = controllers(setup)[name]
    sys_ = closed_loop(setup=setup, design=ctrl)
    K, N = setup.n_joints, setup.true_robot.n_dof
    params = LoopParameters.from_controller(ctrl, linearise_switching=True)
    labels = list(sys_.state_labels)
    order = [labels.index(f"{blk}_{s}[{i}]") for i in range(K)
             for blk, s in (("plant", "theta"), ("plant", "theta_dot"), ("observer", "x_hat1"),
                            ("observer", "x_hat2"), ("ude", "z"))]
    for t in (2.0, 7.5):
        th = setup.reference(t)[0]
        x0 = equilibrium_state(sys_, setup, ctrl, th)
        pars = {"D": np.zeros(K), "freeze_time": t}
        sys_._update_params(pars)
        assert np.max(np.abs(sys_._rhs(0.0, x0, np.zeros(3)))) < 1e-10       # a rest point
        # eps 1e-7: the forward difference of the H(q)^-1 Q product in theta is second order, eps |d2f| ~ 2e-8
        lin = ct.linearize(sys_, x0, np.zeros(3), params=pars, eps=1e-7)
        A = np.asarray(lin.A)
        q = joint_trajectory_configurations(setup.true_robot, th[None])[0]
        M = np.linalg.inv(setup.true_robot.generalized_inertia(q))
        loop = implemented_loop(params, input_matrix=M)
        assert loop.joint_states == ("theta", "theta_dot", "x_hat1", "x_hat2", "z")
        expected = loop.A
        got = A[np.ix_(order, order)]
        scale = np.max(np.abs(expected))
        assert np.max(np.abs(got - expected)) <= 1e-8 * scale
        base = [labels.index(s) for s in labels if s.startswith("plant_") and not s.startswith("plant_theta")]
        assert np.max(np.abs(A[np.ix_(order, base)])) <= 1e-8 * scale     # the base does not feed the joints


def test_cli_blocks_json_and_text(tmp_path):
    r = subprocess.run([sys.executable, "-m", "udesmc", "blocks", "--controller", "smc", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["states"] == 18 and [b["name"] for b in doc["blocks"]] == ["plant", "actuator", "torque", "law",
                                                                          "reference"]
    assert {"signal": "v[0:6]", "source": "law.v[0:6]", "destination": "torque.v[0:6]"} in doc["connections"]
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 1\n")
    r = subprocess.run([sys.executable, "-m", "udesmc", "blocks", "--params", str(bad)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stdout == ""


def test_cli_blocks_on_another_robot_and_a_design_file(robot_files, tmp_path):
    """Any robot: the derived designs by default; a design file's design runs as given, a kind missing from the
    designs or a design with torque allocation is refused in one line."""
    from udesmc.config.design import design_to_toml, load_designs

    rf = robot_files["one_arm_two_links"]
    r = subprocess.run([sys.executable, "-m", "udesmc", "blocks", "--params", str(rf), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["kind"] == "smc-ude" and doc["design"].startswith("derived")
    assert doc["states"] == 2 * 5 + 3 * 2                   # plant (base 3 + 2 joints), estimator 3 per joint
    paper = load_designs()
    one = tmp_path / "one.toml"
    one.write_text(design_to_toml([paper[1]]))               # the paper's PD + UDE alone
    r = subprocess.run([sys.executable, "-m", "udesmc", "blocks", "--design", str(one), "--controller", "pd-ude",
                        "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["design"] == paper[1].name
    r = subprocess.run([sys.executable, "-m", "udesmc", "blocks", "--design", str(one)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 2 and "--controller" in r.stderr and "Traceback" not in r.stderr


def test_closed_loop_takes_a_design_file(setup, tmp_path):
    """closed_loop(design=FILE) builds the design as udesmc simulate --design does: its controller's law and
    estimator, and the estimator fed the torque the design's structure says (not the scenario's)."""
    import dataclasses

    from udesmc.config.design import design_to_toml, load_designs
    from udesmc.errors import ConfigError
    from udesmc.sim.design import build_controller, design_setup

    d = load_designs()[2]
    d = dataclasses.replace(d, name="commanded-feed", structure=dataclasses.replace(d.structure,
                                                                                    estimator_torque="commanded"))
    path = tmp_path / "d.toml"
    path.write_text(design_to_toml([d]))
    loop = closed_loop(setup=setup, design=str(path))
    ctrl = build_controller(d, design_setup(d, setup))
    obs = next(s for s in loop.syslist if s.name == "observer")
    assert "tau_cmd[0]" in obs.input_labels and "tau_sat[0]" not in obs.input_labels
    law = next(s for s in loop.syslist if s.name == "law")
    for k, g in zip(("kp", "kv", "lam", "D", "eta0"), ctrl.law_gains()):
        np.testing.assert_array_equal(law.params[k], g)
    ref = observer_block(ctrl, "tau_cmd")
    np.testing.assert_array_equal(obs.A, ref.A)
    np.testing.assert_array_equal(obs.B, ref.B)
    # the same loop from the Design object itself
    same = closed_loop(setup=setup, design=d)
    assert same.nstates == loop.nstates
    with pytest.raises(ConfigError, match="no_such.toml"):
        closed_loop(setup=setup, design=str(tmp_path / "no_such.toml"))


@pytest.mark.parametrize("kind, estimator", [("smc", "split"), ("pd-ude", "split"), ("smc-ude", "split"),
                                             ("smc-ude", "combined")])
def test_the_block_diagram_is_the_standard_feedback_layout(kind, estimator):
    """Forward path left to right on one row, estimators below, no signal crossing another or a block."""
    from udesmc.blocks import closed_loop, diagram_layout
    from udesmc.studies.defaults import configuration

    design = next(d for d in configuration().designs if d.kind == kind)
    sys = closed_loop(design=design, estimator=estimator)
    lay = diagram_layout(sys)
    forward = ["reference", "law", "torque", "actuator", "plant"]
    assert [lay.boxes[n][1] for n in forward] == [0.0] * 5
    assert [lay.boxes[n][0] for n in forward] == sorted(lay.boxes[n][0] for n in forward)
    assert all(y < 0 for n, (_, y) in lay.boxes.items() if n not in forward)
    assert lay.crossings() == 0 and lay.through_boxes() == []
    # every connection is drawn once, orthogonally
    from udesmc.blocks.loop import _edges
    assert sorted((s, d) for s, d, *_ in lay.routes) == sorted(_edges(sys))
    for *_, pts in lay.routes:
        steps = np.abs(np.diff(pts, axis=0))
        assert np.all(np.min(steps, axis=1) < 1e-9)


def test_the_crossing_count_counts_crossings():
    from udesmc.blocks.loop import DiagramLayout

    plus = DiagramLayout({}, [("a", "b", "", np.array([[0.0, 0.0], [2.0, 0.0]])),
                              ("c", "d", "", np.array([[1.0, -1.0], [1.0, 1.0]]))])
    tee = DiagramLayout({}, [("a", "b", "", np.array([[0.0, 0.0], [2.0, 0.0]])),
                             ("c", "d", "", np.array([[1.0, 0.0], [1.0, 1.0]]))])
    assert plus.crossings() == 1 and tee.crossings() == 0
    boxed = DiagramLayout({"m": (1.0, 0.0)}, [("a", "b", "", np.array([[-2.0, 0.0], [4.0, 0.0]]))])
    assert boxed.through_boxes() == [(0, "m")]
