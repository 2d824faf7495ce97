"""What the report found, computed before anything is written: typed results with their verdicts.

Each report section is computed here into a frozen dataclass (numbers AND verdicts as fields,
``to_dict()`` for the section's JSON); :mod:`udesmc.report` only formats those fields.

* :func:`is_paper_configuration` - whether the paper's Table 5 values apply (the one rule,
  :func:`udesmc.studies.defaults.is_paper_configuration`, which :class:`~udesmc.studies.defaults.Configuration` uses too).
* :func:`roles`, :func:`main_design`, :func:`run_report_designs` - the configuration's designs: the SMC + UDE,
  PD + UDE and SMC rows by kind, and their runs, each with its own structure.
* :func:`sound_design_file` - a sound design as the design file that reproduces its run.
* :func:`phase_windows` - the start / tracking / stop windows of a run (defined once).
* :func:`outcome` - one controller's run as a :class:`ControllerOutcome`.
* :func:`stability_findings`, :func:`tracking_findings` - the sections' results.
* :func:`claims` - the summary table of the paper's claims, each with its verdict.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..util import ToDict
from .optimal import window_span

__all__ = ["PHASES", "Progress", "is_paper_configuration", "paper_configuration_reason", "phase_windows",
           "phase_percent", "ControllerOutcome", "outcome", "StartStopPeaks", "start_stop_peaks", "LoopVerdict",
           "StabilityFindings", "stability_findings", "EstimatorVariant", "LimitBound", "limit_bound",
           "LIMIT_WINDOWS", "BOUND_WINDOWS", "limit_span", "LimitWindow", "limit_windows", "LimitRatio", "limit_ratios",
           "DesignOutcome", "design_outcome", "TrackingFindings", "tracking_findings", "Claim", "claims",
           "filter_joint_rule", "KIND_TEXT", "roles", "main_design", "design_loop", "with_nominal", "other_nominal",
           "flipped_estimator_torque", "run_report_designs", "sound_design_file", "design_name", "design_dict",
           "OBSERVER_TOLERANCE_PERCENT", "VALUES_TOLERANCE", "LimitCycleFindings", "limit_cycle_findings",
           "CampaignFindings", "campaign_findings", "TunedFindings", "tuned_findings", "BOUND_FACTOR",
           "SETTLED_PERCENT", "REPRODUCED_RTOL", "structure_text", "MOMENTUM_TOLERANCE", "beyond_tolerance"]

#: The parts of a run, in order: the start transient, tracking, and from the references' stop to the end.
PHASES = ("start", "tracking", "stop")

#: Progress callback: ``progress(step_label, done, total)``; the library never prints.
Progress = Callable[[str, int, int], None]

#: The observer claim holds when its rate error stays within this fraction of the largest reference rate (%).
OBSERVER_TOLERANCE_PERCENT = 10.0
#: Table 5's values count as reproduced when every entry is within this relative distance of the paper's.
VALUES_TOLERANCE = 0.25
#: With internal torques only the momentum is conserved when its drift stays within this (kg m/s, kg m^2/s).
MOMENTUM_TOLERANCE = 1e-6


def beyond_tolerance(value: float, tolerance: float) -> float | None:
    """`value` where it exceeds `tolerance`, else None: a figure that is only rounding below its tolerance is not
    kept (its digits differ between machines), its verdict is.

    Parameters
    ----------
    value, tolerance : float

    Returns
    -------
    float or None
    """
    return float(value) if value > tolerance else None


def _t(v) -> tuple:
    return tuple(float(x) for x in np.asarray(v, dtype=float).ravel())


# --- the configuration and the designs ------------------------------------------------------------------
def is_paper_configuration(params, scenario, designs=None) -> bool:
    """True when robot, scenario and designs are the paper's: :func:`udesmc.studies.defaults.is_paper_configuration`.

    Parameters
    ----------
    params : RobotParams
    scenario : Scenario
    designs : sequence of Design or None
        None: the designs are not part of the question.

    Returns
    -------
    bool
    """
    from .defaults import is_paper_configuration as rule

    return rule(params, scenario, designs)


def paper_configuration_reason(params, scenario, designs=None) -> str:
    """Why the configuration is not the paper's ("" when it is): :func:`udesmc.studies.defaults.paper_configuration_reason`.

    Parameters
    ----------
    params : RobotParams
    scenario : Scenario
    designs : sequence of Design or None

    Returns
    -------
    str
    """
    from .defaults import paper_configuration_reason as rule

    return rule(params, scenario, designs)


#: How a design's kind reads in the report.
KIND_TEXT = {"smc": "SMC", "pd-ude": "PD + UDE", "smc-ude": "SMC + UDE"}


def roles(designs) -> dict:
    """{kind: name} of the first design of each kind: the rows the paper's claims compare.

    The SMC + UDE row is the first ``smc-ude`` design, the baselines the first ``smc`` and ``pd-ude``
    designs, whatever their names.

    Parameters
    ----------
    designs : sequence of Design

    Returns
    -------
    dict
        Only the kinds that are given.
    """
    out = {}
    for d in designs:
        out.setdefault(d.kind, d.name)
    return out


def main_design(designs):
    """The design whose structure the report's set-up takes: the first SMC + UDE design, else the first.

    Parameters
    ----------
    designs : sequence of Design

    Returns
    -------
    Design
    """
    designs = list(designs)
    return next((d for d in designs if d.kind == "smc-ude"), designs[0])


def design_loop(design, b, linearise_switching: bool = False):
    """The linear loop parameters (:class:`udesmc.linear.LoopParameters`) of a UDE `design` with nominal gains `b`.

    Parameters
    ----------
    design : Design
        Of kind "pd-ude" or "smc-ude".
    b : array_like, shape (K,)
        Nominal input gains b_ii (1/(kg m^2)), Eq. (10).
    linearise_switching : bool
        k sgn(s) ~ eta0 s near s = 0.

    Returns
    -------
    LoopParameters
        Its ``law`` is the design's kind (what :func:`udesmc.linear.verify_eq39` reads).
    """
    from ..control.controllers import PDUDE, SMCUDE
    from ..linear.joint import LoopParameters

    b = np.asarray(b, dtype=float)
    if design.kind == "smc-ude":
        c = SMCUDE(design.lam, design.eta0, design.D, design.tf, design.observer_poles, b, None,
                   design.structure.hold, observer_gain=design.observer_gain)
    else:
        c = PDUDE(design.kp, design.kd, design.tf, design.observer_poles, b, None, design.structure.hold,
                  observer_gain=design.observer_gain)
    return LoopParameters.from_controller(c, linearise_switching)   # law = the kind ("smc-ude" or "pd-ude")


def with_nominal(design, nominal: str):
    """`design` with its nominal model replaced by the method `nominal` of Eq. (9)-(10).

    Parameters
    ----------
    design : Design
    nominal : {"paper", "free_floating", "coupled"}

    Returns
    -------
    Design
    """
    st = dataclasses.replace(design.structure, nominal=nominal, b=None, H0=None)
    return dataclasses.replace(design, structure=st)


def other_nominal(design) -> str:
    """The other b of Eq. (9)-(10) the report compares with: "free_floating" for a design on the paper's b,
    else "paper".

    Parameters
    ----------
    design : Design

    Returns
    -------
    str
    """
    return "free_floating" if design.structure.nominal == "paper" else "paper"


def flipped_estimator_torque(design):
    """`design` with its estimators fed the other torque ("commanded" <-> "saturated").

    Parameters
    ----------
    design : Design

    Returns
    -------
    Design
    """
    st = design.structure
    flip = "commanded" if st.estimator_torque == "saturated" else "saturated"
    return dataclasses.replace(design, structure=dataclasses.replace(st, estimator_torque=flip))


def run_report_designs(setup, designs, **options):
    """Run `designs` on `setup`, each with its own structure, as one Study keyed by design name.

    Designs that share the set-up's nominal model and their estimator feed and anti-windup run
    batched in one :func:`udesmc.sim.engine.run` (as the report always ran the paper's three), every
    other design on its own (:func:`udesmc.sim.design.run_designs`); each controller is the one
    :func:`udesmc.sim.design.build_controller` makes of its design.

    Parameters
    ----------
    setup : ScenarioSetup
    designs : sequence of Design
        Distinct names.
    **options
        Passed to :func:`udesmc.sim.engine.run` (duration, substeps).

    Returns
    -------
    Study
        ``study[design.name]`` in the order of `designs`; its setup the first design's.
    """
    from ..sim.design import build_controller, design_setup, run_designs
    from ..sim.engine import run
    from ..sim.results import Study

    designs = list(designs)
    groups = []
    for d in designs:
        st = d.structure
        key = (st.estimator_torque, st.anti_windup)
        if design_setup(d, setup) is setup and groups and groups[-1][0] == key:
            groups[-1][1].append(d)
        else:
            groups.append((key if design_setup(d, setup) is setup else None, [d]))
    results, wall = {}, 0.0
    for key, ds in groups:
        if key is None:
            part = run_designs(setup, ds, **options)
        else:
            part = run(setup, [build_controller(d, setup) for d in ds], estimator_torque=key[0],
                       anti_windup=key[1], keep_going=True, **options)
        results.update(part.results)
        wall += part.wall_s
    return Study({d.name: results[d.name] for d in designs}, design_setup(designs[0], setup), wall_s=wall)


def sound_design_file(sound, name: str, scenario):
    """A sound design (:class:`~udesmc.studies.sound.SoundDesign`) as the design file that reproduces its run.

    Built by :func:`udesmc.studies.defaults.design_from_proposal`, with the torque handling and the
    estimator feed the report's run used (the scenario's options).

    Parameters
    ----------
    sound : SoundDesign
    name : str
        The design's name in the file.
    scenario : Scenario
        The scenario the design ran in.

    Returns
    -------
    Design
    """
    from .defaults import design_from_proposal

    c = scenario.controller
    return design_from_proposal(sound.design, name, torque="allocate" if sound.torque_limit is not None else "clip",
                                estimator_torque=c.estimator_torque, anti_windup=bool(c.anti_windup))


# --- windows of a run -----------------------------------------------------------------------------------
def phase_windows(reference_spec, duration: float) -> dict:
    """{phase: (t0, t1)} (s): "start" the first quarter of the references' active time (3 s for the paper's
    12 s), "tracking" up to the stop, "stop" from the stop to the end of the run.

    Parameters
    ----------
    reference_spec : ReferenceSpec
        Its ``stop_time`` (s).
    duration : float
        The run (s).

    Returns
    -------
    dict
        {"start" | "tracking" | "stop": (t0, t1)} (s).
    """
    stop = float(min(reference_spec.stop_time, duration))
    t1 = 0.25 * stop
    return {"start": (0.0, t1), "tracking": (t1, stop), "stop": (stop, float(duration))}


def phase_percent(result, windows: dict) -> dict:
    """{phase: (K,) 100 max|e_i| / A_i (%) over the window}; NaN where the window holds no sample.

    Parameters
    ----------
    result : TrackingResult
    windows : dict
        From :func:`phase_windows` (s).
        A window is half-open, [t0, t1), except where it ends the run: then it holds the last sample too (the
        convention of the torque-limit bound's sample count, :mod:`udesmc.studies.optimal`).

    Returns
    -------
    dict
        {phase: (K,) array (%)}.
    """
    amp = np.asarray(result.setup.scenario.reference.amplitude, dtype=float)
    e = np.abs(result.error)
    end = float(result.setup.scenario.duration)
    out = {}
    for name, (lo, hi) in windows.items():
        sel = (result.t >= lo) & ((result.t <= hi) if hi >= end - 1e-9 else (result.t < hi))
        out[name] = 100.0 * e[sel].max(axis=0) / amp if sel.any() else np.full(amp.shape, np.nan)
    return out


@dataclass(frozen=True)
class ControllerOutcome(ToDict):
    """One controller's run on the full model, with its verdicts.

    Parameters
    ----------
    name : str
        The design (controller) name.
    table5_percent : tuple
        100 max|e_i| / A_i per joint (%).
    largest_percent : float
        Its largest entry (%).
    largest_joint : int
        1-based.
    phase_percent : dict
        {phase: per joint (%)}.
    largest_phase : str
        "start" | "tracking" | "stop", where the largest entry arises.
    diverged : bool
    diverged_at_s : float or None
        When it left the bounds (s).
    at_limit_fraction_percent : float
        Samples with some joint's applied torque at the limit (%).
    commanded_beyond_limit_percent : float
        Largest per joint fraction of samples with the commanded torque beyond the limit (%).
    tv_tau_Nm : float
        Largest total variation of tau (N m).
    rms_max_rad : float
        Largest RMS error (rad).
    base_attitude_max_rad : float
        Largest base attitude (rad).
    limit_window_percent : dict
        {window: per joint (%)}: the entries over the windows the torque limit is bracketed over
        (:data:`LIMIT_WINDOWS`, spans of :func:`udesmc.studies.optimal.window_span`).
    """

    name: str
    table5_percent: tuple
    largest_percent: float
    largest_joint: int
    phase_percent: dict
    largest_phase: str
    diverged: bool
    diverged_at_s: float | None
    at_limit_fraction_percent: float
    commanded_beyond_limit_percent: float
    tv_tau_Nm: float
    rms_max_rad: float
    base_attitude_max_rad: float
    limit_window_percent: dict = field(default_factory=dict)


def outcome(result) -> ControllerOutcome:
    """:class:`ControllerOutcome` of one :class:`~udesmc.sim.results.TrackingResult`.

    Parameters
    ----------
    result : TrackingResult

    Returns
    -------
    ControllerOutcome
    """
    m = result.metrics
    row = np.asarray(m.ratio_percent, dtype=float)
    sc = result.setup.scenario
    win = phase_percent(result, phase_windows(sc.reference, sc.duration))
    lim = phase_percent(result, {w: limit_span(sc, w) for w in LIMIT_WINDOWS})
    j = int(np.argmax(row))
    at_j = {p: (v[j] if np.isfinite(v[j]) else -np.inf) for p, v in win.items()}
    phase = max(PHASES, key=lambda p: at_j[p])
    at_limit = float(np.mean(np.any(np.abs(result.tau) >= result.setup.saturation * (1 - 1e-9), axis=1))) \
        if len(result.tau) else 0.0
    return ControllerOutcome(
        name=result.controller, table5_percent=_t(row), largest_percent=float(row[j]), largest_joint=j + 1,
        phase_percent={p: _t(v) for p, v in win.items()}, largest_phase=phase,
        diverged=result.diverged is not None, diverged_at_s=float(result.t[-1]) if result.diverged else None,
        at_limit_fraction_percent=100.0 * at_limit,
        commanded_beyond_limit_percent=100.0 * float(np.max(m.saturation_fraction)),
        tv_tau_Nm=float(np.max(m.tv_tau)), rms_max_rad=float(np.max(m.rms)),
        base_attitude_max_rad=float(m.base_attitude_max), limit_window_percent={w: _t(v) for w, v in lim.items()})


def design_name(design) -> str:
    """A design's distinct name: nominal model, lam, eta0, estimator hold (e.g. "coupled H0, lam 10, eta0 3, FOH").

    Parameters
    ----------
    design : ProposedDesign

    Returns
    -------
    str
    """
    nominal = "coupled H0" if design.nominal == "coupled" else f"diagonal b ({design.b_scale:g} x mean diag H*^-1)"
    return f"{nominal}, lam {design.lam[0]:g}, eta0 {design.eta0[0]:g}, {design.hold.upper()}"


def design_dict(design) -> dict:
    """A ProposedDesign's fields for JSON, its predicted error in percent (``predicted_percent``, %).

    Parameters
    ----------
    design : ProposedDesign

    Returns
    -------
    dict
    """
    d = dict(design.to_dict())
    d["predicted_percent"] = 100.0 * np.asarray(d.pop("predicted_ratio"), dtype=float)
    return d


# --- start and stop transients --------------------------------------------------------------------------
def _peak(lam, eta0, e0, edot0):
    """max_t>=0 |e(t)| of (s + lam)(s + eta0) e = 0 from e(0) = e0, e'(0) = edot0 (closed form; lam != eta0)."""
    c1 = (edot0 + eta0 * e0) / (eta0 - lam)      # e = c1 exp(-lam t) + c2 exp(-eta0 t)
    c2 = e0 - c1
    cand = [abs(e0)]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = -(c2 * eta0) / (c1 * lam) if c1 != 0 else np.nan
        if np.isfinite(ratio) and ratio > 0:
            ts = np.log(ratio) / (eta0 - lam)
            if ts > 0:
                cand.append(abs(c1 * np.exp(-lam * ts) + c2 * np.exp(-eta0 * ts)))
    return max(cand)


@dataclass(frozen=True)
class StartStopPeaks(ToDict):
    """The linearised SMC + UDE transients per joint (switching term linearised: (s + lam)(s + eta0) e = 0).

    At the start the plant is at rest at q = 0: e(0) = -theta_d(0), e'(0) = -theta_d'(0) of that joint's own
    reference (its acceleration is fed forward and leaves no error in this model), so a joint whose reference
    starts at rest (A (1 - cos w t)) has a start peak of 0. At the stop the reference rate jumps to 0:
    e'(stop+) - e'(stop-) = theta_d'(stop-). Peaks in % of A, without saturation.

    Parameters
    ----------
    initial_rate_rad_s : tuple
        theta_d'(0) per joint (rad/s).
    initial_acceleration_rad_s2 : tuple
        theta_d''(0) per joint (rad/s^2).
    start_peak_percent : tuple
        Start peak per joint (% of A).
    stop_rate_jump_rad_s : tuple
        The reference rate just before the stop (rad/s).
    stop_peak_percent : tuple
        Stop peak per joint (% of A).
    slow_pole_1_s : tuple
        -eta0 per joint (1/s).
    """

    initial_rate_rad_s: tuple
    initial_acceleration_rad_s2: tuple
    start_peak_percent: tuple
    stop_rate_jump_rad_s: tuple
    stop_peak_percent: tuple
    slow_pole_1_s: tuple


def start_stop_peaks(reference, amplitude, lam, eta0, stop_time: float) -> StartStopPeaks:
    """:class:`StartStopPeaks` of the references `reference(t) -> (pos, vel, acc)` with SMC gains `lam`, `eta0`.

    Parameters
    ----------
    reference : callable
        t (s) -> (angles (rad), rates (rad/s), accelerations (rad/s^2)), each (n, K).
    amplitude : array_like
        A_i (rad).
    lam : array_like
        Sliding-surface slope (1/s), Eq. (20).
    eta0 : array_like
        Reaching gain (rad/s^2), Eq. (25).
    stop_time : float
        When the references stop (s).

    Returns
    -------
    StartStopPeaks
    """
    p0, v0, a0 = (np.asarray(x, dtype=float)[0] for x in reference(np.array([0.0])))
    vs = np.asarray(reference(np.array([np.nextafter(stop_time, 0.0)]))[1], dtype=float)[0]
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), v0.shape)
    lam = np.broadcast_to(np.asarray(lam, dtype=float), v0.shape)
    eta0 = np.broadcast_to(np.asarray(eta0, dtype=float), v0.shape)
    start = [100.0 * _peak(lam[j], eta0[j], -p0[j], -v0[j]) / amp[j] for j in range(v0.size)]
    stop = [100.0 * _peak(lam[j], eta0[j], 0.0, vs[j]) / amp[j] for j in range(v0.size)]
    return StartStopPeaks(_t(v0), _t(a0), _t(start), _t(vs), _t(stop), _t(-eta0))


