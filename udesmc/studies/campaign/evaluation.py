"""A campaign's runs evaluated: each run drawn and prepared, its designs batched through the closed loop, its rows."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...config.design import designs_from_gains
from ...errors import ConfigError
from ...model.robot import SpaceRobot
from ...sim.compiled import MAX_PLANTS
from ...sim.design import prepared, run_together
from ...sim.metrics import ratio_percent, rms, saturation_fraction
from ...sim.scenario import drawn_setup, prepare
from ...sim.verdict import ROW_MEASURES, judge_measures, reference_at, verdict_measures
from .spec import CampaignSpec, DESIGN_NAMES, _config, code_version

__all__ = ["evaluate_chunk", "build_designs", "run_row"]


def build_designs(designs, setup, gains, file_designs=None) -> dict:
    """A campaign's designs made ready for one run's set-up: ``{name: DesignRun}``.

    The paper's controllers by name ("smc", "pd-ude", "smc-ude", Tables 2-4) as the designs of the gains
    file with the scenario's structure (:func:`udesmc.config.design.designs_from_gains`: the set-up's
    nominal model, Eq. 9-10, its estimators' hold and feed); a design of a design file as
    ``udesmc simulate --design`` runs it (its own nominal model; torque allocation under the run's torque
    limit). Each one :func:`udesmc.sim.design.prepared`.

    Parameters
    ----------
    designs : sequence of str
        Names of :data:`DESIGN_NAMES` or of `file_designs`.
    setup : ScenarioSetup
        The run's prepared scenario: its nominal input (b_ii of Eq. 10, or H0^-1 for a coupled
        nominal model), its sample time (s), torque limit (N m) and its estimators' hold.
    gains : Gains
        The controllers' gains (Tables 2-4).
    file_designs : dict, optional
        ``{name: Design}`` of the campaign's design files.

    Returns
    -------
    dict
        ``{design name: DesignRun}`` in the order of `designs`.

    Raises
    ------
    ConfigError
        For a name that is not a design.
    """
    files = file_designs or {}
    bad = [d for d in designs if d not in DESIGN_NAMES and d not in files]
    if bad:
        raise ConfigError("", "design", bad[0], f"must be one of {', '.join(DESIGN_NAMES)} or a design file's")
    if any(d in DESIGN_NAMES and d not in files for d in designs):
        paper = {d.kind: dataclasses.replace(d, name=d.kind)
                 for d in designs_from_gains(gains, setup.scenario.structure)}
        files = {**paper, **files}
    return {d: prepared(files[d], setup) for d in designs}


class _Context:
    """A process's evaluation state for one spec: the nominal robot, the prepared base setup and the
    controllers per sample time (built once per worker process, reused by every chunk)."""

    def __init__(self, spec: CampaignSpec):
        mine = code_version()
        if mine != spec.version:
            raise ConfigError("<worker>", "version", mine, f"this process runs other code than the campaign's "
                                                            f"{spec.version}")
        self.cfg = _config(spec)
        self.robot = SpaceRobot(self.cfg.robot_params)
        self.setup = prepare(self.cfg.scenario, self.robot)
        self._designs: dict[tuple, dict] = {}
        # controllers that allocate torque know the run's torque limit: they are built per limit too
        self._per_limit = any(d.structure.torque == "allocate" for d in self.cfg.file_designs.values())
        self.designs(self.setup)               # the nominal sample time's controllers, built once here

    def run_setup(self, draw):
        """The ScenarioSetup of a drawn run: its scenario prepared on the nominal model, its true plant."""
        return drawn_setup(self.setup, draw)

    def designs(self, setup) -> dict:
        """``{name: DesignRun}`` of a drawn run: the controllers built once per sample time (and torque limit),
        each on `setup`'s plant with its design's nominal model (the nominal robot's: the same for every run)."""
        key = (setup.sample_time, setup.saturation if self._per_limit else None)
        if key not in self._designs:
            if len(self._designs) > 256:
                self._designs.clear()
            self._designs[key] = build_designs(self.cfg.spec.designs, setup, self.cfg.gains, self.cfg.file_designs)
        return {n: dataclasses.replace(r, setup=dataclasses.replace(setup, nominal=r.setup.nominal))
                for n, r in self._designs[key].items()}


_CONTEXTS: dict[str, _Context] = {}


def _context(spec: CampaignSpec) -> _Context:
    ctx = _CONTEXTS.get(spec.key)
    if ctx is None:
        _CONTEXTS.clear()
        ctx = _CONTEXTS[spec.key] = _Context(spec)
    return ctx


def run_row(result, setup, reference=None) -> dict:
    """The metrics of one run (a :class:`~udesmc.sim.results.TrackingResult`) as row columns.

    Per joint j: ``ratio_percent_j`` (Table 5, %), ``rms_j`` (rad), ``saturation_fraction_j``; then
    ``base_attitude_max`` (rad), ``diverged``, ``diverged_at`` (s, NaN if not), ``t_end`` (s), ``message``;
    then the one verdict rule's measures (:data:`udesmc.sim.verdict.ROW_MEASURES`) and its ``stable`` and
    ``smooth`` (:func:`udesmc.sim.verdict.judge_measures`). Over the samples the run reached (up to the divergence).

    Parameters
    ----------
    result : TrackingResult
        One design's run: its tracking errors (rad), commanded torques (N m), times (s), base
        attitude (rad) and divergence message (None when it did not diverge).
    setup : ScenarioSetup
        The run's setup: its torque limit (N m) and reference amplitudes (rad).
    reference : ndarray, optional
        :func:`udesmc.sim.verdict.reference_at` of the run, where the caller has it already.

    Returns
    -------
    dict
        ``{column: value}``; ``saturation_fraction_j`` is NaN when no torque was commanded,
        ``diverged_at`` is the last time reached (s) for a diverged run.
    """
    e = result.error
    K = e.shape[1]
    sat = (saturation_fraction(result.tau_cmd, setup.saturation) if len(result.tau_cmd)
           else np.full(K, np.nan))
    row = {}
    for stem, v in (("ratio_percent", ratio_percent(e, setup.scenario.reference.amplitude)), ("rms", rms(e)),
                    ("saturation_fraction", sat)):
        row.update({f"{stem}_{j + 1}": float(x) for j, x in enumerate(v)})
    t_end = float(result.t[-1])
    row.update(base_attitude_max=float(np.max(np.abs(result.base_attitude))), diverged=result.diverged is not None,
               diverged_at=t_end if result.diverged else math.nan, t_end=t_end, message=result.diverged or "")
    m = verdict_measures(result, reference)
    v = judge_measures(m)
    row.update({k: float(m[k]) for k in ROW_MEASURES})
    row.update(stable=bool(v.stable), smooth=bool(v.smooth))
    return row


def _run_one(ctx: _Context, i: int, design: str | None = None):
    """(draw, setup, {design: Study}) of run i, every design (or one) run on its own."""

    draw = ctx.cfg.draw(i)
    setup = ctx.run_setup(draw)
    runs = ctx.designs(setup)
    return draw, setup, {name: runs[name].run(keep_going=True) for name in ([design] if design else ctx.cfg.spec.designs)}


def _batch_key(setup) -> str:
    """What the runs of one compiled call share (:func:`udesmc.sim.engine.run` with ``plants``): the timing,
    references, bounds and estimator options."""
    sc = setup.scenario
    return repr((sc.sample_time, sc.substeps, sc.duration, sc.reference, sc.controller,
                 tuple(setup.bound_vector().tolist())))


def evaluate_chunk(spec: CampaignSpec, run_indices) -> list[dict]:
    """The rows of runs `run_indices`, every design, the runs batched through one closed loop.

    Each run is drawn (:meth:`~udesmc.config.dispersions.Dispersions.draw`) and prepared on the
    nominal model; then, per design, the runs that share their timing and references go through
    :func:`udesmc.sim.engine.run` together (``plants``: each run its own drawn plant, torque limit,
    load and Eq. 40 term; up to :data:`udesmc.sim.compiled.MAX_PLANTS` per compiled call;
    ``keep_going=True``: a diverged run is a row, not an error). A run's row is the one it has run alone.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (its code version must be this process's).
    run_indices : iterable of int
        The runs i to evaluate, each in [0, spec.runs).

    Returns
    -------
    list of dict
        One row per (run, design), runs in the given order, designs in the spec's order.
    """
    ctx = _context(spec)
    runs = []
    for i in run_indices:
        draw = ctx.cfg.draw(int(i))
        setup = ctx.run_setup(draw)
        runs.append((int(i), draw, setup, ctx.designs(setup)))
    results = {}
    for name in ctx.cfg.spec.designs:
        groups: dict[str, list] = {}
        for i, _, setup, ready in runs:
            groups.setdefault(_batch_key(setup), []).append((i, setup, ready[name]))
        for members in groups.values():
            for lo in range(0, len(members), MAX_PLANTS):
                part = members[lo:lo + MAX_PLANTS]
                study = run_together([r for _, _, r in part], setup=part[0][1], keep_going=True,
                                     plants=[s for _, s, _ in part])
                for (i, _, _), result in zip(part, study.results.values()):
                    results[(i, name)] = result

    rows = []
    for i, draw, setup, _ in runs:
        refs = {}                 # the reference torque of run i: one plant, so one per count of samples reached
        for name in ctx.cfg.spec.designs:
            r = results[(i, name)]
            ref = refs.get(len(r.tau))
            if ref is None:
                ref = refs[len(r.tau)] = reference_at(r)
            rows.append({"run": i, "design": name, "seed": spec.seed, **draw.inputs, **run_row(r, setup, ref)})
    return rows
