"""What a tune optimises: its options, objectives and the objective values' bands."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...config.design import Design
from ...config.goals import Goals, load_goals
from ...errors import ConfigError
from ...util import ToDict

__all__ = ["OBJECTIVES", "INFEASIBLE", "DIVERGED", "VIOLATED", "SHAPING_RANGE", "MAX_ROBUST", "MAX_VALIDATE",
           "TuneOptions", "resolved_options"]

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
#: The most plants of a robust set besides the scenario's (every candidate runs on each: the set is built before
#: the first generation, and a larger one is a campaign's work, ``udesmc campaign run``).
MAX_ROBUST = 1000
#: The most validation plants (each a whole run of the scenario after the tune; more is a campaign's work).
MAX_VALIDATE = 10_000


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
        if self.robust > MAX_ROBUST:
            raise ConfigError("--robust", "robust", self.robust, f"at most {MAX_ROBUST} plants (each candidate runs on "
                              "every one; for more, run a campaign of the tuned design)")
        if self.popsize is not None and (not isinstance(self.popsize, (int, np.integer)) or self.popsize < 2):
            raise ConfigError("--popsize", "popsize", self.popsize, "must be a whole number >= 2")
        if self.popsize is not None and self.popsize > self.budget:
            raise ConfigError("--popsize", "popsize", self.popsize, f"is more than the budget of {self.budget} "
                              "evaluations: not one generation would fit in it")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError("--duration", "duration", self.duration, "must be finite and > 0 (s)")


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
    from ...config.goals import DEFAULT_GOALS, SHAPED_GOALS

    st = start.structure
    return dataclasses.replace(options, goals=load_goals(SHAPED_GOALS if (st.reference_window or st.reference_start)
                                                         else DEFAULT_GOALS))


