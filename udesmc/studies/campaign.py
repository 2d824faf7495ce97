"""Monte Carlo robustness campaigns: dispersed plants and scenarios, chunks of runs as Dask tasks.

A campaign is a :class:`CampaignSpec` (the dispersion file and the files it names, as text, the
designs, the seed K, the number of runs and the code version). Run i draws its plant and scenario
from ``SeedSequence(K, spawn_key=(i, ...))`` (:mod:`udesmc.config.dispersions`), so a row depends on
(spec, i, design) alone. :func:`run_campaign` splits the runs not yet in the store into chunks,
evaluates each chunk as one pure Dask task (:func:`evaluate_chunk`) on a ``distributed`` cluster
(a local one by default) and writes each finished chunk as one Parquet file, atomically, as it
arrives. :func:`rerun` reproduces one run with its trajectory; :func:`summary` computes success
rates, metric distributions, the worst runs and the rank correlation of each dispersed input with
the worst metric.

Store layout (the folder is a Parquet dataset: ``pandas.read_parquet(STORE)`` reads its rows, since
pyarrow's and Dask's dataset discovery skip names that begin with ``_`` or ``.`` and files that do not
end in ``.parquet``)::

    STORE/_campaign.json                      the spec (JSON), written once; a resume must match it
    STORE/chunks/runs-000000000-000000050.parquet   rows of runs [0, 50), every design, one file per chunk
    STORE/_writer.lock                        the one writer's lock (flock), naming its pid, host and start
    STORE/_quarantine/                        chunk files that failed their check, moved aside (never deleted)

One writer at a time (:meth:`CampaignStore.open` takes an exclusive ``flock`` on ``_writer.lock``;
the kernel releases it when its process ends, however it ends, so a killed writer leaves no stale
lock); readers take no lock. A store that another user can write is refused
(:func:`udesmc.util.others_can_write`). A chunk file is complete or absent (temporary file + ``os.replace``,
with Parquet page checksums); a chunk counts only once its rows are read in full and checked: the
runs and designs its name says, each once, in the campaign's schema, marked with its spec's key.
A file that fails is skipped with one warning by readers and moved into ``_quarantine/`` by the
writer, which computes its runs again. A store of the earlier layout (``campaign.json``) is read as
it is, and a writer renames its spec to ``_campaign.json``. One row per (run, design): ``run``,
``design``, ``seed``, the run's inputs (:func:`udesmc.config.dispersions.input_columns`), per joint
j ``ratio_percent_j`` (Table 5, %), ``rms_j`` (rad), ``saturation_fraction_j``, then
``base_attitude_max`` (rad), ``diverged``, ``diverged_at`` (s, NaN if not), ``t_end`` (s),
``message`` (the divergence message or ""), and the one verdict rule's measures
(:data:`udesmc.sim.verdict.ROW_MEASURES`) with its ``stable`` and ``smooth``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import time
import tomllib
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .._version import __version__
from ..config._reader import Table, file_error, read_toml
from ..config.dispersions import Dispersions, dispersions_from_text, input_columns, load_dispersions
from ..config.gains import DEFAULT_GAINS_FILE, parse_gains
from ..config.robot import DEFAULT_ROBOT_FILE, parse_robot
from ..config.scenario import DEFAULT_SCENARIO_FILE, parse_scenario
from ..errors import ConfigError
from ..util import PlotResult, ToDict, atomic_write_bytes, atomic_write_text, others_can_write, readable_scale

__all__ = ["CampaignSpec", "CampaignStore", "CampaignStoreWarning", "CampaignPack", "open_campaign", "pack", "verify", "CampaignCheck", "campaign_config", "CampaignRun", "CampaignSummary", "DesignSummary", "run_campaign",
           "evaluate_chunk", "build_designs", "local_cluster", "dask_client", "rerun", "summary", "read_rows", "run_row", "code_version",
           "dask_setup", "DESIGN_NAMES", "METRICS"]

SPEC_FILE = "_campaign.json"
#: The spec's name in stores of the earlier layout (read as they are; a writer renames it to SPEC_FILE).
OLD_SPEC_FILE = "campaign.json"
CHUNK_DIR = "chunks"
LOCK_FILE = "_writer.lock"
QUARANTINE_DIR = "_quarantine"
#: A chunk file larger than this plus this per row is not read (no chunk of the campaign's can be).
_CHUNK_MAX_BYTES = (1 << 20, 1 << 14)
_CHUNK_RE = re.compile(r"^runs-(\d{9})-(\d{9})\.parquet$")
FORMAT = 1
#: Designs a campaign can name today (the paper's controllers).
DESIGN_NAMES = ("smc", "pd-ude", "smc-ude")
#: Per-joint metrics of a row: column stem -> (label, unit).
METRICS = {"ratio_percent": ("Table 5 ratio 100 max|e|/A", "%"), "rms": ("RMS tracking error", "rad"),
           "saturation_fraction": ("fraction of samples in saturation", "1")}


# -- the spec ----------------------------------------------------------------------------------
def code_version() -> str:
    """``"<version>+<sha256 of the package's source and data files, 12 hex>"``: what computed the rows.

    The hash covers the path and bytes of every ``.py``, ``.c`` and ``.toml`` file of the installed
    package, so any edit of code or data gives another version.

    Returns
    -------
    str
        The package version, ``+``, and the first 12 hex digits of the hash.
    """
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.suffix in (".py", ".c", ".toml") and "__pycache__" not in p.parts:
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return f"{__version__}+{h.hexdigest()[:12]}"


def _file_text(path, default: str) -> tuple[str, str]:
    """(text, source) of a TOML file (None: the embedded default), checked to be valid TOML."""
    _, source = read_toml(path, default)
    return Path(source).read_bytes().decode("utf-8"), source


@dataclass(frozen=True)
class CampaignSpec(ToDict):
    """Everything that determines a campaign's rows.

    Attributes
    ----------
    dispersions, scenario, robot, gains : str
        The files' text (the store is self-contained: a rerun needs none of the files).
    designs : tuple of str
        The designs run on every drawn plant: names of :data:`DESIGN_NAMES` (the gains file's
        controllers) and the names of the designs of `design_file`.
    seed : int
        K of ``SeedSequence(K)``, >= 0.
    runs : int
        Number of runs (drawn plants and scenarios), >= 1.
    version : str
        :func:`code_version` of the code that computes the rows.
    design_file : str
        The designs given as design files, as one design file's text (:func:`udesmc.config.design.design_to_toml`;
        ``""``: none).
    sources : dict
        Where each file was read from (for messages only; not compared on resume).
    format : int
        Version of the store's layout (``FORMAT``); a store of another format is refused.
    """

    dispersions: str
    scenario: str
    robot: str
    gains: str
    designs: tuple[str, ...]
    seed: int
    runs: int
    version: str
    design_file: str = ""
    sources: dict = field(default_factory=dict, compare=False)
    format: int = FORMAT

    @classmethod
    def create(cls, dispersions=None, designs=("smc-ude",), seed: int = 0, runs: int = 100,
               sensors=None) -> "CampaignSpec":
        """A spec from a dispersion file (path, :class:`Dispersions` or None = the embedded default).

        The scenario, robot and gains files the dispersion file names (or the embedded defaults)
        are read as text, and every run's draw is checked
        (:meth:`~udesmc.config.dispersions.Dispersions.check`) before anything runs.

        Parameters
        ----------
        dispersions : str, Path, Dispersions or None
            The dispersion file, or one already loaded; None: ``udesmc/data/dispersions.toml``.
        designs : sequence of str
            The designs to run: names of :data:`DESIGN_NAMES`, or design files (paths; every design a
            file holds, e.g. the report's sound designs or a ``udesmc tune`` result), each name once.
        seed : int
            The campaign seed K >= 0.
        runs : int
            Number of runs >= 1.
        sensors : str, Path or SensorProfile, optional
            A joint-sensor profile (:func:`udesmc.config.sensors.load_sensor_profile`) that replaces the
            scenario's ``[sensors]`` table in the spec's scenario text; None: the scenario's own.

        Returns
        -------
        CampaignSpec
            With the files' text, their sources and the current :func:`code_version`.

        Raises
        ------
        ConfigError
            A bad file, an unknown design, a negative seed, fewer than one run, or a draw that
            breaks a relation between quantities (naming the run).
        """
        disp = dispersions if isinstance(dispersions, Dispersions) else load_dispersions(dispersions)
        from ..config.design import design_to_toml, load_designs
        from ..model.summary import display_source

        given = tuple(str(d) for d in designs)
        if not given:
            raise ConfigError("", "design", given, "name at least one design")
        names, files = [], []
        for d in given:
            if d in DESIGN_NAMES:
                names.append(d)
            elif d.endswith(".toml") or Path(d).exists():
                for x in load_designs(d):
                    files.append(x)
                    names.append(x.name)
            else:
                raise ConfigError("", "design", d, f"must be one of {', '.join(DESIGN_NAMES)} or a design file")
        designs = tuple(names)
        if len(set(designs)) != len(designs):
            raise ConfigError("", "design", list(designs), "names a design twice")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigError("", "seed", seed, "must be an integer >= 0")
        if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
            raise ConfigError("", "runs", runs, "must be an integer >= 1")
        texts, sources = {}, {"dispersions": display_source(disp.source)}
        if files:
            sources["design_file"] = ", ".join(sorted({display_source(x.source) for x in files}))
        for key, default in (("scenario", DEFAULT_SCENARIO_FILE), ("robot", DEFAULT_ROBOT_FILE),
                             ("gains", DEFAULT_GAINS_FILE)):
            texts[key], sources[key] = _file_text(getattr(disp, key), default)
            sources[key] = display_source(sources[key])      # the package's files by their place in it
        if sensors is not None:
            from ..config.scenario import scenario_to_toml
            from ..config.sensors import load_sensor_profile

            profile = load_sensor_profile(sensors)
            sc = parse_scenario(tomllib.loads(texts["scenario"]), sources["scenario"])
            texts["scenario"] = scenario_to_toml(profile.apply(sc))
            sources["scenario"] += f" (joint angles measured by {profile.name})"
        spec = cls(dispersions=disp.text, designs=designs, seed=int(seed), runs=int(runs), version=code_version(),
                   design_file=design_to_toml(files) if files else "", sources=sources, **texts)
        cfg = _config(spec)
        for i in range(spec.runs):
            cfg.dispersions.check(cfg.draw(i))
        return spec

    @property
    def key(self) -> str:
        """A hash of everything compared on resume but the number of runs (names the Dask tasks and marks the
        chunk files): run i's row does not depend on how many runs the campaign has, so a campaign can grow."""
        d = self.to_dict()
        d.pop("sources")
        d.pop("runs")
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, d: dict, source: str = "<memory>") -> "CampaignSpec":
        """The spec of a :meth:`to_dict` document (a store's ``campaign.json``), validated.

        Parameters
        ----------
        d : dict
            The document.
        source : str
            What it was read from, named in errors.

        Returns
        -------
        CampaignSpec

        Raises
        ------
        ConfigError
            Naming `source`, the key and the value: another store format, a missing or mistyped
            field, an empty design list, a negative seed, fewer than one run, an unknown key.
        """
        t = Table(d, source)
        fmt = t.integer("format")
        if fmt != FORMAT:
            raise t.error("format", fmt, f"this udesmc reads campaign stores of format {FORMAT}")
        designs = t.data.get("designs")
        if not isinstance(designs, list) or not designs or not all(isinstance(x, str) for x in designs):
            raise t.error("designs", designs, "expected a non-empty list of design names")
        out = cls(dispersions=t.string("dispersions"), scenario=t.string("scenario"), robot=t.string("robot"),
                  gains=t.string("gains"), designs=tuple(designs), seed=t.integer("seed", ge=0),
                  runs=t.integer("runs", ge=1), version=t.string("version"),
                  design_file=t.string("design_file", default=""), sources=t.table("sources").data)
        t._used.add("designs")
        t.done()
        return out

    def differences(self, other: "CampaignSpec") -> list[str]:
        """What differs from `other`, one phrase per field.

        The fields compared on resume: the four files' content, the designs, the seed and the code
        version (not `sources`); and the number of runs, which may grow (the new runs are added) but
        not shrink. `self` is read as the stored spec, `other` as the one asked for now.

        Parameters
        ----------
        other : CampaignSpec
            The spec to compare with.

        Returns
        -------
        list of str
            One phrase per differing field (empty: the same campaign).
        """
        out = []
        for f in ("dispersions", "scenario", "robot", "gains"):
            if getattr(self, f) != getattr(other, f):
                out.append(f"the {f} file's content ({other.sources.get(f, '?')} now, "
                           f"{self.sources.get(f, '?')} in the store)")
        if self.design_file != other.design_file:
            out.append("the design files' content")
        for f in ("designs", "seed", "version"):
            a, b = getattr(self, f), getattr(other, f)
            if a != b:
                shown = (lambda v: ",".join(v)) if f == "designs" else str
                out.append(f"{'code version' if f == 'version' else f} = {shown(b)} (the store has {shown(a)})")
        if other.runs < self.runs:
            out.append(f"runs = {other.runs} (the store has {self.runs}; a campaign can grow, not shrink)")
        return out


