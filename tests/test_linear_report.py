"""The report's stability section: built from the library, figures labelled, data serialisable."""

import json

import numpy as np
import pytest


@pytest.fixture(scope="module")
def section():
    from udesmc.report import ReportContext
    from udesmc.report.stability import build

    return build(ReportContext())


def test_stability_section_content(section):
    assert section.name == "stability"
    assert set(section.figures) == {"pole_maps", "bode", "mismatch", "coupled"}
    md = section.markdown
    assert "Eq. (39) is **confirmed** for every joint's printed matrix" in md
    assert "Joints 3, 5, 6 have a defective double eigenvalue" in md
    assert "marginal, not asymptotic" in md and "s^3 + beta1 s^2 + beta2 s + beta2/t_f" in md
    assert "**The design `paper-smc-ude` with its b gives an unstable coupled loop**" in md
    d = section.data["study"]
    ts = np.asarray(d["max_sample_time_s"])
    assert f"{ts.min() * 1e3:.3g} ms" in md
    assert d["proposed"] is not None and d["proposed"]["margin"] >= 0.5
    assert max(d["proposed"]["predicted_percent"]) > 0.1    # percent, not a fraction
    for fig in section.figures.values():
        axes = [ax for ax in fig.axes if ax.get_visible()]
        assert all(ax.get_ylabel() for ax in axes) and any(ax.get_xlabel() for ax in axes)


def test_stability_verdicts_on_the_paper_robot(section):
    f = section.findings
    assert f.eq39_confirmed and not f.asymptotic and f.eq39_rightmost_real_1_s == 0.0
    assert f.defective_joints == (3, 5, 6) and f.filter_joint == 3
    assert "defective double eigenvalue" in f.filter_joint_rule
    assert not f.paper_loop_robust and f.paper_loop_deciding_real_1_s > 0
    assert "Shown for joint 3 (the first joint with a defective double eigenvalue" in section.markdown
    assert section.data["findings"]["paper_loop_robust"] is False


def test_stability_section_renders(section):
    files = section.render()
    assert {"stability.md", "stability.json", "figures/stability_pole_maps.png"} <= set(files)
    doc = json.loads(files["stability.json"])
    assert doc["study"]["eq39"]["ok"] is True and len(doc["study"]["eq39"]["joints"]) == 6
    assert doc["findings"]["eq39_confirmed"] is True
    assert files["figures/stability_bode.png"][:8] == b"\x89PNG\r\n\x1a\n"
