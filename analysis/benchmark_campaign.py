"""Benchmark of a Monte Carlo campaign on Dask; prints ONE JSON line.

The embedded dispersions (around the paper's study: 16 s at 1 kHz on the full free-floating model)
and one design (default the paper's SMC + UDE), the same runs and chunks three ways:

1. a local cluster of two single-threaded worker processes; its start and the workers' warm-up
   (imports, compiled kernel, nominal model, controllers) are timed apart, and their sum with the
   campaign's wall time is set against the target of 40 s for 1000 runs;
2. the same cluster scaled to one (warm) worker: the scaling efficiency from one worker to two is
   ``wall(1) / (2 wall(2))``;
3. the same chunks one after the other in this (warm) process without Dask: the Dask overhead is
   ``wall(1 worker) / wall(in process) - 1``.

The cost per run is set against the model-evaluation floor: the 4 RK4 stage evaluations per plant
step a run needs (H, c, the Cholesky solve and Eq. 40), timed in batched compiled calls
(``udesmc.sim.integrate.step`` on 20000 states, MAX_PLANTS a call). Every store's rows are checked identical. The machine's load
average is reported: the two cores are shared, and when other programs use them the wall times
stretch; the CPU time of the evaluating processes per run does not (``cpu_s_per_run``), and
``cpu_bound_wall_s_for_runs_on_two_free_cores`` is what it implies for two free cores (a
projection, labelled so, not a measurement of wall time).

    python analysis/benchmark_campaign.py [--runs N] [--design NAME] [--quick]

``--quick`` runs 8 runs of 0.5 s in chunks of 2 on a cluster of two worker THREADS in this process (it
starts in a second instead of ten on a loaded machine; its scaling figures mean nothing): the test
suite runs it to keep the script working.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np


def _warm(spec_dict) -> None:
    """Build a worker's evaluation state (run on every worker before the timing)."""
    from udesmc.studies.campaign import CampaignSpec, _context

    _context(CampaignSpec.from_dict(spec_dict))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=None, help="runs (default 1000; 8 with --quick)")
    ap.add_argument("--design", default="smc-ude", help="the design to run (default smc-ude)")
    ap.add_argument("--chunk-size", type=int, default=None, help="runs per task (default 25; 2 with --quick)")
    ap.add_argument("--quick", action="store_true", help="a short variant for the test suite")
    args = ap.parse_args(argv)
    runs = args.runs or (8 if args.quick else 1000)
    chunk = args.chunk_size or (2 if args.quick else 25)

    tmp = Path(tempfile.mkdtemp(prefix="udesmc-bench-"))
    try:
        return _bench(args, runs, chunk, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _bench(args, runs, chunk, tmp) -> dict:
    from udesmc.config._reader import data_path
    from udesmc.model import load
    from udesmc.sim.integrate import step
    from udesmc.studies.campaign import CampaignSpec, _config, read_rows, run_campaign

    disp = data_path("dispersions.toml")
    if args.quick:
        disp = tmp / "quick.toml"
        disp.write_text("duration = 0.5\n" + data_path("dispersions.toml").read_text(encoding="utf-8"), encoding="utf-8")
    spec = CampaignSpec.create(disp, (args.design,), seed=2024, runs=runs)
    load0 = os.getloadavg()[0]

    from distributed import Client

    from udesmc.studies.campaign import _context, local_cluster

    def timed(name, **kw):
        t0 = time.perf_counter()
        res = run_campaign(spec, tmp / name, chunk_size=chunk, **kw)
        return time.perf_counter() - t0, res

    d = spec.to_dict()
    t0 = time.perf_counter()
    cluster = local_cluster(2, processes=not args.quick)
    client = Client(cluster)
    try:
        start = time.perf_counter() - t0
        client.run(_warm, d)                   # imports, kernel, nominal model, controllers on every worker
        warm = time.perf_counter() - t0 - start
        wall2, res2 = timed("two", client=client)
        cluster.scale(1)
        while len(client.scheduler_info()["workers"]) != 1:
            time.sleep(0.05)
        wall1, res1 = timed("one", client=client)
    finally:
        client.close()
        cluster.close()
    _context(spec)                             # the same warm state in this process
    wall0, res0 = timed("inproc", in_process=True)
    tables = [read_rows(tmp / n).to_pylist() for n in ("two", "one", "inproc")]
    rows = [json.dumps(t) for t in tables]
    # where the stores differ (NaN equal to NaN): what a failed comparison needs to be traced
    differ = sorted({k for t in tables[:2] for a, b in zip(t, tables[2]) for k in b
                     if json.dumps(a.get(k)) != json.dumps(b[k])})

    # the floor: the RK4 stage evaluations of one run, timed in batched compiled calls (udesmc.sim.integrate)
    cfg = _config(spec)
    sc = cfg.scenario
    robot = load().with_params(cfg.plant)
    rng = np.random.default_rng(0)
    X = rng.normal(scale=0.3, size=(20_000, 2 * robot.n_dof))
    Q = rng.normal(size=(X.shape[0], robot.n_dof))
    pert = (np.asarray(sc.perturbation.amplitude), sc.perturbation.wavenumber)
    per_eval = min(timeit.repeat(lambda: step(robot, X, Q, sc.sample_time, 1, pert), number=1, repeat=5)) / (4 * X.shape[0])
    evals_per_run = 4 * sc.n_samples * sc.substeps
    floor = per_eval * evals_per_run
    per_run_inproc = wall0 / runs
    per_run_task = res0.compute_s / runs
    cpu_per_run = {k: r.compute_cpu_s / runs for k, r in (("two_workers", res2), ("one_worker", res1),
                                                           ("in_process", res0))}
    refused = _unreachable_refusal_s()
    doc = {
        "benchmark": "campaign", "quick": bool(args.quick), "runs": runs, "design": args.design,
        "duration_s": sc.duration, "sample_time_s": sc.sample_time, "chunk_size": chunk,
        "cluster_start_s": start, "worker_warm_up_s": warm,
        "two_workers": {"wall_s": wall2, "wall_s_with_cluster_start": start + warm + wall2, "runs_per_s": runs / wall2,
                        "workers": res2.workers, "task_compute_s": res2.compute_s},
        "one_worker": {"wall_s": wall1, "workers": res1.workers, "task_compute_s": res1.compute_s},
        "in_process": {"wall_s": wall0, "task_compute_s": res0.compute_s},
        "scaling_efficiency_1_to_2": wall1 / (2.0 * wall2),
        "dask_overhead_1_worker_vs_in_process": wall1 / wall0 - 1.0,
        "cost_per_run_s": {"in_process_wall": per_run_inproc, "evaluate_chunk": per_run_task},
        "floor": {"rk4_stage_evaluations_per_run": evals_per_run, "per_evaluation_us": per_eval * 1e6,
                  "per_run_s": floor},
        "cost_over_floor": per_run_task / floor,
        "cpu_s_per_run": cpu_per_run,
        "cpu_bound_wall_s_for_runs_on_two_free_cores": runs * cpu_per_run["two_workers"] / 2.0,
        "rows_identical": len(set(rows)) == 1, "columns_that_differ": differ,
        "unreachable_scheduler_refused_s": refused, "unreachable_scheduler_target_s": 10.0,
        "unreachable_scheduler_target_met": bool(refused < 10.0),
        "target_wall_s_for_1000_runs": 40.0,
        "target_met": bool(start + warm + wall2 <= 40.0) if runs >= 1000 and not args.quick else None,
        "load_average_1min": [load0, os.getloadavg()[0]], "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
    }
    print(json.dumps(doc))
    return doc


def _unreachable_refusal_s() -> float:
    """Wall time (s) to refuse a scheduler address nothing answers at (Dask's client alone retries for 30 s)."""
    import socket

    from udesmc.errors import ConfigError
    from udesmc.studies.campaign import dask_client

    with socket.socket() as s:                     # a port that was free a moment ago
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    try:
        with dask_client(f"tcp://127.0.0.1:{port}", option="--scheduler"):
            pass
    except ConfigError:
        return time.perf_counter() - t0
    raise RuntimeError(f"tcp://127.0.0.1:{port} was not refused")


if __name__ == "__main__":
    main()
