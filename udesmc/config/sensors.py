"""Joint-sensor profiles: named measurement assumptions, defined once in ``udesmc/data/sensors.toml``.

A :class:`SensorProfile` is a scenario's ``[sensors]`` table without the robot: the angle noise (one
standard deviation, or one per joint), the encoder's counts per revolution, the delay and the noise
seed. :func:`load_sensor_profile` takes a profile's name (:func:`profile_names`) or a TOML file with
the same keys at its top level (a user's own profile); :meth:`SensorProfile.apply` puts it into a
:class:`~udesmc.config.scenario.Scenario` (its ``sensors``). :data:`HARDWARE_PROFILE` is the profile a
recommended design is judged under unless another is given; :data:`EXACT` is the paper's assumption.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from ..util import ToDict
from ._reader import Table, data_path, file_error, packaged_or_file, read_toml

__all__ = ["SensorProfile", "load_sensor_profile", "profile_names", "sensor_profiles", "HARDWARE_PROFILE", "EXACT",
           "PROFILES_FILE", "STUDY_PROFILES"]

#: The packaged profiles' file (in ``udesmc/data/``).
PROFILES_FILE = "sensors.toml"
#: The profile of exact angles (the paper's assumption).
EXACT = "exact"
#: The profile a design is judged under before it is recommended, unless another is given.
HARDWARE_PROFILE = "encoder-17bit"
#: The profiles the report's sensor study runs every design under.
STUDY_PROFILES = ("exact", "encoder-20bit", "encoder-17bit", "encoder-14bit")


@dataclass(frozen=True)
class SensorProfile(ToDict):
    """One joint-sensor profile: the keys of a scenario's ``[sensors]`` table, robot-independent.

    Parameters
    ----------
    name : str
        The profile's name (a packaged one, or the stem of a user's file).
    description : str
        One line saying what it stands for.
    noise : float or tuple of float
        Standard deviation of the white angle noise (rad), >= 0: one value for every joint, or one per joint.
    counts_per_rev : int
        Encoder counts per revolution, >= 0 (0: no quantisation).
    delay : int
        Measurement delay (samples), >= 0.
    seed : int
        Seed of the noise stream, >= 0.
    source : str
        Where it was read from.
    """

    name: str
    description: str = ""
    noise: float | tuple[float, ...] = 0.0
    counts_per_rev: int = 0
    delay: int = 0
    seed: int = 0
    source: str = "<memory>"

    @property
    def exact(self) -> bool:
        """True when the controllers see the true angles (no noise, quantisation or delay)."""
        noise = self.noise if isinstance(self.noise, tuple) else (self.noise,)
        return not any(noise) and self.counts_per_rev == 0 and self.delay == 0

    @property
    def quantum(self) -> float:
        """The encoder step 2 pi / counts_per_rev (rad); 0 without quantisation."""
        return 2.0 * math.pi / self.counts_per_rev if self.counts_per_rev else 0.0

    def label(self) -> str:
        """The profile in a few words, e.g. ``encoder-17bit (131072 counts/rev)``.

        Returns
        -------
        str
        """
        parts = []
        if self.counts_per_rev:
            parts.append(f"{self.counts_per_rev} counts/rev")
        noise = self.noise if isinstance(self.noise, tuple) else (self.noise,)
        if any(noise):
            parts.append(f"noise {max(noise):.3g} rad")
        if self.delay:
            parts.append(f"delay {self.delay} samples")
        return f"{self.name} ({', '.join(parts) if parts else 'exact angles'})"

    def spec(self, n_joints: int):
        """The scenario's ``[sensors]`` of this profile for `n_joints` joints; None for exact angles.

        Parameters
        ----------
        n_joints : int
            The robot's joint count K.

        Returns
        -------
        udesmc.config.scenario.SensorSpec or None

        Raises
        ------
        ConfigError
            If the profile gives per-joint noise for another joint count (naming its file).
        """
        from .scenario import SensorSpec

        if self.exact:
            return None
        if isinstance(self.noise, tuple):
            if len(self.noise) != n_joints:
                raise ConfigError(self.source, "noise", list(self.noise),
                                  f"{len(self.noise)} values, but the robot has {n_joints} joints")
            noise = tuple(float(x) for x in self.noise)
        else:
            noise = (float(self.noise),) * n_joints
        return SensorSpec(noise=noise, counts_per_rev=int(self.counts_per_rev), delay=int(self.delay),
                          seed=int(self.seed))

    def apply(self, scenario):
        """`scenario` with its joint angles measured by this profile (its ``sensors`` replaced).

        Parameters
        ----------
        scenario : udesmc.config.scenario.Scenario

        Returns
        -------
        Scenario
            The same scenario, ``sensors`` = :meth:`spec` (None for exact angles).

        Raises
        ------
        ConfigError
            As :meth:`spec`, or if the delay exceeds the scenario's sample count.
        """
        if self.delay > scenario.n_samples:
            raise ConfigError(self.source, "delay", self.delay, f"exceeds the scenario's {scenario.n_samples} samples")
        return dataclasses.replace(scenario, sensors=self.spec(scenario.n_joints))

    def _dict_fields(self) -> dict:
        """Plain data (JSON-ready).

        Returns
        -------
        dict
            The fields, and ``quantum_rad`` (the encoder step).
        """
        d = dataclasses.asdict(self)
        d["noise"] = list(self.noise) if isinstance(self.noise, tuple) else self.noise
        d["quantum_rad"] = self.quantum
        return d


def _parse(t: Table, name: str, source: str) -> SensorProfile:
    profile = SensorProfile(name=name, description=t.string("description", default=""),
                            noise=t.per_joint("noise", None, default=0.0, ge=0),
                            counts_per_rev=t.integer("counts_per_rev", default=0, ge=0),
                            delay=t.integer("delay", default=0, ge=0), seed=t.integer("seed", default=0, ge=0),
                            source=source)
    t.done()
    return profile


def sensor_profiles() -> dict:
    """The packaged profiles of ``udesmc/data/sensors.toml``, by name.

    Returns
    -------
    dict
        ``{name: SensorProfile}`` in the file's order.

    Examples
    --------
    >>> from udesmc.config.sensors import sensor_profiles
    >>> p = sensor_profiles()
    >>> p["encoder-17bit"].counts_per_rev, p["encoder-14bit"].counts_per_rev, p["exact"].exact
    (131072, 16384, True)
    """
    data, source = read_toml(None, PROFILES_FILE)
    top = Table(data, source)
    out = {}
    for name in data:
        out[name] = _parse(top.table(name), name, source)
    top.done()
    return out


def profile_names() -> tuple[str, ...]:
    """The names of the packaged profiles.

    Returns
    -------
    tuple of str
    """
    return tuple(sensor_profiles())


def load_sensor_profile(name_or_file: str | Path | SensorProfile | None = None) -> SensorProfile:
    """A profile by name (:func:`profile_names`), or read from a TOML file with the same keys at its top level.

    Parameters
    ----------
    name_or_file : str, Path, SensorProfile or None
        A packaged profile's name, a file path (``.toml``), a profile (returned as is), or None
        (:data:`HARDWARE_PROFILE`).

    Returns
    -------
    SensorProfile

    Raises
    ------
    ConfigError
        For a name that is neither a packaged profile nor a readable file (naming the known profiles),
        or a file whose keys are unknown or out of range (naming the file, key and value).

    Examples
    --------
    >>> from udesmc.config.sensors import load_sensor_profile
    >>> load_sensor_profile("encoder-14bit").label()
    'encoder-14bit (16384 counts/rev)'
    """
    if isinstance(name_or_file, SensorProfile):
        return name_or_file
    key = HARDWARE_PROFILE if name_or_file is None else str(name_or_file)
    hit, data, source = packaged_or_file(key, sensor_profiles(), "--sensors", "profile", PROFILES_FILE)
    if hit is not None:
        return hit
    if any(isinstance(v, dict) for v in data.values()):
        raise file_error(source, "a profile file holds one profile: its keys at the top level, no tables")
    return _parse(Table(data, source), Path(key).stem, source)
