"""How long ``udesmc report`` takes, section by section, warm and cold, with OpenBLAS at its default threads and at one.

Prints one JSON line::

    {"default_threads": {"warm_s": ..., "cold_s": ..., "sections_s": {...}},
     "one_thread": {"warm_s": ..., "sections_s": {...}}, "target_warm_s": 10, "target_cold_s": 20, ...}

Each figure comes from a fresh Python process (``--child``). ``warm_s`` and ``cold_s`` are what
``udesmc report`` does: :func:`udesmc.report.write_report` into a temporary folder (the stability section
built in a forked child beside the others, the figures drawn on two processes), timed as the whole
process. ``sections_s`` comes from another process that builds and renders each section alone, one after
the other in one process (the shared context first, its cache of results shared as the report shares it):
where the time goes. "Warm" runs with the caches
filled, "cold" with an empty cache folder (the model is derived and compiled first, the limit-cycle study
run). ``--quick`` times the model section only, warm, with the default threads (for the test suite).

Usage: ``python analysis/benchmark_report.py [--quick] [--repeat N]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time


def child(mode: str, sections: list[str]) -> dict:
    """Time the report in this process: `mode` "report" writes it as ``udesmc report`` does; "sections"
    builds and renders each section alone, the shared context first."""
    import matplotlib
    matplotlib.use("Agg")
    t0 = time.perf_counter()
    from udesmc.report import ReportContext, build_report, write_report

    if mode == "report":
        with tempfile.TemporaryDirectory() as out:
            write_report(ReportContext(sections=tuple(sections)), out)
        return {"total": time.perf_counter() - t0}
    ctx = ReportContext(sections=tuple(sections))
    _ = ctx.robot, ctx.scenario, ctx.nominal, ctx.true_robot
    out = {"import_and_context": time.perf_counter() - t0}
    for name in sections:
        t = time.perf_counter()
        for s in build_report(ReportContext(sections=(name,), **_shared(ctx)), parallel=False):
            s.render()
        out[name] = time.perf_counter() - t
    out["total"] = time.perf_counter() - t0
    return out


def _shared(ctx) -> dict:
    """The context's file arguments, so each section's context reads the same configuration, and its cache, so a
    section that reads another's results (the design section the tracking runs) finds them as in the report."""
    return {"params_path": ctx.params_path, "gains_path": ctx.gains_path, "scenario_path": ctx.scenario_path,
            "cache": ctx.cache}


def _run_child(mode, sections, env_extra: dict, cache_dir: str | None) -> dict:
    env = dict(os.environ, MPLBACKEND="Agg", **env_extra)
    if cache_dir is not None:
        env["UDESMC_CACHE_DIR"] = cache_dir
    t = time.perf_counter()
    out = subprocess.run([sys.executable, __file__, "--child", mode, *sections], env=env, check=True,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    doc["process_wall"] = wall
    return doc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the model section only")
    ap.add_argument("--repeat", type=int, default=1, help="warm runs per setting; the best is kept")
    ap.add_argument("--child", nargs="*", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        print(json.dumps(child(args.child[0], args.child[1:])))
        return 0
    from udesmc.report import SECTIONS

    sections = ["model"] if args.quick else list(SECTIONS)
    _run_child("sections", sections[:1], {}, None)                      # fill the model cache
    _run_child("report", sections, {}, None)                            # and the others
    settings = {"default_threads": {}, "one_thread": {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}}
    if args.quick:
        del settings["one_thread"]
    doc = {}
    for label, env in settings.items():
        runs = [_run_child("report", sections, env, None) for _ in range(max(1, args.repeat))]
        best = min(runs, key=lambda r: r["process_wall"])
        parts = _run_child("sections", sections, env, None)
        doc[label] = {"warm_s": round(best["process_wall"], 3),
                      "sections_s": {k: round(v, 3) for k, v in parts.items() if k != "process_wall"}}
    if not args.quick:
        with tempfile.TemporaryDirectory() as cold:
            c = _run_child("report", sections, {}, os.path.join(cold, "cache"))
        doc["default_threads"]["cold_s"] = round(c["process_wall"], 3)
        doc["one_thread_over_default"] = round(doc["one_thread"]["warm_s"] / doc["default_threads"]["warm_s"], 3)
    doc.update({"sections": sections, "target_warm_s": 10.0, "target_cold_s": 20.0, "cpu_count": os.cpu_count(),
                "load_average_1min": round(os.getloadavg()[0], 2)})
    print(json.dumps(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
