"""Defaults for any robot: a scenario and designs derived from the paper's by one documented rule.

:func:`derived_configuration` is the rule; ``udesmc init`` writes its result and every command
uses it when a robot other than the paper's comes without the other files. The rule, for a robot
of arms a = 1..n with joints at positions p = 1..m_a along each arm:

* the world is the paper's: true plant with +20 % link masses and inertias, |tau_i| <= 10 N m,
  a 0.5 N m load torque on every joint, T_s = 1 ms, 16 s with the references stopping at 12 s;
* references by arm, as the paper's two arms: odd arms ``A sin(w t)``, even arms
  ``A (1 - cos(w t))``, A = 0.2 rad, w = 0.4 pi rad/s, the same for every joint of an arm;
* Eq. (40) amplitudes by position along the arm, the paper's 0.01 x [3, 1, 0.3] rad/s^2 for
  positions 1-3, and each further position 0.3 times the one before (0.0009 at position 4);
  wavenumber 20 pi 1/rad;
* the designs come from the design tools for THAT robot: :func:`udesmc.linear.search.propose_design`
  on the nominal robot with the scenario's true plant (+20 %) as robustness plant, margin 0.5 1/s,
  the zero- or first-order hold, a diagonal b, along the scenario's references (as the report's sound
  design does); when no candidate keeps 0.5 1/s (robots with many joints), the margin is halved, down
  to 0.125 1/s, before the robot is refused.
  Its nominal model, hold, lam, eta0, D, t_f and observer gain give ``derived-smc-ude``;
  ``derived-pd-ude`` takes the same nominal model and estimator with kp = eta0 lam, kd = lam + eta0
  (the SMC + UDE law with its switching term linearised, so both have the same linear loop);
  ``derived-smc`` the same nominal model, lam and eta0 with D = 0 on the true rates (the paper's baseline),
  its eta0 raised per joint where needed so that its reaching term has the authority the SMC needs
  without a UDE (:func:`smc_reaching_authority`): eta0_i >= :data:`AUTHORITY_FACTOR` x the joint's known
  disturbance acceleration b_i |tau_load,i| + a_i (the load torque through the nominal input gain, plus
  the Eq. (40) amplitude). The bounded reaching term eta0 (1 - exp(-|s|)) sgn(s) (Eq. 24-25) can hold
  the surface against at most eta0; below that the error ramps (the surface is not reached). At the
  factor 4 it holds the known disturbance at |s| = -ln(1 - 1/4) = 0.29 rad/s, an angle error of
  0.29 / lam rad.
* the designs must hold as a real angle sensor meets them: the search is bounded by a torque budget
  (:func:`derivation_budget`, :mod:`udesmc.linear.budget`) for the hardware sensor profile
  (:data:`udesmc.config.sensors.HARDWARE_PROFILE`, the 17-bit encoder: sigma = q / sqrt(12) = 1.38e-5 rad
  per sample plus the profile's noise), and returns the fastest loop (the smallest predicted tracking
  error) whose predicted torque keeps it. The budget's numbers are the verdict rule's
  (:mod:`udesmc.sim.verdict`): per joint, the predicted torque total variation of the run (the sampled
  linear loop along the references from rest through the stop, with the load torque, on the true plant's
  mean H*^-1) plus the measurement noise's (sqrt(2 / pi) sigma ||(1 - z^-1) G||_2 per sample) at most
  :data:`TV_SHARE` = 0.75 of the rule's 20 x the reference torque's total variation (floored as the rule
  floors it), the rest left for what the linear loop does not see (the Eq. (40) term, the switching
  term's nonlinearity; the prediction was within 5 % of the simulated run on the robots tried); the
  predicted torque noise RMS at most :data:`udesmc.linear.noise.FLAG_FRACTION` = 0.1 of the torque limit
  (so the noise's 3 sigma reaches the limit only where the run's own torque is within 0.3 of it, far
  from the rule's 25 % of samples at the limit); the estimator's fastest pole at most :data:`POLE_FRACTION`
  = 0.25 x pi / T_s. D = 0 (:data:`BUDGET_D`): the bound of Eq. (25) switches the torque by 2 D / b
  each time s changes sign, which the measurement noise makes it do at the sample rate. When no
  candidate fits at any margin, the closest one (the smallest worst ratio to its limit) is used and
  :meth:`Derivation.describe` names the quantity that binds.

On the paper's robot the rule gives the paper's scenario (:func:`derived_scenario`); the paper's
Tables 2-4 are not what the design tools give, so the paper's robot keeps the embedded designs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..config.design import Design, Structure, designs_from_gains, load_designs
from ..config.scenario import (ActuatorSpec, Bounds, ControllerOptions, PerturbationSpec, PlantSpec, ReferenceSpec,
                               Scenario)
from ..util import ToDict

__all__ = ["derived_scenario", "derived_designs", "derived_configuration", "design_from_proposal",
           "is_paper_robot", "is_paper_configuration", "paper_configuration_reason", "Configuration", "configuration",
           "DERIVED_SOURCE", "perturbation_pattern", "smc_reaching_authority", "ReachingAuthority",
           "AUTHORITY_FACTOR", "derivation_budget", "derivation", "Derivation", "TV_SHARE", "POLE_FRACTION",
           "BUDGET_D"]

#: The `source` of derived objects, as messages and reports name them.
DERIVED_SOURCE = "udesmc.studies.defaults.derived_configuration"

#: The coupled-loop margins (1/s) the derived designs try in turn, on the nominal and the +20 % plant.
DERIVED_MARGINS = (0.5, 0.25, 0.125)
#: The derived SMC's reaching gain is at least this many times the known disturbance acceleration.
AUTHORITY_FACTOR = 4.0
#: Share of the verdict rule's torque total variation ratio (:data:`udesmc.sim.verdict.TV_RATIO`) the derived
#: design's predicted torque total variation may take.
TV_SHARE = 0.75
#: The derived estimator's fastest pole is at most this fraction of the sampling's Nyquist frequency pi / T_s.
POLE_FRACTION = 0.25
#: The derived SMC + UDE's bound D (rad/s^2) under an inexact sensor profile.
BUDGET_D = 0.0
_PAPER_PATTERN = (0.03, 0.01, 0.003)     # rad/s^2, Eq. (40) amplitudes of joints 1-3 of an arm
_PATTERN_RATIO = 0.3                     # beyond position 3: 0.3 x the previous one


def perturbation_pattern(position: int) -> float:
    """Eq. (40) amplitude (rad/s^2) of the joint at `position` (1-based) along its arm, by the rule above.

    Parameters
    ----------
    position : int
        1 for the joint at the base.

    Returns
    -------
    float

    Examples
    --------
    >>> from udesmc.studies.defaults import perturbation_pattern
    >>> [round(perturbation_pattern(p), 6) for p in (1, 2, 3, 4)]
    [0.03, 0.01, 0.003, 0.0009]
    """
    if position < 1:
        raise ValueError(f"position = {position!r}: must be >= 1")
    if position <= len(_PAPER_PATTERN):
        return _PAPER_PATTERN[position - 1]
    return _PAPER_PATTERN[-1] * _PATTERN_RATIO ** (position - len(_PAPER_PATTERN))


@dataclass(frozen=True)
class ReachingAuthority(ToDict):
    """The SMC baseline's reaching authority against the scenario's known disturbance, per joint.

    Attributes
    ----------
    disturbance : tuple of float
        b_i |tau_load,i| + a_i (rad/s^2): the load torque through the nominal input gain b_i plus the
        Eq. (40) amplitude a_i.
    authority : tuple of float
        D_i + eta0_i (rad/s^2), the most the switching term of Eq. (24)-(25) can give.
    required : tuple of float
        :data:`AUTHORITY_FACTOR` x `disturbance` (rad/s^2).
    holds : bool
        Whether ``authority >= required`` on every joint.
    short : tuple of int
        The 1-based joints where it does not.
    """

    disturbance: tuple
    authority: tuple
    required: tuple
    holds: bool
    short: tuple

    def _dict_fields(self) -> dict:
        """Plain-data form (JSON-ready).

        Returns
        -------
        dict
        """
        return dataclasses.asdict(self) | {"disturbance": list(self.disturbance), "authority": list(self.authority),
                                           "required": list(self.required), "short": list(self.short)}

    def describe(self) -> str:
        """One line: where the authority is short, with the numbers.

        Returns
        -------
        str
        """
        if self.holds:
            return "the reaching term's authority covers the known disturbance on every joint"
        parts = [f"joint {j}: D + eta0 = {self.authority[j - 1]:.3g} < {self.required[j - 1]:.3g} rad/s^2 "
                 f"({AUTHORITY_FACTOR:g} x b |load| + Eq. 40 amplitude = {self.disturbance[j - 1]:.3g})"
                 for j in self.short]
        return "the reaching term cannot hold the surface against the known disturbance: " + "; ".join(parts)


def smc_reaching_authority(b, eta0, D, scenario: Scenario) -> ReachingAuthority:
    """Check an SMC law without a UDE against the scenario's known disturbance (Eq. 24-25, Eq. 40).

    Without a UDE the switching term k sgn(s), k = D + eta0 (1 - exp(-|s|)), is all that opposes a
    constant disturbance acceleration d: it holds the surface where k(s) = d, which exists only for
    d < D + eta0. The known part of d is the load torque through the nominal input gain, b |tau_load|,
    plus the Eq. (40) amplitude. The check asks for :data:`AUTHORITY_FACTOR` times it.

    Parameters
    ----------
    b : array_like, (K,)
        Nominal input gains b_ii (1/(kg m^2)), Eq. (10).
    eta0, D : array_like, (K,)
        Reaching gain and bound (rad/s^2), Eq. (24)-(25).
    scenario : Scenario
        Its load torque and Eq. (40) amplitudes.

    Returns
    -------
    ReachingAuthority

    Examples
    --------
    >>> from udesmc.config import load_scenario
    >>> from udesmc.studies.defaults import smc_reaching_authority
    >>> r = smc_reaching_authority([3.2] * 6, [1.5] * 6, [0.0] * 6, load_scenario())
    >>> r.holds, r.short[:2]
    (False, (1, 2))
    """
    b = np.abs(np.asarray(b, dtype=float))
    load = np.abs(np.asarray(scenario.actuator.load_torque, dtype=float))
    amp = np.abs(np.asarray(scenario.perturbation.amplitude, dtype=float))
    dist = b * load + amp
    auth = np.asarray(D, dtype=float) + np.asarray(eta0, dtype=float)
    req = AUTHORITY_FACTOR * dist
    short = tuple(int(j) + 1 for j in np.flatnonzero(auth < req * (1 - 1e-12)))
    f = lambda v: tuple(float(x) for x in v)  # noqa: E731
    return ReachingAuthority(disturbance=f(dist), authority=f(auth), required=f(req), holds=not short, short=short)


def derived_scenario(params) -> Scenario:
    """The scenario of the rule (module notes) for robot parameters `params`.

    Parameters
    ----------
    params : RobotParams or SpaceRobot

    Returns
    -------
    Scenario
        Its source is :data:`DERIVED_SOURCE`.

    Examples
    --------
    >>> import dataclasses
    >>> from udesmc.config import load_robot, load_scenario
    >>> from udesmc.studies.defaults import derived_scenario
    >>> s = derived_scenario(load_robot())
    >>> paper = load_scenario()
    >>> dataclasses.replace(s, name=paper.name, source=paper.source) == paper
    True
    """
    params = getattr(params, "params", params)
    shapes, amps = [], []
    for a, arm in enumerate(params.arms):
        shape = "sin" if a % 2 == 0 else "one_minus_cos"
        for p in range(len(arm.links)):
            shapes.append(shape)
            amps.append(perturbation_pattern(p + 1))
    K = len(shapes)
    two_pi = 2.0 * math.pi
    return Scenario(
        name="derived", duration=16.0, sample_time=0.001, substeps=1,
        plant=PlantSpec(1.2, 1.2, 1.0, 1.0), actuator=ActuatorSpec(10.0, (0.5,) * K),
        perturbation=PerturbationSpec(tuple(amps), 20.0 * math.pi),
        reference=ReferenceSpec((0.2,) * K, 0.4 * math.pi, tuple(shapes), 12.0),
        controller=ControllerOptions(), bounds=Bounds(two_pi, two_pi, 50.0), n_joints=K, source=DERIVED_SOURCE)


def design_from_proposal(proposed, name: str, *, torque: str | None = None, estimator_torque: str = "saturated",
                         anti_windup: bool = False) -> Design:
    """A :class:`~udesmc.linear.search.ProposedDesign` as a ``smc-ude`` :class:`~udesmc.config.design.Design`.

    The design file of the result reproduces ``proposed.controller(T_s, limit)`` exactly: the nominal
    model is written explicitly (b, or the coupled H0), the observer as its gain [beta1, beta2]
    (what :meth:`udesmc.control.Estimator.from_poles` computes from the poles).

    Parameters
    ----------
    proposed : ProposedDesign
    name : str
    torque : {"clip", "allocate"}, optional
        Default: "allocate" for a coupled nominal model (as the report runs it), "clip" otherwise.
    estimator_torque : {"commanded", "saturated"}
    anti_windup : bool

    Returns
    -------
    Design
    """
    from ..control.observer import observer_gain

    coupled = proposed.H0 is not None
    if torque is None:
        torque = "allocate" if coupled else "clip"
    st = Structure(nominal="explicit",
                   b=None if coupled else tuple(float(x) for x in np.asarray(proposed.b, dtype=float)),
                   H0=tuple(tuple(float(x) for x in row) for row in np.asarray(proposed.H0, dtype=float))
                   if coupled else None,
                   hold=proposed.hold, estimator_torque=estimator_torque, torque=torque, anti_windup=anti_windup)
    gain = observer_gain(np.asarray(proposed.observer_poles, dtype=complex))
    f = lambda v: tuple(float(x) for x in np.asarray(v, dtype=float))  # noqa: E731
    return Design(name=name, kind="smc-ude", n_joints=len(proposed.lam), structure=st, lam=f(proposed.lam),
                  eta0=f(proposed.eta0), D=f(proposed.D), tf=f(proposed.tf),
                  observer_gain=tuple((float(g[0]), float(g[1])) for g in gain), source=DERIVED_SOURCE)


_CACHE: dict = {}


def derivation_budget(robot, scenario: Scenario, sensors=None):
    """The torque budget of the rule (module notes) for `robot` in `scenario` under a sensor profile.

    Parameters
    ----------
    robot : SpaceRobot
        The nominal robot (the scenario's true plant is made from it).
    scenario : Scenario
    sensors : str, path or SensorProfile, optional
        The profile (default :data:`udesmc.config.sensors.HARDWARE_PROFILE`).

    Returns
    -------
    udesmc.linear.budget.TorqueBudget or None
        None for an exact profile (nothing to bound).

    Raises
    ------
    ConfigError
        For an unknown profile.
    """
    from ..config.reference import reference
    from ..config.sensors import load_sensor_profile
    from ..linear.budget import TorqueBudget
    from ..linear.noise import FLAG_FRACTION, profile_sigma
    from ..linear.robustness import effective_input_matrices
    from ..sim.scenario import prepare
    from ..sim.verdict import TV_RATIO, reference_samples, reference_torque, reference_tv

    profile = sensors if hasattr(sensors, "exact") else load_sensor_profile(sensors)
    if profile.exact:
        return None
    setup = prepare(scenario, robot)
    n = int(scenario.n_samples)
    ts = float(scenario.sample_time)
    _, floor = reference_tv(reference_torque(setup, reference_samples(n) * ts), robot.n_joints)
    t = np.linspace(0.0, min(scenario.reference.stop_time, scenario.duration), 21)
    M = effective_input_matrices(setup.true_robot, reference(scenario.reference, t)[0]).mean(axis=0)
    return TorqueBudget(sigma=profile_sigma(profile), tv_limit=tuple(float(x) for x in TV_SHARE * TV_RATIO * floor),
                        rms_limit=FLAG_FRACTION * float(scenario.actuator.saturation),
                        pole_limit=POLE_FRACTION * math.pi / ts, reference=scenario.reference,
                        duration=n * ts, load_torque=tuple(float(x) for x in scenario.actuator.load_torque),
                        input_matrix=tuple(tuple(float(x) for x in row) for row in M), profile=profile.name)


@dataclass(frozen=True)
class Derivation(ToDict):
    """What the rule assumed of the sensors for the derived designs, and what it predicts of them.

    Attributes
    ----------
    profile : str
        The sensor profile the designs were bounded for.
    budget : udesmc.linear.budget.TorqueBudget or None
        None for an exact profile.
    prediction : udesmc.linear.budget.TorquePrediction or None
        The derived SMC + UDE design's prediction against `budget`.
    margin : float
        The coupled-loop margin the design keeps (1/s).
    """

    profile: str
    budget: object
    prediction: object
    margin: float

    @property
    def fits(self) -> bool:
        """The derived design fits the budget (always without one)."""
        return self.prediction is None or self.prediction.fits

    def describe(self) -> str:
        """The assumption in one line, and where the derived design does not fit, the quantity that binds.

        Returns
        -------
        str
        """
        if self.budget is None:
            return f"The derived designs assume exact joint angles (profile `{self.profile}`): no torque budget."
        from ..linear.noise import FLAG_FRACTION
        from ..sim.verdict import TV_RATIO

        b = self.budget
        head = (f"The derived designs are bounded for `{self.profile}` (angle error {b.sigma:.3g} rad RMS per "
                f"sample): the sampled linear loop's predicted torque total variation (along the references, plus "
                f"the angle error's) at most {TV_SHARE:g} x the verdict rule's {TV_RATIO:g} x the reference "
                f"torque's on every joint, predicted torque noise RMS at most {b.rms_limit:.3g} N m "
                f"({FLAG_FRACTION:g} x the limit), estimator poles within {b.pole_limit:.4g} rad/s "
                f"({POLE_FRACTION:g} x pi/T), D = {BUDGET_D:g}; coupled-loop margin {self.margin:g} 1/s.")
        if self.fits:
            return head
        p = self.prediction
        q = p.binding
        if q == "torque total variation":
            j = int(np.argmax((p.tv_run + p.tv_noise) / np.asarray(b.tv_limit)))
            what = (f"joint {j + 1}'s predicted torque total variation {p.tv_run[j] + p.tv_noise[j]:.3g} N m "
                    f"(run {p.tv_run[j]:.3g}, noise {p.tv_noise[j]:.3g}) against {b.tv_limit[j]:.3g} N m")
        elif q == "torque noise RMS":
            what = f"the predicted torque noise RMS {np.max(p.noise_rms):.3g} N m against {b.rms_limit:.3g} N m"
        else:
            what = f"the estimator's fastest pole {p.fastest_pole:.4g} 1/s against {b.pole_limit:.4g} 1/s"
        return head + f" No candidate fits the budget: the closest binds on {q}, {what}."


_DERIVATIONS: dict = {}


def derivation(robot, scenario: Scenario, prefix: str = "derived") -> Derivation:
    """The :class:`Derivation` of :func:`derived_designs` for `robot` in `scenario` (computed with them).

    Parameters
    ----------
    robot : SpaceRobot
    scenario : Scenario
    prefix : str

    Returns
    -------
    Derivation

    Raises
    ------
    DesignError
        As :func:`derived_designs`.
    """
    derived_designs(robot, scenario, prefix)
    return _DERIVATIONS[_key(robot, scenario, prefix)]


def _key(robot, scenario, prefix):
    return (robot.params.structure, tuple(robot.params.vector()), dataclasses.replace(scenario, source="", name=""),
            prefix)


def _round_up(x: float, digits: int = 2) -> float:
    """`x` rounded up to `digits` significant digits (a gain a design file shows as typed)."""
    if x <= 0:
        return x
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return round(math.ceil(x / scale - 1e-9) * scale, 12)


def derived_designs(robot, scenario: Scenario, prefix: str = "derived") -> list[Design]:
    """The designs of the rule (module notes) for `robot` (SpaceRobot) in `scenario`.

    Computed once per robot and scenario in a process (the design search takes seconds). The search is bounded
    by the torque budget of the hardware sensor profile (:func:`derivation_budget`; module notes);
    :func:`derivation` tells what it assumed and whether the design fits.

    Parameters
    ----------
    robot : SpaceRobot
        The nominal robot.
    scenario : Scenario
    prefix : str
        Names are ``PREFIX-smc``, ``PREFIX-pd-ude``, ``PREFIX-smc-ude``.

    Returns
    -------
    list of Design

    Raises
    ------
    DesignError
        If the design tools find no design with the margin for this robot.
    """
    from ..config.reference import reference
    from ..errors import DesignError
    from ..config.sensors import HARDWARE_PROFILE
    from ..linear.search import propose_design
    from ..sim.scenario import true_plant

    key = _key(robot, scenario, prefix)
    if key in _CACHE:
        return list(_CACHE[key])
    t = np.linspace(0.0, min(scenario.reference.stop_time, scenario.duration), 241)
    angles = reference(scenario.reference, t)[0]
    budget = derivation_budget(robot, scenario, HARDWARE_PROFILE)
    common = dict(plants=(true_plant(robot, scenario),), sample_time=scenario.sample_time,
                  reference_spec=scenario.reference, holds=("zoh", "foh"), budget=budget)
    if budget is not None:
        common["D"] = BUDGET_D
    tried = []
    for margin in DERIVED_MARGINS:
        try:
            d = propose_design(robot, angles, margin=margin, **common)
        except DesignError as exc:
            last = exc
            continue
        tried.append((margin, d))
        if d.torque_prediction is None or d.torque_prediction.fits:
            break
    if not tried:
        raise DesignError(f"no derived design for the robot {robot.params.source} keeps a coupled-loop margin of "
                          f"{DERIVED_MARGINS[-1]:g} 1/s: {last}")
    fit = lambda m_d: m_d[1].torque_prediction is None or m_d[1].torque_prediction.fits  # noqa: E731
    # the first margin whose design fits the budget; when none does, the design closest to it
    margin, d = tried[-1] if fit(tried[-1]) else min(tried, key=lambda m_d: m_d[1].torque_prediction.worst)
    _DERIVATIONS[key] = Derivation(profile=HARDWARE_PROFILE, budget=budget, prediction=d.torque_prediction,
                                   margin=float(margin))
    sud = design_from_proposal(d, f"{prefix}-smc-ude")
    lam, eta0 = sud.lam, sud.eta0
    pd = dataclasses.replace(sud, name=f"{prefix}-pd-ude", kind="pd-ude", lam=None, eta0=None, D=None,
                             kp=tuple(e * l for e, l in zip(eta0, lam)), kd=tuple(l + e for l, e in zip(lam, eta0)))
    # the SMC baseline has no UDE: its reaching term alone must hold the known disturbance
    need = smc_reaching_authority(d.b, (0.0,) * sud.n_joints, (0.0,) * sud.n_joints, scenario).required
    smc = Design(name=f"{prefix}-smc", kind="smc", n_joints=sud.n_joints,
                 structure=dataclasses.replace(sud.structure, hold="zoh"), lam=lam,
                 eta0=tuple(max(float(e), _round_up(float(r))) for e, r in zip(eta0, need)),
                 D=(0.0,) * sud.n_joints, source=DERIVED_SOURCE)
    out = [smc, pd, sud]
    _CACHE[key] = tuple(out)
    return out


def derived_configuration(robot) -> tuple[Scenario, list[Design]]:
    """The scenario and designs of the rule (module notes) for `robot`.

    Parameters
    ----------
    robot : SpaceRobot

    Returns
    -------
    (Scenario, [Design, ...])
        The scenario of :func:`derived_scenario` and the designs ``derived-smc``, ``derived-pd-ude``,
        ``derived-smc-ude`` of :func:`derived_designs` for it.
    """
    scenario = derived_scenario(robot.params)
    return scenario, derived_designs(robot, scenario)


def is_paper_robot(params) -> bool:
    """True when `params` are the embedded dual arm's values (whatever file they came from).

    Parameters
    ----------
    params : RobotParams

    Returns
    -------
    bool
    """
    from ..config import load_robot

    paper = load_robot()
    return params.structure == paper.structure and bool(np.array_equal(params.vector(), paper.vector()))


@dataclass
class Configuration(ToDict):
    """What a command runs on: the robot, the scenario, the designs, and where each came from.

    Parameters
    ----------
    robot : SpaceRobot
    scenario : Scenario
    designs : list of Design
    derived : tuple of str
        Which parts come from :func:`derived_configuration` ("scenario", "designs").
    is_paper : bool
        The robot, the scenario and the designs are all the embedded defaults (the paper's study),
        so the paper's Table 5 values are comparable.
    notice : str or None
        The one line to print on stderr.
    paper_robot : bool
        The robot is the embedded dual arm.
    """

    robot: object
    scenario: Scenario
    designs: list
    derived: tuple = ()
    is_paper: bool = False
    notice: str | None = None
    paper_robot: bool = False

    def _dict_fields(self) -> dict:
        """The fields; the robot as its parameters (:class:`~udesmc.config.robot.RobotParams`)."""
        return {"robot": self.robot.params, "scenario": self.scenario, "designs": self.designs, "derived": self.derived,
                "is_paper": self.is_paper, "notice": self.notice, "paper_robot": self.paper_robot}


def _same_scenario(a: Scenario, b: Scenario) -> bool:
    return dataclasses.replace(a, source="", name="") == dataclasses.replace(b, source="", name="")


def configuration(params=None, scenario=None, designs=(), gains=None, *, need_designs: bool = True,
                  robot=None) -> Configuration:
    """Resolve the files a command was given into a :class:`Configuration`.

    Parameters
    ----------
    params, scenario : path or None
        Robot and scenario files; None = the embedded paper's for the paper's robot, the derived
        scenario for any other robot.
    designs : sequence of paths
        Design files (each may hold several designs); their designs are taken in order.
    gains : path or None
        A gains file (Tables 2-4 layout): its three controllers as designs ``gains-smc`` ...,
        with the scenario's legacy ``[controller]`` options (the paper's by default) as structure.
    need_designs : bool
        False for commands that use no controller (``udesmc model``): no designs are derived.
    robot : SpaceRobot, optional
        Already loaded robot (then `params` is ignored).

    Returns
    -------
    Configuration
        Without design or gains files: the paper's robot takes the embedded designs (with the
        scenario's legacy ``[controller]`` table as their structure, if it has one); any other robot
        the derived designs.

    Raises
    ------
    ConfigError
        A file that does not match the robot (naming the file, key and value), repeated design names.
    """
    from ..config import load_gains, load_scenario
    from ..errors import ConfigError
    from ..model import load

    robot = load(params) if robot is None else robot
    K = robot.n_joints
    paper_robot = is_paper_robot(robot.params)
    derived = []
    if scenario is not None:
        sc = load_scenario(scenario)
    elif paper_robot:
        sc = load_scenario()
    else:
        sc = derived_scenario(robot.params)
        derived.append("scenario")
    if sc.n_joints != K:
        raise ConfigError(sc.source, "n_joints", sc.n_joints, f"the robot {robot.params.source} has {K} joints")
    out: list[Design] = []
    if need_designs:
        for path in designs or ():
            out += load_designs(path, n_joints=K)
        if gains is not None:
            out += designs_from_gains(load_gains(gains, n_joints=K), sc.structure, prefix="gains")
        if not out:
            if paper_robot:
                out = load_designs(None, n_joints=K)
                if sc.has_controller_table:
                    out = designs_from_gains(load_gains(None, n_joints=K), sc.structure)
            else:
                out = derived_designs(robot, sc)
                derived.append("designs")
        seen = {}
        for d in out:
            if d.name in seen:
                raise ConfigError(d.source, "name", d.name, f"a design of this name is already given by {seen[d.name]}")
            seen[d.name] = d.source
    is_paper = is_paper_configuration(robot.params, sc, out if need_designs else None)
    notice = None
    if derived:
        notice = (f"udesmc: {robot.params.source} is not the paper's robot: using the "
                  f"{' and '.join(derived)} derived from it by {DERIVED_SOURCE} (`udesmc init` writes them)")
    return Configuration(robot=robot, scenario=sc, designs=out, derived=tuple(derived), is_paper=is_paper,
                         notice=notice, paper_robot=paper_robot)


def paper_configuration_reason(params, scenario: Scenario, designs=None) -> str:
    """Why a configuration is not the paper's, "" when it is (the one rule; see :func:`is_paper_configuration`).

    Parameters
    ----------
    params : RobotParams
    scenario : Scenario
    designs : sequence of Design or None
        None: the designs are not part of the question (a command that runs no controller).

    Returns
    -------
    str
        E.g. "the robot and the designs are not the paper's (Tables 1-4, Eq. 40), so the paper's Table 5
        values do not apply to this configuration"; "" for the paper's configuration.
    """
    from ..config import load_scenario

    parts = []
    if not is_paper_robot(params):
        parts.append("the robot")
    if not _same_scenario(scenario, load_scenario()):
        parts.append("the scenario")
    if designs is not None and not _paper_designs(designs):
        parts.append("the designs")
    if not parts:
        return ""
    names = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
    plural = len(parts) > 1 or parts[0] == "the designs"
    return (names + (" are" if plural else " is") + " not the paper's (Tables 1-4, Eq. 40), "
            "so the paper's Table 5 values do not apply to this configuration")


def is_paper_configuration(params, scenario: Scenario, designs=None) -> bool:
    """True when robot, scenario and designs are the paper's: the one function that decides whether the
    paper's Table 5 values are shown and compared (:attr:`Configuration.is_paper` is its answer).

    Robot and designs are compared by content (:func:`is_paper_robot`; the designs' kind, structure and
    gains, names aside), the scenario by its values.

    Parameters
    ----------
    params : RobotParams
    scenario : Scenario
    designs : sequence of Design or None
        None: not part of the question.

    Returns
    -------
    bool

    Examples
    --------
    >>> from udesmc.config import load_robot, load_scenario
    >>> from udesmc.config.design import load_designs
    >>> from udesmc.studies.defaults import is_paper_configuration
    >>> is_paper_configuration(load_robot(), load_scenario(), load_designs())
    True
    """
    return paper_configuration_reason(params, scenario, designs) == ""


def _paper_designs(designs) -> bool:
    """Every design is one of the paper's three (by content: kind, structure and gains; names aside)."""
    paper = {d.kind: d for d in load_designs()}
    return bool(designs) and all(d.kind in paper and dataclasses.replace(d, name=paper[d.kind].name) == paper[d.kind]
                                 for d in designs)
