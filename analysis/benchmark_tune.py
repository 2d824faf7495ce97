"""Benchmark of ``udesmc tune``; prints ONE JSON line.

On the paper's robot and scenario, from the start of the package's shipped design
(``udesmc/data/tuned/start-smc-ude.toml``: coupled H0, torque allocation, slow estimators), against the default
goal set (``udesmc/data/goals.toml``, every run under its 17-bit encoder profile) with the default robust set
(the scenario's plant and 3 drawn plants):

1. candidate evaluations per second, a generation's candidates evaluated together (each plant's runs in one
   batched compiled call, :func:`udesmc.studies.tune._evaluate`) against the same candidates one by one,
   in the same process, best of `--repeat`; the ratio is the batching's gain;
2. the time to the result of a whole tune with `--budget` evaluations (default 400, the CLI's), its best
   value, and that value against the torque-limit bracket of the scenario (the row no controller can beat
   and what direct optimal control achieves);
3. the tuned design re-run on 50 plants drawn with a seed the tuning never saw (:func:`udesmc.studies.tune.validate`),
   its goals measured there;
4. the time per candidate evaluation against the loop's model-evaluation floor: the RK4 stage evaluations one
   evaluation needs (4 per substep, every sample, every plant), timed as one batched compiled call
   (``udesmc.sim.integrate.step`` on 20000 states), as ``analysis/benchmark_campaign.py`` times it.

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
    from udesmc.config import data_path
    from udesmc.studies.tune import (TuneOptions, _evaluate, _robust_set, design_vector, resolved_options, tune,
                                     validate, vector_design)

    quick = args.quick
    duration = 0.5 if quick else None
    budget = args.budget or (8 if quick else 400)
    popsize = args.popsize or (4 if quick else None)
    robust = 0 if quick else 3
    setup = prepare()
    start = load_designs(data_path("tuned/start-smc-ude.toml"))[0]
    opts = resolved_options(TuneOptions(budget=budget, robust=robust, popsize=popsize, duration=duration), start)
    plants = _robust_set(setup, opts, None)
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
        check = validate(setup, result.design, 5 if quick else 50, opts.seed + 1000, duration=duration, goals=opts.goals)
        t_val = time.perf_counter() - t
        brackets = limit_brackets(setup, ("whole",), achievable="cached")["whole"]
    import timeit

    from udesmc.sim.integrate import step

    robot = setup.true_robot
    X = rng.normal(scale=0.3, size=(20_000, 2 * robot.n_dof))
    Q = rng.normal(size=(X.shape[0], robot.n_dof))
    per_stage = min(timeit.repeat(lambda: step(robot, X, Q, sc.sample_time, 1, None), number=1, repeat=5)) / (4 * len(X))
    n = int(round((duration or sc.duration) / sc.sample_time))
    stages = 4 * sc.substeps * n * len(plants)
    per_eval = min(batched) / n_cand
    lower = brackets.lower.row_percent
    ach = None if brackets.achievable is None else brackets.achievable.row_percent
    doc = {"benchmark": "tune", "quick": quick, "start": start.name, "candidates": n_cand,
           "plants": len(plants), "duration_s": duration or sc.duration,
           "evaluations_per_s": {"batched": n_cand / min(batched), "one_by_one": n_cand / min(single)},
           "batched_over_one_by_one": min(single) / min(batched), "same_values": same,
           "tune": {"budget": budget, "evaluations": result.evaluations, "generations": result.generations,
                    "time_to_result_s": to_result, "start_value": result.start_value, "target_met": to_result <= 600.0,
                    "value": result.value, "refused": result.refused, "diverged": result.diverged,
                    "margin_per_s": result.margin},
           "torque_limit": {"lower_bound_percent": lower, "achievable_percent": ach,
                            "goal_percent": 2.0 * lower, "scenario_percent": float(np.max(result.rows[0])),
                            "scenario_over_lower_bound": float(np.max(result.rows[0])) / lower,
                            "goal_met": bool(np.max(result.rows[0]) <= 2.0 * lower)},
           "goals": result.goals.to_dict(), "unmet": result.unmet,
           "validation": {**{k: v for k, v in check.to_dict().items() if k != "rows_percent"}, "wall_s": t_val},
           "floor": {"rk4_stage_evaluations_per_evaluation": stages, "per_stage_evaluation_us": per_stage * 1e6,
                     "per_evaluation_s": per_stage * stages},
           "per_evaluation_s": per_eval, "per_evaluation_over_floor": per_eval / (per_stage * stages),
           "target_s": 600.0, "cpu_count": os.cpu_count(), "load_average_1min": round(os.getloadavg()[0], 2)}
    print(json.dumps(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
