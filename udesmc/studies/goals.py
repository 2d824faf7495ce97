"""A design's tuning goals measured (:mod:`udesmc.config.goals`): the linear analysis of the loop as implemented,
and its nonlinear runs on a set of plants under the goals' sensor profile.

Linear measures (known before a run, so a tune can refuse a candidate without simulating it):

* ``margin``: the worst margin of the coupled loop linearised along the references (switching term
  linearised), continuous and sampled at T_s with the design's hold, over every plant
  (:func:`plant_margins`; minus the rightmost eigenvalue's real part, -ln(spectral radius) / T_s); not
  measured (NaN: the goal neither met nor missed, shown as n/a) for a design without a UDE, whose error
  system is not that of Eq. (37)-(38);
* ``estimator_speed``: the implemented estimator's fastest pole |s| over the sampling's Nyquist frequency
  pi / T_s;
* ``noise``: the torque noise RMS the sensor profile's measurement error commands, predicted by the loop's
  H2 norm from the angle measurement to the torque (:func:`udesmc.linear.noise.noise_amplification`, the
  scenario plant's H*^-1 at :data:`NOISE_CONFIGURATIONS` configurations along the references), largest
  joint, over the torque limit; inf for a loop unstable at one of them.

Nonlinear measures, the worst over the plants' runs (each plant with its own noise stream where the profile
has noise): ``table5`` (largest Table 5 entry, %), ``at_limit`` (share of samples with some torque at the
limit) and ``torque_tv`` (largest joint's torque total variation over the reference torque's), the one
verdict rule's measures (:func:`udesmc.sim.verdict.verdict_measures`). A run that leaves the bounds has
every nonlinear measure inf.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..config.design import Design
from ..config.goals import LINEAR_MEASURES, Goals
from ..util import ToDict

__all__ = ["GoalValues", "evaluate_goals", "linear_measures", "run_measures", "with_sensors", "constraint_angles",
           "plant_margins", "goal_values", "runs_on_plants", "table5_rows", "GoalTrace", "goal_trace", "TRACE_STRIDE", "pareto_front", "NOISE_CONFIGURATIONS",
           "NONLINEAR_MEASURES"]

#: Configurations along the references the noise prediction averages over.
NOISE_CONFIGURATIONS = 9
#: The measures of the nonlinear runs.
NONLINEAR_MEASURES = ("table5", "at_limit", "torque_tv")


def _input_matrices(ctrl, setup, angles) -> np.ndarray:
    from ..linear.robustness import effective_input_matrices

    H0 = None if ctrl.input_matrix is None else np.linalg.inv(ctrl.input_matrix)
    return effective_input_matrices(setup.true_robot, angles, H0)


def constraint_angles(scenario) -> np.ndarray:
    """The joint angles the linear constraint linearises along: the references at 41 instants up to their stop.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    ndarray, shape (41, K)
        The reference angles (rad) at ``linspace(0, min(stop_time, duration), 41)``.
    """
    from ..config.reference import reference

    t = np.linspace(0.0, min(scenario.reference.stop_time, scenario.duration), 41)
    return reference(scenario.reference, t)[0]


def _plant_margin(design: Design, setup, angles) -> tuple[float, float]:
    """(continuous, sampled) margin (1/s) of `design`'s coupled linearised loop on one plant."""
    from ..linear.joint import LoopParameters
    from ..linear.robustness import coupled_margins
    from ..sim.design import prepared

    ctrl = prepared(design, setup).controller
    p = LoopParameters.from_controller(ctrl, linearise_switching=True)
    return coupled_margins(p, _input_matrices(ctrl, setup, angles), setup.sample_time, design.structure.hold)


def plant_margins(design: Design, plants, angles) -> np.ndarray:
    """The margins the tune's constraint asks of `design`, on each plant: the coupled loop linearised along
    `angles` (switching term linearised), continuous and sampled at T_s with the design's hold.

    The margin is minus the rightmost eigenvalue's real part (continuous) and -ln(spectral radius) / T_s
    (sampled), :func:`udesmc.linear.robustness.coupled_margins`; the constraint holds when every entry is
    at least the required margin.

    Parameters
    ----------
    design : Design
    plants : sequence of (str, ScenarioSetup)
        From :func:`robust_plants`.
    angles : array_like, shape (n, K)
        From :func:`constraint_angles`.

    Returns
    -------
    ndarray, shape (P, 2)
        Per plant (continuous, sampled) margin (1/s).
    """
    return np.array([_plant_margin(design, s, angles) for _, s in plants], dtype=float).reshape(-1, 2)


