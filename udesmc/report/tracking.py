"""Report section "tracking": the paper's simulation study on the full free-floating model.

Table 5 reproduced beside the paper's, the equivalents of Figures 4-7, the other
measures, what the linear analysis predicts against what the nonlinear runs show,
an honest verdict on the paper's claim, and a separately labelled run with a nominal b
and gains from the design tools of :mod:`udesmc.linear` on the same scenario.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model.summary import display_source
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
    from ..studies.bound import torque_limit_bound
    from ..studies.paper import PAPER_TABLE5, linear_comparison, paper_study
    from ..studies.sound import gain_spread, sound_design_study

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
    sounds, sound_errs = {}, {}
    for nom in ("coupled", "diagonal"):
        try:
            sounds[nom] = sound_design_study(setup, nominal=nom)
        except DesignError as exc:
            sound_errs[nom] = str(exc)

    data = {"scenario": display_source(sc.source), "nominal_b": method, "b": setup.b, "paper_table5": PAPER_TABLE5,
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
              "a linear programme (`udesmc.studies.bound.torque_limit_bound`). The programme and the step from the "
              "combination to the joints (|u^T e| <= ||u||_1 max_i |e_i|) are exact; with the true plant's inertia "
              "and velocity terms taken along the references (a first-order estimate: valid while the errors stay "
              "small) and the term of Eq. (40) at its worst case (it changes sign every 0.05 rad of error), no "
              f"controller can make every entry of a Table 5 row smaller than **{bound.bound_percent:.2f} %** on this "
              "robot (direction u = " + ", ".join(f"{x:.2f}" for x in bound.direction) + f", worst error at "
              f"t = {bound.worst_time:.3g} s). It bounds the row, not the single entries: each joint alone could be "
              f"held below {float(np.nanmax(bound.per_joint_percent)):.2g} % (the same programme for u = that "
              "joint's unit vector). "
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

    _sound_section(md, data, figures, sounds, sound_errs, t5, bound, setup, ctx, v_stop, gain_spread)
    data["figures"] = sorted(figures)
    return Section(name=NAME, title="Tracking on the full free-floating model (Table 5, Figures 4-7)",
                   markdown="\n".join(md), figures=figures, data=data)


def _main_sound(sounds: dict) -> str | None:
    """The report's sound design: the coupled one when its largest Table 5 entry is clearly (10 %) lower."""
    if not sounds:
        return None
    worst = {k: float(np.max(v.study.table5()["smc-ude"])) if v.result.diverged is None else np.inf
             for k, v in sounds.items()}
    if "coupled" in worst and "diagonal" in worst:
        return "coupled" if worst["coupled"] < 0.9 * worst["diagonal"] else "diagonal"
    return next(iter(worst))


