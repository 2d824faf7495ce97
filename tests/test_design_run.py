"""One carrier from a design to its run (udesmc.sim.design.prepared / DesignRun), one drawn set-up
(udesmc.sim.scenario.drawn_setup), and the constants every module takes from udesmc.config."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from udesmc.config import load_gains
from udesmc.config.design import HOLDS, KINDS, estimator_feed, load_designs
from udesmc.config.dispersions import load_dispersions
from udesmc.config.scenario import MAX_PLANTS
from udesmc.errors import ConfigError
from udesmc.sim import engine
from udesmc.sim.design import design_setup, prepared, run_together
from udesmc.sim.scenario import drawn_setup, prepare, scaled_params, with_payload


def _shaped_commanded(d):
    """`d` with the estimators fed the commanded torque, anti-windup and shaped references (all off in the paper)."""
    return dataclasses.replace(d, name="carried", structure=dataclasses.replace(
        d.structure, estimator_torque="commanded", anti_windup=True, reference_window=0.4, reference_start=0.1))


def test_a_design_run_carries_the_structure_to_the_loop(setup):
    """DesignRun.run is the engine run with the structure's options written out by hand (bitwise), and each option
    reaches the loop (leaving one out changes the run)."""
    d = _shaped_commanded(load_designs()[2])
    r = prepared(d, setup)
    assert r.setup.nominal is design_setup(d, setup).nominal                  # the paper's b: the set-up's own
    got = r.run(duration=0.3)["carried"]
    ctrl = prepared(d, setup).controller
    by_hand = engine.run(r.setup, [ctrl], duration=0.3, estimator_torque="commanded", anti_windup=True,
                         reference_shapes=[(0.4, 0.1)])["carried"]
    for k in ("x", "tau_cmd", "tau", "tau_est", "d_hat", "rate_hat"):
        np.testing.assert_array_equal(getattr(got, k), getattr(by_hand, k))
    assert got.options["estimator_torque"] == "commanded" and got.options["anti_windup"] is True
    unshaped = engine.run(r.setup, [ctrl], duration=0.3, estimator_torque="commanded", anti_windup=True)["carried"]
    assert np.abs(unshaped.tau_cmd - got.tau_cmd).max() > 1e-6


def test_run_together_batches_designs_of_one_feed_and_refuses_mixed_ones(setup):
    """Batched, each design's run is its run alone (bitwise); designs of two estimator feeds cannot share a loop."""
    paper = load_designs()
    runs = [prepared(d, setup) for d in paper]
    together = run_together(runs, duration=0.2)
    for r in runs:
        np.testing.assert_array_equal(together[r.name].x, r.run(duration=0.2)[r.name].x)
    other = prepared(_shaped_commanded(paper[2]), setup)
    with pytest.raises(ConfigError, match="estimator_torque and anti_windup"):
        run_together([runs[0], other], duration=0.2)
    with pytest.raises(ConfigError, match="reference_shapes"):
        engine.run(setup, [runs[0].controller], duration=0.2, reference_shapes=[(0.1, 0.0), (0.0, 0.0)])
    with pytest.raises(ConfigError, match=r"structure\.reference_window"):
        engine.run(setup, [runs[0].controller], duration=0.2, reference_shapes=[(-0.1, 0.0)])


@pytest.mark.parametrize("torque, aw, want", [("commanded", False, "commanded"), ("commanded", True, "saturated"),
                                              ("saturated", False, "saturated"), ("saturated", True, "saturated")])
def test_the_estimator_feed_rule_is_what_the_loop_feeds(setup, torque, aw, want):
    """estimator_feed against the engine's own record: the torque the estimators took (tau_est) is the saturated
    one (tau) or the commanded one (tau_cmd), and the paper's start saturates, so the two differ."""
    assert estimator_feed(torque, aw) == want
    ctrls = engine.paper_controllers(load_gains(), setup.nominal_input, setup.sample_time, ["smc-ude"])
    r = engine.run(setup, ctrls, duration=0.2, estimator_torque=torque, anti_windup=aw)["smc-ude"]
    assert np.abs(r.tau - r.tau_cmd).max() > 1e-3                      # saturated at the start
    np.testing.assert_array_equal(r.tau_est, r.tau if want == "saturated" else r.tau_cmd)


@pytest.mark.parametrize("keep_timing", [False, True])
def test_a_drawn_set_up_is_prepare_of_the_draw_on_the_nominal_model(setup, keep_timing):
    """drawn_setup against prepare's own rules applied to the draw (its scenario prepared on the nominal model,
    its drawn plant holding the payload): the same plant, limits, load and Eq. (40) term, the nominal model kept."""
    disp = load_dispersions()
    base = scaled_params(setup.robot.params, setup.scenario)
    for i in range(3):
        d = disp.draw(i, 11, base, setup.scenario)
        s = drawn_setup(setup, d, keep_timing=keep_timing)
        sc = (dataclasses.replace(d.scenario, sample_time=setup.scenario.sample_time,
                                  duration=setup.scenario.duration) if keep_timing else d.scenario)
        want = prepare(sc, setup.robot, nominal=setup.nominal)
        want = dataclasses.replace(want, true_robot=setup.robot.with_params(with_payload(d.params, sc)))
        assert s.scenario == sc and s.nominal is setup.nominal and s.robot is setup.robot
        assert s.saturation == want.saturation and np.array_equal(s.load_torque, want.load_torque)
        assert (s.perturbation is None) == (want.perturbation is None)
        if s.perturbation is not None:
            np.testing.assert_array_equal(s.perturbation[0], want.perturbation[0])
            assert s.perturbation[1] == want.perturbation[1]
        np.testing.assert_array_equal(s.true_robot.parameter_vector, want.true_robot.parameter_vector)
        assert not np.array_equal(s.true_robot.parameter_vector, setup.true_robot.parameter_vector)


def test_kinds_holds_and_the_plant_limit_are_written_once():
    """Every module that names the controller kinds, the holds or the compiled call's plant limit takes udesmc.config's."""
    from udesmc.cli import blocks as cli_blocks, simulate as cli_simulate
    from udesmc.control import _checks
    from udesmc.sim import compiled
    from udesmc.studies import campaign

    assert engine.CONTROLLER_NAMES is KINDS and campaign.DESIGN_NAMES is KINDS and cli_blocks.KINDS is KINDS
    assert cli_simulate.CHOICES == (*KINDS, "all")
    assert _checks.HOLDS is HOLDS and compiled.MAX_PLANTS is MAX_PLANTS
