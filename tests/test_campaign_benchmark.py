"""The campaign benchmark runs (short variant) in a subprocess and prints one JSON line."""

from __future__ import annotations

import pytest

from conftest import analysis_json

pytest.importorskip("distributed", reason="install udesmc[campaign]")


def test_benchmark_campaign_quick():
    doc = analysis_json("benchmark_campaign.py", "--quick", timeout=300)
    assert doc["runs"] == 8 and doc["duration_s"] == 0.5
    assert doc["rows_identical"] is True and doc["columns_that_differ"] == [], doc["columns_that_differ"]
    assert doc["two_workers"]["workers"] == 2 and doc["one_worker"]["workers"] == 1
    assert doc["floor"]["rk4_stage_evaluations_per_run"] == 4 * 500
    # wall times and their ratios are the benchmark's figures, printed, not judged here (a loaded machine)
    assert doc["floor"]["per_run_s"] > 0 and doc["cost_per_run_s"]["evaluate_chunk"] > 0
    assert doc["cost_over_floor"] == pytest.approx(doc["cost_per_run_s"]["evaluate_chunk"] / doc["floor"]["per_run_s"])
    assert doc["unreachable_scheduler_refused_s"] > 0
