"""Simulation scenario files: the paper's study as validated data.

Default ``udesmc/data/paper_scenario.toml``: +20 % link masses and inertias in
the true plant, |tau| <= 10 N m, a +0.5 N m load torque on every joint, the
nonparametric term of Eq. (40), references A sin(w t) (joints 1-3) and
A (1 - cos(w t)) (joints 4-6) that stop at 12 s, 16 s in all, start at rest
at q = 0.
"""

from __future__ import annotations

import math

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..util import ToDict
from ._reader import Table, read_toml

__all__ = ["PlantSpec", "ActuatorSpec", "PayloadSpec", "SensorSpec", "PerturbationSpec", "ReferenceSpec", "ControllerOptions",
           "Bounds", "Scenario", "load_scenario", "parse_scenario", "scenario_to_toml", "DEFAULT_SCENARIO_FILE",
           "REFERENCE_SHAPES", "MAX_SAMPLES"]

DEFAULT_SCENARIO_FILE = "paper_scenario.toml"
REFERENCE_SHAPES = ("sin", "one_minus_cos", "zero")


@dataclass(frozen=True)
class PlantSpec(ToDict):
    """How the true plant differs from the nominal robot file (factors, 1.0 = nominal).

    Parameters
    ----------
    link_mass_scale : float
        Factor on every link's mass (-), > 0 (the paper's study: 1.2).
    link_inertia_scale : float
        Factor on every link's moment of inertia (-), > 0.
    base_mass_scale : float
        Factor on the base's mass (-), > 0.
    base_inertia_scale : float
        Factor on the base's moment of inertia (-), > 0.
    """

    link_mass_scale: float
    link_inertia_scale: float
    base_mass_scale: float
    base_inertia_scale: float


@dataclass(frozen=True)
class ActuatorSpec(ToDict):
    """The joint actuators: saturation, then a constant load torque.

    Parameters
    ----------
    saturation : float
        Torque limit (N m): the applied torque is clipped to |tau_i| <= saturation.
    load_torque : tuple of float, (K,)
        Constant torque added at each joint after the clip (N m), |load| < saturation.
    """

    saturation: float
    load_torque: tuple[float, ...]


@dataclass(frozen=True)
class PayloadSpec(ToDict):
    """A payload captured at an end effector: a rigid body the true plant carries and the controllers do not
    know (:meth:`udesmc.config.robot.RobotParams.with_payload`).

    Parameters
    ----------
    arm : int
        The arm holding it, 1-based.
    mass : float
        Its mass (kg), >= 0.
    inertia : float
        Its inertia about its own centre of mass (kg m^2), >= 0.
    offset : float
        Distance of its centre of mass beyond the end effector, along the last link (m), >= 0.
    """

    arm: int
    mass: float
    inertia: float = 0.0
    offset: float = 0.0


@dataclass(frozen=True)
class SensorSpec(ToDict):
    """The joint-angle measurement the controllers get (the optional ``[sensors]`` table).

    At sample k the controllers see, for each joint, ``Q(theta(t_{k-delay}) + n_k)``: the angle
    ``delay`` samples old (the rest angle 0 before the start), plus white Gaussian noise of standard
    deviation ``noise`` (the stream of ``seed``), quantised to an encoder of ``counts_per_rev`` counts
    (Q rounds to the nearest multiple of 2 pi / counts; 0: none). Table 5 is measured on the true
    angles. The SMC baseline, which takes the true joint rates, still measures its angles this way.

    Parameters
    ----------
    noise : tuple of float, (K,)
        Standard deviation per joint (rad), >= 0.
    counts_per_rev : int
        Encoder counts per revolution, >= 0 (0: no quantisation).
    delay : int
        Measurement delay (samples), >= 0.
    seed : int
        Seed of the noise stream (the same for every controller of a run), >= 0.
    """

    noise: tuple[float, ...]
    counts_per_rev: int = 0
    delay: int = 0
    seed: int = 0

    @property
    def quantum(self) -> float:
        """The encoder step 2 pi / counts_per_rev (rad); 0 without quantisation."""
        return 2.0 * math.pi / self.counts_per_rev if self.counts_per_rev else 0.0

    def noise_sequence(self, n: int) -> np.ndarray | None:
        """The noise of samples 0..n-1, (n, K) (rad), from ``seed``; None when every sigma is 0.

        Parameters
        ----------
        n : int
            Number of samples.

        Returns
        -------
        ndarray (n, K) or None
        """
        sigma = np.asarray(self.noise, dtype=float)
        if not np.any(sigma > 0):
            return None
        return np.random.default_rng(int(self.seed)).standard_normal((int(n), sigma.size)) * sigma


