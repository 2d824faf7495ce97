"""analysis/mutation_check.py runs (one mutation: the law's sign) and reports it caught, its baseline clean."""

from __future__ import annotations

from conftest import analysis_json


def test_mutation_check_catches_the_law_sign():
    doc = analysis_json("mutation_check.py", "--only", "law-sign", timeout=600)
    assert doc["baseline"]["failed"] == [] and doc["baseline"]["passed"] > 0
    [row] = doc["mutations"]
    assert row["mutation"] == "law-sign" and row["caught"] and doc["all_caught"]
    assert row["caught_by"] and all("test_control_smc_law" in t for t in row["caught_by"])
