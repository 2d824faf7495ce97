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
from ..util import ToDict
from ._threads import small_matrix_work
from .joint import LoopParameters

__all__ = ["ImplementedLoop", "implemented_loop", "realisation", "Realisation", "compose", "gain_modes",
           "REFERENCE_INPUTS"]

PLANT_STATES = ("theta", "theta_dot")
REFERENCE_INPUTS = ("ref_pos", "ref_vel", "ref_acc")


@dataclass(frozen=True)
class Realisation(ToDict):
    """The linear parts of K joints' controller blocks, read once (arrays per joint).

    Made by :func:`realisation`, composed into a loop by :func:`compose`. A joint has n = 2 + m
    states (theta rad, theta_dot rad/s, then the estimator's x_hat1 rad, x_hat2 rad/s, z rad/s).

    Attributes
    ----------
    law : ndarray (K, n)
        The acceleration command a = law . x (rad/s^2) on the joint's states, references zero:
        the linear part of Eq. (30), -kp theta - kv rate - d_hat, the rate the true theta_dot or
        the estimator's x_hat2, d_hat (the UDE's estimate) only with a UDE.
    feedforward : ndarray (K, 3)
        a += feedforward . (ref_pos rad, ref_vel rad/s, ref_acc rad/s^2): the rows (kp, kv, 1).
    A_e, B_e : ndarray (K, m, m), (K, m, 2)
        The continuous observer + UDE of each joint (Eq. 15, 29), inputs (theta rad, tau N m);
        m = 3, or 0 without estimator (the SMC baseline).
    est_gain : ndarray (K,)
        Diagonal of Q = S T, the estimators' torque input per unit a (coupled: `est_input` @ `torque`).
    b : ndarray (K,)
        The nominal input gains b_ii (1/(kg m^2)), Eq. (10) (for T when `torque` is None).
    torque : ndarray (K, K) or None
        T of tau = T a (Eq. 11); None: diag(1 / b).
    est_input : ndarray (K, K) or None
        S: the estimators are fed S tau (a nominal input matrix B0 transposed, as
        :meth:`udesmc.control.Controller.advance` does); None: the identity (fed tau).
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
        """K, the number of joints."""
        return int(self.law.shape[0])

    @property
    def n_states(self) -> int:
        """n, the number of states of one joint's loop (2, or 5 with an estimator)."""
        return int(self.law.shape[1])

    @property
    def states(self) -> tuple[str, ...]:
        """The n state names of one joint's loop."""
        return PLANT_STATES + (STATE_NAMES if self.A_e.shape[-1] else ())

    def torque_map(self) -> np.ndarray:
        """T (K, K), tau = T a.

        Returns
        -------
        ndarray (K, K)
            :attr:`torque`, or diag(1 / b) when it is None (N m per rad/s^2).
        """
        return np.diag(1.0 / self.b) if self.torque is None else self.torque

    def estimator_map(self) -> np.ndarray:
        """Q = S T (K, K): the estimators' torque input per unit a.

        Returns
        -------
        ndarray (K, K)
            :meth:`torque_map` premultiplied by :attr:`est_input` (itself when that is None).
        """
        T = self.torque_map()
        return T if self.est_input is None else self.est_input @ T

    def take(self, joints) -> "Realisation":
        """The realisation of `joints` (an index array or slice) alone, uncoupled.

        Parameters
        ----------
        joints : int array_like or slice
            Indices (from 0) of the joints kept.

        Returns
        -------
        Realisation
            The rows of the joints kept; `torque` and `est_input` cut to their rows and columns,
            so couplings with the joints left out are dropped.
        """
        idx = np.arange(self.n_joints)[joints]
        pick = lambda x: None if x is None else x[np.ix_(idx, idx)]  # noqa: E731
        return replace(self, law=self.law[idx], feedforward=self.feedforward[idx], A_e=self.A_e[idx],
                       B_e=self.B_e[idx], est_gain=self.est_gain[idx], b=self.b[idx], torque=pick(self.torque),
                       est_input=pick(self.est_input))

    def shared(self) -> bool:
        """True when every joint's loop is the same once b is divided out (see the module notes).

        Returns
        -------
        bool
            Whether the laws, feedforwards, estimator matrices (the torque column times
            :attr:`est_gain`) agree across joints to a relative 1e-13, and Q
            (:meth:`estimator_map`) is diagonal: then :func:`gain_modes` evaluates the coupled
            loop per joint. Always True for one joint.
        """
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
    source : udesmc.control.Controller, LoopParameters or Realisation
        The controller (SMC, PD + UDE, SMC + UDE) or the loop parameters read from one (a Realisation is
        returned as it is).
    linearise_switching : bool
        For a controller: take the switching term linearised (k sgn(s) ~ eta0 s,
        ``linear_feedback(True)``). LoopParameters carry their own choice.

    Returns
    -------
    Realisation
        The blocks' linear parts per joint. For LoopParameters: rate from the observer, UDE,
        tau = a / b, estimator fed tau.

    Raises
    ------
    DesignError
        For an object that is neither, or a controller without estimator that does not use the true rates,
        or an estimator that feeds the torque straight through to the command (an algebraic loop).
    """
    if isinstance(source, Realisation):
        return source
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
class ImplementedLoop(ToDict):
    """The linear loop as implemented, from :func:`implemented_loop`.

    Attributes
    ----------
    A : ndarray (..., K, n, n) per joint, or (..., K n, K n) coupled
        x' = A x + B ref + E d (continuous) or x_{k+1} = A x_k + B ref_k + E d_k (sampled, d held
        over the sample).
    B : ndarray (..., K, n, 3) or (..., K n, 3 K)
        Input of the references (ref_pos rad, ref_vel rad/s, ref_acc rad/s^2), per joint.
    E : ndarray (..., K, n, 1) or (..., K n, K)
        Input of the lumped disturbance d (rad/s^2), Eq. (27).
    joint_states : tuple of str
        The n state names of one joint.
    coupled : bool
        Whether A couples the joints (built with an input matrix; states joint by joint).
    sample_time : None, float or ndarray
        None (continuous) or T_s (s); per joint it may be an array broadcast against the joints.
    hold : str or None
        The sampled estimator's hold, ``"zoh"`` or ``"foh"``; None for a continuous loop.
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
        """Eigenvalues of A (1/s continuous; z sampled), shape A.shape[:-1].

        Returns
        -------
        ndarray A.shape[:-1]
            The eigenvalues (complex in general): continuous poles (1/s), or sampled poles z
            (dimensionless).
        """
        return np.linalg.eigvals(self.A)

    def spectrum(self) -> np.ndarray:
        """Continuous-time eigenvalues (1/s): those of A, or ln(z) / T_s for a sampled loop.

        Returns
        -------
        ndarray A.shape[:-1]
            The poles (1/s), complex for a sampled loop (the principal logarithm: imaginary
            parts within +-pi / T_s); each joint's own T_s when the sample time is per joint.
        """
        z = self.eigenvalues()
        if self.sample_time is None:
            return z
        ts = np.asarray(self.sample_time, dtype=float)
        if not self.coupled and ts.ndim:
            ts = ts[..., None]
        return np.log(z.astype(complex)) / ts


