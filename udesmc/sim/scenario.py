"""A scenario file turned into what the closed loop runs on.

The scenario (:mod:`udesmc.config.scenario`) is data. :func:`prepare` builds
from it and the nominal robot the objects a simulation needs: the true plant
(the nominal parameters scaled as the scenario says, e.g. +20 % link masses
and inertias), the nominal input gains b (Eq. 9-10, computed from the NOMINAL
robot only, the way the controllers would know it), the actuator limits, the
load torque, the nonparametric term of Eq. (40) and the sample instants.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..config.scenario import Scenario
from ..errors import ConfigError
from ..config.reference import reference
from ..util import ToDict

__all__ = ["ScenarioSetup", "prepare", "drawn_setup", "true_plant", "scaled_params", "with_payload"]


def with_payload(params, scenario: Scenario):
    """`params` holding the scenario's payload at its end effector (unchanged without one).

    Parameters
    ----------
    params : RobotParams
        The plant's parameters before the payload (e.g. scaled, or drawn by a campaign).
    scenario : Scenario
        Its ``payload`` (:class:`udesmc.config.scenario.PayloadSpec`) or None.

    Returns
    -------
    RobotParams
        :meth:`udesmc.config.robot.RobotParams.with_payload` of it.

    Raises
    ------
    ConfigError
        Naming the scenario file and the ``payload`` key (an arm the robot does not have).
    """
    w = scenario.payload
    if w is None:
        return params
    try:
        return params.with_payload(w.arm, w.mass, w.inertia, w.offset)
    except ConfigError as exc:             # name the scenario file, whose table it is
        raise ConfigError(scenario.source, exc.key, exc.value, exc.reason) from None


def scaled_params(params, scenario: Scenario):
    """`params` scaled by ``scenario.plant`` (the true plant before its payload).

    Parameters
    ----------
    params : RobotParams
        The nominal robot's.
    scenario : Scenario

    Returns
    -------
    RobotParams
    """
    p = scenario.plant
    return params.scaled(link_mass=p.link_mass_scale, link_inertia=p.link_inertia_scale,
                         base_mass=p.base_mass_scale, base_inertia=p.base_inertia_scale)


def true_plant(robot, scenario: Scenario):
    """The scenario's true plant: `robot` with its parameters scaled by ``scenario.plant``, holding the
    scenario's payload (if any) at its end effector.

    Parameters
    ----------
    robot : SpaceRobot
        The nominal robot (what the controllers know).
    scenario : Scenario
        Its ``plant`` gives the factors on the link masses and inertias and on the base mass
        and inertia (dimensionless); its ``payload`` a captured body (not scaled,
        :func:`with_payload`).

    Returns
    -------
    SpaceRobot
        Shares the compiled code of `robot`.

    Raises
    ------
    ConfigError
        For a payload on an arm the robot does not have (naming the scenario file).
    """
    return robot.with_params(with_payload(scaled_params(robot.params, scenario), scenario))


@dataclass(frozen=True)
class ScenarioSetup(ToDict):
    """Everything a closed-loop run of one scenario needs.

    Attributes
    ----------
    scenario : Scenario
        The scenario file's content.
    robot : SpaceRobot
        Nominal robot (the controllers' knowledge).
    true_robot : SpaceRobot
        The plant that is simulated.
    nominal : NominalModel
        H0 (kg m^2) and b = 1/H0 (1/(kg m^2)) of Eq. (9)-(10), from `robot`.
    saturation : float
        |tau_i| <= saturation (N m).
    load_torque : ndarray, shape (K,)
        Constant torque added to every joint after saturation (N m).
    perturbation : tuple or None
        ``(amplitude (K,) rad/s^2, wavenumber 1/rad)`` of Eq. (40), or None when it is off.
    """

    scenario: Scenario
    robot: object
    true_robot: object
    nominal: object
    saturation: float
    load_torque: np.ndarray
    perturbation: tuple | None

    def _dict_fields(self) -> dict:
        """The fields; each robot as its parameters (:class:`~udesmc.config.robot.RobotParams`)."""
        return {"scenario": self.scenario, "robot": self.robot.params, "true_robot": self.true_robot.params,
                "nominal": self.nominal, "saturation": self.saturation, "load_torque": self.load_torque,
                "perturbation": self.perturbation}

    @property
    def b(self) -> np.ndarray:
        """Nominal input gains b_ii (1/(kg m^2)), Eq. (10)."""
        return np.asarray(self.nominal.b, dtype=float)

    @property
    def nominal_input(self) -> np.ndarray:
        """What the controllers take as b: the gains b_ii (K,), or H0^-1 (K, K) for a coupled nominal model."""
        nm = self.nominal
        return np.asarray(nm.controller_input if hasattr(nm, "controller_input") else nm.b, dtype=float)

    def nominal_acceleration(self, tau) -> np.ndarray:
        """The nominal model's joint acceleration for torques `tau`: b tau or H0^-1 tau (Eq. 9-10).

        Parameters
        ----------
        tau : array_like (..., K)
            Joint torques (N m).

        Returns
        -------
        ndarray (..., K)
            Accelerations (rad/s^2).
        """
        B0 = self.nominal_input
        tau = np.asarray(tau, dtype=float)
        return tau * B0 if B0.ndim == 1 else tau @ B0

    @property
    def n_joints(self) -> int:
        """K, the number of joints."""
        return self.scenario.n_joints

    @property
    def sample_time(self) -> float:
        """The controllers' sample time T_s (s)."""
        return self.scenario.sample_time

    @property
    def n_samples(self) -> int:
        """Number of controller samples over the run."""
        return self.scenario.n_samples

    @property
    def times(self) -> np.ndarray:
        """Sample instants 0, T_s, ..., duration (s), n_samples + 1 of them."""
        return np.arange(self.n_samples + 1) * self.sample_time

    def reference(self, t):
        """Joint references at times `t`, see :func:`udesmc.config.reference.reference`.

        Parameters
        ----------
        t : float or array_like
            Times (s).

        Returns
        -------
        pos, vel, acc : ndarray, shape ``t.shape + (K,)``
            rad, rad/s, rad/s^2.
        """
        return reference(self.scenario.reference, t)

    def bound_vector(self) -> np.ndarray:
        """|x| limits per state entry (q then qd) used for the divergence check.

        Returns
        -------
        ndarray (2N,)
            inf for the base position, then the base-attitude and joint-angle bounds (rad), then
            the rate bound for every speed (m/s or rad/s).
        """
        N, K = self.true_robot.n_dof, self.n_joints
        bnd = self.scenario.bounds
        # q = (x0 m, y0 m, th0 rad, theta_1..theta_K rad): the base position is not bounded
        pos = np.r_[np.full(N - K - 1, np.inf), bnd.base_attitude, np.full(K, bnd.joint_angle)]
        return np.r_[pos, np.full(N, bnd.rate)]


def prepare(scenario: Scenario | None = None, robot=None, *, nominal_b: str | None = None,
            perturbation: bool = True, nominal=None) -> ScenarioSetup:
    """Build the run set-up of a scenario.

    Parameters
    ----------
    scenario : Scenario, optional
        Default: the paper's study (``udesmc/data/paper_scenario.toml``).
    robot : SpaceRobot, optional
        Nominal robot; default ``udesmc.model.load()``.
    nominal_b : {"paper", "free_floating", "coupled"}, optional
        How b is computed (Eq. 9-10); default the scenario's (:attr:`~udesmc.config.scenario.Scenario.structure`).
    perturbation : bool
        Include the term of Eq. (40) (default True). Off, the closed loop conserves the
        robot's momentum (joint and load torques are internal).
    nominal : NominalModel, optional
        Use this nominal model (e.g. a designed b) instead of computing one.

    Returns
    -------
    ScenarioSetup
        The true plant, the nominal model, the limits, load and Eq. (40) term of the run.

    Raises
    ------
    ConfigError
        If the scenario's joint count differs from the robot's, `nominal_b` is not one of the
        methods, or the nominal model does not give K finite gains b > 0.

    Examples
    --------
    >>> from udesmc.sim.scenario import prepare
    >>> setup = prepare()
    >>> setup.n_joints, setup.saturation, setup.b.shape, float(setup.times[-1])
    (6, 10.0, (6,), 16.0)
    >>> setup.true_robot.params.arms[0].links[0].mass / setup.robot.params.arms[0].links[0].mass
    1.2
    """
    if scenario is None:
        from ..config import load_scenario
        scenario = load_scenario()
    if robot is None:
        from ..model import load
        robot = load()
    if scenario.n_joints != robot.n_joints:
        raise ConfigError(scenario.source, "n_joints", scenario.n_joints,
                          f"the robot {robot.params.name!r} has {robot.n_joints} joints")
    if nominal is None:
        from ..model.nominal import nominal_model
        method = nominal_b or scenario.structure.nominal
        nominal = nominal_model(robot, scenario.reference, method=method)
    b = np.asarray(nominal.b, dtype=float)
    if b.shape != (robot.n_joints,) or not np.all(np.isfinite(b)) or not np.all(b > 0):
        raise ConfigError("", "nominal.b", b.tolist(), f"need {robot.n_joints} finite values > 0")
    return _setup(scenario, robot, nominal, true_plant(robot, scenario), perturbation)


def _setup(scenario: Scenario, robot, nominal, true_robot, perturbation: bool = True) -> ScenarioSetup:
    """The set-up of `scenario` on `true_robot`: its limits, load torque and Eq. (40) term read from the scenario."""
    pert = None
    amp = np.asarray(scenario.perturbation.amplitude, dtype=float)
    if perturbation and np.any(amp != 0.0):
        pert = (amp, float(scenario.perturbation.wavenumber))
    return ScenarioSetup(scenario=scenario, robot=robot, true_robot=true_robot, nominal=nominal,
                         saturation=float(scenario.actuator.saturation),
                         load_torque=np.asarray(scenario.actuator.load_torque, dtype=float), perturbation=pert)


def drawn_setup(setup: ScenarioSetup, draw, *, keep_timing: bool = False) -> ScenarioSetup:
    """The set-up of one drawn run (a Monte Carlo campaign's, a robust tuning's plant) on `setup`'s nominal model.

    The drawn scenario (its torque limit, load torque, Eq. (40) term, sensors) and the drawn true plant
    (:attr:`~udesmc.config.dispersions.Draw.params` holding the scenario's payload, :func:`with_payload`); the
    nominal robot and nominal model (Eq. 9-10) stay `setup`'s: what the controllers know does not change
    with the plant. The rules are :func:`prepare`'s.

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario prepared on the nominal robot (:func:`prepare`).
    draw : Draw
        One run of :meth:`udesmc.config.dispersions.Dispersions.draw`.
    keep_timing : bool
        True: the drawn scenario keeps `setup`'s sample time and duration (s) (every plant runs at the
        scenario's T_s); False (default): the draw's.

    Returns
    -------
    ScenarioSetup

    Raises
    ------
    ConfigError
        For a payload on an arm the robot does not have (naming the scenario file).
    """
    sc = draw.scenario
    if keep_timing:
        sc = dataclasses.replace(sc, sample_time=setup.scenario.sample_time, duration=setup.scenario.duration)
    return _setup(sc, setup.robot, setup.nominal, setup.robot.with_params(with_payload(draw.params, sc)))
