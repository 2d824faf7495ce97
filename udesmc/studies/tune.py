"""Tune the gains of an SMC + UDE design on the full nonlinear model, robust to the scenario's uncertainty.

:func:`tune` optimises, per joint, the sliding-surface slope lambda (1/s), the reaching gain eta_0
(rad/s^2) and the three poles of the observer + UDE as implemented (-a, -a rho, -a rho^2, 1/s; they
give the observer gain L = [beta_1, beta_2] of Eq. (29) and the filter time constant t_f of Eq. (15)),
with CMA-ES (the ``cma`` package). The structure of the start design (nominal model, estimator hold,
what the estimators are fed, clipping or torque allocation, shaped references) is kept; D is kept.

The objective of a candidate is its worst value over the robust set: the scenario's true plant and
`robust` plants drawn from a dispersion file (:mod:`udesmc.config.dispersions`, a seed of its own),
each simulated on the full free-floating model through the engine, all candidates of a generation
batched in one run per plant:

* ``"goals"`` (default): the requirements of a goal set (:mod:`udesmc.config.goals`, measured by
  :mod:`udesmc.studies.goals`), as MATLAB's ``systune`` takes them: every goal normalised so that < 1
  is met; the worst soft goal is minimised subject to every hard goal <= 1, every run measuring the joint
  angles with the goal set's sensor profile (default the 17-bit encoder; plant i its own noise stream).
  The constraint is handled by feasibility ranking, which suits CMA-ES (it only ranks candidates): a
  candidate whose linear hard goals (margin, estimator speed, noise: known before a run) are not all met
  is refused unsimulated (``INFEASIBLE`` plus its worst violation, capped); one whose runs miss a hard
  goal is ``VIOLATED`` plus its worst hard goal; one that meets every hard goal is its worst soft goal
  (< ``VIOLATED``). So every feasible candidate ranks before every infeasible one, and infeasible ones
  rank by how far they miss. If no candidate meets every hard goal, the least infeasible is returned and
  the goals it misses are named (:attr:`TuneResult.unmet`). With shaped references (the start design's
  ``reference_window``) and ``search_shaping``, the window and the blend time are searched too;
* ``"table5"``: the largest Table 5 entry, 100 max_t |e_i| / A_i (%);
* ``"rms"``: the largest per-joint RMS error relative to the amplitude (%);
* ``"table5+tv"``: the largest Table 5 entry plus ``tv_weight`` times the largest total variation of
  the applied torque (N m), which penalises chattering.

Hard constraint of the three legacy objectives (exact angles unless the scenario has sensors): the coupled
loop linearised along the references (:mod:`udesmc.linear`, switching term linearised) must have every
eigenvalue left of ``-margin`` (1/s), continuous and sampled at
T_s with the design's hold, for every plant of the robust set. A candidate that violates it is
refused before it is simulated (its value is ``INFEASIBLE`` plus the shortfall, so the search
still sees which way is feasible); a run that leaves the scenario's bounds is ``DIVERGED`` minus the
time it lasted.

Deterministic for a given seed: the search draws its samples from its own generator, the robust set
from the dispersion file's seeded draws, and the engine is deterministic. After each generation the
whole state is written atomically to a checkpoint; :func:`tune` given the same checkpoint resumes
and ends where an uninterrupted run ends.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import pickle
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config.design import Design, design_to_toml
from ..config.goals import Goals, load_goals
from ..errors import ConfigError, DesignError
from ..util import PlotResult, ToDict, UntrustedData, atomic_write_bytes, dump_data, load_data, readable_scale
from .goals import (GoalValues, _margin, _sigma, constraint_angles, evaluate_goals, goal_values, linear_measures,
                    plant_margins, run_measures, runs_on_plants, with_sensors)

__all__ = ["TuneOptions", "TuneResult", "Candidate", "tune", "robust_plants", "validate", "Validation",
           "validation_seed", "VALIDATION_SEED_OFFSET",
           "OBJECTIVES", "INFEASIBLE",
           "DIVERGED", "design_vector", "vector_design", "estimator_from_poles", "constraint_angles",
           "plant_margins", "run_on_plants", "fingerprints", "record_path", "write_tuned", "load_tuned",
           "TunedDesign", "RECORD_KIND", "plot_history"]

OBJECTIVES = ("goals", "table5", "rms", "table5+tv")
#: Objective value of a candidate refused by the linear constraint (plus its margin shortfall, 1/s).
INFEASIBLE = 1.0e5
#: Objective value of a candidate whose run left the bounds (minus the time it lasted, s).
DIVERGED = 1.0e4
#: Objective value of a candidate whose runs miss a hard goal (plus its worst hard goal, capped below DIVERGED / 2).
VIOLATED = 1.0e3
_PER_JOINT = 4          # ln lam, ln eta0, ln a, ln(rho - 1)
_SHAPING = 2            # ln window, ln blend time (with search_shaping)
#: The shaped references' window and blend time a search may set (s).
SHAPING_RANGE = (0.02, 2.0)


@dataclass(frozen=True)
class TuneOptions(ToDict):
    """What :func:`tune` optimises and how long.

    Parameters
    ----------
    objective : {"goals", "table5", "rms", "table5+tv"}
        See the module notes.
    goals : Goals or None
        The goal set of ``"goals"`` (:func:`udesmc.config.goals.load_goals`); None: :func:`tune` takes
        the packaged ``default`` set, or ``shaped`` for a start design with shaped references.
    budget : int
        Candidate evaluations at most (each candidate is run on every plant of the robust set).
    robust : int
        Plants drawn from the dispersions besides the scenario's own true plant.
    seed : int
        Seed of the search and of the robust set's draws.
    margin : float
        Required margin of the coupled linearised loop (1/s), continuous and sampled (the legacy
        objectives; ``"goals"`` takes its goal set's margin goal).
    popsize : int or None
        Candidates per generation; None: CMA-ES's default 4 + 3 ln(n).
    sigma0 : float
        Initial step of the search in the log-parameters (0.3 is about 35 % per gain).
    tv_weight : float
        Weight of the torque's total variation (% per N m) for ``"table5+tv"``.
    duration : float or None
        Shorter runs (s) than the scenario's, e.g. for tests.
    search_shaping : bool
        Also search the shaped references' window and blend time (a start design with shaped references).
    """

    objective: str = "goals"
    budget: int = 400
    robust: int = 3
    seed: int = 0
    margin: float = 0.5
    popsize: int | None = None
    sigma0: float = 0.3
    tv_weight: float = 0.1
    duration: float | None = None
    goals: Goals | None = None
    search_shaping: bool = False

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise ConfigError("--objective", "objective", self.objective, f"must be one of {', '.join(OBJECTIVES)}")
        for name, lo in (("budget", 1), ("robust", 0), ("seed", 0)):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < lo:
                raise ConfigError(f"--{name}", name, v, f"must be a whole number >= {lo}")
        for name in ("margin", "sigma0", "tv_weight"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0) or (name == "sigma0" and v == 0):
                raise ConfigError(f"--{name.replace('_', '-')}", name, v, "must be finite and positive")
        if self.popsize is not None and (not isinstance(self.popsize, (int, np.integer)) or self.popsize < 2):
            raise ConfigError("--popsize", "popsize", self.popsize, "must be a whole number >= 2")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError("--duration", "duration", self.duration, "must be finite and > 0 (s)")


def estimator_from_poles(a, rho):
    """beta_1, beta_2 (Eq. 29) and t_f (Eq. 15) placing the implemented estimator at -a, -a rho, -a rho^2.

    The observer + UDE as implemented has the characteristic polynomial
    s^3 + beta_1 s^2 + beta_2 s + beta_2 / t_f, so
    (s + a)(s + a rho)(s + a rho^2) gives beta_1 = a (1 + rho + rho^2),
    beta_2 = a^2 rho (1 + rho + rho^2) and beta_2 / t_f = a^3 rho^3.

    Parameters
    ----------
    a : array_like
        The slowest pole's magnitude (1/s), > 0.
    rho : array_like
        The spacing between the poles, > 1.

    Returns
    -------
    beta1 : ndarray (1/s)
    beta2 : ndarray (1/s^2)
    tf : ndarray (s)
    """
    a, rho = np.asarray(a, dtype=float), np.asarray(rho, dtype=float)
    s = 1.0 + rho + rho * rho
    beta1 = a * s
    beta2 = a * a * rho * s
    return beta1, beta2, beta2 / (a ** 3 * rho ** 3)


def _poles_of(beta1, beta2, tf) -> np.ndarray:
    """The implemented estimator's three poles per joint, (K, 3), sorted by magnitude."""
    out = []
    for b1, b2, t in zip(beta1, beta2, tf):
        r = np.roots([1.0, b1, b2, b2 / t])
        out.append(r[np.argsort(np.abs(r))])
    return np.array(out)


def design_vector(design: Design, shaping: bool = False) -> np.ndarray:
    """The search's coordinates of an SMC + UDE design: per joint ln lam, ln eta0, ln a, ln(rho - 1); with
    `shaping`, then ln of the shaped references' window and of their blend time (s).

    a and rho come from the magnitudes of the implemented estimator's poles (slowest a, spacing the
    square root of the fastest over the slowest), so a design whose poles are not -a, -a rho, -a rho^2
    is mapped to the nearest such placement.

    Parameters
    ----------
    design : Design
        Kind "smc-ude", with observer_gain or observer_poles.
    shaping : bool
        Also the window and blend time (the design's ``reference_window`` and ``reference_start``, > 0).

    Returns
    -------
    ndarray, shape (4 K,) or (4 K + 2,)

    Raises
    ------
    DesignError
        For another kind of design, or `shaping` for a design without shaped references.
    """
    if design.kind != "smc-ude":
        raise DesignError(f"design {design.name!r}: tune optimises SMC + UDE designs, not {design.kind!r}")
    from ..control.observer import observer_gain

    if design.observer_gain is not None:
        L = np.asarray(design.observer_gain, dtype=float)
    else:
        L = observer_gain(np.asarray(design.observer_poles, dtype=complex))
    mag = np.abs(_poles_of(L[:, 0], L[:, 1], np.asarray(design.tf, dtype=float)))
    a = mag[:, 0]
    rho = np.maximum(np.sqrt(mag[:, 2] / mag[:, 0]), 1.0 + 1e-3)
    lam, eta0 = np.asarray(design.lam, dtype=float), np.maximum(np.asarray(design.eta0, dtype=float), 1e-6)
    x = np.stack([np.log(lam), np.log(eta0), np.log(a), np.log(rho - 1.0)], axis=1).ravel()
    if not shaping:
        return x
    st = design.structure
    if not (st.reference_window and st.reference_window > 0 and st.reference_start and st.reference_start > 0):
        raise DesignError(f"design {design.name!r}: searching the shaped references needs a reference_window and a "
                          "reference_start > 0 to start from")
    return np.r_[x, np.log(st.reference_window), np.log(st.reference_start)]


def vector_design(x, template: Design, name: str) -> Design:
    """The SMC + UDE design at the search's coordinates `x` (see :func:`design_vector`), structure and D of `template`.

    Parameters
    ----------
    x : array_like, shape (4 K,) or (4 K + 2,)
        With 4 K + 2 coordinates, the last two set the shaped references' window and blend time.
    template : Design
    name : str

    Returns
    -------
    Design
    """
    K = template.n_joints
    x = np.asarray(x, dtype=float)
    if x.size == K * _PER_JOINT + _SHAPING:
        lo, hi = SHAPING_RANGE
        st = dataclasses.replace(template.structure, reference_window=float(np.clip(np.exp(x[-2]), lo, hi)),
                                 reference_start=float(np.clip(np.exp(x[-1]), lo, hi)))
        template = dataclasses.replace(template, structure=st)
        x = x[:-_SHAPING]
    v = x.reshape(K, _PER_JOINT)
    lam, eta0, a, rho = np.exp(v[:, 0]), np.exp(v[:, 1]), np.exp(v[:, 2]), 1.0 + np.exp(v[:, 3])
    beta1, beta2, tf = estimator_from_poles(a, rho)
    return dataclasses.replace(template, name=name, lam=tuple(map(float, lam)), eta0=tuple(map(float, eta0)),
                               tf=tuple(map(float, tf)), observer_poles=None,
                               observer_gain=tuple((float(p), float(q)) for p, q in zip(beta1, beta2)),
                               source="<tune>")


@dataclass(frozen=True)
class Candidate(ToDict):
    """One evaluated candidate: its coordinates, value and what decided it.

    Attributes
    ----------
    x : ndarray (4 K,)
    value : float
        Objective (%), or INFEASIBLE + shortfall (1/s), or DIVERGED - survival time (s).
    margin : float
        Worst margin of the coupled linearised loop over the robust set (1/s).
    rows : ndarray (P, K) or None
        Table 5 rows (%) on each plant; None when refused by the constraint.
    goals : dict or None
        With the ``"goals"`` objective: every goal's normalised value (NaN where not measured).
    """

    x: np.ndarray
    value: float
    margin: float
    rows: np.ndarray | None
    goals: dict | None = None


@dataclass
class TuneResult(ToDict):
    """What :func:`tune` found.

    Attributes
    ----------
    design : Design
        The best candidate as a design (write it with :meth:`design_text`).
    value : float
        Its objective over the robust set (%).
    start_value : float
        The start design's objective on the same robust set (%).
    rows : ndarray (P, K)
        The best design's Table 5 rows (%) on each plant of the robust set (plant 0: the scenario's).
    plants : list of str
        Labels of the robust set's plants.
    history : ndarray (E, 2)
        Evaluation count and best value so far after each generation.
    evaluations, generations, refused, diverged : int
        Candidates evaluated, generations, refused by the linear constraint, whose run diverged.
    margin : float
        The best design's worst coupled-loop margin (1/s).
    wall_s : float
        Wall time of the search (s), resumed parts included.
    options : TuneOptions
        The search's settings.
    goals : GoalValues or None
        With the ``"goals"`` objective: the best design's goals on the robust set (in sample).
    evaluated : ndarray (E, G) or None
        With ``"goals"``: every evaluated candidate's normalised goals (the goal set's order; NaN where not
        measured, e.g. the runs of a candidate refused by a linear goal), the tuner's trade-offs
        (:func:`udesmc.studies.goals.pareto_front`).
    """

    design: Design
    value: float
    start_value: float
    rows: np.ndarray
    plants: list
    history: np.ndarray
    evaluations: int
    generations: int
    refused: int
    diverged: int
    margin: float
    wall_s: float
    options: TuneOptions
    goals: GoalValues | None = None
    evaluated: np.ndarray | None = None

    @property
    def unmet(self) -> list:
        """The hard goals the best design misses on the robust set (empty without goals)."""
        return [] if self.goals is None else self.goals.unmet

    @property
    def evaluations_per_s(self) -> float:
        """Candidate evaluations per second of wall time (each on every plant)."""
        return self.evaluations / self.wall_s if self.wall_s > 0 else float("nan")

    def header(self) -> str:
        """How the design was found, for the design file's header comment.

        Returns
        -------
        str
            Two lines: the search (objective, budget and evaluations used, generations, seed, size
            of the robust set, margin in 1/s) and the best objective against the start design's.
        """
        o = self.options
        if o.objective == "goals" and o.goals is not None:
            g = o.goals
            met = ("every hard goal met" if not self.unmet else "hard goals NOT met: " + ", ".join(self.unmet))
            return (f"Tuned by `udesmc tune`: CMA-ES against the goal set {g.name!r} under {g.sensors}, budget "
                    f"{o.budget} evaluations ({self.evaluations} used, {self.generations} generations), seed {o.seed}, "
                    f"robust set of {len(self.plants)} plants.\n"
                    f"Worst normalised goal over the robust set: {self.value:.6g} (start design: {self.start_value:.6g}); "
                    f"{met}.")
        return (f"Tuned by `udesmc tune`: CMA-ES, objective {o.objective}, budget {o.budget} evaluations "
                f"({self.evaluations} used, {self.generations} generations), seed {o.seed}, robust set of "
                f"{len(self.plants)} plants, margin {o.margin:g} 1/s.\n"
                f"Best objective over the robust set: {self.value:.6g} (start design: {self.start_value:.6g}).")

    def design_text(self) -> str:
        """The design file's text (TOML, loads back to :attr:`design`).

        Returns
        -------
        str
            :func:`udesmc.config.design.design_to_toml` of :attr:`design`, :meth:`header` as its
            header comment.
        """
        return design_to_toml(self.design, header_comment=self.header())

    def _dict_fields(self) -> dict:
        """Plain-data form, units in the key names (``value_percent``, ``margin_per_s``, ``wall_s``).

        Returns
        -------
        dict
            The fields, the design as :meth:`Design.to_dict`, the options as a dict, and
            ``evaluations_per_s``; ``rows_percent`` and ``history`` stay ndarrays.
        """
        return {"design": self.design.to_dict(), "value_percent": self.value, "start_value_percent": self.start_value,
                "rows_percent": self.rows, "plants": self.plants, "history": self.history,
                "evaluations": self.evaluations, "generations": self.generations, "refused": self.refused,
                "diverged": self.diverged, "margin_per_s": self.margin, "wall_s": self.wall_s,
                "evaluations_per_s": self.evaluations_per_s, "options": dataclasses.asdict(self.options),
                "goals": None if self.goals is None else self.goals.to_dict(), "unmet": self.unmet}

    def plot(self):
        """The best objective against the number of evaluations; a matplotlib Figure.

        Returns
        -------
        udesmc.util.PlotResult
            One axis: the best value so far (log axis) as a step over the evaluation count, the
            start design's value dotted.
        """
        return plot_history(self.history, self.start_value, self.options.objective)


def plot_history(history, start_value: float, objective: str, title: str | None = None):
    """The best objective against the number of evaluations (a tune's convergence); a matplotlib Figure.

    Parameters
    ----------
    history : array_like, shape (E, 2)
        Evaluation count and best value so far after each generation (:attr:`TuneResult.history`).
    start_value : float
        The start design's value, drawn dotted (not drawn when not finite).
    objective : str
        The objective's name, for the axis label.
    title : str, optional

    Returns
    -------
    udesmc.util.PlotResult
        One axis: the best value so far (log axis) as a step over the evaluation count.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 3.6), layout="constrained")
    ax = fig.subplots()
    h = np.asarray(history, dtype=float).reshape(-1, 2)
    ax.step(h[:, 0], h[:, 1], where="post", label="best so far")
    if math.isfinite(start_value):
        ax.axhline(start_value, color="0.5", ls=":", label="start design")
    ax.set_xlabel("candidate evaluations")
    ax.set_ylabel("worst normalised goal (soft; 1000 + worst hard\nwhile one is missed)" if objective == "goals"
                  else f"objective ({objective}, %)")
    readable_scale(ax.yaxis, np.append(h[:, 1], start_value))
    if title:
        ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    return PlotResult(fig)


# --- the robust set ------------------------------------------------------------------------------

def robust_plants(setup, robust: int, seed: int, dispersions=None) -> list[tuple[str, object]]:
    """The scenario's setup and `robust` setups with plants drawn from `dispersions`, as (label, setup).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on the nominal robot (:func:`udesmc.sim.scenario.prepare`); its true plant is plant 0.
    robust : int
        How many drawn plants.
    seed : int
        The draws' seed (run i of the dispersion file with this seed is plant i + 1).
    dispersions : Dispersions, optional
        Default: the embedded dispersion file. Quantities that change the sample time are not used
        here (every plant runs at the scenario's T_s).

    Returns
    -------
    list of (str, ScenarioSetup)
    """
    out = [("scenario's plant", setup)]
    if robust <= 0:
        return out
    from ..config.dispersions import load_dispersions

    disp = load_dispersions() if dispersions is None else dispersions
    from ..sim.scenario import drawn_setup, scaled_params

    base_params = scaled_params(setup.robot.params, setup.scenario)      # the true plant before its payload
    for i in range(robust):
        d = disp.draw(i, seed, base_params, setup.scenario)
        disp.check(d)
        out.append((f"drawn plant {i} (seed {seed})", drawn_setup(setup, d, keep_timing=True)))
    return out


# --- evaluation -------------------------------------------------------------------------------

class _Randn:
    """CMA-ES's normal draws from a generator of our own (so a resumed search replays the same draws)."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(7,)))

    def __call__(self, *shape):
        return self.rng.standard_normal(shape)


@dataclass(frozen=True)
class Validation(ToDict):
    """A design re-run on plants the tuning never saw (:func:`validate`).

    Attributes
    ----------
    seed : int
        The seed the plants were drawn with.
    nominal_percent : float
        The largest Table 5 entry on the scenario's plant (%).
    rows_percent : ndarray (n, K)
        Each drawn plant's Table 5 row (%; inf for a run that left the bounds).
    worst_percent : float
        The largest entry over the drawn plants (%).
    worst_over_nominal : float
        worst_percent / nominal_percent.
    diverged : int
        Drawn plants whose run left the bounds.
    holds : bool
        Every drawn plant's run passes the one verdict rule (:mod:`udesmc.sim.verdict`: stable and smooth,
        hence inside the bounds) and worst_over_nominal <= `ratio_limit`.
    ratio_limit : float
    failed : int
        Drawn plants whose run does not pass the verdict rule (those that left the bounds among them).
    goals : GoalValues or None
        With a goal set: its goals on the drawn plants (out of sample), the runs measuring the angles with
        its sensor profile; ``holds`` then also asks every hard goal met.
    """

    seed: int
    nominal_percent: float
    rows_percent: np.ndarray
    worst_percent: float
    worst_over_nominal: float
    diverged: int
    holds: bool
    ratio_limit: float
    failed: int = 0
    goals: GoalValues | None = None

    def _dict_fields(self) -> dict:
        """Plain-data form (JSON-ready).

        Returns
        -------
        dict
        """
        return {"seed": self.seed, "plants": int(self.rows_percent.shape[0]), "nominal_percent": self.nominal_percent,
                "worst_percent": self.worst_percent, "worst_over_nominal": self.worst_over_nominal,
                "diverged": self.diverged, "failed": self.failed, "holds": self.holds, "ratio_limit": self.ratio_limit,
                "rows_percent": np.where(np.isfinite(self.rows_percent), self.rows_percent, -1.0).tolist(),
                "goals": None if self.goals is None else self.goals.to_dict()}


def run_on_plants(design: Design, plants, duration: float | None = None, verdicts: list | None = None) -> np.ndarray:
    """Table 5 row of `design` on each plant, the plants batched in one loop (:func:`udesmc.sim.engine.run`
    with ``plants``), as many loops as the compiled loop's plant limit needs.

    Parameters
    ----------
    design : Design
    plants : sequence of (str, ScenarioSetup)
        From :func:`robust_plants`.
    duration : float, optional
        Shorter runs (s).
    verdicts : list, optional
        When given, each plant's :class:`udesmc.sim.verdict.Verdict` (the one verdict rule) is appended to it.

    Returns
    -------
    ndarray, shape (P, K)
        100 max|e_i| / A_i (%) per plant; inf on every joint of a run that left the bounds.
    """
    from ..sim.verdict import judge

    rows = []
    for r, (_, s) in zip(runs_on_plants(design, plants, duration), plants):
        if verdicts is not None:
            verdicts.append(judge(r))
        rows.append(np.full(s.n_joints, np.inf) if r.diverged is not None
                    else np.asarray(r.metrics.ratio_percent, dtype=float))
    return np.array(rows, dtype=float)


#: The validation plants' seed is the tune's seed plus this (:func:`validation_seed`).
VALIDATION_SEED_OFFSET = 1000


def validation_seed(seed: int) -> int:
    """The seed of the plants a tune with `seed` is validated on (``udesmc tune --validate`` and the report):
    ``seed + VALIDATION_SEED_OFFSET``, a seed the tune's robust set was not drawn with.

    Parameters
    ----------
    seed : int
        The tune's seed.

    Returns
    -------
    int
    """
    return int(seed) + VALIDATION_SEED_OFFSET


def validate(setup, design: Design, plants: int = 50, seed: int = 1000, dispersions=None,
             ratio_limit: float = 1.5, duration: float | None = None, goals: Goals | None = None) -> Validation:
    """Run `design` on the scenario's plant and on `plants` plants drawn with `seed` (ones a tune with another
    seed never saw), all in one batched loop (:func:`udesmc.sim.engine.run` with ``plants``).

    Parameters
    ----------
    setup : ScenarioSetup
    design : Design
    plants : int
        Drawn plants, >= 1.
    seed : int
        Their seed (a tune draws its robust set with its own ``--seed``).
    dispersions : Dispersions, optional
        Default the embedded file.
    ratio_limit : float
        ``holds`` asks the worst entry to stay within this factor of the scenario plant's.
    duration : float, optional
        Shorter runs (s).
    goals : Goals, optional
        Measure its goals on the drawn plants (their runs under its sensor profile, plant i with its own
        noise stream) and ask every hard goal met.

    Returns
    -------
    Validation

    Raises
    ------
    ConfigError
        For fewer than one plant.
    """
    if isinstance(plants, bool) or int(plants) < 1:
        raise ConfigError("", "validate", plants, "give at least one plant")
    from ..sim.verdict import judge

    drawn = robust_plants(setup, int(plants), int(seed), dispersions)       # [scenario's plant] + drawn
    if goals is not None:
        drawn = with_sensors(drawn, goals.profile())
    runs = runs_on_plants(design, drawn, duration)
    verdicts = [judge(r) for r in runs]
    R = np.array([np.full(s.n_joints, np.inf) if r.diverged is not None else np.asarray(r.metrics.ratio_percent, float)
                  for r, (_, s) in zip(runs, drawn)], dtype=float)
    nominal, others = float(np.max(R[0])), R[1:]
    worst = float(np.max(others))
    n_div = int(np.sum(~np.all(np.isfinite(others), axis=1)))
    failed = int(sum(not v.passes for v in verdicts[1:]))
    ratio = worst / nominal if nominal > 0 else np.inf
    # the goals on the drawn plants only (the scenario's plant is the tune's own)
    gv = None if goals is None else evaluate_goals(design, drawn[1:], goals, duration, constraint_angles(setup.scenario),
                                                   results=runs[1:])
    holds = failed == 0 and ratio <= ratio_limit and (gv is None or gv.met)
    return Validation(seed=int(seed), nominal_percent=nominal, rows_percent=others, worst_percent=worst,
                      worst_over_nominal=float(ratio), diverged=n_div, holds=bool(holds), ratio_limit=float(ratio_limit),
                      failed=failed, goals=gv)


def _objective(study, names, options, amp) -> tuple[np.ndarray, np.ndarray]:
    """Per candidate: objective value and Table 5 row (%) on one plant's batched run."""
    rows = study.table5()
    vals, out_rows = [], []
    for n in names:
        r = study[n]
        row = np.asarray(rows[n], dtype=float)
        out_rows.append(row)
        if r.diverged is not None:
            vals.append(DIVERGED - float(r.t[-1]))
            continue
        if options.objective == "rms":
            v = float(np.max(100.0 * np.sqrt(np.mean(r.error ** 2, axis=0)) / amp))
        else:
            v = float(np.max(row))
            if options.objective == "table5+tv":
                v += options.tv_weight * float(np.max(np.abs(np.diff(r.tau, axis=0)).sum(axis=0)))
        vals.append(v)
    return np.array(vals), np.array(out_rows)


#: The linear measures a goals evaluation computes one after the other, cheapest first (a candidate is refused
#: at the first hard goal it misses).
_LINEAR_ORDER = ("estimator_speed", "margin", "noise")


def _evaluate_goals(designs, plants, angles, options) -> list[Candidate]:
    """The ``"goals"`` objective of each design (see the module notes); `plants` measured by the goals' profile."""
    from ..sim.design import prepared, run_together
    from ..sim.verdict import reference_at

    goals = options.goals
    sigma = _sigma(goals.profile())
    used = {g.measure for g in goals.goals}
    linear, values = [], {}
    for i, d in enumerate(designs):
        m = {}
        for measure in _LINEAR_ORDER:
            if measure not in used:
                continue
            m.update(linear_measures(d, plants, angles, sigma, need=(measure,)))
            worst = max((g.normalised(m[measure]) for g in goals.hard if g.measure == measure), default=0.0)
            if not worst <= 1.0:
                values[i] = INFEASIBLE + min(worst, 1e4) if math.isfinite(worst) else 2 * INFEASIBLE
                break
        linear.append(m)
    ok = [i for i in range(len(designs)) if i not in values]
    rows, normalised = {}, {}
    if ok:
        per_plant = []                                     # per plant: each ok candidate's (measures, row, t reached)
        for _, s in plants:
            study = run_together([prepared(designs[i], s) for i in ok], duration=options.duration, keep_going=True)
            results = [study[designs[i].name] for i in ok]
            full = max(len(r.tau) for r in results)
            ref = next((reference_at(r) for r in results if r.diverged is None and len(r.tau) == full), None)
            per_plant.append([(run_measures(r, ref if len(r.tau) == full else None),
                               np.asarray(r.metrics.ratio_percent, dtype=float), float(r.t[-1]) if len(r.t) else 0.0,
                               r.diverged is not None) for r in results])
        for k, i in enumerate(ok):
            mine = [p[k] for p in per_plant]
            rows[i] = np.stack([m[1] for m in mine])
            if any(m[3] for m in mine):
                values[i] = DIVERGED - min(m[2] for m in mine if m[3])
                normalised[i] = goals.normalised({**linear[i], **{x: math.inf for x in ("table5", "at_limit",
                                                                                          "torque_tv")}})
                continue
            measures = dict(linear[i])
            for x in mine[0][0]:
                measures[x] = max(m[0][x] for m in mine)
            gv = goal_values(designs[i].name, goals, measures)
            normalised[i] = gv.normalised
            values[i] = gv.worst_soft if gv.met else VIOLATED + min(gv.worst_hard, 0.4 * DIVERGED - VIOLATED)
    return [Candidate(x=None, value=float(values[i]), margin=float(linear[i].get("margin", math.nan)),
                      rows=rows.get(i), goals=normalised.get(i, goals.normalised(linear[i])))
            for i in range(len(designs))]


def _evaluate(designs, plants, angles, options) -> list[Candidate]:
    if options.objective == "goals":
        return _evaluate_goals(designs, plants, angles, options)
    from ..sim.design import prepared, run_together

    margins = [_margin(d, plants, angles) for d in designs]
    ok = [i for i, m in enumerate(margins) if m >= options.margin]
    values = {i: INFEASIBLE + (options.margin - margins[i]) if np.isfinite(margins[i]) else 2 * INFEASIBLE
              for i in range(len(designs)) if i not in ok}
    rows = {}
    if ok:
        per_plant = []
        for _, s in plants:
            runs = [prepared(designs[i], s) for i in ok]
            study = run_together(runs, duration=options.duration, keep_going=True)
            amp = np.where(np.asarray(s.scenario.reference.amplitude) > 0,
                           np.asarray(s.scenario.reference.amplitude, dtype=float), np.inf)
            per_plant.append(_objective(study, [designs[i].name for i in ok], options, amp))
        v = np.max(np.stack([p[0] for p in per_plant]), axis=0)          # worst over the plants
        R = np.stack([p[1] for p in per_plant], axis=1)                  # (candidates, plants, K)
        for k, i in enumerate(ok):
            values[i] = float(v[k])
            rows[i] = R[k]
    return [Candidate(x=None, value=values[i], margin=margins[i], rows=rows.get(i)) for i in range(len(designs))]


# --- the search -------------------------------------------------------------------------------

def _problem_doc(setup, start: Design, options: TuneOptions, dispersions_text: str) -> dict:
    """What a tune's result depends on, as plain data without the files' names."""
    opts = dataclasses.asdict(options)
    for key, default in (("goals", None), ("search_shaping", False)):   # a record of a tune before them: the same
        if opts[key] == default:
            del opts[key]
    if "goals" in opts:
        opts["goals"].pop("source", None)
    doc = {"robot": dataclasses.asdict(setup.robot.params), "scenario": dataclasses.asdict(setup.scenario),
           "start": start.to_dict(), "options": opts, "dispersions": dispersions_text}
    doc["robot"].pop("source", None)
    doc["scenario"].pop("source", None)
    doc["start"].pop("source", None)
    return doc


def _digest(doc) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def _fingerprint(setup, start: Design, options: TuneOptions, dispersions_text: str) -> str:
    return _digest(_problem_doc(setup, start, options, dispersions_text))


def fingerprints(setup, start: Design, options: TuneOptions, dispersions_text: str) -> dict:
    """The tune's problem fingerprint and those of its robot and scenario (SHA-256 hex, files' names left out).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on the nominal robot.
    start : Design
    options : TuneOptions
    dispersions_text : str
        The dispersion file's text (:attr:`Dispersions.text`).

    Returns
    -------
    dict
        ``problem`` (what a checkpoint is checked against: robot, scenario, start design, options and
        dispersions), ``robot`` (the robot's parameters) and ``scenario``.
    """
    doc = _problem_doc(setup, start, options, dispersions_text)
    return {"problem": _digest(doc), "robot": _digest(doc["robot"]), "scenario": _digest(doc["scenario"])}


_WORKER_PROBLEMS: dict = {}


def _evaluate_task(problem: bytes, designs) -> list[Candidate]:
    """One Dask task: :func:`_evaluate` of `designs` on the problem's plants, rebuilt once per worker process
    from the pickled (robot parameters, scenario, nominal model, options, dispersions text) it is given."""
    import hashlib

    key = hashlib.sha256(problem).hexdigest()
    if key not in _WORKER_PROBLEMS:
        from ..config.dispersions import dispersions_from_text
        from ..model.robot import SpaceRobot
        from ..sim.scenario import prepare

        params, scenario, nominal, options, (text, source) = pickle.loads(problem)
        setup = prepare(scenario, SpaceRobot(params), nominal=nominal)
        plants = _robust_set(setup, options, dispersions_from_text(text, source))
        _WORKER_PROBLEMS.clear()
        _WORKER_PROBLEMS[key] = (plants, constraint_angles(scenario), options)
    plants, angles, options = _WORKER_PROBLEMS[key]
    return _evaluate(list(designs), plants, angles, options)


def _parallel_evaluate(client, problem: bytes, designs, n_parts: int) -> list[Candidate]:
    """:func:`_evaluate` of `designs` split into `n_parts` contiguous Dask tasks, gathered in order (a
    candidate's value does not depend on the batch it runs in)."""
    bounds = np.linspace(0, len(designs), max(1, min(n_parts, len(designs))) + 1).round().astype(int)
    futures = [client.submit(_evaluate_task, problem, designs[a:b], pure=False)
               for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    return [c for part in client.gather(futures) for c in part]


#: what a checkpoint holds (:func:`udesmc.util.dump_data`: arrays and JSON, checksummed; no search object: the
#: search is rebuilt by replaying its generations, each checked to ask for the candidates it asked for before)
_INT, _FLOAT = (int, np.integer), (float, np.floating)
_CHECKPOINT_KEYS = {"fingerprint": str, "tells": list, "evaluations": _INT, "generations": _INT,
                    "best": (Candidate, type(None)), "history": list, "refused": _INT, "diverged": _INT,
                    "wall_s": _FLOAT, "start_value": _FLOAT, "start": Candidate, "evaluated": list}


#: the largest checkpoint read (bytes): a generation of 24 coordinates and 50 candidates takes about 10 kB
CHECKPOINT_LIMIT = 256 << 20


def _read_checkpoint(path: Path, fingerprint: str) -> dict:
    """The checked content of a checkpoint of this problem; a ConfigError naming the file otherwise."""
    def refuse(why):
        return ConfigError(str(path), "checkpoint", None, f"{why}; remove it or choose another --checkpoint")

    from ..config._reader import read_input

    try:
        state = load_data(read_input(path, limit=CHECKPOINT_LIMIT))
    except UntrustedData as exc:
        raise refuse(f"is not a udesmc tune checkpoint or is damaged ({exc})") from None
    if not (isinstance(state, dict) and set(state) == set(_CHECKPOINT_KEYS)
            and all(isinstance(state[k], t) for k, t in _CHECKPOINT_KEYS.items())):
        raise refuse("does not hold what a tune checkpoint holds")
    if state["fingerprint"] != fingerprint:
        raise refuse("belongs to another robot, scenario, start design or options")
    tells = state["tells"]
    if not (len(tells) == state["generations"] == len(state["history"]) == len(state["evaluated"])
            and all(isinstance(t, tuple) and len(t) == 2 and all(isinstance(a, np.ndarray) for a in t)
                    for t in tells)
            and state["evaluations"] == sum(len(t[1]) for t in tells)):
        raise refuse("is not consistent (generations, evaluations and history disagree)")
    state["history"] = [tuple(h) for h in state["history"]]
    return state


def _replay(es, tells, path: Path) -> None:
    """Bring a fresh search to the checkpoint's state: each generation asks again (the same draws) and is told the
    values it was told; a generation that asks for other candidates refuses the checkpoint."""
    for X, values in tells:
        again = np.array(es.ask(), dtype=float)
        if again.shape != X.shape or values.shape != (X.shape[0],) or not np.array_equal(again, X):
            raise ConfigError(str(path), "checkpoint", None, "its generations are not those of this search; remove "
                                                             "it or choose another --checkpoint")
        es.tell(list(X), values.tolist())


def resolved_options(options: TuneOptions, start: Design) -> TuneOptions:
    """`options` with its goal set chosen: for ``"goals"`` without one, the packaged ``shaped`` set for a start
    design with shaped references, else ``default``.

    Parameters
    ----------
    options : TuneOptions
    start : Design

    Returns
    -------
    TuneOptions
    """
    if options.objective != "goals" or options.goals is not None:
        return options
    from ..config.goals import DEFAULT_GOALS, SHAPED_GOALS

    st = start.structure
    return dataclasses.replace(options, goals=load_goals(SHAPED_GOALS if (st.reference_window or st.reference_start)
                                                         else DEFAULT_GOALS))


def _robust_set(setup, options: TuneOptions, dispersions) -> list:
    """The robust set's plants, measured by the goal set's sensor profile with ``"goals"``."""
    plants = robust_plants(setup, options.robust, options.seed, dispersions)
    if options.objective == "goals":
        plants = with_sensors(plants, options.goals.profile())
    return plants


def tune(setup, start: Design, options: TuneOptions = TuneOptions(), *, checkpoint: str | Path | None = None,
         dispersions=None, progress=None, name: str = "tuned-smc-ude", client=None) -> TuneResult:
    """Optimise the gains of the SMC + UDE design `start` on `setup`'s scenario (see the module notes).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on the nominal robot; the design is built on it (:func:`udesmc.sim.design.prepared`).
    start : Design
        Kind "smc-ude"; its structure and D are kept, its gains are the search's start.
    options : TuneOptions
    checkpoint : path, optional
        Written atomically after every generation; when it exists and belongs to the same problem
        (robot, scenario, start design, options, dispersions) the search resumes from it.
    dispersions : Dispersions, optional
        Where the robust set is drawn from (default: the embedded file).
    progress : callable, optional
        Called after each generation with (generation, evaluations, best value, evaluations per second).
    name : str
        Name of the returned design.
    client : distributed.Client, optional
        A generation's candidates are evaluated as tasks on its workers (one contiguous share per worker),
        each worker building the plants once; the same result as without it.

    Returns
    -------
    TuneResult

    Raises
    ------
    DesignError
        If `start` is not an SMC + UDE design, or no candidate within the budget meets the margin
        and stays bounded on every plant.
    ConfigError
        If the checkpoint belongs to another problem (naming the file).
    """
    try:
        import cma
    except ModuleNotFoundError:
        raise ConfigError("", "tune", "cma", "needs the cma package: pip install 'udesmc[tune]'") from None

    from ..config.dispersions import load_dispersions

    disp = load_dispersions() if dispersions is None else dispersions
    options = resolved_options(options, start)
    goal_based = options.objective == "goals"
    x0 = design_vector(start, shaping=options.search_shaping)
    plants = _robust_set(setup, options, disp)
    sc = setup.scenario
    angles = constraint_angles(sc)
    fp = _fingerprint(setup, start, options, getattr(disp, "text", ""))
    ck = None if checkpoint is None else Path(checkpoint)
    opts = {"seed": np.nan, "randn": _Randn(options.seed), "verbose": -9, "verb_log": 0, "verb_disp": 0,
            "maxfevals": options.budget, "tolfun": 1e-6}
    if options.popsize is not None:
        opts["popsize"] = int(options.popsize)
    es = cma.CMAEvolutionStrategy(x0, options.sigma0, opts)
    state = None
    if ck is not None and ck.exists():
        state = _read_checkpoint(ck, fp)
        _replay(es, state["tells"], ck)
    if state is None:
        start_c = _evaluate([dataclasses.replace(start, name="start")], plants, angles, options)[0]
        state = {"fingerprint": fp, "tells": [], "evaluations": 0, "generations": 0, "best": None, "history": [],
                 "evaluated": [],
                 "refused": 0, "diverged": 0, "wall_s": 0.0, "start_value": start_c.value,
                 "start": Candidate(x0, start_c.value, start_c.margin, start_c.rows, start_c.goals)}
        if (start_c.rows is not None and start_c.value < DIVERGED) or goal_based:
            state["best"] = state["start"]
    if client is not None:
        problem = pickle.dumps((setup.robot.params, sc, setup.nominal, options,
                                (getattr(disp, "text", ""), getattr(disp, "source", "<dispersions>"))))
        n_parts = max(1, len(client.scheduler_info().get("workers", {})))
    while not es.stop() and state["evaluations"] < options.budget:
        t0 = time.perf_counter()
        X = es.ask()
        cands = [vector_design(x, start, f"c{k}") for k, x in enumerate(X)]
        res = (_evaluate(cands, plants, angles, options) if client is None
               else _parallel_evaluate(client, problem, cands, n_parts))
        values = [c.value for c in res]
        es.tell(X, values)
        state["tells"].append((np.array(X, dtype=float), np.array(values, dtype=float)))
        for x, c in zip(X, res):
            state["refused"] += c.value >= INFEASIBLE
            state["diverged"] += DIVERGED / 2 <= c.value < INFEASIBLE
            usable = goal_based or (c.rows is not None and c.value < DIVERGED / 2)   # goals: the least infeasible too
            if usable and (state["best"] is None or c.value < state["best"].value):
                state["best"] = Candidate(np.asarray(x, dtype=float).copy(), c.value, c.margin, c.rows)
        state["evaluations"] += len(X)
        state["generations"] += 1
        state["wall_s"] += time.perf_counter() - t0
        best = state["best"].value if state["best"] is not None else float("nan")
        state["history"].append((state["evaluations"], best))
        # every candidate's goals (normalised; NaN where not measured): the tuner's trade-offs, kept for the report
        names = [g.name for g in options.goals.goals] if goal_based else []
        state["evaluated"].append(np.array([[(c.goals or {}).get(n, np.nan) for n in names] for c in res], dtype=float)
                                  .reshape(len(res), len(names)))
        if ck is not None:
            atomic_write_bytes(ck, dump_data(state))
        if progress is not None:
            progress(state["generations"], state["evaluations"], best, state["evaluations"] / max(state["wall_s"], 1e-9))
    b = state["best"]
    if b is None:
        what = (f"met the margin {options.margin:g} 1/s" if options.objective != "goals" else
                "met the goals' linear hard goals (" + ", ".join(g.text() for g in options.goals.hard if g.linear) + ")")
        raise DesignError(f"no candidate of {state['evaluations']} {what} and stayed inside the bounds on every plant "
                          "of the robust set; raise --budget, or ask less")
    design = vector_design(b.x, start, name)
    gv, rows = None, b.rows
    if goal_based:          # every goal of the best (measured whole: a refused one was never run)
        runs = runs_on_plants(design, plants, options.duration)
        gv = evaluate_goals(design, plants, options.goals, options.duration, angles, results=runs)
        rows = np.array([np.full(s.n_joints, np.inf) if r.diverged is not None else r.metrics.ratio_percent
                         for r, (_, s) in zip(runs, plants)], dtype=float)
    return TuneResult(design=design, value=b.value, start_value=state["start_value"], rows=rows, goals=gv,
                      plants=[p[0] for p in plants], history=np.array(state["history"], dtype=float).reshape(-1, 2),
                      evaluations=state["evaluations"], generations=state["generations"], refused=state["refused"],
                      diverged=state["diverged"], margin=_margin(design, plants, angles) if goal_based else b.margin,
                      wall_s=state["wall_s"], options=options,
                      evaluated=np.concatenate(state["evaluated"]) if goal_based and state["evaluated"] else None)


# --- the tune's record beside its design file ---------------------------------------------------------

#: The ``kind`` of a tune record, the JSON file :func:`write_tuned` writes beside the design file.
RECORD_KIND = "udesmc tune record"
_RECORD_VERSION = 1


def record_path(design_path: str | Path) -> Path:
    """The tune record of a design file: the same path with the suffix ``.json`` (``tuned.toml`` -> ``tuned.json``).

    Parameters
    ----------
    design_path : str or Path

    Returns
    -------
    Path
    """
    return Path(design_path).with_suffix(".json")


def _finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _record(result: TuneResult, setup, start: Design, dispersions, design_text: str, design_file: str,
            validation=None) -> dict:
    from ..config.design import design_to_toml
    from ..model.summary import display_source

    text = getattr(dispersions, "text", "")
    fp = fingerprints(setup, start, result.options, text)
    rows = np.asarray(result.rows, dtype=float)
    return {
        "kind": RECORD_KIND, "version": _RECORD_VERSION,
        "design": {"file": design_file, "name": result.design.name,
                   "sha256": hashlib.sha256(design_text.encode("utf-8")).hexdigest()},
        "problem": {"fingerprint": fp["problem"],
                    "robot": {"name": setup.robot.params.name, "source": display_source(str(setup.robot.params.source)),
                              "fingerprint": fp["robot"]},
                    "scenario": {"name": setup.scenario.name, "source": display_source(str(setup.scenario.source)),
                                 "fingerprint": fp["scenario"]}},
        "options": dataclasses.asdict(result.options),
        "start": {"name": start.name, "source": display_source(str(start.source)),
                  "value_percent": _finite_or_none(result.start_value), "design_toml": design_to_toml(start)},
        "dispersions": {"source": display_source(str(getattr(dispersions, "source", ""))), "text": text},
        "value_percent": float(result.value), "margin_per_s": float(result.margin),
        "evaluations": int(result.evaluations), "generations": int(result.generations),
        "refused": int(result.refused), "diverged": int(result.diverged), "wall_s": round(float(result.wall_s), 1),
        "history": {"evaluations": [int(e) for e in result.history[:, 0]],
                    "best_percent": [_finite_or_none(v) for v in result.history[:, 1]]},
        "robust_set": {"plants": list(result.plants),
                       "largest_percent": [float(v) for v in rows.max(axis=1)],
                       "rows_percent": rows.tolist()},
        "goals": None if result.goals is None else result.goals.to_dict(),
        "validation": None if validation is None else validation.to_dict(),
        "evaluated": None if result.evaluated is None else {
            "goals": [g.name for g in result.options.goals.goals],
            "normalised": [[_finite_or_none(v) for v in row] for row in result.evaluated]},
    }


def write_tuned(path: str | Path, result: TuneResult, setup, start: Design, dispersions=None, validation=None) -> Path:
    """Write the tuned design file and, beside it, its record (:func:`record_path`), each atomically.

    The record holds what a report needs without tuning again: the options, the start design (as its
    design-file text) and its value, the dispersion file's text, the history (evaluations, best value),
    the robust set's plants with the best design's largest Table 5 entry on each, the best value and
    margin, the SHA-256 of the design file's text, and the fingerprints of the problem, the robot and
    the scenario (:func:`fingerprints`).

    Parameters
    ----------
    path : str or Path
        The design file (TOML) to write.
    result : TuneResult
    setup : ScenarioSetup
        The scenario the tune ran on (nominal robot).
    start : Design
        The start design.
    dispersions : Dispersions, optional
        The dispersion file the robust set was drawn from; default the embedded one.
    validation : Validation, optional
        The tuned design's out-of-sample validation (:func:`validate`), kept in the record (its seed, its
        plant count and, with goals, every goal's value out of sample beside the in-sample ones).

    Returns
    -------
    Path
        The record written.
    """
    from ..config.dispersions import load_dispersions
    from ..util import atomic_write_text, to_jsonable

    disp = load_dispersions() if dispersions is None else dispersions
    path = Path(path)
    text = result.design_text()
    atomic_write_text(path, text)
    rec = record_path(path)
    doc = _record(result, setup, start, disp, text, path.name, validation)
    atomic_write_text(rec, json.dumps(to_jsonable(doc), indent=1, allow_nan=False) + "\n")
    return rec


@dataclass(frozen=True)
class TunedDesign(ToDict):
    """A tuned design file and its record (:func:`load_tuned`), checked against each other.

    Attributes
    ----------
    design : Design
        The design of the file.
    path : str
        The design file.
    record_path : str
        Its record.
    text : str
        The design file's text.
    record : dict
        The record as read.
    start : Design
        The start design (from the record).
    options : TuneOptions
    dispersions : Dispersions
        The dispersion file the robust set was drawn from (from the record's text).
    history : ndarray (E, 2)
        Evaluations and best value so far after each generation (NaN before a first feasible one).
    plants : tuple of str
        The robust set's plants (plant 0 the scenario's).
    largest_percent : ndarray (P,)
        The best design's largest Table 5 entry on each plant, as the tune measured it (%).
    value : float
        The tune's best objective.
    start_value : float
        The start design's objective on the robust set.
    margin : float
        The best design's worst coupled-loop margin, as the tune measured it (1/s).
    fingerprint : str
        The problem's fingerprint (:func:`fingerprints`).
    evaluated : ndarray (E, G) or None
        A tune against goals: every evaluated candidate's normalised goals (:attr:`TuneResult.evaluated`).
    """

    design: Design
    path: str
    record_path: str
    text: str
    record: dict
    start: Design
    options: TuneOptions
    dispersions: object
    history: np.ndarray
    plants: tuple
    largest_percent: np.ndarray
    value: float
    start_value: float
    margin: float
    fingerprint: str
    evaluated: np.ndarray | None = None

    def mismatch(self, setup) -> tuple:
        """What of the tune's problem differs from `setup`'s.

        Parameters
        ----------
        setup : ScenarioSetup
            The scenario on the nominal robot.

        Returns
        -------
        tuple of str
            Empty when the record's fingerprint is that of `setup` with the record's start design, options
            and dispersions; else ``"robot"`` and/or ``"scenario"``, or ``("record",)`` when both agree but
            the record's own start design, options or dispersions do not give its fingerprint.
        """
        fp = fingerprints(setup, self.start, self.options, getattr(self.dispersions, "text", ""))
        if fp["problem"] == self.fingerprint:
            return ()
        prob = self.record["problem"]
        return tuple(k for k in ("robot", "scenario") if fp[k] != prob[k]["fingerprint"]) or ("record",)


def _field(doc, key: str, source: str, kind, what: str):
    """``doc[key]`` along a dotted key, checked to be of `kind`; ConfigError naming the file and the key."""
    v = doc
    for part in key.split("."):
        if not isinstance(v, dict) or part not in v:
            raise ConfigError(source, key, None, f"missing from the tune record; write the design again with "
                                                 "`udesmc tune --out`")
        v = v[part]
    ok = isinstance(v, kind) and not isinstance(v, bool) if kind is not bool else isinstance(v, bool)
    if not ok:
        raise ConfigError(source, key, v, f"must be {what}")
    return v


def _numbers(doc, key: str, source: str, n: int | None = None, allow_none: bool = False) -> np.ndarray:
    v = _field(doc, key, source, list, "a list of numbers")
    good = all((x is None and allow_none) or (isinstance(x, (int, float)) and not isinstance(x, bool)) for x in v)
    if not good or (n is not None and len(v) != n):
        raise ConfigError(source, key, v if len(v) < 8 else f"<{len(v)} values>",
                          "must be a list of numbers" + (f" of length {n}" if n is not None else ""))
    return np.array([np.nan if x is None else float(x) for x in v], dtype=float)


def _goals_from_record(opts: dict) -> dict:
    """The record's options with their goal set (plain data in the record) as a :class:`Goals`."""
    g = opts.get("goals")
    if not isinstance(g, dict):
        return opts
    from ..config.goals import Goal

    goals = Goals(name=g["name"], goals=tuple(Goal(**x) for x in g["goals"]), sensors=g["sensors"],
                  description=g.get("description", ""), source=g.get("source", "<record>"))
    return {**opts, "goals": goals}


def load_tuned(path: str | Path, record: str | Path | None = None) -> TunedDesign:
    """Read a tuned design file and its record (written by ``udesmc tune --out``), checked against each other.

    Parameters
    ----------
    path : str or Path
        The design file (one SMC + UDE design).
    record : str or Path, optional
        Its record; default :func:`record_path` of `path`.

    Returns
    -------
    TunedDesign

    Raises
    ------
    ConfigError
        Naming the file and the key: a missing or unreadable design file or record, a record that is not
        JSON or lacks a key or has one of the wrong type, a record written for another design file (its
        SHA-256 differs), a design file that does not hold exactly one SMC + UDE design.
    """
    from ..config._reader import read_input
    from ..config.design import load_designs, parse_designs
    from ..config.dispersions import dispersions_from_text

    path = Path(path)
    rec = record_path(path) if record is None else Path(record)
    src = str(rec)
    if not path.is_file():
        raise ConfigError("", "--tuned", str(path), "no such design file")
    if not rec.is_file():
        raise ConfigError(str(path), "record", str(rec), "the tune record beside the design file is missing; "
                                                         "`udesmc tune --out FILE` writes both")
    text = read_input(path).decode("utf-8", errors="replace")
    try:
        doc = json.loads(read_input(rec).decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise ConfigError(src, "<json>", None, f"is not a JSON tune record ({exc})") from None
    if not isinstance(doc, dict) or doc.get("kind") != RECORD_KIND:
        raise ConfigError(src, "kind", doc.get("kind") if isinstance(doc, dict) else None,
                          f"must be {RECORD_KIND!r} (not a record written by `udesmc tune --out`)")
    if _field(doc, "version", src, int, "a whole number") != _RECORD_VERSION:
        raise ConfigError(src, "version", doc["version"], f"this udesmc reads version {_RECORD_VERSION}")
    sha = _field(doc, "design.sha256", src, str, "a SHA-256 hex digest")
    if sha != hashlib.sha256(text.encode("utf-8")).hexdigest():
        raise ConfigError(src, "design.sha256", sha, f"does not match {path}: the design file was changed after the "
                                                     "tune, or the record belongs to another design file")
    designs = load_designs(path)
    if len(designs) != 1 or designs[0].kind != "smc-ude":
        raise ConfigError(str(path), "kind", [d.kind for d in designs], "a tuned design file holds one smc-ude design")
    opts = _field(doc, "options", src, dict, "a table of the tune's options")
    try:
        options = TuneOptions(**_goals_from_record(opts))
    except (TypeError, ConfigError, KeyError) as exc:
        raise ConfigError(src, "options", opts, f"are not the options of a tune ({exc})") from None
    start_text = _field(doc, "start.design_toml", src, str, "the start design's design-file text")
    try:
        import tomllib

        start = parse_designs(tomllib.loads(start_text), f"{src}: start.design_toml")[0]
    except (tomllib.TOMLDecodeError, IndexError) as exc:
        raise ConfigError(src, "start.design_toml", None, f"is not a design file ({exc})") from None
    disp = dispersions_from_text(_field(doc, "dispersions.text", src, str, "the dispersion file's text"),
                                 _field(doc, "dispersions.source", src, str, "a file name"))
    for k in ("problem.robot.fingerprint", "problem.scenario.fingerprint", "problem.robot.name",
              "problem.scenario.name"):
        _field(doc, k, src, str, "a string")
    ev = _numbers(doc, "history.evaluations", src)
    best = _numbers(doc, "history.best_percent", src, len(ev), allow_none=True)
    plants = _field(doc, "robust_set.plants", src, list, "a list of plant labels")
    largest = _numbers(doc, "robust_set.largest_percent", src, len(plants))
    if len(plants) != options.robust + 1:
        raise ConfigError(src, "robust_set.plants", len(plants), f"must list options.robust + 1 = "
                                                                 f"{options.robust + 1} plants")
    start_value = doc.get("start", {}).get("value_percent")
    evaluated = None
    ev_doc = doc.get("evaluated")
    if ev_doc is not None:
        names = [g.name for g in options.goals.goals] if options.goals is not None else []
        rows = _field(doc, "evaluated.normalised", src, list, "a list of rows of normalised goals")
        if _field(doc, "evaluated.goals", src, list, "the goals' names") != names or not all(
                isinstance(r, list) and len(r) == len(names) for r in rows):
            raise ConfigError(src, "evaluated", None, "does not hold a row of the options' goals per candidate")
        evaluated = np.array([[np.nan if v is None else float(v) for v in r] for r in rows], dtype=float)
        evaluated = evaluated.reshape(-1, len(names))
    return TunedDesign(evaluated=evaluated,
        design=designs[0], path=str(path), record_path=src, text=text, record=doc, start=start, options=options,
        dispersions=disp, history=np.stack([ev, best], axis=1).reshape(-1, 2), plants=tuple(map(str, plants)),
        largest_percent=largest, value=float(_field(doc, "value_percent", src, (int, float), "a number")),
        start_value=float("nan") if start_value is None else float(start_value),
        margin=float(_field(doc, "margin_per_s", src, (int, float), "a number")),
        fingerprint=_field(doc, "problem.fingerprint", src, str, "a SHA-256 hex digest"))
