"""Benchmark of the limits: how long udesmc takes to refuse hostile input, each in a fresh process.

Cases: a robot file of 10^5 links (5.5 MB, refused by the input-file limit), one of 29 000 links just under
1 MiB (refused by the robot-size limit, from its raw tables), ``--params /dev/zero``, a scenario with
sample_time = 1e-9 s (1.6e10 samples). With ``--derive`` also the cold derivation of the largest robot allowed
(udesmc.config.robot.MAX_JOINTS joints) and of half of it, which is why the limit is where it is (minutes).

Prints one JSON line: per case the exit code, the error line's length and the process's wall time (s).

    python analysis/benchmark_limits.py [--quick] [--derive]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINK = "{mass = 1.0, length = 0.5, com = 0.25, inertia = 0.1}"


def robot_text(links: int, link: str = LINK) -> str:
    return ("[base]\nmass = 100.0\ninertia = 10.0\n[[arms]]\nmount = [0.5, 0.0]\nmount_angle = 0.0\n"
            f"links = [{', '.join([link] * links)}]\n")


def refuse(args, cache) -> dict:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "udesmc", *args], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, UDESMC_CACHE_DIR=cache, MPLBACKEND="Agg"))
    wall = time.perf_counter() - t0
    errors = [line for line in r.stderr.splitlines() if line.startswith("udesmc: error:")]
    return {"exit": r.returncode, "error_chars": len(errors[0]) if errors else None,
            "traceback": "Traceback" in r.stderr, "wall_s": round(wall, 3)}


def derive_seconds(structure) -> float:
    from udesmc.model.codegen import eliminate
    from udesmc.model.symbolic import derive

    t0 = time.perf_counter()
    eliminate(derive(structure))
    return round(time.perf_counter() - t0, 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the refusals only, each once")
    ap.add_argument("--derive", action="store_true", help="also the cold derivations at the limit (minutes)")
    opts = ap.parse_args()
    from udesmc.config.robot import MAX_JOINTS

    out = {}
    with tempfile.TemporaryDirectory(prefix="udesmc-limits-") as tmp:
        tmp = Path(tmp)
        cache = str(tmp / "cache")
        (tmp / "huge.toml").write_text(robot_text(100_000))
        (tmp / "big.toml").write_text(robot_text(29_000, "{mass=1,length=1,com=0,inertia=1}"))
        scenario = (ROOT / "udesmc" / "data" / "paper_scenario.toml").read_text()
        (tmp / "ts.toml").write_text(scenario.replace("sample_time = 0.001", "sample_time = 1e-9"))
        cases = {"robot_100000_links": ["model", "--params", str(tmp / "huge.toml")],
                 "robot_29000_links_under_1MiB": ["model", "--params", str(tmp / "big.toml")],
                 "params_dev_zero": ["model", "--params", "/dev/zero"],
                 "sample_time_1e-9": ["simulate", "--scenario", str(tmp / "ts.toml")]}
        for name, args in cases.items():
            out[name] = refuse(args, cache)
            out[name]["file_bytes"] = (tmp / args[-1]).stat().st_size if args[-1].endswith(".toml") else None
    if opts.derive and not opts.quick:
        half = MAX_JOINTS // 2
        out["derive_s"] = {f"{half // 2}+{half - half // 2}": derive_seconds((half // 2, half - half // 2)),
                           f"{half}+{MAX_JOINTS - half}": derive_seconds((half, MAX_JOINTS - half))}
    out["max_joints"] = MAX_JOINTS
    print(json.dumps(out))


if __name__ == "__main__":
    main()
