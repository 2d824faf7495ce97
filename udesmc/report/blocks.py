"""Report section "blocks": the nonlinear loop as python-control blocks, and its limit cycles
predicted by the describing function against the nonlinear runs.

Computed first (:func:`compute`: the loop of one of the report's designs, the limit-cycle study of its
designs with a UDE, the verdicts as :class:`~udesmc.studies.report_data.LimitCycleFindings`), then
rendered (:func:`render`, formatting only). The block diagram is drawn from the interconnection's own
systems and connection map (:func:`udesmc.blocks.diagram_plot`), the connection table read from it
(:func:`udesmc.blocks.connection_rows`); every number of the limit-cycle part comes from
:func:`udesmc.studies.limit_cycle.limit_cycle_study`.

Cost: the study runs each design with a UDE on two plants (the decoupled model's loop runs in
Python, seconds) and one describing-function analysis per joint and plant. Its result is kept in the
shared cache (``udesmc.model.numeric.cache_dir()/limit_cycle``), keyed by the configuration and a
hash of the code it depends on, so a warm report only builds the loop and draws.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..util import ToDict
from .writer import Section, figure_ref

__all__ = ["build", "compute", "render", "cached_limit_cycle_study", "BlocksResult", "block_rows"]

NAME = "blocks"
KIND = {"smc": "SMC", "pd-ude": "PD + UDE", "smc-ude": "SMC + UDE"}
#: the code the cached study depends on (any change recomputes it)
_CODE = (("udesmc.linear", ("describing.py", "joint.py")), ("udesmc.studies", ("limit_cycle.py",)))


def cached_limit_cycle_study(setup, designs, folder=None, settle: float = 1.0):
    """:func:`~udesmc.studies.limit_cycle.limit_cycle_study` of `setup` and `designs`, from the cache when it has it.

    The key covers the scenario, the designs (not the files they came from), the robot's parameters, the
    nominal b, the model's code version and the code of the study's modules; the entry is written atomically
    (:func:`udesmc.report.cache.cached`).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant.
    designs : sequence of Design
        The designs to study.
    folder : Path, optional
        Cache folder; default :func:`udesmc.model.numeric.cache_dir`.
    settle : float
        The measuring window starts this long after the references stop (s).

    Returns
    -------
    (LimitCycleStudy, bool)
        The study and whether it came from the cache.
    """
    from ..model.numeric import code_version
    from ..studies.limit_cycle import limit_cycle_study
    from .cache import SIMULATION_CODE, cached, code_hash

    plain = [dataclasses.replace(d, source="") for d in designs]
    key = repr((setup.scenario, plain, setup.robot.params, np.asarray(setup.nominal_input).tolist(),
                float(settle), code_version(), code_hash(SIMULATION_CODE + _CODE)))
    return cached("limit_cycle", key, lambda: limit_cycle_study(setup, designs, settle=settle), folder)


@dataclass
class BlocksResult(ToDict):
    """What :func:`compute` gives :func:`render`.

    Attributes
    ----------
    loop : control.InterconnectedSystem or None
        The block diagram of ``findings.loop_design``.
    rows : list of Connection
        Its connection table.
    study : LimitCycleStudy
    findings : LimitCycleFindings
    scenario_source : str
        The scenario file as shown.
    """

    loop: object
    rows: list
    study: object
    findings: object
    scenario_source: str

    def _dict_fields(self) -> dict:
        """The fields; the loop as its blocks (:func:`block_rows`)."""
        return {"loop": None if self.loop is None else self.loop.name, "blocks": block_rows(self.loop),
                "rows": self.rows, "study": self.study, "findings": self.findings,
                "scenario_source": self.scenario_source}


def block_rows(loop) -> list[dict]:
    """The blocks of a diagram: name, states, inputs, outputs and kind (python-control class) of each.

    Parameters
    ----------
    loop : control.InterconnectedSystem or None

    Returns
    -------
    list of dict
        One per subsystem, in the diagram's order; empty without a loop.
    """
    if loop is None:
        return []
    return [{"name": s.name, "states": s.nstates, "inputs": s.ninputs, "outputs": s.noutputs,
             "kind": type(s).__name__} for s in loop.syslist]


def compute(ctx, progress=None) -> BlocksResult:
    """The loop of one of the report's designs and the limit-cycle study of its designs with a UDE.

    Parameters
    ----------
    ctx : ReportContext
        The configuration (its designs, robot, scenario).
    progress : callable(step: str, done: int, total: int), optional
        Called as the section's steps run (the library never prints).

    Returns
    -------
    BlocksResult
    """
    from ..blocks import closed_loop, connection_rows, pick_design
    from ..errors import ConfigError
    from ..model.summary import display_source
    from ..sim.scenario import prepare
    from ..studies.report_data import limit_cycle_findings

    sc = ctx.scenario
    setup = prepare(sc, ctx.robot, nominal=ctx.nominal.get(sc.structure.nominal))
    if progress:
        progress("block diagram", 0, 2)
    design = pick_design(ctx.designs, None)
    loop, rows, reason = None, [], ""
    try:
        loop = closed_loop(setup=setup, design=design)
        rows = connection_rows(loop)
    except ConfigError as exc:
        design, reason = None, exc.reason
    if progress:
        progress("limit cycles (describing function against the runs)", 1, 2)
    gap = sc.duration - sc.reference.stop_time
    if gap > 0:
        # the window: 1 s after the stop, or the second half of a shorter rest
        study, _ = cached_limit_cycle_study(setup, ctx.designs, settle=min(1.0, 0.5 * gap))
    else:
        from ..studies.limit_cycle import LimitCycleStudy

        why = "the references do not stop before the end of the run, so no window shows a cycle at rest"
        study = LimitCycleStudy(rows=[], analyses={}, window=(sc.duration, sc.duration), limit=setup.saturation,
                                tolerance=0.2, min_saturated_fraction=0.05, estimator_torque={}, wall_s={},
                                skipped={d.name: why for d in ctx.designs})
    return BlocksResult(loop=loop, rows=rows, study=study, findings=limit_cycle_findings(study, design, reason),
                        scenario_source=display_source(sc.source))


def _table(headers, rows) -> str:
    out = "| " + " | ".join(headers) + " |\n|" + "---|" * len(headers) + "\n"
    return out + "".join("| " + " | ".join(str(c) for c in r) + " |\n" for r in rows)


def _g(v, fmt="{:.3g}") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else fmt.format(v)


def _kinds(ctx) -> dict:
    return {d.name: KIND.get(d.kind, d.kind) for d in ctx.designs}


def _loop_part(res, kinds, opts: str = "") -> list[str]:
    f, loop = res.findings, res.loop
    if loop is None:
        return [f"No block diagram: the designs' loop has no blocks here ({f.no_loop_reason}).\n"]
    return [f"The loop of the paper's Figure 2 as a `control.InterconnectedSystem` (`udesmc.blocks.closed_loop`, "
          f"scenario `{res.scenario_source}`, design `{f.loop_design}`, {kinds[f.loop_design]}): "
          f"{len(loop.syslist)} blocks, {loop.nstates} states, joined by signal name. Each block is built from "
          "the definition the engine runs: the plant from the model's compiled forward dynamics (with Eq. 40), "
          "the law from `feedback_law` with the controller's own gains, Eq. (11) from its torque matrix"
          + (", the observer and the UDE from their own matrices (`observer_matrices`, `ude_matrices`; together "
             "they are `estimator_matrices`)" if any(s.name == "observer" for s in loop.syslist) else "")
          + f". `udesmc blocks{opts} --controller {f.loop_kind}` prints the table below.\n",
          f"![block diagram]({figure_ref(NAME, 'diagram')})\n", "## Connections\n",
          _table(["signal", "from", "to"], [[f"`{r.signal}`", f"`{r.source}`", f"`{r.destination}`"]
                                            for r in res.rows])]


def _holds_text(f) -> str:
    parts = []
    for m in f.rows_count:
        parts.append(f"{m} model {f.holds_count[m]} of {f.rows_count[m]} (limit cycle in the run: "
                     f"{f.cycles_present[m]}, predicted: {f.cycles_predicted[m]})")
    return "Rows where the prediction holds: " + "; ".join(parts) + "." if parts else ""


def _cycle_part(res, kinds, sc) -> list[str]:
    f, study = res.findings, res.study
    md = ["\n## Limit cycles at the torque limit: describing function against the nonlinear runs\n"]
    if f.skipped:
        md.append("Not analysed: " + "; ".join(f"`{d}` ({why})" for d, why in f.skipped.items()) + ".\n")
    if not study.rows:
        md.append("No design of the configuration enters the per-joint describing-function analysis.\n")
        return md
    feeds = sorted(set(study.estimator_torque.values()))
    md.append(f"Per joint, the loop as implemented (`udesmc.linear.describing`: decoupled plant theta'' = r b tau, "
              "observer + UDE, switching term linearised as k sgn(s) ~ eta0 s) is cut at the saturation "
              f"|tau| <= {study.limit:g} N m; python-control's `describing_function_response` with "
              "`saturation_nonlinearity` gives the amplitude a of the commanded torque and the frequency w where "
              "the Nyquist curve of L meets -1/N(a), and the sign of the growth rate on either side of a says "
              "whether the cycle is stable. r = 1 on each design's own decoupled model; on the full model r is "
              "the mean of diag(H*^-1)_i / b_i of the true plant over the window. Measured: the runs of "
              f"`udesmc.sim.engine.run` (T_s = {sc.sample_time:g} s, estimators fed the {' or '.join(feeds)} "
              f"torque) over [{study.window[0]:g}, {study.window[1]:g}] s: half the peak-to-peak of tau_cmd and of "
              "e = theta - ref_pos, the frequency of the spectrum's peak of tau_cmd, and the fraction of samples "
              f"beyond the limit; a cycle counts as present from a fraction of {study.min_saturated_fraction:g}. "
              "The prediction holds when both say none, or when the measured amplitude and frequency are within "
              f"{100 * study.tolerance:g} % of the predicted stable cycle (the deciding number is max |ratio - 1|, "
              "or the saturated fraction).\n")
    md.append(_holds_text(f) + "\n")
    head = ["model", "design", "joint", "r", "predicted a (N m)", "predicted w (rad/s)", "predicted e (rad)",
            "measured a (N m)", "measured w (rad/s)", "measured e (rad)", "saturated", "a ratio", "w ratio",
            "verdict", "deciding number"]
    body = []
    for r in study.rows:
        p, m = r.predicted, r.measured
        body.append([r.model, f"{r.controller} ({kinds.get(r.controller, '')})", r.joint, _g(r.r),
                     _g(None if p is None else p.amplitude), _g(None if p is None else p.frequency),
                     _g(None if p is None else p.error_amplitude),
                     _g(m.amplitude_tau), _g(m.frequency if m.present else None), _g(m.amplitude_error),
                     _g(m.saturated_fraction, "{:.2f}"), _g(r.amplitude_ratio), _g(r.frequency_ratio),
                     "holds" if r.holds else "does not hold", f"{r.decided_by} = {r.deciding_value:.3g}"])
    md.append(_table(head, body))
    ex = study.example()
    md.append(f"\n![describing function]({figure_ref(NAME, 'describing_function')})\n")
    md.append(f"The figure shows `{ex[0]}`, joint {ex[1]}: Nyquist curve of L, the locus -1/N(a), the predicted "
              "cycles (filled: stable) and, where the run has a cycle, the measured one (x: -1/N at the measured "
              "amplitude; +: L at the measured frequency).\n")
    return md


def render(ctx, res: BlocksResult) -> Section:
    """The section from the computed result (formatting only).

    Parameters
    ----------
    ctx : ReportContext
        The configuration (its designs' kinds label the rows).
    res : BlocksResult
        From :func:`compute`.

    Returns
    -------
    Section
    """
    from ..blocks import diagram_plot

    kinds = _kinds(ctx)
    f, study = res.findings, res.study
    opts = ctx.command_options + "".join(f" --design {p}" for p in ctx.design_paths)
    md, figures = _loop_part(res, kinds, opts), {}
    if res.loop is not None:
        figures["diagram"] = diagram_plot(res.loop, title=f"{res.loop.name}: the paper's Figure 2 as python-control "
                                                          f"blocks ({f.loop_design}; {res.loop.nstates} states)").figure
    md += _cycle_part(res, kinds, ctx.scenario)
    ex = study.example()
    if ex is not None:
        figures["describing_function"] = study.plot(*ex).figure
    lc = study.to_dict()
    data = {"scenario": res.scenario_source, "findings": f.to_dict(),
            "blocks": block_rows(res.loop),
            "connections": [r.to_dict() for r in res.rows], "limit_cycles": lc,
            "example": None if ex is None else {"design": ex[0], "joint": ex[1]}}
    return Section(name=NAME, title="The loop as python-control blocks; limit cycles by the describing function",
                   markdown="\n".join(md), figures=figures, data=data, findings=f)


def build(ctx, progress=None) -> Section:
    """Compute the section, then render it.

    Parameters
    ----------
    ctx : ReportContext
        The configuration (files and the objects built from them).
    progress : callable(step: str, done: int, total: int), optional
        Called as the section's steps run (the library never prints).

    Returns
    -------
    Section
    """
    return render(ctx, compute(ctx, progress))
