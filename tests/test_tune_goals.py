"""Tuning against goals (udesmc.config.goals, udesmc.studies.goals, ``udesmc tune --goals``): normalisation as
documented, a violated hard goal never reported as met, sensors in the robust set, determinism across workers."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from udesmc.config.goals import Goal, Goals, goal_set_names, load_goals
from udesmc.errors import ConfigError
from udesmc.studies.goals import GoalValues, goal_values, run_measures, with_sensors


def test_a_goals_normalised_value_is_computed_as_documented():
    """By hand: value / limit for a measure that should be small, limit / value for the margin."""
    track = Goal("tracking", "table5", 12.5, hard=False)
    assert track.normalised(10.0) == pytest.approx(0.8) and track.met(10.0) and not track.met(12.6)
    assert Goal("saturation", "at_limit", 0.1).normalised(0.25) == pytest.approx(2.5)
    margin = Goal("margin", "margin", 0.5)
    assert margin.normalised(2.0) == pytest.approx(0.25) and margin.normalised(0.4) == pytest.approx(1.25)
    assert margin.normalised(0.0) == math.inf and margin.normalised(-3.0) == math.inf
    assert math.isnan(track.normalised(math.nan)) and not track.met(math.nan)


def test_a_violated_hard_goal_is_never_reported_as_met():
    g = load_goals("default")
    measures = {"table5": 10.0, "at_limit": 0.1000001, "torque_tv": 2.0, "margin": 5.0, "estimator_speed": 0.1,
                "noise": 0.001}
    gv = goal_values("d", g, measures)
    assert gv.unmet == ["saturation"] and not gv.met and "hard goals not met: saturation" in gv.line()
    assert gv.normalised["tracking"] == pytest.approx(10.0 / 25.0) and gv.worst_soft == pytest.approx(0.4)
    ok = goal_values("d", g, {**measures, "at_limit": 0.1})
    assert ok.met and ok.unmet == [] and "every hard goal met" in ok.line()
    # a goal not measured (NaN: the margin of a design without a UDE) is neither met nor missed
    nan = goal_values("d", g, {**measures, "at_limit": 0.1, "margin": math.nan})
    assert nan.met and math.isnan(nan.normalised["margin"]) and nan.to_dict()["normalised"]["margin"] is None
    assert GoalValues.__dataclass_fields__  # a dataclass with to_dict
    assert json.dumps(gv.to_dict(), allow_nan=False)


def test_the_packaged_sets_and_bad_goal_files_name_the_file_and_key(tmp_path):
    assert goal_set_names() == ("default", "shaped")
    d, s = load_goals("default"), load_goals("shaped")
    assert d.sensors == s.sensors == "encoder-17bit"
    assert {g.name: g.limit for g in d.soft} == {"tracking": 25.0} and {g.name: g.limit for g in s.soft} == {"tracking": 12.5}
    bad = tmp_path / "bad.toml"
    bad.write_text('sensors = "encoder-17bit"\n[goals.tracking]\nmeasure = "table5"\nlimit = -1.0\nhard = false\n')
    with pytest.raises(ConfigError, match=r"bad.toml: goals.tracking.limit = -1.0: must be > 0"):
        load_goals(bad)
    bad.write_text('[goals.tracking]\nmeasure = "speed"\nlimit = 1.0\n')
    with pytest.raises(ConfigError, match=r"bad.toml: goals.tracking.measure"):
        load_goals(bad)
    bad.write_text('[goals.tracking]\nmeasure = "table5"\nlimit = 1.0\nhard = true\n')
    with pytest.raises(ConfigError, match="at least one soft goal"):
        load_goals(bad)
    bad.write_text('sensors = "encoder-99bit"\n[goals.tracking]\nmeasure = "table5"\nlimit = 1.0\nhard = false\n')
    with pytest.raises(ConfigError, match=r"bad.toml: sensors = 'encoder-99bit'"):
        load_goals(bad)
    with pytest.raises(ConfigError, match="neither a goal set"):
        load_goals("no-such-set")


@pytest.fixture(scope="module")
def paper():
    from udesmc.config.design import load_designs
    from udesmc.config import data_path
    from udesmc.config.scenario import load_scenario
    from udesmc.model import load
    from udesmc.sim.scenario import prepare

    setup = prepare(load_scenario(), load())
    return setup, load_designs(data_path("tuned/start-smc-ude.toml"))[0]


def test_the_robust_set_runs_under_the_goals_sensor_profile(paper):
    """Every plant of the robust set measures the angles with the profile, plant i with the seed profile.seed + i,
    and the measured table5 and at_limit are the run's own (recomputed from its samples)."""
    from udesmc.config.sensors import load_sensor_profile
    from udesmc.sim.design import run_designs
    from udesmc.studies.tune import robust_plants

    setup, design = paper
    prof = dataclasses.replace(load_sensor_profile("encoder-17bit"), noise=1e-5, seed=7)
    plants = with_sensors(robust_plants(setup, 2, 0), prof)
    assert [p.scenario.sensors.seed for _, p in plants] == [7, 8, 9]
    assert all(p.scenario.sensors.counts_per_rev == 131072 for _, p in plants)
    r = run_designs(plants[0][1], [design], duration=1.0)[design.name]
    m = run_measures(r)
    amp = np.asarray(setup.scenario.reference.amplitude)
    assert m["table5"] == pytest.approx(np.max(100 * np.max(np.abs(r.error), axis=0) / amp), rel=1e-12)
    hit = np.abs(r.tau) >= setup.saturation * (1 - 1e-9)
    assert m["at_limit"] == pytest.approx(hit.any(axis=1).mean(), rel=1e-12)
    exact = run_designs(setup, [design], duration=1.0)[design.name]
    assert not np.array_equal(exact.tau, r.tau)          # the encoder and the noise reach the torque


