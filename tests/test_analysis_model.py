"""The model benchmark script runs (short variant) and prints one JSON line with its figures."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_benchmark_model_quick_prints_one_json_line():
    r = subprocess.run([sys.executable, str(ROOT / "analysis" / "benchmark_model.py"), "--quick"],
                       capture_output=True, text=True, timeout=300, env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    d = doc["default"]
    assert d["n_dof"] == 9
    for key in ("cold_s", "warm_load_s", "hc_single_us", "hc_batch1000_ms"):
        assert d[key] > 0
    assert d["warm_over_cold"] == d["warm_load_s"] / d["cold_s"]      # the benchmark's figure (not judged here)
