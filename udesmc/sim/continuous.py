"""The continuous-time closed loop of a controller WITH estimator states (observer + UDE).

The loop of the paper's Figure 2 with the estimator in continuous time, the loop that
:func:`udesmc.blocks.closed_loop` describes as python-control blocks: at every time t

* the estimator state e = (x_hat1, x_hat2, z) of each joint gives the observed rate
  x_hat2 (Eq. 30) and the UDE estimate d_hat = (x_hat2 - z) / t_f (Eq. 18);
* the law v of :func:`udesmc.control.smc.feedback_law` (Eq. 22 with a PD part) takes the
  measured angles, x_hat2 and the references; tau_cmd = M (v - d_hat) (Eq. 11, M the
  controller's ``torque_matrix()``), or the torque allocated under the limit for a controller
  with ``torque_limit`` (:func:`udesmc.control.allocation.allocate_torque`, as in its
  ``output``);
* the actuator clips to ``|tau| <= saturation`` and adds the load torque; the true plant moves
  by its forward dynamics (Eq. 1-6) with Eq. (40);
* the estimator moves by :meth:`udesmc.control.Estimator.derivative` (Eq. 14, 29) with the
  commanded or the saturated torque (the scenario's ``estimator_torque``; saturated with
  ``anti_windup``), mapped by B0 for a coupled nominal model (as ``Controller.advance`` does).

The state is y = (q, qd, e) with e ordered (x_hat1[0..K-1], x_hat2[...], z[...]); everything
starts at zero. :func:`udesmc.sim.engine.run_continuous` integrates it through the loop's one
definition (:func:`udesmc.sim.loop.cle_deriv`, compiled or in Python) with the arrays of
:meth:`EstimatorLoop.arguments`; :meth:`EstimatorLoop.derivative` is the same loop in numpy from the
estimator's own :meth:`~udesmc.control.Estimator.derivative`, the independent reference the tests
hold the definition to, and :meth:`EstimatorLoop.signals` gives the recorded signals.
"""

from __future__ import annotations

import numpy as np

from ..config.design import estimator_feed
from ..control.allocation import allocate_torque
from ..control.smc import feedback_law
from ..errors import ConfigError

__all__ = ["EstimatorLoop"]


