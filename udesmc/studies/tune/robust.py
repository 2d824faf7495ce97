"""The robust set a tune evaluates on (drawn plants, under the goals' sensors) and the validation on unseen plants."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...config.design import Design
from ...config.goals import Goals
from ...errors import ConfigError
from ...util import ToDict
from ..goals import constraint_angles, evaluate_goals, GoalValues, runs_on_plants, table5_rows, with_sensors
from .options import TuneOptions

__all__ = ["robust_plants", "Validation", "run_on_plants", "VALIDATION_SEED_OFFSET", "validation_seed", "validate"]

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
    from ...config.dispersions import load_dispersions

    disp = load_dispersions() if dispersions is None else dispersions
    from ...sim.scenario import drawn_setup, scaled_params

    base_params = scaled_params(setup.robot.params, setup.scenario)      # the true plant before its payload
    for i in range(robust):
        d = disp.draw(i, seed, base_params, setup.scenario)
        disp.check(d)
        out.append((f"drawn plant {i} (seed {seed})", drawn_setup(setup, d, keep_timing=True)))
    return out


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
    from ...sim.verdict import judge

    runs = runs_on_plants(design, plants, duration)
    if verdicts is not None:
        verdicts.extend(judge(r) for r in runs)
    return table5_rows(runs)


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
    from ...sim.verdict import judge

    drawn = robust_plants(setup, int(plants), int(seed), dispersions)       # [scenario's plant] + drawn
    if goals is not None:
        drawn = with_sensors(drawn, goals.profile())
    runs = runs_on_plants(design, drawn, duration)
    verdicts = [judge(r) for r in runs]
    R = table5_rows(runs)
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


def _robust_set(setup, options: TuneOptions, dispersions) -> list:
    """The robust set's plants, measured by the goal set's sensor profile with ``"goals"``."""
    plants = robust_plants(setup, options.robust, options.seed, dispersions)
    if options.objective == "goals":
        plants = with_sensors(plants, options.goals.profile())
    return plants


