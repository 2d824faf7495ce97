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


def test_figures_rendered_on_two_processes_are_the_bytes_of_rendering_them_here(monkeypatch):
    """render_figures splits the figures with a forked child; each PNG equals figure_png_bytes of the same
    figure in this process, in order; without fork everything renders here, with the same bytes."""
    import os

    from matplotlib.figure import Figure

    from udesmc.report.writer import figure_png_bytes, render_figures

    figs = []
    for n in range(5):
        f = Figure(figsize=(3, 2))
        axes = f.subplots(1, 1 + n % 3, squeeze=False)[0]
        for i, ax in enumerate(axes):
            ax.plot([0, 1, 2], [n, i, n * i])
            ax.set_title(f"figure {n}, panel {i}")
        figs.append(f)
    want = [figure_png_bytes(f) for f in figs]
    assert len(set(want)) == len(want)                     # five different pictures
    assert render_figures(figs) == want
    monkeypatch.delattr(os, "fork")
    assert render_figures(figs) == want


def test_forked_call_returns_the_value_or_says_it_failed():
    import os

    import pytest

    from udesmc.report.writer import ChildFailed, ForkedCall

    parent = os.getpid()
    assert ForkedCall(lambda: (os.getpid() != parent, [1.5] * 3)).result() == (True, [1.5] * 3)
    with pytest.raises(ChildFailed):
        ForkedCall(lambda: 1 / 0).result()
    with pytest.raises(ChildFailed):
        ForkedCall(lambda: (lambda: None)).result()          # a value that does not pickle


def test_a_section_built_beside_the_others_is_the_same_section():
    """build_report with the stability section in a forked child gives the same sections as one process:
    text, data, findings and the figures' PNG bytes."""
    from udesmc.report import ReportContext, build_report

    one = build_report(ReportContext(sections=("model", "stability")), parallel=False)
    two = build_report(ReportContext(sections=("model", "stability")), parallel=True)
    assert [s.name for s in one] == [s.name for s in two] == ["model", "stability"]
    for a, b in zip(one, two):
        assert a.render() == b.render()
        assert a.findings == b.findings
    assert two[1].rendered and not two[1].figures                 # it came from the child


def test_the_decoupled_study_is_kept_in_the_cache_keyed_by_its_inputs(tmp_path, monkeypatch):
    """The tracking section's decoupled-model runs (seconds in the Python backend): computed once, read back equal,
    computed again for other designs."""
    import dataclasses

    import numpy as np

    from udesmc.config import load_scenario
    from udesmc.config.design import load_designs
    from udesmc.model import load
    from udesmc.report.tracking import _decoupled_study
    from udesmc.sim.decoupled import decoupled_setup
    from udesmc.sim.scenario import prepare
    from udesmc.studies.report_data import run_report_designs

    monkeypatch.setenv("UDESMC_CACHE_DIR", str(tmp_path))
    sc = dataclasses.replace(load_scenario(), duration=0.2)
    setup = prepare(sc, load())
    designs = load_designs(None, 6)[1:]
    first = _decoupled_study(setup, designs)
    assert len(list((tmp_path / "decoupled_study").glob("*.npz"))) == 1
    again = _decoupled_study(setup, designs)
    direct = run_report_designs(decoupled_setup(setup), designs)
    for name in first.results:
        np.testing.assert_array_equal(again[name].x, first[name].x)
        np.testing.assert_array_equal(direct[name].x, first[name].x)
    _decoupled_study(setup, designs[:1])
    assert len(list((tmp_path / "decoupled_study").glob("*.npz"))) == 2
