"""Design files: validation (file, dotted key, value), exact round trip, the paper's designs give the paper's runs,
and a design search result written as a file reproduces its run through ``udesmc simulate --design``."""

from __future__ import annotations

import dataclasses
import json
import tomllib

import numpy as np
import pytest

from udesmc.cli import main
from udesmc.config import data_path, load_gains, load_scenario
from udesmc.config.design import (Design, Structure, design_to_toml, designs_from_gains, load_designs,
                                  parse_designs)
from udesmc.config.scenario import scenario_to_toml
from udesmc.errors import ConfigError
from udesmc.sim.design import build_controller, run_designs
from udesmc.sim.engine import paper_controllers, run
from udesmc.studies.defaults import derived_scenario, design_from_proposal

ONE = """name = "mine"
kind = "smc-ude"
[structure]
nominal = "paper"
[gains]
lam = [7.0, 6.5]
eta0 = 0.1
D = 0.005
tf = [0.05, 0.05]
observer_poles = [[-45.0, -90.0], [-15.0, -50.0]]
"""


def load_text(tmp_path, text, n_joints=None, name="design.toml"):
    p = tmp_path / name
    p.write_text(text)
    return load_designs(p, n_joints=n_joints), p


def test_one_design_file_reads_into_a_frozen_design(tmp_path):
    (d,), _ = load_text(tmp_path, ONE)
    assert (d.name, d.kind, d.n_joints, d.lam, d.eta0) == ("mine", "smc-ude", 2, (7.0, 6.5), (0.1, 0.1))
    assert d.structure == Structure() and d.observer_poles == ((-45.0, -90.0), (-15.0, -50.0))
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.lam = (1.0, 1.0)


@pytest.mark.parametrize("old, new, key, reason", [
    ('kind = "smc-ude"', 'kind = "lqr"', "kind", "must be one of"),
    ("lam = [7.0, 6.5]\n", "", "gains.lam", "missing key"),
    ("lam = [7.0, 6.5]", "lam = [7.0, -6.5]", "gains.lam[1]", "must be > 0"),
    ("tf = [0.05, 0.05]", "tf = [0.05, 0.0]", "gains.tf[1]", "must be > 0"),
    ("eta0 = 0.1", "eta0 = nan", "gains.eta0", "must be finite"),
    ("lam = [7.0, 6.5]", "lam = [7.0, 6.5, 6.5]", "gains.lam", "expected 2 numbers, one per joint, got 3"),
    ("[-15.0, -50.0]]", "[-15.0, 60.0]]", "gains.observer_poles[1][1]",
     "pole 60 is not in the open left half-plane"),
    ("[-15.0, -50.0]]", '["-3+4j", "-3+5j"]]', "gains.observer_poles[1]", "conjugate pair"),
    ("[-15.0, -50.0]]", "[-15.0]]", "gains.observer_poles[1]", "expected a pair of poles"),
    ("D = 0.005", "D = 0.005\nkp = 3.0", "gains.kp", "unknown key"),
    ('nominal = "paper"', 'nominal = "guess"', "structure.nominal", "must be one of"),
    ('nominal = "paper"', 'nominal = "paper"\nhold = "cubic"', "structure.hold", "must be one of"),
    ('nominal = "paper"', 'nominal = "paper"\ntorque = "squash"', "structure.torque", "must be one of"),
    ('nominal = "paper"', "b = [1.0, 2.0]\nH0 = [[1.0, 0.0], [0.0, 1.0]]", "structure.H0", "either b or H0"),
    ('nominal = "paper"', 'nominal = "paper"\nb = [1.0, 2.0]', "structure.nominal", "explicit b or H0"),
    ('nominal = "paper"', "H0 = [[1.0, 0.5], [0.4, 1.0]]", "structure.H0[1][0]", "symmetric"),
    ('nominal = "paper"', "H0 = [[1.0, 2.0], [2.0, 1.0]]", "structure.H0", "positive definite"),
    ('nominal = "paper"', "b = [1.0, 0.0]", "structure.b[1]", "must be > 0"),
    ('name = "mine"', 'name = ""', "name", "must not be empty"),
    ('name = "mine"\n', "", "name", "missing key"),
])
def test_design_file_errors_name_file_key_value(tmp_path, old, new, key, reason):
    text = ONE.replace(old, new, 1)
    assert text != ONE
    with pytest.raises(ConfigError) as exc:
        load_text(tmp_path, text)
    msg = str(exc.value)
    assert str(tmp_path / "design.toml") in msg and key in msg and reason in msg, msg


