"""Report section "tracking": the paper's simulation study on the full free-floating model.

Table 5 reproduced beside the paper's, the equivalents of Figures 4-7, the other
measures, what the linear analysis predicts against what the nonlinear runs show,
an honest verdict on the paper's claim, and a separately labelled run with a nominal b
and gains from the design tools of :mod:`udesmc.linear` on the same scenario.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .writer import Section, figure_ref

__all__ = ["build"]

NAME = "tracking"
LABEL = {"smc": "1. SMC", "pd-ude": "2. PD + UDE", "smc-ude": "3. SMC + UDE"}


def _table(headers, rows) -> str:
    out = "| " + " | ".join(headers) + " |\n|" + "---|" * len(headers) + "\n"
    for r in rows:
        out += "| " + " | ".join(r) + " |\n"
    return out


def _f(v, fmt="{:.2f}") -> str:
    if isinstance(v, complex) or isinstance(v, np.complexfloating):
        return f"{v.real:.3g}{'+' if v.imag >= 0 else '-'}{abs(v.imag):.3g}j" if abs(v.imag) > 1e-9 else f"{v.real:.3g}"
    return fmt.format(v)


def _table5_rows(table5: dict, paper: dict, K: int):
    rows = []
    for k, v in table5.items():
        rows.append([f"{LABEL.get(k, k)} (this run)"] + [_f(x) for x in v])
        if k in paper:
            rows.append([f"{LABEL.get(k, k)} (paper)"] + [_f(x) for x in paper[k]])
    return rows


def _beats(table5: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per joint: does SMC + UDE beat both baselines; its ratio to the better baseline."""
    c3 = np.asarray(table5["smc-ude"])
    best = np.minimum(np.asarray(table5["smc"]), np.asarray(table5["pd-ude"]))
    return c3 < best, c3 / best


