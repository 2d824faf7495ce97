"""SpaceRobot: the numeric free-floating model (H, c, H*, momentum, forward dynamics).

The model gives the plant's derivative (:meth:`SpaceRobot.rhs`, Eq. 1-6 and 40); integrating it in time is the
simulation's (one RK4, :func:`udesmc.model.rk4.rk4`, run by :meth:`SpaceRobot.stepper` and by the closed loops;
a compiled step of plants: :func:`udesmc.sim.integrate.step`)."""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from ..config.robot import RobotParams, load_robot
from ..errors import ConfigError
from . import dense
from .numeric import Kernel, load_kernel
from .rk4 import Stepper

__all__ = ["SpaceRobot", "load"]


class SpaceRobot:
    """A planar multi-arm free-floating space manipulator, Eq. (1)-(6).

    Every method accepts one configuration ``(N,)`` or a batch ``(..., N)`` and
    returns matching shapes. Coordinates ``q = (x0, y0, th0, theta_1..theta_K)``
    (m, m, rad, rad); generalised forces ``Q = (fx, fy, n0, tau_1..tau_K)``
    (N, N, N m, N m): Eq. (5) with J_Q the identity in these coordinates.

    Parameters
    ----------
    params : RobotParams
        The robot's structure and parameter values (SI).
    kernel : Kernel, optional
        Generated code for ``params.structure`` (loaded from the cache if omitted).

    Examples
    --------
    >>> import udesmc
    >>> robot = udesmc.model.load()
    >>> robot.n_dof, robot.n_joints
    (9, 6)
    >>> H = robot.mass_matrix(robot.poses["zero"])
    >>> H.shape, bool(abs(H[0, 0] - robot.params.total_mass) < 1e-12)
    ((9, 9), True)
    """

    def __init__(self, params: RobotParams, kernel: Kernel | None = None):
        self.params = params
        self.kernel = kernel if kernel is not None else load_kernel(params.structure)
        if self.kernel.structure != params.structure:
            raise ValueError(f"kernel structure {self.kernel.structure} does not match robot {params.structure}")
        self._p = params.vector()
        self.n_dof = params.n_dof
        self.n_joints = params.n_joints
        #: named configurations: all zero, and every joint bent by +-0.5 rad
        self.poses = {"zero": np.zeros(self.n_dof),
                      "bent": np.concatenate([np.zeros(3), 0.5 * (-1.0) ** np.arange(self.n_joints)])}

    def __repr__(self) -> str:
        return f"SpaceRobot({self.params.name!r}, structure={self.params.structure}, backend={self.backend!r})"

    @property
    def parameter_vector(self) -> np.ndarray:
        """The parameter values in the kernel's order (``RobotParams.vector()``), float64 (P,); do not modify."""
        return self._p

    @property
    def backend(self) -> str:
        """"c" (compiled kernel) or "numpy"."""
        return self.kernel.backend

    def with_params(self, params: RobotParams) -> "SpaceRobot":
        """The same structure with other parameter values (shares the compiled code).

        Parameters
        ----------
        params : RobotParams
            The new values (another structure builds a new kernel).

        Returns
        -------
        SpaceRobot
        """
        if params.structure != self.params.structure:
            return SpaceRobot(params)
        return SpaceRobot(params, self.kernel)

    @cached_property
    def symbolic(self):
        """The sympy model (:class:`udesmc.model.symbolic.SymbolicModel`, parameters symbolic)."""
        from .symbolic import derive
        return derive(self.params.structure)

    def symbolic_values(self) -> dict:
        """{parameter symbol: value} to substitute into :attr:`symbolic`.

        Returns
        -------
        dict
            sympy symbol -> float (SI).
        """
        return dict(zip(self.symbolic.params, self._p))

    # --- dynamics ---------------------------------------------------------------
    def _check_q(self, q, name="q"):
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (self.n_dof,):
            raise ValueError(f"{name} must have shape (..., {self.n_dof}), got {q.shape}")
        return q

    def mass_matrix(self, q) -> np.ndarray:
        """H(q), (..., N, N), Eq. (2) (kg, kg m, kg m^2).

        Parameters
        ----------
        q : array_like (..., N)
            Configurations (x0, y0 in m; th0 and joint angles in rad).

        Returns
        -------
        ndarray (..., N, N)

        Raises
        ------
        ValueError
            If an argument's last axis is not N long.
        """
        q = self._check_q(q)
        return self.kernel.hc(self._p, q, np.zeros_like(q))[0]

    def bias(self, q, qd) -> np.ndarray:
        """c(q, qd) = C1 qd + C2, (..., N), Eq. (3)-(4), so that ``H qdd + c = Q``.

        Parameters
        ----------
        q : array_like (..., N)
            Configurations (x0, y0 in m; th0 and joint angles in rad).
        qd : array_like (..., N)
            Generalized rates (m/s, rad/s).

        Returns
        -------
        ndarray (..., N)
            (N, N, N m, N m, ...).

        Raises
        ------
        ValueError
            If an argument's last axis is not N long.
        """
        return self.kernel.hc(self._p, self._check_q(q), self._check_q(qd, "qd"))[1]

    def mass_matrix_and_bias(self, q, qd):
        """(H, c) in one evaluation, Eq. (1)-(4).

        Parameters
        ----------
        q : array_like (..., N)
            Configurations (x0, y0 in m; th0 and joint angles in rad).
        qd : array_like (..., N)
            Generalized rates (m/s, rad/s).

        Returns
        -------
        H : ndarray (..., N, N)
            :meth:`mass_matrix`.
        c : ndarray (..., N)
            :meth:`bias`.

        Raises
        ------
        ValueError
            If an argument's last axis is not N long.
        """
        return self.kernel.hc(self._p, self._check_q(q), self._check_q(qd, "qd"))

    def generalized_force(self, tau, base_wrench=None) -> np.ndarray:
        """Q = (base wrench (fx, fy, n0), joint torques), Eq. (5).

        Parameters
        ----------
        tau : array_like (..., K)
            Joint torques (N m).
        base_wrench : array_like (..., 3), optional
            Force (N, N) and moment (N m) on the base; default zero (free floating).

        Returns
        -------
        ndarray (..., N)

        Raises
        ------
        ValueError
            If `tau` does not end in K.
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape[-1:] != (self.n_joints,):
            raise ValueError(f"tau must have shape (..., {self.n_joints}), got {tau.shape}")
        w = np.zeros(tau.shape[:-1] + (3,)) if base_wrench is None else np.broadcast_to(
            np.asarray(base_wrench, float), tau.shape[:-1] + (3,))
        return np.concatenate([w, tau], axis=-1)

    def forward_dynamics(self, q, qd, tau, base_wrench=None) -> np.ndarray:
        """qdd solving ``H qdd = Q - c``, Eq. (1) (free floating: zero base wrench unless given).

        Parameters
        ----------
        q : array_like (..., N)
            Configurations (x0, y0 in m; th0 and joint angles in rad).
        qd : array_like (..., N)
            Generalized rates (m/s, rad/s).
        tau : array_like (..., K)
            Joint torques (N m).
        base_wrench : array_like (..., 3), optional
            Force and moment on the base (N, N m).

        Returns
        -------
        ndarray (..., N)
            Accelerations (m/s^2, rad/s^2).

        Raises
        ------
        ValueError
            If an argument's last axis is not N long.
        numpy.linalg.LinAlgError
            Where H is not positive definite.
        """
        Q = self.generalized_force(tau, base_wrench)
        return self.kernel.forward_dynamics(self._p, self._check_q(q), self._check_q(qd, "qd"), Q)

    def generalized_inertia(self, q) -> np.ndarray:
        """H* = H_jj - H_jb H_bb^-1 H_bj, (..., K, K): the free-floating joint-space inertia.

        Parameters
        ----------
        q : array_like (..., N)
            Configurations (x0, y0 in m; th0 and joint angles in rad).

        Returns
        -------
        ndarray (..., K, K)
            (kg m^2).

        Raises
        ------
        ValueError
            If an argument's last axis is not N long.
        """
        H = self.mass_matrix(q)
        Hbb, Hbj, Hjj = H[..., :3, :3], H[..., :3, 3:], H[..., 3:, 3:]
        return Hjj - dense.matmul(np.swapaxes(Hbj, -1, -2), dense.solve(Hbb, Hbj))   # the same bits on every machine

    def kinetic_energy(self, q, qd) -> np.ndarray:
        """T = qd^T H qd / 2 (J).

        Parameters
        ----------
        q : array_like (..., N)
            Configurations (x0, y0 in m; th0 and joint angles in rad).
        qd : array_like (..., N)
            Generalized rates (m/s, rad/s).

        Returns
        -------
        ndarray (...)
            Kinetic energy (J).

        Raises
        ------
        ValueError
            If an argument's last axis is not N long.
        """
        qd = self._check_q(qd, "qd")
        H = self.mass_matrix(q)
        return 0.5 * np.einsum("...i,...ij,...j->...", qd, H, qd)

    def momentum(self, q, qd) -> np.ndarray:
        """(px, py, L): total linear momentum (kg m/s) and angular momentum about the inertial origin (kg m^2/s).

        Parameters
        ----------
        q : array_like (..., N)
            Configurations (x0, y0 in m; th0 and joint angles in rad).
        qd : array_like (..., N)
            Generalized rates (m/s, rad/s).

        Returns
        -------
        ndarray (..., 3)

        Raises
        ------
        ValueError
            If an argument's last axis is not N long.
        """
        return self.kernel.momentum(self._p, self._check_q(q), self._check_q(qd, "qd"))

    # --- the derivative in time --------------------------------------------------
    def rhs(self, x, Q, perturbation=None) -> np.ndarray:
        """State derivative of x = (q, qd) under the generalised force Q.

        `perturbation` = (amplitude (K,), wavenumber) adds
        ``amplitude_i sin(wavenumber theta_i)`` to the joint accelerations (Eq. 40).

        Parameters
        ----------
        x : array_like (..., 2N)
            States (q, qd).
        Q : array_like (..., N)
            Generalized forces (N, N m).
        perturbation : tuple, optional
            (amplitude (K,) in rad/s^2, wavenumber in 1/rad) of Eq. (40); None: none.

        Returns
        -------
        ndarray (..., 2N)
            (qd, qdd).
        """
        x = np.asarray(x, dtype=float)
        n = self.n_dof
        amp, wn = (None, 0.0) if perturbation is None else perturbation
        qdd = self.kernel.forward_dynamics(self._p, x[..., :n], x[..., n:], Q, amp, wn)
        out = np.empty(np.broadcast_shapes(x.shape, qdd.shape[:-1] + (2 * n,)))
        out[..., :n] = x[..., n:]
        out[..., n:] = qdd
        return out

    def stepper(self, batch: int, dt: float, n_sub: int = 1, perturbation=None) -> Stepper:
        """An in-place RK4 stepper for `batch` plants: set ``.Q`` (batch, N), call it, read ``.x`` (batch, 2N).

        The one RK4 (:func:`udesmc.model.rk4.rk4`) around this robot's forward dynamics
        (:class:`udesmc.model.rk4.Stepper`); a compiled step of many plants, each with its own parameters, is
        :func:`udesmc.sim.integrate.step`.

        Parameters
        ----------
        batch : int
            Number of plants.
        dt : float
            Step (s), finite and > 0.
        n_sub : int
            RK4 substeps per step.
        perturbation : tuple, optional
            (amplitude (K,) in rad/s^2, wavenumber in 1/rad) of Eq. (40); None: none.

        Returns
        -------
        udesmc.model.rk4.Stepper
        """
        amp, wn = (None, 0.0) if perturbation is None else perturbation
        return Stepper(self.kernel, self._p, batch, dt, n_sub, amp, wn)

    def accelerator(self, perturbation=None):
        """A fast callable ``f(x, Q) -> qdd`` (N,) for one state x = (q, qd), e.g. an ODE's right-hand side.

        The same accelerations as :meth:`rhs` (``rhs(x, Q)[N:]``), with the argument
        handling done once; a few microseconds a call with the compiled kernel.

        Parameters
        ----------
        perturbation : tuple, optional
            (amplitude (K,) in rad/s^2, wavenumber in 1/rad) of Eq. (40); None: none.

        Returns
        -------
        callable
            ``f(x (2N,), Q (N,)) -> qdd (N,)``.
        """
        amp, wn = (None, 0.0) if perturbation is None else perturbation
        return self.kernel.accelerator(self._p, amp, wn)


def load(path: str | Path | None = None) -> SpaceRobot:
    """Load a robot parameter file (None = the default dual arm) and its numeric model.

    Parameters
    ----------
    path : str or Path, optional
        The robot TOML file; default the packaged dual-arm robot.

    Returns
    -------
    SpaceRobot
        With its kernel from the cache (derived and compiled on first use).

    Raises
    ------
    ConfigError
        If the file is invalid (naming the file, key and value).
    """
    params = load_robot(path)
    return SpaceRobot(params)