@dataclass(frozen=True)
class PerturbationSpec(ToDict):
    """The nonparametric perturbation of Eq. (40): joint acceleration ``amplitude_i * sin(wavenumber * q_i)``.

    Parameters
    ----------
    amplitude : tuple of float, (K,)
        Amplitude per joint (rad/s^2); zeros switch the term off.
    wavenumber : float
        Factor on the joint angle inside the sine (1/rad), >= 0.
    """

    amplitude: tuple[float, ...]
    wavenumber: float


@dataclass(frozen=True)
class ReferenceSpec(ToDict):
    """Joint references: ``A sin(w t)`` or ``A (1 - cos(w t))`` until `stop_time`, then held.

    Parameters
    ----------
    amplitude : tuple of float, (K,)
        Amplitude A_i per joint (rad).
    frequency : float
        Angular frequency w (rad/s), >= 0.
    shape : tuple of str, (K,)
        Per joint one of :data:`REFERENCE_SHAPES`: ``"sin"``, ``"one_minus_cos"`` or ``"zero"``.
    stop_time : float
        Time (s) after which each reference holds its value (rate and acceleration zero).
    """

    amplitude: tuple[float, ...]
    frequency: float
    shape: tuple[str, ...]
    stop_time: float


@dataclass(frozen=True)
class ControllerOptions(ToDict):
    """The controllers' structure as older scenario files gave it in a ``[controller]`` table.

    What a controller is now lives in its design file (:class:`udesmc.config.design.Structure`).
    A scenario file may still hold ``[controller]``: it is read into this object (kept as the file
    gave it) and read only as :attr:`Scenario.structure`, the structure of the designs built from a
    gains file (``--gains``) and of the loops' defaults; a design file's own ``[structure]`` always
    wins. Without the table every field keeps the paper's value.

    Parameters
    ----------
    nominal_b : str
        ``"paper"`` (H0 from diag H, Eq. 9-10), ``"free_floating"`` (from diag H*) or ``"coupled"``
        (beyond the paper: H0 the full average of H*, tau = H0 (u_d + v)).
    estimator_torque : str
        Which torque the UDE and observer take, ``"commanded"`` or ``"saturated"``.
    anti_windup : bool
        Anti-windup of the estimator on saturation; off in the paper's runs.
    estimator_hold : str
        How the sampled estimator treats the measured angle between samples, ``"zoh"``
        (the paper's runs: held, a half-sample lag) or ``"foh"`` (beyond the paper: linear between
        samples, the update completed when the next angle is measured).
    """

    nominal_b: str = "paper"
    estimator_torque: str = "saturated"
    anti_windup: bool = False
    estimator_hold: str = "zoh"

    def structure(self):
        """These options as the :class:`~udesmc.config.design.Structure` of a design.

        Returns
        -------
        udesmc.config.design.Structure
            ``nominal``, ``hold``, ``estimator_torque`` and ``anti_windup`` taken from these options.
        """
        from .design import Structure
        return Structure(nominal=self.nominal_b, hold=self.estimator_hold, estimator_torque=self.estimator_torque,
                         anti_windup=self.anti_windup)


