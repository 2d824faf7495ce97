"""Benchmark of the linear part of ``udesmc report``; prints ONE JSON line.

The calls the report makes into the linear analysis, on the default configuration (model cache warm):

* ``stability_study`` as :mod:`udesmc.report.stability` calls it (Eq. 39, sweeps, largest sample time,
  coupled loops, and four design searches);
* the two searches of ``sound_design_study`` (``propose_design`` with the coupled and the diagonal
  nominal model, holds ZOH and FOH, on the 241 configurations it uses);
* the search of ``zoh_counterpart`` (ZOH only, the grid cut to each search winner's lam and eta0; the
  report runs it for the design its simulations pick, which this benchmark does not simulate);
* the paper controllers' predicted spectra and stable r ranges (``linear_comparison``'s linear part).

Each is run once in a fresh process (the model loaded and scipy.optimize imported before timing), for this checkout ("after") and for a baseline revision
("before", extracted with ``git archive`` into a temporary folder), with OpenBLAS at its default
threads and with ``OPENBLAS_NUM_THREADS=1``. Wall and CPU seconds; the machine is shared, so the
load average is recorded too. Target: the whole linear part under 3 s warm with default threads.

    python analysis/benchmark_linear.py [--baseline REV] [--quick]

``--quick`` (for the test suite) runs only this checkout with default threads.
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
TARGET_S = 3.0


def _timed(fun):
    w, c = time.perf_counter(), time.process_time()
    out = fun()
    return out, {"wall_s": time.perf_counter() - w, "cpu_s": time.process_time() - c}


def child() -> dict:
    import numpy as np

    from udesmc.config.reference import reference
    from udesmc.errors import DesignError
    from udesmc.linear.search import propose_design
    from udesmc.model.nominal import nominal_model
    from udesmc.report import ReportContext
    from udesmc.sim.engine import paper_controllers
    from udesmc.studies import paper
    from udesmc.studies.stability import stability_study

    import scipy.optimize  # noqa: F401  (imported by the report's other sections anyway; 0.3-2 s once)

    ctx = ReportContext()
    robot, true, sc = ctx.robot, ctx.true_robot, ctx.scenario
    ctx.gains, ctx.nominal                                           # load before timing
    times = {}
    import inspect   # a baseline revision from before design files takes the gains
    which = ctx.designs if "designs" in inspect.signature(stability_study).parameters else ctx.gains
    _, times["stability_study"] = _timed(lambda: stability_study(robot, true, which, sc, ctx.nominal))
    t = np.linspace(0.0, min(sc.reference.stop_time, sc.duration), 241)   # as sound_design_study
    angles = reference(sc.reference, t)[0]
    common = dict(plants=(true,), sample_time=sc.sample_time, margin=0.5, reference_spec=sc.reference)
    H0 = nominal_model(robot, sc.reference, method="coupled").matrix
    designs = {}
    designs["coupled"], times["propose_design_coupled"] = _timed(lambda: propose_design(
        robot, angles, nominal="coupled", nominal_matrix=H0, holds=("zoh", "foh"), **common))
    designs["diagonal"], times["propose_design_diagonal"] = _timed(lambda: propose_design(
        robot, angles, holds=("zoh", "foh"), **common))

    def counterparts():
        for d in designs.values():
            grid = {"lam": (float(d.lam[0]),), "eta0": (float(d.eta0[0]),)}
            if d.nominal == "diagonal":
                grid["b_scale"] = (d.b_scale,)
            try:
                propose_design(robot, angles, nominal=d.nominal, nominal_matrix=d.H0, holds=("zoh",), grid=grid,
                               **common)
            except DesignError:
                pass

    _, times["zoh_counterpart_searches"] = _timed(counterparts)

    def comparison():
        for c in paper_controllers(ctx.gains, ctx.nominal["paper"].b, sc.sample_time):
            paper.predicted_spectrum(c, 1.0)
            paper._stable_r(c, sc.sample_time)

    _, times["paper_controllers_linear"] = _timed(comparison)
    total = {k: sum(v[k] for v in times.values()) for k in ("wall_s", "cpu_s")}
    return {"sections": times, "total": total,
            "designs": {k: d.label() for k, d in designs.items()}}


def run_child(tree: Path, one_thread: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(tree), os.environ.get("PYTHONPATH")])),
               MPLBACKEND="Agg")
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.pop(var, None)
    if one_thread:
        env["OPENBLAS_NUM_THREADS"] = "1"
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child"], capture_output=True, text=True,
                         env=env, cwd=str(tree))
    if out.returncode != 0:
        raise SystemExit(f"benchmark child failed in {tree}: {out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", default="a90e53a", help="git revision measured as 'before' (default a90e53a)")
    ap.add_argument("--quick", action="store_true", help="this checkout, default threads only")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child()))
        return 0
    doc = {"target_s": TARGET_S, "cpus": os.cpu_count(), "load_average_start": os.getloadavg()}
    doc["after"] = {"default_threads": run_child(ROOT, False)}
    if not args.quick:
        doc["after"]["one_thread"] = run_child(ROOT, True)
        with tempfile.TemporaryDirectory() as tmp:
            archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline], capture_output=True,
                                     check=True).stdout
            subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
            doc["before"] = {"baseline": args.baseline, "default_threads": run_child(Path(tmp), False),
                             "one_thread": run_child(Path(tmp), True)}
        for k in ("default_threads", "one_thread"):
            doc[f"speedup_{k}"] = {m: doc["before"][k]["total"][m] / doc["after"][k]["total"][m]
                                   for m in ("wall_s", "cpu_s")}
    doc["load_average_end"] = os.getloadavg()
    doc["meets_target"] = doc["after"]["default_threads"]["total"]["wall_s"] <= TARGET_S
    doc["quick"] = args.quick
    print(json.dumps(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
