"""A campaign's spec: the files, designs, seed and runs that determine its rows, and the files parsed."""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..._version import __version__
from ...config._reader import Table, file_error, read_toml
from ...config.design import KINDS, design_to_toml, load_designs, parse_designs
from ...config.dispersions import Dispersions, dispersions_from_text, load_dispersions
from ...config.gains import DEFAULT_GAINS_FILE, parse_gains
from ...config.robot import DEFAULT_ROBOT_FILE, parse_robot
from ...config.scenario import DEFAULT_SCENARIO_FILE, parse_scenario, scenario_to_toml
from ...config.sensors import load_sensor_profile
from ...errors import ConfigError
from ...util import ToDict
from ...model.summary import display_source
from ...sim.scenario import scaled_params

__all__ = ["CampaignSpec", "campaign_config", "code_version", "DESIGN_NAMES", "METRICS", "MAX_RUNS", "MAX_SEED"]


FORMAT = 1


#: The most runs a campaign may have: each is drawn and checked before the first starts (about 0.25 ms each, so
#: a few minutes at this limit), and a store names its chunk files by 9-digit run numbers.
MAX_RUNS = 1_000_000


#: The largest campaign seed: the store keeps it in a 64-bit integer column.
MAX_SEED = 2**63 - 1


#: Designs a campaign can name without a design file (the paper's controllers, :data:`udesmc.config.design.KINDS`).
DESIGN_NAMES = KINDS


#: Per-joint metrics of a row: column stem -> (label, unit).
METRICS = {"ratio_percent": ("Table 5 ratio 100 max|e|/A", "%"), "rms": ("RMS tracking error", "rad"),
           "saturation_fraction": ("fraction of samples in saturation", "1")}


def code_version() -> str:
    """``"<version>+<sha256 of the package's source and data files, 12 hex>"``: what computed the rows.

    The hash covers the path and bytes of every ``.py``, ``.c`` and ``.toml`` file of the installed
    package, so any edit of code or data gives another version.

    Returns
    -------
    str
        The package version, ``+``, and the first 12 hex digits of the hash.
    """
    root = Path(__file__).resolve().parents[2]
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
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED:
            raise ConfigError("", "seed", seed, f"must be an integer in [0, 2**63 - 1] (the store's seed column is "
                                                "a 64-bit integer)")
        if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or not 1 <= runs <= MAX_RUNS:
            raise ConfigError("", "runs", runs, f"must be an integer in [1, {MAX_RUNS:,}] (every run is drawn and "
                                                "checked before the first one starts; split a larger study into "
                                                "several campaigns of other seeds)")
        texts, sources = {}, {"dispersions": display_source(disp.source)}
        if files:
            sources["design_file"] = ", ".join(sorted({display_source(x.source) for x in files}))
        for key, default in (("scenario", DEFAULT_SCENARIO_FILE), ("robot", DEFAULT_ROBOT_FILE),
                             ("gains", DEFAULT_GAINS_FILE)):
            texts[key], sources[key] = _file_text(getattr(disp, key), default)
            sources[key] = display_source(sources[key])      # the package's files by their place in it
        if sensors is not None:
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
                  gains=t.string("gains"), designs=tuple(designs), seed=t.integer("seed", ge=0, le=MAX_SEED),
                  runs=t.integer("runs", ge=1, le=MAX_RUNS), version=t.string("version"),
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
        parsed = _parse(spec.design_file, src.get("design_file", "<design file>"),
                        lambda data, source: parse_designs(data, source, params.n_joints))
        files = {d.name: d for d in parsed}
    return _Config(spec, disp, scenario, params, plant, gains, files)
