"""The stability section's findings: Eq. (39) per joint, the mismatch and sampling analysis, the coupled loop."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import ToDict, _t
from .designs import design_name

__all__ = ["LoopVerdict", "StabilityFindings", "stability_findings", "filter_joint_rule"]


def filter_joint_rule(eq39) -> tuple[int, str]:
    """The joint whose filters the report shows (0-based) and the rule that chose it.

    The first joint with a defective double eigenvalue of Eq. (39) (an observer pole at -1/t_f, the case
    where numerics are hardest); without one, the last joint.

    Parameters
    ----------
    eq39 : Eq39Verification

    Returns
    -------
    (int, str)
        The 0-based joint and the rule.
    """
    for jv in eq39.joints:
        if np.max(jv.multiplicity) > 1:
            return jv.joint - 1, "the first joint with a defective double eigenvalue of Eq. (39)"
    return len(eq39.joints) - 1, "the last joint (no joint has a repeated eigenvalue)"


@dataclass(frozen=True)
class LoopVerdict(ToDict):
    """A coupled loop's verdict: stable iff its deciding (rightmost) eigenvalue's real part is < 0 (1/s).

    Parameters
    ----------
    name : str
        The loop's label ("<design>, b <method>", or a design beyond the paper).
    stable : bool
    deciding_real_part_1_s : float
        (1/s).
    """

    name: str
    stable: bool
    deciding_real_part_1_s: float


@dataclass(frozen=True)
class StabilityFindings(ToDict):
    """The stability section's verdicts.

    Parameters
    ----------
    n_joints : int
    eq39_confirmed : bool
        Eq. (39) confirmed on every joint.
    eq39_max_error_1_s : float or None
        Largest eigenvalue error (1/s) where Eq. (39) is not confirmed; None when it is (every error within its
        tolerance: the errors are rounding, and depend on the machine).
    eq39_tolerance_1_s : float
        The largest of the roots' multiplicity-aware tolerances the errors were checked against (1/s).
    defective_joints : tuple
        1-based joints with a defective double eigenvalue.
    defective_pole_1_s : float or None
        -1/t_f of the first (1/s).
    defective_max_error_1_s : float or None
        (1/s) where Eq. (39) is not confirmed on those joints; None otherwise.
    defective_tolerance_1_s : float or None
        The largest tolerance on those joints (1/s; about sqrt(eps) relative for a double root).
    asymptotic : bool
        False when Eq. (39)'s rightmost eigenvalue is 0 (marginal).
    eq39_rightmost_real_1_s : float
        (1/s).
    linearised_slowest_1_s : tuple
        Per joint, with the switching term linearised (1/s).
    linearised_time_constant_s : float
        (s).
    reference_period_s : float
        (s).
    filter_joint : int
        1-based joint whose filters are shown.
    filter_joint_rule : str
    filter_bandwidth_rad_s, implemented_bandwidth_rad_s : float
        -3 dB points of G_f and of the implemented filter (rad/s).
    implemented_peak_dB : float
    attenuation_at_reference, implemented_attenuation_at_reference : float
        abs(1 - G) at the reference frequency.
    implemented_pair_real_1_s : tuple
        Real part of the implemented estimator's complex pair per joint (1/s; NaN without a pair).
    stable_r_continuous, stable_r_sampled : tuple
        Per joint stable (r_min, r_max).
    joints_leaving_range : tuple
        1-based joints whose r with the paper's b leaves the range.
    max_sample_time_ms : float
        The smallest over joints of the largest stable T_s (ms).
    max_sample_time_joint : int
        1-based.
    max_sample_time_per_joint_ms : tuple
        (ms).
    sample_time_ms : float
        The scenario's T_s (ms).
    loops : tuple of LoopVerdict
        The coupled loops on the true robot.
    paper_loop_robust : bool
        The SMC + UDE design with its own b stable on the +20 % robot.
    paper_loop_deciding_real_1_s : float
        (1/s).
    """

    n_joints: int
    eq39_confirmed: bool
    eq39_max_error_1_s: float | None
    eq39_tolerance_1_s: float
    defective_joints: tuple
    defective_pole_1_s: float | None
    defective_max_error_1_s: float | None
    defective_tolerance_1_s: float | None
    asymptotic: bool
    eq39_rightmost_real_1_s: float
    linearised_slowest_1_s: tuple
    linearised_time_constant_s: float
    reference_period_s: float
    filter_joint: int
    filter_joint_rule: str
    filter_bandwidth_rad_s: float
    implemented_bandwidth_rad_s: float
    implemented_peak_dB: float
    attenuation_at_reference: float
    implemented_attenuation_at_reference: float
    implemented_pair_real_1_s: tuple
    stable_r_continuous: tuple
    stable_r_sampled: tuple
    joints_leaving_range: tuple
    max_sample_time_ms: float
    max_sample_time_joint: int
    max_sample_time_per_joint_ms: tuple
    sample_time_ms: float
    loops: tuple
    paper_loop_robust: bool
    paper_loop_deciding_real_1_s: float


def stability_findings(study, scenario) -> StabilityFindings:
    """:class:`StabilityFindings` of a :class:`~udesmc.studies.stability.StabilityStudy`.

    Parameters
    ----------
    study : StabilityStudy
    scenario : Scenario

    Returns
    -------
    StabilityFindings
    """
    eq = study.eq39
    defective = [jv for jv in eq.joints if np.max(jv.multiplicity) > 1]
    rightmost = max(float(np.max(np.real(jv.predicted))) for jv in eq.joints)
    lin = [float(np.max(np.real(jv.linearised))) for jv in eq.joints]
    tfs = study.eq39.params.tf
    pair = []
    for jv in eq.joints:
        c = [abs(z.real) for z in np.asarray(jv.implemented) if abs(z.imag) > 0]
        pair.append(-min(c) if c else np.nan)
    f = study.filters
    over = [j + 1 for j in range(len(eq.joints))
            if study.spread["paper"].r_max[j] > study.sweep.r_range[j, 1]]
    loops = {label: c for label, c in study.coupled.items()}
    if study.proposed_coupled is not None:
        loops[design_name(study.proposed)] = study.proposed_coupled
    if study.proposed_full_coupled is not None:
        loops[design_name(study.proposed_full)] = study.proposed_full_coupled
    verdicts = tuple(LoopVerdict(k, bool(c.stable), float(c.worst)) for k, c in loops.items())
    paper = study.coupled[study.design_loop_label]
    return StabilityFindings(
        n_joints=len(eq.joints), eq39_confirmed=bool(eq.ok),
        eq39_max_error_1_s=None if eq.ok else max(float(jv.max_error) for jv in eq.joints),
        eq39_tolerance_1_s=max(float(np.max(jv.tolerance)) for jv in eq.joints),
        defective_joints=tuple(jv.joint for jv in defective),
        defective_pole_1_s=float(-1.0 / tfs[defective[0].joint - 1]) if defective else None,
        defective_max_error_1_s=(max(float(jv.max_error) for jv in defective)
                                 if defective and not all(jv.ok for jv in defective) else None),
        defective_tolerance_1_s=max(float(np.max(jv.tolerance)) for jv in defective) if defective else None,
        asymptotic=rightmost < 0, eq39_rightmost_real_1_s=rightmost,
        linearised_slowest_1_s=_t(lin), linearised_time_constant_s=float(-1.0 / max(lin)),
        reference_period_s=float(2 * np.pi / scenario.reference.frequency),
        filter_joint=study.filter_joint + 1, filter_joint_rule=study.filter_joint_rule,
        filter_bandwidth_rad_s=float(f.bandwidth["G_f"]), implemented_bandwidth_rad_s=float(f.bandwidth["G_impl"]),
        implemented_peak_dB=float(20 * np.log10(np.max(f.magnitude["G_impl"]))),
        attenuation_at_reference=float(f.attenuation["1 - G_f"]),
        implemented_attenuation_at_reference=float(f.attenuation["1 - G_impl"]),
        implemented_pair_real_1_s=_t(pair),
        stable_r_continuous=tuple(_t(r) for r in study.sweep.r_range),
        stable_r_sampled=tuple(_t(r) for r in study.sweep.r_range_sampled),
        joints_leaving_range=tuple(over),
        max_sample_time_ms=1e3 * float(np.min(study.max_sample_time)),
        max_sample_time_joint=int(np.argmin(study.max_sample_time)) + 1,
        max_sample_time_per_joint_ms=_t(1e3 * np.asarray(study.max_sample_time)), sample_time_ms=1e3 * study.sample_time,
        loops=verdicts, paper_loop_robust=bool(paper.stable), paper_loop_deciding_real_1_s=float(paper.worst))
