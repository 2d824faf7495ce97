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
    f = d["findings"]
    # the short scenario is not the paper's: its Table 5 values are not shown beside this run
    assert f["paper_configuration"] is False and f["paper_table5_percent"] is None
    assert "(paper) |" not in section.markdown and "The paper's rows are not shown" in section.markdown
    sc = load_scenario(d["scenario"])
    study = paper_study(prepare(sc, load()), load_gains())
    for k, v in study.table5().items():   # the gains path and the paper's designs: the same runs, bit for bit
        assert f["outcomes"][f"paper-{k}"]["table5_percent"] == list(v)
        row = f"(this run) | " + " | ".join(f"{x:.2f}" for x in v) + " |"
        assert row in section.markdown, k
    assert "Does SMC + UDE beat the baselines?" in section.markdown
    assert "NOT the paper's gains" in section.markdown
    assert "wall" not in section.markdown and "wall_s" not in str(d)


def test_section_renders_every_figure_it_cites(section):
    files = section.render()
    for key in section.figures:
        assert f"figures/tracking_{key}.png" in files
        assert f"(figures/tracking_{key}.png)" in section.markdown
    json.loads(files["tracking.json"])


def test_linear_comparison_flags_the_unstable_mismatch(section):
    comp = section.data["linear_comparison"]
    # with the paper's b the UDE loops meet r far outside their stable range, the SMC baseline does not
    assert not any(comp["paper-smc-ude"]["inside"]) and all(comp["paper-smc"]["inside"])
    assert min(comp["paper-smc-ude"]["r_max"]) > max(np.asarray(comp["paper-smc-ude"]["stable_r_sampled"])[:, 1])


def test_torque_limit_bound_is_below_every_run(section):
    """The controller-independent bound must not exceed what any simulated controller reached."""
    f = section.findings
    b = f.bound.row_percent
    assert b > 0 and f.bound.initial_state == "rest" and f.bound.window == "whole"
    runs = [o.largest_percent for o in f.outcomes.values()] + [d.run.largest_percent for d in f.designs]
    assert len(f.designs) == 2 and all(r >= b for r in runs), (b, runs)
    assert f"can do better than {b:.2f} %" in section.markdown


def test_tracking_verdicts_on_the_paper_robot(section):
    """The verdict fields on the paper's robot (short scenario): printed gains lose to SMC on every joint."""
    f = section.findings
    assert f.n_joints == 6 and not f.ranking_claim_holds and f.smc_ude_joints_won == 0
    assert f.roles == {"smc": "paper-smc", "pd-ude": "paper-pd-ude", "smc-ude": "paper-smc-ude"}
    assert set(f.winner_per_joint) == {"paper-smc"} and f.ranking[0] == "paper-smc"
    assert set(f.unstable_by_linear) == {"paper-pd-ude", "paper-smc-ude"}
    assert f.peaks.start_peak_percent[3:] == (0.0, 0.0, 0.0) and min(f.peaks.start_peak_percent[:3]) > 10
    assert f.best_design is not None and f.best_design.startswith("coupled H0, lam ")
    names = [d.name for d in f.designs]
    assert len(set(names)) == len(names)
    for o in f.outcomes.values():
        assert o.largest_phase in ("start", "tracking", "stop")
    sat = {v.controller: v for v in f.estimator_variants if v.estimator_torque == "saturated"}
    assert sat["paper-smc-ude"].table5_percent == f.outcomes["paper-smc-ude"].table5_percent
