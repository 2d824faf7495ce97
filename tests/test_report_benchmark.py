"""analysis/benchmark_report.py runs and prints its one JSON line (the short variant: the model section, warm)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "analysis" / "benchmark_report.py"


def test_benchmark_report_quick_prints_one_json_line():
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, str(SCRIPT), "--quick"], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    d = doc["default_threads"]
    assert doc["sections"] == ["model"] and d["warm_s"] > 0
    # the sections' times come from their own process, the report's from another: each is consistent alone
    assert 0 < d["sections_s"]["model"] <= d["sections_s"]["total"]
