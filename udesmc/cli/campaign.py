"""``udesmc campaign run|rerun|summary|pack``: Monte Carlo robustness campaigns on Dask."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from ._common import add_common, on_terminal, print_json, print_table

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser("campaign", help="Monte Carlo robustness campaigns (dispersed plants, Dask)")
    cmds = p.add_subparsers(dest="campaign_command", metavar="ACTION")
    p.set_defaults(func=lambda args: (p.print_help(sys.stderr), 2)[1])

    r = cmds.add_parser("run", help="run or resume a campaign into a store")
    r.add_argument("--dispersions", metavar="FILE", default=None,
                   help="dispersion TOML file (default: the embedded one around the paper's study)")
    r.add_argument("--design", metavar="NAME|FILE", nargs="+", required=True,
                   help="designs to run: smc, pd-ude, smc-ude (the gains file's) or design files (every design "
                        "each holds, e.g. reports/designs/sound-coupled-h0.toml or a udesmc tune result)")
    r.add_argument("--runs", type=int, required=True, help="number of runs")
    r.add_argument("--seed", type=int, required=True, help="campaign seed K (run i draws from SeedSequence(K), child i)")
    r.add_argument("--store", metavar="DIR", required=True, help="campaign folder (re-running the same command resumes)")
    r.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None, help="an existing Dask scheduler")
    r.add_argument("--workers", type=int, default=None, help="local cluster size (default: one worker per core)")
    r.add_argument("--chunk-size", type=int, default=None, help="runs per task (default: about four tasks per worker)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_common(r, params=False, json_flag=False,
               sensors="the scenario's own [sensors] table (exact angles without one); the dispersions may "
                       "disperse it further")
    r.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    r.set_defaults(func=_run)

    q = cmds.add_parser("rerun", help="reproduce one run of a campaign with its trajectory")
    q.add_argument("--store", metavar="DIR|PACK", required=True, help="campaign folder, or a pack (.npz)")
    q.add_argument("--run", type=int, required=True)
    q.add_argument("--design", required=True)
    q.add_argument("--plot", metavar="DIR", default=None, help="write the run's figures as PNG files into DIR")
    q.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    q.set_defaults(func=_rerun)

    s = cmds.add_parser("summary", help="success rates, metric distributions, worst runs, failure drivers")
    s.add_argument("--store", metavar="DIR|PACK", required=True, help="campaign folder, or a pack (.npz)")
    s.add_argument("--accuracy", type=float, default=10.0, help="accuracy threshold on the worst joint's ratio (%%)")
    s.add_argument("--base-attitude-limit", type=float, default=0.5, help="largest max |theta_0| (rad)")
    s.add_argument("--saturation-limit", type=float, default=0.5, help="largest fraction of samples in saturation")
    s.add_argument("--plot", metavar="DIR", default=None, help="write the CDF figure as a PNG file into DIR")
    s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    s.set_defaults(func=_summary)

    k = cmds.add_parser("pack", help="write a finished campaign's spec and rows into one .npz file (read with "
                                     "numpy alone: summary, rerun, report --campaign)")
    k.add_argument("--store", metavar="DIR", required=True, help="the campaign folder (every run present)")
    k.add_argument("--out", metavar="FILE.npz", required=True, help="the pack to write (atomically)")
    k.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    k.set_defaults(func=_pack)


def _progress_bar():
    """Progress over runs on stderr: (callback(done, total), close()).

    A tqdm bar on a terminal; elsewhere (a log file) one plain line per tenth of the runs.
    """
    from tqdm import tqdm

    state = {}
    if not on_terminal():
        def plain_cb(done, total):
            tenth = (10 * done) // max(total, 1)
            if tenth != state.get("tenth"):
                state["tenth"] = tenth
                print(f"campaign: {done} of {total} runs", file=sys.stderr, flush=True)
        return plain_cb, lambda: None

    def cb(done, total):
        bar = state.get("bar")
        if bar is None:
            bar = state["bar"] = tqdm(total=total, initial=done, unit="run", file=sys.stderr, dynamic_ncols=True)
        else:
            bar.update(done - bar.n)

    def close():
        if "bar" in state:
            state["bar"].close()

    return cb, close


def _one_line(s) -> str:
    parts = [f"{name}: success {100 * d.success:.1f} % (stable {100 * d.stable:.1f} %)" for name, d in s.designs.items()]
    return "; ".join(parts)


def _run(args) -> int:
    from ..studies.campaign import CampaignSpec, run_campaign, summary

    spec = CampaignSpec.create(args.dispersions, args.design, seed=args.seed, runs=args.runs, sensors=args.sensors)
    cb, close = (None, lambda: None) if args.no_progress else _progress_bar()
    try:
        res = run_campaign(spec, args.store, client=args.scheduler, n_workers=args.workers,
                           chunk_size=args.chunk_size, progress=cb)
    finally:
        close()
    s = summary(args.store)
    if args.json:
        print_json({"run": res.to_dict(), "summary": s.to_dict()})
    else:
        print(f"campaign {args.store}: {res.runs} runs x {len(res.designs)} design(s), {res.computed_runs} computed, "
              f"{res.resumed_runs} resumed, {res.wall_s:.1f} s on {res.workers or 'no'} worker(s); " + _one_line(s))
    return 0


def _rerun(args) -> int:
    from ..studies.campaign import open_campaign, rerun, run_row

    study = rerun(args.store, args.run, args.design)
    result = next(iter(study.results.values()))
    row = run_row(result, result.setup)
    cols = open_campaign(args.store).columns()
    at = [k for k, (r, d) in enumerate(zip(cols["run"], cols["design"])) if int(r) == args.run and str(d) == args.design]
    stored = [{c: _plain(v[at[0]]) for c, v in cols.items()}] if at else []
    same = None
    if stored:
        same = all(_same(stored[0][k], v) for k, v in row.items() if k in stored[0])   # older rows: their columns
    files = _figures(study, Path(args.plot)) if args.plot else []
    doc = {"run": args.run, "design": args.design, "metrics": row, "stored": stored[0] if stored else None,
           "identical_to_store": same, "figures": files}
    if args.json:
        print_json(doc)
    else:
        K = result.n_joints
        print(f"run {args.run}, design {args.design}: "
              + ("diverged at t = {:.6g} s: {}".format(row["diverged_at"], row["message"]) if row["diverged"]
                 else f"ran {row['t_end']:g} s"))
        print_table(["metric"] + [f"joint {j + 1}" for j in range(K)],
                    [[stem] + [row[f"{stem}_{j + 1}"] for j in range(K)]
                     for stem in ("ratio_percent", "rms", "saturation_fraction")])
        print(f"max |theta_0| = {row['base_attitude_max']:.6g} rad")
        print("stored row: " + ("not in the store yet" if same is None else "identical" if same else "DIFFERENT"))
        for f in files:
            print(f"wrote {Path(args.plot) / f}")
    return 0 if same is not False else 1


def _plain(v):
    """A numpy scalar of a row as the Python value a Parquet row gives (int, float, bool, str)."""
    return v.item() if hasattr(v, "item") else v


def _pack(args) -> int:
    from ..studies.campaign import CampaignPack, pack

    out = pack(args.store, args.out)
    spec = CampaignPack(out).spec()
    doc = {"pack": str(out), "runs": spec.runs, "designs": list(spec.designs), "seed": spec.seed,
           "bytes": out.stat().st_size}
    if args.json:
        print_json(doc)
    else:
        print(f"wrote {out}: {spec.runs} runs x {len(spec.designs)} design(s), seed {spec.seed}, "
              f"{doc['bytes'] / 1e6:.2f} MB")
    return 0


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _write_pngs(figs: dict, out: Path) -> list[str]:
    import matplotlib.pyplot as plt

    from ..report.writer import atomic_write_bytes, figure_png_bytes

    rendered = {f"{stem}.png": figure_png_bytes(fig) for stem, fig in figs.items()}
    for fig in figs.values():
        plt.close(fig)
    for name, data in rendered.items():
        atomic_write_bytes(out / name, data)
    return sorted(rendered)


def _figures(study, out: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")

    name = study.names[0]
    figs = {"errors": study.plot("errors").figure}
    r = study[name]
    if r.rate_hat.size:
        figs["estimate"] = r.plot("estimate").figure
        figs["rates"] = r.plot("rates").figure
    return _write_pngs(figs, out)


def _summary(args) -> int:
    from ..studies.campaign import summary

    s = summary(args.store, accuracy_percent=args.accuracy, base_attitude_limit=args.base_attitude_limit,
                saturation_limit=args.saturation_limit)
    files = []
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        files = _write_pngs({"campaign_cdf": s.plot().figure}, Path(args.plot))
    if args.json:
        doc = s.to_dict()
        doc["figures"] = files
        print_json(doc)
        return 0
    t = s.thresholds
    print(f"campaign {s.store}: {s.runs_present} of {s.runs} runs present, seed {s.seed}; success = stable, "
          f"max|theta_0| <= {t['base_attitude_limit']:g} rad, saturation <= {t['saturation_limit']:g}, "
          f"worst ratio <= {t['accuracy_percent']:g} %")
    for name, d in s.designs.items():
        print(f"\n{name}: {d.runs} runs, stable {100 * d.stable:.1f} %, within bounds {100 * d.within_bounds:.1f} %, "
              f"success {100 * d.success:.1f} %")
        q = d.quantiles["ratio_percent"]
        if q["joint_1"]:
            print("Table 5 ratio (%) quantiles over the runs that stayed inside the bounds")
            print_table(["quantile"] + [f"joint {j}" for j in range(1, len(q))],
                        [[f"q{lv:g}"] + [q[f"joint_{j}"][i] for j in range(1, len(q))] for i, lv in enumerate(q["q"])])
        if d.worst:
            print("worst runs")
            for w in d.worst:
                print(f"  run {w['run']}: worst ratio {w['worst_ratio_percent']:.4g} %"
                      + (f", diverged at {w['diverged_at']:.4g} s" if w["diverged"] else ""))
        if d.drivers:
            print("rank correlation (Spearman) of each dispersed input with the worst ratio")
            for dr in d.drivers[:8]:
                print(f"  {dr['input']:>26s}  rho = {dr['rho']:+.3f}  p = {dr['p_value']:.3g}")
    for f in files:
        print(f"wrote {Path(args.plot) / f}")
    return 0