def _ratio_figure(study, comp, setup):
    import matplotlib.pyplot as plt

    K = setup.n_joints
    fig, ax = plt.subplots(figsize=(8, 4.2))
    x = np.arange(1, K + 1)
    for off, name, color in ((-0.2, "pd-ude", "C1"), (0.2, "smc-ude", "C2")):
        c = comp[name]
        lo, hi = c.stable_r_sampled[:, 0], c.stable_r_sampled[:, 1]
        ax.vlines(x + off, lo, hi, color=color, lw=6, alpha=0.35, label=f"{LABEL[name]}: stable r at T_s (linear)")
        ax.vlines(x + off, c.r_min, c.r_max, color=color, lw=2.0, label=f"{LABEL[name]}: r along the run")
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xlabel("joint")
    ax.set_ylabel("r = b_true / b_nominal (-)")
    ax.set_title("Input-gain mismatch along the run against the stable range the linear analysis gives")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def build(ctx) -> Section:
    from ..errors import DesignError
    from ..sim.decoupled import decoupled_setup
    from ..sim.engine import paper_controllers, run
    from ..sim.scenario import prepare
    from ..sim.study import (PAPER_TABLE5, gain_spread, linear_comparison, paper_study, sound_design_study,
                             torque_limit_bound)

    sc, gains = ctx.scenario, ctx.gains
    method = sc.controller.nominal_b
    setup = prepare(sc, ctx.robot, nominal=ctx.nominal[method])
    K = setup.n_joints
    joints = [f"joint {i + 1}" for i in range(K)]
    study = paper_study(setup, gains)
    t5 = study.table5()
    comp = linear_comparison(study, gains)
    other = "free_floating" if method == "paper" else "paper"
    study_other = paper_study(prepare(sc, ctx.robot, nominal=ctx.nominal[other]), gains)
    dec = paper_study(decoupled_setup(setup), gains)
    dec_comp = linear_comparison(dec, gains)
    off = prepare(sc, ctx.robot, nominal=ctx.nominal[method], perturbation=False)
    t_mom = min(2.0, sc.duration)
    mom = run(off, paper_controllers(gains, off.b, sc.sample_time), duration=t_mom, keep_going=True)
    try:
        sound = sound_design_study(setup)
        sound_err = None
    except DesignError as exc:
        sound, sound_err = None, str(exc)

    data = {"scenario": sc.source, "nominal_b": method, "b": setup.b, "paper_table5": PAPER_TABLE5,
            "table5": t5, "summary": study.summary(), "wall_s": study.wall_s,
            "table5_other_b": {"nominal_b": other, "b": study_other.setup.b, "table5": study_other.table5()},
            "table5_decoupled": dec.table5(),
            "linear_comparison": {k: v.as_dict() for k, v in comp.items()},
            "linear_comparison_decoupled": {k: v.as_dict() for k, v in dec_comp.items()},
            "momentum_drift_without_eq40": {k: mom[k].metrics.momentum_drift for k in mom},
            "momentum_drift_with_eq40": {k: study[k].metrics.momentum_drift for k in study}}
    figures = {"fig4_references": study.plot("references"), "fig5_errors": study.plot("errors"),
               "fig6_estimate": study.plot("estimate", controller="smc-ude"),
               "fig7_rates": study.plot("rates", controller="smc-ude"),
               "r_against_stable_range": _ratio_figure(study, comp, setup),
               "decoupled_errors": dec.plot_errors("Tracking errors, printed gains on their own decoupled model "
                                                   "(r = 1)")}

    md = []
    md.append(f"The paper's simulation study run on the full nonlinear free-floating model "
              f"(`{sc.source.split('/')[-1]}`): true plant with link masses x{sc.plant.link_mass_scale:g} and "
              f"inertias x{sc.plant.link_inertia_scale:g}, |tau| <= {sc.actuator.saturation:g} N m, load torque "
              f"{sc.actuator.load_torque[0]:g} N m per joint, the term of Eq. (40), references stopping at "
              f"{sc.reference.stop_time:g} s, {sc.duration:g} s in all at T_s = {sc.sample_time:g} s, plant at rest "
              f"at q = 0, estimators fed the {sc.controller.estimator_torque} torque, anti-windup "
              f"{'on' if sc.controller.anti_windup else 'off'}. Gains of Tables 2-4; b_ii from Eq. (9)-(10) "
              f"(\"{method}\"): " + ", ".join(f"{v:.4g}" for v in setup.b) + " 1/(kg m^2). "
              f"The three controllers ran batched in {study.wall_s:.2f} s.")
    md.append("\n## Table 5: 100 max|e_i| / A_i (%)\n")
    md.append(_table(["controller"] + joints, _table5_rows(t5, PAPER_TABLE5, K)))
    md.append(f"![Figure 4: references]({figure_ref(NAME, 'fig4_references')})\n")
    md.append(f"![Figure 5: tracking errors]({figure_ref(NAME, 'fig5_errors')})\n")
    md.append(f"![Figure 6: UDE estimate against the true d of Eq. (8), SMC + UDE]({figure_ref(NAME, 'fig6_estimate')})\n")
    md.append(f"![Figure 7: observed against true joint rates, SMC + UDE]({figure_ref(NAME, 'fig7_rates')})\n")
    md.append("The true d of Figure 6 is Eq. (8) evaluated on the TRUE plant: d = theta_ddot - b tau, with theta_ddot "
              "from the true forward dynamics (load torque and Eq. 40 included) under the torque held over the sample "
              "and tau the torque the UDE is given.\n")

    md.append("\n## Other measures\n")
    rows = []
    for k, s in study.summary().items():
        rows.append([LABEL[k], _f(float(np.max(s["rms"])), "{:.4g}"), _f(float(np.max(s["tv_tau"])), "{:.4g}"),
                     _f(float(np.max(s["saturation_fraction"])), "{:.3f}"), _f(s["base_attitude_max"], "{:.3g}"),
                     "diverged" if s["diverged"] else "no"])
    md.append(_table(["controller", "max RMS error (rad)", "max total variation of tau (N m)",
                      "max fraction of time saturated", "max base attitude (rad)", "left the bounds"], rows))
    drift_off = max(float(np.max(mom[k].metrics.momentum_drift)) for k in mom)
    drift_on = max(float(np.max(study[k].metrics.momentum_drift)) for k in study)
    md.append(f"\nMomentum: joint torques and the load torque are internal, so with Eq. (40) switched off the "
              f"robot's total linear and angular momentum stay at zero to integration accuracy (largest drift "
              f"{drift_off:.2g} over {t_mom:g} s). Eq. (40) "
              f"is added directly to the joint accelerations, not produced by any internal force pair, so it moves "
              f"the momentum (largest drift {drift_on:.3g} kg m/s or kg m^2/s in the run above).\n")

    beats, factor = _beats(t5)
    md.append("\n## Does SMC + UDE beat the baselines? (honest verdict)\n")
    if beats.all():
        md.append("Yes, on every joint, as Table 5 claims.\n")
    else:
        md.append(f"No. SMC + UDE beats both baselines on {int(beats.sum())} of {K} joints; per joint its ratio is "
                  + ", ".join(f"{f:.3g}x" for f in factor) + " that of the better baseline (above 1 is worse). "
                  "Against the paper's own SMC + UDE figures it is "
                  + ", ".join(f"{a / p:.3g}x" for a, p in zip(t5["smc-ude"], PAPER_TABLE5["smc-ude"])) + ".\n")
    bound = torque_limit_bound(setup)
    data["torque_limit_bound"] = bound.as_dict()
    below = [k for k, v in PAPER_TABLE5.items() if max(v) < bound.bound_percent]
    md.append(f"\n**What the torque limit allows at all.** Whatever the controller, |tau_i| <= {setup.saturation:g} N m "
              "bounds the acceleration of every combination z = u^T theta of the joints; starting from rest against "
              "references that start with a non-zero rate and stop abruptly, the smallest achievable max |z - z_d| is "
              "a linear programme (`udesmc.sim.study.torque_limit_bound`). With the true plant's inertia taken along "
              "the references (a first-order estimate: valid while the errors stay small), no controller can make "
              f"every entry of a Table 5 row smaller than **{bound.bound_percent:.2f} %** on this robot (direction u = "
              + ", ".join(f"{x:.2f}" for x in bound.direction) + "). "
              + ("The paper's rows for " + ", ".join(LABEL[k] for k in below) + " (largest entries "
                 + ", ".join(f"{max(PAPER_TABLE5[k]):.2f} %" for k in below) + ") lie below it: with this robot's "
                 "parameters (the paper's, from its reference 20, are not public; `udesmc/data/dual_arm.toml` "
                 "documents the choice made here) those figures are out of reach for any controller, so the "
                 "comparison can only be about the ranking and the stability, not the values.\n"
                 if below else "Every row of the paper's Table 5 is above it.\n"))
    unstable = [k for k, c in comp.items() if not c.inside.all()]
    md.append("\n### Why, in terms of the linear analysis\n")
    rows = []
    for k, c in comp.items():
        for j in range(K):
            rows.append([LABEL[k], str(j + 1), f"{c.r_min[j]:.3g} - {c.r_max[j]:.3g}",
                         f"{c.stable_r_sampled[j, 0]:.3g} - {c.stable_r_sampled[j, 1]:.3g}",
                         _f(c.predicted_dominant[j]), _f(c.predicted_dominant_r[j]),
                         "yes" if c.inside[j] else "NO"])
    md.append("Each joint's linear loop as implemented (observer, UDE fed by the observer's rate, switching term "
              "linearised, k sgn(s) ~ eta0 s; `udesmc.linear`) is stable only for r = b_true / b_nominal inside a "
              "range. Along the run, b_true is the diagonal of H*(q)^-1 of the true plant (the joint's acceleration "
              "per unit torque with the base and the other joints free):\n")
    md.append(_table(["controller", "joint", "r along the run", "stable r at T_s", "dominant eigenvalue at r = 1 (1/s)",
                      "dominant eigenvalue at the run's mean r (1/s)", "inside"], rows))
    md.append(f"![r along the run against the stable range]({figure_ref(NAME, 'r_against_stable_range')})\n")
    if unstable:
        summ = study.summary()
        sat = {k: float(np.max(summ[k]["saturation_fraction"])) for k in unstable}
        div = [k for k in unstable if summ[k]["diverged"]]
        held = [k for k in unstable if not summ[k]["diverged"]]
        b_word = ("(the diagonal of the joint block of H, which is the inertia a joint meets with the base and the "
                  "other joints LOCKED) " if method == "paper" else "")
        md.append(f"With this choice of b {b_word}the free-floating robot's true gain is "
                  f"{min(float(comp[k].r_min.min()) for k in unstable):.3g} to "
                  f"{max(float(comp[k].r_max.max()) for k in unstable):.3g} times the nominal one. For "
                  + " and ".join(LABEL[k] for k in unstable) + " that lies outside the stable range, and the linear "
                  "analysis predicts eigenvalues in the right half-plane at the run's mean r on "
                  + ", ".join(f"{int(np.sum(np.real(comp[k].predicted_dominant_r) > 0))} of {K} joints ({LABEL[k]})"
                              for k in unstable) + " (table). The nonlinear runs "
                  "agree: " + "; ".join(f"{LABEL[k]} is saturated {100 * sat[k]:.0f} % of the time" for k in unstable)
                  + (". " + " and ".join(LABEL[k] for k in held) + " stay inside the state bounds only because the "
                     "torque limit caps the growth (a limit cycle at the limit)" if held else "")
                  + (". " + " and ".join(LABEL[k] for k in div) + " left the bounds" if div else "") + ".")
        stable_ctrl = [k for k in comp if k not in unstable]
        if stable_ctrl:
            best = min(t5, key=lambda k: float(np.max(t5[k])))
            md.append(" " + " and ".join(LABEL[k] for k in stable_ctrl) + " stay" + ("s" if len(stable_ctrl) == 1 else "")
                      + " inside the stable range (the SMC baseline has no UDE and uses the true rates; its sampled "
                      f"loop tolerates r up to {float(np.min(comp['smc'].stable_r_sampled[:, 1])) if 'smc' in comp else float('nan'):.3g}). "
                      f"The best of the three here by the largest entry is {LABEL[best]}.\n")
        else:
            md.append("\n")
    md.append(f"\nThe other b of Eq. (9)-(10) (\"{other}\", b = " + ", ".join(f"{v:.4g}" for v in study_other.setup.b)
              + "):\n")
    md.append(_table(["controller"] + joints, [[LABEL[k]] + [_f(x) for x in v] for k, v in study_other.table5().items()]))

    md.append("\n### The printed gains on their own model (no coupling, r = 1)\n")
    md.append("The same runs with the controllers' own decoupled model as the plant (Eq. 10: theta_ddot = b (tau + "
              "load) + Eq. 40, exactly the b the controllers use) separate what the printed gains give from what the "
              "robot adds:\n")
    md.append(_table(["controller"] + joints, [[LABEL[k]] + [_f(x) for x in v] for k, v in dec.table5().items()]))
    md.append(f"![errors on the decoupled model]({figure_ref(NAME, 'decoupled_errors')})\n")
    v0 = float(np.max(np.abs(setup.reference(np.array([0.0]))[1])))
    v_stop = float(np.max(np.abs(setup.reference(np.array([np.nextafter(sc.reference.stop_time, 0.0)]))[1])))
    lam = np.asarray(gains.smc_ude.lam)
    eta0 = np.asarray(gains.smc_ude.eta0)
    tpk = np.log(lam / eta0) / (lam - eta0)
    peak = v0 / (lam - eta0) * (np.exp(-eta0 * tpk) - np.exp(-lam * tpk))
    md.append(f"Even here SMC + UDE does not reach the paper's figures. The plant starts at rest while the sine "
              f"references start with the rate A w = {v0:.3g} rad/s. Linearised about the sliding surface, the SMC "
              f"+ UDE error obeys (s + lambda)(s + eta0) e = 0; from e(0) = 0, e'(0) = -A w its peak is A w / "
              f"(lambda - eta0) (e^(-eta0 t*) - e^(-lambda t*)), that is " + ", ".join(f"{100 * p / 0.2:.3g} %" for p in peak)
              + " of A for joints 1-6 (without saturation; the saturated start makes it larger), and it then decays "
              f"with the slow pole -eta0 = -{eta0[0]:g} 1/s (time constant {1 / eta0[0]:g} s): the position is "
              "barely regulated. The measured decay after the stop against the prediction (where the loop is stable):\n")
    rows = []
    for k, c in dec_comp.items():
        rows.append([LABEL[k], ", ".join(f"{x:.3g}" for x in c.measured_decay),
                     ", ".join(_f(x) for x in c.predicted_dominant),
                     ", ".join(f"{x:.2g}" for x in c.fit_residual)])
    md.append(_table(["controller (decoupled model)", "measured decay of e' after the stop (1/s)",
                      "predicted dominant eigenvalue (1/s)", "fit residual"], rows))
    rows = []
    for k, c in comp.items():
        rows.append([LABEL[k], ", ".join(f"{x:.3g}" for x in c.measured_decay),
                     ", ".join(f"{x:.2g}" for x in c.fit_residual)])
    md.append("\nOn the full model the same fit (a large residual means the error is not one decaying exponential "
              "- it oscillates at the torque limit):\n")
    md.append(_table(["controller (full model)", "measured decay (1/s)", "fit residual"], rows))

    md.append("\n## Separate run: a sound design on the same scenario (NOT the paper's gains)\n")
    if sound is None:
        md.append(f"The design tools found no design: {sound_err}\n")
        data["sound_design"] = {"error": sound_err}
    else:
        d = sound.design
        st5 = sound.study.table5()["smc-ude"]
        data["sound_design"] = {"design": d.to_dict(), "table5": st5, "summary": sound.study.summary()}
        figures["sound_design_errors"] = sound.study.plot_errors("Tracking errors of the sound design "
                                                                 "(NOT the paper's gains), same scenario")
        md.append("`udesmc.linear.robustness.propose_design` chose a nominal b and SMC + UDE gains from the NOMINAL "
                  "robot (checked also on the +20 % plant the scenario states), with every eigenvalue of the coupled "
                  "six-joint loop (true input matrix H*(q)^-1 along the references) left of "
                  f"-{d.required_margin:g} 1/s, continuous and sampled. It never saw a simulation. b = "
                  + ", ".join(f"{v:.4g}" for v in d.b) + f" ({d.b_scale:g} x mean diag H*^-1), lambda = {d.lam[0]:g}, "
                  f"eta0 = {d.eta0[0]:g}, t_f = {d.tf[0]:.4g} s, estimator poles "
                  + ", ".join(_f(p) for p in d.estimator_poles) + f"; coupled margin {d.margin:.3g} 1/s "
                  f"(sampled {d.sampled_margin:.3g} 1/s).\n")
        md.append(_table(["run"] + joints, [["sound design"] + [_f(x) for x in st5],
                                            ["SMC + UDE, printed gains"] + [_f(x) for x in t5["smc-ude"]],
                                            ["SMC + UDE (paper)"] + [_f(x) for x in PAPER_TABLE5["smc-ude"]]]))
        md.append(f"![errors of the sound design]({figure_ref(NAME, 'sound_design_errors')})\n")
        better = np.asarray(st5) < np.asarray(PAPER_TABLE5["smc-ude"])
        angles = setup.reference(np.linspace(0.0, min(sc.reference.stop_time, sc.duration), 21))[0]
        spread = gain_spread(ctx.robot, angles)
        data["sound_design"]["gain_spread"] = spread
        sat = float(np.max(sound.study.summary()["smc-ude"]["saturation_fraction"]))
        md.append(f"The goal set for this run, beating the paper's Table 5, is out of reach on this robot for the "
                  f"row as a whole: no controller can bring the row's largest entry below {bound.bound_percent:.2f} % "
                  f"(above), while the paper's largest SMC + UDE entry is {max(PAPER_TABLE5['smc-ude']):.2f} %. ")
        md.append(f"The design is stable on the full model (largest fraction of time saturated {sat:.3f}) and "
                  f"beats the printed gains on {int((np.asarray(st5) < np.asarray(t5['smc-ude'])).sum())} of {K} "
                  f"joints, but it beats the paper's Table 5 on {int(better.sum())} of {K}. Why the goal is not "
                  "reached with this controller structure: a per-joint b cannot match a coupled input matrix. The "
                  "eigenvalues of H*(q)^-1 diag(1/b) spread over "
                  f"{d.gain_ratio_range[0]:.3g} - {d.gain_ratio_range[1]:.3g} (a factor "
                  f"{d.gain_ratio_range[1] / d.gain_ratio_range[0]:.3g} with the +20 % plant; on the nominal robot "
                  f"{spread['spread_mean_diag']:.3g} with b = mean diag H*^-1 and still {spread['spread_best']:.3g} "
                  "with the best diagonal b: the two arms are coupled through the light base). The UDE converges in each direction at about "
                  f"r / t_f: stability at T_s = {sc.sample_time:g} s bounds r_max / t_f, so the slowest direction "
                  "(arms swinging together, base counter-rotating) is compensated slowly and the coupled loop's "
                  f"margin is only {d.margin:.3g} 1/s. The largest errors are on joints "
                  + " and ".join(str(j + 1) for j in np.argsort(st5)[-2:][::-1]) + "; at the stop the reference "
                  f"rate jumps by up to {v_stop:.3g} rad/s, a peak the torque limit does not let any controller "
                  "avoid entirely.\n")
    data["figures"] = sorted(figures)
    return Section(name=NAME, title="Tracking on the full free-floating model (Table 5, Figures 4-7)",
                   markdown="\n".join(md), figures=figures, data=data)
