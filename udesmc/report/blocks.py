"""Report section "blocks": the nonlinear loop as python-control blocks, and its limit cycles
predicted by the describing function against the nonlinear runs.

The block diagram is drawn from the interconnection's own systems and connection map
(:func:`udesmc.blocks.plot_diagram`), the connection table read from it
(:func:`udesmc.blocks.connection_rows`); every number of the limit-cycle part, verdicts
included, comes from :func:`udesmc.studies.limit_cycle.limit_cycle_study`.

Cost: the study runs PD + UDE and SMC + UDE on two plants (the decoupled model's loop runs
in Python, seconds) and 24 describing-function analyses. Its result is kept in the shared
cache (``udesmc.model.numeric.cache_dir()/limit_cycle``), keyed by the configuration and a
hash of the code it depends on, so a warm report only builds the loop and draws.
"""

from __future__ import annotations

import hashlib
import pickle
import time
from importlib import resources

import numpy as np

from .writer import Section, atomic_write_bytes, figure_ref

__all__ = ["build", "cached_limit_cycle_study"]

NAME = "blocks"
LABEL = {"pd-ude": "PD + UDE", "smc-ude": "SMC + UDE"}
#: the code the cached study depends on (any change recomputes it)
_CODE = (("udesmc.control", ("controllers.py", "estimator.py", "observer.py", "ude.py", "smc.py", "bank.py")),
         ("udesmc.sim", ("engine.py", "decoupled.py", "scenario.py", "results.py")),
         ("udesmc.linear", ("describing.py", "joint.py")), ("udesmc.studies", ("limit_cycle.py",)))


def _code_hash() -> str:
    h = hashlib.sha256()
    for package, names in _CODE:
        for n in names:
            h.update((resources.files(package) / n).read_bytes())
    import control

    h.update(control.__version__.encode())
    return h.hexdigest()


def cached_limit_cycle_study(setup, gains, folder=None):
    """:func:`~udesmc.studies.limit_cycle.limit_cycle_study` of `setup` and `gains`, from the cache when it has it.

    The key covers the scenario, the gains, the robot's parameters, the nominal b, the model's code
    version and the code of the study's modules; the entry is written atomically.

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario on its true plant.
    gains : Gains
        The printed gains.
    folder : Path, optional
        Cache folder; default :func:`udesmc.model.numeric.cache_dir`.

    Returns
    -------
    (LimitCycleStudy, bool)
        The study and whether it came from the cache.
    """
    from ..model.numeric import cache_dir, code_version
    from ..studies.limit_cycle import limit_cycle_study

    key = hashlib.sha256(repr((setup.scenario, gains, setup.robot.params, setup.nominal_input.tolist(),
                               code_version(), _code_hash())).encode()).hexdigest()[:24]
    path = (cache_dir() if folder is None else folder) / "limit_cycle" / f"{key}.pkl"
    if path.exists():
        try:
            return pickle.loads(path.read_bytes()), True
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError):
            pass                                  # an unreadable entry is recomputed and replaced
    study = limit_cycle_study(setup, gains)
    atomic_write_bytes(path, pickle.dumps(study, protocol=pickle.HIGHEST_PROTOCOL))
    return study, False


def _table(headers, rows) -> str:
    out = "| " + " | ".join(headers) + " |\n|" + "---|" * len(headers) + "\n"
    return out + "".join("| " + " | ".join(str(c) for c in r) + " |\n" for r in rows)


def _g(v, fmt="{:.3g}") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else fmt.format(v)


