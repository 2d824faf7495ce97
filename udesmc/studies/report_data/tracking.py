"""The tracking section's findings: Table 5, the estimator variants, the sound designs and the comparison with the
paper.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..paper import PAPER_TABLE5
from .base import MOMENTUM_TOLERANCE, VALUES_TOLERANCE, ToDict, _t, beyond_tolerance
from .brackets import LimitBound
from .designs import design_name, main_design, paper_configuration_reason, roles
from .windows import ControllerOutcome, StartStopPeaks, outcome, start_stop_peaks

__all__ = ["EstimatorVariant", "DesignOutcome", "design_outcome", "TrackingFindings", "tracking_findings"]


@dataclass(frozen=True)
class EstimatorVariant(ToDict):
    """A paper UDE controller run with its estimators fed the "commanded" or the "saturated" (applied) torque.

    Feeding the applied torque is the UDE's anti-windup (the estimate then never absorbs the clipped part).

    Parameters
    ----------
    controller : str
        The design name.
    estimator_torque : str
        "commanded" or "saturated".
    table5_percent : tuple
        (%).
    largest_percent : float
        (%).
    left_bounds : bool
    left_bounds_at_s : float or None
        (s).
    """

    controller: str
    estimator_torque: str
    table5_percent: tuple
    largest_percent: float
    left_bounds: bool
    left_bounds_at_s: float | None


@dataclass(frozen=True)
class DesignOutcome(ToDict):
    """A design beyond the paper run on the scenario: its name, linear margins and run.

    Parameters
    ----------
    name : str
        :func:`design_name`.
    nominal : str
        "diagonal" or "coupled".
    hold : str
    lam_1_s : float
        (1/s).
    eta0_rad_s2 : float
        (rad/s^2).
    margin_1_s, sampled_margin_1_s : float
        Coupled-loop margins (1/s).
    linearly_stable : bool
    gain_ratio_range : tuple
        Effective gains r.
    predicted_percent : tuple
        Predicted steady-state error (%).
    torque_handling : str
        "allocation" or "clipping".
    run : ControllerOutcome
    joints_better_than_printed : int
        Joints better than the main design's run.
    joints_better_than_paper : int or None
        Joints better than the paper's SMC + UDE row (None when not comparable).
    """

    name: str
    nominal: str
    hold: str
    lam_1_s: float
    eta0_rad_s2: float
    margin_1_s: float
    sampled_margin_1_s: float
    linearly_stable: bool
    gain_ratio_range: tuple
    predicted_percent: tuple
    torque_handling: str
    run: ControllerOutcome
    joints_better_than_printed: int
    joints_better_than_paper: int | None


def design_outcome(sound, printed_row, paper_row=None) -> DesignOutcome:
    """:class:`DesignOutcome` of a :class:`~udesmc.studies.sound.SoundDesign` beside the printed gains' row (%)
    and the paper's (None when the configuration is not the paper's).

    Parameters
    ----------
    sound : SoundDesign
    printed_row : array_like
        The main design's Table 5 row (%).
    paper_row : array_like, optional
        The paper's SMC + UDE row (%).

    Returns
    -------
    DesignOutcome
    """
    d = sound.design
    o = outcome(sound.result)
    row = np.asarray(o.table5_percent)
    return DesignOutcome(
        name=design_name(d), nominal=d.nominal, hold=d.hold, lam_1_s=float(d.lam[0]), eta0_rad_s2=float(d.eta0[0]),
        margin_1_s=float(d.margin), sampled_margin_1_s=float(d.sampled_margin),
        linearly_stable=bool(min(d.margin, d.sampled_margin) > 0), gain_ratio_range=_t(d.gain_ratio_range),
        predicted_percent=_t(100.0 * np.asarray(d.predicted_ratio)),
        torque_handling="allocation" if sound.torque_limit else "clipping", run=o,
        joints_better_than_printed=int(np.sum(row < np.asarray(printed_row))),
        joints_better_than_paper=None if paper_row is None else int(np.sum(row < paper_row)))


@dataclass(frozen=True)
class TrackingFindings(ToDict):
    """The tracking section's verdicts (the configuration's designs on the scenario, and the designs beyond the paper).

    Parameters
    ----------
    n_joints : int
    paper_configuration : bool
        Robot, scenario and designs are the paper's (:func:`is_paper_configuration`).
    not_comparable_reason : str
        Why the paper's Table 5 values do not apply ("" when they do).
    nominal_b : str
        The nominal model of the main design (:func:`main_design`).
    estimator_torque : str
        What its estimators take.
    kinds : dict
        {design name: kind}.
    roles : dict
        {kind: design name}: the rows the paper's claims compare (:func:`roles`).
    outcomes : dict
        {design name: ControllerOutcome}.
    winner_per_joint : tuple
        The design name with the smallest entry per joint.
    ranking : tuple
        By the largest entry, best first (runs that left the bounds last).
    smc_ude_joints_won : int or None
        Joints won by the SMC + UDE design (None without one).
    ranking_claim_holds : bool or None
        The SMC + UDE design best on every joint (None without one, or without a baseline).
    paper_table5_percent : dict or None
        {design name: the paper's row (%)}, only for the paper's configuration.
    ratio_to_paper : tuple or None
        SMC + UDE run / paper per joint.
    values_reproduced : bool or None
        Every entry within :data:`VALUES_TOLERANCE` of the paper's.
    paper_rows_below_bound : tuple
        Designs whose paper row no controller can reach.
    linear_inside : dict
        {design name: per joint, r inside the stable range}.
    unstable_by_linear : tuple
    peaks : StartStopPeaks or None
        Of the SMC + UDE design (None without one).
    estimator_variants : tuple of EstimatorVariant
    within_bounds_under : tuple
        The estimator-torque conventions under which no UDE design left the bounds.
    bound : LimitBound
    chattering_smc_ude_Nm, chattering_smc_Nm : float or None
        Largest total variation of tau (N m) of the SMC + UDE and the SMC designs.
    observer_error_percent : float or None
        The SMC + UDE design's observer (:data:`OBSERVER_TOLERANCE_PERCENT`).
    designs : tuple of DesignOutcome
        The sound designs beyond the paper.
    best_design : str or None
    momentum_drift_without_eq40 : float or None
        Largest component (kg m/s or kg m^2/s) with internal torques only, where it exceeds
        :data:`MOMENTUM_TOLERANCE`; None within it (the integrator's and rounding's drift, which differs between
        machines in its last digits).
    momentum_drift_with_eq40 : float
        Largest component (kg m/s or kg m^2/s).
    design_errors : dict
        {kind: message} of the sound designs the tools did not find.
    zoh_counterpart : DesignOutcome or None
        The best design's lam and eta0 with the zero-order-hold estimator.
    design_files : dict
        {sound design kind: path of its design file relative to the report folder}.
    brackets : dict
        {window: LimitWindow}: the torque limit bracketed over the windows beside every row.
    """

    n_joints: int
    paper_configuration: bool
    not_comparable_reason: str
    nominal_b: str
    estimator_torque: str
    kinds: dict
    roles: dict
    outcomes: dict
    winner_per_joint: tuple
    ranking: tuple
    smc_ude_joints_won: int | None
    ranking_claim_holds: bool | None
    paper_table5_percent: dict | None
    ratio_to_paper: tuple | None
    values_reproduced: bool | None
    paper_rows_below_bound: tuple
    linear_inside: dict
    unstable_by_linear: tuple
    peaks: StartStopPeaks | None
    estimator_variants: tuple
    within_bounds_under: tuple
    bound: LimitBound
    chattering_smc_ude_Nm: float | None
    chattering_smc_Nm: float | None
    observer_error_percent: float | None
    designs: tuple
    best_design: str | None
    momentum_drift_without_eq40: float | None
    momentum_drift_with_eq40: float
    design_errors: dict = field(default_factory=dict)
    zoh_counterpart: DesignOutcome | None = None
    design_files: dict = field(default_factory=dict)
    brackets: dict = field(default_factory=dict)


def _winners(outcomes: dict, K: int) -> tuple:
    names = list(outcomes)
    rows = np.array([outcomes[n].table5_percent for n in names])
    return tuple(names[int(i)] for i in np.argmin(rows, axis=0)) if len(names) else ("",) * K


def _observer_error_percent(result) -> float:
    """max_t,i |x_hat2 - theta_dot| in % of the largest reference rate (the SMC + UDE run's observer)."""
    n = len(result.rate_hat)
    err = np.abs(result.rate_hat - result.theta_dot[:n])
    scale = float(np.max(np.abs(result.ref[1])))
    return 100.0 * float(np.max(err)) / scale if scale > 0 else float("nan")


def tracking_findings(*, study, comparison, designs, params, variants: dict, sounds: dict, sound_errors: dict,
                      bound: LimitBound, momentum, design_files: dict | None = None,
                      brackets: dict | None = None) -> TrackingFindings:
    """:class:`TrackingFindings` from the runs of the report's tracking section.

    Parameters
    ----------
    study : Study
        The designs on the scenario (keyed by design name).
    comparison : dict
        {design name: JointComparison} (:func:`udesmc.studies.paper.linear_comparison`).
    designs : sequence of Design
        The designs of `study`, in order.
    params : RobotParams
    variants : dict
        {estimator_torque: Study} of the UDE designs with each estimator torque.
    sounds : dict
        {"coupled" | "diagonal": SoundDesign}.
    sound_errors : dict
        {kind: message}.
    bound : LimitBound
    momentum : Study
        The designs with Eq. (40) off (momentum conserved).
    design_files : dict, optional
        {sound design kind: relative path of its design file}.
    brackets : dict, optional
        {window: LimitWindow} (:func:`limit_windows`).

    Returns
    -------
    TrackingFindings
    """
    designs = list(designs)
    setup = study.setup
    sc = setup.scenario
    K = setup.n_joints
    reason = paper_configuration_reason(params, sc, designs)
    paper = reason == ""
    kinds = {d.name: d.kind for d in designs}
    role = roles(designs)
    main = main_design(designs)
    sud = role.get("smc-ude")
    outs = {k: outcome(study[k]) for k in study.names}
    winners = _winners(outs, K)
    ranking = tuple(sorted(outs, key=lambda k: (outs[k].diverged, outs[k].largest_percent)))
    won = None if sud is None else sum(1 for w in winners if w == sud)
    ranking_holds = None if sud is None or len(outs) < 2 else won == K
    paper_rows = {k: PAPER_TABLE5[kinds[k]] for k in outs} if paper else None
    ratio = _t(np.asarray(outs[sud].table5_percent) / np.asarray(PAPER_TABLE5["smc-ude"])) \
        if paper and sud is not None else None
    reproduced = None
    below = ()
    if paper:
        rel = [np.max(np.abs(np.asarray(outs[k].table5_percent) / np.asarray(v) - 1.0)) for k, v in paper_rows.items()]
        reproduced = bool(max(rel) <= VALUES_TOLERANCE)
        below = tuple(k for k, v in paper_rows.items() if max(v) < bound.row_percent)
    inside = {k: tuple(bool(x) for x in c.inside) for k, c in comparison.items()}
    var = []
    for torque, vs in variants.items():
        for k in vs.names:
            o = outcome(vs[k])
            var.append(EstimatorVariant(k, torque, o.table5_percent, o.largest_percent, o.diverged, o.diverged_at_s))
    paper_row = np.asarray(PAPER_TABLE5["smc-ude"]) if paper else None
    printed = np.asarray(outs[main.name].table5_percent)
    found = [design_outcome(s, printed, paper_row) for s in sounds.values()]
    ok = [d for d in found if not d.run.diverged]
    best = min(ok, key=lambda d: d.run.largest_percent).name if ok else None
    sd = next((d for d in designs if d.name == sud), None)
    smc = role.get("smc")
    return TrackingFindings(
        n_joints=K, paper_configuration=paper, not_comparable_reason=reason, nominal_b=main.structure.nominal,
        estimator_torque=main.structure.estimator_torque, kinds=kinds, roles=role, outcomes=outs,
        winner_per_joint=winners, ranking=ranking, smc_ude_joints_won=won, ranking_claim_holds=ranking_holds,
        paper_table5_percent={k: _t(v) for k, v in paper_rows.items()} if paper else None,
        ratio_to_paper=ratio, values_reproduced=reproduced, paper_rows_below_bound=below,
        linear_inside=inside, unstable_by_linear=tuple(k for k, v in inside.items() if not all(v)),
        peaks=None if sd is None else start_stop_peaks(setup.reference, sc.reference.amplitude, sd.lam, sd.eta0,
                                                       sc.reference.stop_time),
        estimator_variants=tuple(var),
        within_bounds_under=tuple(tq for tq in variants if not any(v.left_bounds for v in var
                                                                  if v.estimator_torque == tq)),
        bound=bound,
        chattering_smc_ude_Nm=None if sud is None else outs[sud].tv_tau_Nm,
        chattering_smc_Nm=None if smc is None else outs[smc].tv_tau_Nm,
        observer_error_percent=None if sud is None else _observer_error_percent(study[sud]),
        designs=tuple(found), best_design=best,
        momentum_drift_without_eq40=beyond_tolerance(max(float(np.max(momentum[k].metrics.momentum_drift))
                                                for k in momentum.names), MOMENTUM_TOLERANCE),
        momentum_drift_with_eq40=max(float(np.max(study[k].metrics.momentum_drift)) for k in study.names),
        design_errors=dict(sound_errors), design_files=dict(design_files or {}), brackets=dict(brackets or {}))