@dataclass(frozen=True)
class _Config:
    """The spec's files parsed (config layer only: enough to draw and check runs)."""

    spec: CampaignSpec
    dispersions: Dispersions
    scenario: object
    robot_params: object
    plant: object
    gains: object
    file_designs: dict = field(default_factory=dict)

    def draw(self, i: int):
        return self.dispersions.draw(i, self.spec.seed, self.plant, self.scenario)


def _parse(text: str, source: str, parse):
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise file_error(source, f"not valid TOML: {exc}") from None
    return parse(data, source)


def campaign_config(spec: CampaignSpec):
    """A spec's files parsed: ``robot_params``, ``scenario``, ``gains``, ``dispersions``, ``plant``, ``file_designs``.

    Parameters
    ----------
    spec : CampaignSpec

    Returns
    -------
    object
        The parsed configuration (attributes as named above).

    Raises
    ------
    ConfigError
        If a file of the spec does not parse (naming it).
    """
    return _config(spec)


def _config(spec: CampaignSpec) -> _Config:
    src = spec.sources
    disp = dispersions_from_text(spec.dispersions, src.get("dispersions", "<dispersions>"))
    scenario = disp.base_scenario(_parse(spec.scenario, src.get("scenario", "<scenario>"), parse_scenario))
    params = _parse(spec.robot, src.get("robot", "<robot>"), parse_robot)
    gains = _parse(spec.gains, src.get("gains", "<gains>"), parse_gains)
    from ..sim.scenario import scaled_params

    plant = scaled_params(params, scenario)           # what the draws disperse; the payload comes after
    if scenario.n_joints != params.n_joints:
        raise ConfigError(src.get("scenario", "<scenario>"), "n_joints", scenario.n_joints,
                          f"the robot has {params.n_joints} joints")
    named = [d for d in spec.designs if d in DESIGN_NAMES]
    if named and gains.n_joints != params.n_joints:          # only the gains file's designs read it
        raise ConfigError(src.get("gains", "<gains>"), "n_joints", gains.n_joints,
                          f"the robot has {params.n_joints} joints, so the gains file's designs "
                          f"({', '.join(named)}) cannot run on it; give design files instead")
    files = {}
    if spec.design_file:
        from ..config.design import parse_designs

        parsed = _parse(spec.design_file, src.get("design_file", "<design file>"),
                        lambda data, source: parse_designs(data, source, params.n_joints))
        files = {d.name: d for d in parsed}
    return _Config(spec, disp, scenario, params, plant, gains, files)


