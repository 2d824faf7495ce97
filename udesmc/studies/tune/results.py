"""What a tune gives: one evaluated candidate, the result, its convergence figure."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...config.design import Design, design_to_toml
from ...util import PlotResult, readable_scale, ToDict
from ..goals import GoalValues
from .options import TuneOptions

__all__ = ["Candidate", "TuneResult", "plot_history"]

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


