"""The loop as implemented: ONE composer of plant, estimator and controller.

:func:`implemented_loop` builds the closed loop the simulation runs, linearised, from the
controller's own realisation:

* the estimator's matrices, :func:`udesmc.control.estimator.estimator_matrices`, sampled with
  :func:`udesmc.control.estimator.discretise_matrices` (what :meth:`udesmc.control.Estimator.discretise`
  gives the simulation), or none for the SMC baseline (true rates, no UDE);
* the controller's linear feedback ``linear_feedback()`` (kp, kv of v_lin = ref_acc - kv (rate - ref_vel)
  - kp (theta - ref_pos)), its rate source (``uses_true_rate``: the true rate, otherwise the
  estimator's output x_hat2) and its UDE (``has_ude``: a = v_lin - d_hat, d_hat the estimator's output);
* its torque map ``torque_matrix()`` (tau = T a, Eq. 11) and what its estimator is fed
  (tau, or B0 tau with a nominal input matrix, as :meth:`udesmc.control.Controller.advance` does);
* the plant of Eq. (26)-(28), :func:`udesmc.control.observer.plant_matrices`, with the input gain
  r (per joint) or the input matrix M (coupled: theta'' = M tau + d), sampled exactly with ZOH.

A :class:`~udesmc.linear.joint.LoopParameters` stands for the controller it was read from
(rate from the observer, tau = a / b, estimator fed tau).

Per joint (``input_matrix=None``) the result holds one loop per joint, shape (..., K, n, n), with the
plant gain r times the nominal (r broadcasts against the joints; a sampled loop's sample time may
too). Coupled, it is one loop of K n states ordered joint by joint, shape (..., K n, K n), for each
input matrix of a stack (..., K, K). States per joint (theta, theta_dot, x_hat1, x_hat2, z), or
(theta, theta_dot) for the SMC baseline.

Joints that share one realisation (the same gains once b is divided out, as every candidate of
the design search) let the coupled loop be evaluated per joint: with P = M T = V diag(lambda) V^-1
the coupled matrix is I (x) A_q + P (x) G (A_q, G the joint's parts), similar through V (x) I to the
per-joint loops at r = lambda_k (for any P by its Schur form, for the eigenvalues). :func:`gain_modes`
gives (lambda, V, V^-1); :mod:`udesmc.linear.robustness` uses it and the tests check it against the
coupled composition.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..control import Controller
from ..control.estimator import OUTPUT_NAMES, STATE_NAMES, discretise_matrices, estimator_matrices, zoh
from ..control.observer import plant_matrices
from ..control._checks import HOLDS
from ..errors import DesignError
from ._threads import small_matrix_work
from .joint import LoopParameters

__all__ = ["ImplementedLoop", "implemented_loop", "realisation", "Realisation", "compose", "gain_modes",
           "REFERENCE_INPUTS"]

PLANT_STATES = ("theta", "theta_dot")
REFERENCE_INPUTS = ("ref_pos", "ref_vel", "ref_acc")


@dataclass(frozen=True)
class Realisation:
    """The linear parts of K joints' controller blocks, read once (arrays per joint).

    Attributes
    ----------
    law : (K, n) acceleration command a = law . x (references zero) on the joint's states, rad/s^2 per unit
    feedforward : (K, 3) a += feedforward . (ref_pos, ref_vel, ref_acc)
    A_e, B_e : (K, m, m), (K, m, 2) the estimator (inputs theta, tau), m = 3 or 0 (no estimator)
    est_gain : (K,) diagonal of Q = S T, the estimators' input per unit a (coupled: `est_input` @ `torque`)
    torque : (K, K) or None T of tau = T a (None: diag(1 / b) with `b`); est_input : (K, K) or None S (None: I)
    b : (K,) the nominal gains (for T when `torque` is None)
    """

    law: np.ndarray
    feedforward: np.ndarray
    A_e: np.ndarray
    B_e: np.ndarray
    est_gain: np.ndarray
    b: np.ndarray
    torque: np.ndarray | None = None
    est_input: np.ndarray | None = None

    @property
    def n_joints(self) -> int:
        return int(self.law.shape[0])

    @property
    def n_states(self) -> int:
        return int(self.law.shape[1])

    @property
    def states(self) -> tuple[str, ...]:
        return PLANT_STATES + (STATE_NAMES if self.A_e.shape[-1] else ())

    def torque_map(self) -> np.ndarray:
        """T (K, K), tau = T a."""
        return np.diag(1.0 / self.b) if self.torque is None else self.torque

    def estimator_map(self) -> np.ndarray:
        """Q = S T (K, K): the estimators' torque input per unit a."""
        T = self.torque_map()
        return T if self.est_input is None else self.est_input @ T

    def take(self, joints) -> "Realisation":
        """The realisation of `joints` (an index array or slice) alone, uncoupled."""
        idx = np.arange(self.n_joints)[joints]
        pick = lambda x: None if x is None else x[np.ix_(idx, idx)]  # noqa: E731
        return replace(self, law=self.law[idx], feedforward=self.feedforward[idx], A_e=self.A_e[idx],
                       B_e=self.B_e[idx], est_gain=self.est_gain[idx], b=self.b[idx], torque=pick(self.torque),
                       est_input=pick(self.est_input))

    def shared(self) -> bool:
        """True when every joint's loop is the same once b is divided out (see the module notes)."""
        if self.n_joints == 1:
            return True
        if self.torque is not None:
            Q = self.estimator_map()
            if np.any(np.abs(Q - np.diag(np.diag(Q))) > 1e-14 * np.abs(Q).max()):
                return False
        same = lambda x: bool(np.allclose(x, x[:1], rtol=1e-13, atol=0.0))  # noqa: E731
        return (same(self.law) and same(self.feedforward) and same(self.A_e)
                and same(self.B_e[..., 1] * self.est_gain[:, None]) and same(self.B_e[..., 0]))