# --- stability ------------------------------------------------------------------------------------------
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


# --- tracking -------------------------------------------------------------------------------------------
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
class LimitBound(ToDict):
    """The torque limit's lower bound as the report shows it: "no controller can do better than row_percent".

    window : the window over which max |e| is taken; initial_state : the plant's state at t = 0;
    achievable_percent : the best row found by optimal control (None when not available) and missing_reason.

    Parameters
    ----------
    row_percent : float
        The bound on the largest entry of a Table 5 row (%).
    window : str
    window_s : tuple
        (t0, t1) (s).
    initial_state : str
    accel_limit_rad_s2 : float
        (rad/s^2).
    achievable_percent : float or None
        (%).
    missing_reason : str
    source : str
        The function that computed it.
    """

    row_percent: float
    window: str
    window_s: tuple
    initial_state: str
    accel_limit_rad_s2: float
    achievable_percent: float | None
    missing_reason: str
    source: str


def limit_bound(setup, brackets: dict | None = None) -> LimitBound:
    """The lower bound the report renders: the "whole" window of :func:`udesmc.studies.bound.limit_brackets`
    (plant at rest at q = 0), with the achievable side where a result is cached or shipped.

    Parameters
    ----------
    setup : ScenarioSetup
    brackets : dict, optional
        ``limit_brackets(setup, ..., achievable="cached")`` already computed (it must hold "whole");
        default: computed here.

    Returns
    -------
    LimitBound
    """
    from .bound import limit_brackets

    if brackets is None:
        brackets = limit_brackets(setup, windows=("whole",), achievable="cached")
    br = brackets["whole"]
    lo = br.lower
    ach = None if br.achievable is None else float(br.achievable.row_percent)
    return LimitBound(float(lo.row_percent), lo.window, _t(lo.window_s), lo.initial_state,
                      float(lo.accel_limit), ach, br.missing_reason, "udesmc.studies.bound.limit_brackets")