def test_a_short_lam_names_lam_and_its_count_not_the_poles(tmp_path):
    six = [[-45.0, -90.0]] * 6
    text = (ONE.replace("lam = [7.0, 6.5]", "lam = [7.0, 6.5, 6.5, 8.0, 7.0]")
            .replace("[[-45.0, -90.0], [-15.0, -50.0]]", str(six)).replace("tf = [0.05, 0.05]", f"tf = {[0.05] * 6}"))
    with pytest.raises(ConfigError, match=r"gains\.lam = .*expected 6 numbers, one per joint, got 5"):
        load_text(tmp_path, text)
    # with the robot's count given, the first array that differs is named
    with pytest.raises(ConfigError, match=r"designs\.paper-smc\.gains\.lam = .*expected 2 numbers, one per joint, got 6"):
        load_designs(data_path("paper_designs.toml"), n_joints=2)


def test_gains_file_short_lam_names_lam():
    text = data_path("gains.toml").read_text().replace("lam = [7.0, 6.5, 6.5, 8.0, 7.0, 7.0]",
                                                       "lam = [7.0, 6.5, 6.5, 8.0, 7.0]")
    from udesmc.config.gains import parse_gains
    with pytest.raises(ConfigError, match=r"smc_ude\.lam = .*expected 6 numbers, one per joint, got 5"):
        parse_gains(tomllib.loads(text), "g.toml")


def test_several_designs_in_one_file_and_the_paper_designs(tmp_path):
    ds = load_designs()
    assert [d.name for d in ds] == ["paper-smc", "paper-pd-ude", "paper-smc-ude"]
    assert ds == designs_from_gains(load_gains())          # the same as the gains file, Tables 2-4
    with pytest.raises(ConfigError, match="either one design"):
        load_text(tmp_path, ONE + "\n[designs.x]\nkind = \"smc\"\n")
    with pytest.raises(ConfigError, match="needs at least one design"):
        load_text(tmp_path, "[designs]\n")


def _awkward() -> list[Design]:
    st = Structure(nominal="explicit", H0=((2.0 / 3.0, 0.1 + 0.2), (0.1 + 0.2, 1e-3 + 7.0)), hold="foh",
                   estimator_torque="commanded", torque="allocate", anti_windup=True)
    return [Design("a b", "smc-ude", 2, st, lam=(1 / 3, 7.0), eta0=(0.1, 1e-300), D=(0.0, 5e-3), tf=(0.05, 1 / 7),
                   observer_poles=((-3 + 4j, -3 - 4j), (-20.0, -55.0))),
            Design("pd", "pd-ude", 2, Structure(nominal="explicit", b=(0.1 + 0.2, 3.0)), kp=(12.0, 13.5),
                   kd=(15.0, 2 ** 0.5), tf=(0.05, 0.05), observer_gain=((75.0, 1100.0), (1 / 3, 2 / 3))),
            Design("s", "smc", 2, Structure(nominal="coupled"), lam=(25.0, 25.0), eta0=(1.5, 1.5), D=(0.0, 0.0))]


def test_written_designs_load_back_equal(tmp_path):
    ds = _awkward()
    text = design_to_toml(ds, header_comment="two lines\nof comment")
    assert text.startswith("# two lines\n# of comment\n")
    back, _ = load_text(tmp_path, text)
    assert back == ds
    one = design_to_toml(ds[0])
    assert load_text(tmp_path, one, name="one.toml")[0] == [ds[0]]
    assert parse_designs(tomllib.loads(design_to_toml(load_designs())), "x") == load_designs()
    with pytest.raises(ValueError, match="distinct"):
        design_to_toml([ds[0], ds[0]])


@pytest.mark.requires_c_kernel      # bitwise: the compiled loop; the numpy path batches in another summation order
def test_paper_designs_give_exactly_the_paper_controllers_runs(setup):
    a = run(setup, paper_controllers(load_gains(), setup.nominal_input, setup.sample_time), duration=0.3)
    b = run_designs(setup, load_designs(), duration=0.3)
    for n, m in zip(a.names, b.names):
        assert np.array_equal(a[n].x, b[m].x) and np.array_equal(a[n].tau, b[m].tau)
        assert np.array_equal(a[n].d_hat, b[m].d_hat)