# -- evaluation ---------------------------------------------------------------------------------
def build_designs(designs, setup, gains, file_designs=None) -> dict:
    """The controllers of a campaign's designs for one run's set-up: ``{name: controller}``.

    The paper's controllers by name ("smc", "pd-ude", "smc-ude", Tables 2-4), built from the set-up's
    nominal model (Eq. 9-10) and sample time; a design of a design file as ``udesmc simulate --design``
    builds it (its own nominal model; torque allocation under the run's torque limit). The one place
    that turns a campaign's designs into controllers.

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
        ``{design name: controller}`` in the order of `designs`.

    Raises
    ------
    ConfigError
        For a name that is not a design.
    """
    from ..sim.design import build_controller, design_setup
    from ..sim.engine import paper_controllers

    files = file_designs or {}
    bad = [d for d in designs if d not in DESIGN_NAMES and d not in files]
    if bad:
        raise ConfigError("", "design", bad[0], f"must be one of {', '.join(DESIGN_NAMES)} or a design file's")
    named = [d for d in designs if d in DESIGN_NAMES]
    out = dict(zip(named, paper_controllers(gains, setup.nominal_input, setup.sample_time, tuple(named),
                                            setup.scenario.controller.estimator_hold))) if named else {}
    for d in designs:
        if d in files:
            out[d] = build_controller(files[d], design_setup(files[d], setup))
    return {d: out[d] for d in designs}


def _run_options(ctx, name: str) -> dict:
    """What a design's runs take from its structure (a design file's); the scenario's for the paper's."""
    d = ctx.cfg.file_designs.get(name)
    return {} if d is None else {"estimator_torque": d.structure.estimator_torque,
                                 "anti_windup": d.structure.anti_windup}


class _Context:
    """A process's evaluation state for one spec: the nominal robot, the prepared base setup and the
    controllers per sample time (built once per worker process, reused by every chunk)."""

    def __init__(self, spec: CampaignSpec):
        from ..model.robot import SpaceRobot
        from ..sim.scenario import prepare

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
        from ..sim.scenario import prepare

        from ..sim.scenario import with_payload

        s = prepare(draw.scenario, self.robot, nominal=self.setup.nominal)
        return replace(s, true_robot=self.robot.with_params(with_payload(draw.params, draw.scenario)))

    def designs(self, setup) -> dict:
        key = (setup.sample_time, setup.saturation if self._per_limit else None)
        if key not in self._designs:
            if len(self._designs) > 256:
                self._designs.clear()
            self._designs[key] = build_designs(self.cfg.spec.designs, setup, self.cfg.gains, self.cfg.file_designs)
        return self._designs[key]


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
    from ..sim.metrics import ratio_percent, rms, saturation_fraction
    from ..sim.verdict import ROW_MEASURES, judge_measures, verdict_measures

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
    """(draw, setup, {design: TrackingResult}) of run i, every design (or one) run on its own."""
    from ..sim.engine import run

    draw = ctx.cfg.draw(i)
    setup = ctx.run_setup(draw)
    ctrls = ctx.designs(setup)
    out = {}
    for name in ([design] if design else ctx.cfg.spec.designs):
        study = run(setup, [ctrls[name]], keep_going=True, **_run_options(ctx, name))
        out[name] = study
    return draw, setup, out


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
    from ..sim.compiled import MAX_PLANTS
    from ..sim.engine import run

    ctx = _context(spec)
    runs = []
    for i in run_indices:
        draw = ctx.cfg.draw(int(i))
        setup = ctx.run_setup(draw)
        runs.append((int(i), draw, setup, ctx.designs(setup)))
    results = {}
    for name in ctx.cfg.spec.designs:
        groups: dict[str, list] = {}
        for i, _, setup, ctrls in runs:
            groups.setdefault(_batch_key(setup), []).append((i, setup, ctrls[name]))
        for members in groups.values():
            for lo in range(0, len(members), MAX_PLANTS):
                part = members[lo:lo + MAX_PLANTS]
                study = run(part[0][1], [c for _, _, c in part], keep_going=True, plants=[s for _, s, _ in part],
                            **_run_options(ctx, name))
                for (i, _, _), result in zip(part, study.results.values()):
                    results[(i, name)] = result
    from ..sim.verdict import reference_at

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


def _verdict_columns() -> tuple[str, ...]:
    """The columns of the one verdict rule (rows of older code, e.g. an older pack, lack them)."""
    from ..sim.verdict import ROW_MEASURES

    return tuple(ROW_MEASURES) + ("stable", "smooth")


def _columns(spec: CampaignSpec) -> list[tuple[str, str]]:
    cfg_struct = _config(spec).robot_params.structure
    K = sum(cfg_struct)
    cols = [("run", "int64"), ("design", "string"), ("seed", "int64")]
    cols += [(c, "float64") for c in input_columns(cfg_struct)]
    cols += [(f"{stem}_{j + 1}", "float64") for stem in METRICS for j in range(K)]
    cols += [("base_attitude_max", "float64"), ("diverged", "bool"), ("diverged_at", "float64"),
             ("t_end", "float64"), ("message", "string")]
    cols += [(k, "bool" if k in ("stable", "smooth") else "float64") for k in _verdict_columns()]
    return cols


