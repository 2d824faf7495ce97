"""The linear-analysis scripts under analysis/ run (short variants, MPLBACKEND=Agg) so they never rot."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, MPLBACKEND="Agg",
           PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))


def _one_json_line(script: str, timeout: float) -> dict:
    r = subprocess.run([sys.executable, str(ROOT / "analysis" / script), "--quick"],
                       capture_output=True, text=True, timeout=timeout, env=ENV)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1
    return json.loads(lines[0])


def test_benchmark_analysis_prints_one_json_line():
    doc = _one_json_line("benchmark_analysis.py", 300)
    for key in ("verify_eq39_cli_wall_s", "verify_eq39_library_per_joint_ms", "designs_s"):
        assert doc[key] > 0
    assert doc["designs"] == 1000 and doc["designs_stable_fraction"] == 1.0
    assert set(doc["meets"]) == {"cli_wall", "library_per_joint", "designs"}


def test_stability_report_script(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "analysis" / "stability_report.py"), "--quick", "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=300, env=ENV)
    assert r.returncode == 0, r.stderr
    assert "Eq. (39) confirmed" in r.stdout and "UNSTABLE" in r.stdout and "Proposed design" in r.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stability_bode.png", "stability_coupled.png",
                                                          "stability_mismatch.png", "stability_pole_maps.png"]


def test_benchmark_linear_prints_one_json_line():
    doc = _one_json_line("benchmark_linear.py", 600)
    run = doc["after"]["default_threads"]
    assert set(run["sections"]) == {"stability_study", "propose_design_coupled", "propose_design_diagonal",
                                    "zoh_counterpart_searches", "paper_controllers_linear"}
    assert run["total"]["cpu_s"] > 0 and doc["quick"] and "before" not in doc
    assert run["designs"]["coupled"].startswith("coupled H0")
