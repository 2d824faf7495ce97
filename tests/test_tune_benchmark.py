"""analysis/benchmark_tune.py runs (short variant) in a subprocess and prints one JSON line."""

from __future__ import annotations

import pytest

from conftest import analysis_json

pytest.importorskip("cma", reason="install udesmc[tune]")


def test_benchmark_tune_quick():
    doc = analysis_json("benchmark_tune.py", "--quick", "--repeat", "1")
    assert doc["candidates"] == 4 and doc["same_values"] is True
    assert doc["evaluations_per_s"]["batched"] > 0 and doc["evaluations_per_s"]["one_by_one"] > 0
    assert doc["tune"]["evaluations"] >= 8 and doc["validation"]["plants"] == 5
    t = doc["torque_limit"]
    assert t["goal_percent"] == pytest.approx(2 * t["lower_bound_percent"])
