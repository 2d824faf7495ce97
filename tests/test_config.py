"""Validation of the TOML configuration files: every error names the file, the key and the value."""

from __future__ import annotations

from pathlib import Path

import re

import pytest

from udesmc.config import load_gains, load_robot, load_scenario
from udesmc.config._reader import data_path
from udesmc.errors import ConfigError

from conftest import robot_toml

GOOD = robot_toml((2,))


def write(tmp_path, text, name="robot.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("old, new, key, reason", [
    ("mass = 40.0", "", "base.mass", "missing key"),
    ("mass = 40.0", "mass = 40.0\ncolour = 1", "base.colour", "unknown key"),
    ("mass = 40.0", 'mass = "heavy"', "base.mass", "expected a number"),
    ("mass = 40.0", "mass = -40.0", "base.mass", "must be > 0"),
    ("mass = 40.0", "mass = 0.0", "base.mass", "must be > 0"),
    ("mass = 40.0", "mass = nan", "base.mass", "must be finite"),
    ("mass = 40.0", "mass = inf", "base.mass", "must be finite"),
    ("mass = 2.0\nlength = 1.0", "mass = -2.0\nlength = 1.0", "arms[0].links[0].mass", "must be > 0"),
    ("length = 1.0", "length = 0.0", "arms[0].links[0].length", "must be > 0"),
    ("com = 0.5", "com = 1.5", "arms[0].links[0].com", "must lie in [0, length]"),
    ("com = 0.5", "com = -0.1", "arms[0].links[0].com", "must be >= 0"),
    ("inertia = 0.1667", "inertia = -0.1", "arms[0].links[0].inertia", "must be > 0"),
    ("mount = [0.5, 0.0]", "mount = [0.5]", "arms[0].mount", "expected 2 numbers"),
    ("mount = [0.5, 0.0]", "mount = 0.5", "arms[0].mount", "expected an array"),
    ("mount_angle = 0.0", "mount_angle = true", "arms[0].mount_angle", "expected a number"),
])
def test_robot_file_errors_name_file_key_value(tmp_path, old, new, key, reason):
    text = GOOD.replace(old, new, 1)
    assert text != GOOD
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_robot(p)
    msg = str(exc.value)
    assert str(p) in msg and key in msg and reason in msg, msg
    assert exc.value.key == key


def test_robot_without_arms(tmp_path):
    text = "arms = []\n" + GOOD[:GOOD.index("[[arms]]")]
    with pytest.raises(ConfigError, match=r"arms = \[\]: needs at least 1 entry"):
        load_robot(write(tmp_path, text))
    with pytest.raises(ConfigError, match="arms: missing key"):
        load_robot(write(tmp_path, GOOD[:GOOD.index("[[arms]]")]))


def test_arm_without_links(tmp_path):
    text = GOOD[:GOOD.index("[[arms.links]]")]
    with pytest.raises(ConfigError, match=re.escape("arms[0].links: missing key")):
        load_robot(write(tmp_path, text))


def test_malformed_toml_and_missing_file(tmp_path):
    p = write(tmp_path, "[base\nmass = 1")
    with pytest.raises(ConfigError, match="not valid TOML") as exc:
        load_robot(p)
    assert str(p) in str(exc.value)
    with pytest.raises(ConfigError, match="file not found"):
        load_robot(tmp_path / "nope.toml")


def test_default_files_load():
    r = load_robot()
    assert r.structure == (3, 3) and r.total_mass == pytest.approx(52.0)
    g = load_gains()
    assert g.n_joints == 6 and g.smc.lam[2] == 30.0 and g.pd_ude.kp[0] == 12.0
    assert g.smc_ude.observer_poles[2] == (-20.0, -55.0)
    s = load_scenario()
    assert s.n_joints == 6 and s.reference.stop_time == 12.0 and s.perturbation.amplitude[3] == pytest.approx(0.03)


@pytest.mark.parametrize("old, new, key, reason", [
    ("lam = [7.0, 6.5,", "lam = [-7.0, 6.5,", "smc_ude.lam[0]", "must be > 0"),
    ("tf = 0.05                                   # UDE", "tf = 0.0  # UDE", "smc_ude.tf", "must be > 0"),
    ("eta0 = 0.1 ", "eta0 = -0.1 ", "smc_ude.eta0", "must be >= 0"),
    ("[[-45.0, -90.0], [-15.0, -50.0], [-20.0, -55.0],\n                  [-30.0, -70.0], [-20.0, -65.0], [-20.0, -65.0]]   # 1/s",
     "[[45.0, -90.0], [-15.0, -50.0], [-20.0, -55.0],\n                  [-30.0, -70.0], [-20.0, -65.0], [-20.0, -65.0]]",
     "smc_ude.observer_poles[0].pair[0]", "must be < 0"),
    ("kd = 15.0", "kd = inf", "pd_ude.kd", "must be finite"),
    ("kp = [12.0, 13.0, 13.0, 13.0, 12.0, 13.0]", "kp = [12.0, 13.0]", "pd_ude.kp", "expected 6 numbers"),
    ("D = 0.0 ", "Dee = 0.0 ", "smc.Dee", "unknown key"),
])
def test_gains_file_errors(tmp_path, old, new, key, reason):
    check_edit_refused(tmp_path, "gains.toml", load_gains, old, new, key, reason)


