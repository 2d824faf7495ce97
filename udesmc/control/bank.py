"""Several controllers sampled together, vectorised over (controllers x joints).

A sampled study runs the paper's three controllers side by side on three plants.
Called one by one, a controller's ``output`` + ``advance`` costs 12-20 us a sample
here, nearly all of it the fixed cost of small numpy calls. The bank evaluates them
together with the same arithmetic:

* the laws: ONE call of :func:`udesmc.control.smc.feedback_law` on (B, K) arrays of
  every controller's :meth:`~udesmc.control.Controller.law_gains`;
* the estimators: ONE :class:`~udesmc.control.DiscreteEstimator` over B x K lanes
  (:meth:`~udesmc.control.DiscreteEstimator.stack`); a controller without estimator
  (the SMC baseline) has zero lanes and takes the true joint rates;
* Eq. (11): tau = (u_d + v) / b (or H0 (u_d + v) with a nominal input matrix) in one
  product; torque allocation for the controllers that ask for it, one by one.

Objects that are not :class:`~udesmc.control.Controller` (duck-typed controllers with
``output``/``advance``/``rate_hat``/``d_hat``), and subclasses that override the law or the
sampling, are called one by one inside the bank.
The tests compare the bank with the controllers' own ``output``/``advance`` sample by
sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DesignError
from .controllers import Controller, allocate_torque
from .estimator import DiscreteEstimator
from .smc import feedback_law

__all__ = ["ControllerBank", "PackedBank", "vectorisable"]


@dataclass(frozen=True)
class PackedBank:
    """A bank of B library controllers of K joints as C-contiguous arrays (the compiled sampled loop's view).

    The field names are the argument names of the compiled loop (``udesmc.sim.compiled``),
    which checks every array's dtype and shape before a call.

    Attributes
    ----------
    gains : ndarray (B, 5, K)
        Rows kp, kv, lam, D, eta0 of :func:`udesmc.control.smc.feedback_law`.
    M : ndarray (B, K, K)
        tau = M a, Eq. (11).
    E : ndarray (B, K, K)
        The estimator takes u_j = sum_i tau_i E[i, j] (identity, or B0).
    B0 : ndarray (B, K, K)
        The nominal input matrix (1/(kg m^2)) the torque allocation reads.
    limit : ndarray (B,)
        Torque-allocation limit (N m) of each controller; 0 for none (the actuator clips).
    true_rate : ndarray (B,) of C long
        1 for a controller that takes the true joint rates.
    Ad, Bd : ndarray (B, K, 3, 3), (B, K, 3, 2)
        The stacked estimator's discrete matrices (zeros for a controller without one).
    G1 : ndarray (B, K, 3) or None
        Its first-order-hold completion (None with a zero-order hold).
    Cd : ndarray (B, K, 2, 3)
        Its output rows (rate estimate, d_hat).
    xe : ndarray (B, K, 3)
        Its current state, advanced in place by the compiled loop.
    """

    gains: np.ndarray
    M: np.ndarray
    E: np.ndarray
    B0: np.ndarray
    limit: np.ndarray
    true_rate: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    G1: np.ndarray | None
    Cd: np.ndarray
    xe: np.ndarray


def vectorisable(c) -> bool:
    """Whether `c` is a library controller whose law is feedback_law with its law_gains (a subclass that
    overrides the law or the sampling is called one by one).

    Parameters
    ----------
    c : object
        A controller, library or duck-typed.

    Returns
    -------
    bool
        True if `c` is a :class:`~udesmc.control.Controller` whose type keeps the base class's
        law (``_feedback``), :meth:`~udesmc.control.Controller.output` and
        :meth:`~udesmc.control.Controller.advance`: the bank then evaluates it vectorised.
    """
    t = type(c)
    return (isinstance(c, Controller) and t._feedback is Controller._feedback and t.output is Controller.output
            and t.advance is Controller.advance)


class ControllerBank:
    """B controllers of K joints evaluated together.

    Per sample k: ``tau = bank.output(theta, ref_pos, ref_vel, ref_acc, true_rate)``
    (theta, true_rate (B, K); references (K,)) gives the commanded torques (B, K); then
    ``bank.advance(theta, tau_used)`` moves every estimator to k + 1. After ``output``,
    :attr:`rate_hat` and :attr:`d_hat` (B, K) are the rate and the UDE estimate each
    controller used at k.

    Parameters
    ----------
    controllers : sequence
        Library controllers (vectorised) and/or duck-typed ones (called one by one).
    n_joints : int
        K.
    """

    def __init__(self, controllers, n_joints: int):
        self.controllers = list(controllers)
        K = self.n_joints = int(n_joints)
        B = self.n_controllers = len(self.controllers)
        self.fast = [j for j, c in enumerate(self.controllers) if vectorisable(c)]
        self.slow = [j for j in range(B) if j not in self.fast]
        fast = [self.controllers[j] for j in self.fast]
        for c in fast:
            if c.n_joints != K:
                raise DesignError(f"controller {c.name!r} has {c.n_joints} joints, the bank {K}")
        self.rate_hat = np.zeros((B, K))
        self.d_hat = np.zeros((B, K))
        self._tau = np.zeros((B, K))
        # the rows of the vectorised members: all of them as a slice (views, no copies), else an index array
        self._idx = slice(None) if not self.slow else np.array(self.fast, dtype=int)
        self._alloc = [(i, c) for i, c in enumerate(fast) if c.torque_limit is not None]
        if not fast:
            return
        gains = np.array([[np.broadcast_to(np.asarray(g, dtype=float), (K,)) for g in c.law_gains()] for c in fast])
        self._gains = tuple(gains.transpose(1, 0, 2))            # kp, kv, lam, D, eta0: each (F, K)
        self._true = np.array([[float(c.uses_true_rate)] for c in fast])
        stateful = [c for c in fast if c._disc is not None]
        if any(c.sample_time is None for c in stateful):
            raise DesignError("every controller with an estimator needs a sample_time to run in a bank")
        ts = {c.sample_time for c in stateful}
        if len(ts) > 1:
            raise DesignError(f"controllers sampled at different periods {sorted(ts)} cannot share a bank")
        self._est = DiscreteEstimator.stack([c._disc for c in fast], K, ts.pop() if ts else 1.0)
        self._inv_b = np.array([c._inv_b for c in fast])
        self._M = np.array([c.torque_matrix() for c in fast])    # tau = M a, Eq. (11)
        eye = np.eye(K)                                         # the estimators take u = B0^T tau (identity: tau)
        self._E = np.array([eye if c.input_matrix is None else c.input_matrix for c in fast])
        self._coupled = any(c.input_matrix is not None for c in fast)

    @property
    def allocates(self) -> bool:
        """True if a member applies torque allocation (it then runs one by one after the law)."""
        return bool(self._alloc)

    def packed(self) -> PackedBank:
        """The bank as arrays for the compiled sampled loop (every member a library controller).

        Returns
        -------
        PackedBank
            Copies, except ``xe``: the estimator state the compiled loop advances.

        Raises
        ------
        DesignError
            If a member is not a library controller.
        """
        if self.slow:
            raise DesignError("packed(): every member must be a library controller")
        B, K = self.n_controllers, self.n_joints
        est = self._est
        f = lambda a: np.ascontiguousarray(a, dtype=float)
        B0 = np.array([c._B0 for c in self.controllers])
        limit = np.array([0.0 if c.torque_limit is None else c.torque_limit for c in self.controllers])
        return PackedBank(gains=f(np.stack(self._gains, 1)), M=f(self._M), E=f(self._E), B0=f(B0), limit=f(limit),
                          true_rate=np.ascontiguousarray(self._true[:, 0], dtype=np.dtype("l")),
                          Ad=f(est.Ad.reshape(B, K, 3, 3)), Bd=f(est.Bd.reshape(B, K, 3, 2)),
                          G1=None if est.theta_next is None else f(np.asarray(est.theta_next).reshape(B, K, 3)),
                          Cd=f(est.output_rows().reshape(B, K, 2, 3)), xe=f(est.lanes().reshape(B, K, 3)))

    def reset(self) -> None:
        """Zero every estimator (the paper's initial condition)."""
        for c in self.controllers:
            c.reset()
        if self.fast:
            self._est.reset()
        self.rate_hat[:] = 0.0
        self.d_hat[:] = 0.0

    def stop(self, j: int) -> None:
        """Controller j's plant stopped (diverged): zero its estimator lanes so they stay bounded.

        A controller called one by one is left as it is.

        Parameters
        ----------
        j : int
            The controller's index in the bank (0-based, the order of `controllers`).
        """
        if j in self.fast:
            lanes = self._est.state.reshape(3, -1, self.n_joints)
            lanes[:, self.fast.index(j)] = 0.0
            self._est._outputs()

    def output(self, theta, ref_pos, ref_vel, ref_acc, true_rate) -> np.ndarray:
        """Commanded torques (B, K) (N m), Eq. (11), at the current sample.

        The same arithmetic as each controller's :meth:`~udesmc.control.Controller.output`; sets
        :attr:`rate_hat` and :attr:`d_hat` to what each controller used.

        Parameters
        ----------
        theta : ndarray (B, K)
            Joint angles theta_k of each controller's plant at this sample (rad).
        ref_pos, ref_vel, ref_acc : array_like (K,)
            Reference angle (rad), rate (rad/s) and acceleration (rad/s^2) at this sample, the
            same for every controller.
        true_rate : ndarray (B, K)
            True joint rates of each plant (rad/s); only the controllers on the true rates
            (``uses_true_rate``) read their row.

        Returns
        -------
        ndarray (B, K)
            The commanded torques (N m), allocated under the limit for the members with a
            ``torque_limit``. The bank's own buffer, overwritten by the next call: copy it to keep it.
        """
        tau = self._tau
        if self.fast:
            idx, K, est = self._idx, self.n_joints, self._est
            th = theta[idx]
            if est.theta_next is not None:
                est.complete(th.reshape(-1))
            # a controller without estimator has zero lanes: its rate is the true one, its d_hat zero
            rate = true_rate[idx] * self._true + est.rate_hat.reshape(-1, K)
            dh = est.d_hat.reshape(-1, K)
            a = feedback_law(th, rate, ref_pos, ref_vel, ref_acc, *self._gains)[0] - dh
            t = np.matmul(self._M, a[..., None])[..., 0] if self._coupled else a * self._inv_b
            for i, c in self._alloc:
                if np.abs(t[i]).max() > c.torque_limit:
                    t[i] = allocate_torque(c._B0, a[i], c.torque_limit)
            tau[idx], self.rate_hat[idx], self.d_hat[idx] = t, rate, dh
        for j in self.slow:
            c = self.controllers[j]
            tau[j] = c.output(theta[j], ref_pos, ref_vel, ref_acc,
                              true_rate=true_rate[j] if getattr(c, "uses_true_rate", False) else None)
            self.rate_hat[j] = c.rate_hat
            self.d_hat[j] = c.d_hat
        return tau

    def advance(self, theta, tau_used) -> None:
        """Move every estimator over one sample with theta (B, K) and the torques it takes (B, K).

        Parameters
        ----------
        theta : ndarray (B, K)
            The joint angles given to :meth:`output` at this sample (rad).
        tau_used : ndarray (B, K)
            The torque each controller's estimator takes over the sample (N m): commanded or
            saturated, the caller's choice (with a nominal input matrix the estimator takes
            a = B0 tau_used, as :meth:`~udesmc.control.Controller.advance`).
        """
        if self.fast:
            idx = self._idx
            u = tau_used[idx]
            if self._coupled:
                u = np.matmul(u[:, None, :], self._E)[:, 0, :]
            self._est.step(theta[idx].reshape(-1), u.reshape(-1))
        for j in self.slow:
            self.controllers[j].advance(theta[j], tau_used[j])
