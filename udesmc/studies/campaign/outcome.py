"""A campaign's summary: success rates, metric distributions, the worst runs and what drives them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...config.dispersions import input_columns
from ...errors import ConfigError
from ...util import PlotResult, ToDict, readable_scale
from .packed import open_campaign
from .spec import METRICS, _config

__all__ = ["CampaignSummary", "DesignSummary", "summary"]


@dataclass(frozen=True)
class DesignSummary(ToDict):
    """One design over a campaign's runs.

    Attributes
    ----------
    design : str
        The design's name (:data:`DESIGN_NAMES`).
    runs : int
        Runs of this design in the store.
    stable : float
        Fraction of runs stable by the one verdict rule (:mod:`udesmc.sim.verdict`: inside the bounds, error
        settled, no saturated limit cycle), as ``udesmc simulate`` says; for rows of older code that lack
        the rule's columns (`verdict_rule` False), the fraction that did not diverge.
    within_bounds : float
        Fraction stable with max |theta_0| <= the base-attitude limit and every joint's saturation
        fraction <= the saturation limit.
    success : float
        Fraction within bounds, smooth by the verdict rule, whose worst joint's Table 5 ratio is <= the
        accuracy threshold (without the rule's columns: within bounds and accurate).
    quantiles : dict
        ``{metric: {"q": levels, "joint_j": values}}`` of the per-joint metrics over the runs that did not
        diverge, plus ``base_attitude_max``.
    worst : list of dict
        The runs with the largest worst-joint ratio (diverged first): run, worst_ratio_percent,
        diverged, diverged_at, and the dispersed inputs.
    drivers : list of dict
        Per dispersed draw: Spearman's rank correlation ``rho`` with the worst-joint ratio (a
        diverged run ranks worst) and its p-value, largest |rho| first; ``input`` names it and
        ``columns`` lists the input columns it sets (several where one draw sets several joints,
        e.g. one perturbation amplitude per arm: one driver, not one per joint).
    smooth : float
        Fraction smooth by the verdict rule (NaN without its columns).
    inside_bounds : float
        Fraction that never left the scenario's state bounds.
    verdict_rule : bool
        Whether the rows carry the one verdict rule's columns (rows of older code do not).
    """

    design: str
    runs: int
    stable: float
    within_bounds: float
    success: float
    quantiles: dict
    worst: list
    drivers: list
    smooth: float = math.nan
    inside_bounds: float = math.nan
    verdict_rule: bool = True

@dataclass(frozen=True)
class CampaignSummary(ToDict):
    """A campaign's outcome per design; :meth:`plot` draws the CDFs of the per-joint ratio.

    Attributes
    ----------
    store : str
        The campaign folder summarised.
    runs : int
        Runs the spec asks for (those not yet stored are left out: see `runs_present`).
    runs_present : int
        Runs held by complete chunks (what the summary covers).
    seed : int
        The campaign seed K.
    thresholds : dict
        ``accuracy_percent`` (%), ``base_attitude_limit`` (rad) and ``saturation_limit`` (fraction),
        as passed to :func:`summary`.
    designs : dict
        ``{design name: DesignSummary}`` in the spec's order.
    curves : dict
        ``{design name: ndarray (runs of the design, K)}``: each run's Table 5 ratio per joint (%), inf for a
        diverged run (what :meth:`plot` draws; left out of :meth:`to_dict`).
    """

    store: str
    runs: int
    runs_present: int
    seed: int
    thresholds: dict
    designs: dict
    curves: dict = field(repr=False, compare=False)

    def _dict_fields(self) -> dict:
        """Plain-data form (JSON-ready), without `curves`.

        Returns
        -------
        dict
            ``store``, ``runs``, ``runs_present``, ``seed``, ``thresholds`` and ``designs`` (each
            :meth:`DesignSummary.to_dict`).
        """
        return {"store": self.store, "runs": self.runs, "runs_present": self.runs_present, "seed": self.seed,
                "thresholds": self.thresholds, "designs": {k: v.to_dict() for k, v in self.designs.items()}}

    def plot(self):
        """Empirical CDF of the Table 5 ratio (%) per joint, one line per design (stable runs); a Figure.

        A diverged run counts in the fraction's denominator but never reaches the curve; a dashed
        line marks the accuracy threshold.

        Returns
        -------
        udesmc.util.PlotResult
            One axis per joint, in joint order (ratio axis in %, log where it spans a decade or more
            (:func:`udesmc.util.readable_scale`); fraction of runs 0..1).
        """
        import matplotlib.pyplot as plt

        first = next(iter(self.curves.values()), None)
        K = 0 if first is None else first.shape[1]
        ncol = 2 if K > 1 else 1
        nrow = max(1, (K + ncol - 1) // ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(10, 2.4 * nrow + 0.6), squeeze=False, layout="constrained")
        fig.suptitle(f"Campaign {Path(self.store).name}: CDF of 100 max|e|/A over {self.runs_present} runs")
        flat = axes.T.ravel() if ncol == 2 else axes.ravel()
        for ax in axes.ravel()[K:]:
            ax.set_visible(False)
        acc = self.thresholds["accuracy_percent"]
        for name, r in self.curves.items():
            for j in range(K):
                x = np.sort(r[:, j])
                x = x[np.isfinite(x)]
                if x.size:
                    flat[j].step(x, np.arange(1, x.size + 1) / r.shape[0], where="post", label=name)
        for j in range(K):
            ax = flat[j]
            ax.axvline(acc, color="0.5", lw=0.8, ls="--")
            readable_scale(ax.xaxis, np.concatenate([r[:, j] for r in self.curves.values()] + [[acc]]))
            ax.set_xlabel(f"joint {j + 1}: 100 max|e|/A (%)")
            ax.set_ylabel("fraction of runs")
            ax.set_ylim(0, 1.02)
        if K:
            flat[0].legend(loc="lower right", fontsize=8)
        return PlotResult(fig, flat[:K])


def _same_draw_groups(names, dispersions, structure) -> list[tuple]:
    """`names` grouped by the draw that sets them: a quantity drawn once per arm (``per = "arm"``) sets the
    columns of all the arm's joints, one drawn once for the robot (``per = "shared"``) all of them.

    A rank statistic (Spearman's rho) cannot tell such columns apart, so each group is one driver.
    """
    scope = {d.quantity: d.per for d in dispersions.items}
    arm_of = [a for a, n in enumerate(structure) for _ in range(n)]
    groups: dict = {}
    for k in names:
        stem, _, j = k.rpartition("_")
        per = scope.get(stem) if j.isdigit() else None
        if per == "arm" and int(j) - 1 < len(arm_of):
            key = (stem, arm_of[int(j) - 1])
        elif per == "shared":
            key = (stem,)
        else:
            key = (k,)
        groups.setdefault(key, []).append(k)
    return [tuple(g) for g in groups.values()]


def _draw_label(group) -> str:
    """One driver's name: the input, or ``stem_1, _2 (one draw)`` for inputs set by the same draw."""
    if len(group) == 1:
        return group[0]
    stem = group[0].rsplit("_", 1)[0]
    if all(g.rsplit("_", 1)[0] == stem for g in group):
        return f"{group[0]}, " + ", ".join("_" + g.rsplit("_", 1)[1] for g in group[1:]) + " (one draw)"
    return " = ".join(group) + " (one draw)"


def summary(store, *, accuracy_percent: float = 10.0, base_attitude_limit: float = 0.5,
            saturation_limit: float = 0.5, worst: int = 5) -> CampaignSummary:
    """Success rates, metric distributions, worst runs and failure drivers of a campaign, per design.

    Parameters
    ----------
    store : str, Path, CampaignStore or CampaignPack
        The campaign folder, or a pack (:func:`open_campaign`).
    accuracy_percent : float
        A run is accurate when its worst joint's Table 5 ratio 100 max|e|/A is at most this (%).
    base_attitude_limit : float
        Largest acceptable max |theta_0| of the base (rad).
    saturation_limit : float
        Largest acceptable fraction of samples in saturation, per joint.
    worst : int
        How many worst runs to list.

    Returns
    -------
    CampaignSummary

    Raises
    ------
    ConfigError
        If a threshold is not a finite number > 0, or the folder holds no campaign.
    """
    from scipy.stats import spearmanr

    for name, v in (("accuracy_percent", accuracy_percent), ("base_attitude_limit", base_attitude_limit),
                    ("saturation_limit", saturation_limit)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ConfigError("", name, v, "must be a finite number > 0")
    st = open_campaign(store)
    spec = st.spec()
    cols = st.columns()
    cfg = _config(spec)
    structure = cfg.robot_params.structure
    K = sum(structure)
    inputs = input_columns(structure)
    levels = [0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0]
    out, curves = {}, {}
    judged = "stable" in cols and "smooth" in cols      # rows of older code lack the verdict rule's columns
    design_col = np.asarray(cols["design"], dtype=object)
    for name in spec.designs:
        sel = design_col == name
        n = int(sel.sum())
        c = {k: v[sel] for k, v in cols.items()}
        ratio = np.stack([c[f"ratio_percent_{j + 1}"] for j in range(K)], axis=1) if n else np.zeros((0, K))
        satf = np.stack([c[f"saturation_fraction_{j + 1}"] for j in range(K)], axis=1) if n else np.zeros((0, K))
        div = c["diverged"].astype(bool)
        stable = c["stable"].astype(bool) if judged else ~div          # the one verdict rule, where the rows have it
        smooth = c["smooth"].astype(bool) if judged else np.zeros(n, dtype=bool)
        bounded = stable & (c["base_attitude_max"] <= base_attitude_limit) & np.all(satf <= saturation_limit, axis=1)
        worst_ratio = np.where(div, np.inf, np.max(ratio, axis=1) if n else np.zeros(0))
        accurate = bounded & (worst_ratio <= accuracy_percent) & (smooth if judged else True)
        curves[name] = np.where((~div)[:, None], ratio, np.inf)
        quant = {}
        for stem in METRICS:
            m = np.stack([c[f"{stem}_{j + 1}"] for j in range(K)], axis=1)[~div] if n else np.zeros((0, K))
            quant[stem] = {"q": levels, **{f"joint_{j + 1}": (np.quantile(m[:, j], levels).tolist() if len(m) else [])
                                           for j in range(K)}}
        b = c["base_attitude_max"][~div] if n else np.zeros(0)
        quant["base_attitude_max"] = {"q": levels, "value": np.quantile(b, levels).tolist() if len(b) else []}
        varied = [k for k in inputs if n > 1 and np.ptp(c[k]) > 0]
        order = np.lexsort((c["run"], -np.nan_to_num(worst_ratio, nan=np.inf)))[:worst] if n else []
        worst_rows = [{"run": int(c["run"][i]), "worst_ratio_percent": float(worst_ratio[i]),
                       "diverged": bool(div[i]), "diverged_at": float(c["diverged_at"][i]),
                       "inputs": {k: float(c[k][i]) for k in varied}} for i in order]
        drivers = []
        score = np.nan_to_num(worst_ratio, nan=np.inf)
        if n > 2 and np.unique(score).size > 1:
            for group in _same_draw_groups(varied, cfg.dispersions, structure):   # one draw, one driver
                rho, p = spearmanr(c[group[0]], score)
                drivers.append({"input": _draw_label(group), "rho": float(rho), "p_value": float(p),
                                "columns": list(group)})
            drivers.sort(key=lambda d: -abs(d["rho"]) if math.isfinite(d["rho"]) else 0.0)
        frac = (lambda m: float(m.mean()) if n else math.nan)
        out[name] = DesignSummary(design=name, runs=n, stable=frac(stable), within_bounds=frac(bounded),
                                  success=frac(accurate), quantiles=quant, worst=worst_rows, drivers=drivers,
                                  smooth=frac(smooth) if judged else math.nan, inside_bounds=frac(~div),
                                  verdict_rule=judged)
    present = int(st.done(spec).sum())
    return CampaignSummary(store=str(st.root), runs=spec.runs, runs_present=present, seed=spec.seed,
                           thresholds={"accuracy_percent": accuracy_percent, "base_attitude_limit": base_attitude_limit,
                                       "saturation_limit": saturation_limit},
                           designs=out, curves=curves)
