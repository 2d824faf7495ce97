"""Sensor profiles (udesmc.config.sensors): the packaged ones, a user's file, and bad input in one line."""

import math

import pytest

from udesmc.config import load_scenario
from udesmc.config.sensors import HARDWARE_PROFILE, load_sensor_profile, profile_names
from udesmc.errors import ConfigError


def test_packaged_profiles_and_the_hardware_default():
    assert {"exact", "encoder-17bit", "encoder-14bit"} <= set(profile_names())
    hw = load_sensor_profile(None)
    assert hw.name == HARDWARE_PROFILE == "encoder-17bit" and hw.counts_per_rev == 2 ** 17
    assert load_sensor_profile("encoder-14bit").quantum == pytest.approx(2 * math.pi / 2 ** 14, rel=1e-15)
    sc = load_scenario()
    assert load_sensor_profile("exact").apply(sc).sensors is None
    m = hw.apply(sc).sensors
    assert m.counts_per_rev == 131072 and m.noise == (0.0,) * sc.n_joints and m.delay == 0
    assert m.quantum == pytest.approx(4.79e-5, rel=1e-3)


def test_a_users_profile_file(tmp_path):
    p = tmp_path / "my-encoder.toml"
    p.write_text('description = "20-bit with noise"\ncounts_per_rev = 1048576\nnoise = 1e-6\ndelay = 1\nseed = 4\n')
    prof = load_sensor_profile(str(p))
    assert prof.name == "my-encoder" and prof.counts_per_rev == 2 ** 20 and prof.delay == 1
    m = prof.apply(load_scenario()).sensors
    assert m.noise == (1e-6,) * 6 and m.seed == 4 and m.delay == 1
    per = tmp_path / "per.toml"
    per.write_text("noise = [1e-6, 2e-6]\n")
    with pytest.raises(ConfigError, match="2 values, but the robot has 6 joints"):
        load_sensor_profile(str(per)).apply(load_scenario())


@pytest.mark.parametrize("text, match", [
    ("counts_per_rev = -1\n", "counts_per_rev"),
    ("count_per_rev = 4096\n", "count_per_rev"),
    ("[a]\ncounts_per_rev = 4096\n", "one profile"),
    ("noise = 'x'\n", "noise"),
])
def test_bad_profile_files_are_refused_in_one_line(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match) as exc:
        load_sensor_profile(str(p))
    assert "\n" not in str(exc.value) and "bad.toml" in str(exc.value)


def test_unknown_profile_name_names_the_profiles():
    with pytest.raises(ConfigError, match="encoder-17bit") as exc:
        load_sensor_profile("encoder-99bit")
    assert "--sensors" in str(exc.value)


def test_cli_refuses_an_unknown_profile(capsys):
    from udesmc.cli import main

    assert main(["simulate", "--sensors", "nope", "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "nope" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_simulate_under_several_profiles_json(capsys):
    import json

    from udesmc.cli import main

    assert main(["simulate", "--controller", "smc", "--duration", "0.5", "--sensors", "exact",
                 "--sensors", "encoder-14bit", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [b["sensors"]["label"].split(" ")[0] for b in doc["by_sensors"]] == ["exact", "encoder-14bit"]
    assert doc["by_sensors"][1]["sensors"]["counts_per_rev"] == 16384 and doc["sensors"]["exact"] is True
    v = doc["by_sensors"][1]["verdicts"]["paper-smc"]
    assert set(v) >= {"stable", "smooth", "inside_bounds", "passes", "reasons", "thresholds", "measures"}
    assert doc["verdict_rule"]["thresholds"]["tv_ratio"] == 20.0
    # the paper's Table 5 is not set beside a run whose angles are not exact
    assert main(["simulate", "--controller", "smc", "--duration", "0.5", "--sensors", "encoder-17bit"]) == 0
    out = capsys.readouterr().out
    assert "joint angles measured by encoder-17bit (131072 counts/rev)" in out
    assert "not measured exactly" in out


def test_report_and_campaign_refuse_a_bad_profile_before_computing(tmp_path, capsys):
    from udesmc.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("counts_per_rev = -3\n")
    assert main(["report", "--sensors", str(bad), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "counts_per_rev" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()
    assert main(["campaign", "run", "--design", "smc", "--runs", "1", "--seed", "0", "--store",
                 str(tmp_path / "s"), "--sensors", "nope"]) == 2
    assert "nope" in capsys.readouterr().err and not (tmp_path / "s").exists()
