"""The report writer: nothing is written when a section fails, files are complete, the index lists every section."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from udesmc.report import ReportContext, write_report
from udesmc.report.writer import Section, atomic_write_text


def test_failed_section_writes_nothing(tmp_path, monkeypatch):
    import udesmc.report.model as model_section

    def broken(ctx, progress=None):
        raise RuntimeError("section failed")

    monkeypatch.setattr(model_section, "build", broken)
    out = tmp_path / "reports"
    with pytest.raises(RuntimeError, match="section failed"):
        write_report(ReportContext(sections=("model",)), out)
    assert not out.exists() or not any(out.rglob("*"))


def test_model_section_and_index(tmp_path):
    out = tmp_path / "reports"
    (out).mkdir()
    (out / "tracking.md").write_text("# Tracking written earlier\n\nbody\n")
    written = write_report(ReportContext(sections=("model",)), out)
    assert set(written["model"]) == {"model.md", "model.json", "figures/model_diagonals.png"}
    index = (out / "index.md").read_text()
    assert "(model.md)" in index and "[Tracking written earlier](tracking.md)" in index
    assert (out / "figures" / "model_diagonals.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.rglob("*.tmp"))


def test_atomic_write_leaves_no_temporary_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "a.md"
    atomic_write_text(target, "old")

    def fail(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_text(target, "new")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.md"]


def test_report_cli_bad_section_and_bad_file(tmp_path):
    r = subprocess.run([sys.executable, "-m", "udesmc", "report", "--section", "nope", "--out", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--section" in r.stderr and "Traceback" not in r.stderr
    bad = tmp_path / "g.toml"
    bad.write_text("[smc_ude\n")
    r = subprocess.run([sys.executable, "-m", "udesmc", "report", "--gains", str(bad), "--out", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and str(bad) in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "r").exists()


def test_section_render_contains_title_and_data():
    files = Section(name="x", title="T", markdown="body", data={"a": 1.5}).render()
    assert files["x.md"].decode().startswith("# T\n\nbody")
    assert b'"a": 1.5' in files["x.json"]


def test_report_refuses_a_scenario_whose_joint_count_differs(robot_files, tmp_path):
    from udesmc.config import load_scenario

    r = subprocess.run([sys.executable, "-m", "udesmc", "report", "--params", str(robot_files["one_arm_two_links"]),
                        "--scenario", load_scenario().source, "--out", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "n_joints = 6" in r.stderr and "has 2 joints" in r.stderr
    assert not (tmp_path / "r").exists()
