"""The blocks section's findings: the saturated limit cycle's describing-function study."""

from __future__ import annotations

from dataclasses import dataclass

from .base import ToDict

__all__ = ["LimitCycleFindings", "limit_cycle_findings"]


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