def _margin(design: Design, plants, angles) -> float:
    """Worst margin (1/s) of the coupled linearised loop, continuous and sampled, over the plants."""
    worst = np.inf
    for _, s in plants:
        worst = min(worst, *_plant_margin(design, s, angles))
        if worst < -1e3:
            break
    return float(worst)




def with_sensors(plants, profile) -> list:
    """The plants with their joint angles measured by `profile`, plant i with the noise seed ``profile.seed + i``.

    Parameters
    ----------
    plants : sequence of (str, ScenarioSetup)
    profile : SensorProfile

    Returns
    -------
    list of (str, ScenarioSetup)
    """
    return [(label, dataclasses.replace(s, scenario=dataclasses.replace(profile, seed=profile.seed + i).apply(s.scenario)))
            for i, (label, s) in enumerate(plants)]


def _sigma(profile) -> float:
    from ..linear.noise import profile_sigma

    return profile_sigma(profile)


def linear_measures(design: Design, plants, angles, sigma: float, need=LINEAR_MEASURES) -> dict:
    """The linear measures of `design` (see the module notes): ``{measure: value}``.

    Parameters
    ----------
    design : Design
    plants : sequence of (str, ScenarioSetup)
        The margin's plants; the noise is predicted on the first.
    angles : array_like (n, K)
        The references' angles (:func:`constraint_angles`).
    sigma : float
        The RMS angle measurement error per sample (rad), :func:`udesmc.studies.sensors.profile_sigma`.
    need : sequence of str
        The measures to compute (cheapest first: a caller that stops at the first violated goal asks for one).

    Returns
    -------
    dict
    """
    from ..linear.noise import noise_amplification
    from ..linear.robustness import effective_input_matrices
    from ..sim.design import prepared

    out = {}
    setup = plants[0][1]
    ctrl = prepared(design, setup).controller
    if "estimator_speed" in need:
        fastest = 0.0
        if ctrl.estimator is not None:
            from ..control.estimator import estimator_matrices

            est = ctrl.estimator
            fastest = float(np.max(np.abs(np.linalg.eigvals(estimator_matrices(est.b, est.observer_gain, est.tf)[0]))))
        out["estimator_speed"] = fastest * setup.sample_time / math.pi
    if "margin" in need:      # the error system of Eq. (37)-(38) is that of a UDE design
        out["margin"] = _margin(design, plants, angles) if ctrl.estimator is not None else math.nan
    if "noise" in need:
        at = np.asarray(angles)[np.linspace(0, len(angles) - 1, NOISE_CONFIGURATIONS).round().astype(int)]
        na = noise_amplification(ctrl, effective_input_matrices(setup.true_robot, at), setup.sample_time, sigma,
                                 float(setup.saturation), hold=design.structure.hold, name=design.name, with_peak=False)
        out["noise"] = float(np.max(na.predicted_rms)) / float(setup.saturation) if sigma > 0 else 0.0
    return out


def run_measures(result, reference=None) -> dict:
    """The nonlinear measures of one run (see the module notes): ``{measure: value}``, inf for a run that left
    the bounds.

    Parameters
    ----------
    result : TrackingResult
    reference : ndarray, optional
        :func:`udesmc.sim.verdict.reference_at` of the run, where the caller has it.

    Returns
    -------
    dict
    """
    from ..sim.verdict import verdict_measures

    if result.diverged is not None:
        return {m: math.inf for m in NONLINEAR_MEASURES}
    v = verdict_measures(result, reference)
    return {"table5": float(np.max(result.metrics.ratio_percent)), "at_limit": float(v["at_limit_share"]),
            "torque_tv": float(v["tv_ratio"])}