#: The windows over which the torque limit is bracketed beside every row of the report.
#: The windows the torque limit is bracketed over by the lower bound and optimal control (udesmc.studies.bound).
BOUND_WINDOWS = ("whole", "start", "stop")
#: The windows the report shows: those, and the tracking phase between the start and the stop (its bracket is
#: [0, 0] where the references' own torque is within the limit: see :func:`limit_windows`).
LIMIT_WINDOWS = ("whole", "start", "tracking", "stop")


@dataclass(frozen=True)
class LimitWindow(ToDict):
    """The torque limit bracketed over one window: [no controller can do better, achieved by optimal control].

    Parameters
    ----------
    window : str
        "whole", "start", "tracking" or "stop" (:func:`limit_span`).
    window_s : tuple
        (t0, t1) (s) over which max |e| is taken.
    initial_state : str
        "rest" (at rest at q = 0 at t = 0) or "on_reference" (on the reference at t0).
    lower_row_percent : float
        No controller makes every entry of the row smaller over the window (%).
    lower_per_joint_percent : tuple
        No controller makes joint i's entry smaller (%), each joint alone.
    lower_resolved : tuple of bool
        False where the per-joint value is at or below the grid's resolution (zero cannot be told apart).
    achievable_row_percent : float or None
        The largest entry of one optimal-control run minimising the row, re-simulated on the plant (%);
        None when it is not available.
    achievable_per_joint_percent : tuple or None
        That run's entries (%).
    missing_reason : str
        Why the achievable side is missing ("" when it is there).
    reference_torque_Nm : float or None
        For the tracking phase: the largest torque that holds the joints on the references there
        (:func:`udesmc.studies.bound.tracking_torque`); None for the other windows.
    """

    window: str
    window_s: tuple
    initial_state: str
    lower_row_percent: float
    lower_per_joint_percent: tuple
    lower_resolved: tuple
    achievable_row_percent: float | None
    achievable_per_joint_percent: tuple | None
    missing_reason: str
    reference_torque_Nm: float | None = None


