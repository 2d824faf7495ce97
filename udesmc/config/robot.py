"""Robot parameter files: TOML -> validated frozen dataclasses.

Schema (``udesmc/data/dual_arm.toml`` is the default)::

    name = "..."
    [base]
    mass = 40.0        # kg
    inertia = 6.667    # kg m^2 about the base CoM
    [[arms]]
    mount = [0.5, 0.0] # joint 1 in the base frame, from the base CoM, m
    mount_angle = 0.0  # rad, direction of link 1 at zero joint angles
    [[arms.links]]     # one table per link
    mass = 2.0         # kg
    length = 1.0       # joint to next joint, m
    com = 0.5          # joint to link CoM along the link, m
    inertia = 0.1667   # kg m^2 about the link CoM

Coordinates: ``q = (x0, y0, th0, th_1^(1), ..., th_K)``; link k of an arm has
the absolute angle ``th0 + mount_angle + sum_{j<=k} th_j``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..util import ToDict
from ._reader import Table, read_toml

__all__ = ["Link", "Arm", "Base", "RobotParams", "load_robot", "check_structure", "DEFAULT_ROBOT_FILE", "MAX_ARMS",
           "MAX_JOINTS"]

DEFAULT_ROBOT_FILE = "dual_arm.toml"


@dataclass(frozen=True)
class Link(ToDict):
    """One rigid link of an arm.

    Attributes
    ----------
    mass : float
        Link mass (kg), > 0.
    length : float
        Distance from its joint to the next joint (m), > 0.
    com : float
        Distance from its joint to the link's centre of mass along the link (m), in [0, length].
    inertia : float
        Moment of inertia about the link's centre of mass (kg m^2), > 0.
    """

    mass: float
    length: float
    com: float
    inertia: float


@dataclass(frozen=True)
class Arm(ToDict):
    """A serial arm of revolute joints mounted on the base.

    Attributes
    ----------
    mount : tuple of float
        Position (x, y) of joint 1 in the base frame, from the base centre of mass (m).
    mount_angle : float
        Direction of link 1 in the base frame at zero joint angles (rad).
    links : tuple of Link
        The links from the base outwards, one per joint.
    """

    mount: tuple[float, float]
    mount_angle: float
    links: tuple[Link, ...]


@dataclass(frozen=True)
class Base(ToDict):
    """The free-floating base.

    Attributes
    ----------
    mass : float
        Base mass (kg), > 0.
    inertia : float
        Moment of inertia about the base centre of mass (kg m^2), > 0.
    """

    mass: float
    inertia: float


@dataclass(frozen=True)
class RobotParams(ToDict):
    """Validated parameters of a planar multi-arm free-floating robot.

    Attributes
    ----------
    name : str
        The robot's name (the file's ``name`` key, else the file's stem).
    base : Base
        The free-floating base.
    arms : tuple of Arm
        The arms, in the order of the generalised coordinates (Eq. 6).
    source : str
        The file the parameters were read from (``"<memory>"`` when built in code).

    Examples
    --------
    >>> from udesmc.config import Arm, Base, Link, RobotParams
    >>> p = RobotParams("one arm", Base(40.0, 6.667), (Arm((0.5, 0.0), 0.0, (Link(2.0, 1.0, 0.5, 0.1667),)),))
    >>> p.structure, p.n_dof, p.total_mass
    ((1,), 4, 42.0)
    >>> p.scaled(link_mass=1.2).arms[0].links[0].mass
    2.4
    """

    name: str
    base: Base
    arms: tuple[Arm, ...]
    source: str = "<memory>"

    @property
    def structure(self) -> tuple[int, ...]:
        """Number of links of each arm: the only thing the generated code depends on."""
        return tuple(len(a.links) for a in self.arms)

    @property
    def n_joints(self) -> int:
        """K, the number of joints (Eq. 5)."""
        return sum(self.structure)

    @property
    def n_dof(self) -> int:
        """N = 3 + K generalised coordinates (Eq. 6)."""
        return 3 + self.n_joints

    def vector(self) -> np.ndarray:
        """Flat parameter vector in the order the generated code reads it.

        ``[m0, I0, then per arm: mount_x, mount_y, mount_angle, then per link:
        mass, length, com, inertia]``.

        Returns
        -------
        ndarray (2 + sum over arms of (3 + 4 N_m),)
            kg, kg m^2, then m, m, rad, then kg, m, m, kg m^2 per link (the symbols of
            :func:`udesmc.model.symbolic.parameter_symbols`).
        """
        out = [self.base.mass, self.base.inertia]
        for arm in self.arms:
            out += [arm.mount[0], arm.mount[1], arm.mount_angle]
            for link in arm.links:
                out += [link.mass, link.length, link.com, link.inertia]
        return np.asarray(out, dtype=float)

    @property
    def total_mass(self) -> float:
        """M, the total mass of the system (kg)."""
        return self.base.mass + sum(l.mass for a in self.arms for l in a.links)

    def scaled(self, link_mass: float = 1.0, link_inertia: float = 1.0,
               base_mass: float = 1.0, base_inertia: float = 1.0) -> "RobotParams":
        """A copy with every link mass / link inertia / base mass / base inertia scaled.

        Used for the paper's plant uncertainty ("+20 % mass", a factor 1.2).

        Parameters
        ----------
        link_mass, link_inertia, base_mass, base_inertia : float
            Factors (dimensionless, finite and > 0) on every link's mass, every link's inertia,
            the base mass and the base inertia.

        Returns
        -------
        RobotParams
            The scaled parameters, named ``"<name> (scaled)"``.

        Raises
        ------
        ConfigError
            If a factor is not finite and > 0.
        """
        for name, f in (("link_mass", link_mass), ("link_inertia", link_inertia),
                        ("base_mass", base_mass), ("base_inertia", base_inertia)):
            if not (np.isfinite(f) and f > 0):
                raise ConfigError("", name, f, "scale factor must be finite and > 0")
        arms = tuple(
            dataclasses.replace(a, links=tuple(
                dataclasses.replace(l, mass=l.mass * link_mass, inertia=l.inertia * link_inertia)
                for l in a.links))
            for a in self.arms)
        base = Base(self.base.mass * base_mass, self.base.inertia * base_inertia)
        return dataclasses.replace(self, base=base, arms=arms,
                                   name=f"{self.name} (scaled)")

    def with_payload(self, arm: int, mass: float, inertia: float = 0.0, offset: float = 0.0) -> "RobotParams":
        """A copy with a payload held rigidly at the end effector of `arm` (a captured object).

        The last link of the arm and the payload become one rigid body: mass m + m_p, centre of mass
        c' = (m c + m_p (l + d)) / (m + m_p) along the link, and inertia about c' by the parallel-axis
        theorem, I' = I + m (c - c')^2 + I_p + m_p (l + d - c')^2. The centre of mass may lie beyond
        the link's tip (a payload held out past it).

        Parameters
        ----------
        arm : int
            The arm, 1-based.
        mass : float
            Payload mass m_p (kg), >= 0.
        inertia : float
            Payload inertia about its own centre of mass (kg m^2), >= 0.
        offset : float
            Distance d of its centre of mass beyond the end effector, along the last link (m), >= 0.

        Returns
        -------
        RobotParams
            Named ``"<name> (payload on arm A)"``; unchanged values for a zero payload.

        Raises
        ------
        ConfigError
            For an arm the robot does not have or a negative or non-finite value.
        """
        if isinstance(arm, bool) or not isinstance(arm, (int, np.integer)) or not 1 <= arm <= len(self.arms):
            raise ConfigError(self.source, "payload.arm", arm, f"must be an arm of the robot, 1 to {len(self.arms)}")
        for key, v in (("mass", mass), ("inertia", inertia), ("offset", offset)):
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(self.source, f"payload.{key}", v, "must be finite and >= 0")
        if mass == 0 and inertia == 0:
            return self
        a = self.arms[arm - 1]
        last = a.links[-1]
        m, mp = last.mass, float(mass)
        at = last.length + float(offset)
        com = (m * last.com + mp * at) / (m + mp)
        inert = last.inertia + m * (last.com - com) ** 2 + float(inertia) + mp * (at - com) ** 2
        link = dataclasses.replace(last, mass=m + mp, com=com, inertia=inert)
        arms = list(self.arms)
        arms[arm - 1] = dataclasses.replace(a, links=a.links[:-1] + (link,))
        return dataclasses.replace(self, arms=tuple(arms), name=f"{self.name} (payload on arm {arm})")

    def _dict_fields(self) -> dict:
        """Plain-data form (JSON-ready).

        Returns
        -------
        dict
            ``name``, ``base``, ``arms`` (nested dicts and lists) and ``source``.
        """
        return dataclasses.asdict(self)


#: the largest robot udesmc takes: its model is derived symbolically once per structure, in a time that grows
#: fast with the joints (about 10 s for 12 joints, 84 s for 24); a larger one is refused before any work
MAX_ARMS = 8
MAX_JOINTS = 24


def check_structure(structure, source: str = "") -> None:
    """Refuse a robot structure beyond :data:`MAX_ARMS` arms or :data:`MAX_JOINTS` joints in all, before any work.

    Parameters
    ----------
    structure : sequence of int
        Links per arm.
    source : str
        The robot file, for the message ("" for a structure given in code).

    Raises
    ------
    ConfigError
        Naming the limit.

    Examples
    --------
    >>> from udesmc.config.robot import check_structure
    >>> check_structure((3, 3))
    >>> check_structure((100000,))
    Traceback (most recent call last):
    ...
    udesmc.errors.ConfigError: arms = '1 arm of 100000 links': at most 24 joints in all (and 8 arms)...
    """
    structure = tuple(structure)
    total = sum(structure)
    if len(structure) > MAX_ARMS or total > MAX_JOINTS or len(structure) < 1 or min(structure) < 1:
        shown = (f"{len(structure)} arm{'s' if len(structure) != 1 else ''} of "
                 f"{' + '.join(map(str, structure[:8])) + (' + ...' if len(structure) > 8 else '')} links")
        if len(structure) == 1:
            shown = f"1 arm of {structure[0]} links"
        raise ConfigError(source, "arms", shown, f"at most {MAX_JOINTS} joints in all (and {MAX_ARMS} arms), each arm "
                                                 "with at least one link (the model is derived symbolically, in a "
                                                 "time that grows fast with the joints: 84 s for 24)")


def _link(t: Table) -> Link:
    mass = t.number("mass", gt=0)
    length = t.number("length", gt=0)
    com = t.number("com", ge=0)
    if com > length:
        raise t.error("com", com, f"must lie in [0, length] = [0, {length}]")
    inertia = t.number("inertia", gt=0)
    t.done()
    return Link(mass, length, com, inertia)


def _arm(t: Table) -> Arm:
    mount = t.numbers("mount", length=2)
    mount_angle = t.number("mount_angle")
    links = tuple(_link(lt) for lt in t.tables("links", min_length=1))
    t.done()
    return Arm((mount[0], mount[1]), mount_angle, links)


def parse_robot(data: dict, source: str) -> RobotParams:
    """Validate a parsed robot TOML document (see the module docstring for the schema).

    Parameters
    ----------
    data : dict
        The parsed document.
    source : str
        File name used in error messages and kept as ``RobotParams.source``.

    Returns
    -------
    RobotParams

    Raises
    ------
    ConfigError
        Naming the file, the key and the value that is wrong (missing, unknown, out of range).
    """
    top = Table(data, source)
    name = top.string("name", default=Path(source).stem)
    bt = top.table("base")
    base = Base(bt.number("mass", gt=0), bt.number("inertia", gt=0))
    bt.done()
    arm_tables = top.tables("arms", min_length=1, max_length=MAX_ARMS)
    # the size first, from the raw tables: a huge robot is refused before its links are read or derived
    check_structure([len(at.data["links"]) if isinstance(at.data.get("links"), list) else 1 for at in arm_tables],
                    source)
    arms = tuple(_arm(at) for at in arm_tables)
    top.done()
    return RobotParams(name=name, base=base, arms=arms, source=source)


def load_robot(path: str | Path | None = None) -> RobotParams:
    """Load and validate a robot file; ``None`` loads the default dual arm.

    Parameters
    ----------
    path : str, Path or None
        A robot TOML file (schema in :mod:`udesmc.config.robot`); None reads
        ``udesmc/data/dual_arm.toml``.

    Returns
    -------
    RobotParams
        The validated parameters, `source` set to the file read.

    Raises
    ------
    ConfigError
        Naming the file, the key and the value that is wrong.

    Examples
    --------
    >>> from udesmc.config import load_robot
    >>> p = load_robot()
    >>> p.n_dof, p.n_joints, p.structure
    (9, 6, (3, 3))
    """
    data, source = read_toml(path, DEFAULT_ROBOT_FILE)
    return parse_robot(data, source)