def compose(real: Realisation, input_matrix=None, r=1.0, sample_time=None, hold: str = "zoh") -> ImplementedLoop:
    """:func:`implemented_loop` on a :class:`Realisation` read before (e.g. batched over candidates).

    The plant is the double integrator of Eq. (26)-(28), theta'' = b_true tau + d: per joint
    theta'' = r a + d (tau = a / b, b_true = r b); coupled theta'' = M T a + d (tau = T a, Eq. 11). The estimators are driven by
    theta and by Q a (:meth:`Realisation.estimator_map`).

    Parameters
    ----------
    real : Realisation
        The controller's linear parts (:func:`realisation`).
    input_matrix : array_like (..., K, K), optional
        The coupled plant's M of theta'' = M tau + d (a stack is fine); None: each joint alone.
    r : float or array_like
        Per joint only: b_true / b, broadcast against the K joints (shape (..., K) or (..., 1));
        ignored with `input_matrix`.
    sample_time : float or array_like, optional
        T_s (s): the loop sampled (plant exact ZOH, estimator discretised with `hold`, torque and
        references held). Per joint it may broadcast like `r`; coupled, one value. None: continuous.
    hold : {"zoh", "foh"}
        The sampled estimator's treatment of the angle.

    Returns
    -------
    ImplementedLoop
        Per joint shape (..., K, n, n); coupled (..., K n, K n) with the states joint by joint.

    Raises
    ------
    DesignError
        For a hold not in ``HOLDS``, a sample time not finite and > 0 (or not scalar when coupled),
        or an input matrix not of shape (..., K, K).

    Examples
    --------
    >>> from udesmc.control import SMC
    >>> from udesmc.linear.loop import compose, realisation
    >>> real = realisation(SMC([2.0], [3.0], [0.0], [1.0]), linearise_switching=True)
    >>> compose(real, r=2.0).A[0].tolist()         # the plant twice as responsive as the nominal
    [[0.0, 1.0], [-12.0, -10.0]]
    """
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

    Parameters
    ----------
    input_matrices : array_like (..., K, K)
        The plant's M of theta'' = M tau + d, e.g. H*(q)^-1 (1/(kg m^2)), a stack of
        configurations or plants.
    torque_matrix : array_like (K, K)
        T of tau = T a (N m per rad/s^2).

    Returns
    -------
    lam : ndarray (..., K)
        Eigenvalues of P (dimensionless gain ratios); real when every imaginary part is below
        1e-12 times the largest magnitude, complex otherwise.
    V : ndarray (..., K, K)
        Eigenvectors, column k for lam[..., k] (real when lam is).
    V_inv : ndarray (..., K, K)
        The inverse of V.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.linear.loop import gain_modes
    >>> lam, V, V_inv = gain_modes(np.diag([2.0, 3.0]), np.diag([0.5, 0.5]))
    >>> sorted(lam.tolist())
    [1.0, 1.5]
    """
    P = np.asarray(input_matrices, dtype=float) @ np.asarray(torque_matrix, dtype=float)
    lam, V = np.linalg.eig(P)
    if np.all(np.abs(lam.imag) <= 1e-12 * np.abs(lam).max()):
        lam, V = lam.real, V.real
    return lam, V, np.linalg.inv(V)
