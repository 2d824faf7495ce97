"""The tune's record beside its design file (udesmc.studies.tune.write_tuned / load_tuned): what it holds is the
TuneResult's, its fingerprint tells the problem it belongs to, and a missing, malformed or stale record is a
ConfigError naming the file and the key."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("cma", reason="tune needs the cma package (pip install -e '.[test]')")

from udesmc.errors import ConfigError  # noqa: E402
from udesmc.studies.tune import TuneOptions, load_tuned, record_path, tune, write_tuned  # noqa: E402


@pytest.fixture(scope="module")
def written(robot_files, tmp_path_factory):
    """(setup, start design, TuneResult, design file): a 4-evaluation tune of the one-arm two-link robot's derived
    SMC + UDE design (0.3 s runs, one drawn plant), written with its record."""
    from udesmc.model import load
    from udesmc.sim.scenario import prepare
    from udesmc.studies.defaults import derived_configuration

    robot = load(robot_files["one_arm_two_links"])
    scenario, designs = derived_configuration(robot)
    setup = prepare(scenario, robot)
    r = tune(setup, designs[-1], TuneOptions(budget=4, popsize=4, robust=1, seed=2, duration=0.3))
    out = tmp_path_factory.mktemp("record") / "tuned.toml"
    assert write_tuned(out, r, setup, designs[-1]) == record_path(out) == out.with_suffix(".json")
    return setup, designs[-1], r, out


def test_the_record_holds_the_result_and_tells_its_problem(written):
    setup, start, r, out = written
    t = load_tuned(out)
    assert dataclasses.replace(t.design, source="") == dataclasses.replace(r.design, source="")
    assert t.text == r.design_text() and t.options == r.options and t.start.name == start.name
    assert dataclasses.replace(t.start, source="") == dataclasses.replace(start, source="")
    np.testing.assert_array_equal(t.history, r.history)
    np.testing.assert_array_equal(t.largest_percent, r.rows.max(axis=1))
    assert t.plants == tuple(r.plants) and t.value == r.value and t.margin == r.margin
    assert t.start_value == r.start_value and t.record["evaluations"] == r.evaluations == 4
    assert t.mismatch(setup) == ()
    longer = dataclasses.replace(setup, scenario=dataclasses.replace(setup.scenario, duration=setup.scenario.duration
                                                                     + 1.0))
    assert t.mismatch(longer) == ("scenario",)
    other = dataclasses.replace(t, options=dataclasses.replace(t.options, seed=9))
    assert other.mismatch(setup) == ("record",)


def test_a_missing_malformed_or_stale_record_names_the_file_and_the_key(written, tmp_path):
    _, _, _, out = written
    design, rec = tmp_path / "t.toml", tmp_path / "t.json"
    design.write_bytes(out.read_bytes())
    doc = json.loads(out.with_suffix(".json").read_text(encoding="utf-8"))
    with pytest.raises(ConfigError, match=r"t\.toml: record"):
        load_tuned(design)                                       # no record beside it
    rec.write_text("{not json", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"t\.json: <json>"):
        load_tuned(design)
    for key, value in (("history.best_percent", None), ("options", {"budget": 0}), ("kind", "other"),
                       ("robust_set.largest_percent", [1.0])):
        bad = json.loads(json.dumps(doc))
        head, _, last = key.rpartition(".")
        parent = bad[head] if head else bad
        if value is None:
            del parent[last]
        else:
            parent[last] = value
        rec.write_text(json.dumps(bad), encoding="utf-8")
        with pytest.raises(ConfigError, match=rf"t\.json: {key.split('.')[0]}"):
            load_tuned(design)
    rec.write_text(json.dumps(doc), encoding="utf-8")
    assert load_tuned(design).design.name == "tuned-smc-ude"
    design.write_text(out.read_text(encoding="utf-8") + "\n# edited\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"t\.json: design\.sha256"):
        load_tuned(design)


def test_tune_writes_the_record_beside_the_design_and_refuses_a_json_out(robot_files, tmp_path):
    cmd = [sys.executable, "-m", "udesmc", "tune", "--params", str(robot_files["one_arm_two_links"]), "--budget", "4",
           "--popsize", "4", "--robust", "0", "--duration", "0.2", "--json", "--out"]
    env = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run(cmd + [str(tmp_path / "t.json")], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 2 and "--out" in r.stderr and ".toml" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "t.json").exists()
    r = subprocess.run(cmd + [str(tmp_path / "t.toml")], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["record"] == str(tmp_path / "t.json")
    assert load_tuned(tmp_path / "t.toml").value == doc["value_percent"]