def _law(kp, kv, uses_true_rate: bool, has_ude: bool, A_e, B_e, C_e, D_e):
    """The acceleration command's rows on (theta, theta_dot, estimator states), from the blocks."""
    K = kp.shape[0]
    _, _, _, Cp = plant_matrices(1.0)
    law_p = -kp[:, None] * Cp[0]                                   # - kp theta
    F_y = np.zeros((K, D_e.shape[-2]))                             # on the estimator outputs
    if uses_true_rate:
        law_p = law_p + np.outer(-kv, [0.0, 1.0])                   # - kv theta_dot (the true rate)
    else:
        F_y[:, OUTPUT_NAMES.index("x_hat2")] = -kv
    if has_ude:
        F_y[:, OUTPUT_NAMES.index("d_hat")] = -1.0
    if F_y.shape[1]:
        if np.any(np.einsum("ko,ko->k", F_y, D_e[..., 1]) != 0):
            raise DesignError("the estimator feeds the torque straight through: an algebraic loop the composer "
                              "does not solve")
        law_p = law_p + np.einsum("ko,ko->k", F_y, D_e[..., 0])[:, None] * Cp[0]
        law_e = np.einsum("ko,kos->ks", F_y, C_e)
    else:
        law_e = np.zeros((K, 0))
    return np.concatenate([law_p, law_e], axis=1)