def check_edit_refused(tmp_path, name, loader, old, new, key, reason):
    """Edit the embedded file `name` (old -> new): the loader must name the file, the key and the reason."""
    text = data_path(name).read_text()
    assert old in text, old
    p = write(tmp_path, text.replace(old, new, 1), name)
    with pytest.raises(ConfigError) as exc:
        loader(p)
    msg = str(exc.value)
    assert key in msg and reason in msg and str(p) in msg, msg


@pytest.mark.parametrize("old, new, key, reason", [
    ("duration = 16.0", "duration = -1.0", "duration", "must be > 0"),
    ("sample_time = 0.001", "sample_time = 0.0007", "sample_time", "whole number of sample periods"),
    ("saturation = 10.0", "saturation = 0.3", "actuator.load_torque", "below the saturation"),
    ('shape = ["sin", "sin", "sin", "one_minus_cos", "one_minus_cos", "one_minus_cos"]',
     'shape = ["sin", "sin", "sin", "one_minus_cos", "one_minus_cos", "square"]', "reference.shape[5]", "must be one of"),
    ("link_mass_scale = 1.2", "link_mass_scale = -1.2", "plant.link_mass_scale", "must be > 0"),
    ("substeps = 1 ", "substeps = 0 ", "substeps", "must be >= 1"),
])
def test_scenario_file_errors(tmp_path, old, new, key, reason):
    check_edit_refused(tmp_path, "paper_scenario.toml", load_scenario, old, new, key, reason)


def test_scaled_params_and_bad_factor():
    r = load_robot()
    s = r.scaled(link_mass=1.2, link_inertia=1.2)
    assert s.arms[1].links[2].mass == pytest.approx(2.4) and s.base.mass == r.base.mass
    with pytest.raises(ConfigError, match="link_mass"):
        r.scaled(link_mass=-1.0)


@pytest.mark.parametrize("table, key", [
    ('nominal_b = "guess"', "controller.nominal_b"),
    ('estimator_hold = "cubic"', "controller.estimator_hold"),
    ("anti_windup = 1", "controller.anti_windup"),
    ("colour = 1", "controller.colour"),
])
def test_older_controller_table_is_still_validated(tmp_path, table, key):
    text = data_path("paper_scenario.toml").read_text() + f"\n[controller]\n{table}\n"
    p = write(tmp_path, text, "old.toml")
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert exc.value.key == key and str(p) in str(exc.value)


def test_older_controller_table_is_read_as_the_default_structure(tmp_path):
    text = data_path("paper_scenario.toml").read_text() + '\n[controller]\nnominal_b = "coupled"\nanti_windup = true\n'
    s = load_scenario(write(tmp_path, text, "old.toml"))
    assert s.has_controller_table and not load_scenario().has_controller_table
    st = s.controller.structure()
    assert (st.nominal, st.anti_windup, st.hold, st.estimator_torque) == ("coupled", True, "zoh", "saturated")


def test_a_typo_names_the_key_it_meant(tmp_path):
    from udesmc.config import load_gains
    from udesmc.errors import ConfigError
    src = Path(__file__).resolve().parents[1] / "udesmc" / "data" / "gains.toml"
    p = tmp_path / "gains.toml"
    p.write_text(src.read_text().replace("\nlam = ", "\nlamda = ", 1))
    with pytest.raises(ConfigError) as exc:
        load_gains(p)
    msg = str(exc.value)
    assert "smc_ude.lam" in msg and "'lamda'" in msg, msg
    # an unknown key beside the right one: named, with the nearest valid key
    q = tmp_path / "gains2.toml"
    q.write_text(src.read_text().replace("\neta0 = ", "\neta_0 = 1.0\neta0 = ", 1))
    with pytest.raises(ConfigError) as exc:
        load_gains(q)
    assert "smc_ude.eta_0" in str(exc.value) and "unknown key" in str(exc.value) and "'eta0'" in str(exc.value)
