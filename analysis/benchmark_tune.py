"""Benchmark of ``udesmc tune``; prints ONE JSON line.

On the paper's robot and scenario, from the report's sound design (``reports/designs/sound-coupled-h0.toml``,
coupled H0, torque allocation) with the default robust set (the scenario's plant and 3 drawn plants):

1. candidate evaluations per second, a generation's candidates evaluated together (each plant's runs in one
   batched compiled call, :func:`udesmc.studies.tune._evaluate`) against the same candidates one by one,
   in the same process, best of `--repeat`; the ratio is the batching's gain;
2. the time to the result of a whole tune with `--budget` evaluations (default 400, the CLI's), its best
   value, and that value against the torque-limit bracket of the scenario (the row no controller can beat
   and what direct optimal control achieves);
3. the tuned design re-run on 50 plants drawn with a seed the tuning never saw (:func:`udesmc.studies.tune.validate`).

    python analysis/benchmark_tune.py [--budget N] [--popsize P] [--repeat R] [--quick]

``--quick`` (for the test suite): 0.5 s runs, no robust plants, 4 candidates, a budget of 8, 5 validation plants.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=None, help="evaluations of the whole tune (default 400; 8 quick)")
    ap.add_argument("--popsize", type=int, default=None, help="candidates per generation (default CMA-ES's; 4 quick)")
    ap.add_argument("--repeat", type=int, default=2, help="timings of the evaluation comparison; the best is kept")
    ap.add_argument("--quick", action="store_true", help="a short variant for the test suite")
    args = ap.parse_args(argv)

    from udesmc.config.design import load_designs
    from udesmc.config.reference import reference
    from udesmc.linear._threads import single_blas_thread
    from udesmc.sim import prepare
    from udesmc.studies.bound import limit_brackets
    from udesmc.studies.tune import (TuneOptions, _evaluate, design_vector, robust_plants, tune, validate,
                                     vector_design)

    quick = args.quick
    duration = 0.5 if quick else None
    budget = args.budget or (8 if quick else 400)
    popsize = args.popsize or (4 if quick else None)
    robust = 0 if quick else 3
    setup = prepare()
    start = load_designs(ROOT / "reports" / "designs" / "sound-coupled-h0.toml")[0]
    opts = TuneOptions(budget=budget, robust=robust, popsize=popsize, duration=duration)
    plants = robust_plants(setup, robust, opts.seed)
    sc = setup.scenario
    angles = reference(sc.reference, np.linspace(0.0, sc.reference.stop_time, 61))[0]
    rng = np.random.default_rng(0)
    x0 = design_vector(start)
    n_cand = popsize or 4 + int(3 * np.log(x0.size))
    cands = [vector_design(x0 + 0.05 * rng.standard_normal(x0.size), start, f"c{i}") for i in range(n_cand)]
    with single_blas_thread():
        _evaluate(cands[:1], plants, angles, opts)                      # warm: kernels, nominal models
        batched, single = [], []
        for _ in range(max(1, args.repeat)):
            t = time.perf_counter()
            a = _evaluate(cands, plants, angles, opts)
            batched.append(time.perf_counter() - t)
            t = time.perf_counter()
            b = [_evaluate([c], plants, angles, opts)[0] for c in cands]
            single.append(time.perf_counter() - t)
        same = all(x.value == y.value for x, y in zip(a, b))
        t = time.perf_counter()
        result = tune(setup, start, opts)
        to_result = time.perf_counter() - t
        t = time.perf_counter()
        check = validate(setup, result.design, 5 if quick else 50, opts.seed + 1000, duration=duration)
        t_val = time.perf_counter() - t
        brackets = limit_brackets(setup, ("whole",), achievable="cached")["whole"]
    lower = brackets.lower.row_percent
    ach = None if brackets.achievable is None else brackets.achievable.row_percent
    doc = {"benchmark": "tune", "quick": quick, "start": start.name, "candidates": n_cand,
           "plants": len(plants), "duration_s": duration or sc.duration,
           "evaluations_per_s": {"batched": n_cand / min(batched), "one_by_one": n_cand / min(single)},
           "batched_over_one_by_one": min(single) / min(batched), "same_values": same,
           "tune": {"budget": budget, "evaluations": result.evaluations, "generations": result.generations,
                    "time_to_result_s": to_result, "start_value_percent": result.start_value,
                    "value_percent": result.value, "refused": result.refused, "diverged": result.diverged,
                    "margin_per_s": result.margin},
           "torque_limit": {"lower_bound_percent": lower, "achievable_percent": ach,
                            "goal_percent": 2.0 * lower, "value_over_lower_bound": result.value / lower,
                            "goal_met": bool(result.value <= 2.0 * lower)},
           "validation": {**{k: v for k, v in check.to_dict().items() if k != "rows_percent"}, "wall_s": t_val},
           "target_s": 600.0, "cpu_count": os.cpu_count(), "load_average_1min": round(os.getloadavg()[0], 2)}
    print(json.dumps(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
