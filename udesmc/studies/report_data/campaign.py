"""The campaign section's findings: success shares and the worst runs of a campaign's summary."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .base import ToDict

__all__ = ["CampaignFindings", "campaign_findings", "SHARE_THRESHOLDS"]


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