def limit_span(scenario, window: str) -> tuple:
    """The span (s) of a bracket window: :func:`udesmc.studies.optimal.window_span` for "whole", "start" and "stop";
    the tracking phase of :func:`phase_windows` (between the start window and the stop) for "tracking".

    Parameters
    ----------
    scenario : Scenario
    window : str
        One of :data:`LIMIT_WINDOWS`.

    Returns
    -------
    tuple
        (t0, t1) (s).
    """
    if window == "tracking":
        return phase_windows(scenario.reference, scenario.duration)["tracking"]
    return window_span(scenario, window)


def limit_windows(setup, windows=LIMIT_WINDOWS, brackets: dict | None = None) -> dict:
    """{window: :class:`LimitWindow`} from :func:`udesmc.studies.bound.limit_brackets` (cached results only:
    the optimal-control side is read, never solved).

    The tracking phase ("tracking") is bracketed without a solve: on the references at its start, a controller that
    knows the plant holds the joints on them when the torque that takes (:func:`udesmc.studies.bound.tracking_torque`)
    is within the limit, so its bracket is [0, 0] %; beyond the limit its lower side is 0 and the achievable side is
    not computed.

    Parameters
    ----------
    setup : ScenarioSetup
    windows : sequence of str
    brackets : dict, optional
        ``limit_brackets(setup, windows, achievable="cached")`` of the windows other than "tracking", already
        computed; default: computed here.

    Returns
    -------
    dict
    """
    from .bound import limit_brackets, tracking_torque

    solved = tuple(w for w in windows if w != "tracking")
    if brackets is None:
        brackets = limit_brackets(setup, windows=solved, achievable="cached") if solved else {}
    K = setup.n_joints
    out = {}
    for w in windows:
        if w == "tracking":
            span = limit_span(setup.scenario, w)
            need = tracking_torque(setup, span)
            ok = need <= setup.saturation
            out[w] = LimitWindow(
                window=w, window_s=_t(span), initial_state="on_reference", lower_row_percent=0.0,
                lower_per_joint_percent=(0.0,) * K, lower_resolved=(True,) * K,
                achievable_row_percent=0.0 if ok else None, achievable_per_joint_percent=(0.0,) * K if ok else None,
                missing_reason="" if ok else (f"The references need {need:.3g} N m in the tracking phase, beyond the "
                                              f"limit {setup.saturation:g} N m."),
                reference_torque_Nm=float(need))
            continue
        br = brackets[w]
        lo, ach = br.lower, br.achievable
        out[w] = LimitWindow(
            window=w, window_s=_t(lo.window_s), initial_state=lo.initial_state,
            lower_row_percent=float(lo.row_percent), lower_per_joint_percent=_t(lo.per_joint_percent),
            lower_resolved=tuple(bool(x) for x in lo.per_joint_resolved),
            achievable_row_percent=None if ach is None else float(ach.row_percent),
            achievable_per_joint_percent=None if ach is None else _t(ach.per_joint_percent),
            missing_reason=br.missing_reason)
    return out


