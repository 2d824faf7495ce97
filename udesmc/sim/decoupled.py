"""The controllers' own model as a plant: K decoupled double integrators (Eq. 10, 26-28).

``theta_i'' = g_i (tau_i + load_i) + amplitude_i sin(wavenumber theta_i)`` with the base
coordinates at rest. With ``g = b`` (the nominal input gain) this is the plant the
paper's design and Eq. (37)-(39) assume: no coupling, no parameter error (r = 1). Running
the controllers on it separates what the printed gains give on their own model from
what the full free-floating robot adds. It offers the :class:`~udesmc.model.SpaceRobot`
methods the engine uses (``rhs``, ``accelerator``, ``momentum``, ``generalized_inertia``) and ``step``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import integrate

__all__ = ["DecoupledPlant", "decoupled_setup"]


class DecoupledPlant:
    """Double integrators with acceleration ``gain * Q`` per generalised coordinate.

    Parameters
    ----------
    gain : array_like, shape (N,)
        Acceleration per unit generalised force (1/kg, 1/(kg m^2)); q = (x0, y0, th0, theta_1..K).

    Raises
    ------
    ValueError
        If `gain` is not N >= 4 finite values > 0.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.sim.decoupled import DecoupledPlant
    >>> plant = DecoupledPlant([1.0, 1.0, 1.0, 2.0])
    >>> x = plant.step(np.zeros(8), [0.0, 0.0, 0.0, 1.5], 0.1)    # theta'' = 2 * 1.5 rad/s^2
    >>> round(float(x[3]), 12), round(float(x[7]), 12)            # theta = a t^2 / 2, rate = a t
    (0.015, 0.3)
    """

    backend = "numpy"

    def __init__(self, gain):
        self.gain = np.asarray(gain, dtype=float)
        if self.gain.ndim != 1 or self.gain.size < 4 or not np.all(np.isfinite(self.gain)) or np.any(self.gain <= 0):
            raise ValueError(f"gain must be N >= 4 finite values > 0, got {gain!r}")
        self.n_dof = self.gain.size
        self.n_joints = self.n_dof - 3

    def __repr__(self) -> str:
        return f"DecoupledPlant(gain={self.gain.tolist()})"

    def _acc(self, x, Q, perturbation):
        qdd = self.gain * np.asarray(Q, dtype=float)
        if perturbation is not None:
            amp, wn = perturbation
            qdd = np.array(qdd, dtype=float)
            qdd[..., 3:] += np.asarray(amp) * np.sin(wn * x[..., 3:self.n_dof])
        return qdd

    def rhs(self, x, Q, perturbation=None) -> np.ndarray:
        """State derivative of x = (q, qd).

        Parameters
        ----------
        x : array_like (2N,) or (B, 2N)
            State (m, rad; m/s, rad/s).
        Q : array_like (N,) or (B, N)
            Generalised forces (N, N m).
        perturbation : tuple, optional
            ``(amplitude (K,) rad/s^2, wavenumber 1/rad)`` of Eq. (40), or None.

        Returns
        -------
        ndarray, the shape of `x`
        """
        x = np.asarray(x, dtype=float)
        return np.concatenate([x[..., self.n_dof:], self._acc(x, Q, perturbation)], axis=-1)

    def accelerator(self, perturbation=None):
        """``f(x, Q) -> qdd`` for one state, as :meth:`SpaceRobot.accelerator`.

        Parameters
        ----------
        perturbation : tuple, optional
            ``(amplitude (K,) rad/s^2, wavenumber 1/rad)`` of Eq. (40), or None.

        Returns
        -------
        callable
            ``f(x (2N,), Q (N,)) -> qdd (N,)`` (m/s^2, rad/s^2).
        """
        return lambda x, Q: self._acc(np.asarray(x, dtype=float), Q, perturbation)

    def forward_dynamics(self, q, qd, tau, base_wrench=None) -> np.ndarray:
        """qdd for joint torques `tau` (no Eq. 40 term; as :meth:`SpaceRobot.forward_dynamics`).

        Parameters
        ----------
        q, qd : array_like (..., N)
            Configuration and speeds (unused: the plant has no position or speed dependence).
        tau : array_like (..., K)
            Joint torques (N m).
        base_wrench : array_like (..., 3), optional
            Base force and torque (N, N, N m); default zero.

        Returns
        -------
        ndarray (..., N)
            Accelerations (m/s^2, rad/s^2).
        """
        tau = np.asarray(tau, dtype=float)
        w = np.zeros(tau.shape[:-1] + (3,)) if base_wrench is None else np.asarray(base_wrench, dtype=float)
        return self.gain * np.concatenate([w, tau], axis=-1)

    def step(self, x, Q, dt, n_sub=1, perturbation=None) -> np.ndarray:
        """Fixed-step RK4 over dt in n_sub substeps with Q held (exact without Eq. 40): :func:`udesmc.sim.integrate.step`.

        Parameters
        ----------
        x : array_like (2N,) or (B, 2N)
            State at the start (m, rad; m/s, rad/s).
        Q : array_like (N,) or (B, N)
            Generalised forces held over the step (N, N m).
        dt : float
            Step (s).
        n_sub : int
            Number of RK4 substeps.
        perturbation : tuple, optional
            ``(amplitude (K,) rad/s^2, wavenumber 1/rad)`` of Eq. (40), or None.

        Returns
        -------
        ndarray, the shape of `x`
            The state after `dt`.
        """
        return integrate.step(self, x, Q, dt, n_sub, perturbation, compiled=False)

    def momentum(self, q, qd) -> np.ndarray:
        """(m qd_x0, m qd_y0, I qd_th0) of the base alone (the joints carry no momentum here).

        Parameters
        ----------
        q : array_like (..., N)
            Configuration (unused).
        qd : array_like (..., N)
            Speeds (m/s, rad/s).

        Returns
        -------
        ndarray (..., 3)
            kg m/s, kg m/s, kg m^2/s.
        """
        qd = np.asarray(qd, dtype=float)
        return qd[..., :3] / self.gain[:3]

    def generalized_inertia(self, q) -> np.ndarray:
        """diag(1 / gain) of the joints.

        Parameters
        ----------
        q : array_like (..., N)
            Configurations (only their batch shape is used).

        Returns
        -------
        ndarray (..., K, K)
            kg m^2.
        """
        q = np.asarray(q, dtype=float)
        return np.broadcast_to(np.diag(1.0 / self.gain[3:]), q.shape[:-1] + (self.n_joints,) * 2).copy()


def decoupled_setup(setup, gain=None):
    """A copy of `setup` whose true plant is :class:`DecoupledPlant` with joint gains `gain` (default b).

    Parameters
    ----------
    setup : ScenarioSetup
        The set-up to copy (controllers, references and limits are kept).
    gain : array_like (K,), optional
        True joint input gains (1/(kg m^2)); the default ``setup.b`` gives the controllers'
        own model (r = 1).

    Returns
    -------
    ScenarioSetup
        `robot` and `true_robot` replaced by the :class:`DecoupledPlant` (base gains 1).
    """
    K = setup.n_joints
    g = setup.b if gain is None else np.broadcast_to(np.asarray(gain, dtype=float), (K,))
    plant = DecoupledPlant(np.r_[np.ones(3), g])
    return dataclasses.replace(setup, robot=plant, true_robot=plant)