def _sound_section(md, data, figures, sounds, errs, t5, bound, setup, ctx, v_stop, gain_spread):
    """The separately labelled sound designs (beyond the paper) on the same scenario."""
    from ..studies.paper import PAPER_TABLE5

    sc = setup.scenario
    K = setup.n_joints
    joints = [f"joint {i + 1}" for i in range(K)]
    paper = np.asarray(PAPER_TABLE5["smc-ude"])
    md.append("\n## Separate runs: sound designs on the same scenario (beyond the paper: NOT the paper's gains, "
              "NOT its nominal model)\n")
    data["sound_design"] = {k: {"error": e} for k, e in errs.items()}
    main = _main_sound(sounds)
    if main is None:
        md.append("The design tools found no design: " + "; ".join(f"{k}: {e}" for k, e in errs.items()) + "\n")
        return
    name = {"coupled": "coupled design", "diagonal": "diagonal design"}
    for k, sd in sounds.items():
        d = sd.design
        data["sound_design"][k] = {"design": d.to_dict(), "table5": sd.study.table5()["smc-ude"],
                                   "summary": sd.study.summary(), "screening": sd.screening,
                                   "at_limit_fraction": sd.at_limit_fraction, "windows": sd.window_ratios(),
                                   "torque_limit": sd.torque_limit}
    data["sound_design"]["main"] = main
    sd = sounds[main]
    figures["sound_design_errors"] = sd.study.plot_errors(f"Tracking errors of the {name[main]} "
                                                          "(NOT the paper's gains or model), same scenario")
    if "coupled" in sounds:
        c = sounds["coupled"].design
        md.append("**Coupled design.** Eq. (9)'s H0 kept as a constant FULL matrix, the mean of H*(q) of the NOMINAL "
                  "robot along the references (`nominal_b = \"coupled\"`, `udesmc.model.nominal`); the controller "
                  "applies tau = H0 (u_d + v) instead of (u_d + v) / b_ii and each joint's observer and UDE take the "
                  "commanded acceleration a = H0^-1 tau_used with unit input gain. The joints then see "
                  f"H*(q)^-1 H0, whose eigenvalues (the effective gains r) lie in {c.gain_ratio_range[0]:.3g} - "
                  f"{c.gain_ratio_range[1]:.3g} over the nominal and the +20 % robot, instead of a spread over two "
                  "decades with any diagonal b. Clipping tau = H0 a joint by joint would give the light distal "
                  "joints the full limit and throw them, so the controller allocates the torque under the limit: "
                  "when a commanded torque exceeds it, it applies the torque within |tau_i| <= "
                  f"{setup.saturation:g} N m whose nominal acceleration H0^-1 tau is closest to a (bounded least "
                  "squares). The estimator may use a first-order hold on theta (the update to k + 1 completed when "
                  "theta_{k+1} is measured), which removes the half-sample lag of the paper's zero-order hold. "
                  f"`propose_design` checked {c.candidates} candidates (gains the same for every joint) on the "
                  f"coupled loop, continuous and sampled, nominal and +20 % robot; {c.passed} kept every eigenvalue "
                  f"left of -{c.required_margin:g} 1/s. Their predicted steady-state errors are all far below the "
                  "paper's figures, so the prediction cannot rank them for Table 5, whose largest entries come "
                  "from transients at the torque limit: one design per (lambda, eta0), each with its best "
                  "estimator and hold by the prediction, was simulated on the design model (the NOMINAL robot with "
                  "the scenario's references, torque limit and load torque, without Eq. 40), and the one with the "
                  "smallest largest entry was run on the scenario (the diagonal design below was chosen the same "
                  "way, among diagonal b):\n")
        md.append(_table(["shortlisted design (nominal robot)"] + joints,
                         [[k] + [_f(x) for x in v] for k, v in sounds["coupled"].screening.items()]))
    rows = []
    for k, s in sounds.items():
        d = s.design
        rows.append([name[k], "full H0 (mean H*)" if d.nominal == "coupled" else
                     "b = " + ", ".join(f"{v:.3g}" for v in d.b) + f" ({d.b_scale:g} x mean diag H*^-1)",
                     f"{d.lam[0]:g}, {d.eta0[0]:g}", f"{d.tf[0]:.3g}", ", ".join(_f(p) for p in d.estimator_poles),
                     d.hold.upper(), "allocation" if s.torque_limit else "clipping (actuator)",
                     f"{d.margin:.3g} / {d.sampled_margin:.3g}",
                     f"{d.gain_ratio_range[0]:.3g} - {d.gain_ratio_range[1]:.3g}"])
    md.append("\n" + _table(["design", "nominal model", "lambda (1/s), eta0", "t_f (s)", "estimator poles (1/s)",
                              "hold", "torque limit", "coupled margin cont. / sampled (1/s)", "effective gains r"],
                             rows))
    rows = []
    for k, s in sounds.items():
        rows.append([f"{name[k]} (this run)"] + [_f(x) for x in s.study.table5()["smc-ude"]])
        rows.append([f"{name[k]}, linear prediction (steady state)"]
                    + [_f(100 * x, "{:.2g}") for x in s.design.predicted_ratio])
    from ..studies.sound import zoh_counterpart

    zoh = zoh_counterpart(setup, sounds[main])
    if zoh is not None:
        rows.append([f"{name[main]}, same lambda and eta0, ZOH estimator (this run)"]
                    + [_f(x) for x in zoh.study.table5()["smc-ude"]])
        rows.append([f"{name[main]}, ZOH estimator, linear prediction"]
                    + [_f(100 * x, "{:.2g}") for x in zoh.design.predicted_ratio])
        data["sound_design"]["zoh_counterpart"] = {"design": zoh.design.to_dict(),
                                                   "table5": zoh.study.table5()["smc-ude"],
                                                   "windows": zoh.window_ratios()}
    rows.append(["SMC + UDE, printed gains (this run)"] + [_f(x) for x in t5["smc-ude"]])
    rows.append(["SMC + UDE (paper)"] + [_f(x) for x in paper])
    rows.append(["torque-limit bound, joint alone"] + [_f(x, "{:.2g}") for x in bound.per_joint_percent])
    md.append("\nTable 5 of the sound designs (%), beside the printed gains and the paper:\n")
    md.append(_table(["run"] + joints, rows))
    md.append(f"![errors of the {name[main]}]({figure_ref(NAME, 'sound_design_errors')})\n")
    st5 = np.asarray(sd.study.table5()["smc-ude"])
    win = sd.window_ratios()
    md.append(f"Where the largest errors of the {name[main]} come from (100 max|e| / A over parts of the run, %):\n")
    md.append(_table(["part of the run"] + joints, [[f"{k}" + (" (t < 3 s)" if k == "start" else
                                                                " (3 s to the stop)" if k == "tracking" else
                                                                f" (t >= {sc.reference.stop_time:g} s)")]
                                                     + [_f(x, "{:.3g}") for x in v] for k, v in win.items()]))
    better = st5 < paper
    better_track = win["tracking"] < paper
    sat = float(np.max(sd.study.summary()["smc-ude"]["saturation_fraction"]))
    other = [k for k in sounds if k != main]
    md.append(f"\nThe {name[main]} is stable on the full model (the run stays inside its bounds; some joint's torque "
              f"is at the {setup.saturation:g} N m limit in {100 * sd.at_limit_fraction:.1f} % of the samples, "
              f"commanded torque beyond the limit in {100 * sat:.1f} %) and beats the printed gains on "
              f"{int((st5 < np.asarray(t5['smc-ude'])).sum())} of {K} joints. Against the paper's SMC + UDE row it "
              f"is better on {int(better.sum())} of {K} joints in Table 5"
              + (f" ({', '.join(str(j + 1) for j in np.flatnonzero(better))})" if better.any() else "")
              + f"; between the start transient and the stop it is better on {int(better_track.sum())} of {K}"
              + (f" ({', '.join(str(j + 1) for j in np.flatnonzero(better_track))})" if better_track.any() else "")
              + ". "
              + (f"The {name[other[0]]} gives a largest entry of "
                 f"{float(np.max(sounds[other[0]].study.table5()['smc-ude'])):.3g} % against "
                 f"{float(np.max(st5)):.3g} %. " if other else ""))
    if zoh is not None:
        zw = zoh.window_ratios()["tracking"]
        md.append(f"What the first-order hold buys: with the same lambda and eta0 and the best estimator the "
                  f"paper's zero-order hold allows (poles {', '.join(_f(p) for p in zoh.design.estimator_poles)} 1/s; "
                  f"the FOH design's are unstable with it), the error between the start transient and the stop is "
                  f"{float(np.max(zw)):.3g} % instead of {float(np.max(win['tracking'])):.2g} % (linear prediction "
                  f"{100 * float(np.max(zoh.design.predicted_ratio)):.3g} %: the half-sample lag), and the largest "
                  f"Table 5 entry {float(np.max(zoh.study.table5()['smc-ude'])):.3g} % instead of "
                  f"{float(np.max(st5)):.3g} %. ")
    md.append("Why Table 5 is not beaten: (1) the torque limit: no controller can bring the whole "
              f"row below {bound.bound_percent:.2f} % (above), while the paper's largest SMC + UDE entry is "
              f"{max(paper):.2f} %; each joint ALONE could be held below "
              f"{float(np.max(bound.per_joint_percent)):.2g} %, so it is moving all six together that the limit "
              "forbids. (2) The start: the plant is at rest while the sine references start with the rate "
              f"A w = {float(np.max(np.abs(setup.reference(np.array([0.0]))[1]))):.3g} rad/s; the joints must be "
              "accelerated with the torque the limit leaves, and the error grows meanwhile. (3) The stop at "
              f"{sc.reference.stop_time:g} s: the reference rate jumps by up to {v_stop:.3g} rad/s and the arm has to "
              "be braked, again at the limit: the largest entries, on joints "
              + " and ".join(str(j + 1) for j in np.argsort(st5)[-2:][::-1]) + " (the heaviest joints, where the "
              "limit buys the least acceleration), are set there. Only (1) is physics: the bound is "
              f"{bound.bound_percent:.2f} % while this design reaches {float(np.max(st5)):.3g} %, and the gap is the "
              "architecture's: a linear sliding surface that meets the limit brakes late and overshoots, and "
              "approaching the bound would take a time-optimal (bang-bang) reaching phase or a reference governor "
              "that plans the start and the stop within the limit, both outside the paper's controller structure "
              "and not tried here. The linear prediction (steady state, sampled loop) sees none of these "
              "transients; it shows what the loop does once they have died out (the D sgn(s) term, also not in "
              "it, holds the error below it between the transients).\n")
    if "diagonal" in sounds:
        dd = sounds["diagonal"].design
        angles = setup.reference(np.linspace(0.0, min(sc.reference.stop_time, sc.duration), 21))[0]
        spread = gain_spread(ctx.robot, angles)
        data["sound_design"]["diagonal"]["gain_spread"] = spread
        md.append("Why a diagonal nominal model does worse: a per-joint b cannot match a coupled input matrix. The "
                  f"eigenvalues of H*(q)^-1 diag(1/b) of the diagonal design spread over {dd.gain_ratio_range[0]:.3g}"
                  f" - {dd.gain_ratio_range[1]:.3g} (a factor {dd.gain_ratio_range[1] / dd.gain_ratio_range[0]:.3g}; "
                  f"on the nominal robot {spread['spread_mean_diag']:.3g} with b = mean diag H*^-1 and still "
                  f"{spread['spread_best']:.3g} with the best diagonal b: the two arms are coupled through the light "
                  "base), so its gains must stay low enough for the largest r and the directions with the smallest "
                  "r are compensated slowly.\n")
