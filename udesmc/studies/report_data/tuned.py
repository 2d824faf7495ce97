"""The design section's findings: a tuned design against the configured ones, its robust set, record and bound."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .base import ToDict, _t
from .brackets import limit_ratios
from .designs import _shaped, structure_text
from .windows import ControllerOutcome

__all__ = ["TunedFindings", "tuned_findings", "BOUND_FACTOR", "SETTLED_PERCENT", "REPRODUCED_RTOL"]


#: The tuned design's whole-run entry "stays near the torque limit's bound" when within this factor of the lower bound.
BOUND_FACTOR = 2.0


#: The search "settled" when the best value fell by less than this over the last half of the evaluations (%).
SETTLED_PERCENT = 1.0


#: A re-run "reproduces" the tune's record when every value agrees within this relative tolerance.
REPRODUCED_RTOL = 1e-6


@dataclass(frozen=True)
class TunedFindings(ToDict):
    """The design section's verdicts: the tuned design (``udesmc tune``) beside the configuration's SMC + UDE design
    and the grid designs, its convergence, its linear margins and its results on the robust set.

    Parameters
    ----------
    status : str
        "shown"; "none" (no tuned design for this robot and scenario); "mismatch" (the given one was tuned for
        another problem: `mismatch` says what differs).
    origin : str
        "given" (``--tuned``), "shipped" (the package's design for the embedded configuration) or "".
    file : str
        The design file as given or shipped ("" without one).
    mismatch : tuple
        What differs: "robot", "scenario", or "record" (the record's own fingerprint does not hold).
    tuned_for : dict
        {"robot" | "scenario": name and file} the record was tuned for (empty without one).
    name : str or None
        The tuned design's name.
    design_file : str or None
        Its copy in the report folder (relative path).
    objective : str or None
    budget, robust, seed : int or None
        The tune's options.
    duration_s : float or None
        The tune's shorter runs (s); None: the scenario's.
    required_margin_1_s : float or None
        The margin the tune's constraint asks (1/s).
    evaluations, generations : int or None
    start_name : str or None
        The start design.
    start_value : float or None
        Its objective on the robust set (%).
    tune_value : float or None
        The tune's best objective (%).
    history : tuple
        ((evaluations, best value so far), ...) after each generation.
    improvement_last_half_percent : float or None
        How much the best value fell over the last half of the evaluations (%).
    settled : bool or None
        `improvement_last_half_percent` below :data:`SETTLED_PERCENT`.
    roles : dict
        {"tuned": name, "configured": the configuration's SMC + UDE design or None, "grid": (names of the grid
        designs, the tracking section's designs beyond the paper)}.
    outcomes : dict
        {design name: ControllerOutcome} on the scenario (the tuned design re-simulated here, the others the
        tracking section's runs).
    brackets : dict
        {window: LimitWindow}: the tracking section's torque-limit brackets.
    ratios : dict
        {design name: {window: LimitRatio}}.
    bound_factor : float
        :data:`BOUND_FACTOR`.
    whole_over_lower : float or None
        The tuned design's whole-run entry / the lower bound (-).
    within_bound_factor : bool or None
        `whole_over_lower` <= `bound_factor`.
    whole_over_achievable : float or None
        Its whole-run entry / the optimal-control run's (-); None without that run.
    beats_achievable : bool or None
        `whole_over_achievable` < 1.
    best_grid : str or None
        The grid design with the smallest largest entry that stayed within the bounds.
    over_grid : float or None
        The tuned design's largest entry / that grid design's (-).
    beats_grid : bool or None
        `over_grid` < 1.
    over_configured : float or None
        The tuned design's largest entry / the configuration's SMC + UDE design's (-).
    beats_configured : bool or None
    plants : tuple of str
        The robust set's plants (plant 0 the scenario's).
    margins_1_s : tuple
        Per plant (continuous, sampled) margin of the coupled linearised loop (1/s): minus the rightmost
        eigenvalue's real part, and -ln(spectral radius) / T_s.
    worst_margin_1_s : float or None
    meets_margin : bool or None
        Every margin >= `required_margin_1_s`.
    record_margin_1_s : float or None
        The worst margin as the tune recorded it (1/s).
    robust_source : str
        Where the robust set's results come from ("re-run").
    robust_sensors : str
        The sensor profile the robust set's and the validation's runs measured the joint angles with, as the
        tune ran them (a tune against goals: the goal set's profile); "" for exact angles.
    robust_largest_percent : tuple
        The tuned design's largest entry on each plant, re-run here (%; inf for a run that left the bounds).
    record_largest_percent : tuple
        The same as the tune recorded it (%).
    robust_worst_percent : float or None
    robust_worst_plant : str or None
    robust_within_bounds : bool or None
        No run of the robust set left the bounds.
    reproduces_record : bool or None
        The re-run's per-plant entries and margins agree with the record within :data:`REPRODUCED_RTOL`.
    record_difference : float or None
        The largest relative difference between them (-) where it exceeds :data:`REPRODUCED_RTOL`; None within it
        (a difference below the tolerance is rounding, and depends on the machine).
    shaped : tuple or None
        (reference_window, reference_start) (s) of a design beyond the paper that tracks shaped references
        (:func:`udesmc.config.reference.shaped_reference`); None for a design that tracks the references.
    structure : str or None
        What the design is built of, by its structure (:func:`structure_text`), e.g. "coupled H0 (full matrix),
        first-order-hold estimator, torque allocation".
    validation : dict or None
        Its runs on plants the tune never saw (:meth:`udesmc.studies.tune.Validation.to_dict` without the rows):
        seed, plants, worst_percent, nominal_percent, worst_over_nominal, diverged, holds, ratio_limit.
    shaping : dict or None
        A design that tracks shaped references: the distance between them and the references
        (:meth:`udesmc.studies.shaping.ShapingOffset.to_dict`): the amplitude offset through the motion and its
        closed form 1 - sinc(w W / 2), and per window.
    own_error_percent : dict or None
        {window: per joint (%)}: such a design's error from the shaped references it tracks.
    start_shaped : ControllerOutcome or None
        Its start design with the same shaping, run on the scenario: what the shaping gives without the tuning.
    start_plain : ControllerOutcome or None
        Its start design as it is (tracking the references), on the scenario.
    """

    status: str
    origin: str = ""
    file: str = ""
    mismatch: tuple = ()
    tuned_for: dict = field(default_factory=dict)
    name: str | None = None
    design_file: str | None = None
    objective: str | None = None
    budget: int | None = None
    robust: int | None = None
    seed: int | None = None
    duration_s: float | None = None
    required_margin_1_s: float | None = None
    evaluations: int | None = None
    generations: int | None = None
    start_name: str | None = None
    start_value: float | None = None
    tune_value: float | None = None
    history: tuple = ()
    improvement_last_half_percent: float | None = None
    settled: bool | None = None
    roles: dict = field(default_factory=dict)
    outcomes: dict = field(default_factory=dict)
    brackets: dict = field(default_factory=dict)
    ratios: dict = field(default_factory=dict)
    bound_factor: float = BOUND_FACTOR
    whole_over_lower: float | None = None
    within_bound_factor: bool | None = None
    whole_over_achievable: float | None = None
    beats_achievable: bool | None = None
    best_grid: str | None = None
    over_grid: float | None = None
    beats_grid: bool | None = None
    over_configured: float | None = None
    beats_configured: bool | None = None
    plants: tuple = ()
    margins_1_s: tuple = ()
    worst_margin_1_s: float | None = None
    meets_margin: bool | None = None
    record_margin_1_s: float | None = None
    robust_source: str = ""
    robust_sensors: str = ""
    robust_largest_percent: tuple = ()
    record_largest_percent: tuple = ()
    robust_worst_percent: float | None = None
    robust_worst_plant: str | None = None
    robust_within_bounds: bool | None = None
    reproduces_record: bool | None = None
    record_difference: float | None = None
    shaped: tuple | None = None
    structure: str | None = None
    validation: dict | None = None
    shaping: dict | None = None
    own_error_percent: dict | None = None
    start_shaped: ControllerOutcome | None = None
    start_plain: ControllerOutcome | None = None


def _last_half_improvement(history) -> float | None:
    h = np.asarray(history, dtype=float).reshape(-1, 2)
    if len(h) == 0 or not np.isfinite(h[-1, 1]):
        return None
    half = h[h[:, 0] <= 0.5 * h[-1, 0]]
    if len(half) == 0 or not np.isfinite(half[-1, 1]) or half[-1, 1] <= 0:
        return None
    return float(100.0 * (half[-1, 1] - h[-1, 1]) / half[-1, 1])


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return float("inf")
    same = (a == b)                       # equal infinities too
    d = np.where(same, 0.0, np.abs(a - b) / np.maximum(np.abs(b), 1e-300))
    return float(np.max(d)) if d.size else 0.0


def tuned_findings(*, tuned, origin: str, file: str, design_file: str, tuned_run: ControllerOutcome, configured, grid: dict,
                   brackets: dict, margins, robust_rows, validation=None, shaping=None, own_error=None,
                   start_shaped=None, start_plain=None) -> TunedFindings:
    """:class:`TunedFindings` of a tuned design shown beside the other designs.

    Parameters
    ----------
    tuned : udesmc.studies.tune.TunedDesign
        The design file and its record.
    origin : str
        "given" or "shipped".
    file : str
        The design file as the report shows it.
    design_file : str
        Its copy in the report folder (relative path).
    tuned_run : ControllerOutcome
        The tuned design re-simulated on the scenario.
    configured : ControllerOutcome or None
        The configuration's SMC + UDE design's run (the tracking section's).
    grid : dict
        {name: ControllerOutcome} of the grid designs' runs (the tracking section's).
    brackets : dict
        {window: LimitWindow} (the tracking section's).
    margins : array_like, shape (P, 2)
        Per plant of the robust set (continuous, sampled) margin (1/s)
        (:func:`udesmc.studies.tune.plant_margins`).
    robust_rows : array_like, shape (P, K)
        The tuned design's Table 5 row on each plant, re-run (%; inf for a run that left the bounds).
    validation : udesmc.studies.tune.Validation, optional
        Its runs on plants the tune never saw.
    shaping : udesmc.studies.shaping.ShapingOffset, optional
        For a design that tracks shaped references: how far they lie from the references.
    own_error : dict, optional
        {window: per joint (%)}: its error from the shaped references.
    start_shaped : ControllerOutcome, optional
        Its start design with the same shaping, on the scenario.
    start_plain : ControllerOutcome, optional
        Its start design as it is, on the scenario.

    Returns
    -------
    TunedFindings
    """
    o = tuned.options
    name = tuned_run.name
    outs = {name: tuned_run}
    if configured is not None:
        outs[configured.name] = configured
    outs.update(grid)
    ratios = {k: limit_ratios(v, brackets) for k, v in outs.items()} if brackets else {}
    whole = ratios.get(name, {}).get("whole")
    ok_grid = {k: v for k, v in grid.items() if not v.diverged}
    best_grid = min(ok_grid, key=lambda k: ok_grid[k].largest_percent) if ok_grid else None
    mine = tuned_run.largest_percent
    over_grid = mine / ok_grid[best_grid].largest_percent if best_grid and not tuned_run.diverged else None
    over_conf = (mine / configured.largest_percent if configured is not None and not tuned_run.diverged
                 and configured.largest_percent > 0 else None)
    m = np.asarray(margins, dtype=float).reshape(-1, 2)
    R = np.asarray(robust_rows, dtype=float)
    largest = R.max(axis=1) if R.size else np.array([])
    finite = np.isfinite(largest)
    worst_i = int(np.argmax(np.where(finite, largest, np.inf))) if len(largest) else None
    diff = max(_rel(largest, tuned.largest_percent), _rel(float(np.min(m)), tuned.margin) if m.size else 0.0)
    imp = _last_half_improvement(tuned.history)
    rec = tuned.record["problem"]
    return TunedFindings(
        status="shown", origin=origin, file=file, tuned_for={k: {"name": rec[k]["name"],
                                                                       "source": rec[k].get("source", "")}
                                                                   for k in ("robot", "scenario")},
        name=name, design_file=design_file, objective=o.objective, budget=o.budget, robust=o.robust, seed=o.seed,
        duration_s=o.duration, required_margin_1_s=float(o.margin),
        evaluations=int(tuned.record.get("evaluations", int(tuned.history[-1, 0]) if len(tuned.history) else 0)),
        generations=int(tuned.record.get("generations", len(tuned.history))), start_name=tuned.start.name,
        start_value=float(tuned.start_value), tune_value=float(tuned.value),
        history=tuple((float(e), float(v)) for e, v in tuned.history),
        improvement_last_half_percent=imp, settled=None if imp is None else bool(imp < SETTLED_PERCENT),
        roles={"tuned": name, "configured": None if configured is None else configured.name,
               "grid": tuple(grid)},
        outcomes=outs, brackets=dict(brackets), ratios=ratios,
        whole_over_lower=None if whole is None else whole.over_lower,
        within_bound_factor=None if whole is None or whole.over_lower is None
        else bool(whole.over_lower <= BOUND_FACTOR),
        whole_over_achievable=None if whole is None else whole.over_achievable,
        beats_achievable=None if whole is None or whole.over_achievable is None else bool(whole.over_achievable < 1.0),
        best_grid=best_grid, over_grid=over_grid, beats_grid=None if over_grid is None else bool(over_grid < 1.0),
        over_configured=over_conf, beats_configured=None if over_conf is None else bool(over_conf < 1.0),
        plants=tuple(tuned.plants), margins_1_s=tuple((float(a), float(b)) for a, b in m),
        worst_margin_1_s=float(np.min(m)) if m.size else None,
        meets_margin=bool(m.size and np.min(m) >= o.margin), record_margin_1_s=float(tuned.margin),
        robust_source="re-run", robust_sensors=o.goals.sensors if o.goals is not None else "",
        robust_largest_percent=_t(largest), record_largest_percent=_t(tuned.largest_percent),
        robust_worst_percent=None if worst_i is None else float(largest[worst_i]),
        robust_worst_plant=None if worst_i is None else tuned.plants[worst_i],
        robust_within_bounds=bool(np.all(finite)), reproduces_record=bool(diff <= REPRODUCED_RTOL),
        record_difference=diff if diff > REPRODUCED_RTOL else None, shaped=_shaped(tuned.design), structure=structure_text(tuned.design),
        validation=None if validation is None else {k: v for k, v in validation.to_dict().items()
                                                    if k != "rows_percent"},
        shaping=None if shaping is None else shaping.to_dict(),
        own_error_percent=None if own_error is None else {k: _t(v) for k, v in own_error.items()},
        start_shaped=start_shaped, start_plain=start_plain)