@dataclass(frozen=True)
class LimitRatio(ToDict):
    """A run's largest entry over one bracket window against the bracket (:func:`limit_ratios`).

    Parameters
    ----------
    window : str
    entry_percent : float
        The run's largest entry over the window (%).
    over_lower : float or None
        entry / the lower bound (-); None when the bound is 0.
    over_achievable : float or None
        entry / the achievable row (-); None without an achievable side.
    """

    window: str
    entry_percent: float
    over_lower: float | None
    over_achievable: float | None


def limit_ratios(run: ControllerOutcome, brackets: dict) -> dict:
    """{window: :class:`LimitRatio`}: how many times the bracket's sides a run's largest entry is, per window.

    Parameters
    ----------
    run : ControllerOutcome
        Its ``limit_window_percent`` over the windows.
    brackets : dict
        {window: :class:`LimitWindow`} (:func:`limit_windows`).

    Returns
    -------
    dict
        In the order of `brackets`.
    """
    out = {}
    for w, b in brackets.items():
        v = float(np.nanmax(run.limit_window_percent[w]))
        out[w] = LimitRatio(window=w, entry_percent=v,
                            over_lower=v / b.lower_row_percent if b.lower_row_percent > 0 else None,
                            over_achievable=v / b.achievable_row_percent if b.achievable_row_percent else None)
    return out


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
    from .paper import PAPER_TABLE5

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


