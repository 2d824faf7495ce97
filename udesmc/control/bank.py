"""Several controllers as the arrays of the sampled closed loop (:mod:`udesmc.sim.loop`).

A sampled study runs several controllers side by side, each on its own plant, in one loop. The
bank turns B library controllers of K joints into that loop's data (:class:`PackedBank`):

* the laws: every controller's :meth:`~udesmc.control.Controller.law_gains` (the gains of
  :func:`udesmc.control.smc.feedback_law`);
* the estimators: ONE :class:`~udesmc.control.DiscreteEstimator` over B x K lanes
  (:meth:`~udesmc.control.DiscreteEstimator.stack`), its discrete matrices and state; a
  controller without estimator (the SMC baseline) has zero lanes and takes the true joint rates;
* Eq. (11): the torque map M (tau = M a; diag(1/b) or H0), the estimators' input map E, and the
  torque limit of the controllers that allocate.

Objects that are not :class:`~udesmc.control.Controller` (duck-typed controllers with
``output``/``advance``/``rate_hat``/``d_hat``), and subclasses that override the law or the
sampling, are listed in :attr:`ControllerBank.slow`: the loop calls them one by one (its Python
backend only). The tests compare the loop with the controllers' own ``output``/``advance``
sample by sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DesignError
from .controllers import Controller
from .estimator import DiscreteEstimator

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
    """B controllers of K joints as the data of one sampled loop (:meth:`packed`).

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
        self._M = np.array([c.torque_matrix() for c in fast])    # tau = M a, Eq. (11)
        eye = np.eye(K)                                         # the estimators take u = B0^T tau (identity: tau)
        self._E = np.array([eye if c.input_matrix is None else c.input_matrix for c in fast])

    def packed(self) -> PackedBank:
        """The bank as arrays for the sampled loop (:mod:`udesmc.sim.loop`).

        A member that is not a library controller (:attr:`slow`) gets neutral rows (zero gains and
        estimator, identity torque map, no allocation): the loop calls its own ``output`` and
        ``advance`` instead (the Python backend only).

        Returns
        -------
        PackedBank
            Copies, except ``xe``: the estimator state the loop advances.
        """
        B, K = self.n_controllers, self.n_joints
        f = lambda a: np.ascontiguousarray(a, dtype=float)
        eye = np.eye(K)
        gains, M, E, B0 = np.zeros((B, 5, K)), np.tile(eye, (B, 1, 1)), np.tile(eye, (B, 1, 1)), np.tile(eye, (B, 1, 1))
        limit, true_rate = np.zeros(B), np.zeros(B, dtype=np.dtype("l"))
        Ad, Bd, Cd, xe = np.zeros((B, K, 3, 3)), np.zeros((B, K, 3, 2)), np.zeros((B, K, 2, 3)), np.zeros((B, K, 3))
        G1 = None
        if self.fast:
            F, idx, est = len(self.fast), self.fast, self._est
            fast = [self.controllers[j] for j in idx]
            gains[idx] = np.stack(self._gains, 1)
            M[idx], E[idx] = self._M, self._E
            B0[idx] = np.array([c._B0 for c in fast])
            limit[idx] = [0.0 if c.torque_limit is None else c.torque_limit for c in fast]
            true_rate[idx] = self._true[:, 0]
            Ad[idx], Bd[idx] = est.Ad.reshape(F, K, 3, 3), est.Bd.reshape(F, K, 3, 2)
            Cd[idx], xe[idx] = est.output_rows().reshape(F, K, 2, 3), est.lanes().reshape(F, K, 3)
            if est.theta_next is not None:
                G1 = np.zeros((B, K, 3))
                G1[idx] = np.asarray(est.theta_next).reshape(F, K, 3)
        return PackedBank(gains=f(gains), M=f(M), E=f(E), B0=f(B0), limit=f(limit),
                          true_rate=np.ascontiguousarray(true_rate), Ad=f(Ad), Bd=f(Bd),
                          G1=None if G1 is None else f(G1), Cd=f(Cd), xe=f(xe))

    def reset(self) -> None:
        """Zero every estimator (the paper's initial condition): each controller's and the stack's."""
        for c in self.controllers:
            c.reset()
        if self.fast:
            self._est.reset()
