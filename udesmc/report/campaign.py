"""Report section "campaign": a Monte Carlo campaign's outcome per design, from its store.

The campaign is what ``udesmc campaign run`` computed (its own robot, scenario, dispersions and
designs, held in the store); the section reads it (``udesmc report --campaign STORE``) and states what
it shows: per design the success rate (stable; inside the base-attitude and saturation limits; worst
joint's Table 5 ratio within the accuracy threshold), the quantiles of each joint's ratio, the worst
runs with their drawn inputs, and which dispersed quantity drives the outcome (Spearman's rank
correlation). Computed first (:func:`compute`: :func:`udesmc.studies.campaign.summary` and
:class:`~udesmc.studies.report_data.CampaignFindings`), then rendered (:func:`render`). Without a store
the section says how to make one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .writer import Section, figure_ref

__all__ = ["build", "compute", "render", "CampaignResult"]

NAME = "campaign"
TITLE = "Monte Carlo campaign: the designs over dispersed plants and scenarios"


@dataclass
class CampaignResult:
    """What :func:`compute` gives :func:`render`.

    Attributes
    ----------
    summary : CampaignSummary or None
        None without a store.
    findings : CampaignFindings or None
    spec : CampaignSpec or None
        The store's campaign.
    """

    summary: object
    findings: object
    spec: object


def compute(ctx, progress=None) -> CampaignResult:
    """The summary and verdicts of the context's campaign store (``ctx.campaign_store``), or an empty result.

    Parameters
    ----------
    ctx : ReportContext
    progress : callable(step: str, done: int, total: int), optional

    Returns
    -------
    CampaignResult

    Raises
    ------
    ConfigError
        For a folder that holds no campaign, or without the ``udesmc[campaign]`` extra (naming it).
    """
    store = getattr(ctx, "campaign_store", None)
    if store is None:
        return CampaignResult(None, None, None)
    from ..errors import ConfigError

    try:
        from ..studies.campaign import CampaignStore, summary
        from ..studies.report_data import campaign_findings
    except ModuleNotFoundError as exc:         # pragma: no cover - the extra is in the test install
        raise ConfigError("", "--campaign", str(store), f"needs the campaign extra ({exc.name}): "
                          "pip install 'udesmc[campaign]'") from None
    if progress:
        progress("reading the campaign store", 0, 1)
    s = summary(store)
    return CampaignResult(s, campaign_findings(s), CampaignStore(store).spec())


def _pct(x: float) -> str:
    return f"{100.0 * x:.1f} %"


def render(ctx, res: CampaignResult) -> Section:
    """The section from the computed result (formatting only).

    Parameters
    ----------
    ctx : ReportContext
    res : CampaignResult

    Returns
    -------
    Section
    """
    from .format import table

    if res.summary is None:
        md = ["No campaign store was given. A campaign runs the designs over plants and scenarios drawn from a "
              "dispersion file, for example the paper's three and the report's sound design over 1000 draws:", "",
              "    udesmc campaign run --dispersions udesmc/data/dispersions.toml --design smc pd-ude smc-ude "
              "reports/designs/sound-coupled-h0.toml --runs 1000 --seed 1 --store campaign", "",
              "then `udesmc report --campaign campaign` writes this section from it."]
        return Section(NAME, TITLE, "\n".join(md), {}, {"store": None}, findings=None)
    from ..model.summary import display_source

    s, f, spec = res.summary, res.findings, res.spec
    t = s.thresholds
    src = {k: display_source(str(v)) for k, v in spec.sources.items()}
    md = [f"Campaign `{display_source(s.store)}`: {s.runs_present} of {s.runs} runs present, seed {s.seed}; robot "
          f"`{src.get('robot', '?')}`, scenario `{src.get('scenario', '?')}`, dispersions "
          f"`{src.get('dispersions', '?')}`. Each run draws its plant and scenario from "
          "`SeedSequence(seed, spawn_key=(run, quantity))`; every design runs on the same draws. A run succeeds "
          f"when it stays inside the scenario's state bounds, max |theta_0| <= {t['base_attitude_limit']:g} rad, "
          f"every joint saturates at most {100 * t['saturation_limit']:g} % of the samples, and its worst joint's "
          f"Table 5 ratio 100 max|e|/A is at most {t['accuracy_percent']:g} %.", ""]
    rows = []
    for name, d in s.designs.items():
        top = f.top_driver.get(name)
        rows.append([f"`{name}`", d.runs, _pct(d.stable), _pct(d.within_bounds), _pct(d.success),
                     f"{f.median_worst_percent[name]:.3g} %" if np.isfinite(f.median_worst_percent[name]) else "-",
                     "-" if top is None else f"{top['input']} (rho {top['rho']:+.2f})"])
    md += [table(["design", "runs", "stable", "within bounds", "success", "median worst ratio",
                  "strongest driver"], rows), ""]
    best = f.best_design
    md.append(f"Best success rate: `{best}` ({_pct(f.success[best])})." if best is not None
              else f"No design succeeds on any run (worst joint within {t['accuracy_percent']:g} %; what the torque "
                   "limit allows on the report's own configuration is in tracking.md).")
    md.append("")
    md.append(f"![CDF of the Table 5 ratio]({figure_ref(NAME, 'cdf')})")
    md.append("")
    for name, d in s.designs.items():
        md.append(f"### `{name}`")
        md.append("")
        q = d.quantiles["ratio_percent"]
        K = len(q) - 1
        if q.get("joint_1"):
            md += ["Table 5 ratio (%) over the stable runs:", "",
                   table(["quantile"] + [f"joint {j}" for j in range(1, K + 1)],
                         [[f"q{lv:g}"] + [f"{q[f'joint_{j}'][i]:.3g}" for j in range(1, K + 1)]
                          for i, lv in enumerate(q["q"])]), ""]
        else:
            md += ["No run stayed stable.", ""]
        if d.worst:
            keys = [dr["input"] for dr in d.drivers[:3]]
            md += ["Worst runs (with the inputs that correlate most with the outcome):", "",
                   table(["run", "worst ratio (%)", "diverged at (s)"] + [f"`{k}`" for k in keys],
                         [[w["run"], f"{w['worst_ratio_percent']:.4g}",
                           f"{w['diverged_at']:.4g}" if w["diverged"] else "-"]
                          + [f"{w['inputs'].get(k, float('nan')):.4g}" for k in keys] for w in d.worst]), ""]
        if d.drivers:
            md += ["Spearman's rank correlation of each dispersed input with the worst ratio (a diverged run "
                   "ranks worst), largest first:", "",
                   table(["input", "rho", "p-value"], [[f"`{dr['input']}`", f"{dr['rho']:+.3f}", f"{dr['p_value']:.3g}"]
                                                       for dr in d.drivers[:6]]), ""]
    data = {"summary": s.to_dict(), "findings": f.to_dict()}
    return Section(NAME, TITLE, "\n".join(md), {"cdf": s.plot().figure}, data, findings=f)


def build(ctx, progress=None) -> Section:
    """Compute the section, then render it.

    Parameters
    ----------
    ctx : ReportContext
    progress : callable(step: str, done: int, total: int), optional

    Returns
    -------
    Section
    """
    return render(ctx, compute(ctx, progress))