# --- the summary ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Claim(ToDict):
    """One of the paper's claims with the report's verdict.

    holds : True, False, or None (not decided: not comparable or not computed); verdict : the short word shown;
    quantity, value, unit : the number that decides it; evidence : "section.md#anchor", where the number
    stands with its definition, printed with `fmt` as there.

    Parameters
    ----------
    claim : str
    holds : bool or None
    verdict : str
    quantity : str
    value : float or None
    unit : str
    evidence : str
    fmt : str
        How the value is printed, as the linked section prints it.
    """

    claim: str
    holds: bool | None
    verdict: str
    quantity: str
    value: float | None
    unit: str
    evidence: str
    fmt: str = "{:.3g}"


def claims(stability: StabilityFindings | None, tracking: TrackingFindings | None) -> tuple:
    """The summary table of the paper's claims (Eq. 39 spectrum, asymptotic stability, robustness to the +20 %
    plant, chattering elimination, the observer, Table 5 ranking, Table 5 values), in that order.

    Parameters
    ----------
    stability : StabilityFindings or None
        None: the section was not computed.
    tracking : TrackingFindings or None

    Returns
    -------
    tuple of Claim
    """
    out = []
    missing = "not computed in this run"
    if stability is not None:
        s = stability
        out.append(Claim("Eq. (39): the error system's spectrum is the three factors' roots", s.eq39_confirmed,
                         "confirmed" if s.eq39_confirmed else "not confirmed",
                         f"every eigenvalue within its multiplicity-aware tolerance (at most {s.eq39_tolerance_1_s:.1e} "
                         "1/s)" if s.eq39_confirmed else "largest eigenvalue error",
                         None if s.eq39_confirmed else s.eq39_max_error_1_s, "" if s.eq39_confirmed else "1/s",
                         "stability.md#eq-39-checked-numerically"))
        out.append(Claim("The closed loop is asymptotically stable", s.asymptotic,
                         "holds" if s.asymptotic else "marginal only", "rightmost eigenvalue of Eq. (39)",
                         s.eq39_rightmost_real_1_s, "1/s", "stability.md#what-the-spectrum-means-an-eigenvalue-at-0"))
        out.append(Claim("Robust to the +20 % plant (the SMC + UDE design with its b)", s.paper_loop_robust,
                         "holds" if s.paper_loop_robust else "fails",
                         "rightmost real part of the coupled loop on the +20 % robot",
                         s.paper_loop_deciding_real_1_s, "1/s", "stability.md#the-coupled-robot", fmt="{:.4g}"))
    else:
        out += [Claim(c, None, missing, "", None, "", "stability.md") for c in
                ("Eq. (39): the error system's spectrum is the three factors' roots",
                 "The closed loop is asymptotically stable", "Robust to the +20 % plant (the SMC + UDE design with its b)")]
    if tracking is not None:
        t = tracking
        absent = "not decided: no design of this kind is given"
        if t.chattering_smc_ude_Nm is not None and t.chattering_smc_Nm is not None:
            chat = t.chattering_smc_ude_Nm < t.chattering_smc_Nm
            out.append(Claim("SMC + UDE removes the chattering of SMC", chat, "holds" if chat else "fails",
                             f"total variation of tau, SMC + UDE (SMC: {t.chattering_smc_Nm:.4g} N m)",
                             t.chattering_smc_ude_Nm, "N m", "tracking.md#other-measures", fmt="{:.4g}"))
        else:
            out.append(Claim("SMC + UDE removes the chattering of SMC", None, absent, "", None, "",
                             "tracking.md#other-measures"))
        if t.observer_error_percent is not None:
            obs = t.observer_error_percent < OBSERVER_TOLERANCE_PERCENT
            out.append(Claim("The observer recovers the joint rates", obs, "holds" if obs else "fails",
                             f"largest rate error in % of the largest reference rate (holds below "
                             f"{OBSERVER_TOLERANCE_PERCENT:g} %)", t.observer_error_percent, "%",
                             "tracking.md#the-observer"))
        else:
            out.append(Claim("The observer recovers the joint rates", None, absent, "", None, "",
                             "tracking.md#the-observer"))
        if t.ranking_claim_holds is not None:
            out.append(Claim("Table 5 ranking: SMC + UDE best on every joint", t.ranking_claim_holds,
                             "holds" if t.ranking_claim_holds else "fails",
                             f"joints won by SMC + UDE (of {t.n_joints})", float(t.smc_ude_joints_won), "joints",
                             "tracking.md#does-smc--ude-beat-the-baselines"))
        else:
            out.append(Claim("Table 5 ranking: SMC + UDE best on every joint", None, absent, "", None, "",
                             "tracking.md#does-smc--ude-beat-the-baselines"))
        if t.paper_configuration and "smc-ude" in t.roles:
            out.append(Claim("Table 5 values", t.values_reproduced,
                             "reproduced" if t.values_reproduced else "not reproduced",
                             "largest SMC + UDE entry of this run (paper: "
                             f"{max(t.paper_table5_percent[t.roles['smc-ude']]):.2f} %)",
                             t.outcomes[t.roles["smc-ude"]].largest_percent, "%", "tracking.md#table-5-100-maxe_i--a_i-"))
        else:
            out.append(Claim("Table 5 values", None, "not comparable", t.not_comparable_reason, None, "",
                             "tracking.md#table-5-100-maxe_i--a_i-"))
    else:
        out += [Claim(c, None, missing, "", None, "", "tracking.md") for c in
                ("SMC + UDE removes the chattering of SMC", "The observer recovers the joint rates",
                 "Table 5 ranking: SMC + UDE best on every joint", "Table 5 values")]
    return tuple(out)