def _worst(per_plant: list) -> dict:
    return {m: max(p[m] for p in per_plant) for m in NONLINEAR_MEASURES} if per_plant else {}


@dataclass(frozen=True)
class GoalValues(ToDict):
    """A design's goals measured.

    Attributes
    ----------
    design : str
    goals : Goals
    measures : dict
        ``{measure: value}``: the linear measures and the nonlinear ones, worst over the plants.
    normalised : dict
        ``{goal name: normalised value}`` (< 1: met).
    per_plant : tuple of dict
        Each plant's nonlinear measures (empty when the runs were not made).
    plants : tuple of str
        The plants' labels.
    """

    design: str
    goals: Goals
    measures: dict
    normalised: dict
    per_plant: tuple = ()
    plants: tuple = ()

    @property
    def unmet(self) -> list:
        """The hard goals not met, by name."""
        return self.goals.unmet(self.normalised)

    @property
    def met(self) -> bool:
        """Every hard goal met."""
        return not self.unmet

    @property
    def worst_soft(self) -> float:
        """The largest normalised soft goal (what a tune minimises)."""
        return max(self.normalised[g.name] for g in self.goals.soft)

    @property
    def worst_hard(self) -> float:
        """The largest normalised hard goal (0 without hard goals)."""
        return max((self.normalised[g.name] for g in self.goals.hard), default=0.0)

    @property
    def binding(self) -> str:
        """The goal with the largest normalised value."""
        return max(self.goals.goals, key=lambda g: (self.normalised[g.name], g.hard)).name

    def worst_plant(self, measure: str) -> int:
        """The plant where a nonlinear measure is largest (0 without runs).

        Parameters
        ----------
        measure : str

        Returns
        -------
        int
        """
        if not self.per_plant or measure not in NONLINEAR_MEASURES:
            return 0
        return int(np.argmax([p[measure] for p in self.per_plant]))

    def line(self) -> str:
        """Every goal's normalised value in one line, e.g. ``tracking 0.52, saturation 0.21 (hard), ...; hard goals
        met`` or ``...; hard goals not met: smoothness``.

        Returns
        -------
        str
        """
        parts = [f"{g.name} {self.normalised[g.name]:.3g}{' (hard)' if g.hard else ''}" for g in self.goals.goals]
        tail = "every hard goal met" if self.met else "hard goals not met: " + ", ".join(self.unmet)
        return ", ".join(parts) + "; " + tail

    def _dict_fields(self) -> dict:
        """The goal set by name, the measures, the verdicts."""
        return {"design": self.design, "goals": self.goals.name, "sensors": self.goals.sensors,
                "measures": self.measures, "normalised": self.normalised, "met": self.met, "unmet": self.unmet,
                "binding": self.binding, "plants": list(self.plants), "per_plant": list(self.per_plant)}


def goal_values(design_name: str, goals: Goals, measures: dict, per_plant=(), plants=()) -> GoalValues:
    """A :class:`GoalValues` from measured values.

    Parameters
    ----------
    design_name : str
    goals : Goals
    measures : dict
        ``{measure: value}``.
    per_plant : sequence of dict
    plants : sequence of str

    Returns
    -------
    GoalValues
    """
    return GoalValues(design=design_name, goals=goals, measures=dict(measures), normalised=goals.normalised(measures),
                      per_plant=tuple(per_plant), plants=tuple(plants))


def runs_on_plants(design: Design, plants, duration: float | None = None) -> list:
    """`design`'s run on each plant, the plants batched in one loop per :data:`udesmc.sim.compiled.MAX_PLANTS`.

    Parameters
    ----------
    design : Design
    plants : sequence of (str, ScenarioSetup)
    duration : float, optional
        Shorter runs (s).

    Returns
    -------
    list of TrackingResult
        In the plants' order.
    """
    from ..config.scenario import MAX_PLANTS
    from ..sim.design import prepared, run_together

    out = []
    for lo in range(0, len(plants), MAX_PLANTS):
        part = plants[lo:lo + MAX_PLANTS]
        runs = [prepared(dataclasses.replace(design, name=f"plant-{lo + j}"), s) for j, (_, s) in enumerate(part)]
        study = run_together(runs, plants=[r.setup for r in runs], keep_going=True, duration=duration)
        out.extend(study[r.name] for r in runs)
    return out


