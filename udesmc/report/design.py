"""Report section "design": the tuned design (``udesmc tune``) beside the configuration's SMC + UDE design and the
grid designs, on the same scenario.

The tuned design is a design file and its tune record (:func:`udesmc.studies.tune.load_tuned`), given with
``udesmc report --tuned FILE``; without one the package's tuned design for the embedded configuration
(:data:`SHIPPED`) is used when its record's fingerprint is that of the report's robot and scenario, and otherwise
the section says how to make one. Computed first (:func:`compute`): the tuned design re-simulated on the
scenario as ``udesmc simulate --design`` runs it (:func:`udesmc.sim.design.run_designs`), its coupled linear
margins on every plant of the robust set as the tune's constraint computes them
(:func:`udesmc.studies.tune.plant_margins`), and its runs on the robust set rebuilt from the record
(:func:`udesmc.studies.tune.run_on_plants`), kept in the shared cache (:func:`udesmc.report.cache.cached`); the
other designs' runs and the torque-limit brackets are the tracking section's (:func:`udesmc.report.tracking.runs`);
the verdicts are :func:`udesmc.studies.report_data.tuned_findings`. Rendered second (:func:`render`, formatting
only).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..studies.report_data import REPRODUCED_RTOL, SETTLED_PERCENT
from ..studies.shaping import OFFSET_RTOL
from ..util import ToDict
from .format import ACHIEVABLE_TEXT, LOWER_BOUND_TEXT, PHASE_TEXT, bound_conditions, num, table, within
from .writer import Section, figure_ref

__all__ = ["build", "compute", "render", "tuned_runs", "DesignResult", "TunedRuns", "SHIPPED", "NAME"]

NAME = "design"
TITLE = "The tuned designs beside the paper's gains and the grid design"
#: The title on a configuration that is not the paper's.
TITLE_OTHER = "The tuned designs beside the configuration's SMC + UDE design and the grid design"
#: The package's tuned designs for the embedded configuration, each with its record beside it, tuned against the
#: packaged goal sets under the 17-bit encoder (``udesmc/data/goals.toml``): the grid design's structure (coupled
#: H0, first-order-hold estimator, torque allocation; ``udesmc tune --design udesmc/data/tuned/start-smc-ude.toml
#: --out udesmc/data/tuned/tuned-smc-ude.toml``, goal set ``default``) and the same with the labelled extension
#: beyond the paper, shaped references, their window and blend time searched too (``udesmc tune --design
#: udesmc/data/tuned/start-shaped-smc-ude.toml --out udesmc/data/tuned/tuned-shaped-smc-ude.toml``,
#: goal set ``shaped``).
SHIPPED = ("tuned/tuned-smc-ude.toml", "tuned/tuned-shaped-smc-ude.toml")
#: the code the cached runs depend on (any change recomputes them)
_CODE = (("udesmc.linear", ("joint.py", "robustness.py", "noise.py")),
         ("udesmc.studies", ("goals.py", "shaping.py")), ("udesmc.studies.tune", "*"), ("udesmc.studies.report_data", "*"),
         ("udesmc.config", ("dispersions.py", "goals.py")),
         ("udesmc.report", ("design.py",)))
#: Plants the tuned design is validated on, drawn with a seed its tune never used
#: (:func:`udesmc.studies.tune.validation_seed`): the default of ``udesmc tune --validate``'s documentation.
VALIDATION_PLANTS = 50


@dataclass
class TunedRuns(ToDict):
    """What the section simulates and linearises of the tuned design (:func:`tuned_runs`).

    Attributes
    ----------
    outcome : ControllerOutcome
        Its run on the scenario (:func:`udesmc.studies.report_data.outcome`).
    robust_rows : ndarray (P, K)
        Its Table 5 row on each plant of the robust set (%; inf for a run that left the bounds).
    margins : ndarray (P, 2)
        Per plant (continuous, sampled) margin of the coupled linearised loop (1/s).
    validation : Validation
        Its runs on :data:`VALIDATION_PLANTS` plants drawn with the seed the tune never used
        (:func:`udesmc.studies.tune.validate`).
    own_error : dict or None
        A design that tracks shaped references: {window: per joint 100 max |theta_i - r_s,i| / A_i (%)}, its error
        from the references it tracks (:func:`udesmc.studies.shaping.own_error_percent`); None otherwise.
    start_shaped : ControllerOutcome or None
        A design that tracks shaped references: its start design with the same shaping, run on the scenario (what
        the shaping gives without the tuning); None otherwise.
    start_plain : ControllerOutcome or None
        Then also its start design as it is (tracking the references), on the scenario.
    goals : list of (str, GoalValues)
        The tune's goals (:func:`goal_set`) measured on the robust set under the goal set's sensor profile, as
        (role, values): the tuned design in sample, then out of sample (the validation plants), then each
        design it is compared with (the configuration's, the grid designs).
    traces : list of GoalTrace
        Per design of `goals` (the out-of-sample row excepted): its run where its largest goal is set.
    """

    outcome: object
    robust_rows: np.ndarray
    margins: np.ndarray
    validation: object = None
    own_error: dict | None = None
    start_shaped: object = None
    start_plain: object = None
    goals: list = field(default_factory=list)
    traces: list = field(default_factory=list)


@dataclass
class DesignResult(ToDict):
    """What :func:`compute` gives :func:`render`.

    Attributes
    ----------
    findings : list of TunedFindings
        One per tuned design shown (or one saying why none is).
    tuned : list of TunedDesign
        The design files and their records, in the same order (empty without one).
    files : dict
        {path relative to the report folder: bytes}: the design files and their records, copied.
    goals : list of TunedRuns or None
        Per tuned design (the same order), its runs with the goals table's values (None where not shown).
    """

    findings: object
    tuned: object
    files: dict
    goals: list = field(default_factory=list)

    def _dict_fields(self) -> dict:
        """The fields; each copied file as its text (design files and records are UTF-8)."""
        return {"findings": self.findings, "tuned": self.tuned,
                "files": {k: v.decode("utf-8") for k, v in self.files.items()}}


def goal_set(tuned):
    """The goal set a tuned design is judged against: its tune's, or for a tune against one number the packaged set
    its structure calls for (``shaped`` with shaped references, else ``default``).

    Parameters
    ----------
    tuned : TunedDesign

    Returns
    -------
    Goals
    """
    from ..config.goals import DEFAULT_GOALS, SHAPED_GOALS, load_goals

    if tuned.options.goals is not None:
        return tuned.options.goals
    st = tuned.design.structure
    return load_goals(SHAPED_GOALS if (st.reference_window or st.reference_start) else DEFAULT_GOALS)


def tuned_runs(setup, tuned, folder=None, compare=()) -> tuple[TunedRuns, bool]:
    """The tuned design's run on the scenario, its runs on the robust set and its linear margins, from the cache
    when it has them.

    The robust set is rebuilt from the record (:func:`udesmc.studies.tune.robust_plants` with its size, seed and
    dispersion file); its runs take the tune's duration. The key covers the design (not its file), the robot's
    parameters, the scenario, the nominal model, the tune's options and dispersions, the model's code version and
    the code of the modules they depend on.

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on the nominal robot (:func:`udesmc.sim.scenario.prepare`).
    tuned : TunedDesign
    folder : Path, optional
        Cache folder; default :func:`udesmc.model.numeric.cache_dir`.
    compare : sequence of (str, Design)
        The designs the goals table sets beside the tuned design, with their roles.

    Returns
    -------
    (TunedRuns, bool)
        The runs and whether they came from the cache.
    """
    import dataclasses

    from ..model.numeric import code_version
    from ..sim.design import run_designs
    from ..studies.report_data import LIMIT_WINDOWS, limit_span, outcome
    from ..studies.shaping import own_error_percent
    from ..studies.goals import evaluate_goals, goal_trace, runs_on_plants, table5_rows, with_sensors
    from ..studies.tune import (constraint_angles, plant_margins, robust_plants, run_on_plants, validate,
                                validation_seed)
    from .cache import SIMULATION_CODE, cached, code_hash

    design, o = tuned.design, tuned.options
    goals = goal_set(tuned)
    shaped = _start_with(tuned, "shaped")
    plain = _start_with(tuned, "plain")

    def compute():
        study = run_designs(setup, [design] + ([] if shaped is None else [shaped, plain]))
        plants = robust_plants(setup, o.robust, o.seed, tuned.dispersions)
        windows = {w: limit_span(setup.scenario, w) for w in LIMIT_WINDOWS}
        st = design.structure
        own = (None if shaped is None else
               own_error_percent(study[design.name], st.reference_window, st.reference_start, windows))
        angles = constraint_angles(setup.scenario)
        measured = with_sensors(plants, goals.profile())
        check = validate(setup, design, VALIDATION_PLANTS, validation_seed(o.seed), tuned.dispersions,  # as tuned
                         duration=o.duration, goals=goals if o.objective == "goals" else None)
        rows, traces, robust_rows = [], [], None
        for role, d in [("tuned (in sample)", design)] + list(compare):
            runs = runs_on_plants(d, measured, o.duration)
            gv = evaluate_goals(d, plants, goals, o.duration, angles, results=runs)
            rows.append((role, gv))
            traces.append(goal_trace(gv, runs, measured))
            if len(rows) == 1:
                rows.append((f"tuned (out of sample, {VALIDATION_PLANTS} plants)", check.goals))
                # the robust set as the tune ran it: these runs for a tune against goals, exact angles otherwise
                robust_rows = (table5_rows(runs) if o.objective == "goals"
                               else run_on_plants(design, plants, o.duration))
        return TunedRuns(outcome=outcome(study[design.name]), robust_rows=robust_rows,
                         margins=plant_margins(design, plants, angles), validation=check, goals=rows, traces=traces,
                         own_error=own, start_shaped=None if shaped is None else outcome(study[shaped.name]),
                         start_plain=None if shaped is None else outcome(study[plain.name]))

    key = repr((dataclasses.replace(design, source=""), setup.robot.params, setup.scenario,
                np.asarray(setup.nominal_input).tolist(), o, getattr(tuned.dispersions, "text", ""), code_version(),
                code_hash(SIMULATION_CODE + _CODE), goals, [(r, dataclasses.replace(d, source="")) for r, d in compare]))
    return cached("tuned_design", key, compute, folder)


def _start_with(tuned, which: str):
    """The tuned design's start design with the tuned design's reference shaping (`which` "shaped", named
    "<start>, shaped") or with none ("plain", named "<start>, references"), or None for a tuned design that tracks
    the references themselves. (A shaped tune's record holds its start design already shaped.)"""
    import dataclasses

    st = tuned.design.structure
    if st.reference_window == 0.0 and st.reference_start == 0.0:
        return None
    start = tuned.start
    w, s = (st.reference_window, st.reference_start) if which == "shaped" else (0.0, 0.0)
    return dataclasses.replace(start, name=f"{start.name}, {'shaped' if which == 'shaped' else 'references'}",
                               source="", structure=dataclasses.replace(start.structure, reference_window=w,
                                                                        reference_start=s))


def _copy_name(path: str) -> str:
    """The design file's name in the report's designs/ folder (not one of the tracking section's)."""
    from .tracking import SOUND_DESIGN_NAMES

    name = Path(path).name
    return f"tuned-{name}" if Path(name).stem in SOUND_DESIGN_NAMES.values() else name


def _find(ctx):
    """([(TunedDesign, origin, status, mismatch), ...], setup) for the context: the given designs, else the
    shipped ones that belong to its robot and scenario."""
    from ..config import data_path
    from ..sim.scenario import prepare
    from ..studies.tune import load_tuned

    sc = ctx.scenario
    setup = prepare(sc, ctx.robot, nominal=ctx.nominal.get(sc.controller.nominal_b))
    if ctx.tuned:
        out = []
        for t in ctx.tuned:
            mm = t.mismatch(setup)
            out.append((t, "given", "mismatch" if mm else "shown", mm))
        return out, setup
    out = []
    for rel in SHIPPED:
        path = data_path(rel)
        if not path.is_file():
            continue
        t = load_tuned(path)
        if t.design.n_joints == ctx.robot.n_joints and not t.mismatch(setup):
            out.append((t, "shipped", "shown", ()))
    return out, setup


def _compute_one(setup, tuned, origin: str, status: str, mismatch, f, compare=()):
    """(TunedFindings, files, TunedRuns or None) of one tuned design; `f` the tracking section's findings, `compare`
    the (role, Design) the goals table sets beside it."""
    from ..model.summary import display_source
    from ..studies.report_data import LIMIT_WINDOWS, TunedFindings, limit_span, tuned_findings
    from ..studies.shaping import shaping_offset

    if status != "shown":
        rec = tuned.record["problem"]
        return TunedFindings(status=status, origin=origin, file=display_source(tuned.path), mismatch=mismatch,
                             tuned_for={k: {"name": rec[k]["name"], "source": rec[k].get("source", "")}
                                        for k in ("robot", "scenario") if k in rec}), {}, None
    runs, _ = tuned_runs(setup, tuned, compare=compare)
    conf = f.roles.get("smc-ude")
    grid = {d.name: d.run for d in f.designs}
    copy = f"designs/{_copy_name(tuned.path)}"
    st = tuned.design.structure
    shaping = None
    if runs.own_error is not None:
        sc = setup.scenario
        shaping = shaping_offset(sc, st.reference_window, st.reference_start,
                                 {w: limit_span(sc, w) for w in LIMIT_WINDOWS})
    findings = tuned_findings(tuned=tuned, origin=origin, file=display_source(tuned.path), design_file=copy,
                              tuned_run=runs.outcome, configured=None if conf is None else f.outcomes[conf], grid=grid,
                              brackets=f.brackets, margins=runs.margins, robust_rows=runs.robust_rows,
                              validation=runs.validation, shaping=shaping, own_error=runs.own_error,
                              start_shaped=runs.start_shaped, start_plain=runs.start_plain)
    files = {copy: Path(tuned.path).read_bytes(),
             str(Path(copy).with_suffix(".json")): Path(tuned.record_path).read_bytes()}
    return findings, files, runs


def compute(ctx, progress=None) -> DesignResult:
    """Each tuned design's runs and margins, and the section's verdicts (:class:`~udesmc.studies.report_data.TunedFindings`).

    Parameters
    ----------
    ctx : ReportContext
        Its ``tuned`` (from ``--tuned``), robot, scenario and designs.
    progress : callable(step: str, done: int, total: int), optional

    Returns
    -------
    DesignResult

    Raises
    ------
    ConfigError
        For a tuned design file or record that cannot be read (:func:`udesmc.studies.tune.load_tuned`).
    """
    from ..studies.report_data import TunedFindings
    from . import tracking

    if progress:
        progress("the tuned designs and their records", 0, 3)
    found, setup = _find(ctx)
    if not found:
        return DesignResult([TunedFindings(status="none", origin="", file="", mismatch=(), tuned_for={})], [], {})
    f, compare = None, []
    if any(status == "shown" for _, _, status, _ in found):
        if progress:
            progress("the tracking section's runs", 1, 3)
        tr = tracking.runs(ctx)
        f = tr.findings
        compare = _compared(ctx, tr)
    if progress:
        progress("the tuned designs' runs and margins", 2, 3)
    findings, files, goals = [], {}, []
    for tuned, origin, status, mismatch in found:
        one, more, runs = _compute_one(setup, tuned, origin, status, mismatch, f, compare)
        findings.append(one)
        files.update(more)
        goals.append(runs)
    if progress:
        progress("done", 3, 3)
    return DesignResult(findings, [t for t, *_ in found], files, goals)


def _compared(ctx, tr) -> list:
    """(role, Design) the goals table sets beside a tuned design: the configuration's designs and the grid designs."""
    from ..studies.report_data import sound_design_file
    from .tracking import SOUND_DESIGN_NAMES

    out = [("configuration's", d) for d in ctx.designs]
    sc = tr.setup.scenario
    out += [("grid design", sound_design_file(s, SOUND_DESIGN_NAMES[k], sc)) for k, s in tr.sounds.items()]
    return out


def _options(ctx) -> str:
    return ctx.command_options


def _how_to(ctx) -> str:
    o = _options(ctx)
    return (f"Make one with `udesmc tune{o} --design START --out tuned.toml` (START an SMC + UDE design file, e.g. "
            "the tracking section's `designs/sound-coupled-h0.toml`; without `--design` the design the tools derive "
            "for the robot; about two minutes on the paper's robot): it writes the design file and, beside it, its "
            f"record `tuned.json`. Then `udesmc report{o} --tuned tuned.toml` writes this section from them.")


def _not_shown(ctx, f) -> str:
    if f.status == "none":
        return ("No tuned design was given for this robot and scenario (the package's tuned design is for the "
                "embedded configuration only). " + _how_to(ctx))
    what = " and ".join(f.mismatch) if f.mismatch != ("record",) else "record"
    tuned_for = "; ".join(f"{k} `{v['name']}` ({v['source']})" for k, v in f.tuned_for.items())
    if f.mismatch == ("record",):
        why = ("its record's start design, options or dispersions do not give the fingerprint it states, so it "
               "cannot tell what it was tuned for")
    else:
        why = f"it was tuned for another {what} ({tuned_for}), not this report's"
    return f"The tuned design `{f.file}` is not shown: {why}. " + _how_to(ctx)


def _label(f, name: str) -> str:
    if name == f.roles.get("tuned"):
        return f"{name} (tuned)"
    if name == f.roles.get("configured"):
        return f"{name} (configuration's SMC + UDE)"
    return f"{name} (grid design)"


def _scenario_part(f, hardware=None) -> list[str]:
    from ..config.sensors import HARDWARE_PROFILE
    from .format import run_cell
    from .tracking import _against_limit, _bracket_rows, _row_cells

    hw, hw_runs = hardware or (HARDWARE_PROFILE, {})

    K = len(next(iter(f.outcomes.values())).table5_percent)
    rows = [[_label(f, k)] + _row_cells(o.table5_percent) for k, o in f.outcomes.items()]
    rows += _bracket_rows(f)
    md = ["## On the scenario", "",
          "Table 5 (100 max|e_i| / A_i, %): the tuned design re-simulated here as `udesmc simulate --design` runs it; "
          "the configuration's SMC + UDE design and the grid designs are the tracking section's runs:", "",
          table(["design"] + [f"joint {i + 1}" for i in range(K)], rows), "",
          f"With exact joint angles, and in the last column with the joint angles measured by the hardware profile "
          f"`{hw}` ([sensors.md](sensors.md): largest entry / samples at the limit / largest torque total variation; "
          "the verdict):", "",
          table(["design", "largest entry", "where it arises", "left the bounds", "samples with some torque at the "
                 "limit", "torque total variation", f"under `{hw}`"],
                [[_label(f, k), f"{o.largest_percent:.3g} % (joint {o.largest_joint})", PHASE_TEXT[o.largest_phase],
                  f"yes, at t = {o.diverged_at_s:.3g} s" if o.diverged else "no", f"{o.at_limit_fraction_percent:.1f} %",
                  f"{o.tv_tau_Nm:.3g} N m", run_cell(hw_runs[k]) if k in hw_runs else "-"]
                 for k, o in f.outcomes.items()]), ""]
    md += _against_limit(f, [(_label(f, k), o) for k, o in f.outcomes.items()])
    md += _per_joint_windows(f, K)
    t = f.outcomes[f.roles["tuned"]]
    s = [f"The tuned design's largest entry is {t.largest_percent:.3g} %"
         + (", and it left the bounds" if t.diverged else "")]
    if f.over_grid is not None:
        g = f.outcomes[f.best_grid]
        s.append(f"{f.over_grid:.3g} times the best grid design's ({f.best_grid}, {g.largest_percent:.3g} %): "
                 + ("better" if f.beats_grid else "**not better**"))
    if f.over_configured is not None:
        s.append(f"{f.over_configured:.3g} times the configuration's SMC + UDE design's "
                 f"({f.roles['configured']}, {f.outcomes[f.roles['configured']].largest_percent:.3g} %)")
    md.append("; ".join(s) + ".")
    if f.whole_over_lower is not None:
        b = f.brackets["whole"]
        line = (f"Over the whole run it is {f.whole_over_lower:.3g} times the torque limit's lower bound "
                f"({b.lower_row_percent:.3g} %: no controller does better by "
                f"{bound_conditions(b.initial_state, b.window_s[0])}): "
                + (f"within {f.bound_factor:g} times it" if f.within_bound_factor
                   else f"**not** within {f.bound_factor:g} times it"))
        if f.whole_over_achievable is not None:
            line += (f"; and {f.whole_over_achievable:.3g} times the optimal-control run's "
                     f"({b.achievable_row_percent:.3g} %, {ACHIEVABLE_TEXT}): "
                     + ("below it" if f.beats_achievable else "not below it"))
        md.append(line + ".")
    md.append("")
    return md


def _per_joint_windows(f, K: int) -> list[str]:
    """The tuned design's entry per joint over each bracket window, beside that window's bounds per joint."""
    from .tracking import STATE_TEXT, WINDOW_TEXT

    o = f.outcomes[f.roles["tuned"]]
    rows = []
    for w, b in f.brackets.items():
        where = (f"{WINDOW_TEXT.get(w, w)}, {b.window_s[0]:g}-{b.window_s[1]:g} s "
                 f"({STATE_TEXT.get(b.initial_state, b.initial_state)})")
        rows.append([f"{where}: {f.name}"] + [num(x, "{:.3g}") for x in o.limit_window_percent[w]])
        rows.append([f"{where}: no controller does better, each joint alone"]
                    + [num(x, "{:.3g}") + ("" if ok else " (grid)") for x, ok in zip(b.lower_per_joint_percent,
                                                                                     b.lower_resolved)])
        if b.achievable_per_joint_percent is not None:
            what = ("a controller that knows the plant, held on the references" if w == "tracking"
                    else "the open-loop optimal torque minimising the row")
            rows.append([f"{where}: {what}"]
                        + [num(x, "{:.3g}") for x in b.achievable_per_joint_percent])
    if not rows:
        return []
    return ["Per joint (%), over each window: the tuned design's entries beside the torque limit's bounds for each "
            f"joint alone ({LOWER_BOUND_TEXT}, from each window's initial state) and the optimal-control run's entries "
            f"({ACHIEVABLE_TEXT}; \"(grid)\": at or below the lower bound's grid resolution):", "", table(["window and row"] + [f"joint {i + 1}" for i in range(K)], rows), ""]


def _convergence_part(f) -> list[str]:
    md = ["## Convergence", "",
          f"Objective `{f.objective}` over the robust set against the evaluations, from the tune's record: "
          f"{f.evaluations} evaluations in {f.generations} generations (budget {f.budget}), from "
          f"{num(f.start_value, '{:.4g}')} (start design `{f.start_name}`) to {f.tune_value:.4g}.", "",
          f"![convergence]({figure_ref(NAME, 'convergence')})", ""]
    if f.improvement_last_half_percent is None:
        md.append("No feasible value at half the evaluations: the search's settling is not told.")
    else:
        md.append(f"Over the last half of the evaluations the best value fell by {f.improvement_last_half_percent:.3g} %: "
                  + (f"settled (below {SETTLED_PERCENT:g} %)." if f.settled
                     else f"**not settled** (at least {SETTLED_PERCENT:g} %); a larger `--budget` may lower it "
                          "further."))
    md.append("")
    return md


def _margin_part(f) -> list[str]:
    need = f.required_margin_1_s
    rows = [[p, f"{-c:.4g}", f"{-s:.4g}", "yes" if min(c, s) >= need else "**no**"]
            for p, (c, s) in zip(f.plants, f.margins_1_s)]
    md = ["## Linear margins", "",
          "The coupled loop linearised along the references (switching term linearised), on each plant of the robust "
          "set, as the tune's constraint computes it (`udesmc.studies.tune.plant_margins`): the rightmost eigenvalue's "
          "real part in continuous time, and ln of the spectral radius over T_s sampled with the design's hold:", "",
          table(["plant", "rightmost eigenvalue, continuous (1/s)", "sampled, ln(spectral radius) / T_s (1/s)",
                 f"left of -{need:g} 1/s"], rows), ""]
    md.append((f"Every plant keeps the margin {need:g} 1/s continuous and sampled" if f.meets_margin
               else f"**Not** every plant keeps the margin {need:g} 1/s")
              + f" (worst margin {f.worst_margin_1_s:.4g} 1/s; the tune recorded {f.record_margin_1_s:.4g} 1/s).")
    md.append("")
    return md


def _robust_part(f) -> list[str]:
    rows = [[p, num(r, "{:.4g}") if np.isfinite(r) else "left the bounds", num(c, "{:.4g}"),
             "no" if np.isfinite(r) else "**yes**"]
            for p, r, c in zip(f.plants, f.robust_largest_percent, f.record_largest_percent)]
    dur = f"{f.duration_s:g} s runs" if f.duration_s is not None else "the scenario's duration"
    md = ["## The robust set (in-sample)", "",
          f"The tuned design's largest Table 5 entry on each plant of the robust set, {f.robust_source} here (the "
          f"scenario's plant and {f.robust} plants drawn with seed {f.seed} from the record's dispersion file, "
          f"{dur}, batched in one loop) beside what the tune recorded. These are the plants the tune minimised over, "
          "so their worst is an in-sample figure:", "",
          table(["plant", f"largest entry, {f.robust_source} (%)", "recorded by the tune (%)", "left the bounds"], rows),
          ""]
    md.append(f"Worst: {num(f.robust_worst_percent, '{:.4g}')} % on the {f.robust_worst_plant}; "
              + ("every run stayed inside the bounds" if f.robust_within_bounds
                 else "**some run left the bounds**")
              + "; the re-run " + ("reproduces" if f.reproduces_record else "**does not reproduce**")
              + f" the record's entries and margin ({within(REPRODUCED_RTOL, f.reproduces_record)} relative).")
    md.append("")
    md += _validation_part(f)
    return md


def _validation_part(f) -> list[str]:
    v = f.validation
    if v is None:
        return []
    md = ["## Plants the tune never saw (out of sample)", "",
          f"The same design on {v['plants']} plants drawn from the record's dispersion file with seed {v['seed']} "
          f"(the tune's seed {f.seed} + {v['seed'] - f.seed}; `udesmc tune --validate {v['plants']}` runs the same, "
          "batched in one loop, computed here): worst largest entry "
          f"{num(v['worst_percent'], '{:.4g}')} % = {num(v['worst_over_nominal'], '{:.3g}')} times the scenario "
          f"plant's {num(v['nominal_percent'], '{:.4g}')} %, {v['diverged']} of {v['plants']} runs left the bounds: "
          + ("holds" if v["holds"] else "**does not hold**")
          + f" (at most {v['ratio_limit']:g} times the scenario plant's, none leaving the bounds).", ""]
    return md


def _architecture(f) -> str:
    if f.shaped is None:
        return f"{f.structure}; tracks the references"
    return (f"{f.structure}; beyond the paper: tracks shaped references (a centred moving average of {f.shaped[0]:g} s "
            f"over the whole trajectory, blended in from rest over {f.shaped[1]:g} s)")


def _intro(f, rec, opts: str = "") -> list[str]:
    where = ("one of the package's tuned designs for the embedded configuration (`udesmc/data/tuned/`)"
             if f.origin == "shipped" else f"given with `--tuned {f.file}`")
    start_src = rec.get("start", {}).get("source", "")
    goal_doc = (rec.get("options") or {}).get("goals") or {}
    goal_name, goal_sensors = goal_doc.get("name"), goal_doc.get("sensors")
    searched = (" and the shaped references' window and blend time" if (rec.get("options") or {}).get("search_shaping")
                else "")
    md = [f"The SMC + UDE design `{f.name}` ([design file]({f.design_file}), its tune record "
          f"[{Path(f.design_file).with_suffix('.json').name}]({Path(f.design_file).with_suffix('.json').as_posix()})), "
          f"{where}, was found by `udesmc tune`: CMA-ES over each joint's lambda, eta0 and estimator poles"
          + (f"{searched}, "
             f"against the goal set `{goal_name}` (below) with every run measuring the joint angles with "
             f"`{goal_sensors}`, worst over the robust set of {len(f.plants)} plants" if goal_name else
             f", objective `{f.objective}` (worst over the robust set of {len(f.plants)} plants), exact angles unless "
             f"the scenario measures them, refused below the coupled-loop margin {f.required_margin_1_s:g} 1/s")
          + f", budget {f.budget} evaluations, seed {f.seed}, from `{f.start_name}`"
          + (f" (`{start_src}`)" if start_src else "") + ". Its record's fingerprint is this report's robot "
          f"(`{f.tuned_for['robot']['name']}`) and scenario (`{f.tuned_for['scenario']['name']}`). "
          f"`udesmc simulate{opts} --design {f.design_file}` runs it.", ""]
    if f.shaped is not None:
        md += [f"**Beyond the paper.** This design does not track the scenario's references themselves: it tracks them "
               f"smoothed by a centred moving average of {f.shaped[0]:g} s over the whole trajectory "
               f"(`structure.reference_window`; it needs them "
               f"{f.shaped[0] / 2:g} s ahead, which a predefined trajectory gives) and blended in from the robot's "
               f"initial rest over the first {f.shaped[1]:g} s (`structure.reference_start`; "
               "`udesmc.config.reference.shaped_reference`). Its entries are measured against the scenario's "
               "references, as every other row's.", ""]
    return md


def _summary(shown, hardware=None) -> list[str]:
    from ..config.sensors import HARDWARE_PROFILE
    from .format import run_cell

    hw, hw_runs = hardware or (HARDWARE_PROFILE, {})
    rows = []
    for f, _ in shown:
        o = f.outcomes[f.roles["tuned"]]
        rows.append([f.name, _architecture(f), f"{o.largest_percent:.3g} % ({PHASE_TEXT[o.largest_phase]})",
                     num(f.whole_over_lower, "{:.3g}") + " x",
                     "-" if f.within_bound_factor is None else ("yes" if f.within_bound_factor else "**no**"),
                     num(f.whole_over_achievable, "{:.3g}") + " x", num(f.robust_worst_percent, "{:.3g}") + " %"
                     + ("" if f.robust_within_bounds else " (some run left the bounds)"),
                     "-" if f.validation is None else num(f.validation["worst_percent"], "{:.3g}") + " %"
                     + (f" ({f.validation['diverged']} left the bounds)" if f.validation["diverged"] else ""),
                     num(f.worst_margin_1_s, "{:.3g}"), f"{o.tv_tau_Nm:.3g} N m",
                     run_cell(hw_runs[f.name]) if f.name in hw_runs else "-"])
    factor = shown[0][0].bound_factor
    first = shown[0][0]
    unseen = ("worst on plants it never saw" if first.validation is None else
              f"worst on {first.validation['plants']} plants it never saw (seed {first.validation['seed']})")
    measured = sorted({f.robust_sensors for f, _ in shown} - {""})
    robust_how = ("" if not measured else
                  f"; the robust-set and unseen-plant columns and the goals measure them as the tune ran, with "
                  f"`{'`, `'.join(measured)}`")
    md = ["Every number of this section measures the joint angles exactly (the paper's assumption), except the last "
          f"column: the joint angles measured by the hardware profile `{hw}` ([sensors.md](sensors.md))"
          f"{robust_how}.", "",
          table(["tuned design", "structure", "largest entry on the scenario", "x the lower bound (whole run)",
                 f"within {factor:g} x", "x the optimal-control run", f"worst over the robust set (in-sample, "
                 f"{len(first.plants)} plants)", unseen, "margin (1/s)", "torque total variation", f"under `{hw}`"],
                rows), "",
          f"The lower bound: no controller with the scenario's torque limit does better, by "
          f"{bound_conditions(first.brackets['whole'].initial_state, first.brackets['whole'].window_s[0])}"
          if "whole" in first.brackets else "", "" if "whole" in first.brackets else None,
          f"The optimal-control run: {ACHIEVABLE_TEXT}.", ""]
    md = [x for x in md if x is not None]
    for f, _ in shown:                   # where each design's largest entry arises, against that window's bracket
        o = f.outcomes[f.roles["tuned"]]
        r = f.ratios.get(f.name, {}).get(o.largest_phase)
        if r is not None and r.over_lower is not None:
            b = f.brackets[o.largest_phase]
            md.append(f"- `{f.name}`: its largest entry arises {PHASE_TEXT[o.largest_phase]}, where it is "
                      f"{r.over_lower:.3g} times that window's lower bound ({b.lower_row_percent:.3g} %)"
                      + (f" and {r.over_achievable:.3g} times its optimal-control run ({b.achievable_row_percent:.3g} %)"
                         if r.over_achievable is not None else "") + ".")
    md.append("")
    ok = [f.name for f, _ in shown if f.within_bound_factor and f.robust_within_bounds]
    md.append((f"Within {factor:g} times the row's lower bound, with every run of the robust set inside the bounds: "
               + ", ".join(f"`{n}`" for n in ok)) if ok else
              f"No tuned design is within {factor:g} times the row's lower bound with every run of the robust set "
              "inside the bounds.")
    md.append("")
    return md


def _shaping_part(f) -> list[str]:
    """What the shaped references cost against the references, and what the shaping and the tuning each give."""
    sh = f.shaping
    if sh is None:
        return []
    from .tracking import WINDOW_TEXT

    t = f.outcomes[f.roles["tuned"]]
    motion = [x for x in sh["motion_percent"] if np.isfinite(x)]
    lo, hi = sh["motion_span_s"]
    md = ["## What the shaping gives and what the tuning gives", "",
          f"The shaped references are the references' centred moving average of {sh['window_s']:g} s over the whole "
          f"trajectory, blended in from rest over the first {sh['start_s']:g} s, and the run is measured against the "
          "references, so its entries hold the distance between the two, which no tuning removes. Computed from the "
          "scenario's references at the run's samples (`udesmc.studies.shaping.shaping_offset`): through the motion "
          f"({lo:g}-{hi:g} s) they lie up to {num(max(motion) if motion else None, '{:.3g}')} % of A_i from them"]
    if sh["sinc_percent"] is not None:
        md[-1] += (f", the moving average's amplitude offset on a sinusoid, 1 - sinc(w W / 2) = "
                   f"{sh['sinc_percent']:.3g} % (the two agree {within(OFFSET_RTOL, bool(sh['agrees']))} relative)")
    md[-1] += ("; over the blend from rest and where the window straddles the stop (the references' rate jumps "
               "there) the distance is larger. Over each window, the largest over the joints (%):")
    wins = [w for w in sh["window_percent"] if f.own_error_percent and w in f.own_error_percent]
    rows = [["the shaped references' distance from the references (the least a design tracking them shows)"]
            + [num(max(sh["window_percent"][w]), "{:.3g}") for w in wins],
            [f"{f.name}: its entry (against the references)"]
            + [num(max(t.limit_window_percent[w]), "{:.3g}") for w in wins],
            [f"{f.name}: its error from the shaped references it tracks"]
            + [num(max(f.own_error_percent[w]), "{:.3g}") for w in wins]]
    for o, what in ((f.start_shaped, "its entry, the same shaping, not tuned"),
                    (f.start_plain, "its entry, tracking the references, not tuned")):
        if o is not None:
            rows.append([f"{f.start_name} (start design): {what}"]
                        + [num(max(o.limit_window_percent[w]), "{:.3g}") for w in wins])
    md += ["", table(["row"] + [WINDOW_TEXT.get(w, w) for w in wins], rows), ""]
    if f.start_shaped is not None and f.start_plain is not None:
        a, b, c = f.start_plain.largest_percent, f.start_shaped.largest_percent, t.largest_percent
        md.append(f"Largest entry: the start design `{f.start_name}` {a:.3g} % as it is, {b:.3g} % with the same "
                  f"shaping (the shaping alone: {b / a:.3g} times), {c:.3g} % tuned with it (the tuning: a further "
                  f"{c / b:.3g} times).")
        md.append("")
    return md


def _one(f, tuned, nested: bool, opts: str = "", hardware=None) -> list[str]:
    md = (_intro(f, tuned.record, opts) + _scenario_part(f, hardware) + _shaping_part(f) + _convergence_part(f)
          + _margin_part(f) + _robust_part(f))
    return [("#" + ln) if nested and ln.startswith("## ") else ln for ln in md]


def _goals_part(runs, suffix: str, record=None):
    """(markdown lines, figures, data) of a tuned design's goals table and its figures of where each design's
    largest goal is set."""

    rows0 = runs.goals
    goals = rows0[0][1].goals
    head = ["design", "role"] + [f"{g.name} ({'hard' if g.hard else 'soft'})" for g in goals.goals] + ["hard goals"]
    rows = []
    for role, gv in rows0:
        if gv is None:
            continue
        cells = []
        for g in goals.goals:
            v = gv.normalised[g.name]
            txt = "n/a" if v != v else num(v, "{:.3g}")
            cells.append(f"**{txt}**" if g.hard and v > 1.0 else txt)
        rows.append([f"`{gv.design}`", role] + cells + ["met" if gv.met else "missed: " + ", ".join(gv.unmet)])
    lim = "; ".join(g.text() for g in goals.goals)
    md = ["## Goals", "",
          f"The goal set `{goals.name}` ({goals.description}; {lim}), every run measuring the joint angles with "
          f"`{goals.sensors}`, each goal normalised so that below 1 is met (hard goals above 1 in bold; n/a: not "
          "measured for that design, e.g. the margin of a design without a UDE). Worst over the tune's robust set "
          f"({len(rows0[0][1].plants)} plants), and for the tuned design also over plants it never saw:", "",
          table(head, rows), ""]
    tuned = rows0[0][1]
    out_of = next((gv for role, gv in rows0[1:2] if gv is not None), None)
    verdict = (f"`{tuned.design}` meets every hard goal in sample" if tuned.met
               else f"`{tuned.design}` misses the hard goals {', '.join(tuned.unmet)} in sample")
    if out_of is not None:
        verdict += (" and out of sample" if out_of.met and tuned.met else
                    f"; out of sample it {'meets every hard goal' if out_of.met else 'misses ' + ', '.join(out_of.unmet)}")
    md += [verdict + f"; its largest goal is {tuned.binding} ({num(tuned.normalised[tuned.binding], '{:.3g}')}).", ""]
    figs = {}
    for j, tr in enumerate(runs.traces):
        key = f"goals{suffix}_{j + 1}"
        figs[key] = tr.plot().figure
        md += [f"`{tr.design}`: its largest goal, {tr.goal} ({num(tr.normalised, '{:.3g}')}), is set on {tr.plant}:", "",
               f"![{tr.design}]({figure_ref(NAME, key)})", ""]
    data = {"goal_set": goals.to_dict(), "rows": [{"role": r, **gv.to_dict()} for r, gv in rows0 if gv is not None],
            "traces": [t.to_dict() for t in runs.traces]}
    ev = getattr(record, "evaluated", None)
    if ev is not None and goals.soft:
        part, fig, front = _front_part(ev, goals, tuned_values=tuned_row(rows0))
        if part:
            md += part
            figs[f"front{suffix}"] = fig
            md.append(f"![trade-off]({figure_ref(NAME, f'front{suffix}')})")
            md.append("")
            data["front"] = front
    return md, figs, data


def tuned_row(rows0):
    """The tuned design's in-sample GoalValues of the goals table's rows."""
    return rows0[0][1]


def _front_part(evaluated, goals, tuned_values):
    """(markdown, figure, data) of the tuner's trade-off between the soft goal and the tuned design's largest hard
    goal measured on runs, from every candidate the tune evaluated (:func:`udesmc.studies.goals.pareto_front`)."""
    from matplotlib.figure import Figure

    from ..studies.goals import NONLINEAR_MEASURES, pareto_front

    soft = goals.soft[0]
    hard = [g for g in goals.hard if g.measure in NONLINEAR_MEASURES]
    if not hard:
        return [], None, None
    y = max(hard, key=lambda g: tuned_values.normalised[g.name])
    pts, front = pareto_front(evaluated, goals, soft.name, y.name)
    if not len(front):
        return [], None, None
    feasible = front[front[:, 1] <= 1.0]
    fig = Figure(figsize=(6.5, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.scatter(pts[:, 0], pts[:, 1], s=6, color="0.6", label="candidates meeting the other hard goals")
    ax.plot(front[:, 0], front[:, 1], "o-", ms=3, color="C0", label="non-dominated")
    ax.plot([tuned_values.normalised[soft.name]], [tuned_values.normalised[y.name]], "*", ms=12, color="C3",
            label=f"{tuned_values.design}")
    ax.axhline(1.0, color="C3", ls="--", lw=0.8)
    ax.axvline(1.0, color="C2", ls=":", lw=0.8)
    ax.set_xlabel(f"{soft.name} (normalised; {soft.measure} / {soft.limit:g})")
    ax.set_ylabel(f"{y.name} (normalised; {y.measure} / {y.limit:g})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"The tuner's trade-off: {soft.name} against {y.name}", fontsize=9)
    shown = front if len(front) <= 12 else front[np.unique(np.linspace(0, len(front) - 1, 12).round().astype(int))]
    rows = [[num(a, "{:.3g}"), num(a * soft.limit, "{:.3g}"), num(b, "{:.3g}"), num(b * y.limit, "{:.3g}")]
            for a, b in shown]
    best = None if not len(feasible) else float(feasible[:, 0].min())
    met = best is not None and best <= 1.0
    text = (f"The tuner's trade-off, from the {len(evaluated)} candidates it evaluated ({len(pts)} meet every hard "
            f"goal but {y.name}): the soft goal {soft.name} against {y.name}, the tuned design's largest hard goal "
            f"measured on runs ({num(tuned_values.normalised[y.name], '{:.3g}')}). ")
    if best is None:
        text += f"No evaluated candidate meets {y.name}."
    else:
        better = front[(front[:, 0] < best) & (front[:, 1] > 1.0)]      # track better, miss y
        text += (f"With every hard goal met, the least {soft.name} the tuner found is {num(best, '{:.4g}')} "
                 f"({num(best * soft.limit, '{:.4g}')} {soft.unit}): the {soft.name} goal is "
                 + ("met. " if met else "not met. "))
        if len(better):
            text += (f"The {y.name} goal binds: the candidates that track better (down to "
                     f"{num(better[:, 0].min(), '{:.4g}')}, {num(better[:, 0].min() * soft.limit, '{:.4g}')} {soft.unit}) "
                     f"miss it (up to {num(better[:, 1].max(), '{:.3g}')}).")
        else:
            text += (f"The {y.name} goal does not bind: no evaluated candidate tracks better, whatever its {y.name}; along the "
                     f"front a smaller {y.name} costs {soft.name}.")
    binds = bool(best is not None and len(front[(front[:, 0] < best) & (front[:, 1] > 1.0)]))
    md = ["### Trade-off", "", text, "",
          table([f"{soft.name} (normalised)", f"{soft.measure} ({soft.unit})", f"{y.name} (normalised)",
                 f"{y.measure} ({y.unit})"], rows), ""]
    data = {"x": soft.name, "y": y.name, "candidates": int(len(evaluated)), "meeting_others": int(len(pts)),
            "front": front.tolist(), "least_x_with_every_hard_goal": best, "x_goal_met": bool(met), "y_binds": binds}
    return md, fig, data


def render(ctx, res: DesignResult) -> Section:
    """The section from the computed result (formatting only).

    Parameters
    ----------
    ctx : ReportContext
        For the commands the section quotes (its ``--params`` and ``--scenario``).
    res : DesignResult

    Returns
    -------
    Section
        Markdown, a convergence figure per tuned design, the data (the findings) and the copies of the design
        files and their records under ``designs/``; without a tuned design, one paragraph on how to make one.
    """
    from ..studies.tune import plot_history

    pairs = list(zip(res.findings, res.tuned)) if res.tuned else [(f, None) for f in res.findings]
    goal_runs = {id(f): g for f, g in zip(res.findings, res.goals)}
    shown = [(f, t) for f, t in pairs if f.status == "shown"]
    md = [_not_shown(ctx, f) + "\n" for f, _ in pairs if f.status != "shown"]
    data = {"findings": [f.to_dict() for f, _ in pairs], "records": []}
    figures = {}
    if shown:
        nested = len(shown) > 1
        hw = ctx.hardware_runs()
        md += _summary(shown, hw)
        for i, (f, t) in enumerate(shown):
            key = "convergence" if i == 0 else f"convergence_{i + 1}"
            body = _one(f, t, nested, ctx.command_options, hw)
            body = [ln.replace(figure_ref(NAME, "convergence"), figure_ref(NAME, key)) for ln in body]
            md += ([f"## {f.name}", ""] if nested else []) + body
            fig = plot_history(np.array(f.history, dtype=float).reshape(-1, 2), f.start_value, f.objective,
                               f"Convergence of the tune of {f.name}").figure
            figures[key] = fig
            runs = goal_runs.get(id(f))
            if runs is not None and runs.goals:
                part, figs, goal_data = _goals_part(runs, "" if i == 0 else f"_{i + 1}", t)
                md += part
                figures.update(figs)
                data.setdefault("goals", []).append({"tuned": f.name, **goal_data})
            rec = t.record
            r = {k: rec.get(k) for k in ("design", "problem", "options", "start")}
            r["start"] = {k: v for k, v in (r["start"] or {}).items() if k != "design_toml"}
            data["records"].append(r)
    found = [f for f, _ in pairs]
    return Section(NAME, TITLE if ctx.is_paper else TITLE_OTHER, "\n".join(md), figures, data, findings=found,
                   files=res.files)


def build(ctx, progress=None) -> Section:
    """Compute the section, then render it.

    Parameters
    ----------
    ctx : ReportContext
    progress : callable(step: str, done: int, total: int), optional

    Returns
    -------
    Section
    """
    return render(ctx, compute(ctx, progress))