# --- the blocks section ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class LimitCycleFindings(ToDict):
    """The blocks section's verdicts: which design the block diagram shows, and where the describing function's
    prediction of the limit cycles holds.

    Parameters
    ----------
    loop_design : str or None
        The design the block diagram is built for; None when no design of the configuration has blocks.
    loop_kind : str or None
    no_loop_reason : str
        Why there is no diagram ("" with one).
    analysed : tuple of str
        The designs of the describing-function study.
    skipped : dict
        {design: why it is not analysed}.
    holds_count : dict
        {model: rows where the prediction holds}.
    rows_count : dict
        {model: rows}.
    holds_by_design : dict
        {design: {model: [holds, rows]}}.
    cycles_present : dict
        {model: rows whose run shows a limit cycle at the torque limit}.
    cycles_predicted : dict
        {model: rows with a predicted stable cycle}.
    """

    loop_design: str | None
    loop_kind: str | None
    no_loop_reason: str
    analysed: tuple
    skipped: dict
    holds_count: dict
    rows_count: dict
    holds_by_design: dict
    cycles_present: dict
    cycles_predicted: dict


def limit_cycle_findings(study, loop_design, no_loop_reason: str = "") -> LimitCycleFindings:
    """:class:`LimitCycleFindings` of a :class:`~udesmc.studies.limit_cycle.LimitCycleStudy`.

    Parameters
    ----------
    study : LimitCycleStudy
    loop_design : Design or None
        The design whose loop the section draws.
    no_loop_reason : str
        Why no loop is drawn (with `loop_design` None).

    Returns
    -------
    LimitCycleFindings
    """
    models = sorted({r.model for r in study.rows}, key=lambda m: ("decoupled", "full").index(m))
    analysed = tuple(dict.fromkeys(r.controller for r in study.rows))
    by = {d: {m: [int(sum(r.holds for r in study.rows if r.controller == d and r.model == m)),
                  int(sum(1 for r in study.rows if r.controller == d and r.model == m))] for m in models}
          for d in analysed}
    return LimitCycleFindings(
        loop_design=None if loop_design is None else loop_design.name,
        loop_kind=None if loop_design is None else loop_design.kind, no_loop_reason=no_loop_reason,
        analysed=analysed, skipped=dict(study.skipped),
        holds_count={m: int(sum(r.holds for r in study.rows if r.model == m)) for m in models},
        rows_count={m: int(sum(1 for r in study.rows if r.model == m)) for m in models},
        holds_by_design=by,
        cycles_present={m: int(sum(r.measured.present for r in study.rows if r.model == m)) for m in models},
        cycles_predicted={m: int(sum(r.predicted is not None for r in study.rows if r.model == m)) for m in models})


