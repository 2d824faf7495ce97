"""Scenario options beyond the paper (coupled nominal model, FOH estimator), the sound designs and the torque bound."""

import dataclasses
import tomllib

import numpy as np
import pytest
from numpy.testing import assert_allclose

import udesmc
from udesmc.config import load_scenario
from udesmc.config.scenario import parse_scenario
from udesmc.errors import ConfigError
from udesmc.sim.engine import paper_controllers, run
from udesmc.sim.scenario import prepare
from udesmc.studies.bound import torque_limit_bound
from udesmc.studies.paper import paper_study
from udesmc.studies.sound import sound_design_study, zoh_counterpart


def _scenario(**controller):
    data = tomllib.loads(open(load_scenario().source, encoding="utf-8").read())
    data.setdefault("controller", {}).update(controller)   # the older layout's [controller] table
    return parse_scenario(data, "test.toml")


def test_paper_scenario_keeps_the_paper_options():
    c = load_scenario().controller
    assert (c.nominal_b, c.estimator_hold, c.anti_windup) == ("paper", "zoh", False)


def test_scenario_options_beyond_the_paper_and_their_errors():
    sc = _scenario(nominal_b="coupled", estimator_hold="foh")
    assert (sc.controller.nominal_b, sc.controller.estimator_hold) == ("coupled", "foh")
    with pytest.raises(ConfigError, match="estimator_hold"):
        _scenario(estimator_hold="cubic")


def test_coupled_scenario_runs_the_controllers_with_the_full_H0(robot):
    sc = _scenario(nominal_b="coupled", estimator_hold="foh")
    setup = prepare(sc, robot)
    assert setup.nominal_input.shape == (6, 6)
    study = paper_study(setup, udesmc.config.load_gains(), names=("smc-ude",), duration=0.05)
    res = study["smc-ude"]
    c = paper_controllers(udesmc.config.load_gains(), setup.nominal_input, sc.sample_time, ("smc-ude",), "foh")[0]
    assert c.hold == "foh" and c.input_matrix is not None
    # Eq. (8) with the coupled model: d = theta_ddot - H0^-1 tau_est
    d = res.d_true
    assert_allclose(d + res.tau_est @ setup.nominal_input, d + setup.nominal_acceleration(res.tau_est))
    r = res.b_ratio()
    assert np.all((r > 0.3) & (r < 1.5))              # diag(H*^-1 H0): near 1, unlike the paper's b


def test_foh_option_leaves_the_paper_run_unchanged(robot):
    """The default hold is the paper's: a run with hold 'zoh' given explicitly is identical."""
    setup = prepare(load_scenario(), robot)
    g = udesmc.config.load_gains()
    a = run(setup, paper_controllers(g, setup.b, setup.sample_time, ("smc-ude",)), duration=0.2)
    b = run(setup, paper_controllers(g, setup.b, setup.sample_time, ("smc-ude",), "zoh"), duration=0.2)
    f = run(setup, paper_controllers(g, setup.b, setup.sample_time, ("smc-ude",), "foh"), duration=0.2)
    assert np.array_equal(a["smc-ude"].x, b["smc-ude"].x)
    assert not np.array_equal(a["smc-ude"].x, f["smc-ude"].x)


def test_torque_bound_per_joint_and_the_eq40_worst_case(robot):
    setup = prepare(load_scenario(), robot)
    b = torque_limit_bound(setup, dt=0.1, joint_steps=1)
    assert b.per_joint_percent.shape == (6,)
    assert np.all(b.per_joint_percent <= b.bound_percent + 1e-9)
    # the bound is set in the first steps of the start (the first time the optimum is reached), not at one
    # of the later nodes where the optimal trajectory's error ties with it
    assert b.worst_time <= 0.2
    assert np.all((b.per_joint_percent > 0) | ~b.per_joint_resolved)
    # a larger Eq. (40) amplitude can only lower the bound (it enters as a worst case, not along the reference)
    amp = np.asarray(setup.perturbation[0]) * 30.0
    louder = dataclasses.replace(setup, perturbation=(amp, setup.perturbation[1]))
    assert torque_limit_bound(louder, dt=0.1, joint_steps=1).bound_percent < b.bound_percent


def test_sound_designs_short_run(robot):
    """Both sound designs on the first 0.6 s of the SAME scenario: the coupled one is screened on the
    nominal robot, respects the torque limit by allocation, and its run is the scenario's."""
    setup = prepare(load_scenario(), robot)
    sd = sound_design_study(setup, nominal="coupled", duration=0.6)
    assert sd.design.nominal == "coupled" and sd.torque_limit == setup.saturation
    assert len(sd.screening) >= 2 and sd.design.label() in sd.screening
    res = sd.result
    assert res.setup.true_robot is setup.true_robot and res.setup.perturbation is setup.perturbation
    assert np.max(np.abs(res.tau_cmd)) <= setup.saturation * (1 + 1e-12)
    assert 0.0 < sd.at_limit_fraction < 1.0
    assert res.diverged is None
    # the same lam and eta0 with a ZOH estimator: searched again, and the half-sample lag costs tracking
    if sd.design.hold == "foh":
        z = zoh_counterpart(setup, sd, duration=0.6)
        assert z.design.hold == "zoh" and z.design.lam[0] == sd.design.lam[0] and z.design.eta0[0] == sd.design.eta0[0]
        assert np.max(z.design.predicted_ratio) > 10 * np.max(sd.design.predicted_ratio)
