"""Any robot, end to end: robots other than the paper's, given only --params, through model, verify-eq39,
simulate and init; the derived defaults follow their documented rule and say so in one line on stderr."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import robot_toml
from udesmc.cli import main
from udesmc.config import load_robot, load_scenario
from udesmc.config.design import load_designs
from udesmc.studies.defaults import derived_configuration, derived_scenario, perturbation_pattern

#: one arm of two links; two arms of different link counts; three arms of two links; four arms of one link
STRUCTURES = {"one_arm_two_links": (2,), "arms_of_one_and_three": (1, 3), "three_arms_two_links": (2, 2, 2),
              "four_arms_one_link": (1, 1, 1, 1)}


@pytest.fixture(scope="module")
def robot_paths(tmp_path_factory) -> dict:
    d = Path(tmp_path_factory.mktemp("any_robot"))
    out = {}
    for name, structure in STRUCTURES.items():
        p = d / f"{name}.toml"
        p.write_text(robot_toml(structure))
        out[name] = str(p)
    return out


def _one_notice_line(err: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "not the paper's robot" in lines[0] and "derived" in lines[0], err


def test_derived_scenario_follows_the_rule():
    params = load_robot(None)
    import dataclasses
    paper = load_scenario()
    assert dataclasses.replace(derived_scenario(params), name=paper.name, source=paper.source) == paper
    import tomllib
    from udesmc.config.robot import parse_robot
    r = parse_robot(tomllib.loads(robot_toml((1, 4))), "x.toml")
    s = derived_scenario(r)
    assert s.reference.shape == ("sin", "one_minus_cos", "one_minus_cos", "one_minus_cos", "one_minus_cos")
    np.testing.assert_allclose(s.perturbation.amplitude, [0.03, 0.03, 0.01, 0.003, 0.0009], rtol=1e-12)
    assert s.actuator.saturation == 10.0 and s.actuator.load_torque == (0.5,) * 5 and s.n_joints == 5
    assert (s.plant.link_mass_scale, s.plant.link_inertia_scale) == (1.2, 1.2)
    assert perturbation_pattern(5) == pytest.approx(0.003 * 0.3 ** 2, rel=1e-12)


@pytest.mark.parametrize("name", list(STRUCTURES))
def test_every_command_runs_with_only_params(name, robot_paths, tmp_path, capsys):
    path = robot_paths[name]
    K = sum(STRUCTURES[name])
    assert main(["model", "--params", path]) == 0
    cap = capsys.readouterr()
    assert f"K = {K} joints" in cap.out
    _one_notice_line(cap.err)

    assert main(["verify-eq39", "--params", path, "--json"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert doc["ok"] is True and len(doc["designs"][0]["joints"]) == K
    _one_notice_line(cap.err)

    assert main(["simulate", "--params", path, "--duration", "0.3", "--json"]) == 0
    cap = capsys.readouterr()
    _one_notice_line(cap.err)
    direct = json.loads(cap.out)
    assert set(direct["controllers"]) == {"derived-smc", "derived-pd-ude", "derived-smc-ude"}
    assert direct["paper_table5"] is None and "not the paper's" in direct["paper_table5_not_shown"]
    for c in direct["controllers"].values():
        assert len(c["ratio_percent"]) == K and c["diverged"] is None
    assert all(v["status"] in ("stable", "unstable") for v in direct["verdicts"].values())

    # text output: K joint columns, no paper rows, a verdict line per design last
    assert main(["simulate", "--params", path, "--duration", "0.3"]) == 0
    out = capsys.readouterr().out
    assert f"joint {K}" in out and f"joint {K + 1}" not in out and "(paper)" not in out
    assert [line.split(":")[0] for line in out.rstrip().splitlines()[-3:]] == [
        "derived-smc", "derived-pd-ude", "derived-smc-ude"]

    # init writes the same configuration: simulate with its files equals simulate with --params alone
    d = tmp_path / "cfg"
    assert main(["init", "--params", path, str(d)]) == 0
    capsys.readouterr()
    scenario, designs = derived_configuration(__import__("udesmc").model.load(path))
    assert load_designs(d / "design.toml") == designs
    assert main(["simulate", "--params", path, "--scenario", str(d / "scenario.toml"), "--design",
                 str(d / "design.toml"), "--duration", "0.3", "--json"]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""                                   # nothing derived: no notice
    via_files = json.loads(cap.out)
    assert set(via_files["controllers"]) == set(direct["controllers"])
    for k, v in direct["controllers"].items():            # every number equal, wall times aside
        assert {f: x for f, x in via_files["controllers"][k].items() if f != "wall_s"} == \
            {f: x for f, x in v.items() if f != "wall_s"}

    # ... and a dispersion file around them that names the robot and the scenario: a campaign of the designs
    from udesmc.config.dispersions import load_dispersions
    from udesmc.config.scenario import load_scenario as ls
    disp = load_dispersions(d / "dispersions.toml")
    assert Path(disp.robot).resolve() == Path(path).resolve()
    assert Path(disp.scenario).resolve() == (d / "scenario.toml").resolve()
    assert dataclasses.replace(ls(disp.scenario), source="") == dataclasses.replace(scenario, source="")
    assert disp.quantities == load_dispersions().quantities
    pytest.importorskip("pyarrow")
    from udesmc.studies.campaign import CampaignSpec, run_campaign, summary
    spec = CampaignSpec.create(d / "dispersions.toml", [str(d / "design.toml")], seed=0, runs=2)
    run_campaign(spec, tmp_path / "store", in_process=True)
    s = summary(tmp_path / "store")
    assert s.runs_present == 2 and list(s.designs) == [x.name for x in designs]
    assert all(len(v.quantiles["ratio_percent"]) == K + 1 for v in s.designs.values())
    if K != 6:                                            # the gains file's designs are the paper's six joints
        from udesmc.errors import ConfigError
        with pytest.raises(ConfigError, match="gains file's designs \\(smc\\)"):
            CampaignSpec.create(d / "dispersions.toml", ["smc", str(d / "design.toml")], seed=0, runs=1)

    # init does not replace files unless told to
    assert main(["init", "--params", path, str(d)]) == 2
    assert "exists already" in capsys.readouterr().err
    assert main(["init", "--params", path, str(d), "--force"]) == 0


def test_paper_robot_keeps_the_paper_configuration(tmp_path, capsys):
    assert main(["init", str(tmp_path / "p")]) == 0
    assert capsys.readouterr().err == ""
    assert load_designs(tmp_path / "p" / "design.toml") == load_designs()
    from udesmc.config.scenario import load_scenario as ls
    import dataclasses
    s = ls(tmp_path / "p" / "scenario.toml")
    assert dataclasses.replace(s, source="") == dataclasses.replace(load_scenario(), source="")


def test_a_two_joint_run_with_the_paper_designs_names_the_file(robot_paths, capsys):
    from udesmc.config import data_path

    path = robot_paths["one_arm_two_links"]
    designs = str(data_path("paper_designs.toml"))
    assert main(["simulate", "--params", path, "--design", designs, "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert designs in err and "designs.paper-smc.gains.lam" in err and "expected 2 numbers" in err
    gains = str(data_path("gains.toml"))
    assert main(["simulate", "--params", path, "--gains", gains, "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert gains in err and "expected 2 numbers" in err and "Traceback" not in err
