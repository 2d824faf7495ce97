"""Reproduce the paper's Table 5 and Figures 4-7 through udesmc; prints ONE JSON line.

Runs the three controllers with the printed gains (Tables 2-4) on the scenario's true
plant (default: the paper's study), repeats the run with the RK4 step halved (two
substeps per sample) to show the figures are converged in the step, and optionally writes
the Figures 4-7 equivalents as PNG files. A separate, labelled run uses a nominal b and
SMC + UDE gains from the design tools of udesmc.linear on the same scenario.

    python analysis/paper_table5.py [--scenario FILE] [--out DIR] [--quick]

``--quick`` runs the first 2 s only (used by the test suite; not Table 5 itself).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

FIGURES = {"references": "fig4_references", "errors": "fig5_errors", "estimate": "fig6_estimate",
           "rates": "fig7_rates"}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=None, help="scenario TOML file (default: the paper's study)")
    ap.add_argument("--out", default=None, help="write Figures 4-7 as PNG files into this folder")
    ap.add_argument("--quick", action="store_true", help="first 2 s only")
    args = ap.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from udesmc.config import load_gains, load_scenario
    from udesmc.model import load
    from udesmc.report.writer import atomic_write_bytes, figure_png_bytes
    from udesmc.sim import prepare
    from udesmc.studies.bound import lower_bound
    from udesmc.studies.paper import PAPER_TABLE5, paper_study
    from udesmc.studies.sound import sound_design_study

    sc = load_scenario(args.scenario)
    if args.quick:
        sc = dataclasses.replace(sc, duration=min(2.0, sc.duration))
    setup = prepare(sc, load())
    gains = load_gains()
    study = paper_study(setup, gains)
    halved = paper_study(setup, gains, substeps=2 * sc.substeps)
    t5 = study.table5()
    rel = {k: float(np.max(np.abs(halved[k].metrics.ratio_percent / t5[k] - 1.0))) for k in t5}
    # separate runs beyond the paper: designed nominal model and gains, same scenario
    sounds = {nom: sound_design_study(setup, nominal=nom) for nom in ("coupled", "diagonal")}
    sound = sounds["coupled"]
    s5 = sound.study.table5()["smc-ude"]
    bound = lower_bound(setup, "whole", "rest")          # no controller with |tau| <= limit does better
    files = []
    if args.out:
        out = Path(args.out)
        figs = {stem: study.plot(kind, controller="smc-ude").figure for kind, stem in FIGURES.items()}
        figs["sound_design_errors"] = sound.study.plot("errors").figure
        rendered = {f"{stem}.png": figure_png_bytes(fig) for stem, fig in figs.items()}
        for fig in figs.values():
            plt.close(fig)
        for name, data in rendered.items():
            atomic_write_bytes(out / name, data)
            files.append(str(out / name))
    doc = {"script": "paper_table5", "quick": bool(args.quick), "scenario": sc.source, "duration_s": sc.duration,
           "nominal_b": setup.nominal.method, "b": setup.b.tolist(),
           "table5_percent": {k: v.tolist() for k, v in t5.items()}, "paper_table5_percent": PAPER_TABLE5,
           "ratio_to_paper": {k: (t5[k] / np.asarray(PAPER_TABLE5[k])).tolist() for k in t5},
           "saturation_fraction_max": {k: float(study[k].metrics.saturation_fraction.max()) for k in t5},
           "diverged": {k: study[k].diverged for k in t5},
           "step_halving_max_relative_change": rel, "step_halving_below_1_percent": bool(max(rel.values()) < 0.01),
           "sound_designs": {nom: {"label": "beyond the paper, NOT its gains or nominal model: "
                                            + sd.design.label() + " from udesmc.linear.search.propose_design, "
                                            "same scenario",
                                   "nominal": sd.design.nominal, "hold": sd.design.hold,
                                   "b": sd.design.b.tolist(), "lam": sd.design.lam.tolist(),
                                   "eta0": sd.design.eta0.tolist(), "tf": sd.design.tf.tolist(),
                                   "coupled_margin_per_s": sd.design.margin,
                                   "predicted_steady_state_percent": (100 * sd.design.predicted_ratio).tolist(),
                                   "table5_percent": sd.study.table5()["smc-ude"].tolist(),
                                   "at_torque_limit_fraction": sd.at_limit_fraction,
                                   "beats_paper": (sd.study.table5()["smc-ude"]
                                                   < np.asarray(PAPER_TABLE5["smc-ude"])).tolist()}
                             for nom, sd in sounds.items()},
           "torque_limit_bound_percent": bound.row_percent,
           "torque_limit_bound_assumptions": {"window_s": list(bound.window_s), "initial_state": bound.initial_state,
                                              "set_time_s": bound.set_time_s, "grid_step_s": bound.grid_step_s},
           "torque_limit_bound_per_joint_percent": bound.per_joint_percent.tolist(),
           "torque_limit_bound_per_joint_resolved": bound.per_joint_resolved.tolist(),
           "wall_s": study.wall_s, "figures": files}
    print(json.dumps(doc))
    return doc


if __name__ == "__main__":
    main()