# --- the campaign section -------------------------------------------------------------------------------
@dataclass(frozen=True)
class CampaignFindings(ToDict):
    """The campaign section's verdicts, from a :class:`~udesmc.studies.campaign.CampaignSummary`.

    Parameters
    ----------
    success : dict
        {design: fraction of runs that succeed}.
    median_worst_percent : dict
        {design: median over the runs of the worst joint's Table 5 ratio (%); inf when more than half diverged}.
    top_driver : dict
        {design: the dispersed input with the largest |rho| (``input``, ``rho``, ``p_value``) or None}.
    best_design : str or None
        The design with the highest success rate (the first of equals); None when none succeeds.
    worst_q95_percent : dict
        {design: 95th percentile over the runs of the worst joint's ratio (%); inf when more than 5 % diverged}.
    share_within : dict
        {design: {threshold (%) as text: fraction of the runs whose worst joint's ratio is at most it}}, for
        the thresholds :data:`SHARE_THRESHOLDS` (a diverged run is above every threshold).
    best_tied : tuple
        Every design that shares the best success rate (`best_design` first); more than one is a tie.
    verdict_rule : bool
        Whether the rows carry the one verdict rule (:mod:`udesmc.sim.verdict`); rows of older code do not, and
        their "stable" is only "did not diverge".
    """

    success: dict
    median_worst_percent: dict
    top_driver: dict
    best_design: str | None
    worst_q95_percent: dict = dataclasses.field(default_factory=dict)
    share_within: dict = dataclasses.field(default_factory=dict)
    best_tied: tuple = ()
    verdict_rule: bool = True


#: The thresholds (%) of :attr:`CampaignFindings.share_within`.
SHARE_THRESHOLDS = (5.0, 10.0, 15.0, 20.0, 30.0, 50.0, 100.0)


def campaign_findings(summary) -> CampaignFindings:
    """:class:`CampaignFindings` of a campaign summary.

    Parameters
    ----------
    summary : CampaignSummary

    Returns
    -------
    CampaignFindings
    """
    success = {n: float(d.success) for n, d in summary.designs.items()}
    worst = {n: np.max(c, axis=1) for n, c in summary.curves.items() if c.size}
    med = {n: float(np.median(worst[n])) if n in worst else float("nan") for n in summary.curves}
    q95 = {n: float(np.quantile(worst[n], 0.95, method="higher")) if n in worst else float("nan")
           for n in summary.curves}
    share = {n: {f"{t:g}": float(np.mean(worst[n] <= t)) if n in worst else float("nan") for t in SHARE_THRESHOLDS}
             for n in summary.curves}
    top = {n: (dict(d.drivers[0]) if d.drivers else None) for n, d in summary.designs.items()}
    ok = {n: v for n, v in success.items() if np.isfinite(v) and v > 0}
    best = max(ok, key=lambda n: ok[n]) if ok else None
    tied = tuple(n for n, v in ok.items() if v == ok[best]) if best is not None else ()
    return CampaignFindings(success=success, median_worst_percent=med, top_driver=top, best_design=best,
                            worst_q95_percent=q95, share_within=share, best_tied=tied,
                            verdict_rule=all(d.verdict_rule for d in summary.designs.values()))


# --- the design section ---------------------------------------------------------------------------------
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
        robust_source="re-run", robust_largest_percent=_t(largest), record_largest_percent=_t(tuned.largest_percent),
        robust_worst_percent=None if worst_i is None else float(largest[worst_i]),
        robust_worst_plant=None if worst_i is None else tuned.plants[worst_i],
        robust_within_bounds=bool(np.all(finite)), reproduces_record=bool(diff <= REPRODUCED_RTOL),
        record_difference=diff if diff > REPRODUCED_RTOL else None, shaped=_shaped(tuned.design), structure=structure_text(tuned.design),
        validation=None if validation is None else {k: v for k, v in validation.to_dict().items()
                                                    if k != "rows_percent"},
        shaping=None if shaping is None else shaping.to_dict(),
        own_error_percent=None if own_error is None else {k: _t(v) for k, v in own_error.items()},
        start_shaped=start_shaped, start_plain=start_plain)


#: How each nominal model reads in :func:`structure_text`.
_NOMINAL_TEXT = {"paper": "the paper's b (Eq. 9)", "free_floating": "free-floating b (Eq. 10)",
                 "coupled": "coupled H0"}


def structure_text(design) -> str:
    """What a design is built of, read from its structure: nominal model, estimator hold, torque handling,
    anti-windup (e.g. "coupled H0 (full matrix), first-order-hold estimator, torque allocation").

    Parameters
    ----------
    design : Design

    Returns
    -------
    str
    """
    st = design.structure
    if st.H0 is not None:
        nominal = "coupled H0 (full matrix)"
    elif st.b is not None:
        nominal = "diagonal b (given)"
    else:
        nominal = _NOMINAL_TEXT.get(st.nominal, st.nominal)
    hold = {"zoh": "zero-order-hold", "foh": "first-order-hold"}.get(st.hold, st.hold) + " estimator"
    torque = "torque allocation" if st.torque == "allocate" else "torque clipping"
    parts = [nominal, hold, torque] + (["anti-windup"] if st.anti_windup else [])
    return ", ".join(parts)


def _shaped(design) -> tuple | None:
    st = design.structure
    w, s = float(getattr(st, "reference_window", 0.0)), float(getattr(st, "reference_start", 0.0))
    return None if w == s == 0.0 else (w, s)
