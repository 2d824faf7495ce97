"""``udesmc simulate``: JSON keys, figures, exit codes for bad files and diverged runs."""

import json

import pytest

from udesmc.cli import main
from udesmc.config import load_scenario


def scenario_file(tmp_path, duration=0.3, extra=""):
    src = open(load_scenario().source, encoding="utf-8").read()
    src = src.replace("duration = 16.0", f"duration = {duration}")
    src = src.replace("stop_time = 12.0", f"stop_time = {duration / 2}")
    path = tmp_path / "short.toml"
    path.write_text(src + extra, encoding="utf-8")
    return str(path)


def test_json_document_has_the_contract_keys(tmp_path, capsys):
    path = scenario_file(tmp_path)
    figs = tmp_path / "figs"
    assert main(["simulate", "--scenario", path, "--json", "--plot", str(figs)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["controllers"]) == {"paper-smc", "paper-pd-ude", "paper-smc-ude"}
    for c in doc["controllers"].values():
        assert len(c["ratio_percent"]) == 6 and len(c["rms"]) == 6 and len(c["saturation_fraction"]) == 6
        assert c["wall_s"] > 0
    # a shortened scenario is not the paper's: its Table 5 values are not shown
    assert doc["paper_table5"] is None and "not the paper's" in doc["paper_table5_not_shown"]
    assert set(doc["verdicts"]) == set(doc["controllers"])
    assert sorted(p.name for p in figs.iterdir()) == ["fig4_references.png", "fig5_errors.png",
                                                      "fig6_estimate.png", "fig7_rates.png"]


def test_single_controller_text_output(tmp_path, capsys):
    assert main(["simulate", "--scenario", scenario_file(tmp_path), "--controller", "smc"]) == 0
    out = capsys.readouterr().out
    assert "Table 5" in out and "paper-smc" in out and "pd-ude" not in out and "(paper)" not in out
    assert out.rstrip().splitlines()[-1].startswith("paper-smc: ")


def test_bad_scenario_file_exits_2_naming_the_key(tmp_path, capsys):
    path = scenario_file(tmp_path).replace("short", "short")
    text = open(path, encoding="utf-8").read().replace("saturation = 10.0", "saturation = -10.0")
    bad = tmp_path / "bad.toml"
    bad.write_text(text, encoding="utf-8")
    assert main(["simulate", "--scenario", str(bad), "--json"]) == 2
    err = capsys.readouterr()
    assert err.out == "" and "actuator.saturation" in err.err and "bad.toml" in err.err


def test_diverged_run_exits_4(tmp_path, capsys):
    src = open(scenario_file(tmp_path), encoding="utf-8").read()
    src = src.replace("joint_angle = 6.283185307179586", "joint_angle = 0.001")   # tight bounds: leaves them
    path = tmp_path / "tight.toml"
    path.write_text(src, encoding="utf-8")
    assert main(["simulate", "--scenario", str(path), "--controller", "smc", "--json"]) == 4
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert doc["controllers"]["paper-smc"]["diverged"]
    assert doc["verdicts"]["paper-smc"]["status"] == "diverged"
    assert "udesmc: error: controller 'paper-smc'" in cap.err and "beyond the bound 0.001" in cap.err