def build(ctx, progress=None) -> Section:
    """The blocks section: Figure 2 as python-control blocks and the describing-function study.

    Parameters
    ----------
    ctx : ReportContext
        The configuration (files and the objects built from them).
    progress : callable(step: str, done: int, total: int), optional
        Called as the section's steps run (the library never prints).

    Returns
    -------
    Section
        The block diagram, the connection table, the limit-cycle rows and the example's figure.
    """
    from ..blocks import closed_loop, connection_rows, plot_diagram
    from ..model.summary import display_source
    from ..sim.scenario import prepare

    t0 = time.perf_counter()
    sc = ctx.scenario
    setup = prepare(sc, ctx.robot, nominal=ctx.nominal[sc.controller.nominal_b]
                    if sc.controller.nominal_b in ctx.nominal else None)
    loop = closed_loop(setup=setup, design="smc-ude")
    rows = connection_rows(loop)
    t_loop = time.perf_counter() - t0
    study, cached = cached_limit_cycle_study(setup, ctx.gains)
    t_study = time.perf_counter() - t0 - t_loop
    ex_ctrl, ex_joint = study.example()
    figures = {"diagram": plot_diagram(loop, title=f"{loop.name}: the paper's Figure 2 as python-control blocks "
                                                   f"(SMC + UDE; {loop.nstates} states)").figure,
               "describing_function": study.plot(ex_ctrl, ex_joint).figure}
    wall = time.perf_counter() - t0
    data = {"scenario": display_source(sc.source), "design": "smc-ude (Table 2)",
            "blocks": [{"name": s.name, "states": s.nstates, "inputs": s.ninputs, "outputs": s.noutputs,
                        "kind": type(s).__name__} for s in loop.syslist],
            "connections": [r.to_dict() for r in rows], "limit_cycles": study.to_dict(),
            "example": {"controller": ex_ctrl, "joint": ex_joint},
            "compute_s": {"loop": t_loop, "study": t_study, "study_cached": cached, "section": wall,
                          "study_cold": study.wall_s}}

    md = []
    md.append(f"The loop of the paper's Figure 2 as a `control.InterconnectedSystem` "
              f"(`udesmc.blocks.closed_loop`, scenario `{display_source(sc.source)}`, SMC + UDE of Table 2): "
              f"{len(loop.syslist)} blocks, {loop.nstates} states, joined by signal name. Each block is built from "
              "the definition the engine runs: the plant from the model's compiled forward dynamics (with Eq. 40), "
              "the law from `feedback_law` with the controller's own gains, Eq. (11) from its torque matrix, the "
              "observer and the UDE from their own matrices (`observer_matrices`, `ude_matrices`; together they are "
              "`estimator_matrices`). `udesmc blocks` prints the table below.\n")
    md.append(f"![block diagram]({figure_ref(NAME, 'diagram')})\n")
    md.append("## Connections\n")
    md.append(_table(["signal", "from", "to"], [[f"`{r.signal}`", f"`{r.source}`", f"`{r.destination}`"]
                                                for r in rows]))
    md.append("\n## Limit cycles at the torque limit: describing function against the nonlinear runs\n")
    md.append(f"Per joint, the loop as implemented (`udesmc.linear.describing`: decoupled plant theta'' = r b tau, "
              "observer + UDE, switching term linearised as k sgn(s) ~ eta0 s) is cut at the saturation "
              f"|tau| <= {study.limit:g} N m; python-control's `describing_function_response` with "
              "`saturation_nonlinearity` gives the amplitude a of the commanded torque and the frequency w where "
              "the Nyquist curve of L meets -1/N(a), and the sign of the growth rate on either side of a says "
              "whether the cycle is stable. r = 1 on the controllers' own decoupled model; on the full model r is "
              f"the mean of diag(H*^-1)_i / b_i of the true plant over the window. Measured: the runs of "
              f"`udesmc.sim.engine.run` (T_s = {sc.sample_time:g} s, estimators fed the {study.estimator_torque} "
              f"torque) over [{study.window[0]:g}, {study.window[1]:g}] s: half the peak-to-peak of tau_cmd and of "
              "e = theta - ref_pos, the frequency of the spectrum's peak of tau_cmd, and the fraction of samples "
              f"beyond the limit; a cycle counts as present from a fraction of {study.min_saturated_fraction:g}. "
              f"The prediction holds when both say none, or when the measured amplitude and frequency are within "
              f"{100 * study.tolerance:g} % of the predicted stable cycle (the deciding number is max |ratio - 1|, "
              "or the saturated fraction).\n")
    counts = data["limit_cycles"]["holds_count"]
    n_rows = {m: int(np.sum([r.model == m for r in study.rows])) for m in counts}
    md.append("Rows where the prediction holds: " + ", ".join(f"{m} model {counts[m]} of {n_rows[m]}"
                                                              for m in counts) + ".\n")
    head = ["model", "controller", "joint", "r", "predicted a (N m)", "predicted w (rad/s)", "predicted e (rad)",
            "measured a (N m)", "measured w (rad/s)", "measured e (rad)", "saturated", "a ratio", "w ratio",
            "verdict", "deciding number"]
    body = []
    for r in study.rows:
        p = r.predicted
        m = r.measured
        body.append([r.model, LABEL.get(r.controller, r.controller), r.joint, _g(r.r),
                     _g(None if p is None else p.amplitude), _g(None if p is None else p.frequency),
                     _g(None if p is None else p.error_amplitude),
                     _g(m.amplitude_tau), _g(m.frequency if m.present else None), _g(m.amplitude_error),
                     _g(m.saturated_fraction, "{:.2f}"), _g(r.amplitude_ratio), _g(r.frequency_ratio),
                     "holds" if r.holds else "does not hold", f"{r.decided_by} = {r.deciding_value:.3g}"])
    md.append(_table(head, body))
    md.append(f"\n![describing function]({figure_ref(NAME, 'describing_function')})\n")
    md.append(f"The figure shows {LABEL.get(ex_ctrl, ex_ctrl)}, joint {ex_joint}: Nyquist curve of L, the locus "
              "-1/N(a), the predicted cycles (filled: stable) and, where the run has a cycle, the measured one "
              "(x: -1/N at the measured amplitude; +: L at the measured frequency).\n")
    md.append(f"\nCompute: the loop and its table {t_loop:.2f} s; the study {t_study:.2f} s "
              f"({'from the cache' if cached else 'computed'}; computed it takes {study.wall_s['runs']:.1f} s of runs "
              f"and {study.wall_s['describing_function']:.1f} s of describing functions).\n")
    return Section(name=NAME, title="The loop as python-control blocks; limit cycles by the describing function",
                   markdown="\n".join(md), figures=figures, data=data)