@dataclass(frozen=True)
class Bounds(ToDict):
    """Divergence bounds: a run that leaves them stops and is marked diverged.

    Parameters
    ----------
    joint_angle : float
        Bound on |joint angle| (rad), > 0 (default 2 pi).
    base_attitude : float
        Bound on |base attitude| (rad), > 0 (default 2 pi).
    rate : float
        Bound on every |generalized rate| (rad/s for angles, m/s for the base position), > 0.
    """

    joint_angle: float
    base_attitude: float
    rate: float


@dataclass(frozen=True)
class Scenario(ToDict):
    """One closed-loop study: duration, sampling, the true plant, actuators, perturbation and references.

    Parameters
    ----------
    name : str
        The scenario's name (default: the file's stem).
    duration : float
        Length of a run (s), a whole number of `sample_time`.
    sample_time : float
        Controller sample period T_s (s).
    substeps : int
        RK4 steps of the plant per sample period (1-1000).
    plant : PlantSpec
        How the true plant differs from the robot file.
    actuator : ActuatorSpec
        Saturation and load torque.
    perturbation : PerturbationSpec
        The Eq. (40) term.
    reference : ReferenceSpec
        The joint references.
    controller : ControllerOptions
        The older ``[controller]`` table (the paper's values without it).
    bounds : Bounds
        Divergence bounds.
    n_joints : int
        Joint count K every per-joint array has.
    source : str
        The file it was read from (``"<memory>"`` when built in code).
    has_controller_table : bool
        True when the file had a ``[controller]`` table (the older layout).
    payload : PayloadSpec or None
        A payload the true plant holds (the optional ``[payload]`` table); None: none.
    sensors : SensorSpec or None
        How the joint angles are measured (the optional ``[sensors]`` table); None: exactly.
    """

    name: str
    duration: float
    sample_time: float
    substeps: int
    plant: PlantSpec
    actuator: ActuatorSpec
    perturbation: PerturbationSpec
    reference: ReferenceSpec
    controller: ControllerOptions
    bounds: Bounds
    n_joints: int
    source: str = "<memory>"
    #: True when the file had a ``[controller]`` table (the older layout).
    has_controller_table: bool = False
    payload: PayloadSpec | None = None
    sensors: SensorSpec | None = None

    @property
    def structure(self):
        """The structure this scenario gives the designs of a gains file (:class:`udesmc.config.design.Structure`).

        The older ``[controller]`` table's options (:meth:`ControllerOptions.structure`), the paper's without
        one; what the loops take by default where no design says otherwise. The one reader of that table.
        """
        return self.controller.structure()

    @property
    def n_samples(self) -> int:
        """Number of controller sample periods in the run."""
        return int(round(self.duration / self.sample_time))


#: the most controller samples a run may have (duration / sample_time): 62.5 times the paper's 16 000; every sample
#: of every run is kept in memory (about 1 kB per sample for the paper's three controllers)
MAX_SAMPLES = 1_000_000
#: the most plants one compiled sampled call takes (sizes the C buffers of :mod:`udesmc.sim.compiled`)
MAX_PLANTS = 64