def table5_rows(results) -> np.ndarray:
    """Each run's Table 5 row, 100 max|e_i| / A_i (%); inf on every joint of a run that left the bounds.

    Parameters
    ----------
    results : sequence of TrackingResult

    Returns
    -------
    ndarray (P, K)
    """
    return np.array([np.full(r.error.shape[1], np.inf) if r.diverged is not None
                     else np.asarray(r.metrics.ratio_percent, dtype=float) for r in results], dtype=float)


def evaluate_goals(design: Design, plants, goals: Goals, duration: float | None = None, angles=None,
                   results=None) -> GoalValues:
    """Every goal of `goals` measured for `design` on `plants` (under the goals' sensor profile).

    Parameters
    ----------
    design : Design
    plants : sequence of (str, ScenarioSetup)
        Plant 0 is the scenario's; the profile is applied here (:func:`with_sensors`).
    goals : Goals
    duration : float, optional
        Shorter runs (s).
    angles : array_like, optional
        Default :func:`constraint_angles` of plant 0's scenario.
    results : sequence of TrackingResult, optional
        The runs already made on `plants` under the profile (else they are run here).

    Returns
    -------
    GoalValues
    """
    profile = goals.profile()
    measured = with_sensors(plants, profile)
    angles = constraint_angles(plants[0][1].scenario) if angles is None else angles
    measures = linear_measures(design, plants, angles, _sigma(profile),
                               need=tuple(m for m in LINEAR_MEASURES if any(g.measure == m for g in goals.goals)))
    runs = list(results) if results is not None else runs_on_plants(design, measured, duration)
    per = [run_measures(r) for r in runs]
    measures.update(_worst(per))
    return goal_values(design.name, goals, measures, per, [p[0] for p in plants])


#: Every this-many samples of a run are kept in a :class:`GoalTrace` (a figure's resolution).
TRACE_STRIDE = 10


@dataclass(frozen=True)
class GoalTrace(ToDict):
    """Where a design's largest goal is set: the run on the plant where its binding goal's measure is worst.

    Attributes
    ----------
    design : str
    goal : str
        The binding goal (:attr:`GoalValues.binding`).
    measure : str
    normalised : float
        Its normalised value.
    plant : str
        The plant's label (the scenario's for a linear goal).
    t : ndarray (m,)
        Times (s), every :data:`TRACE_STRIDE`-th sample.
    error_percent : ndarray (m,)
        The largest joint's 100 |e_i| / A_i (%).
    torque : ndarray (m,)
        The largest joint's |applied torque| (N m).
    torque_limit : float
        (N m)
    tracking_limit : float or None
        The tracking goal's limit (%), where the set has one.
    """

    design: str
    goal: str
    measure: str
    normalised: float
    plant: str
    t: np.ndarray
    error_percent: np.ndarray
    torque: np.ndarray
    torque_limit: float
    tracking_limit: float | None = None

    def plot(self):
        """The run's error and torque against the goals' limits; a matplotlib Figure.

        Returns
        -------
        udesmc.util.PlotResult
            Two axes: the largest joint's error (% of its amplitude) with the tracking goal's limit, and the
            largest joint's |torque| with the torque limit.
        """
        from matplotlib.figure import Figure

        from ..util import PlotResult

        fig = Figure(figsize=(6.5, 4.4), layout="constrained")
        ax1, ax2 = fig.subplots(2, 1, sharex=True)
        ax1.plot(self.t, self.error_percent, lw=0.8, label="largest joint's error")
        if self.tracking_limit is not None:
            ax1.axhline(self.tracking_limit, color="C3", ls="--", lw=1.0, label="tracking goal's limit")
        ax1.set_ylabel("100 |e_i| / A_i (%)")
        ax1.legend(loc="upper right", fontsize=8)
        ax2.plot(self.t, self.torque, lw=0.6, color="C1", label="largest joint's |torque|")
        ax2.axhline(self.torque_limit, color="C3", ls="--", lw=1.0, label="torque limit")
        ax2.set_ylabel("|tau| (N m)")
        ax2.set_xlabel("t (s)")
        ax2.legend(loc="upper right", fontsize=8)
        ax1.set_title(f"{self.design}: {self.goal} ({self.normalised:.3g} of its limit) on {self.plant}", fontsize=9)
        return PlotResult(fig, [ax1, ax2])

    def _dict_fields(self) -> dict:
        """Without the series."""
        return {"design": self.design, "goal": self.goal, "measure": self.measure, "normalised": self.normalised,
                "plant": self.plant, "torque_limit": self.torque_limit, "tracking_limit": self.tracking_limit}


