"""Report section "tracking": the paper's simulation study on the full free-floating model.

Computed first (:func:`compute`: the runs, then :func:`udesmc.studies.report_data.tracking_findings`), rendered
second (:func:`render`): the templates only format fields and choose sentences by the verdict fields.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..model.summary import display_source
from ..studies.report_data import MOMENTUM_TOLERANCE, beyond_tolerance
from ..util import ToDict
from .format import (ACHIEVABLE_TEXT, LOWER_BOUND_TEXT, PHASE_TEXT, bound_conditions, num, per_joint, table,
                     with_options)
from .writer import Section, figure_ref

__all__ = ["build", "compute", "runs", "render", "TrackingRuns"]

NAME = "tracking"


def _label(f, name: str) -> str:
    """A design's row label: its name and kind, e.g. "paper-smc-ude (SMC + UDE)"."""
    from ..studies.report_data import KIND_TEXT

    kind = f.kinds.get(name)
    return f"{name} ({KIND_TEXT[kind]})" if kind else name



@dataclass
class TrackingRuns(ToDict):
    """The runs behind the section (for its figures and detail tables); the verdicts are in `findings`.

    Made by :func:`compute`; "the designs" are the configuration's (``ctx.designs``), each run with its
    own structure (:func:`udesmc.studies.report_data.run_report_designs`).

    Attributes
    ----------
    setup : udesmc.sim.scenario.ScenarioSetup
        The scenario on its true plant with the main design's nominal model
        (:func:`udesmc.studies.report_data.main_design`).
    study : udesmc.sim.results.Study
        The designs on `setup`, keyed by design name (Table 5, Figures 4-7).
    comparison : dict
        {design name: :class:`udesmc.studies.paper.JointComparison`}: the linear analysis against
        `study` (:func:`udesmc.studies.paper.linear_comparison`).
    study_other : udesmc.sim.results.Study
        The designs with the other nominal b of Eq. (9)-(10), `other_b`.
    other_b : str
        That nominal model: ``"free_floating"`` for a main design on the paper's b, else ``"paper"``
        (:func:`udesmc.studies.report_data.other_nominal`).
    decoupled : udesmc.sim.results.Study
        The designs on their own decoupled model as the plant (r = 1,
        :func:`udesmc.sim.decoupled.decoupled_setup`).
    decoupled_comparison : dict
        {design name: JointComparison} of `decoupled`.
    momentum : udesmc.sim.results.Study
        The designs with Eq. (40) off for `momentum_time_s` (the momentum must stay at zero).
    momentum_time_s : float
        Length of that run (s): 2 s, or the scenario's duration if shorter.
    sounds : dict
        {nominal model ("coupled", "diagonal"): :class:`udesmc.studies.sound.SoundDesign`}: the
        designs beyond the paper that the design tools found and ran.
    sound_errors : dict
        {nominal model: str}: why the design tools found no design for it.
    zoh : udesmc.studies.sound.SoundDesign or None
        The best sound design's zero-order-hold counterpart
        (:func:`udesmc.studies.sound.zoh_counterpart`); None without a best design, when it already
        uses ZOH, or when no ZOH estimator passes.
    gain_spread : dict or None
        How far a diagonal b can match H*(q)^-1 along the references
        (:func:`udesmc.studies.sound.gain_spread`); None without a diagonal sound design.
    findings : udesmc.studies.report_data.TrackingFindings
        The section's verdicts.
    """

    setup: object
    study: object
    comparison: dict
    study_other: object
    other_b: str
    decoupled: object
    decoupled_comparison: dict
    momentum: object
    momentum_time_s: float
    sounds: dict
    sound_errors: dict
    zoh: object
    gain_spread: dict | None
    findings: object


def _decoupled_study(setup, designs):
    """The designs on their own decoupled model (the Python backend of the loop: seconds), from the cache when it
    has it; the key covers the designs (not their files), the robot, the scenario, the nominal model and the code."""
    import dataclasses

    from ..model.numeric import code_version
    from ..sim.decoupled import decoupled_setup
    from ..studies.report_data import run_report_designs
    from .cache import SIMULATION_CODE, cached, code_hash

    key = repr(([dataclasses.replace(d, source="") for d in designs], setup.robot.params, setup.scenario,
                np.asarray(setup.nominal_input).tolist(), code_version(),
                code_hash(SIMULATION_CODE + (("udesmc.studies.report_data", "*"),))))
    plant = decoupled_setup(setup)          # not data: given back to the entry read (the key covers it)
    return cached("decoupled_study", key, lambda: run_report_designs(plant, designs), context={"setup": plant})[0]


