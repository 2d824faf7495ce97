"""udesmc.studies.tune and ``udesmc tune``: the parametrisation, the linear constraint, determinism, resume, reproduction."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

pytest.importorskip("cma", reason="tune needs the cma package (pip install -e '.[test]')")

from udesmc.config.design import load_designs, parse_designs  # noqa: E402
from udesmc.errors import ConfigError  # noqa: E402
from udesmc.studies.tune import (INFEASIBLE, TuneOptions, _evaluate, design_vector, estimator_from_poles,  # noqa: E402
                                 robust_plants, run_on_plants, tune, vector_design)


def test_estimator_poles_are_placed_where_asked():
    a, rho = np.array([20.0, 35.0, 80.0]), np.array([1.5, 2.0, 3.2])
    beta1, beta2, tf = estimator_from_poles(a, rho)
    for j in range(3):
        roots = np.sort(np.roots([1.0, beta1[j], beta2[j], beta2[j] / tf[j]]).real)
        want = np.sort(-a[j] * rho[j] ** np.arange(3))
        np.testing.assert_allclose(roots, want, rtol=1e-9)


def test_the_coordinates_map_back_to_the_same_design():
    d = load_designs()[2]                                     # paper-smc-ude
    x = design_vector(d)
    d1 = vector_design(x, d, "once")
    d2 = vector_design(design_vector(d1), d, "twice")
    np.testing.assert_allclose(np.array(d2.observer_gain), np.array(d1.observer_gain), rtol=1e-10)
    np.testing.assert_allclose(d2.tf, d1.tf, rtol=1e-10)
    np.testing.assert_allclose(d1.lam, d.lam, rtol=1e-14)
    assert d1.D == d.D and d1.structure == d.structure


def test_only_smc_ude_designs_are_tuned():
    from udesmc.errors import DesignError

    with pytest.raises(DesignError, match="SMC \\+ UDE"):
        design_vector(load_designs()[0])


@pytest.mark.parametrize("bad", [dict(objective="max"), dict(budget=0), dict(margin=float("nan")), dict(popsize=1),
                                 dict(duration=-1.0)])
def test_bad_options_name_the_option(bad):
    with pytest.raises(ConfigError, match=next(iter(bad))):
        TuneOptions(**bad)


@pytest.fixture(scope="module")
def small(robot_files):
    """A one-arm, two-link robot with its derived scenario (0.3 s runs) and derived SMC + UDE design."""
    from udesmc.model import load
    from udesmc.sim.scenario import prepare
    from udesmc.studies.defaults import derived_configuration

    robot = load(robot_files["one_arm_two_links"])
    scenario, designs = derived_configuration(robot)
    return prepare(scenario, robot), designs[-1]


def test_a_candidate_without_the_margin_is_refused_before_it_is_simulated(small):
    setup, start = small
    slow = dataclasses.replace(start, name="slow", eta0=(0.05,) * start.n_joints)     # slowest pole -eta0
    plants = robust_plants(setup, 0, 0)
    angles = np.zeros((3, setup.n_joints))
    res = _evaluate([slow, dataclasses.replace(start, name="ok")], plants, angles, TuneOptions(objective="table5", margin=0.5, duration=0.05))
    assert res[0].value >= INFEASIBLE and res[0].rows is None and res[0].margin < 0.5
    assert res[1].value < 100.0 and res[1].rows.shape == (1, setup.n_joints)


def test_same_seed_same_design_and_a_resumed_tune_ends_where_an_uninterrupted_one_does(small, tmp_path):
    setup, start = small
    opts = TuneOptions(objective="table5", budget=12, popsize=4, robust=1, seed=5, duration=0.3)
    a = tune(setup, start, opts)
    b = tune(setup, start, opts)
    assert a.design_text() == b.design_text() and a.evaluations == 12 and a.generations == 3
    # the value is the returned design's own, re-run on the robust set (not a copy of the start's)
    plants = robust_plants(setup, opts.robust, opts.seed)
    assert a.value == pytest.approx(float(run_on_plants(a.design, plants, duration=opts.duration).max()), rel=1e-9)
    # a start that is not the best (half the surface slopes) is improved on by more than 10 %
    poor = dataclasses.replace(start, name="poor", lam=tuple(0.5 * x for x in start.lam))
    p = tune(setup, poor, opts)
    assert p.start_value == pytest.approx(float(run_on_plants(poor, plants, duration=opts.duration).max()), rel=1e-9)
    assert p.value < 0.9 * p.start_value and p.design_text() != a.design_text()
    assert p.history[-1, 1] == p.value and np.all(np.diff(p.history[:, 1]) <= 0.0)

    ck = tmp_path / "tune.ckpt"

    class Stop(Exception):
        pass

    def interrupt(gen, *_):
        if gen == 1:
            raise Stop
    with pytest.raises(Stop):
        tune(setup, start, opts, checkpoint=ck, progress=interrupt)
    assert ck.exists()
    c = tune(setup, start, opts, checkpoint=ck)
    assert c.design_text() == a.design_text() and c.generations == 3
    with pytest.raises(ConfigError, match="another"):
        tune(setup, start, dataclasses.replace(opts, seed=6), checkpoint=ck)


def test_the_tuned_value_is_what_a_run_of_the_written_design_gives(small):
    from udesmc.sim.design import run_designs

    setup, start = small
    r = tune(setup, start, TuneOptions(objective="table5", budget=4, popsize=4, robust=0, seed=1, duration=0.3))
    design = parse_designs(tomllib.loads(r.design_text()), "tuned.toml")[0]
    assert dataclasses.replace(design, source="") == dataclasses.replace(r.design, source="")
    study = run_designs(setup, [design], duration=0.3)
    row = study.table5()[design.name]
    np.testing.assert_allclose(row, r.rows[0], rtol=1e-12)
    assert r.value == pytest.approx(float(np.max(row)), rel=1e-12)


def test_cli_writes_a_design_that_loads_and_refuses_a_folder_as_out(robot_files, small, tmp_path):
    from udesmc.config.design import design_to_toml

    start = tmp_path / "start.toml"
    start.write_text(design_to_toml(small[1]))
    out = tmp_path / "tuned.toml"
    cmd = [sys.executable, "-m", "udesmc", "tune", "--params", str(robot_files["one_arm_two_links"]), "--out", str(out),
           "--budget", "4", "--popsize", "4", "--robust", "0", "--duration", "0.2", "--design", str(start), "--json"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert doc["evaluations"] == 4 and doc["out"] == str(out) and doc["start"] == small[1].name
    assert load_designs(out)[0].kind == "smc-ude"
    bad = subprocess.run(cmd[:7] + [str(tmp_path)] + cmd[8:], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--out" in bad.stderr and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    # shaped references from the command line: carried into the tuned design, a bad value refused by name
    shaped = subprocess.run(cmd[:-1] + ["--reference-window", "0.1", "--reference-start", "0.05", "--keep-shaping",
                                        "--json"],
                            capture_output=True, text=True, timeout=300)
    assert shaped.returncode == 0, shaped.stderr
    got = load_designs(out)[0]
    assert (got.name, got.structure.reference_window, got.structure.reference_start) == ("tuned-shaped-smc-ude", 0.1, 0.05)
    neg = subprocess.run(cmd + ["--reference-start", "-1"], capture_output=True, text=True, timeout=120)
    assert neg.returncode == 2 and "--reference-start" in neg.stderr and "Traceback" not in neg.stderr


def test_validation_runs_unseen_plants_in_one_loop_as_each_alone(small):
    """validate: the scenario's plant and plants drawn with another seed, batched; each row equals the design's
    run on that plant alone; the verdict follows the numbers."""
    from udesmc.sim.design import build_controller, design_setup
    from udesmc.sim.engine import run
    from udesmc.studies.tune import validate

    setup, start = small
    v = validate(setup, start, plants=5, seed=77, duration=0.3)
    assert v.rows_percent.shape == (5, setup.n_joints) and v.seed == 77
    drawn = robust_plants(setup, 5, 77)
    for i in (0, 3):
        st = design_setup(start, drawn[i + 1][1])
        alone = run(st, [build_controller(start, st)], duration=0.3, keep_going=True,
                    estimator_torque=start.structure.estimator_torque)
        np.testing.assert_allclose(v.rows_percent[i], next(iter(alone.results.values())).metrics.ratio_percent,
                                   rtol=1e-12)
    assert v.worst_percent == pytest.approx(float(np.max(v.rows_percent)))
    assert v.worst_over_nominal == pytest.approx(v.worst_percent / v.nominal_percent)
    assert v.holds == (v.failed == 0 and v.worst_over_nominal <= 1.5) and v.failed >= v.diverged
    # the verdict of each run is the one rule's (udesmc.sim.verdict), as simulate says it
    from udesmc.sim.verdict import judge

    st = design_setup(start, drawn[1][1])
    alone = run(st, [build_controller(start, st)], duration=0.3, keep_going=True,
                estimator_torque=start.structure.estimator_torque)
    first = judge(next(iter(alone.results.values())))
    mine = []
    from udesmc.studies.tune import run_on_plants

    run_on_plants(start, drawn[1:2], 0.3, verdicts=mine)
    assert (mine[0].stable, mine[0].smooth) == (first.stable, first.smooth)
    tight = validate(setup, start, plants=5, seed=77, duration=0.3, ratio_limit=0.5 * v.worst_over_nominal)
    assert not tight.holds
    with pytest.raises(ConfigError, match="validate"):
        validate(setup, start, plants=0)


def test_a_tune_on_a_dask_cluster_gives_the_same_result(small):
    """--scheduler / --workers: each generation's candidates as tasks on two workers give the result of the
    tune in one process (the same design, value and history)."""
    pytest.importorskip("distributed")
    from distributed import Client

    from udesmc.studies.campaign import local_cluster

    setup, start = small
    opts = TuneOptions(budget=8, popsize=4, robust=1, seed=3, duration=0.3)
    here = tune(setup, start, opts)
    with local_cluster(2, processes=False) as cluster, Client(cluster) as client:
        there = tune(setup, start, opts, client=client)
    assert dataclasses.replace(there.design, source="") == dataclasses.replace(here.design, source="")
    assert there.value == here.value
    np.testing.assert_array_equal(there.history, here.history)


def test_tune_on_a_three_arm_robot_with_different_link_counts(tmp_path):
    """Arms of one, one and two links: the tuned design's coupled loop has the margin on every plant of the
    robust set, and its run (written to the design file, run again) stays inside the bounds."""
    from conftest import robot_toml
    from udesmc.model import load
    from udesmc.sim.design import run_designs
    from udesmc.sim.scenario import prepare
    from udesmc.studies.defaults import derived_configuration
    from udesmc.studies.tune import _margin

    path = tmp_path / "three_arms.toml"
    path.write_text(robot_toml((1, 1, 2)))
    robot = load(path)
    scenario, designs = derived_configuration(robot)
    setup = prepare(scenario, robot)
    opts = TuneOptions(objective="table5", budget=8, popsize=4, robust=1, seed=2, duration=0.5)
    r = tune(setup, designs[-1], opts)
    assert r.design.n_joints == 4 and r.margin >= opts.margin
    plants = robust_plants(setup, opts.robust, opts.seed)
    sc = setup.scenario
    angles = setup.reference(np.linspace(0.0, min(sc.reference.stop_time, sc.duration), 41))[0]
    assert _margin(r.design, plants, angles) >= opts.margin
    design = parse_designs(tomllib.loads(r.design_text()), "tuned.toml", 4)[0]
    run = run_designs(setup, [design], duration=0.5)[design.name]
    assert run.diverged is None
