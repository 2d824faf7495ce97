"""analysis/benchmark_report.py runs and prints its one JSON line (the short variant: the model section, warm)."""

from __future__ import annotations

from conftest import analysis_json


def test_benchmark_report_quick_prints_one_json_line():
    doc = analysis_json("benchmark_report.py", "--quick")
    d = doc["default_threads"]
    assert doc["sections"] == ["model"] and d["warm_s"] > 0
    # the sections' times come from their own process, the report's from another: each is consistent alone
    assert 0 < d["sections_s"]["model"] <= d["sections_s"]["total"]