def compute(ctx, progress=None) -> TrackingRuns:
    """Every run of the section and its :class:`~udesmc.studies.report_data.TrackingFindings`.

    The configuration's designs (``ctx.designs``) each run with their own structure
    (:func:`udesmc.studies.report_data.run_report_designs`); the set-up takes the main design's nominal model
    (:func:`udesmc.studies.report_data.main_design`).

    Parameters
    ----------
    ctx : ReportContext
    progress : callable(step, done, total), optional

    Returns
    -------
    TrackingRuns
    """
    from ..errors import DesignError
    from ..sim.design import design_setup
    from ..sim.scenario import prepare
    from ..studies.paper import linear_comparison
    from ..studies.bound import limit_brackets
    from ..studies.report_data import (BOUND_WINDOWS, LIMIT_WINDOWS, design_outcome, flipped_estimator_torque, limit_bound,
                                       limit_windows, main_design, other_nominal, run_report_designs,
                                       tracking_findings, with_nominal)
    from ..studies.sound import gain_spread, sound_design_study, zoh_counterpart

    steps = ["the designs", "the other b", "decoupled model", "momentum check",
             "estimators fed the other torque", "coupled-H0 design", "diagonal-b design", "ZOH counterpart",
             "torque-limit bound", "linear comparison"]
    count = iter(range(len(steps)))

    def step(i):
        if progress:
            progress(steps[i], next(count), len(steps))

    sc, designs = ctx.scenario, list(ctx.designs)
    main = main_design(designs)
    step(0)
    setup = design_setup(main, prepare(sc, ctx.robot, nominal=ctx.nominal["paper"]))
    study = run_report_designs(setup, designs)
    step(1)
    other = other_nominal(main)
    study_other = run_report_designs(prepare(sc, ctx.robot, nominal=ctx.nominal[other]),
                                     [with_nominal(d, other) for d in designs])
    step(2)
    dec = _decoupled_study(setup, designs)
    step(3)
    off = prepare(sc, ctx.robot, nominal=setup.nominal, perturbation=False)
    t_mom = min(2.0, sc.duration)
    mom = run_report_designs(off, designs, duration=t_mom)
    step(4)
    ude = [d for d in designs if d.has_estimator]
    variants = {}
    if ude:
        flipped = run_report_designs(setup, [flipped_estimator_torque(d) for d in ude])
        for d in ude:
            variants.setdefault(d.structure.estimator_torque, {})[d.name] = study[d.name]
        for d in ude:
            variants.setdefault(flipped_estimator_torque(d).structure.estimator_torque, {})[d.name] = flipped[d.name]
    variants = {k: type(study)(v, setup) for k, v in variants.items()}
    sounds, errs = {}, {}
    for i, nom in ((5, "coupled"), (6, "diagonal")):
        step(i)
        try:
            sounds[nom] = sound_design_study(setup, nominal=nom)
        except DesignError as exc:
            errs[nom] = str(exc)
    step(7)
    main_sound = None
    zoh = None
    spread = None
    if "diagonal" in sounds:
        angles = setup.reference(np.linspace(0.0, min(sc.reference.stop_time, sc.duration), 21))[0]
        spread = gain_spread(ctx.robot, angles)
    step(8)
    bracketed = limit_brackets(setup, windows=BOUND_WINDOWS, achievable="cached")   # read once, rendered twice
    bracketed = {w: dataclasses.replace(b, missing_reason=with_options(b.missing_reason, ctx.command_options))
                 for w, b in bracketed.items()}                                  # its hints run this robot
    bound = limit_bound(setup, bracketed)
    brackets = limit_windows(setup, LIMIT_WINDOWS, bracketed)
    step(9)
    comp = linear_comparison(study, designs)
    dec_comp = linear_comparison(dec, designs)
    files = {k: design_file_path(k) for k in sounds}
    findings = tracking_findings(study=study, comparison=comp, designs=designs, params=ctx.params, variants=variants,
                                 sounds=sounds, sound_errors=errs, bound=bound, momentum=mom, design_files=files,
                                 brackets=brackets)
    if findings.best_design is not None:
        main_sound = next(s for s in sounds.values() if _name(s) == findings.best_design)
        zoh = zoh_counterpart(setup, main_sound)
        if zoh is not None:
            findings = dataclasses.replace(findings, zoh_counterpart=design_outcome(
                zoh, findings.outcomes[main.name].table5_percent,
                None if findings.paper_table5_percent is None else findings.paper_table5_percent[main.name]))
    if progress:
        progress("done", len(steps), len(steps))
    return TrackingRuns(setup, study, comp, study_other, other, dec, dec_comp, mom, t_mom, sounds, errs, zoh, spread,
                        findings)


#: The names of the report's sound designs in their design files, by nominal model.
SOUND_DESIGN_NAMES = {"coupled": "sound-coupled-h0", "diagonal": "sound-diagonal-b"}


def design_file_path(kind: str) -> str:
    """The design file of the sound design `kind` ("coupled" or "diagonal"), relative to the report folder.

    Parameters
    ----------
    kind : str

    Returns
    -------
    str
    """
    return f"designs/{SOUND_DESIGN_NAMES[kind]}.toml"


