"""The report's tracking section on a short scenario: numbers from the runs, verdict, figures."""

import json

import numpy as np
import pytest

from udesmc.config import load_scenario


@pytest.fixture(scope="module")
def section(tmp_path_factory):
    import matplotlib
    matplotlib.use("Agg")
    from udesmc.report import ReportContext
    from udesmc.report.tracking import build

    src = open(load_scenario().source, encoding="utf-8").read()
    src = src.replace("duration = 16.0", "duration = 1.5").replace("stop_time = 12.0", "stop_time = 0.5")
    path = tmp_path_factory.mktemp("sc") / "short.toml"
    path.write_text(src, encoding="utf-8")
    return build(ReportContext(scenario_path=str(path)))


def test_table5_in_markdown_and_data_come_from_the_runs(section):
    from udesmc.sim import prepare
    from udesmc.studies.paper import PAPER_TABLE5, paper_study
    from udesmc.config import load_gains
    from udesmc.model import load

    d = section.data
    assert d["paper_table5"] == PAPER_TABLE5
    sc = load_scenario(d["scenario"])
    study = paper_study(prepare(sc, load()), load_gains())
    for k, v in study.table5().items():
        np.testing.assert_allclose(d["table5"][k], v, rtol=1e-12)
        row = f"(this run) | " + " | ".join(f"{x:.2f}" for x in v) + " |"
        assert row in section.markdown, k
    assert "honest verdict" in section.markdown
    assert "NOT the paper's gains" in section.markdown


def test_section_renders_every_figure_it_cites(section):
    files = section.render()
    for key in section.figures:
        assert f"figures/tracking_{key}.png" in files
        assert f"(figures/tracking_{key}.png)" in section.markdown
    json.loads(files["tracking.json"])


def test_linear_comparison_flags_the_unstable_mismatch(section):
    comp = section.data["linear_comparison"]
    # with the paper's b the UDE loops meet r far outside their stable range, the SMC baseline does not
    assert not any(comp["smc-ude"]["inside"]) and all(comp["smc"]["inside"])
    assert min(comp["smc-ude"]["r_max"]) > max(np.asarray(comp["smc-ude"]["stable_r_sampled"])[:, 1])


def test_torque_limit_bound_is_below_every_run(section):
    """The controller-independent bound must not exceed what any simulated controller reached."""
    b = section.data["torque_limit_bound"]["bound_percent"]
    assert b > 0
    runs = [max(v) for v in section.data["table5"].values()]
    runs += [max(section.data["sound_design"][k]["table5"]) for k in ("coupled", "diagonal")]
    assert all(r >= b for r in runs), (b, runs)
