"""Tuning goals: the requirements a design is tuned and judged against, defined in ``udesmc/data/goals.toml``.

Like MATLAB's ``systune``, every requirement is a :class:`Goal` whose **normalised value** is below 1 when it
is met: ``value / limit`` for a measure that should be small, ``limit / value`` for the margin (which should
be large; a loop with no margin has the value inf). Hard goals are constraints, soft goals are what a tune
minimises (the worst of them). A :class:`Goals` set names the joint-sensor profile its nonlinear runs
measure the angles with, so a design cannot meet the goals by leaning on exact angles.

:func:`load_goals` takes a packaged set's name (:func:`goal_set_names`: ``default`` for the paper's
architecture, ``shaped`` for the shaped-reference extension) or a TOML file with one set's keys at its top
level.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigError
from ..util import ToDict
from ._reader import Table, file_error, packaged_or_file, read_toml

__all__ = ["Goal", "Goals", "load_goals", "goal_set_names", "goals_to_toml", "MEASURES", "LINEAR_MEASURES", "GOALS_FILE",
           "DEFAULT_GOALS", "SHAPED_GOALS"]

#: The packaged goal sets' file (in ``udesmc/data/``).
GOALS_FILE = "goals.toml"
#: The goal set of the paper's architecture, and that of the shaped-reference extension.
DEFAULT_GOALS, SHAPED_GOALS = "default", "shaped"
#: What a goal can measure, with its unit.
MEASURES = {"table5": "%", "at_limit": "share of samples", "torque_tv": "x the reference torque's TV",
            "margin": "1/s", "estimator_speed": "x pi/T_s", "noise": "x the torque limit"}
#: The measures of the linear analysis (known before a run; the others come from the nonlinear runs).
LINEAR_MEASURES = ("margin", "estimator_speed", "noise")


@dataclass(frozen=True)
class Goal(ToDict):
    """One requirement.

    Parameters
    ----------
    name : str
        Its name in the file (e.g. ``"tracking"``).
    measure : str
        One of :data:`MEASURES`.
    limit : float
        The value at which it is just met (> 0, in the measure's unit).
    hard : bool
        A constraint (True) or a soft goal, minimised (False).
    """

    name: str
    measure: str
    limit: float
    hard: bool = True

    @property
    def linear(self) -> bool:
        """Whether the linear analysis measures it (:data:`LINEAR_MEASURES`)."""
        return self.measure in LINEAR_MEASURES

    @property
    def unit(self) -> str:
        """The measure's unit."""
        return MEASURES[self.measure]

    def normalised(self, value: float) -> float:
        """The normalised value: < 1 when met (1 at the limit).

        ``value / limit``, or ``limit / value`` for the margin (inf for a margin <= 0); NaN stays NaN
        (never met).

        Parameters
        ----------
        value : float
            The measure's value.

        Returns
        -------
        float

        Examples
        --------
        >>> from udesmc.config.goals import Goal
        >>> Goal("tracking", "table5", 25.0, hard=False).normalised(12.5)
        0.5
        >>> Goal("margin", "margin", 0.5).normalised(2.0), Goal("margin", "margin", 0.5).normalised(-1.0)
        (0.25, inf)
        """
        v = float(value)
        if math.isnan(v):
            return math.nan
        if self.measure == "margin":
            return self.limit / v if v > 0 else math.inf
        return v / self.limit

    def met(self, value: float) -> bool:
        """Whether `value` meets the goal (its normalised value at most 1; False for NaN, not measured).

        Parameters
        ----------
        value : float

        Returns
        -------
        bool
        """
        return bool(self.normalised(value) <= 1.0)

    def text(self) -> str:
        """The goal in a few words, e.g. ``saturation: at_limit <= 0.1 (share of samples), hard``.

        Returns
        -------
        str
        """
        op = ">=" if self.measure == "margin" else "<="
        return f"{self.name}: {self.measure} {op} {self.limit:g} ({self.unit}), {'hard' if self.hard else 'soft'}"


@dataclass(frozen=True)
class Goals(ToDict):
    """A named set of goals and the sensor profile its runs measure the angles with.

    Parameters
    ----------
    name : str
    goals : tuple of Goal
        At least one soft goal; names unique.
    sensors : str
        A sensor profile's name or file (:func:`udesmc.config.sensors.load_sensor_profile`).
    description : str
    source : str
        Where it was read from (not compared: the same goals read from two places are equal).
    """

    name: str
    goals: tuple = field(default_factory=tuple)
    sensors: str = "encoder-17bit"
    description: str = ""
    source: str = field(default="<memory>", compare=False)

    @property
    def hard(self) -> tuple:
        """The hard goals."""
        return tuple(g for g in self.goals if g.hard)

    @property
    def soft(self) -> tuple:
        """The soft goals."""
        return tuple(g for g in self.goals if not g.hard)

    def normalised(self, values: dict) -> dict:
        """``{goal name: normalised value}`` of measured values ``{measure: value}`` (NaN where not measured).

        Parameters
        ----------
        values : dict
            ``{measure: value}``.

        Returns
        -------
        dict
        """
        return {g.name: g.normalised(values.get(g.measure, math.nan)) for g in self.goals}

    def unmet(self, normalised: dict) -> list:
        """The hard goals missed (normalised value above 1), by name; a goal not measured (NaN, e.g. the margin
        of a design without a UDE) is neither met nor missed.

        Parameters
        ----------
        normalised : dict
            :meth:`normalised`'s output.

        Returns
        -------
        list of str
        """
        return [g.name for g in self.hard if normalised.get(g.name, math.nan) > 1.0]

    def profile(self):
        """The sensor profile (:class:`udesmc.config.sensors.SensorProfile`).

        Returns
        -------
        SensorProfile
        """
        from .sensors import load_sensor_profile

        return load_sensor_profile(self.sensors)

    def _dict_fields(self) -> dict:
        """The set with each goal's unit."""
        return {"name": self.name, "description": self.description, "sensors": self.sensors, "source": self.source,
                "goals": [{"name": g.name, "measure": g.measure, "limit": g.limit, "hard": g.hard, "unit": g.unit}
                          for g in self.goals]}


def _parse(t: Table, name: str, source: str) -> Goals:
    from .sensors import load_sensor_profile

    description = t.string("description", default="")
    sensors = t.string("sensors", default="encoder-17bit")
    gt = t.table("goals")
    goals = []
    for key in gt.data:
        g = gt.table(key)
        goals.append(Goal(name=key, measure=g.string("measure", choices=tuple(MEASURES)),
                          limit=g.number("limit", gt=0), hard=g.boolean("hard", default=True)))
        g.done()
    gt.done()
    t.done()
    if not goals:
        raise ConfigError(source, f"{t.prefix + '.' if t.prefix else ''}goals", {}, "give at least one goal")
    if not any(not g.hard for g in goals):
        raise ConfigError(source, f"{t.prefix + '.' if t.prefix else ''}goals", [g.name for g in goals],
                          "give at least one soft goal (hard = false): the tune minimises the worst soft goal")
    try:
        load_sensor_profile(sensors)
    except ConfigError as exc:
        raise ConfigError(source, f"{t.prefix + '.' if t.prefix else ''}sensors", sensors, str(exc.reason)) from None
    return Goals(name=name, goals=tuple(goals), sensors=sensors, description=description, source=source)


def _packaged() -> dict:
    data, source = read_toml(None, GOALS_FILE)
    top = Table(data, source)
    out = {name: _parse(top.table(name), name, source) for name in data}
    top.done()
    return out


def goal_set_names() -> tuple:
    """The names of the packaged goal sets.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> from udesmc.config.goals import goal_set_names
    >>> goal_set_names()
    ('default', 'shaped')
    """
    return tuple(_packaged())


def load_goals(name_or_file: str | Path | Goals | None = None) -> Goals:
    """A goal set by name (:func:`goal_set_names`), or read from a TOML file with one set's keys at its top level.

    Parameters
    ----------
    name_or_file : str, Path, Goals or None
        A packaged set's name, a file (``.toml``), a set (returned as is), or None (:data:`DEFAULT_GOALS`).

    Returns
    -------
    Goals

    Raises
    ------
    ConfigError
        For a name that is neither a packaged set nor a readable file (naming the packaged sets), an
        unknown measure, a limit that is not > 0, no soft goal, or an unknown sensor profile (naming the
        file and key).

    Examples
    --------
    >>> from udesmc.config.goals import load_goals
    >>> g = load_goals()
    >>> g.sensors, [x.name for x in g.soft]
    ('encoder-17bit', ['tracking'])
    """
    if isinstance(name_or_file, Goals):
        return name_or_file
    key = DEFAULT_GOALS if name_or_file is None else str(name_or_file)
    hit, data, source = packaged_or_file(key, _packaged(), "--goals", "goal set", GOALS_FILE)
    if hit is not None:
        return hit
    if "goals" not in data and any(isinstance(v, dict) for v in data.values()):
        raise file_error(source, "a goals file holds one set: description, sensors and [goals.NAME] tables at its "
                                 "top level")
    return _parse(Table(data, source), Path(key).stem, source)


def goals_to_toml(goals: Goals, header_comment: str = "") -> str:
    """A goals file's text (one set's keys at the top level) that :func:`load_goals` reads back to `goals`.

    Parameters
    ----------
    goals : Goals
    header_comment : str
        Lines written as comments at the top.

    Returns
    -------
    str

    Examples
    --------
    >>> from udesmc.config.goals import goals_to_toml, load_goals
    >>> print(goals_to_toml(load_goals()).splitlines()[3])
    [goals.tracking]
    """
    lines = [f"# {ln}" for ln in header_comment.splitlines()]
    lines += [f"description = {json.dumps(goals.description)}", f"sensors = {json.dumps(goals.sensors)}"]
    for g in goals.goals:
        lines += ["", f"[goals.{g.name}]", f"measure = {json.dumps(g.measure)}", f"limit = {g.limit!r}",
                  f"hard = {'true' if g.hard else 'false'}"]
    return "\n".join(lines) + "\n"