def realisation(source, linearise_switching: bool = False) -> Realisation:
    """Read the linear parts of a controller (or of :class:`LoopParameters`) for :func:`compose`.

    Parameters
    ----------
    source : udesmc.control.Controller or LoopParameters
    linearise_switching : bool
        For a controller: take the switching term linearised (k sgn(s) ~ eta0 s,
        ``linear_feedback(True)``). LoopParameters carry their own choice.

    Raises
    ------
    DesignError
        For an object that is neither, or a controller without estimator that does not use the true rates.
    """
    if isinstance(source, LoopParameters):
        kp, kv = np.asarray(source.kp, float), np.asarray(source.kv, float)
        A_e, B_e, C_e, D_e = estimator_matrices(source.b, source.observer_gain(), source.tf)
        law = _law(kp, kv, False, True, A_e, B_e, C_e, D_e)
        return Realisation(law, np.stack([kp, kv, np.ones_like(kp)], axis=1), A_e, B_e, 1.0 / source.b,
                           np.asarray(source.b, dtype=float))
    if not isinstance(source, Controller):
        raise DesignError(f"expected a controller of udesmc.control or LoopParameters, got {type(source).__name__}")
    K = source.n_joints
    kp, kv = (np.asarray(x, dtype=float) for x in source.linear_feedback(linearise_switching))
    if source.estimator is None:
        if not source.uses_true_rate:
            raise DesignError(f"{source.name}: a controller without estimator must use the true rates")
        A_e, B_e, C_e, D_e = np.zeros((K, 0, 0)), np.zeros((K, 0, 2)), np.zeros((K, 0, 0)), np.zeros((K, 0, 2))
    else:
        est = source.estimator
        A_e, B_e, C_e, D_e = estimator_matrices(est.b, est.observer_gain, est.tf)
    law = _law(kp, kv, source.uses_true_rate, source.has_ude, A_e, B_e, C_e, D_e)
    T = np.asarray(source.torque_matrix(), dtype=float)
    S = None if source.input_matrix is None else np.asarray(source.input_matrix, dtype=float).T   # advance(): tau @ B0
    Q = T if S is None else S @ T
    return Realisation(law, np.stack([kp, kv, np.ones(K)], axis=1), A_e, B_e, np.diag(Q).copy(),
                       np.asarray(source.b, dtype=float), T, S)


def _plant_zoh(A, B, ts):
    """Exact ZOH of the plant: for the double integrator of Eq. (26)-(28) (A^2 = 0) the series of e^(A T)
    ends after two terms, Ad = I + A T and Bd = (I T + A T^2 / 2) B, for any batch of T; otherwise
    :func:`udesmc.control.estimator.zoh`."""
    if np.any(A @ A):
        return zoh(A, B, ts)
    t = np.asarray(ts, dtype=float)[..., None, None]
    n = A.shape[0]
    return np.eye(n) + A * t, (np.eye(n) * t + A * (0.5 * t * t)) @ B


def _parts(real: Realisation, sample_time, hold: str):
    """Per joint: own dynamics (..., K, n, n), plant input per unit acceleration (..., n), estimator input
    per unit of its torque input (..., K, n), disturbance input (..., n), theta row (2,) and the FOH
    coefficient of theta_{k+1} (..., K, m) or None. A sample time's last axis is the joints'."""
    Ap, Bp, Bd, Cp = plant_matrices(1.0)
    K, m = real.n_joints, real.A_e.shape[-1]
    if sample_time is None:
        ts_shape = ()
        phi, gam_p, gam_d = Ap, Bp[:, 0], Bd[:, 0]
        ad, bd_e, g1 = real.A_e, real.B_e, None
    else:
        ts = np.asarray(sample_time, dtype=float)
        ts_shape = ts.shape
        phi, gam = _plant_zoh(Ap, np.hstack([Bp, Bd]), ts)          # exact ZOH of the plant, tau and d held
        gam_p, gam_d = gam[..., 0], gam[..., 1]
        if m:
            ad, bd_e, g1 = discretise_matrices(real.A_e, real.B_e, ts, hold)
        else:
            ad, bd_e, g1 = real.A_e, real.B_e, None
    lead = np.broadcast_shapes(ts_shape, (K,))
    n = 2 + m
    own = np.zeros(lead + (n, n))
    own[..., :2, :2] = phi
    own[..., 2:, :2] = bd_e[..., :, :1] * Cp[0]                     # theta into the estimator
    own[..., 2:, 2:] = ad
    inj_p = np.zeros(ts_shape + (n,))
    inj_p[..., :2] = gam_p
    inj_e = np.zeros(lead + (n,))
    inj_e[..., 2:] = bd_e[..., :, 1]
    e_d = np.zeros(ts_shape + (n,))
    e_d[..., :2] = gam_d
    return own, inj_p, inj_e, e_d, Cp[0], g1