def _name(sound) -> str:
    from ..studies.report_data import design_name

    return design_name(sound.design)


def _ratio_figure(runs):
    from matplotlib.figure import Figure

    comp = runs.comparison
    K = runs.setup.n_joints
    fig = Figure(figsize=(8, 4.2), layout="constrained")
    ax = fig.subplots()
    x = np.arange(1, K + 1)
    f = runs.findings
    for off, kind, color in ((-0.2, "pd-ude", "C1"), (0.2, "smc-ude", "C2")):
        name = f.roles.get(kind)
        if name not in comp:
            continue
        c = comp[name]
        ax.vlines(x + off, c.stable_r_sampled[:, 0], c.stable_r_sampled[:, 1], color=color, lw=6, alpha=0.35,
                  label=f"{_label(f, name)}: stable r at T_s (linear)")
        ax.vlines(x + off, c.r_min, c.r_max, color=color, lw=2.0, label=f"{_label(f, name)}: r along the run")
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xlabel("joint")
    ax.set_ylabel("r = b_true / b_nominal (-)")
    ax.set_title("Input-gain mismatch along the run against the stable range (linear)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def _row_cells(row, fmt="{:.2f}"):
    return [num(x, fmt) for x in row]


def _scenario_table(runs) -> str:
    sc = runs.setup.scenario
    f = runs.findings
    return table(["scenario", "value"], [
        ["file", f"`{sc.source.split('/')[-1]}`"],
        ["true plant", f"link masses x{sc.plant.link_mass_scale:g}, inertias x{sc.plant.link_inertia_scale:g}"],
        ["torque limit", f"abs(tau) <= {sc.actuator.saturation:g} N m"],
        ["load torque", per_joint(sc.actuator.load_torque, "{:g}", "N m")],
        ["references", f"stop at {sc.reference.stop_time:g} s; run {sc.duration:g} s at T_s = {sc.sample_time:g} s; "
                       "plant at rest at q = 0"],
        ["nominal b (Eq. 9-10)", f"\"{f.nominal_b}\": " + per_joint(runs.setup.b, "{:.4g}", "1/(kg m^2)")],
        ["estimators fed", f"the {f.estimator_torque} torque (feeding the applied torque is the UDE's anti-windup)"]])


WINDOW_TEXT = {"whole": "whole run", "start": "start", "tracking": "tracking phase", "stop": "stop"}
STATE_TEXT = {"rest": "from rest at q = 0", "on_reference": "from the reference"}


def _bracket_rows(f) -> list[list[str]]:
    """Per-joint rows of the whole run's bracket, for a Table 5 table (empty without brackets)."""
    b = f.brackets.get("whole")
    if b is None:
        return []
    lower = [num(v, "{:.3g}") if ok else f"{num(v, '{:.2g}')} (grid)" for v, ok in
             zip(b.lower_per_joint_percent, b.lower_resolved)]
    rows = [["torque limit: no controller does better, each joint alone (whole run; "
             f"{bound_conditions(b.initial_state, b.window_s[0])})"] + lower]
    if b.achievable_per_joint_percent is not None:
        rows.append(["torque limit: one open-loop optimal torque minimising the row on the exactly known plant, "
                     "re-simulated (whole run)"]
                    + _row_cells(b.achievable_per_joint_percent, "{:.3g}"))
    return rows


def _against_limit(f, items) -> list[str]:
    """Each run's largest entry per bracket window beside the bracket [lower, achievable] (markdown lines)."""
    from ..studies.report_data import limit_ratios

    wins = [w for w in f.brackets if f.brackets[w] is not None]
    if not wins:
        return []
    head = ["run"] + [f"{WINDOW_TEXT.get(w, w)}, {f.brackets[w].window_s[0]:g}-{f.brackets[w].window_s[1]:g} s "
                      f"({STATE_TEXT.get(f.brackets[w].initial_state, f.brackets[w].initial_state)})" for w in wins]

    def bracket(b):
        hi = f"{b.achievable_row_percent:.3g}" if b.achievable_row_percent is not None else "not computed"
        return f"[{b.lower_row_percent:.3g}, {hi}] %"

    rows = [["**torque limit: [no controller does better, achievable]**"] + [bracket(f.brackets[w]) for w in wins]]
    for label, o in items:
        cells = []
        for w, r in limit_ratios(o, {w: f.brackets[w] for w in wins}).items():
            ratio = f"{r.over_lower:.3g}x" if r.over_lower is not None else "-"
            if r.over_achievable is not None:
                ratio += f" / {r.over_achievable:.3g}x"
            cells.append(f"{r.entry_percent:.3g} % ({ratio})")
        rows.append([label] + cells)
    missing = sorted({f.brackets[w].missing_reason for w in wins if f.brackets[w].achievable_row_percent is None})
    md = ["Largest entry of each row over the windows the torque limit is bracketed over, beside the bracket "
          f"(the lower bound: no controller does better, by {LOWER_BOUND_TEXT} from each window's initial state; "
          f"the achievable value: {ACHIEVABLE_TEXT}; in brackets: how many times the lower bound / the achievable "
          "value):", "", table(head, rows)]
    tr = f.brackets.get("tracking")
    if tr is not None and tr.achievable_row_percent == 0.0:
        md.append(f"The tracking phase: the references' own torque there is at most {tr.reference_torque_Nm:.3g} N m, "
                  "within the limit, so a controller that knows the plant holds the joints on them from the reference "
                  "(bracket [0, 0] %): each row's entry there is its own tracking error, with no ratio to tell.")
    if missing:
        md.append("The achievable side: " + " ".join(missing))
    md.append("")
    return md


def _table5(runs) -> list[str]:
    f = runs.findings
    K = f.n_joints
    joints = [f"joint {i + 1}" for i in range(K)]
    rows = []
    for k, o in f.outcomes.items():
        rows.append([f"{_label(f, k)} (this run)"] + _row_cells(o.table5_percent))
        if f.paper_table5_percent is not None and k in f.paper_table5_percent:
            rows.append([f"{_label(f, k)} (paper)"] + _row_cells(f.paper_table5_percent[k]))
    rows += _bracket_rows(f)
    md = ["## Table 5: 100 max|e_i| / A_i (%)", "", table(["controller"] + joints, rows)]
    md += _against_limit(f, [(_label(f, k), o) for k, o in f.outcomes.items()])
    if not f.paper_configuration:
        md.append(f"The paper's rows are not shown: {f.not_comparable_reason}. What compares is the stability and "
                  "the ranking below.")
    verdicts = [[_label(f, k), f"{o.largest_percent:.3g} % (joint {o.largest_joint})", PHASE_TEXT[o.largest_phase],
                 f"yes, at t = {o.diverged_at_s:.3g} s" if o.diverged else "no",
                 f"{o.at_limit_fraction_percent:.1f} %",
                 "yes" if all(f.linear_inside[k]) else "no"] for k, o in f.outcomes.items()]
    md += ["", table(["controller", "largest entry", "where it arises", "left the bounds",
                      "samples with some torque at the limit", "r inside the linear stable range on every joint"],
                     verdicts)]
    md += [f"![Figure 4: references]({figure_ref(NAME, 'fig4_references')})", "",
           f"![Figure 5: tracking errors]({figure_ref(NAME, 'fig5_errors')})", "",
           f"![Figure 6: UDE estimate against the true d of Eq. (8), SMC + UDE]({figure_ref(NAME, 'fig6_estimate')})",
           "", f"![Figure 7: observed against true joint rates, SMC + UDE]({figure_ref(NAME, 'fig7_rates')})", "",
           "The true d of Figure 6 is Eq. (8) on the TRUE plant: d = theta_ddot - b tau, theta_ddot from the true "
           "forward dynamics, tau the torque the UDE is given. Where a signal oscillates faster than a figure can show "
           "(a limit cycle), Figures 5-7 draw its min-max envelope and its mean over short bins.", ""]
    md += _observer(f)
    return md


def _observer(f) -> list[str]:
    """The observer's verdict with its definition (what the index's claim links to)."""
    from ..studies.report_data import OBSERVER_TOLERANCE_PERCENT

    md = ["## The observer", ""]
    if f.observer_error_percent is None:
        return md + ["No SMC + UDE design is given, so no observer is judged.", ""]
    holds = f.observer_error_percent < OBSERVER_TOLERANCE_PERCENT
    name = f.roles.get("smc-ude", "the SMC + UDE design")
    return md + [f"The observer of `{name}` (Eq. 29): its largest rate error over the whole run, max over t and "
                 f"the joints of abs(x_hat2 - theta_dot), is **{f.observer_error_percent:.3g} %** of the largest "
                 f"reference rate; the claim that it recovers the rates holds below {OBSERVER_TOLERANCE_PERCENT:g} %, "
                 f"so here it {'holds' if holds else '**fails**'}. This is a single-sample maximum: Figure 7's "
                 "short-bin means can look close where single samples are not.", ""]


def _measures(runs) -> list[str]:
    f = runs.findings
    rows = [[_label(f, k), f"{o.rms_max_rad:.4g}", f"{o.tv_tau_Nm:.4g}", f"{o.commanded_beyond_limit_percent:.1f}",
             f"{o.base_attitude_max_rad:.3g}", "yes" if o.diverged else "no"] for k, o in f.outcomes.items()]
    return ["## Other measures", "",
            table(["controller", "max RMS error (rad)", "max total variation of tau (N m)",
                   "commanded beyond the limit (% of samples, worst joint)", "max base attitude (rad)",
                   "left the bounds"], rows),
            table(["momentum drift (kg m/s or kg m^2/s)", "value"],
                  [[f"Eq. (40) off, {runs.momentum_time_s:g} s (internal torques only: should be 0)",
                    f"within {MOMENTUM_TOLERANCE:g}" if f.momentum_drift_without_eq40 is None
                    else f"**{f.momentum_drift_without_eq40:.2g}** (beyond {MOMENTUM_TOLERANCE:g})"],
                   ["Eq. (40) on, the run above (Eq. 40 is not an internal force pair)", f"{f.momentum_drift_with_eq40:.3g}"]])]


def _ranking(runs) -> list[str]:
    f = runs.findings
    K = f.n_joints
    md = ["## Does SMC + UDE beat the baselines?", "",
          table(["", *[f"joint {i + 1}" for i in range(K)]],
                [["best controller"] + [_label(f, w) for w in f.winner_per_joint]])]
    if f.ranking_claim_holds is None:
        md.append("Not decided: the designs do not include an SMC + UDE design and a baseline. By the largest entry "
                  "the order is " + ", ".join(_label(f, k) for k in f.ranking) + ".")
    elif f.ranking_claim_holds:
        md.append("Yes: SMC + UDE has the smallest entry on every joint, as Table 5 claims.")
    else:
        md.append(f"No: SMC + UDE has the smallest entry on {f.smc_ude_joints_won} of {K} joints. By the largest "
                  "entry the order is " + ", ".join(_label(f, k) for k in f.ranking) + ".")
    if f.ratio_to_paper is not None:
        md.append("Against the paper's SMC + UDE row this run is " + per_joint(f.ratio_to_paper, "{:.3g}", "x") + ".")
    md.append("")
    b = f.bound
    md += ["### What the torque limit allows", "",
           f"With the plant at {'rest at q = 0' if b.initial_state == 'rest' else 'on the reference'} at t = 0 and "
           f"max abs(e) taken over the {b.window} run ({b.window_s[0]:g} to {b.window_s[1]:g} s), **no controller "
           f"with abs(tau_i) <= {runs.setup.saturation:g} N m can do better than {b.row_percent:.2f} %** for the "
           "largest entry of a Table 5 row on this robot (a linear programme along the references, first order in "
           f"the error; `{b.source}`). Both assumptions matter: the bound is set in the first moments, by the "
           "references' initial rate."]
    md[-1] += (f" {b.achievable_percent:.3g} % is achievable by {ACHIEVABLE_TEXT}."
               if b.achievable_percent is not None else f" The other side: {b.missing_reason}.")
    if f.paper_rows_below_bound:
        md.append("The paper's rows for " + " and ".join(_label(f, k) for k in f.paper_rows_below_bound)
                  + " lie below it: out of reach for any controller on this robot under these assumptions (the "
                  "paper's parameters and metric window are not given).")
    md += ["", "### Estimators fed the commanded or the applied torque", "",
           "Feeding the estimators the applied (saturated) torque is the UDE's anti-windup; fed the commanded torque, "
           "the UDE absorbs the clipped part. The paper's UDE controllers both ways (Table 5 row, %):", ""]
    rows = [[_label(f, v.controller), v.estimator_torque] + _row_cells(v.table5_percent, "{:.3g}")
            + [f"yes, at t = {v.left_bounds_at_s:.3g} s" if v.left_bounds else "no"] for v in f.estimator_variants]
    md.append(table(["controller", "estimators fed", *[f"joint {i + 1}" for i in range(K)], "left the bounds"], rows))
    if len(f.within_bounds_under) == len({v.estimator_torque for v in f.estimator_variants}):
        md.append("\"Left the bounds: no\" holds for both UDE controllers under either convention.")
    elif f.within_bounds_under:
        md.append("\"Left the bounds: no\" holds for both UDE controllers only with the estimators fed the "
                  + f"{f.within_bounds_under[0]} torque.")
    else:
        md.append("Under neither convention do both UDE controllers stay within the bounds.")
    md.append("")
    return md


def _linear(runs) -> list[str]:
    f = runs.findings
    rows = []
    for k, c in runs.comparison.items():
        for j in range(f.n_joints):
            rows.append([_label(f, k), str(j + 1), f"{c.r_min[j]:.3g} - {c.r_max[j]:.3g}",
                         f"{c.stable_r_sampled[j, 0]:.3g} - {c.stable_r_sampled[j, 1]:.3g}",
                         num(c.predicted_dominant[j]), num(c.predicted_dominant_r[j]), "yes" if c.inside[j] else "NO"])
    md = ["### Why, in terms of the linear analysis", "",
          "Each joint's linear loop as implemented is stable only for r = b_true / b_nominal inside a range; along the "
          "run b_true is the diagonal of H*(q)^-1 of the true plant:", "",
          table(["controller", "joint", "r along the run", "stable r at T_s", "dominant eigenvalue at r = 1 (1/s)",
                 "dominant eigenvalue at the run's mean r (1/s)", "inside"], rows),
          f"![r along the run against the stable range]({figure_ref(NAME, 'r_against_stable_range')})", ""]
    if f.unstable_by_linear:
        md.append("Outside the stable range: " + " and ".join(_label(f, k) for k in f.unstable_by_linear)
                  + ". The runs agree where they saturate or diverge (table above: samples at the limit, left the "
                  "bounds); a run that stays within the bounds while outside its range is a limit cycle held by "
                  "the torque limit.")
    else:
        md.append("Every controller's r stays inside its linear stable range.")
    md.append("")
    K = f.n_joints
    joints = [f"joint {i + 1}" for i in range(K)]
    md += [f"The other b of Eq. (9)-(10) (\"{runs.other_b}\", b = " + per_joint(runs.study_other.setup.b, "{:.4g}")
           + "):", "",
           table(["controller"] + joints, [[_label(f, k)] + _row_cells(v) for k, v in runs.study_other.table5().items()]),
           "### The printed gains on their own model (no coupling, r = 1)", "",
           "The same runs with the controllers' own decoupled model as the plant (Eq. 10 + Eq. 40, the b the "
           "controllers use):", "",
           table(["controller"] + joints, [[_label(f, k)] + _row_cells(v) for k, v in runs.decoupled.table5().items()]),
           f"![errors on the decoupled model]({figure_ref(NAME, 'decoupled_errors')})", ""]
    p = f.peaks
    if p is not None:
        md += ["Linearised about the sliding surface the SMC + UDE error obeys (s + lambda)(s + eta0) e = 0. From the "
               "plant at rest, e(0) = -theta_d(0) and e'(0) = -theta_d'(0) of each joint's OWN reference (the reference "
               "acceleration is fed forward); at the stop e' jumps by the reference rate there. Peaks without "
               "saturation:", "",
               table(["", *joints], [
                   ["initial reference rate (rad/s)"] + _row_cells(p.initial_rate_rad_s, "{:.3g}"),
                   ["start peak (% of A)"] + _row_cells(p.start_peak_percent, "{:.3g}"),
                   ["reference rate at the stop (rad/s)"] + _row_cells(p.stop_rate_jump_rad_s, "{:.3g}"),
                   ["stop peak (% of A)"] + _row_cells(p.stop_peak_percent, "{:.3g}")]),
               "Both then decay with the slow pole " + per_joint(p.slow_pole_1_s, "{:g}", "1/s") + ". Measured decay "
               "after the stop against the prediction:", ""]
    else:
        md += ["Measured decay after the stop against the prediction:", ""]
    rows = [[_label(f, k), per_joint(c.measured_decay), per_joint(c.predicted_dominant), per_joint(c.fit_residual, "{:.2g}")]
            for k, c in runs.decoupled_comparison.items()]
    md.append(table(["controller (decoupled model)", "measured decay of e' (1/s)", "predicted dominant eigenvalue (1/s)",
                     "fit residual"], rows))
    rows = [[_label(f, k), per_joint(c.measured_decay), per_joint(c.fit_residual, "{:.2g}")]
            for k, c in runs.comparison.items()]
    md += ["On the full model (a large residual: not one decaying exponential, e.g. a limit cycle at the limit):", "",
           table(["controller (full model)", "measured decay (1/s)", "fit residual"], rows)]
    return md


def _designs(runs, hardware=None) -> list[str]:
    from ..config.sensors import HARDWARE_PROFILE
    from .format import run_cell

    hw, hw_runs = hardware or (HARDWARE_PROFILE, {})
    f = runs.findings
    K = f.n_joints
    joints = [f"joint {i + 1}" for i in range(K)]
    md = ["## Designs beyond the paper on the same scenario (NOT the paper's gains, NOT its nominal model)", ""]
    for k, e in f.design_errors.items():
        md.append(f"{k}: the design tools found no design: {e}")
    if not f.designs:
        return md
    md += ["`propose_design` searched each nominal model on the coupled loop (nominal and +20 % robot, continuous "
           "and sampled); one design per (lambda, eta0) was simulated on the design model (nominal robot, no Eq. 40) "
           "and the smallest largest entry run here. The coupled H0 design applies tau = H0 (u_d + v) and allocates "
           "the torque under the limit (bounded least squares) instead of clipping joint by joint.", ""]
    if "coupled" in runs.sounds and runs.sounds["coupled"].screening:
        md += [table(["shortlisted coupled-H0 design (nominal robot, %)"] + joints,
                     [[k] + _row_cells(v) for k, v in runs.sounds["coupled"].screening.items()])]
    link = {d.name: f.design_files.get(d.nominal) for d in f.designs}
    rows = [[d.name + (f" ([design file]({link[d.name]}))" if link.get(d.name) else ""), d.torque_handling,
             f"{d.margin_1_s:.3g} / {d.sampled_margin_1_s:.3g}",
             f"{d.gain_ratio_range[0]:.3g} - {d.gain_ratio_range[1]:.3g}", f"{d.run.largest_percent:.3g} %",
             PHASE_TEXT[d.run.largest_phase], f"{d.run.at_limit_fraction_percent:.1f} %",
             f"yes, at t = {d.run.diverged_at_s:.3g} s" if d.run.diverged else "no",
             f"{d.joints_better_than_printed} of {K}", f"{d.run.tv_tau_Nm:.3g} N m",
             run_cell(hw_runs[d.name]) if d.name in hw_runs else "-"] for d in f.designs]
    md += ["", "With exact joint angles (the paper's assumption), and in the last column with the joint angles "
           f"measured by the hardware profile `{hw}` ([sensors.md](sensors.md): largest entry / samples at the limit "
           "/ largest torque total variation; the verdict):", "",
           table(["design", "torque limit", "coupled margin cont. / sampled (1/s)", "effective gains r",
                  "largest entry", "where it arises", "samples at the limit", "left the bounds",
                  "joints better than the printed gains", "torque total variation", f"under `{hw}`"], rows)]
    rows = []
    for d in f.designs:
        rows.append([f"{d.name} (this run)"] + _row_cells(d.run.table5_percent))
        rows.append([f"{d.name}, linear prediction (steady state)"] + _row_cells(d.predicted_percent, "{:.2g}"))
    z = f.zoh_counterpart
    if z is not None:
        rows.append([f"{z.name} (this run)"] + _row_cells(z.run.table5_percent))
        rows.append([f"{z.name}, linear prediction (steady state)"] + _row_cells(z.predicted_percent, "{:.2g}"))
    main = runs.study.names[0] if "smc-ude" not in f.roles else f.roles["smc-ude"]
    rows.append([f"{_label(f, main)} (this run)"] + _row_cells(f.outcomes[main].table5_percent))
    if f.paper_table5_percent is not None:
        rows.append([f"{_label(f, main)} (paper)"] + _row_cells(f.paper_table5_percent[main]))
    rows += _bracket_rows(f)
    md += ["Table 5 of the designs (%):", "", table(["run"] + joints, rows)]
    md += _against_limit(f, [(d.name, d.run) for d in f.designs]
                         + ([(z.name, z.run)] if z is not None else []))
    if f.best_design is None:
        md.append("Every design left the bounds.")
        return md
    best = next(d for d in f.designs if d.name == f.best_design)
    md += [f"![errors of {best.name}]({figure_ref(NAME, 'sound_design_errors')})", "",
           f"Where the largest errors of **{best.name}** arise (100 max|e| / A over parts of the run, %):", "",
           table(["part of the run"] + joints, [[k] + _row_cells(v, "{:.3g}") for k, v in best.run.phase_percent.items()])]
    state = ("left the bounds" if best.run.diverged else "stays within the bounds")
    md.append(f"**{best.name}** {state}, has some torque at the limit in {best.run.at_limit_fraction_percent:.1f} % "
              f"of the samples, and beats the printed gains on {best.joints_better_than_printed} of {K} joints"
              + (f" and the paper's SMC + UDE row on {best.joints_better_than_paper} of {K}."
                 if best.joints_better_than_paper is not None else ".")
              + f" Its largest entry, {best.run.largest_percent:.3g} %, arises {PHASE_TEXT[best.run.largest_phase]}; "
              f"the torque limit's bound is {f.bound.row_percent:.2f} %.")
    return md


def render(ctx, runs: TrackingRuns) -> Section:
    """The section from the computed runs and findings (formatting only).

    Parameters
    ----------
    ctx : ReportContext
        The configuration: its sensor study (:func:`udesmc.report.sensors.hardware_runs`) gives the designs'
        runs under the hardware profile.
    runs : TrackingRuns
        From :func:`compute`.

    Returns
    -------
    Section
        Markdown (Table 5, the other measures, the ranking, the linear analysis, the designs beyond
        the paper), the figures (Figures 4-7 and the section's own), the data and the sound
        designs' design files (:func:`design_files`).
    """
    from ..studies.report_data import design_dict

    f = runs.findings
    study = runs.study
    observed = f.roles.get("smc-ude", f.roles.get("pd-ude", study.names[0]))
    figures = {"fig4_references": study.plot("references").figure, "fig5_errors": study.plot("errors").figure,
               "fig6_estimate": study.plot("estimate", controller=observed).figure,
               "fig7_rates": study.plot("rates", controller=observed).figure,
               "r_against_stable_range": _ratio_figure(runs),
               "decoupled_errors": runs.decoupled.plot("errors", title="Tracking errors, printed gains on their "
                                                       "own decoupled model (r = 1)").figure}
    if f.best_design is not None:
        best = next(s for s in runs.sounds.values() if _name(s) == f.best_design)
        figures["sound_design_errors"] = best.study.plot("errors", title=f"Tracking errors of {f.best_design} "
                                                                     "(NOT the paper's gains or model)").figure
    md = ["The configuration's designs (" + ", ".join(f"`{n}`" for n in study.names) + ") on the full nonlinear "
          "free-floating model, each with its own structure. Sensor assumption: every run of this section measures "
          "the joint angles exactly (the paper's assumption), except the hardware-profile column of the designs "
          "beyond the paper ([sensors.md](sensors.md) runs every design with encoders).", "", _scenario_table(runs)]
    md += _table5(runs) + _measures(runs) + _ranking(runs) + _linear(runs) + _designs(runs, ctx.hardware_runs())
    data = {"scenario": display_source(runs.setup.scenario.source), "b": runs.setup.b, "findings": f.to_dict(),
            "summary": _summary(study),
            "table5_other_b": {"nominal_b": runs.other_b, "b": runs.study_other.setup.b,
                               "table5_percent": runs.study_other.table5()},
            "table5_decoupled_percent": runs.decoupled.table5(),
            "linear_comparison": {k: v.to_dict() for k, v in runs.comparison.items()},
            "linear_comparison_decoupled": {k: v.to_dict() for k, v in runs.decoupled_comparison.items()},
            "momentum_drift_without_eq40": {k: [beyond_tolerance(x, MOMENTUM_TOLERANCE) for x in runs.momentum[k].metrics.momentum_drift]
                                            for k in runs.momentum},
            "momentum_drift_with_eq40": {k: study[k].metrics.momentum_drift for k in study},
            "designs": {k: {"design": design_dict(s.design), "screening_percent": s.screening,
                            "summary": _summary(s.study)}
                        for k, s in runs.sounds.items()},
            "gain_spread": runs.gain_spread, "figures": sorted(figures)}
    if runs.zoh is not None:
        data["zoh_counterpart_design"] = design_dict(runs.zoh.design)
    return Section(name=NAME, title="Tracking on the full free-floating model (Table 5, Figures 4-7)",
                   markdown="\n".join(md), figures=figures, data=data, findings=f,
                   files=design_files(runs, ctx.command_options))


def design_files(runs, options: str = "") -> dict:
    """{relative path: TOML bytes} of the sound designs' design files (:func:`design_file_path`).

    Each file reproduces the report's run of its design: ``udesmc simulate --design FILE`` on the same
    robot and scenario (:func:`udesmc.studies.report_data.sound_design_file`).

    Parameters
    ----------
    runs : TrackingRuns
    options : str
        The report's own ``--params``/``--scenario`` (:attr:`ReportContext.command_options`) for the
        command each file's header gives.

    Returns
    -------
    dict
    """
    from ..config.design import design_to_toml
    from ..studies.report_data import design_name, sound_design_file

    sc = runs.setup.scenario
    out = {}
    for kind, s in runs.sounds.items():
        d = sound_design_file(s, SOUND_DESIGN_NAMES[kind], sc)
        head = (f"{design_name(s.design)}: a design beyond the paper found by udesmc report "
                f"(udesmc.linear.search.propose_design) for the robot\n{display_source(runs.setup.robot.params.source)} "
                f"in the scenario {display_source(sc.source)}. Run it with: udesmc simulate{options} --design THIS_FILE")
        out[design_file_path(kind)] = design_to_toml(d, header_comment=head).encode("utf-8")
    return out



def _summary(study) -> dict:
    """Per controller the run's measures (:meth:`Study.summary`) without its wall time (reproducible output)."""
    return {k: {m: v for m, v in s.items() if m != "wall_s"} for k, s in study.summary().items()}


def build(ctx, progress=None) -> Section:
    """Compute the section, then render it.

    Parameters
    ----------
    ctx : ReportContext
        The configuration (files and the objects built from them).
    progress : callable(step: str, done: int, total: int), optional
        Called as the section's steps run (the library never prints).

    Returns
    -------
    Section
        :func:`render` of :func:`compute` (:func:`runs`).
    """
    return render(ctx, runs(ctx, progress))


def runs(ctx, progress=None) -> TrackingRuns:
    """:func:`compute` once per report context: the runs are kept in ``ctx.cache`` for the sections that read them
    too (the design section sets the tuned design beside these runs and their torque-limit brackets).

    Parameters
    ----------
    ctx : ReportContext
    progress : callable(step: str, done: int, total: int), optional
        Called as the section's steps run when they are computed here.

    Returns
    -------
    TrackingRuns
    """
    if NAME not in ctx.cache:
        ctx.cache[NAME] = compute(ctx, progress)
    return ctx.cache[NAME]