def parse_scenario(data: dict, source: str) -> Scenario:
    """Validate a parsed scenario document.

    Parameters
    ----------
    data : dict
        The parsed TOML document (see ``udesmc/data/paper_scenario.toml`` for the keys).
    source : str
        Where it came from, for messages; the default name is its stem.

    Returns
    -------
    Scenario
        The validated scenario; absent optional tables take their defaults.

    Raises
    ------
    udesmc.errors.ConfigError
        If the file cannot be read, is not TOML, or a key is missing, unknown or out of range
        (the message names the file, the key and the value).
    """
    top = Table(data, source)
    name = top.string("name", default=Path(source).stem)
    n = top.integer("n_joints", ge=1)
    duration = top.number("duration", gt=0)
    ts = top.number("sample_time", gt=0)
    if ts > duration:
        raise top.error("sample_time", ts, f"must not exceed duration = {duration}")
    steps = duration / ts
    if steps > MAX_SAMPLES + 0.5:
        raise top.error("duration", duration, f"with sample_time = {ts} is {steps:.3g} samples; at most {MAX_SAMPLES:,} "
                                              "are allowed (each sample of each run is kept in memory)")
    if abs(steps - round(steps)) > 1e-6 * steps:
        raise top.error("sample_time", ts, f"duration = {duration} must be a whole number of sample periods")
    substeps = top.integer("substeps", default=1, ge=1, le=1000)

    p = top.table("plant")
    plant = PlantSpec(p.number("link_mass_scale", default=1.0, gt=0), p.number("link_inertia_scale", default=1.0, gt=0),
                      p.number("base_mass_scale", default=1.0, gt=0), p.number("base_inertia_scale", default=1.0, gt=0))
    p.done()

    a = top.table("actuator")
    act = ActuatorSpec(a.number("saturation", gt=0), a.per_joint("load_torque", n, default=0.0))
    if max(abs(x) for x in act.load_torque) >= act.saturation:
        raise a.error("load_torque", act.load_torque, "must stay below the saturation limit")
    a.done()

    e = top.table("perturbation", default={"amplitude": 0.0, "wavenumber": 0.0})
    pert = PerturbationSpec(e.per_joint("amplitude", n), e.number("wavenumber", ge=0))
    e.done()

    r = top.table("reference")
    shapes = r.data.get("shape")
    if isinstance(shapes, str):
        shapes = [shapes] * n
    r._used.add("shape")
    if not isinstance(shapes, list) or len(shapes) != n or not all(isinstance(s, str) for s in shapes):
        raise r.error("shape", shapes, f"expected {n} strings, one per joint")
    for i, s in enumerate(shapes):
        if s not in REFERENCE_SHAPES:
            raise r.error(f"shape[{i}]", s, f"must be one of {', '.join(REFERENCE_SHAPES)}")
    ref = ReferenceSpec(r.per_joint("amplitude", n), r.number("frequency", ge=0), tuple(shapes),
                        r.number("stop_time", default=duration, ge=0))
    r.done()

    legacy = top.has("controller")
    c = top.table("controller", default={})
    ctl = ControllerOptions(c.string("nominal_b", default="paper", choices=("paper", "free_floating", "coupled")),
                            c.string("estimator_torque", default="saturated", choices=("commanded", "saturated")),
                            c.boolean("anti_windup", default=False),
                            c.string("estimator_hold", default="zoh", choices=("zoh", "foh")))
    c.done()

    b = top.table("bounds", default={})
    bounds = Bounds(b.number("joint_angle", default=6.283185307179586, gt=0),
                    b.number("base_attitude", default=6.283185307179586, gt=0),
                    b.number("rate", default=50.0, gt=0))
    b.done()
    payload = None
    if top.has("payload"):
        w = top.table("payload")
        payload = PayloadSpec(w.integer("arm", ge=1), w.number("mass", ge=0), w.number("inertia", default=0.0, ge=0),
                              w.number("offset", default=0.0, ge=0))
        w.done()
    sensors = None
    if top.has("sensors"):
        m = top.table("sensors")
        sensors = SensorSpec(m.per_joint("noise", n, default=0.0, ge=0), m.integer("counts_per_rev", default=0, ge=0),
                             m.integer("delay", default=0, ge=0, le=int(round(steps))), m.integer("seed", default=0, ge=0))
        m.done()
    top.done()
    return Scenario(name=name, duration=duration, sample_time=ts, substeps=substeps, plant=plant,
                    actuator=act, perturbation=pert, reference=ref, controller=ctl, bounds=bounds,
                    n_joints=n, source=source, has_controller_table=legacy, payload=payload, sensors=sensors)


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and validate a scenario file; ``None`` loads the paper's study.

    Parameters
    ----------
    path : str or Path, optional
        The TOML file; default: the packaged ``udesmc/data/paper_scenario.toml``.

    Returns
    -------
    Scenario

    Raises
    ------
    udesmc.errors.ConfigError
        If the file cannot be read, is not TOML, or a key is missing, unknown or out of range
        (the message names the file, the key and the value).

    Examples
    --------
    >>> from udesmc.config import load_scenario
    >>> s = load_scenario()
    >>> s.duration, s.sample_time, s.n_samples, s.actuator.saturation
    (16.0, 0.001, 16000, 10.0)
    """
    data, source = read_toml(path, DEFAULT_SCENARIO_FILE)
    return parse_scenario(data, source)


def scenario_to_toml(scenario: Scenario, header_comment: str = "") -> str:
    """TOML text of `scenario` that :func:`load_scenario` reads back to an equal scenario (floats by repr).

    The legacy ``[controller]`` table is never written: what the controllers are belongs in design files.

    Parameters
    ----------
    scenario : Scenario
        The scenario to write.
    header_comment : str
        Text written first, each line as a ``#`` comment (none when empty).

    Returns
    -------
    str
        The TOML document, units in comments, ending in a newline.

    Examples
    --------
    >>> import tomllib
    >>> from udesmc.config.scenario import load_scenario, parse_scenario, scenario_to_toml
    >>> s = load_scenario()
    >>> parse_scenario(tomllib.loads(scenario_to_toml(s)), s.source) == s
    True
    """
    def num(x) -> str:
        return repr(float(x))

    def arr(v) -> str:
        return "[" + ", ".join(num(x) for x in v) + "]"

    def text(s: str) -> str:
        return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'

    p, a, e, r, b = scenario.plant, scenario.actuator, scenario.perturbation, scenario.reference, scenario.bounds
    out = [("# " + line).rstrip() for line in header_comment.splitlines()] if header_comment else []
    if out:
        out.append("")
    out += [f"name = {text(scenario.name)}", f"n_joints = {scenario.n_joints}",
            f"duration = {num(scenario.duration)}            # s",
            f"sample_time = {num(scenario.sample_time)}       # s, controller period",
            f"substeps = {scenario.substeps}                 # RK4 steps of the plant per sample period", "",
            "[plant]                      # the true plant: factors on the robot file's values",
            f"link_mass_scale = {num(p.link_mass_scale)}", f"link_inertia_scale = {num(p.link_inertia_scale)}",
            f"base_mass_scale = {num(p.base_mass_scale)}", f"base_inertia_scale = {num(p.base_inertia_scale)}", "",
            "[actuator]",
            f"saturation = {num(a.saturation)}            # |tau_i| <= saturation, N m",
            f"load_torque = {arr(a.load_torque)}   # N m per joint", "",
            "[perturbation]               # Eq. (40): d''_i = amplitude_i sin(wavenumber q_i)",
            f"amplitude = {arr(e.amplitude)}   # rad/s^2", f"wavenumber = {num(e.wavenumber)}   # 1/rad", "",
            "[reference]",
            f"amplitude = {arr(r.amplitude)}   # A_i, rad", f"frequency = {num(r.frequency)}   # w, rad/s",
            "shape = [" + ", ".join(text(s) for s in r.shape) + "]",
            f"stop_time = {num(r.stop_time)}   # s", "",
            "[bounds]                     # a run that leaves these stops with an error",
            f"joint_angle = {num(b.joint_angle)}   # rad", f"base_attitude = {num(b.base_attitude)}   # rad",
            f"rate = {num(b.rate)}   # rad/s (and m/s for the base)"]
    w = scenario.payload
    if w is not None:
        out += ["", "[payload]                    # held by the true plant, unknown to the controllers",
                f"arm = {int(w.arm)}", f"mass = {num(w.mass)}   # kg", f"inertia = {num(w.inertia)}   # kg m^2",
                f"offset = {num(w.offset)}   # m beyond the end effector, along the last link"]
    m = scenario.sensors
    if m is not None:
        out += ["", "[sensors]                    # the joint angles the controllers see: Q(theta(t - delay) + noise)",
                f"noise = {arr(m.noise)}   # rad, standard deviation per joint",
                f"counts_per_rev = {int(m.counts_per_rev)}   # encoder counts per revolution (0: none)",
                f"delay = {int(m.delay)}   # samples", f"seed = {int(m.seed)}   # of the noise stream"]
    return "\n".join(out) + "\n"
