"""The torque budget of a design (udesmc.linear.budget) and the search bounded by it: the noise's one-sample
difference variance against a second derivation, the predicted run TV against the simulation, and the search's
result against its own limits."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from conftest import robot_toml


def test_difference_variance_matches_the_augmented_system():
    """row_norms' 2 (R0 - R1) equals the H2 norm of (1 - z^-1) G built as its own state-space system."""
    import control as ct

    from udesmc.linear.noise import row_norms

    rng = np.random.default_rng(3)
    n, m, p = 4, 2, 2
    A = rng.normal(size=(n, n))
    A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
    B, C, D = rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m))
    var, dvar = row_norms(A, B, C, D)
    # z_k = (x_k, x_k-1, nu_k-1): dy_k = C x_k + D nu_k - C x_k-1 - D nu_k-1
    Aa = np.block([[A, np.zeros((n, n)), np.zeros((n, m))], [np.eye(n), np.zeros((n, n)), np.zeros((n, m))],
                   [np.zeros((m, 2 * n + m))]])
    Ba = np.vstack([B, np.zeros((n, m)), np.eye(m)])
    Ca = np.hstack([C, -C, -D])
    P = ct.dlyap(Aa, Ba @ Ba.T)
    want = np.einsum("js,st,jt->j", Ca, P, Ca) + np.einsum("ji,ji->j", D, D)
    np.testing.assert_allclose(dvar, want, rtol=1e-9)
    P0 = ct.dlyap(A, B @ B.T)
    np.testing.assert_allclose(var, np.einsum("js,st,jt->j", C, P0, C) + np.einsum("ji,ji->j", D, D), rtol=1e-12)


@pytest.fixture(scope="module")
def one_link(tmp_path_factory):
    """A one-link robot, its derived scenario shortened to 1 s (stop at 0.5 s), its 17-bit budget."""
    import udesmc
    from udesmc.studies.defaults import derivation_budget, derived_scenario

    path = tmp_path_factory.mktemp("budget") / "robot.toml"
    path.write_text(robot_toml((1,)))
    robot = udesmc.model.load(path)
    sc = derived_scenario(robot.params)
    sc = dataclasses.replace(sc, duration=1.0, reference=dataclasses.replace(sc.reference, stop_time=0.5))
    return robot, sc, derivation_budget(robot, sc, "encoder-17bit")


def test_exact_angles_need_no_budget(one_link):
    from udesmc.studies.defaults import derivation_budget

    robot, sc, _ = one_link
    assert derivation_budget(robot, sc, "exact") is None


def test_predicted_run_tv_matches_the_simulated_one(one_link):
    """The sampled linear loop's torque TV along the references (exact angles) against the nonlinear run's, within
    15 %, for a fast and a slow design."""
    from udesmc.config.design import Design
    from udesmc.control.observer import observer_gain
    from udesmc.linear.budget import predict_torque
    from udesmc.sim.design import build_controller, design_setup
    from udesmc.sim.engine import run
    from udesmc.sim.scenario import prepare
    from udesmc.sim.verdict import verdict_measures
    from udesmc.studies.defaults import derived_designs

    robot, sc, budget = one_link
    base = next(d for d in derived_designs(robot, sc) if d.kind == "smc-ude")
    setup = prepare(sc, robot)
    for lam, eta0, obs in ((20.0, 2.0, (50.0, 100.0)), (3.0, 1.0, (20.0, 40.0))):
        g = observer_gain(np.array([[-obs[0], -obs[1]]], dtype=complex))[0]
        d = dataclasses.replace(base, lam=(lam,), eta0=(eta0,), observer_gain=((float(g[0]), float(g[1])),))
        assert isinstance(d, Design)
        s = design_setup(d, setup)
        ctrl = build_controller(d, s)
        r = list(run(s, [ctrl], keep_going=True).results.values())[0]
        sim = np.asarray(verdict_measures(r)["tv_tau"])
        pred = predict_torque(build_controller(d, s), budget, sc.sample_time, d.structure.hold)
        np.testing.assert_allclose(pred.tv_run, sim, rtol=0.15)
        assert np.all(pred.tv_noise > 0) and np.all(pred.noise_rms > 0)


def test_budgeted_search_keeps_its_limits_and_names_what_binds(one_link):
    from udesmc.config.reference import reference
    from udesmc.linear.search import propose_design
    from udesmc.sim.scenario import true_plant

    robot, sc, budget = one_link
    angles = reference(sc.reference, np.linspace(0.0, 0.5, 41))[0]
    common = dict(plants=(true_plant(robot, sc),), sample_time=sc.sample_time, reference_spec=sc.reference,
                  margin=0.5, D=0.0)
    d = propose_design(robot, angles, budget=budget, **common)
    p = d.torque_prediction
    assert p.fits and p.worst <= 1.0
    assert np.max(np.abs(d.estimator_poles)) <= budget.pole_limit
    assert np.all(p.tv_run + p.tv_noise <= np.asarray(budget.tv_limit))
    free = propose_design(robot, angles, **common)
    assert free.torque_prediction is None
    from udesmc.linear.budget import predict_torque

    assert not predict_torque(free.loop_parameters(), budget, sc.sample_time, free.hold).fits  # what the bound changes
    tight = dataclasses.replace(budget, tv_limit=(1e-3,))
    t = propose_design(robot, angles, budget=tight, **common)
    assert not t.torque_prediction.fits and t.torque_prediction.binding == "torque total variation"
    assert np.all(t.torque_prediction.tv_run > 0)              # the closest design's run is predicted too
    with pytest.raises(Exception, match="diagonal nominal model"):
        propose_design(robot, angles, budget=budget, nominal="coupled", **common)


def test_derivation_says_what_binds_when_nothing_fits(one_link):
    from udesmc.linear.budget import TorquePrediction
    from udesmc.studies.defaults import Derivation

    _, _, budget = one_link
    p = TorquePrediction(np.array([9.0]), np.array([1.0]), np.array([0.01]), 100.0,
                         {"torque total variation": 10.0 / budget.tv_limit[0], "torque noise RMS": 0.01,
                          "estimator pole": 0.1})
    line = Derivation("encoder-17bit", budget, p, 0.125).describe()
    assert "No candidate fits the budget: the closest binds on torque total variation" in line
    assert "joint 1's predicted torque total variation 10 N m (run 9, noise 1)" in line
    assert "No candidate" not in Derivation("encoder-17bit", budget, dataclasses.replace(
        p, ratios={k: 0.5 for k in p.ratios}), 0.5).describe()
