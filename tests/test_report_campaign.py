"""The campaign section: a store summarised, verdicts first, then rendered; without a store, how to make one."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

pytest.importorskip("pyarrow")

from udesmc.report import ReportContext  # noqa: E402
from udesmc.report.campaign import compute, render  # noqa: E402


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    from udesmc.studies.campaign import CampaignSpec, run_campaign

    d = tmp_path_factory.mktemp("camp")
    disp = d / "d.toml"
    disp.write_text('duration = 0.3\n[load_torque]\ndistribution = "uniform"\nlow = 0.5\nhigh = 1.5\n',
                    encoding="utf-8")
    run_campaign(CampaignSpec.create(disp, ("smc", "smc-ude"), seed=4, runs=5), d / "store", in_process=True)
    return d / "store"


def test_section_states_the_summary_it_computed(store):
    from udesmc.studies.campaign import summary

    from conftest import assert_plain_json

    ctx = ReportContext(sections=("campaign",), campaign_store=str(store))
    res = compute(ctx)
    ref = summary(store)
    assert assert_plain_json(res.to_dict())["summary"] == ref.to_dict()      # the result's JSON as the store's
    f = res.findings
    for name, d in ref.designs.items():
        assert f.success[name] == d.success
    sec = render(ctx, res)
    for name, d in ref.designs.items():
        assert f"| `{name}` | {d.runs} | {100 * d.stable:.1f} % |" in sec.markdown
    assert set(sec.figures) == {"cdf"} and sec.data["summary"]["runs_present"] == 5
    # the text follows the findings, not the default outcome
    flipped = dataclasses.replace(f, best_design="smc", success={**f.success, "smc": 0.25})
    assert "Best success rate: `smc` (25.0 %)." in render(ctx, dataclasses.replace(res, findings=flipped)).markdown
    none = dataclasses.replace(f, best_design=None)
    assert "No design succeeds on any run" in render(ctx, dataclasses.replace(res, findings=none)).markdown
    import matplotlib.pyplot as plt
    plt.close("all")


def test_without_a_campaign_for_the_robot_the_section_says_how_to_make_one_and_a_bad_store_is_refused(
        robot_files, tmp_path):
    ctx = ReportContext(params_path=str(robot_files["three_arms_two_links"]), sections=("campaign",))
    res = compute(ctx)
    assert res.summary is None and res.origin == ""           # the package's pack is the paper robot's
    sec = render(ctx, res)
    assert "udesmc campaign run" in sec.markdown and "--campaign" in sec.markdown and not sec.figures
    # the commands are this robot's: init writes its designs and a dispersion file around its scenario
    assert f"udesmc init --params {robot_files['three_arms_two_links']} campaign-config" in sec.markdown
    assert "--dispersions campaign-config/dispersions.toml --design campaign-config/design.toml" in sec.markdown
    r = subprocess.run([sys.executable, "-m", "udesmc", "report", "--section", "campaign", "--campaign",
                        str(tmp_path), "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "--campaign" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_the_default_report_shows_the_package_pack_and_checks_it_against_this_code():
    """The embedded configuration gets the package's pack; its designs' worst runs are computed again and must
    reproduce the packed rows (1e-6 relative)."""
    from udesmc.report.campaign import SHIPPED
    from udesmc.studies.campaign import summary

    ctx = ReportContext(sections=("campaign",))
    res = compute(ctx)
    assert res.origin == "shipped" and res.spec.runs == res.summary.runs_present
    c = res.check
    assert c is not None and 1 <= len(c.runs) <= 3
    assert c.agrees, c
    sec = render(ctx, res)
    assert f"udesmc/data/{SHIPPED}" in sec.markdown and "reproduce them" in sec.markdown
    from udesmc.config import data_path
    ref = summary(data_path(SHIPPED))
    for name, d in ref.designs.items():
        assert f"| `{name}` | {d.runs} | {100 * d.stable:.1f} % |" in sec.markdown
    # a check that fails is said, not hidden
    bad = dataclasses.replace(res, check=dataclasses.replace(c, agrees=False, max_relative_difference=0.5,
                                                             worst={"run": 1, "design": "smc", "column": "rms_1"}))
    assert "do not reproduce them" in render(ctx, bad).markdown
    import matplotlib.pyplot as plt
    plt.close("all")


def test_the_accuracy_threshold_is_an_option_and_a_bad_one_is_refused(tmp_path):
    """--campaign-accuracy sets the success threshold the section states and counts by; a bad value exits 2 first."""
    from udesmc.config import data_path
    from udesmc.report.campaign import SHIPPED
    from udesmc.studies.campaign import summary

    ctx = ReportContext(sections=("campaign",), campaign_accuracy=15.0)
    sec = render(ctx, compute(ctx))
    ref = summary(data_path(SHIPPED), accuracy_percent=15.0)
    assert "is at most 15 %." in sec.markdown
    for name, d in ref.designs.items():
        assert f"| `{name}` | {d.runs} | {100 * d.stable:.1f} % | {100 * d.within_bounds:.1f} % | " \
               f"{100 * d.success:.1f} % |" in sec.markdown
    assert sec.data["summary"]["thresholds"]["accuracy_percent"] == 15.0
    for bad in ("0", "-3", "nan"):
        r = subprocess.run([sys.executable, "-m", "udesmc", "report", "--campaign-accuracy", bad, "--out",
                            str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
        assert r.returncode == 2 and "--campaign-accuracy" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()
    import matplotlib.pyplot as plt
    plt.close("all")


def test_a_campaign_of_another_robot_or_scenario_is_refused_naming_the_mismatch(store, robot_files, tmp_path):
    from udesmc.errors import ConfigError
    from udesmc.studies.defaults import derived_scenario
    from udesmc.config import load_robot
    from udesmc.config.scenario import scenario_to_toml

    # the store is the paper robot's: a report on a three-arm robot must not show it
    ctx = ReportContext(params_path=str(robot_files["three_arms_two_links"]), sections=("campaign",),
                        campaign_store=str(store))
    with pytest.raises(ConfigError, match=r"--campaign.*its robot .*6 joints.* is not the report's robot .*6 joints|"
                                          r"--campaign.*its robot"):
        compute(ctx)
    # the paper's robot with another scenario (a shorter one): refused naming the scenario
    sc = dataclasses.replace(derived_scenario(load_robot()), name="shorter", duration=8.0)
    p = tmp_path / "scenario.toml"
    p.write_text(scenario_to_toml(sc))
    ctx = ReportContext(scenario_path=str(p), sections=("campaign",), campaign_store=str(store))
    with pytest.raises(ConfigError, match="its scenario .* is not the report's scenario 'shorter'"):
        compute(ctx)
    # and from the command line: one line, exit 2, nothing written
    r = subprocess.run([sys.executable, "-m", "udesmc", "report", "--params", str(robot_files["one_arm_two_links"]),
                        "--section", "campaign", "--campaign", str(store), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "its robot" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert [line for line in r.stderr.splitlines() if "error" in line] == [r.stderr.splitlines()[-1]], r.stderr
    assert not (tmp_path / "out").exists()


def test_one_draw_is_one_driver_and_a_tie_is_said_as_a_tie(store, tmp_path):
    import numpy as np
    from scipy.stats import rankdata

    from udesmc.studies.campaign import CampaignSpec, open_campaign, run_campaign, summary
    from udesmc.studies.report_data import campaign_findings

    disp = tmp_path / "d.toml"                 # one Eq. (40) factor per arm: three columns, one draw, per arm
    disp.write_text('duration = 0.3\n[perturbation_amplitude]\ndistribution = "log_uniform"\nlow = 0.5\n'
                    'high = 2.0\nper = "arm"\n[load_torque]\ndistribution = "uniform"\nlow = 0.5\nhigh = 1.5\n',
                    encoding="utf-8")
    per_arm = tmp_path / "store"
    run_campaign(CampaignSpec.create(disp, ("smc",), seed=2, runs=6), per_arm, in_process=True)
    for st in (store, per_arm):
        s = summary(st)
        cols = open_campaign(st).columns()
        for d in s.designs.values():
            sel = np.asarray(cols["design"]) == d.design
            seen = [c for drv in d.drivers for c in drv["columns"]]
            assert len(seen) == len(set(seen))                  # every input column in one driver only
            ranks = [rankdata(np.asarray(cols[drv["columns"][0]])[sel]) for drv in d.drivers]
            for drv, r in zip(d.drivers, ranks):                # the columns a driver groups are one draw
                assert all(np.array_equal(rankdata(np.asarray(cols[c])[sel]), r) for c in drv["columns"])
                assert (len(drv["columns"]) > 1) == ("(one draw)" in drv["input"])
    pert = [drv for drv in s.designs["smc"].drivers if drv["columns"][0].startswith("perturbation_amplitude")]
    assert sorted(len(drv["columns"]) for drv in pert) == [3, 3], pert     # one per arm, not one per joint
    s = summary(store)

    f = campaign_findings(s)
    ctx = ReportContext(sections=("campaign",), campaign_store=str(store))
    res = compute(ctx)
    tie = dataclasses.replace(f, success={n: 0.4 for n in f.success}, best_design=next(iter(f.success)),
                              best_tied=tuple(f.success))
    md = render(ctx, dataclasses.replace(res, findings=tie)).markdown
    assert "Best success rate: a tie of `smc` and `smc-ude` (40.0 % each)." in md, md
    one = dataclasses.replace(tie, success={"smc": 0.4, "smc-ude": 0.2}, best_design="smc", best_tied=("smc",))
    assert "Best success rate: `smc` (40.0 %)." in render(ctx, dataclasses.replace(res, findings=one)).markdown
    import matplotlib.pyplot as plt
    plt.close("all")