@dataclass(frozen=True)
class ImplementedLoop:
    """The linear loop as implemented, from :func:`implemented_loop`.

    Attributes
    ----------
    A : (..., K, n, n) per joint, or (..., K n, K n) coupled: x' = A x + B ref + E d (continuous) or
        x_{k+1} = A x_k + B ref_k + E d_k (sampled, d held over the sample)
    B : (..., K, n, 3) or (..., K n, 3 K): the references (ref_pos rad, ref_vel rad/s, ref_acc rad/s^2)
    E : (..., K, n, 1) or (..., K n, K): the disturbance d (rad/s^2)
    joint_states : the n state names of one joint; coupled : whether A couples the joints
    sample_time : None (continuous) or T_s (s); hold : the sampled estimator's hold
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    joint_states: tuple
    coupled: bool
    sample_time: object = None
    hold: str | None = None

    @property
    def states(self) -> list[str]:
        """State labels; coupled: joint by joint, ``theta[1]``, ``theta_dot[1]``, ..."""
        if not self.coupled:
            return list(self.joint_states)
        K = self.A.shape[-1] // len(self.joint_states)
        return [f"{s}[{i + 1}]" for i in range(K) for s in self.joint_states]

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A (1/s continuous; z sampled), shape A.shape[:-1]."""
        return np.linalg.eigvals(self.A)

    def spectrum(self) -> np.ndarray:
        """Continuous-time eigenvalues (1/s): those of A, or ln(z) / T_s for a sampled loop."""
        z = self.eigenvalues()
        if self.sample_time is None:
            return z
        ts = np.asarray(self.sample_time, dtype=float)
        if not self.coupled and ts.ndim:
            ts = ts[..., None]
        return np.log(z.astype(complex)) / ts


def compose(real: Realisation, input_matrix=None, r=1.0, sample_time=None, hold: str = "zoh") -> ImplementedLoop:
    """:func:`implemented_loop` on a :class:`Realisation` read before (e.g. batched over candidates)."""
    if hold not in HOLDS:
        raise DesignError(f"hold = {hold!r}: must be one of {', '.join(HOLDS)}")
    if sample_time is not None:
        ts = np.asarray(sample_time, dtype=float)
        if not np.all(np.isfinite(ts) & (ts > 0)):
            raise DesignError(f"sample_time = {sample_time!r}: must be finite and > 0 (s)")
        if input_matrix is not None and ts.ndim:
            raise DesignError("sample_time: a coupled loop takes one sample time")
    own, inj_p, inj_e, e_d, c_theta, g1 = _parts(real, sample_time, hold)
    law, ff = real.law, real.feedforward
    K, n = real.n_joints, real.n_states

    def complete(X, joint_axis):                 # FOH: theta_{k+1} completes the estimator's update
        if g1 is None:
            return X
        if joint_axis:
            theta_next = np.einsum("p,...ipkc->...ikc", c_theta, X[..., :, :2, :, :])
            X[..., :, 2:, :, :] += g1[:, :, None, None] * theta_next[..., :, None, :, :]
        else:
            theta_next = np.einsum("p,...pc->...c", c_theta, X[..., :2, :])
            X[..., 2:, :] += g1[..., :, None] * theta_next[..., None, :]
        return X

    if input_matrix is None:
        r = np.asarray(r)
        if r.dtype.kind not in "fc":
            r = r.astype(float)
        inj = r[..., None] * inj_p + real.est_gain[:, None] * inj_e      # (..., K, n)
        A = complete(own + inj[..., :, None] * law[:, None, :], False)
        B = complete(inj[..., :, None] * ff[:, None, :], False)
        E = complete(np.broadcast_to(e_d[..., :, None], A.shape[:-1] + (1,)).copy(), False)
        return ImplementedLoop(A, B, E, real.states, False, sample_time, hold if sample_time is not None else None)
    M = np.asarray(input_matrix)
    if M.shape[-2:] != (K, K):
        raise DesignError(f"input_matrix: expected (..., {K}, {K}), got shape {M.shape}")
    P = M @ real.torque_map()
    Q = real.estimator_map()
    eye = np.eye(K)
    inj = P[..., :, None, :, None] * inj_p[:, None, None] + Q[:, None, :, None] * inj_e[:, :, None, None]
    A = complete(eye[:, None, :, None] * own[:, :, None, :] + inj * law[None, None, :, :], True)
    B = complete(inj * ff[None, None, :, :], True)
    E = complete(np.broadcast_to(eye[:, None, :, None] * e_d[None, :, None, None], A.shape[:-1] + (1,)).copy(), True)
    lead = A.shape[:-4]
    return ImplementedLoop(A.reshape(lead + (K * n, K * n)), B.reshape(lead + (K * n, 3 * K)),
                           E.reshape(lead + (K * n, K)), real.states, True, sample_time,
                           hold if sample_time is not None else None)


