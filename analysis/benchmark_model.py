"""Benchmark of the model: cold derivation + code generation, warm load, evaluation of H and c.

Prints one JSON line. Every figure is measured in this run, beside a peer measured in the
same run (the same H and c through ``sympy.lambdify(..., cse=True)``), because this machine is noisy.

    python analysis/benchmark_model.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import timeit

import numpy as np

COLD = r"""
import time, json, sys
t0 = time.perf_counter()
from udesmc.model.numeric import load_kernel
k = load_kernel(tuple(json.loads(sys.argv[1])))
print(json.dumps({"seconds": time.perf_counter() - t0, "backend": k.backend}))
"""


def in_fresh_process(structure, cache) -> dict:
    env = dict(os.environ, UDESMC_CACHE_DIR=cache)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", COLD, json.dumps(list(structure))], env=env, capture_output=True,
                         text=True, check=True)
    wall = time.perf_counter() - t0
    d = json.loads(out.stdout)
    d["process_wall_s"] = wall
    return d


def params_for(structure):
    from udesmc.config.robot import Arm, Base, Link, RobotParams
    arms = tuple(Arm((0.5 * np.cos(a), 0.5 * np.sin(a)), a, tuple(Link(2.0, 1.0, 0.5, 0.1667) for _ in range(n)))
                 for a, n in zip(np.linspace(0, 2 * np.pi, len(structure), endpoint=False), structure))
    return RobotParams("bench", Base(40.0, 6.667), arms)


def per_call_us(fn, number) -> float:
    reps = timeit.repeat(fn, number=number, repeat=5)
    return min(reps) / number * 1e6


def measure(structure, quick) -> dict:
    from udesmc.model import SpaceRobot
    cache = tempfile.mkdtemp(prefix="udesmc-bench-")
    cold = in_fresh_process(structure, cache)
    warm = in_fresh_process(structure, cache)
    os.environ["UDESMC_CACHE_DIR"] = cache
    robot = SpaceRobot(params_for(structure))
    n = robot.n_dof
    rng = np.random.default_rng(0)
    q, qd = rng.normal(size=n), rng.normal(size=n)
    qb, qdb = rng.normal(size=(1000, n)), rng.normal(size=(1000, n))
    single = per_call_us(lambda: robot.mass_matrix_and_bias(q, qd), 2000 if quick else 20000)
    batch = per_call_us(lambda: robot.mass_matrix_and_bias(qb, qdb), 20 if quick else 200)
    return {"structure": list(structure), "n_dof": n, "backend": robot.backend, "cold_s": cold["seconds"],
            "cold_process_wall_s": cold["process_wall_s"], "warm_load_s": warm["seconds"],
            "warm_process_wall_s": warm["process_wall_s"], "warm_over_cold": warm["seconds"] / cold["seconds"],
            "hc_single_us": single, "hc_batch1000_ms": batch / 1000}


def peer(structure, quick) -> dict:
    """The same H and c through sympy.lambdify(cse=True): time to build and per-call cost."""
    import sympy as sp
    from udesmc.model.symbolic import derive
    t0 = time.perf_counter()
    m = derive(structure)
    vals = dict(zip(m.params, params_for(structure).vector()))
    H = m.mass_matrix.subs(vals)
    c = m.bias.subs(vals)
    f = sp.lambdify([list(m.q), list(m.qd)], [H, c], modules="numpy", cse=True)
    build = time.perf_counter() - t0
    n = m.n_dof
    rng = np.random.default_rng(0)
    q, qd = rng.normal(size=n), rng.normal(size=n)
    single = per_call_us(lambda: f(q, qd), 200 if quick else 2000)
    return {"build_s": build, "hc_single_us": single}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true",
                    help="fewer repetitions, no peer and no growth study (for the tests)")
    args = ap.parse_args()
    default = measure((3, 3), args.quick)
    out = {"benchmark": "model", "default": default,
           "targets": {"cold_s": 3.0, "warm_load_s": 0.3, "hc_single_us": 30.0, "hc_batch1000_ms": 3.0}}
    out["meets_targets"] = all(default[k] <= v for k, v in out["targets"].items())
    if not args.quick:  # the peer's build alone takes ~15 s
        p = peer((3, 3), args.quick)
        out["peer_sympy_lambdify_cse"] = p
        out["speedup_vs_lambdify_single"] = p["hc_single_us"] / default["hc_single_us"]
        out["growth"] = [measure(s, False) for s in ((3, 3), (6, 6), (3, 3, 3, 3))]  # 2 x 3, 2 x 6, 4 x 3 links
    print(json.dumps(out))


if __name__ == "__main__":
    main()
