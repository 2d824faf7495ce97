"""Benchmark of the sampled loop's Python backend (the path of users without a C compiler); prints ONE JSON line.

Two runs, each in a fresh process with ``UDESMC_BACKEND=numpy`` (the numpy model, the loop definition run in
Python), timed warm (a first short run loads the model and the references first), in wall time and in the
process's CPU time (the cores are shared: when other programs load them, the CPU time is the steadier figure):

1. the paper's study: the three controllers batched on the scenario's true plant, the scenario's duration;
2. a batch of 100 plants, each its own parameters (link masses, saturation, load torque and Eq. 40 amplitudes
   drawn), one SMC+UDE controller each, over ``--batch-duration`` seconds (``engine.run(..., plants=...)``).

With ``--before DIR`` (a checkout of another version of the package, e.g. ``git worktree add /tmp/before main``)
the same two runs are made with that version's code too, in the same invocation (the versions alternated,
``--repeat`` times each, the fastest of each kept), and the ratios before / after reported, with the largest
difference of the two versions' final states.

    python analysis/benchmark_python_backend.py [--before DIR] [--batch-duration S] [--repeat N] [--quick]

``--quick`` runs 0.2 s of the study and 10 plants over 0.05 s (used by the test suite).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The measurement, run in a fresh process with the package of the folder given first on the command line.
CHILD = r"""
import dataclasses, json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
import udesmc
from udesmc.config import load_gains, load_scenario
from udesmc.control import SMCUDE
from udesmc.model.robot import load
from udesmc.sim import engine
from udesmc.sim.scenario import prepare

study_s, plants, batch_s = float(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
sc = load_scenario()
robot = load()
setup = prepare(sc, robot)
gains = load_gains()
ctrls = engine.paper_controllers(gains, setup.nominal_input, sc.sample_time)
engine.run(setup, ctrls, duration=10 * sc.sample_time)                     # warm
t0, c0 = time.perf_counter(), time.process_time()
study = engine.run(setup, ctrls, duration=study_s)
study_wall, study_cpu = time.perf_counter() - t0, time.process_time() - c0
rng = np.random.default_rng(0)
K = robot.n_joints
drawn = [prepare(dataclasses.replace(
    sc, plant=dataclasses.replace(sc.plant, link_mass_scale=float(rng.uniform(1.0, 1.4))),
    actuator=dataclasses.replace(sc.actuator, saturation=float(rng.uniform(8.0, 12.0)),
                                 load_torque=tuple(rng.uniform(0.0, 1.0, K))),
    perturbation=dataclasses.replace(sc.perturbation, amplitude=tuple(rng.uniform(0.0, 0.05, K)))),
    robot, nominal=setup.nominal) for _ in range(plants)]
g = gains.smc_ude
many = [SMCUDE(g.lam, g.eta0, g.D, g.tf, g.observer_poles, setup.b, sc.sample_time) for _ in drawn]
for j, c in enumerate(many):
    c.name = f"plant-{j}"
t0, c0 = time.perf_counter(), time.process_time()
batch = engine.run(setup, many, plants=drawn, duration=batch_s, keep_going=True)
batch_wall, batch_cpu = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({"package": udesmc.__file__, "backend": robot.backend, "study_s": study_wall,
                  "study_cpu_s": study_cpu, "batch_cpu_s": batch_cpu,
                  "study_samples": len(study["smc-ude"].t) - 1, "batch_s": batch_wall,
                  "batch_samples": len(batch["plant-0"].t) - 1,
                  "study_final_x": study["smc-ude"].x[-1].tolist(), "batch_final_x": batch["plant-7"].x[-1].tolist()}))
"""


def measure(tree: Path, study_s: float, plants: int, batch_s: float) -> dict:
    """The two timed runs with the package in `tree`, in a fresh process on the numpy backend (the model loaded
    before the clock starts)."""
    env = dict(os.environ, UDESMC_BACKEND="numpy", MPLBACKEND="Agg")         # the model from the usual cache
    r = subprocess.run([sys.executable, "-c", CHILD, str(tree), str(study_s), str(plants), str(batch_s)],
                       capture_output=True, text=True, env=env, check=False)
    if r.returncode != 0:
        raise SystemExit(f"the run with {tree} failed:\n{r.stderr.strip()[-3000:]}")
    doc = json.loads(r.stdout.strip().splitlines()[-1])
    if not Path(doc["package"]).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"the run with {tree} imported {doc['package']}")
    return doc


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, help="a checkout of the version to compare with (its folder)")
    ap.add_argument("--batch-duration", type=float, default=0.5, help="seconds of the 100-plant batch (0.5)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each version, alternated; the fastest kept (2)")
    ap.add_argument("--quick", action="store_true", help="0.2 s of the study, 10 plants over 0.05 s")
    args = ap.parse_args(argv)
    from udesmc.config import load_scenario

    study_s = 0.2 if args.quick else load_scenario().duration
    plants, batch_s = (10, 0.05) if args.quick else (100, args.batch_duration)
    trees = {"after": ROOT} if args.before is None else {"after": ROOT, "before": args.before}
    runs = {name: [] for name in trees}
    for _ in range(max(1, args.repeat)):                   # alternated, so that both see the same machine load
        for name, tree in trees.items():
            runs[name].append(measure(tree, study_s, plants, batch_s))
    keys = ("study_s", "batch_s", "study_cpu_s", "batch_cpu_s")
    best = {name: {k: min(r[k] for r in rs) for k in keys} for name, rs in runs.items()}
    after = runs["after"][0]
    out = {"backend": after["backend"], "study_duration_s": study_s, "study_samples": after["study_samples"],
           "batch_plants": plants, "batch_duration_s": batch_s, "batch_samples": after["batch_samples"],
           "repeat": max(1, args.repeat), "after": best["after"]}
    if args.before is not None:
        before = runs["before"][0]
        out["before"] = best["before"]
        out["before_over_after"] = {k[:-2]: best["before"][k] / best["after"][k] for k in keys}
        out["final_states_max_difference"] = {
            k: max(abs(a - b) for a, b in zip(before[k], after[k])) for k in ("study_final_x", "batch_final_x")}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
