"""``udesmc bound``: the bracket per window, JSON and text, user errors without a traceback."""

from __future__ import annotations

import json

import pytest

from udesmc.cli import main


def test_bound_json_and_text(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("UDESMC_CACHE_DIR", str(tmp_path))    # an empty cache and no shipped result: no achievable side
    from udesmc.studies import optimal
    monkeypatch.setattr(optimal, "shipped_path", lambda *a, **k: tmp_path / "nowhere.json")
    assert main(["bound", "--window", "start", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    b = doc["brackets"]["start"]
    assert list(doc["brackets"]) == ["start"]
    lo = b["lower"]
    assert lo["window"] == "start" and lo["initial_state"] == "rest" and lo["window_s"] == [0.0, 3.0]
    assert abs(lo["row_percent"] - 6.1715) < 5e-3 and lo["set_time_s"] < 0.2
    assert len(lo["per_joint_percent"]) == 6 and len(lo["per_joint_resolved"]) == 6
    assert b["achievable"] is None and "udesmc bound --solve" in b["missing_reason"]
    assert main(["bound", "--window", "start"]) == 0
    out = capsys.readouterr().out
    assert "no controller below" in out and "6.17" in out and "--solve" in out
    assert "first time the optimum is reached" in out


def test_bound_bad_scenario_is_a_user_error(capsys, tmp_path):
    bad = tmp_path / "s.toml"
    bad.write_text("duration = -1\n")
    assert main(["bound", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "s.toml" in err


def test_bound_rejects_an_unknown_window(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bound", "--window", "middle"])
    assert exc.value.code == 2


def test_bound_reads_the_shipped_result_of_the_default_configuration(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("UDESMC_CACHE_DIR", str(tmp_path))    # an empty cache: the package's shipped result is read
    assert main(["bound", "--window", "start", "--json"]) == 0
    b = json.loads(capsys.readouterr().out)["brackets"]["start"]
    assert b["achievable"] is not None and b["missing_reason"] == ""
    assert b["lower"]["row_percent"] <= b["achievable"]["row_percent"] == pytest.approx(10.008, abs=5e-3)
