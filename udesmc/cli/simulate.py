"""``udesmc simulate``: run designs on the full free-floating model (Table 5, Figures 4-7).

Each design runs on its own (its nominal model, estimator and wall time). The output ends with one
verdict line per design, by the one verdict rule of udesmc.sim.verdict: stable or unstable (inside
the bounds, error settled, no saturated limit cycle) or diverged at t, and smooth or not (torque at
the limit rarely, torque total variation near the reference torque's). The paper's Table 5 values are
printed beside the run only when the configuration is the paper's (robot, scenario and designs the
embedded defaults, full duration, exact angles).

--sensors NAME|FILE measures the joint angles with a sensor profile (udesmc/data/sensors.toml, or a
file with its keys) instead of the scenario's own [sensors] table; given several times, every design
runs under each profile and a table compares them (largest Table 5 entry, share of samples with some
torque at the limit, largest torque total variation, verdict).
"""

from __future__ import annotations

from pathlib import Path

from ..config.design import KINDS
from ._common import add_common, add_parser, check_output_dir, print_json, print_table, resolve

__all__ = ["register", "run"]

CHOICES = (*KINDS, "all")
FIGURES = {"references": "fig4_references", "errors": "fig5_errors", "estimate": "fig6_estimate", "rates": "fig7_rates"}


def register(sub) -> None:
    p = add_parser(sub, "simulate", "run the closed-loop study of the designs on the full model (Table 5, Figures 4-7)",
                   __doc__.split("\n\n", 1)[1])
    add_common(p, params=True, gains=True, scenario=True, designs=True,
               sensors="the scenario's own [sensors] table (exact angles without one)", sensors_repeat=True)
    p.add_argument("--controller", choices=CHOICES, default="all",
                   help="run only the designs of this kind (default: all designs)")
    p.add_argument("--nominal-b", choices=("paper", "free_floating", "coupled"), default=None,
                   help="override the designs' nominal model with this one (Eq. 9-10; \"coupled\": a full H0, "
                        "beyond the paper)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="run only the first S seconds of the scenario (a whole number of samples)")
    p.add_argument("--plot", metavar="DIR", default=None, help="write the Figures 4-7 equivalents as PNG files into DIR")
    p.set_defaults(func=run)


def _write_figures(study, designs, out: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..util import atomic_write_bytes
    from ..report.writer import figure_png_bytes

    observed = [d.name for d in designs if d.has_estimator]
    which = next((d.name for d in designs if d.kind == "smc-ude"), observed[0] if observed else designs[0].name)
    figs = {stem: study.plot(kind, controller=which).figure for kind, stem in FIGURES.items()}
    rendered = {f"{stem}.png": figure_png_bytes(fig) for stem, fig in figs.items()}   # all in memory first
    for fig in figs.values():
        plt.close(fig)
    for name, data in rendered.items():
        atomic_write_bytes(out / name, data)
    return sorted(rendered)


def _print_sensor_table(names, profiles, studies, verdicts) -> None:
    heads = ["design"] + [(p.name if p is not None else "scenario's") for p in profiles]
    rows = []
    for k in names:
        row = [k]
        for st, vs in zip(studies, verdicts):
            v = vs[k]
            row.append(f"{float(max(st[k].metrics.ratio_percent)):.3g} % / {100 * v.measures['at_limit_share']:.0f} % / "
                       f"{max(v.measures['tv_tau']) / 1e3:.3g} kN m; "
                       + ("passes" if v.passes else v.status + ("" if v.smooth else ", not smooth")))
        rows.append(row)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(heads)]
    print("  ".join(h.ljust(w) for h, w in zip(heads, widths)))
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))


def run(args) -> int:
    import dataclasses

    from ..errors import ConfigError, SimulationDiverged
    from ..config.sensors import load_sensor_profile
    from ..sim.verdict import rule_text
    from ..studies.paper import sensor_label, simulate

    out_dir = check_output_dir(args.plot, "--plot") if args.plot else None
    cfg = resolve(args)
    designs = [d for d in cfg.designs if args.controller in ("all", d.kind)]
    if not designs:
        raise ConfigError("", "--controller", args.controller, "no design of this kind is given")
    if args.nominal_b:
        designs = [dataclasses.replace(d, structure=dataclasses.replace(d.structure, nominal=args.nominal_b,
                                                                        b=None, H0=None)) for d in designs]
    sc = cfg.scenario
    if args.duration is not None and not (sc.sample_time <= args.duration <= sc.duration):
        raise ConfigError("", "--duration", args.duration, f"must be between {sc.sample_time:g} and {sc.duration:g} s")
    profiles = [load_sensor_profile(x) for x in (args.sensors or [])] or [None]
    res = simulate(cfg, designs, profiles, duration=args.duration)
    sc, study = res.scenarios[0], res.study
    names, setup = study.names, study.setup
    summary = study.summary()
    paper, reason = res.paper_table5, res.paper_reason
    if out_dir is not None:
        res = dataclasses.replace(res, figures=tuple(_write_figures(study, designs, out_dir)))
    if args.json:
        print_json(res.to_dict())
    else:
        print(f"robot {cfg.robot.params.name} ({cfg.robot.params.source})")
        print(f"scenario {sc.name} ({sc.source}), {res.duration:g} s at T_s = {sc.sample_time:g} s")
        print(f"joint angles measured by {sensor_label(profiles[0], sc)}")
        for d in designs:
            b = study[d.name].setup.b
            print(f"  design {d.name} ({d.kind}, {d.source}): nominal {d.structure.nominal}, hold {d.structure.hold}, "
                  f"torque {d.structure.torque}, b " + ", ".join(f"{v:.4g}" for v in b))
        head = "this run, then the paper" if paper else "this run"
        print(f"\nTable 5: 100 max|e_i| / A_i (%) - {head}")
        rows = []
        for k in names:
            rows.append([k] + [float(v) for v in summary[k]["ratio_percent"]])
            if k in paper:
                rows.append([f"{k} (paper)"] + list(paper[k]))
        print_table(["design"] + [f"joint {i + 1}" for i in range(setup.n_joints)], rows, fmt="{:>12.3f}")
        if reason:
            print(f"(the paper's Table 5 values are not shown: {reason})")
        print("\nRMS error (rad), largest fraction of samples in saturation")
        print_table(["design", "max RMS", "saturation"],
                    [[k, float(summary[k]["rms"].max()), float(summary[k]["saturation_fraction"].max())]
                     for k in names])
        for f in res.figures:
            print(f"wrote {out_dir / f}")
        if len(profiles) > 1:
            print("\nUnder each sensor profile: largest Table 5 entry / samples with some torque at the limit / "
                  "largest torque total variation; verdict")
            _print_sensor_table(names, profiles, res.studies, res.verdicts)
        print(f"\nverdict rule ({rule_text()})")
        for p, s_p, vs in zip(profiles, res.scenarios, res.verdicts):
            if len(profiles) > 1:
                print(f"under {sensor_label(p, s_p)}:")
            for k in names:
                print(vs[k].line())
    diverged = [(k, study[k]) for k in names if study[k].diverged]
    if diverged:
        k, r = diverged[0]
        raise SimulationDiverged(r.diverged, time=float(r.t[-1]), state=r.x[-1], partial=study)
    return 0
