"""Benchmark of the linear analysis; prints ONE JSON line.

* ``udesmc verify-eq39 --json`` for the six joints of Table 2, wall time of the whole process
  (interpreter start-up and imports included), target <= 2 s;
* the verification inside the library per joint (warm), target <= 5 ms;
* 10,000 candidate designs evaluated at once (spectra of the loop as implemented, stability
  margin, damping and the exact stable range of the input-gain ratio r), target <= 1 s.

    python analysis/benchmark_analysis.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def cli_wall(repeats: int) -> list[float]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "udesmc", "verify-eq39", "--json"], capture_output=True,
                             text=True, env=env)
        times.append(time.perf_counter() - t0)
        if out.returncode != 0 or not json.loads(out.stdout)["ok"]:
            raise SystemExit(f"verify-eq39 failed: {out.returncode} {out.stderr}")
    return times


def library_per_joint(repeats: int) -> float:
    from udesmc.config import load_gains
    from udesmc.linear import LoopParameters, verify_eq39

    gains = load_gains()
    params = LoopParameters.from_gains(gains.smc_ude, np.ones(gains.n_joints))
    verify_eq39(params)                                          # warm
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        verify_eq39(params)
        best = min(best, time.perf_counter() - t0)
    return best / gains.n_joints


def designs(n: int, repeats: int) -> tuple[float, dict]:
    from udesmc.linear import evaluate_designs

    rng = np.random.default_rng(0)
    lam, eta0 = rng.uniform(1, 20, n), rng.uniform(0.05, 3, n)
    poles = -rng.uniform(5, 300, (n, 3))
    beta1 = -poles.sum(1)
    beta2 = poles[:, 0] * poles[:, 1] + poles[:, 0] * poles[:, 2] + poles[:, 1] * poles[:, 2]
    tf = beta2 / -poles.prod(1)
    evaluate_designs(lam[:10], eta0[:10], beta1[:10], beta2[:10], tf[:10])      # warm
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = evaluate_designs(lam, eta0, beta1, beta2, tf)
        best = min(best, time.perf_counter() - t0)
    return best, {"stable_fraction": float(np.mean(out.stable)),
                  "median_r_max": float(np.nanmedian(out.r_max))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and 1,000 designs (for the test suite)")
    args = ap.parse_args(argv)
    reps = 1 if args.quick else 5
    n = 1000 if args.quick else 10000
    walls = cli_wall(reps)
    per_joint = library_per_joint(3 if args.quick else 20)
    t_designs, info = designs(n, 1 if args.quick else 5)
    doc = {
        "verify_eq39_cli_wall_s": min(walls), "verify_eq39_cli_wall_median_s": float(np.median(walls)),
        "verify_eq39_library_per_joint_ms": per_joint * 1e3,
        "designs": n, "designs_s": t_designs, **{f"designs_{k}": v for k, v in info.items()},
        "targets": {"cli_wall_s": 2.0, "library_per_joint_ms": 5.0, "designs_10000_s": 1.0},
        "meets": {"cli_wall": min(walls) <= 2.0, "library_per_joint": per_joint * 1e3 <= 5.0,
                  "designs": t_designs * (10000 / n) <= 1.0},
        "quick": args.quick,
    }
    print(json.dumps(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
