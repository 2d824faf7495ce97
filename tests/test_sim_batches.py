"""Batches of plants in the sampled loop on both backends: each plant its own parameters in one call of the loop,
and any number of plants (calls of at most MAX_PLANTS, the same results as one call)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from udesmc.config import load_gains, load_scenario
from udesmc.control import SMCUDE
from udesmc.errors import SimulationDiverged
from udesmc.sim import compiled as _c
from udesmc.sim import engine
from udesmc.sim.scenario import prepare

FIELDS = ("t", "x", "tau_cmd", "tau", "tau_est", "rate_hat", "d_hat")


@pytest.fixture(scope="module")
def drawn(robot):
    """Four plants of the dual arm, each its own link masses, saturation, load and Eq. (40) amplitudes."""
    sc = load_scenario()
    base = prepare(sc, robot)
    rng = np.random.default_rng(3)
    K = robot.n_joints
    plants = [prepare(dataclasses.replace(
        sc, plant=dataclasses.replace(sc.plant, link_mass_scale=float(rng.uniform(1.0, 1.4))),
        actuator=dataclasses.replace(sc.actuator, saturation=float(rng.uniform(8.0, 12.0)),
                                     load_torque=tuple(rng.uniform(0.0, 1.0, K))),
        perturbation=dataclasses.replace(sc.perturbation, amplitude=tuple(rng.uniform(0.0, 0.05, K)))),
        robot, nominal=base.nominal) for _ in range(4)]
    return base, plants


def _controllers(setup, n):
    g = load_gains().smc_ude
    ctrls = [SMCUDE(g.lam, g.eta0, g.D, g.tf, g.observer_poles, setup.b * (1.0 + 0.2 * j), setup.scenario.sample_time)
             for j in range(n)]
    for j, c in enumerate(ctrls):
        c.name = f"c{j}"
    return ctrls


def test_the_python_loop_runs_plants_with_their_own_parameters_in_one_call(drawn):
    """compiled=False: the plants batched in one call of the loop, each run as it runs alone (bit for bit: the
    plants are independent), and the plants' runs differ."""
    base, plants = drawn
    ctrls = _controllers(base, len(plants))
    together = engine.run(base, ctrls, plants=plants, duration=0.2, compiled=False, keep_going=True)
    for c, s in zip(ctrls, plants):
        alone = engine.run(s, [c], duration=0.2, compiled=False, keep_going=True)[c.name]
        assert together[c.name].setup is s
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(together[c.name], f), getattr(alone, f), err_msg=f"{c.name} {f}")
    assert np.abs(together["c0"].x - together["c1"].x).max() > 1e-6


@pytest.mark.parametrize("keep_going", [True, False])
def test_more_plants_than_one_call_takes_give_the_results_of_one_call(robot, monkeypatch, keep_going):
    """Five controllers in calls of two (MAX_PLANTS lowered) equal one call of five, stops and errors included."""
    sc = load_scenario()
    sc = dataclasses.replace(sc, bounds=dataclasses.replace(sc.bounds, joint_angle=0.12))
    st = prepare(sc, robot)
    ctrls = engine.paper_controllers(load_gains(), st.b, sc.sample_time) + _controllers(st, 2)

    def go():
        try:
            return engine.run(st, ctrls, duration=3.0, keep_going=keep_going), None
        except SimulationDiverged as exc:
            return exc.partial, exc

    one, err1 = go()
    monkeypatch.setattr(_c, "MAX_PLANTS", 2)
    chunked, err2 = go()
    stopped = [n for n in one if one[n].diverged]
    assert stopped, "the case must stop a plant"
    assert list(one.results) == list(chunked.results)
    for name in one:
        a, b = one[name], chunked[name]
        assert a.diverged == b.diverged, name
        for f in FIELDS:
            # the later plants' states at the stopping sample too: one call records every plant's before it stops
            # (it left them zero there, where the chunked run had them)
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f"{name} {f}")
    assert (err1 is None) == keep_going and (err2 is None) == keep_going
    if err1 is not None:
        assert str(err1) == str(err2) and err1.time == err2.time
        np.testing.assert_array_equal(err1.state, err2.state)


def test_benchmark_python_backend_quick_prints_one_json_line():
    script = Path(__file__).resolve().parents[1] / "analysis" / "benchmark_python_backend.py"
    r = subprocess.run([sys.executable, str(script), "--quick", "--repeat", "1"], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    assert doc["backend"] == "numpy" and doc["batch_plants"] == 10
    assert doc["study_samples"] == 200 and doc["batch_samples"] == 50
    assert doc["after"]["study_s"] > 0 and doc["after"]["batch_s"] > 0
