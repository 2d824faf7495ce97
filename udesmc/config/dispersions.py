"""Dispersion files for Monte Carlo campaigns: TOML -> validated draws of plants and scenarios.

Default ``udesmc/data/dispersions.toml`` disperses around the paper's scenario. Schema::

    name = "..."
    scenario = "file.toml"   # optional: the scenario dispersed (default: the paper's), relative to this file
    robot = "file.toml"      # optional: the nominal robot (default: the embedded dual arm)
    gains = "file.toml"      # optional: the controllers' gains (default: Tables 2-4)
    duration = 16.0          # optional: replaces the scenario's duration (s)

    [link_mass]              # one table per dispersed quantity (see QUANTITIES)
    distribution = "uniform" # "uniform" | "normal" | "truncated_normal" | "log_uniform"
    low = 0.9                # uniform, truncated_normal, log_uniform
    high = 1.1
    # mean = 1.0, sigma = 0.05  (normal, truncated_normal)
    per = "link"             # "link" (one draw per link or joint), "arm" (one per arm), "shared" (one for all)
    relative = true          # true: factors on the scenario's value; false: the values themselves

A relative draw multiplies the scenario's value: for the plant that is the scenario's TRUE plant
(the robot file scaled by ``[plant]``, e.g. the paper's +20 % link masses and inertias), so the
default file disperses around the paper's perturbed plant. The controllers keep the nominal robot.

Run ``i`` of a campaign with seed ``K`` draws quantity number ``q`` (its place in
:data:`QUANTITIES`) from ``numpy.random.default_rng(SeedSequence(K, spawn_key=(i, q)))``, a child of
``SeedSequence(K).spawn(...)[i]``: its draws depend on (K, i) alone, not on chunking, worker count,
order, or which other quantities are dispersed.

A distribution that can draw a value outside a quantity's physical range (a non-positive mass,
length, inertia, sample time or torque limit, a negative CoM offset) is refused when the file is
read; a draw that breaks a relation between quantities (CoM beyond the link's length, load torque
at or above the torque limit, a sample time longer than the run) is refused by
:meth:`Dispersions.check` naming the run.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..util import ToDict, libm
from ._reader import Table, file_error, read_toml
from .robot import RobotParams
from .scenario import Scenario

__all__ = ["Distribution", "Dispersion", "Dispersions", "Draw", "QUANTITIES", "RESERVED", "DISTRIBUTIONS",
           "load_dispersions", "parse_dispersions", "dispersions_from_text", "dispersions_around", "input_columns",
           "DEFAULT_DISPERSIONS_FILE"]

DEFAULT_DISPERSIONS_FILE = "dispersions.toml"
DISTRIBUTIONS = ("uniform", "normal", "truncated_normal", "log_uniform")


@dataclass(frozen=True)
class _Quantity:
    kind: str          # "link" (per link = per joint, grouped by arm), "joint" (per joint), "scalar"
    lower: float       # physical range: value > lower (strict) or >= lower
    strict: bool
    unit: str
    what: str


#: The dispersed quantities, in the order that numbers their random streams (never reorder: append).
QUANTITIES = {
    "link_mass": _Quantity("link", 0.0, True, "kg", "link mass"),
    "link_inertia": _Quantity("link", 0.0, True, "kg m^2", "link inertia about its CoM"),
    "link_length": _Quantity("link", 0.0, True, "m", "link length"),
    "link_com": _Quantity("link", 0.0, False, "m", "joint-to-CoM offset along the link"),
    "base_mass": _Quantity("scalar", 0.0, True, "kg", "base mass"),
    "base_inertia": _Quantity("scalar", 0.0, True, "kg m^2", "base inertia"),
    "load_torque": _Quantity("joint", -math.inf, False, "N m", "load torque"),
    "perturbation_amplitude": _Quantity("joint", -math.inf, False, "rad/s^2", "Eq. (40) amplitude"),
    "sample_time": _Quantity("scalar", 0.0, True, "s", "sample time"),
    "torque_limit": _Quantity("scalar", 0.0, True, "N m", "torque limit"),
    "payload_mass": _Quantity("scalar", 0.0, False, "kg", "payload mass"),
    "payload_inertia": _Quantity("scalar", 0.0, False, "kg m^2", "payload inertia about its CoM"),
    "payload_offset": _Quantity("scalar", 0.0, False, "m", "payload CoM beyond the end effector"),
    "sensor_noise": _Quantity("joint", 0.0, False, "rad", "joint-angle noise (standard deviation)"),
    "quantisation": _Quantity("scalar", 0.0, False, "counts per revolution", "encoder counts (rounded)"),
    "delay": _Quantity("scalar", 0.0, False, "samples", "measurement delay (rounded)"),
}

#: Keys kept for quantities the scenario cannot carry yet (none at present).
RESERVED: tuple = ()

#: The spawn key's second entry of a run's sensor-noise stream (the quantities take 0, 1, ...)
_NOISE_STREAM = 1000

#: Quantities that are absent (0) unless the scenario has them: a relative draw of an absent one is refused.
_ABSENT_BY_DEFAULT = ("payload_mass", "payload_inertia", "payload_offset", "sensor_noise", "quantisation", "delay")

_TOP_KEYS = ("name", "scenario", "robot", "gains", "duration")


@dataclass(frozen=True)
class Distribution(ToDict):
    """One distribution: ``kind`` in :data:`DISTRIBUTIONS` and its parameters (NaN where unused).

    The parameters are in the unit of the quantity drawn, or dimensionless factors when the
    dispersion is relative (:attr:`Dispersion.relative`).

    Parameters
    ----------
    kind : str
        ``"uniform"`` (on [low, high]), ``"normal"`` (mean, sigma), ``"truncated_normal"`` (the
        normal of mean and sigma restricted to [low, high]) or ``"log_uniform"`` (log of the draw
        uniform on [log low, log high], 0 < low).
    low, high : float
        Bounds of the support, low < high (uniform, truncated_normal, log_uniform; NaN for normal).
    mean, sigma : float
        Mean and standard deviation, sigma > 0 (normal, truncated_normal; NaN otherwise). For the
        truncated normal they are those of the normal before truncation.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.config.dispersions import Distribution
    >>> d = Distribution("truncated_normal", low=0.9, high=1.1, mean=1.0, sigma=0.05)
    >>> x = d.sample(np.random.default_rng(0), 1000)
    >>> x.shape, bool(x.min() >= 0.9 and x.max() <= 1.1)
    ((1000,), True)
    """

    kind: str
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    sigma: float = math.nan

    @property
    def support(self) -> tuple[float, float]:
        """The interval every draw lies in."""
        if self.kind == "normal":
            return (-math.inf, math.inf)
        return (self.low, self.high)

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """`size` draws from `rng` (the truncated normal by its inverse CDF: one uniform per draw).

        Parameters
        ----------
        rng : numpy.random.Generator
            The random stream drawn from (advanced by the call).
        size : int
            Number of draws.

        Returns
        -------
        ndarray (size,)
            The draws, each in :attr:`support` (a truncated normal is clipped to [low, high]
            against rounding).
        """
        if self.kind == "uniform":
            return rng.uniform(self.low, self.high, size)
        if self.kind == "normal":
            return rng.normal(self.mean, self.sigma, size)
        if self.kind == "log_uniform":
            u = rng.uniform(math.log(self.low), math.log(self.high), size)
            return libm(math.exp)(u)          # the C library's exp (numpy's differs per CPU)
        from scipy.special import ndtr, ndtri

        a, b = (self.low - self.mean) / self.sigma, (self.high - self.mean) / self.sigma
        u = rng.random(size)
        if a > 0:       # both bounds above the mean: invert the mirrored (lower-tail) interval, accurate in the tail
            x = self.mean - self.sigma * ndtri(ndtr(-b) + u * (ndtr(-a) - ndtr(-b)))
        else:
            x = self.mean + self.sigma * ndtri(ndtr(a) + u * (ndtr(b) - ndtr(a)))
        return np.clip(x, self.low, self.high)


@dataclass(frozen=True)
class Dispersion(ToDict):
    """How one quantity is drawn: `distribution`, scope `per` ("link", "arm", "shared"), `relative`.

    Parameters
    ----------
    quantity : str
        The quantity dispersed, a key of :data:`QUANTITIES` (e.g. ``"link_mass"``).
    distribution : Distribution
        What each draw is taken from.
    per : str
        Scope of one draw: ``"link"`` (one per link, i.e. per joint; the file may write
        ``"joint"``), ``"arm"`` (one per arm, shared by its links) or ``"shared"`` (one for the
        whole robot). A scalar quantity (base, sample time, torque limit) is always ``"shared"``.
    relative : bool
        True: the draws are dimensionless factors on the scenario's value; False: the draws are
        the values themselves, in the quantity's SI unit.
    """

    quantity: str
    distribution: Distribution
    per: str
    relative: bool


@dataclass(frozen=True)
class Draw(ToDict):
    """The drawn configuration of one run.

    Attributes
    ----------
    run : int
    params : RobotParams
        The run's true plant before its payload (:func:`udesmc.sim.scenario.with_payload` adds it).
    scenario : Scenario
        The run's scenario (sample time, duration, torque limit, load torque, Eq. 40 amplitude, payload).
    inputs : dict
        ``{column: value}`` of every quantity of :data:`QUANTITIES` in this run (SI units), see
        :func:`input_columns`.
    """

    run: int
    params: RobotParams
    scenario: Scenario
    inputs: dict


@dataclass(frozen=True)
class Dispersions(ToDict):
    """A validated dispersion file.

    Attributes
    ----------
    name : str
    items : tuple of Dispersion
        In the order of :data:`QUANTITIES`.
    scenario, robot, gains : Path or None
        Files the campaign uses (None: the embedded defaults).
    duration : float or None
        Replaces the scenario's duration (s).
    source : str
    text : str
        The file's content (a campaign store keeps it).
    """

    name: str
    items: tuple[Dispersion, ...]
    scenario: Path | None = None
    robot: Path | None = None
    gains: Path | None = None
    duration: float | None = None
    source: str = "<memory>"
    text: str = ""

    @property
    def quantities(self) -> tuple[str, ...]:
        """Names of the dispersed quantities."""
        return tuple(d.quantity for d in self.items)

    def base_scenario(self, scenario: Scenario) -> Scenario:
        """`scenario` with this file's duration (if it sets one).

        Parameters
        ----------
        scenario : Scenario
            The scenario dispersed.

        Returns
        -------
        Scenario
            `scenario` itself when the file sets no duration, else a copy with ``duration``
            replaced (s).

        Raises
        ------
        ConfigError
            Naming this file and ``duration``: shorter than the scenario's sample time, or not a
            whole number of sample periods.
        """
        if self.duration is None:
            return scenario
        ts = scenario.sample_time
        if self.duration < ts:
            raise ConfigError(self.source, "duration", self.duration, f"shorter than the sample time {ts} s")
        n = int(round(self.duration / ts))
        if abs(n * ts - self.duration) > 1e-9 * self.duration:
            raise ConfigError(self.source, "duration", self.duration,
                              f"must be a whole number of sample periods ({ts} s)")
        return dataclasses.replace(scenario, duration=self.duration)

    def draw(self, run: int, seed: int, params: RobotParams, scenario: Scenario) -> Draw:
        """Draw run `run` of a campaign with seed `seed`.

        Parameters
        ----------
        run : int
            Run index i >= 0.
        seed : int
            Campaign seed K >= 0.
        params : RobotParams
            The scenario's true plant (what relative draws multiply).
        scenario : Scenario
            The scenario dispersed (:meth:`base_scenario` applied).

        Returns
        -------
        Draw
        """
        values = _nominal_values(params, scenario)
        structure = params.structure
        for d in self.items:
            q = list(QUANTITIES).index(d.quantity)
            rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(run), q)))
            kind = QUANTITIES[d.quantity].kind
            n_groups = {"link": sum(structure), "arm": len(structure), "shared": 1}[d.per] if kind != "scalar" else 1
            x = d.distribution.sample(rng, n_groups)
            if kind != "scalar" and d.per == "arm":
                x = np.repeat(x, structure)
            elif kind != "scalar" and d.per == "shared":
                x = np.repeat(x, sum(structure))
            if kind == "scalar":
                x = float(x[0])
            if d.relative and d.quantity in _ABSENT_BY_DEFAULT and not np.any(values[d.quantity]):
                raise ConfigError(self.source, f"{d.quantity}.relative", True,
                                  "the scenario has none of it (value 0), so factors on it stay 0: "
                                  "give relative = false to draw the values themselves")
            values[d.quantity] = values[d.quantity] * x if d.relative else x
        return _apply(run, params, scenario, values, seed)

    def check(self, draw: Draw) -> None:
        """Refuse a draw that breaks a relation between quantities.

        The relations: each link's CoM offset at most its length, each load torque below the
        torque limit in magnitude, the sample time no longer than the run.

        Parameters
        ----------
        draw : Draw
            A draw of this file (:meth:`draw`).

        Raises
        ------
        ConfigError
            Naming this file, the quantity, the value and the run.
        """
        p, sc, r = draw.params, draw.scenario, draw.run
        j = 0
        for arm in p.arms:
            for link in arm.links:
                j += 1
                if link.com > link.length:
                    raise ConfigError(self.source, "link_com", link.com,
                                      f"run {r}: joint {j}'s CoM offset exceeds its link length {link.length:g} m")
        lim = sc.actuator.saturation
        for j, t in enumerate(sc.actuator.load_torque):
            if abs(t) >= lim:
                raise ConfigError(self.source, "load_torque", t,
                                  f"run {r}: the load torque of joint {j + 1} reaches the torque limit {lim:g} N m")
        if sc.sample_time > sc.duration:
            raise ConfigError(self.source, "sample_time", sc.sample_time,
                              f"run {r}: longer than the run ({sc.duration:g} s)")

    def _dict_fields(self) -> dict:
        """Plain-data form (JSON-ready).

        Returns
        -------
        dict
            ``name``, ``source``, ``quantities`` (the names dispersed) and ``items`` (each
            :class:`Dispersion` as a dict, its distribution nested).
        """
        return {"name": self.name, "source": self.source, "quantities": list(self.quantities),
                "items": [dataclasses.asdict(d) for d in self.items]}


def input_columns(structure: tuple[int, ...]) -> list[str]:
    """The columns of :attr:`Draw.inputs` for a robot of this structure (links per arm).

    ``link_mass_j`` (kg), ``link_inertia_j`` (kg m^2), ``link_length_j`` (m), ``link_com_j`` (m) for
    the link moved by joint j = 1..K (arm by arm), ``base_mass`` (kg), ``base_inertia`` (kg m^2),
    ``load_torque_j`` (N m), ``perturbation_amplitude_j`` (rad/s^2), ``sample_time`` (s),
    ``torque_limit`` (N m), ``payload_mass`` (kg), ``payload_inertia`` (kg m^2), ``payload_offset`` (m),
    ``sensor_noise_j`` (rad), ``quantisation`` (counts per revolution), ``delay`` (samples).

    Parameters
    ----------
    structure : tuple of int
        Number of links of each arm (:attr:`RobotParams.structure`); K = sum(structure) joints.

    Returns
    -------
    list of str
        The column names, in the order of :data:`QUANTITIES` (7 K + 9 names).

    Examples
    --------
    >>> from udesmc.config.dispersions import input_columns
    >>> input_columns((1,))[:4], len(input_columns((2, 2)))
    (['link_mass_1', 'link_inertia_1', 'link_length_1', 'link_com_1'], 37)
    """
    K = sum(structure)
    out = []
    for name, q in QUANTITIES.items():
        out += [name] if q.kind == "scalar" else [f"{name}_{j + 1}" for j in range(K)]
    return out


def _nominal_values(params: RobotParams, sc: Scenario) -> dict:
    links = [l for a in params.arms for l in a.links]
    return {"link_mass": np.array([l.mass for l in links]), "link_inertia": np.array([l.inertia for l in links]),
            "link_length": np.array([l.length for l in links]), "link_com": np.array([l.com for l in links]),
            "base_mass": params.base.mass, "base_inertia": params.base.inertia,
            "load_torque": np.asarray(sc.actuator.load_torque, dtype=float),
            "perturbation_amplitude": np.asarray(sc.perturbation.amplitude, dtype=float),
            "sample_time": sc.sample_time, "torque_limit": sc.actuator.saturation,
            "payload_mass": 0.0 if sc.payload is None else sc.payload.mass,
            "payload_inertia": 0.0 if sc.payload is None else sc.payload.inertia,
            "payload_offset": 0.0 if sc.payload is None else sc.payload.offset,
            "sensor_noise": np.zeros(sc.n_joints) if sc.sensors is None else np.asarray(sc.sensors.noise, dtype=float),
            "quantisation": 0.0 if sc.sensors is None else float(sc.sensors.counts_per_rev),
            "delay": 0.0 if sc.sensors is None else float(sc.sensors.delay)}


def _sensors(run: int, seed: int, sc: Scenario, v: dict):
    """The run's SensorSpec: the drawn noise, counts and delay (rounded), the run's own noise stream; None
    when the scenario has none and none is drawn."""
    from .scenario import SensorSpec

    noise = tuple(float(x) for x in v["sensor_noise"])
    counts, delay = int(round(float(v["quantisation"]))), int(round(float(v["delay"])))
    if sc.sensors is None and not any(noise) and counts == 0 and delay == 0:
        return None
    stream = int(np.random.SeedSequence(int(seed), spawn_key=(int(run), _NOISE_STREAM)).generate_state(1)[0])
    return SensorSpec(noise=noise, counts_per_rev=max(counts, 0), delay=max(delay, 0), seed=stream)


def _apply(run: int, params: RobotParams, sc: Scenario, v: dict, seed: int = 0) -> Draw:
    arms, j = [], 0
    for arm in params.arms:
        links = []
        for link in arm.links:
            links.append(dataclasses.replace(link, mass=float(v["link_mass"][j]), inertia=float(v["link_inertia"][j]),
                                             length=float(v["link_length"][j]), com=float(v["link_com"][j])))
            j += 1
        arms.append(dataclasses.replace(arm, links=tuple(links)))
    base = dataclasses.replace(params.base, mass=float(v["base_mass"]), inertia=float(v["base_inertia"]))
    drawn = dataclasses.replace(params, base=base, arms=tuple(arms), name=f"{params.name} (run {run})")
    ts = float(v["sample_time"])
    duration = sc.duration if ts == sc.sample_time else max(1, int(round(sc.duration / ts))) * ts
    w = (float(v["payload_mass"]), float(v["payload_inertia"]), float(v["payload_offset"]))
    if sc.payload is None and w == (0.0, 0.0, 0.0):
        payload = None
    else:                                  # a payload drawn for a scenario without one: held by arm 1
        from .scenario import PayloadSpec

        payload = PayloadSpec(arm=1 if sc.payload is None else sc.payload.arm, mass=w[0], inertia=w[1], offset=w[2])
    scenario = dataclasses.replace(
        sc, sample_time=ts, duration=duration, payload=payload, sensors=_sensors(run, seed, sc, v),
        actuator=dataclasses.replace(sc.actuator, saturation=float(v["torque_limit"]),
                                     load_torque=tuple(float(x) for x in v["load_torque"])),
        perturbation=dataclasses.replace(sc.perturbation,
                                         amplitude=tuple(float(x) for x in v["perturbation_amplitude"])))
    inputs = {}
    for name, q in QUANTITIES.items():
        if q.kind == "scalar":
            inputs[name] = float(v[name])
        else:
            inputs.update({f"{name}_{i + 1}": float(x) for i, x in enumerate(v[name])})
    return Draw(run=run, params=drawn, scenario=scenario, inputs=inputs)


def _distribution(t: Table) -> Distribution:
    kind = t.string("distribution", choices=DISTRIBUTIONS)
    if kind == "normal":
        return Distribution(kind, mean=t.number("mean"), sigma=t.number("sigma", gt=0))
    low, high = t.number("low"), t.number("high")
    if not low < high:
        raise t.error("high", high, f"must be > low = {low}")
    if kind == "log_uniform":
        if low <= 0:
            raise t.error("low", low, "a log-uniform distribution needs low > 0")
        return Distribution(kind, low=low, high=high)
    if kind == "uniform":
        return Distribution(kind, low=low, high=high)
    mean, sigma = t.number("mean"), t.number("sigma", gt=0)
    return Distribution(kind, low=low, high=high, mean=mean, sigma=sigma)


def _dispersion(top: Table, name: str) -> Dispersion:
    t = top.table(name)
    q = QUANTITIES[name]
    dist = _distribution(t)
    scopes = ("shared",) if q.kind == "scalar" else ("link", "joint", "arm", "shared")
    per = t.string("per", default="shared" if q.kind == "scalar" else "link", choices=scopes)
    per = "link" if per == "joint" else per
    relative = t.boolean("relative", default=True)
    t.done()
    lo, hi = dist.support
    bad = (lo <= q.lower) if q.strict else (lo < q.lower)
    if bad:
        sign = "non-positive" if q.strict else "negative"
        what = "factors on the scenario's value" if relative else "values"
        key = "distribution" if dist.kind == "normal" else "low"
        shown = dist.kind if dist.kind == "normal" else lo
        raise t.error(key, shown, f"a draw can give a {sign} {q.what} ({q.unit}): the {what} drawn lie in "
                                  f"[{lo:g}, {hi:g}]; use a distribution bounded "
                                  f"{'above 0' if q.strict else 'at 0 or above'} (uniform, truncated_normal, "
                                  f"log_uniform)")
    return Dispersion(name, dist, per, relative)


def parse_dispersions(data: dict, source: str, text: str = "") -> Dispersions:
    """Validate a parsed dispersion document (see the module docstring for the schema).

    Parameters
    ----------
    data : dict
        The parsed TOML document.
    source : str
        The file it came from: named in errors, its folder anchors the relative paths of
        ``scenario``, ``robot`` and ``gains``, its stem is the default ``name``.
    text : str
        The file's content, kept in :attr:`Dispersions.text` (``""``: not kept).

    Returns
    -------
    Dispersions
        The validated file, its items in the order of :data:`QUANTITIES`.

    Raises
    ------
    ConfigError
        Naming the file, the key and the value: an unknown key or distribution, low >= high, a
        non-positive sigma, a distribution that can draw a non-physical value, a reserved key.
    """
    top = Table(data, source)
    for key in data:
        if key in RESERVED:
            raise top.error(key, data[key], "reserved for sensors, which the scenario cannot carry yet; "
                                            "remove it")
        if key not in QUANTITIES and key not in _TOP_KEYS:
            raise top.error(key, data[key] if not isinstance(data[key], dict) else None,
                            f"unknown key (quantities: {', '.join(QUANTITIES)})")
    name = top.string("name", default=Path(source).stem)
    here = Path(source).parent

    def path(key):   # relative to the file's folder, written without ".." (the path as a reader would give it)
        return Path(os.path.normpath(here / top.string(key))) if top.has(key) else None

    files = {k: path(k) for k in ("scenario", "robot", "gains")}
    duration = top.number("duration", gt=0) if top.has("duration") else None
    items = tuple(_dispersion(top, q) for q in QUANTITIES if top.has(q))
    top.done()
    return Dispersions(name=name, items=items, duration=duration, source=source, text=text, **files)


def load_dispersions(path: str | Path | None = None) -> Dispersions:
    """Load and validate a dispersion file; ``None`` loads the embedded default (around the paper's scenario).

    Parameters
    ----------
    path : str, Path or None
        The file to read; None reads ``udesmc/data/dispersions.toml``.

    Returns
    -------
    Dispersions
        The validated file, its text kept (:attr:`Dispersions.text`).

    Raises
    ------
    ConfigError
        If the file is missing, not TOML, or invalid (naming the file, the key and the value).

    Examples
    --------
    >>> from udesmc.config.dispersions import load_dispersions
    >>> d = load_dispersions()
    >>> "link_mass" in d.quantities
    True
    """
    data, source = read_toml(path, DEFAULT_DISPERSIONS_FILE)
    return parse_dispersions(data, source, Path(source).read_bytes().decode("utf-8"))


def dispersions_around(robot: str | None, scenario: str, title: str) -> str:
    """The text of a dispersion file with the embedded one's draws around another robot and scenario.

    The quantities and distributions of ``udesmc/data/dispersions.toml`` (relative draws multiply the
    scenario's true plant, so they fit any robot), under a header naming `robot` and `scenario`
    (:func:`udesmc.cli.init` writes it beside the scenario and designs it derives for a robot).

    Parameters
    ----------
    robot : str or None
        The robot file (as the ``robot`` key: relative to the file written, or absolute); None for
        the embedded dual arm.
    scenario : str
        The scenario file (as the ``scenario`` key).
    title : str
        The first comment line and the file's ``name``.

    Returns
    -------
    str
        TOML text that :func:`dispersions_from_text` accepts.

    Examples
    --------
    >>> from udesmc.config.dispersions import dispersions_around, dispersions_from_text
    >>> text = dispersions_around(None, "scenario.toml", "around my scenario")
    >>> 'scenario = "scenario.toml"' in text and "[link_mass]" in text
    True
    """
    import json

    from . import data_path

    body = data_path(DEFAULT_DISPERSIONS_FILE).read_text(encoding="utf-8")
    tables = body[body.index("\n[") + 1:]                 # the quantities, from the first table on
    head = [f"# {title}", "# The embedded dispersions' draws (udesmc/data/dispersions.toml), written by udesmc init.",
            f"name = {json.dumps(title)}", f"scenario = {json.dumps(scenario)}"]
    if robot is not None:
        head.append(f"robot = {json.dumps(str(robot))}")
    return "\n".join(head) + "\n\n" + tables


def dispersions_from_text(text: str, source: str) -> Dispersions:
    """Validate the text of a dispersion file (`source` names it in errors and anchors relative paths).

    Parameters
    ----------
    text : str
        The TOML text.
    source : str
        The file name the text stands for (its folder anchors the relative paths of ``scenario``,
        ``robot`` and ``gains``).

    Returns
    -------
    Dispersions
        The validated file, `text` kept.

    Raises
    ------
    ConfigError
        If the text is not valid TOML, or as :func:`parse_dispersions`.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise file_error(source, f"not valid TOML: {exc}") from None
    return parse_dispersions(data, source, text)