def test_linear_goals_refuse_a_fast_estimator_unsimulated(paper):
    """A candidate whose estimator is faster than the bandwidth goal allows is refused before a run (no rows),
    ranked after every simulated candidate; one that meets the linear goals is simulated."""
    from udesmc.studies.tune import INFEASIBLE, VIOLATED, TuneOptions, _evaluate, robust_plants
    from udesmc.studies.goals import constraint_angles

    setup, design = paper
    fast = dataclasses.replace(design, name="fast", observer_poles=((-3000.0, -6000.0),) * design.n_joints)
    opts = TuneOptions(duration=0.5, goals=load_goals("default"))
    plants = with_sensors(robust_plants(setup, 0, 0), opts.goals.profile())
    res = _evaluate([fast, design], plants, constraint_angles(setup.scenario), opts)
    assert res[0].value >= INFEASIBLE and res[0].rows is None and res[0].goals["bandwidth"] > 1.0
    assert res[1].rows is not None and res[1].value < INFEASIBLE
    # half a second of a run is mostly the start: the saturation goal is missed there, and the value says so
    assert (res[1].value >= VIOLATED) == (not all(res[1].goals[g.name] <= 1 for g in opts.goals.hard))


def test_a_tune_against_goals_is_deterministic_across_one_and_two_workers(paper):
    pytest.importorskip("cma")
    pytest.importorskip("distributed")
    from distributed import Client

    from udesmc.studies.campaign import local_cluster
    from udesmc.studies.tune import TuneOptions, tune

    setup, start = paper
    opts = TuneOptions(budget=8, popsize=4, robust=1, seed=3, duration=0.5)
    here = tune(setup, start, opts)
    with local_cluster(2, processes=False) as cluster, Client(cluster) as client:
        there = tune(setup, start, opts, client=client)
    assert dataclasses.replace(there.design, source="") == dataclasses.replace(here.design, source="")
    assert there.value == here.value and here.options.goals.name == "default"
    np.testing.assert_array_equal(there.history, here.history)
    assert here.goals is not None and here.goals.normalised == there.goals.normalised
    assert (here.unmet == []) == here.goals.met


def test_tune_on_a_three_arm_robot_with_goals_from_init(tmp_path):
    """Arms of one, one and two links, the goals file `udesmc init` writes: every hard goal met or the unmet ones
    named in one line, and the record keeps the goals in and out of sample."""
    pytest.importorskip("cma")
    from conftest import robot_toml

    robot = tmp_path / "three_arms.toml"
    robot.write_text(robot_toml((1, 1, 2)))
    run = [sys.executable, "-m", "udesmc"]
    init = subprocess.run(run + ["init", "--params", str(robot), str(tmp_path / "cfg")], capture_output=True, text=True)
    assert init.returncode == 0, init.stderr
    goals = tmp_path / "cfg" / "goals.toml"
    assert load_goals(goals).goals == load_goals("default").goals
    out = subprocess.run(run + ["tune", "--params", str(robot), "--scenario", str(tmp_path / "cfg" / "scenario.toml"),
                                "--design", str(tmp_path / "cfg" / "design.toml"), "--goals", str(goals),
                                "--out", str(tmp_path / "t.toml"), "--budget", "8", "--popsize", "4", "--robust", "1",
                                "--duration", "0.5", "--validate", "3", "--quiet"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("goals on the robust set"))
    rec = json.loads((tmp_path / "t.json").read_text())
    unmet = rec["goals"]["unmet"]
    assert (line.endswith("every hard goal met") and unmet == []) or line.endswith(
        "hard goals not met: " + ", ".join(unmet))
    assert rec["validation"]["plants"] == 3 and rec["validation"]["goals"]["normalised"].keys() == \
        rec["goals"]["normalised"].keys()
    assert rec["options"]["goals"]["name"] == "goals"
    # every evaluated candidate's goals are kept (the report's trade-off) and read back
    from udesmc.studies.tune import load_tuned

    t = load_tuned(tmp_path / "t.toml")
    assert t.evaluated.shape == (rec["evaluations"], len(rec["evaluated"]["goals"])) == (rec["evaluations"], 6)
    assert t.options.goals.goals == load_goals(goals).goals


def test_the_pareto_front_is_the_non_dominated_set_of_candidates_meeting_the_other_hard_goals():
    """By hand: six candidates, one missing another hard goal (excluded), one not simulated (NaN, excluded)."""
    from udesmc.studies.goals import pareto_front

    g = load_goals("default")
    names = [x.name for x in g.goals]
    rows = np.full((6, len(names)), 0.5)
    tr, sm, sat = names.index("tracking"), names.index("smoothness"), names.index("saturation")
    rows[:, tr] = [1.2, 1.0, 0.9, 1.1, 0.5, np.nan]
    rows[:, sm] = [0.4, 0.6, 0.9, 0.7, 0.1, np.nan]
    rows[4, sat] = 1.5                                  # misses the saturation goal
    pts, front = pareto_front(rows, g, "tracking", "smoothness")
    assert len(pts) == 4
    assert front.tolist() == [[0.9, 0.9], [1.0, 0.6], [1.2, 0.4]]     # (1.1, 0.7) is dominated by (1.0, 0.6)
