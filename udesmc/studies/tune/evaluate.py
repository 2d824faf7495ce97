"""A generation's candidates evaluated on the robust set: the goals objective and the legacy single numbers."""

from __future__ import annotations

import math

import numpy as np

from ..goals import goal_values, linear_measures, _margin, run_measures, _sigma
from .options import DIVERGED, INFEASIBLE, VIOLATED
from .results import Candidate

__all__ = []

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
    from ...sim.design import prepared, run_together
    from ...sim.verdict import reference_at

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
    from ...sim.design import prepared, run_together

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