def _schema(spec: CampaignSpec):
    import pyarrow as pa

    types = {"int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_(), "string": pa.string()}
    return pa.schema([(n, types[t]) for n, t in _columns(spec)], metadata={b"udesmc.spec": spec.key.encode()})


def _chunk_task(spec_dict: dict, lo: int, hi: int):
    """One Dask task: the rows of runs [lo, hi) as a pyarrow Table (pure: same inputs, same table)."""
    import pyarrow as pa

    spec = CampaignSpec.from_dict(spec_dict)
    t0, c0 = time.perf_counter(), time.process_time()
    rows = evaluate_chunk(spec, range(lo, hi))
    schema = _schema(spec)
    table = pa.Table.from_pylist(rows, schema=schema)
    meta = dict(schema.metadata)
    meta[b"udesmc.wall_s"] = repr(time.perf_counter() - t0).encode()
    meta[b"udesmc.cpu_s"] = repr(time.process_time() - c0).encode()
    meta[b"udesmc.pid"] = str(os.getpid()).encode()
    return table.replace_schema_metadata(meta)


# -- the store ----------------------------------------------------------------------------------
class CampaignStoreWarning(UserWarning):
    """A file of a campaign store's chunk folder failed its check: skipped by readers, moved aside by the writer."""


def _cut(text: str, n: int = 160) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[:n - 3] + "..."


def _stat_key(p: Path):
    st = p.stat()
    return st.st_ino, st.st_size, st.st_mtime_ns


class CampaignStore:
    """A campaign's folder: ``_campaign.json`` (the spec) and ``chunks/runs-LO-HI.parquet`` (rows of runs [LO, HI)).

    The folder is a Parquet dataset of the rows (``pandas.read_parquet(STORE)``). One process writes
    it at a time (:meth:`open`, an exclusive lock); any number read it without a lock, and every
    chunk they count has been read in full and checked (:meth:`chunks`).

    Parameters
    ----------
    root : str or Path
        The campaign folder (nothing is created or read until a method needs it).
    """

    def __init__(self, root):
        self.root = Path(root)
        self.chunk_dir = self.root / CHUNK_DIR
        self.quarantine_dir = self.root / QUARANTINE_DIR
        self.lock_path = self.root / LOCK_FILE
        self._lock_fd = None
        self._checked: dict[str, tuple] = {}        # file name -> (stat key, (lo, hi, table) or reason)
        self._warned: set = set()

    @property
    def spec_path(self) -> Path:
        """``_campaign.json``, or ``campaign.json`` in a store of the earlier layout that holds only that."""
        new, old = self.root / SPEC_FILE, self.root / OLD_SPEC_FILE
        return old if not new.is_file() and old.is_file() else new

    def spec(self) -> CampaignSpec:
        """The stored spec.

        Returns
        -------
        CampaignSpec
            Read from ``_campaign.json`` (``campaign.json`` in a store of the earlier layout).

        Raises
        ------
        ConfigError
            If the folder holds no campaign, its spec file is unreadable, or another user can write the
            folder, its chunk folder or its spec (naming the path and the permission).
        """
        path = self.spec_path
        if not path.is_file():
            raise ConfigError(str(self.root), SPEC_FILE, None, "no campaign in this folder (run `udesmc campaign run`)")
        self._refuse_shared()
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise file_error(str(path), f"not a campaign spec ({_cut(exc)})") from None
        if not isinstance(d, dict):
            raise file_error(str(path), "not a campaign spec (not a JSON object)")
        return CampaignSpec.from_dict(d, str(path))

    def _refuse_shared(self) -> None:
        """Refuse a store that another user can write (the folder, its chunk folder, its spec): they could plant
        or change its rows, which every check here would take for the campaign's."""
        for p in (self.root, self.chunk_dir, self.spec_path):
            why = others_can_write(p) if p.exists() else None
            if why:
                raise ConfigError(str(p), "permissions", None, f"{why}: another user could change the campaign's "
                                  "rows; take their write access away (chmod go-w) or copy the store")

    # -- the one writer
    def _foreign(self) -> str:
        """Names in the folder that a store does not hold, shown ("": none; a store starts only in an empty folder
        or its own)."""
        ours = {SPEC_FILE, OLD_SPEC_FILE, CHUNK_DIR, LOCK_FILE, QUARANTINE_DIR}
        names = sorted(p.name for p in self.root.iterdir()
                       if p.name not in ours and not (p.name.startswith(f".{SPEC_FILE}.") and p.name.endswith(".tmp")))
        return ", ".join(_cut(n, 40) for n in names[:3]) + (", ..." if len(names) > 3 else "")

    def _not_a_store(self, foreign: str) -> ConfigError:
        return ConfigError(str(self.root), "<store>", None, f"folder exists, is not empty and holds no campaign "
                                                            f"({foreign}); give a new or empty folder")

    def _holder(self, fd: int) -> str:
        """Who holds the lock, as its lock file says (it may be writing it this moment: read again briefly)."""
        for _ in range(20):
            try:
                d = json.loads(os.pread(fd, 4096, 0).decode("utf-8"))
                return f"pid {int(d['pid'])} on host {_cut(d['host'], 64)} since {_cut(d['started'], 32)}"
            except (ValueError, KeyError, TypeError, OSError):
                time.sleep(0.05)
        return "a process that has not written its name into the lock file"

    def _acquire(self) -> None:
        import fcntl
        import socket

        try:
            self.root.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise ConfigError(str(self.root), LOCK_FILE, None, f"cannot open the store's lock file to write the "
                              f"store ({exc.strerror or exc})") from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ConfigError(str(self.root), "writer", None,
                                  f"another campaign run writes this store ({self._holder(fd)}, lock file "
                                  f"{LOCK_FILE}); wait for it to end or use another --store") from None
            me = {"pid": os.getpid(), "host": socket.gethostname(),
                  "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            data = (json.dumps(me) + "\n").encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)
        except BaseException:
            os.close(fd)
            raise
        self._lock_fd = fd

    def close(self) -> None:
        """Release the writer's lock (:meth:`open`); nothing happens when this object does not hold it."""
        if self._lock_fd is not None:
            fd, self._lock_fd = self._lock_fd, None
            os.close(fd)                    # closing the last descriptor releases the flock

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def open(self, spec: CampaignSpec) -> "CampaignStore":
        """Become the store's one writer, then start it with `spec` or check that it holds the same campaign.

        The lock is an exclusive ``fcntl.flock`` on ``_writer.lock``, taken without waiting and held
        until :meth:`close` (``with store.open(spec): ...``). ``flock`` because the kernel releases it
        when the process ends, however it ends (``kill -9`` included), so no stale lock is ever left
        to judge; and because it belongs to the open file, not to the process as POSIX record locks
        do (which any other ``close`` of the same file in the process would release). The holder
        writes its pid, host and start time into the file, which a refused writer names. Under the
        lock: a new store gets ``_campaign.json`` written atomically; a store of the earlier layout
        gets its ``campaign.json`` renamed so; a campaign asked for with more runs than the store's gets
        the spec rewritten (the runs it holds stay valid); chunk files that fail their check are
        moved into ``_quarantine/`` (one warning each) and the temporary files of killed writers removed.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign to run into this store.

        Returns
        -------
        CampaignStore
            This store, holding the lock (a context manager that releases it).

        Raises
        ------
        ConfigError
            When another process writes the store (naming its pid, host and start time), naming what
            differs when the store holds another campaign, when the folder exists, is not empty
            and holds no campaign (nothing is created in it then), or when another user can write
            it (naming the path and the permission).
        """
        if self.root.exists() and not self.root.is_dir():
            raise ConfigError("", "--store", str(self.root), "is a file, not a folder")
        if self.root.is_dir() and not self.spec_path.is_file() and self._foreign():
            raise self._not_a_store(self._foreign())           # before the lock: nothing is created in it
        if self.root.is_dir():
            self._refuse_shared()
        if self._lock_fd is None:
            self._acquire()
        try:
            self._start(spec)
        except BaseException:
            self.close()
            raise
        return self

    def _start(self, spec: CampaignSpec) -> None:
        self._refuse_shared()                  # a folder this call made too (under a umask that lets others write)
        for d in (self.chunk_dir, self.quarantine_dir):
            if d.exists() and not d.is_dir():
                raise ConfigError(str(self.root), d.name, None, "is a file where the store keeps a folder")
        text = json.dumps(spec.to_dict(), indent=1, sort_keys=True) + "\n"
        new = self.root / SPEC_FILE
        if self.spec_path.is_file():
            old = self.spec()
            diff = old.differences(spec)
            if diff:
                raise ConfigError(str(self.spec_path), "campaign", None,
                                  "this store holds another campaign; it differs in " + "; ".join(diff)
                                  + ". Use another --store or the same settings")
            if self.spec_path != new:              # the earlier layout: the spec gets the name datasets skip
                os.replace(self.spec_path, new)
            if spec.runs > old.runs:           # the campaign grows: its spec says so before any new chunk lands
                atomic_write_text(new, text)
        else:
            foreign = self._foreign()
            if foreign:
                raise self._not_a_store(foreign)
            atomic_write_text(new, text)
        for p in list(self.root.glob(f".{SPEC_FILE}.*.tmp")) + list(self.chunk_dir.glob(".runs-*.tmp")):
            p.unlink(missing_ok=True)          # a killed writer's partial files (under the lock: never a live one's)
        self._scan(spec, move=True)

    # -- the chunks, checked
    def _check(self, p: Path, spec: CampaignSpec, schema):
        """(lo, hi, table) of a chunk file whose rows are the ones its name says, else the reason it is not."""
        import pyarrow.parquet as pq

        m = _CHUNK_RE.match(p.name)
        if not m:
            return "not a chunk file's name"
        if not p.is_file():
            return "not a regular file"
        lo, hi = int(m.group(1)), int(m.group(2))
        if not 0 <= lo < hi <= spec.runs:
            return f"names runs outside the campaign's [0, {spec.runs})"
        n = (hi - lo) * len(spec.designs)
        if p.stat().st_size > _CHUNK_MAX_BYTES[0] + n * _CHUNK_MAX_BYTES[1]:
            return f"{p.stat().st_size} bytes, more than the {n} row(s) of runs [{lo}, {hi}) can take"
        try:
            table = pq.ParquetFile(p, page_checksum_verification=True).read()
        except Exception as exc:   # anything the reader meets in an untrusted file: the chunk is not one
            return f"not readable Parquet ({type(exc).__name__}: {_cut(exc, 120)})"
        if (table.schema.metadata or {}).get(b"udesmc.spec") != spec.key.encode():
            return "not marked with this campaign's spec key"
        if not table.schema.remove_metadata().equals(schema.remove_metadata()):
            return "its columns are not the campaign's"
        if table.num_rows != n:
            return f"{table.num_rows} rows, not the {n} of runs [{lo}, {hi}) x {len(spec.designs)} design(s)"
        runs, designs = table.column("run").to_pylist(), table.column("design").to_pylist()
        want = [(i, d) for i in range(lo, hi) for d in spec.designs]
        if list(zip(runs, designs)) != want:
            bad = next(k for k, (a, b) in enumerate(zip(zip(runs, designs), want)) if a != b)
            return (f"row {bad} is run {runs[bad]} of {designs[bad]!r}, not run {want[bad][0]} of {want[bad][1]!r} "
                    f"(its rows are not runs [{lo}, {hi}) each once, as its name says)")
        if set(table.column("seed").to_pylist()) != {spec.seed}:
            return f"its seed column is not the campaign's seed {spec.seed}"
        return lo, hi, table

    def _scan(self, spec: CampaignSpec, move: bool = False) -> dict:
        """``{(lo, hi): (path, table)}`` of the chunks that pass :meth:`_check` and overlap no earlier one; the others
        warned about once (and, with `move`, by the writer only, moved into ``_quarantine/``)."""
        out = {}
        if not self.chunk_dir.is_dir():
            return out
        schema = _schema(spec)
        covered = np.zeros(spec.runs, dtype=bool)
        for p in sorted(self.chunk_dir.iterdir()):
            if p.name.startswith("."):
                continue                           # a writer's temporary file (skipped by datasets too)
            try:
                key = (*_stat_key(p), spec.key, spec.runs)      # a result holds for this file under this spec
                seen = self._checked.get(p.name)
                res = seen[1] if seen is not None and seen[0] == key else self._check(p, spec, schema)
            except FileNotFoundError:              # moved aside by the writer meanwhile
                continue
            self._checked[p.name] = (key, res)
            if not isinstance(res, str):
                lo, hi, table = res
                if covered[lo:hi].any():
                    res = "holds runs another chunk file holds"
                else:
                    covered[lo:hi] = True
                    out[(lo, hi)] = (p, table)
                    continue
            if move:
                self._quarantine(p, res)
            elif (p.name, key) not in self._warned:
                self._warned.add((p.name, key))
                warnings.warn(f"campaign store {self.root}: chunk file {p.name} ignored: {res} (`udesmc campaign run` "
                              f"moves it into {QUARANTINE_DIR}/ and computes its runs again)", CampaignStoreWarning,
                              stacklevel=3)
        return out

    def _quarantine(self, p: Path, reason: str) -> None:
        self.quarantine_dir.mkdir(exist_ok=True)
        k, dest = 0, self.quarantine_dir / f"{p.name}.bad"
        while dest.exists():
            k += 1
            dest = self.quarantine_dir / f"{p.name}.{k}.bad"
        os.replace(p, dest)                 # the name no longer ends in .parquet: no reader takes it for a chunk
        self._checked.pop(p.name, None)
        warnings.warn(f"campaign store {self.root}: chunk file {p.name} moved to {QUARANTINE_DIR}/{dest.name}: "
                      f"{reason}; its runs are computed again", CampaignStoreWarning, stacklevel=4)

    def chunks(self, spec: CampaignSpec) -> dict[tuple[int, int], Path]:
        """The complete chunk files of `spec`: ``{(lo, hi): path}``; any other file is skipped with one warning.

        A chunk file counts when its name is ``runs-LO-HI.parquet`` with 0 <= LO < HI <= runs and its
        rows, read in full (page checksums verified), are runs LO..HI-1 each once with every design
        in the spec's order, in the campaign's schema, with its seed, marked with `spec`'s key, and
        it holds no run that an earlier file (by name) holds. A file read once is not read again
        while it is unchanged.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign the files must belong to.

        Returns
        -------
        dict
            ``{(lo, hi): Path}`` sorted by file name (empty when there is no chunk folder).

        Warns
        -----
        CampaignStoreWarning
            Once per failing file, naming it and why it fails.
        """
        return {k: p for k, (p, _) in self._scan(spec).items()}

    def done(self, spec: CampaignSpec) -> np.ndarray:
        """Boolean (runs,): runs held by a complete chunk.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign.

        Returns
        -------
        ndarray of bool (spec.runs,)
            True where run i is in a complete chunk (:meth:`chunks`).
        """
        mask = np.zeros(spec.runs, dtype=bool)
        for lo, hi in self.chunks(spec):
            mask[lo:hi] = True
        return mask

    def columns(self) -> dict:
        """Every row's columns (:func:`read_rows`), sorted by run then design: ``{column: ndarray}``.

        Returns
        -------
        dict
            The campaign's columns (its schema, :func:`run_row`).
        """
        table = read_rows(self)
        return {n: table.column(n).to_numpy(zero_copy_only=False) for n in table.column_names}

    def write(self, lo: int, hi: int, table) -> Path:
        """Write the rows of runs [lo, hi) atomically.

        Parameters
        ----------
        lo, hi : int
            The runs [lo, hi) the rows belong to (they name the file).
        table : pyarrow.Table
            Their rows, every design (written zstd-compressed with page checksums and its schema's metadata).

        Returns
        -------
        Path
            The chunk file written, ``chunks/runs-LO-HI.parquet``.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        sink = pa.BufferOutputStream()
        pq.write_table(table, sink, compression="zstd", write_page_checksum=True)
        path = self.chunk_dir / f"runs-{lo:09d}-{hi:09d}.parquet"
        atomic_write_bytes(path, sink.getvalue().to_pybytes())
        return path


def read_rows(store):
    """All rows of a store as one pyarrow Table, sorted by run then design (the spec's order), each once.

    Parameters
    ----------
    store : str, Path or CampaignStore
        The campaign folder.

    Returns
    -------
    pyarrow.Table
        The rows of the complete chunks (:meth:`CampaignStore.chunks`; a failing file is skipped with
        one warning), in the campaign's schema; empty with that schema when no chunk is stored.

    Raises
    ------
    ConfigError
        If the folder holds no campaign (:meth:`CampaignStore.spec`).
    """
    import pyarrow as pa

    st = store if isinstance(store, CampaignStore) else CampaignStore(store)
    spec = st.spec()
    schema = _schema(spec)
    tables = [t.replace_schema_metadata(schema.metadata) for _, (_, t) in sorted(st._scan(spec).items())]
    if not tables:
        return schema.empty_table()
    return pa.concat_tables(tables)        # files in run order, each run's designs in the spec's order


#: A campaign pack's file suffix, and the array that holds its spec.
PACK_SUFFIX = ".npz"
_PACK_SPEC = "udesmc_campaign_spec"


class CampaignPack:
    """A finished campaign in one file: its spec and every row (:func:`pack`), read with numpy alone.

    :func:`summary`, :func:`rerun` and the report's campaign section read a pack as they read a
    store (:func:`open_campaign`), so a campaign's outcome can be kept, shipped and reported without
    the campaign extra (pyarrow). The package ships one for its embedded configuration
    (``udesmc/data/campaign/``).

    Parameters
    ----------
    path : str or Path
        The ``.npz`` file (read when a method needs it).
    """

    def __init__(self, path):
        self.root = Path(path)
        self.spec_path = self.root
        self._arrays = self._spec = self._columns = None        # read once: a pack does not change

    def _load(self) -> dict:
        if self._arrays is None:
            import zipfile

            if not self.root.is_file():
                raise file_error(str(self.root), "no such campaign pack")
            if not zipfile.is_zipfile(self.root):
                raise file_error(str(self.root), "not a campaign pack (not a .npz archive: `udesmc campaign pack` "
                                                 "writes one)")
            try:
                with np.load(self.root, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files}
            except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
                raise file_error(str(self.root), f"not a campaign pack ({exc})") from None
            if _PACK_SPEC not in arrays:
                raise file_error(str(self.root), f"not a campaign pack (no {_PACK_SPEC!r} in it)")
            self._arrays = arrays
        return self._arrays

    def spec(self) -> CampaignSpec:
        """The packed spec.

        Returns
        -------
        CampaignSpec

        Raises
        ------
        ConfigError
            If the file is not a campaign pack or its spec is malformed (naming the file).
        """
        if self._spec is None:
            try:
                d = json.loads(str(self._load()[_PACK_SPEC]))
            except json.JSONDecodeError as exc:
                raise file_error(str(self.root), f"its spec is not JSON ({exc})") from None
            self._spec = CampaignSpec.from_dict(d, str(self.root))
        return self._spec

    def columns(self) -> dict:
        """Every row's columns, sorted by run then design: ``{column: ndarray}``.

        Returns
        -------
        dict
            The campaign's columns (its schema, :func:`run_row`), strings as numpy unicode arrays.

        Raises
        ------
        ConfigError
            If a column of the campaign's schema is missing, or the columns differ in length.
        """
        if self._columns is None:
            arrays, out = self._load(), {}
            for name, _ in _columns(self.spec()):
                if name not in arrays:
                    if name in _verdict_columns():
                        continue                   # a pack of older code: its rows predate the verdict rule
                    raise ConfigError(str(self.root), name, None, "the pack lacks this column of its campaign")
                out[name] = arrays[name]
            if len({len(v) for v in out.values()}) > 1:
                raise ConfigError(str(self.root), "columns", None, "the pack's columns differ in length")
            self._columns = out
        return self._columns

    def done(self, spec: CampaignSpec) -> np.ndarray:
        """Boolean (runs,): the runs the pack holds.

        Parameters
        ----------
        spec : CampaignSpec
            The campaign (:meth:`spec`).

        Returns
        -------
        ndarray of bool (spec.runs,)
        """
        mask = np.zeros(spec.runs, dtype=bool)
        mask[np.asarray(self.columns()["run"], dtype=int)] = True
        return mask


def open_campaign(path):
    """A campaign by its path: a pack (a ``.npz`` file, :class:`CampaignPack`) or a store folder (:class:`CampaignStore`).

    Parameters
    ----------
    path : str, Path, CampaignStore or CampaignPack
        An object already opened is returned as it is.

    Returns
    -------
    CampaignStore or CampaignPack
    """
    if isinstance(path, (CampaignStore, CampaignPack)):
        return path
    p = Path(path)
    return CampaignPack(p) if p.suffix == PACK_SUFFIX and not p.is_dir() else CampaignStore(p)


def pack(store, path) -> Path:
    """Write a finished campaign's spec and rows into one file (atomically): a :class:`CampaignPack`.

    Parameters
    ----------
    store : str, Path or CampaignStore
        The campaign folder; every run must be present.
    path : str or Path
        The pack to write; must end in ``.npz``.

    Returns
    -------
    Path
        `path`.

    Raises
    ------
    ConfigError
        If `path` does not end in ``.npz``, the folder holds no campaign, or runs are missing.
    """
    import io

    out = Path(path)
    if out.suffix != PACK_SUFFIX:
        raise ConfigError("", "--out", str(path), f"a campaign pack's name ends in {PACK_SUFFIX}")
    st = store if isinstance(store, CampaignStore) else CampaignStore(store)
    spec = st.spec()
    have = int(st.done(spec).sum())
    if have < spec.runs:
        raise ConfigError(str(st.root), "runs", have, f"the store holds {have} of its {spec.runs} runs; finish the "
                                                      "campaign (run its command again) before packing it")
    cols = st.columns()
    arrays = {name: (np.asarray(cols[name], dtype=str) if kind == "string" else np.asarray(cols[name], dtype=kind))
              for name, kind in _columns(spec)}
    arrays[_PACK_SPEC] = np.array(json.dumps(spec.to_dict(), sort_keys=True))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(out, buf.getvalue())
    return out


# -- running ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CampaignRun(ToDict):
    """What one call of :func:`run_campaign` did.

    Attributes
    ----------
    store : str
        The campaign folder.
    runs : int
        The campaign's number of runs.
    designs : tuple of str
        The campaign's designs.
    chunks : int
        Chunks of the whole campaign now in the store.
    resumed_runs : int
        Runs found in the store before this call.
    computed_runs : int
        Runs this call computed.
    wall_s : float
        Wall time of this call (s).
    workers : int
        Dask workers used (0 = in process, or nothing to compute).
    compute_s : float
        The chunks' own evaluation time added up (s).
    compute_cpu_s : float
        The CPU time of the processes that evaluated them, added up over the chunks (s; unlike wall
        time, not stretched by other programs sharing the cores).
    """

    store: str
    runs: int
    designs: tuple[str, ...]
    chunks: int
    resumed_runs: int
    computed_runs: int
    wall_s: float
    workers: int
    compute_s: float
    compute_cpu_s: float = 0.0


def _plan(done: np.ndarray, chunk_size: int) -> list[tuple[int, int]]:
    """Contiguous ranges [lo, hi) of at most `chunk_size` runs covering the runs not done."""
    out = []
    i, n = 0, len(done)
    while i < n:
        if done[i]:
            i += 1
            continue
        j = i
        while j < n and not done[j] and j - i < chunk_size:
            j += 1
        out.append((i, j))
        i = j
    return out


def run_campaign(spec: CampaignSpec, store, client=None, *, n_workers: int | None = None,
                 chunk_size: int | None = None, progress=None, in_process: bool = False) -> CampaignRun:
    """Run (or resume) a campaign into `store`.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (:meth:`CampaignSpec.create`).
    store : str or Path
        The campaign folder (created; an existing one must hold the same spec).
    client : distributed.Client or str, optional
        A client, or a scheduler address ("tcp://HOST:PORT"). Default: a ``LocalCluster`` of
        `n_workers` single-threaded worker processes (default one per core), closed at the end.
    n_workers : int, optional
        Worker processes of the default local cluster, >= 1 (ignored with `client`).
    chunk_size : int, optional
        Runs per task; default about four chunks per worker, at most 50 runs.
    progress : callable, optional
        ``progress(done_runs, total_runs)`` after each stored chunk (and once at the start).
    in_process : bool
        Evaluate the chunks one after the other in this process, without Dask (the same rows).

    Returns
    -------
    CampaignRun

    Raises
    ------
    ConfigError
        A bad argument (before anything is created), another process writing the store (naming it), or
        a store that holds another campaign (:meth:`CampaignStore.open`).
    KeyboardInterrupt
        Passed on after the pending tasks are cancelled; every stored chunk is complete.
    """
    t0 = time.perf_counter()
    for name, v in (("workers", n_workers), ("chunk_size", chunk_size)):     # before anything is created
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1):
            raise ConfigError("", name, v, "must be an integer >= 1")
    with CampaignStore(store).open(spec) as st:      # the one writer until the campaign ends, however it ends
        return _run_locked(spec, st, client, n_workers, chunk_size, progress, in_process, t0)


def _run_locked(spec, st, client, n_workers, chunk_size, progress, in_process, t0) -> CampaignRun:
    """:func:`run_campaign` once the store is opened (its lock held)."""
    done = st.done(spec)
    resumed = int(done.sum())
    todo = spec.runs - resumed
    workers_hint = n_workers or os.cpu_count() or 1
    size = int(chunk_size) if chunk_size else max(1, min(50, math.ceil(todo / (4 * workers_hint)) if todo else 1))
    plan = _plan(done, size)
    n_done = resumed
    compute = cpu = 0.0
    if progress:
        progress(n_done, spec.runs)

    def store_one(lo, hi, table):
        nonlocal n_done, compute, cpu
        st.write(lo, hi, table)
        meta = table.schema.metadata or {}
        compute += float(meta.get(b"udesmc.wall_s", b"0"))
        cpu += float(meta.get(b"udesmc.cpu_s", b"0"))
        n_done += hi - lo
        if progress:
            progress(n_done, spec.runs)

    workers = 0
    if plan and in_process:
        d = spec.to_dict()
        for lo, hi in plan:
            store_one(lo, hi, _chunk_task(d, lo, hi))
    elif plan:
        workers = _run_dask(spec, plan, client, n_workers, store_one)
    chunks = len(st.chunks(spec))
    return CampaignRun(store=str(st.root), runs=spec.runs, designs=spec.designs, chunks=chunks, resumed_runs=resumed,
                       computed_runs=n_done - resumed, wall_s=time.perf_counter() - t0, workers=workers,
                       compute_s=compute, compute_cpu_s=cpu)


def local_cluster(n_workers: int | None = None, processes: bool = True):
    """A ``distributed.LocalCluster`` on 127.0.0.1 of `n_workers` single-threaded workers (default one per core),
    without a dashboard (its HTTP server on a free port) and quiet logs.

    Parameters
    ----------
    n_workers : int, optional
        Number of workers; None: one per core (``os.cpu_count()``).
    processes : bool
        True: each worker a separate process on 127.0.0.1; False: worker threads in this process.

    Returns
    -------
    distributed.LocalCluster
        The running cluster; the caller closes it.

    Notes
    -----
    Ctrl-C in a terminal sends SIGINT to the whole process group, the worker processes too: they
    ignore it (from birth, and once started through :func:`dask_setup`), so this process alone
    handles it and nothing but its own line is printed. While the workers are being started (called
    from the main thread, about a second), this process ignores SIGINT too, which is how they inherit
    it: a Ctrl-C at that moment is not seen.
    """
    import logging
    import signal
    import threading

    from distributed import LocalCluster

    where = {"host": "127.0.0.1", "preload": [__name__]} if processes else {}   # worker threads talk in process
    # Ctrl-C in a terminal interrupts the whole process group: the workers leave it to this process, which
    # cancels the tasks and closes them. They ignore SIGINT from birth (inherited across fork and exec while
    # this process ignores it, as they are started), and again once started (dask_setup: a worker the nanny
    # restarts later).
    quiet = processes and threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if quiet else None
    try:
        return LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=processes,
                            dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                            silence_logs=logging.CRITICAL, **where)
    finally:
        if quiet:
            signal.signal(signal.SIGINT, previous)


def dask_setup(worker) -> None:
    """Dask's preload hook, run in each worker process of :func:`local_cluster` as it starts: ignore SIGINT.

    Ctrl-C in a terminal reaches every process of the group; the process that runs the campaign
    handles it (cancels the tasks, closes the cluster, prints one line), so the workers print nothing.

    Parameters
    ----------
    worker : distributed.Worker
        The starting worker (unused).
    """
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _reachable(address: str, option: str) -> None:
    """Refuse at once a tcp:// scheduler address where nothing listens (Dask's client would retry for 30 s)."""
    import socket
    from urllib.parse import urlsplit

    u = urlsplit(address if "://" in address else f"tcp://{address}")
    if u.scheme != "tcp" or u.hostname is None or u.port is None:
        return                                   # other protocols: the client's own connect decides
    try:
        socket.create_connection((u.hostname, u.port), timeout=5.0).close()
    except OSError as exc:
        raise ConfigError("", option, address, f"cannot connect: nothing answers at {u.hostname}:{u.port} "
                          f"({exc.strerror or exc})") from None


@contextlib.contextmanager
def dask_client(client=None, n_workers: int | None = None, option: str = "scheduler"):
    """A ``distributed.Client`` for the block: `client` itself, one connected to a scheduler address, or one
    of a new :func:`local_cluster`; what it made is closed at the end (an error while closing after an
    interrupt does not hide the interrupt).

    Parameters
    ----------
    client : distributed.Client, str or None
        A client, a scheduler address ("tcp://HOST:PORT"), or None for a local cluster.
    n_workers : int, optional
        The local cluster's workers (default one per core).
    option : str
        The option named when the address cannot be reached.

    Yields
    ------
    distributed.Client

    Raises
    ------
    ConfigError
        If the scheduler cannot be reached (naming `option` and the address).
    """
    from distributed import Client

    own = []
    try:
        if client is None:
            cluster = local_cluster(n_workers)
            own.append(cluster)
            client = Client(cluster)
            own.insert(0, client)
        elif isinstance(client, str):
            _reachable(client, option)
            try:
                client = Client(client, timeout=30)
            except (OSError, TimeoutError) as exc:
                raise ConfigError("", option, client, f"cannot connect ({exc})") from None
            own.append(client)
        yield client
    finally:
        for obj in own:
            try:
                obj.close()
            except Exception:   # closing after an interrupt must not hide it
                pass


def _run_dask(spec, plan, client, n_workers, store_one) -> int:
    """Submit the chunks of `plan` as pure tasks and store each as it completes; returns the worker count."""
    from distributed import as_completed

    with dask_client(client, n_workers) as client:
        d = spec.to_dict()
        futures = {client.submit(_chunk_task, d, lo, hi, key=f"udesmc-chunk-{spec.key}-{lo}-{hi}", pure=True): (lo, hi)
                   for lo, hi in plan}
        try:
            for fut in as_completed(futures):
                lo, hi = futures[fut]
                store_one(lo, hi, fut.result())
                fut.release()
        except BaseException:
            client.cancel(list(futures))
            raise
        return len(client.scheduler_info().get("workers", {}))


# -- one run again ------------------------------------------------------------------------------
def rerun(store, run: int, design: str):
    """Reproduce run `run` of `design` from a store or pack, with its full trajectory.

    Parameters
    ----------
    store : str, Path, CampaignStore or CampaignPack
        The campaign folder, or a pack (:func:`open_campaign`).
    run : int
        The run i, in [0, runs).
    design : str
        One of the campaign's designs.

    Returns
    -------
    Study
        One :class:`~udesmc.sim.results.TrackingResult` (the same arithmetic as the campaign's row:
        :func:`run_row` of it equals the stored row).

    Raises
    ------
    ConfigError
        If the run or design is not in the campaign, or the code differs from the store's.
    """
    st = open_campaign(store)
    spec = st.spec()
    if isinstance(run, bool) or not isinstance(run, (int, np.integer)) or not 0 <= run < spec.runs:
        raise ConfigError(str(st.spec_path), "run", run, f"must be an integer in [0, {spec.runs - 1}]")
    if design not in spec.designs:
        raise ConfigError(str(st.spec_path), "design", design, f"the campaign ran {', '.join(spec.designs)}")
    _, _, studies = _run_one(_context(spec), int(run), design)
    return studies[design]


#: Largest relative difference between a stored row and the same run computed again that :func:`verify` accepts.
VERIFY_TOLERANCE = 1e-6


@dataclass(frozen=True)
class CampaignCheck(ToDict):
    """What :func:`verify` found: stored rows against the same runs computed again by this code.

    Attributes
    ----------
    runs : tuple of int
        The runs computed again (every design of each).
    computed_by : str
        The code version that computed the stored rows.
    same_code : bool
        Whether that is this code's version (:func:`code_version`).
    max_relative_difference : float
        Largest relative difference over the metric columns of those rows (0: bitwise equal).
    worst : dict
        Where it is: ``run``, ``design``, ``column``.
    tolerance : float
        :data:`VERIFY_TOLERANCE`.
    agrees : bool
        Same divergence verdicts, and ``max_relative_difference <= tolerance``.
    """

    runs: tuple
    computed_by: str
    same_code: bool
    max_relative_difference: float
    worst: dict
    tolerance: float
    agrees: bool


def verify(store, runs) -> CampaignCheck:
    """Compute runs of a campaign again with this code and compare their rows with the stored ones.

    The runs are drawn from the stored spec as the campaign drew them and evaluated through the
    same batched loop (:func:`evaluate_chunk`), every design; where the stored rows came from other
    code (another :func:`code_version`), they are computed by this code all the same, which is what
    the comparison tells: whether the stored outcome is still this code's.

    Parameters
    ----------
    store : str, Path, CampaignStore or CampaignPack
        The campaign (:func:`open_campaign`).
    runs : iterable of int
        The runs to compute again, each held by the campaign.

    Returns
    -------
    CampaignCheck

    Raises
    ------
    ConfigError
        If a run is not held by the campaign.
    """
    st = open_campaign(store)
    spec = st.spec()
    runs = tuple(sorted({int(i) for i in runs}))
    held = st.done(spec)
    for i in runs:
        if not (0 <= i < spec.runs and held[i]):
            raise ConfigError(str(st.spec_path), "run", i, "is not held by the campaign")
    cols = st.columns()
    mine = code_version()
    now = evaluate_chunk(replace(spec, version=mine), runs)
    index = {(int(r), str(d)): k for k, (r, d) in enumerate(zip(cols["run"], cols["design"]))}
    K = sum(_config(spec).robot_params.structure)
    metric = [f"{stem}_{j + 1}" for stem in METRICS for j in range(K)] + ["base_attitude_max", "diverged_at", "t_end"]
    worst, where, same_verdicts = 0.0, {}, True
    for row in now:
        k = index[(row["run"], row["design"])]
        same_verdicts &= bool(cols["diverged"][k]) == bool(row["diverged"])
        for c in metric:
            a, b = float(cols[c][k]), float(row[c])
            if math.isnan(a) and math.isnan(b):
                continue
            d = abs(a - b) / max(abs(a), abs(b)) if a != b else 0.0
            if not d <= worst:
                worst, where = (math.inf if math.isnan(d) else d), {"run": row["run"], "design": row["design"], "column": c}
    return CampaignCheck(runs=runs, computed_by=spec.version, same_code=spec.version == mine,
                         max_relative_difference=worst, worst=where, tolerance=VERIFY_TOLERANCE,
                         agrees=same_verdicts and worst <= VERIFY_TOLERANCE)


# -- summary ------------------------------------------------------------------------------------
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
