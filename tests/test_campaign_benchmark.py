"""The campaign benchmark runs (short variant) in a subprocess and prints one JSON line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed", reason="install udesmc[campaign]")

ROOT = Path(__file__).resolve().parents[1]


def test_benchmark_campaign_quick():
    r = subprocess.run([sys.executable, str(ROOT / "analysis" / "benchmark_campaign.py"), "--quick"],
                       capture_output=True, text=True, timeout=300, env=dict(os.environ, MPLBACKEND="Agg"),
                       cwd=str(ROOT))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1, r.stdout
    doc = json.loads(lines[0])
    assert doc["runs"] == 8 and doc["duration_s"] == 0.5 and doc["rows_identical"] is True
    assert doc["two_workers"]["workers"] == 2 and doc["one_worker"]["workers"] == 1
    assert doc["floor"]["rk4_stage_evaluations_per_run"] == 4 * 500
    assert 0 < doc["floor"]["per_run_s"] < doc["cost_per_run_s"]["evaluate_chunk"]
    assert doc["cost_over_floor"] > 1 and doc["scaling_efficiency_1_to_2"] > 0
