"""Report section "campaign": a Monte Carlo campaign's outcome per design, from its store or pack.

The campaign is what ``udesmc campaign run`` computed (its own robot, scenario, dispersions and
designs, held in the store); the section reads it (``udesmc report --campaign STORE``, or a pack
written by ``udesmc campaign pack``), else the package's pack (:data:`SHIPPED`) where its robot,
scenario and gains are the report's, and states what it shows: per design the success rate (stable;
inside the base-attitude and saturation limits; worst joint's Table 5 ratio within the accuracy
threshold), the quantiles of each joint's ratio, the worst runs with their drawn inputs, and which
dispersed quantity drives the outcome (Spearman's rank correlation). It also computes the worst runs
again with this code (:func:`udesmc.studies.campaign.verify`) and says whether they reproduce the
stored rows. Computed first (:func:`compute`: :func:`udesmc.studies.campaign.summary` and
:class:`~udesmc.studies.report_data.CampaignFindings`), then rendered (:func:`render`). Without a
campaign the section says how to make one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..util import ToDict
from .writer import Section, figure_ref

__all__ = ["build", "compute", "render", "CampaignResult", "SHIPPED", "campaign_mismatch", "shipped_pack"]

NAME = "campaign"
TITLE = "Monte Carlo campaign: the designs over dispersed plants and scenarios"
#: The package's campaign pack (in ``udesmc/data``): the paper's three designs, the report's sound design and
#: the shipped tuned designs over 1000 draws of the embedded dispersions (see the README for its command).
SHIPPED = "campaign/paper-1000.npz"
#: The most runs computed again to check a campaign (its designs' worst runs, each run with every design).
VERIFY_RUNS = 3
_CODE = (("udesmc.studies.campaign", "*"), ("udesmc.config", ("dispersions.py", "design.py")))


@dataclass
class CampaignResult(ToDict):
    """What :func:`compute` gives :func:`render`.

    Attributes
    ----------
    summary : CampaignSummary or None
        None without a campaign.
    findings : CampaignFindings or None
    spec : CampaignSpec or None
        The campaign's spec.
    origin : str
        ``"given"`` (``--campaign``), ``"shipped"`` (the package's pack) or ``""`` (none).
    check : CampaignCheck or None
        Its worst runs computed again with this code.
    """

    summary: object
    findings: object
    spec: object
    origin: str = ""
    check: object = None


def shipped_pack(ctx):
    """The package's campaign pack when its robot, scenario and gains are the context's, else None.

    Parameters
    ----------
    ctx : ReportContext

    Returns
    -------
    CampaignPack or None
    """
    from ..config import data_path
    from ..studies.campaign import CampaignPack, campaign_config

    path = data_path(SHIPPED)
    if not path.is_file():
        return None
    pk = CampaignPack(path)
    cfg = campaign_config(pk.spec())
    belongs = not campaign_mismatch(pk, ctx) and _same(cfg.gains, ctx.gains)
    return pk if belongs else None


def _same(a, b) -> bool:
    """The same values, wherever the files came from."""
    return dataclasses.replace(a, source="") == dataclasses.replace(b, source="")


def campaign_mismatch(camp, ctx) -> str:
    """Why a campaign does not belong to the report's robot and scenario ("" when it does).

    Parameters
    ----------
    camp : CampaignStore or CampaignPack
    ctx : ReportContext

    Returns
    -------
    str
        E.g. "its robot 'tri' (5 joints) is not the report's robot 'dual arm' (6 joints)".

    Notes
    -----
    The scenario is compared but for its duration, which a dispersion file may shorten.
    """
    from ..studies.campaign import campaign_config

    cfg = campaign_config(camp.spec())
    mine, theirs = ctx.robot.params, cfg.robot_params
    if not _same(theirs, mine):
        return (f"its robot {theirs.name!r} ({theirs.n_joints} joints) is not the report's robot {mine.name!r} "
                f"({mine.n_joints} joints)" if theirs.name != mine.name or theirs.n_joints != mine.n_joints else
                f"its robot {theirs.name!r} has other parameters than the report's robot file")
    # a dispersion file may shorten the runs (its `duration`); the rest of the scenario must be the report's
    if not _same(dataclasses.replace(cfg.scenario, duration=ctx.scenario.duration), ctx.scenario):
        return f"its scenario {cfg.scenario.name!r} is not the report's scenario {ctx.scenario.name!r}"
    return ""


def _verify(camp, runs, folder=None):
    """(CampaignCheck, from_cache) of the campaign's `runs` computed again, kept in the report's cache."""
    import hashlib
    from pathlib import Path

    from ..model.numeric import code_version
    from ..studies.campaign import CampaignPack, verify
    from .cache import SIMULATION_CODE, cached, code_hash

    if isinstance(camp, CampaignPack):
        what = hashlib.sha256(Path(camp.root).read_bytes()).hexdigest()
    else:                                    # a store: its spec and the names and sizes of its chunk files
        spec = camp.spec()
        what = repr((spec.key, sorted((p.name, p.stat().st_size) for p in camp.chunks(spec).values())))
    key = repr((what, tuple(runs), code_version(), code_hash(SIMULATION_CODE + _CODE)))
    return cached("campaign_check", key, lambda: verify(camp, runs), folder)


def compute(ctx, progress=None) -> CampaignResult:
    """The summary, verdicts and check of the context's campaign (``ctx.campaign_store``, else :func:`shipped_pack`).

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
        For a folder or file that holds no campaign, or, for a store, without the ``udesmc[campaign]``
        extra (naming it).
    """
    from ..errors import ConfigError
    from ..studies.campaign import open_campaign, summary
    from ..studies.report_data import campaign_findings

    given = ctx.campaign_store
    camp = open_campaign(given) if given is not None else shipped_pack(ctx)
    if camp is None:
        return CampaignResult(None, None, None)
    if given is not None and (why := campaign_mismatch(camp, ctx)):
        raise ConfigError("", "--campaign", str(given), why + "; give --params/--scenario of the campaign, or a "
                          "campaign of this robot and scenario")
    if progress:
        progress("reading the campaign", 0, 2)
    try:
        s = summary(camp, accuracy_percent=ctx.campaign_accuracy)
    except ModuleNotFoundError as exc:         # pragma: no cover - the extra is in the test install
        raise ConfigError("", "--campaign", str(given), f"needs the campaign extra ({exc.name}): "
                          "pip install 'udesmc[campaign]'") from None
    worst = []
    for d in s.designs.values():
        for w in d.worst[:1]:
            if w["run"] not in worst:
                worst.append(w["run"])
    if progress:
        progress("computing its worst runs again", 1, 2)
    check = _verify(camp, worst[:VERIFY_RUNS])[0] if worst else None
    return CampaignResult(s, campaign_findings(s), camp.spec(), "given" if given is not None else "shipped", check)


def _names(names) -> str:
    """`a`, `b` and `c`."""
    q = [f"`{n}`" for n in names]
    return q[0] if len(q) == 1 else ", ".join(q[:-1]) + " and " + q[-1]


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
        params = "" if ctx.params_path is None else f" --params {ctx.params_path}"
        opts = ctx.command_options
        md = ["No campaign was given, and the package's campaign pack belongs to another robot, scenario or gains. "
              "A campaign runs designs over plants and scenarios drawn from a dispersion file; for this report's "
              "robot:", "",
              f"    udesmc init{params} campaign-config",
              "    udesmc campaign run --dispersions campaign-config/dispersions.toml --design "
              "campaign-config/design.toml --runs 1000 --seed 1 --store campaign", "",
              "`udesmc init` writes the scenario and designs it derives for the robot and a dispersion file of the "
              "package's draws around them (edit its `scenario` key for a scenario of your own); more design files, "
              "such as this report's `designs/*.toml` or a `udesmc tune` result, are more `--design` arguments. "
              f"Then `udesmc report{opts} --campaign campaign` writes this section from it (or from "
              "`udesmc campaign pack --store campaign --out campaign.npz`, read without the campaign extra)."]
        return Section(NAME, TITLE, "\n".join(md), {}, {"store": None}, findings=None)
    from ..model.summary import display_source

    s, f, spec = res.summary, res.findings, res.spec
    t = s.thresholds
    src = {k: display_source(str(v)) for k, v in spec.sources.items()}
    md = []
    if res.origin == "shipped":
        from ..studies.campaign import DESIGN_NAMES

        files = [display_source(x) for x in spec.sources.get("design_file", "").split(", ") if x]
        md += [f"The package's campaign pack (`udesmc/data/{SHIPPED}`), whose robot, scenario and gains are this "
               "report's. It was written by", "",
               f"    udesmc campaign run --dispersions {src.get('dispersions', '?')} --design "
               + " ".join([d for d in spec.designs if d in DESIGN_NAMES] + files)
               + f" --runs {spec.runs} --seed {spec.seed} --store campaign",
               "    udesmc campaign pack --store campaign --out campaign.npz", ""]
    c = res.check
    if c is not None:
        runs = f"run{'s' if len(c.runs) > 1 else ''} " + ", ".join(str(r) for r in c.runs)
        code = ("by this code" if c.same_code else
                f"by udesmc {c.computed_by}, another code version than this one")
        if c.agrees:
            md += [f"Its rows were computed {code}. The designs' worst runs ({runs}, every design), computed again here "
                   f"by this code, reproduce them within the relative tolerance {c.tolerance:g}.", ""]
        else:
            where = c.worst
            md += [f"**Its rows were computed {code}, and the designs' worst runs ({runs}), computed again here by "
                   f"this code, do not reproduce them**: largest relative difference {c.max_relative_difference:.3g} "
                   f"(run {where.get('run')}, `{where.get('design')}`, `{where.get('column')}`; tolerance "
                   f"{c.tolerance:g}). The numbers below are the campaign's, not this code's; run the campaign again "
                   "for this code's.", ""]
    md += [f"Campaign `{display_source(s.store)}`: {s.runs_present} of {s.runs} runs present, seed {s.seed}; robot "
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
    if all(d.verdict_rule for d in s.designs.values()):
        md += ["\"stable\" is the one verdict rule's, as `udesmc simulate` says it (inside the bounds, the error "
               "settled, no saturated limit cycle; [sensors.md](sensors.md#the-verdict-rule)), and a run succeeds only "
               "if it is smooth by that rule too. Each run measures its joint angles as its drawn scenario says "
               "(exact unless the dispersions or the scenario's `[sensors]` table give noise, quantisation or delay).",
               ""]
    else:
        md += ["The campaign's rows were computed by older code, before the one verdict rule: \"stable\" here "
               "means only that the run did not leave the bounds, not what `udesmc simulate` calls stable, and "
               "smoothness is not judged. Run the campaign again (`udesmc campaign run`) to judge its runs by the "
               "rule ([sensors.md](sensors.md#the-verdict-rule)).", ""]
    best, tied = f.best_design, tuple(f.best_tied) or ((f.best_design,) if f.best_design else ())
    if best is None:
        md.append(f"No design succeeds on any run (worst joint within {t['accuracy_percent']:g} %; what the torque "
                  "limit allows on the report's own configuration is in tracking.md).")
    elif len(tied) > 1:
        md.append(f"Best success rate: a tie of {_names(tied)} ({_pct(f.success[best])} each).")
    else:
        md.append(f"Best success rate: `{best}` ({_pct(f.success[best])}).")
    md.append("")
    if f.share_within:
        ths = list(next(iter(f.share_within.values())))
        md += ["Share of the runs whose worst joint's Table 5 ratio is at most each threshold (a diverged run is above "
               "every one), and the 95th percentile of the worst ratio:", "",
               table(["design"] + [f"<= {x} %" for x in ths] + ["95th percentile"],
                     [[f"`{name}`"] + [_pct(f.share_within[name][x]) for x in ths]
                      + [f"{f.worst_q95_percent[name]:.3g} %" if np.isfinite(f.worst_q95_percent[name]) else "-"]
                      for name in s.designs]), ""]
    md.append(f"![CDF of the Table 5 ratio]({figure_ref(NAME, 'cdf')})")
    md.append("")
    for name, d in s.designs.items():
        md.append(f"### `{name}`")
        md.append("")
        q = d.quantiles["ratio_percent"]
        K = len(q) - 1
        if q.get("joint_1"):
            md += ["Table 5 ratio (%) over the runs that stayed inside the bounds:", "",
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
    data = {"summary": {**s.to_dict(), "store": display_source(s.store)}, "findings": f.to_dict(), "origin": res.origin,
            "check": None if c is None else _check_data(c)}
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


def _check_data(c) -> dict:
    """The check's JSON data; where it agrees, without the difference and the run it arises in (rounding below the
    tolerance, which differ from one machine to another)."""
    d = c.to_dict()
    if c.agrees:
        d["max_relative_difference"] = None
        d["worst"] = None
    return d