class EstimatorLoop:
    """y' = f(t, y) of the plant and a controller's continuous estimator (module notes).

    Parameters
    ----------
    setup : ScenarioSetup
        The scenario (true plant, saturation, load, Eq. 40, references).
    controller : Controller
        A controller of :mod:`udesmc.control` with an estimator (PDUDE, SMCUDE).
    estimator_torque : {"commanded", "saturated"}, optional
        What the estimator takes; default the scenario's option.
    anti_windup : bool, optional
        Default the scenario's; True makes the estimator take the saturated torque.

    Attributes
    ----------
    n_plant : int
        2N, the plant's states at the front of y.
    n_states : int
        2N + 3K.

    Raises
    ------
    ConfigError
        If the controller has no estimator or law gains, or `estimator_torque` is unknown.
    """

    def __init__(self, setup, controller, estimator_torque: str | None = None, anti_windup: bool | None = None):
        est = getattr(controller, "estimator", None)
        if est is None or not hasattr(controller, "law_gains"):
            raise ConfigError("", "controller", getattr(controller, "name", controller),
                              "the continuous mode needs a controller with true joint rates (uses_true_rate) "
                              "or a controller of udesmc.control with an observer and UDE")
        opts = setup.scenario.structure
        feed = estimator_torque or opts.estimator_torque
        if feed not in ("commanded", "saturated"):
            raise ConfigError("", "estimator_torque", feed, "must be 'commanded' or 'saturated'")
        aw = opts.anti_windup if anti_windup is None else bool(anti_windup)
        self.setup, self.controller, self.estimator = setup, controller, est
        robot = setup.true_robot
        self.N, self.K = robot.n_dof, robot.n_joints
        if controller.n_joints != self.K:
            raise ConfigError("", "controller", controller.name, f"has {controller.n_joints} joints, the robot {self.K}")
        self.n_plant = 2 * self.N
        self.n_states = 2 * self.N + 3 * self.K
        self._gains = tuple(np.asarray(g, dtype=float) for g in controller.law_gains())
        self._MT = np.asarray(controller.torque_matrix(), dtype=float).T       # tau = a @ M^T
        B0 = getattr(controller, "input_matrix", None)
        self._B0 = None if B0 is None else np.asarray(B0, dtype=float)
        self._alloc_B = np.diag(controller.b) if self._B0 is None else self._B0
        self._limit = getattr(controller, "torque_limit", None)
        self._use_sat = estimator_feed(feed, aw) == "saturated"
        self._tf = np.asarray(est.tf, dtype=float)
        self._sat, self._load, self._pert = setup.saturation, setup.load_torque, setup.perturbation

    def arguments(self) -> dict:
        """The loop's arrays by the C names of :func:`udesmc.sim.loop.udesmc_cle_rk4` (the loop's one definition).

        Returns
        -------
        dict
            ``g`` (5, K) the law's gains; ``M`` (K, K) the torque map; ``B0`` (K, K) and ``limit`` (N m, 0 for
            none) the allocation; ``E`` (K, K) the map of the taken torque to the estimators' input; ``Ac``,
            ``Bc``, ``Cc`` (K, 3, 3), (K, 3, 2), (K, 2, 3) each joint's continuous estimator (states, inputs
            (theta, tau), outputs (rate, d_hat): :func:`udesmc.control.estimator.estimator_matrices`);
            ``sat``, ``load`` and ``use_sat``.
        """
        from ..control.estimator import estimator_matrices

        est, K = self.estimator, self.K
        A, B, C, _ = estimator_matrices(est.b, est.observer_gain, est.tf)
        c = np.ascontiguousarray
        return {"g": c(np.stack([np.broadcast_to(g, (K,)) for g in self._gains])), "M": c(self._MT.T), "B0": c(self._alloc_B, dtype=float),
                "limit": 0.0 if self._limit is None else float(self._limit),
                "E": c(np.eye(K) if self._B0 is None else self._B0), "Ac": c(np.broadcast_to(A, (K, 3, 3))),
                "Bc": c(np.broadcast_to(B, (K, 3, 2))), "Cc": c(np.broadcast_to(C, (K, 3, 3))[:, 1:]),
                "sat": float(self._sat), "load": c(np.broadcast_to(np.asarray(self._load, dtype=float), (K,))),
                "use_sat": int(self._use_sat)}

    def signals(self, Y, ref_pos, ref_vel, ref_acc) -> dict:
        """The loop's signals at states `Y` and references (rows broadcast together).

        Parameters
        ----------
        Y : ndarray (..., 2N + 3K)
            States (q, qd, e).
        ref_pos, ref_vel, ref_acc : ndarray (..., K)
            References (rad, rad/s, rad/s^2).

        Returns
        -------
        dict
            ``tau_cmd``, ``tau_sat``, ``tau_est`` (N m), ``rate_hat`` (rad/s), ``d_hat`` (rad/s^2),
            ``e`` (3, ..., K) the estimator state, each over the leading dimensions of `Y`.
        """
        N, K = self.N, self.K
        Y = np.asarray(Y, dtype=float)
        theta = Y[..., N - K:N]
        e = np.moveaxis(Y[..., 2 * N:].reshape(Y.shape[:-1] + (3, K)), -2, 0)
        rate_hat = e[1]
        d_hat = (e[1] - e[2]) / self._tf
        v, _ = feedback_law(theta, rate_hat, ref_pos, ref_vel, ref_acc, *self._gains)
        a = v - d_hat
        tau_cmd = a @ self._MT
        lim = self._limit
        if lim is not None:
            rows = tau_cmd.reshape(-1, K)
            over = np.flatnonzero(np.abs(rows).max(axis=1) > lim)
            if over.size:
                rows = rows.copy()
                flat = np.broadcast_to(a, tau_cmd.shape).reshape(-1, K)
                for i in over:
                    rows[i] = allocate_torque(self._alloc_B, flat[i], lim)
                tau_cmd = rows.reshape(tau_cmd.shape)
        tau_sat = np.clip(tau_cmd, -self._sat, self._sat)
        return {"tau_cmd": tau_cmd, "tau_sat": tau_sat, "tau_est": tau_sat if self._use_sat else tau_cmd,
                "rate_hat": rate_hat, "d_hat": d_hat, "e": e}

    def derivative(self, Y, ref_pos, ref_vel, ref_acc) -> np.ndarray:
        """y' at states `Y` (one state or a batch) under the references.

        Parameters
        ----------
        Y : ndarray (2N + 3K,) or (n, 2N + 3K)
        ref_pos, ref_vel, ref_acc : ndarray (K,)
            The references at the time of the derivative (rad, rad/s, rad/s^2).

        Returns
        -------
        ndarray
            The shape of `Y`.
        """
        N, K = self.N, self.K
        Y = np.asarray(Y, dtype=float)
        s = self.signals(Y, ref_pos, ref_vel, ref_acc)
        Q = np.zeros(Y.shape[:-1] + (N,))
        Q[..., N - K:] = s["tau_sat"] + self._load
        xdot = self.setup.true_robot.rhs(Y[..., :2 * N], Q, perturbation=self._pert)
        taken = s["tau_est"] if self._B0 is None else s["tau_est"] @ self._B0
        edot = self.estimator.derivative(s["e"], Y[..., N - K:N], taken)
        return np.concatenate([xdot, np.moveaxis(edot, 0, -2).reshape(Y.shape[:-1] + (3 * K,))], axis=-1)