@small_matrix_work
def implemented_loop(source, input_matrix=None, r=1.0, sample_time=None, hold: str = "zoh",
                     linearise_switching: bool = False) -> ImplementedLoop:
    """The closed loop as implemented: plant, estimator and controller composed from their blocks.

    Parameters
    ----------
    source : udesmc.control.Controller or LoopParameters
        The controller (SMC, PD + UDE, SMC + UDE; the SMC baseline has no estimator) or the
        parameters read from one.
    input_matrix : array_like (..., K, K), optional
        Couple the joints through the plant theta'' = M tau + d: the true robot's H*(q)^-1 (a stack of
        configurations or plants is fine). With LoopParameters of a coupled nominal model (b = 1) pass
        H*^-1 H0 (:func:`udesmc.linear.robustness.effective_input_matrices`). None: each joint alone.
    r : float or array_like
        Per joint only: the plant's input gain over the nominal one, r = b_true / b; broadcasts
        against the K joints (shape (..., K) or (..., 1)).
    sample_time : float, optional
        T_s (s): the loop sampled as the simulation runs it (estimator discretised with `hold`, torque
        and references held, plant exact ZOH). Per joint it may broadcast like `r`. None: continuous.
    hold : {"zoh", "foh"}
        The sampled estimator's treatment of the angle (:meth:`udesmc.control.Estimator.discretise`).
    linearise_switching : bool
        For a controller: k sgn(s) ~ eta0 s (``linear_feedback(True)``).

    Returns
    -------
    ImplementedLoop

    Raises
    ------
    DesignError
        For a bad hold, sample time, input matrix shape or source.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.control import SMC
    >>> from udesmc.linear.loop import implemented_loop
    >>> loop = implemented_loop(SMC([2.0], [3.0], [0.0], [1.0]), linearise_switching=True)
    >>> loop.A[0].tolist()                 # e'' + (lam + eta0) e' + lam eta0 e = 0
    [[0.0, 1.0], [-6.0, -5.0]]
    """
    return compose(realisation(source, linearise_switching), input_matrix, r, sample_time, hold)


def gain_modes(input_matrices, torque_matrix):
    """(lambda (..., K), V (..., K, K), V^-1) of P = M T for a stack of input matrices M (..., K, K).

    T is the controller's torque map (:meth:`Realisation.torque_map`). The joints' loops at r = lambda_k
    are the coupled loop in the coordinates (V^-1 (x) I) x when the joints share their realisation
    (:meth:`Realisation.shared`); lambda is real when M and T are symmetric positive definite
    (H*^-1 with diag(1/b)) or M is H*^-1 H0 with T = I.
    """
    P = np.asarray(input_matrices, dtype=float) @ np.asarray(torque_matrix, dtype=float)
    lam, V = np.linalg.eig(P)
    if np.all(np.abs(lam.imag) <= 1e-12 * np.abs(lam).max()):
        lam, V = lam.real, V.real
    return lam, V, np.linalg.inv(V)