def goal_trace(values: GoalValues, results, plants) -> GoalTrace:
    """The :class:`GoalTrace` of `values` from the runs it was measured on.

    Parameters
    ----------
    values : GoalValues
    results : sequence of TrackingResult
        The runs on `plants`, in their order.
    plants : sequence of (str, ScenarioSetup)

    Returns
    -------
    GoalTrace
    """
    g = next(x for x in values.goals.goals if x.name == values.binding)
    i = values.worst_plant(g.measure)
    r, (label, s) = results[i], plants[i]
    amp = np.asarray(s.scenario.reference.amplitude, dtype=float)
    amp = np.where(amp > 0, amp, np.inf)
    m = min(len(r.tau), len(r.error), len(r.t))
    err = 100.0 * np.max(np.abs(np.asarray(r.error, dtype=float)[:m]) / amp, axis=1) if m else np.zeros(0)
    tau = np.max(np.abs(np.asarray(r.tau, dtype=float)[:m]), axis=1) if m else np.zeros(0)
    track = next((x.limit for x in values.goals.goals if x.measure == "table5"), None)
    return GoalTrace(design=values.design, goal=g.name, measure=g.measure, normalised=float(values.normalised[g.name]),
                     plant=label, t=np.asarray(r.t, dtype=float)[:m][::TRACE_STRIDE], error_percent=err[::TRACE_STRIDE],
                     torque=tau[::TRACE_STRIDE], torque_limit=float(s.saturation), tracking_limit=track)


def pareto_front(evaluated, goals: Goals, x: str, y: str) -> tuple[np.ndarray, np.ndarray]:
    """The trade-off between two goals among a tune's evaluated candidates: those that meet every other hard goal,
    and the non-dominated ones among them (no other is at most as large in both and smaller in one).

    Parameters
    ----------
    evaluated : array_like (E, G)
        Normalised goals per candidate, in the goal set's order (:attr:`udesmc.studies.tune.TuneResult.evaluated`).
    goals : Goals
    x, y : str
        The two goals' names (e.g. ``"tracking"`` and ``"smoothness"``).

    Returns
    -------
    (ndarray (n, 2), ndarray (m, 2))
        The candidates' (x, y) that meet every other hard goal, and the front among them sorted by x.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.config.goals import load_goals
    >>> from udesmc.studies.goals import pareto_front
    >>> g = load_goals()
    >>> names = [x.name for x in g.goals]
    >>> rows = np.full((3, len(names)), 0.5)
    >>> rows[:, names.index("tracking")] = [1.0, 0.8, 0.9]
    >>> rows[:, names.index("smoothness")] = [0.5, 0.7, 0.8]
    >>> pareto_front(rows, g, "tracking", "smoothness")[1].tolist()
    [[0.8, 0.7], [1.0, 0.5]]
    """
    names = [g.name for g in goals.goals]
    E = np.asarray(evaluated, dtype=float).reshape(-1, len(names))
    ix, iy = names.index(x), names.index(y)
    others = [i for i, g in enumerate(goals.goals) if g.hard and i not in (ix, iy)]
    ok = np.all(np.nan_to_num(E[:, others], nan=0.0) <= 1.0, axis=1) & np.isfinite(E[:, ix]) & np.isfinite(E[:, iy])
    pts = E[ok][:, [ix, iy]]
    order = np.lexsort((pts[:, 1], pts[:, 0]))
    front, best_y = [], np.inf
    for p in pts[order]:
        if p[1] < best_y:
            front.append(p)
            best_y = p[1]
    return pts, np.array(front, dtype=float).reshape(-1, 2)