def test_builder_takes_structure_from_the_design(setup):
    d = load_designs()[2]
    alloc = dataclasses.replace(d, structure=dataclasses.replace(d.structure, nominal="coupled", torque="allocate",
                                                                 hold="foh"))
    c = build_controller(alloc, setup)
    assert c.name == "paper-smc-ude" and c.hold == "foh" and c.torque_limit == setup.saturation
    assert c.input_matrix is not None and c.input_matrix.shape == (6, 6)
    c0 = build_controller(d, setup)
    assert c0.torque_limit is None and c0.input_matrix is None and np.array_equal(c0.b, setup.b)
    with pytest.raises(ConfigError, match="expected 6 numbers, one per joint of the robot"):
        build_controller(dataclasses.replace(d, n_joints=2), setup)


@pytest.mark.parametrize("nominal", ["diagonal", "coupled"])
def test_a_proposed_design_written_as_a_file_reproduces_its_run(tmp_path, capsys, robots, nominal):
    """The report's way (ProposedDesign.controller on its nominal model) against `udesmc simulate --design`."""
    from udesmc.config.reference import reference
    from udesmc.linear.search import propose_design
    from udesmc.model.nominal import nominal_model
    from udesmc.sim.scenario import prepare, true_plant
    from types import SimpleNamespace

    robot = robots["one_arm_two_links"]
    sc = derived_scenario(robot.params)
    angles = reference(sc.reference, np.linspace(0.0, sc.reference.stop_time, 241))[0]
    grid = {"lam": (20.0,), "eta0": (1.0, 3.0), "slowest_pole": (100.0,), "spacing": (2.5,)}
    if nominal == "diagonal":
        grid["b_scale"] = (0.5,)
    nm = nominal_model(robot, sc.reference, method="coupled") if nominal == "coupled" else None
    prop = propose_design(robot, angles, plants=(true_plant(robot, sc),), sample_time=sc.sample_time, margin=0.5,
                          reference_spec=sc.reference, nominal=nominal, grid=grid, holds=("foh",),
                          nominal_matrix=None if nm is None else nm.matrix)
    setup = prepare(sc, robot)
    if nominal == "coupled":
        designed, limit = dataclasses.replace(setup, nominal=nm), setup.saturation
    else:
        b = np.asarray(prop.b, dtype=float)
        designed, limit = dataclasses.replace(setup, nominal=SimpleNamespace(method="design", b=b, H0=1 / b)), None
    ref = run(designed, [prop.controller(sc.sample_time, limit)], keep_going=True, duration=0.4)["smc-ude"]

    design = design_from_proposal(prop, "sound")
    assert design.structure.torque == ("allocate" if nominal == "coupled" else "clip")
    dfile, sfile = tmp_path / "d.toml", tmp_path / "s.toml"
    dfile.write_text(design_to_toml(design))
    sfile.write_text(scenario_to_toml(sc))
    assert main(["simulate", "--params", str(robot.params.source), "--scenario", str(sfile), "--design", str(dfile),
                 "--duration", "0.4", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    got = doc["controllers"]["sound"]
    assert got["ratio_percent"] == [float(v) for v in ref.metrics.ratio_percent]   # exact, not approximate
    assert got["rms"] == [float(v) for v in ref.metrics.rms]


def test_scenario_with_the_older_controller_table_sets_the_gains_designs_structure(tmp_path):
    from udesmc.studies.defaults import configuration

    text = open(load_scenario().source).read() + '\n[controller]\nnominal_b = "coupled"\nestimator_hold = "foh"\n'
    p = tmp_path / "old.toml"
    p.write_text(text)
    cfg = configuration(scenario=p)
    assert [d.structure.nominal for d in cfg.designs] == ["coupled"] * 3
    assert [d.structure.hold for d in cfg.designs] == ["foh"] * 3 and not cfg.is_paper
    g = configuration(scenario=p, gains=data_path("gains.toml"))
    assert [d.name for d in g.designs] == ["gains-smc", "gains-pd-ude", "gains-smc-ude"]
    assert g.designs[2].structure.nominal == "coupled"
    # a design file's own structure wins over the scenario's table
    d = configuration(scenario=p, designs=[data_path("paper_designs.toml")])
    assert [x.structure.nominal for x in d.designs] == ["paper"] * 3
    with pytest.raises(ConfigError, match="already given"):
        configuration(designs=[data_path("paper_designs.toml")] * 2)
