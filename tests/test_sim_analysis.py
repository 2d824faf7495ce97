"""The simulation analysis scripts run (short variants) in a subprocess and print one JSON line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_script(name, *args):
    r = subprocess.run([sys.executable, str(ROOT / "analysis" / name), *args], capture_output=True, text=True,
                       timeout=600, env=dict(os.environ, MPLBACKEND="Agg"), cwd=str(ROOT))
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1, r.stdout
    return json.loads(lines[0])


def test_paper_table5_quick(tmp_path):
    doc = run_script("paper_table5.py", "--quick", "--out", str(tmp_path))
    assert set(doc["table5_percent"]) == {"smc", "pd-ude", "smc-ude"}
    assert all(len(v) == 6 for v in doc["table5_percent"].values())
    assert doc["step_halving_below_1_percent"] is True
    for nom in ("coupled", "diagonal"):
        sd = doc["sound_designs"][nom]
        assert len(sd["table5_percent"]) == 6 and sd["nominal"] == nom and "beyond the paper" in sd["label"]
        assert 0 <= sd["at_torque_limit_fraction"] <= 1
    assert 0 < doc["torque_limit_bound_percent"] <= min(max(v) for v in doc["table5_percent"].values())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig4_references.png", "fig5_errors.png",
                                                          "fig6_estimate.png", "fig7_rates.png",
                                                          "sound_design_errors.png"]


def test_benchmark_simulation_quick():
    doc = run_script("benchmark_simulation.py", "--quick")
    c = doc["continuous_smc"]
    assert c["udesmc_best"]["max_error_rad"] <= 1e-5 and c["python_control_best"]["max_error_rad"] <= 1e-5
    assert c["speedup_udesmc_over_python_control"] > 0.0      # a ratio of wall times: printed, not judged here
    s = doc["sampled_study"]
    assert s["wall_s_warm"] > 0 and s["floating_point_floor_s"] > 0 and s["model_evaluations"] == 1000 * 12
