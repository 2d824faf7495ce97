"""``udesmc simulate``: the paper's study (Table 5, Figures 4-7) on the full free-floating model."""

from __future__ import annotations

from pathlib import Path

from ._common import add_common, print_json, print_table

__all__ = ["register", "run"]

CHOICES = ("smc", "pd-ude", "smc-ude", "all")
FIGURES = {"references": "fig4_references", "errors": "fig5_errors", "estimate": "fig6_estimate", "rates": "fig7_rates"}


def register(sub) -> None:
    p = sub.add_parser("simulate", help="run the paper's closed-loop study on the full model (Table 5, Figures 4-7)")
    add_common(p, params=True, gains=True, scenario=True)
    p.add_argument("--controller", choices=CHOICES, default="all",
                   help="which controller(s) to run (default: all three, batched)")
    p.add_argument("--nominal-b", choices=("paper", "free_floating", "coupled"), default=None,
                   help="how b_ii is computed (Eq. 9-10; \"coupled\": a full H0, beyond the paper); default: the scenario's choice")
    p.add_argument("--plot", metavar="DIR", default=None, help="write the Figures 4-7 equivalents as PNG files into DIR")
    p.set_defaults(func=run)


def _write_figures(study, out: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..report.writer import atomic_write_bytes, figure_png_bytes

    which = "smc-ude" if "smc-ude" in study.names else study.names[0]
    figs = {}
    for kind, stem in FIGURES.items():
        figs[stem] = study.plot(kind, controller=which)
    rendered = {f"{stem}.png": figure_png_bytes(fig) for stem, fig in figs.items()}   # all in memory first
    for fig in figs.values():
        plt.close(fig)
    for name, data in rendered.items():
        atomic_write_bytes(out / name, data)
    return sorted(rendered)


def run(args) -> int:
    from ..config import load_gains, load_scenario
    from ..errors import SimulationDiverged
    from ..model import load
    from ..sim.engine import CONTROLLER_NAMES
    from ..sim.scenario import prepare
    from ..studies.paper import PAPER_TABLE5, paper_study

    robot = load(args.params)
    gains = load_gains(args.gains)
    scenario = load_scenario(args.scenario)
    setup = prepare(scenario, robot, nominal_b=args.nominal_b)
    names = CONTROLLER_NAMES if args.controller == "all" else (args.controller,)
    study = paper_study(setup, gains, names)
    summary = study.summary()
    files = _write_figures(study, Path(args.plot)) if args.plot else []
    doc = {"scenario": scenario.source, "nominal_b": setup.nominal.method, "b": setup.b,
           "sample_time": scenario.sample_time, "duration": scenario.duration, "wall_s": study.wall_s,
           "controllers": summary, "paper_table5": {k: PAPER_TABLE5[k] for k in names}, "figures": files}
    if args.json:
        print_json(doc)
    else:
        print(f"scenario {scenario.name} ({scenario.source}), {scenario.duration:g} s at T_s = {scenario.sample_time:g} s, "
              f"b from {setup.nominal.method}: " + ", ".join(f"{v:.4g}" for v in setup.b))
        print("\nTable 5: 100 max|e_i| / A_i (%) - this run, then the paper")
        rows = []
        for k in names:
            rows.append([f"{k}"] + [float(v) for v in summary[k]["ratio_percent"]])
            rows.append([f"{k} (paper)"] + list(PAPER_TABLE5[k]))
        print_table(["controller"] + [f"joint {i + 1}" for i in range(setup.n_joints)], rows, fmt="{:>12.3f}")
        print("\nRMS error (rad), largest fraction of samples in saturation, wall time (s)")
        print_table(["controller", "max RMS", "saturation", "wall_s"],
                    [[k, float(summary[k]["rms"].max()), float(summary[k]["saturation_fraction"].max()),
                      float(summary[k]["wall_s"])] for k in names])
        for f in files:
            print(f"wrote {Path(args.plot) / f}")
    diverged = [(k, study[k]) for k in names if study[k].diverged]
    if diverged:
        k, r = diverged[0]
        raise SimulationDiverged(r.diverged, time=float(r.t[-1]), state=r.x[-1], partial=study)
    return 0
