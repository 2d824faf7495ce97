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

    ctx = ReportContext(sections=("campaign",), campaign_store=str(store))
    res = compute(ctx)
    ref = summary(store)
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


def test_without_a_store_the_section_says_how_to_make_one_and_a_bad_store_is_refused(tmp_path):
    sec = render(ReportContext(sections=("campaign",)), compute(ReportContext(sections=("campaign",))))
    assert "udesmc campaign run" in sec.markdown and "--campaign" in sec.markdown and not sec.figures
    r = subprocess.run([sys.executable, "-m", "udesmc", "report", "--section", "campaign", "--campaign",
                        str(tmp_path), "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "--campaign" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()
