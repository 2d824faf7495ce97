"""The robust velocity observer (Eq. 29) and the UDE (Eq. 14-18) as ONE linear system per joint.

States (x_hat1 rad, x_hat2 rad/s, z rad/s); inputs (theta rad, tau N m);
outputs (x_hat1, x_hat2, d_hat rad/s^2). The UDE takes the observer's rate
x_hat2 (only positions are measured) and its estimate d_hat feeds the observer:

    x_hat1' = x_hat2 + beta1 (theta - x_hat1)
    x_hat2' = b tau + d_hat + beta2 (theta - x_hat1)
    z'      = b tau + d_hat,          d_hat = (x_hat2 - z) / t_f.

The matrices are composed from :func:`udesmc.control.observer.observer_matrices`
and :func:`udesmc.control.ude.ude_matrices`, so each equation lives in one place.

Consequence (why the loop "as implemented" differs from Eq. 38): x_hat2 - z
obeys (x_hat2 - z)' = beta2 (theta - x_hat1), hence d_hat' = (beta2 / t_f) e_o1
with e_o1 = theta - x_hat1. The observer and estimation errors (e_o, d_tilde)
then satisfy (plant theta'' = b tau + d)

    e_o1' = -beta1 e_o1 + e_o2,  e_o2' = -beta2 e_o1 + d_tilde,  d_tilde' = -(beta2/t_f) e_o1 + d',

whose characteristic polynomial is s^3 + beta1 s^2 + beta2 s + beta2 / t_f,
not (s^2 + beta1 s + beta2)(s + 1/t_f) as Eq. (38)-(39) assume (they take the
UDE fed by the true rate, Eq. 35). The estimator matrix A_est has the same
characteristic polynomial (it is the error system seen from the estimator side).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from ..errors import DesignError
from ._checks import HOLDS, as_joint_array, check_positive, positive_scalar
from .observer import observer_gain, observer_matrices
from .ude import ude_matrices

__all__ = ["Estimator", "DiscreteEstimator", "estimator_matrices", "zoh", "foh", "discretise_matrices"]

STATE_NAMES = ("x_hat1", "x_hat2", "z")
INPUT_NAMES = ("theta", "tau")
OUTPUT_NAMES = ("x_hat1", "x_hat2", "d_hat")


def _blocks(rows, shape):
    """np.block over the last two axes, each block broadcast to the leading `shape`."""
    return np.concatenate([np.concatenate([np.broadcast_to(m, shape + m.shape[-2:]) for m in row], axis=-1)
                           for row in rows], axis=-2)


def estimator_matrices(b, gain, tf):
    """Continuous-time (A, B, C, D) of the observer + UDE of one joint, or of a batch of joints.

    Parameters
    ----------
    b : float or array_like (...,)
        Nominal input gain (1/(kg m^2)), Eq. (10).
    gain : array_like (2,) or (..., 2)
        Observer gain [beta1 (1/s), beta2 (1/s^2)].
    tf : float or array_like (...,)
        UDE filter time constant t_f (s).

    Returns
    -------
    A (..., 3, 3), B (..., 3, 2), C (..., 3, 3), D (..., 3, 2)
        With the broadcast leading dimensions of the arguments (none for scalars).

    Examples
    --------
    >>> from udesmc.control.estimator import estimator_matrices
    >>> A, B, C, D = estimator_matrices(2.0, [75.0, 1100.0], 0.05)
    >>> A.tolist()
    [[-75.0, 1.0, 0.0], [-1100.0, 20.0, -20.0], [0.0, 20.0, -20.0]]
    >>> B.tolist()
    [[75.0, 0.0], [1100.0, 2.0], [0.0, 2.0]]
    """
    a_o, b_o, _ = observer_matrices(b, gain)            # inputs theta, tau, d_hat
    a_u, b_u, c_u, d_u = ude_matrices(b, tf)           # inputs rate, tau
    shape = np.broadcast_shapes(a_o.shape[:-2], a_u.shape[:-2])
    sel_rate = np.array([[0.0, 1.0]])                   # rate = x_hat2
    bo_th, bo_tau, bo_d = b_o[..., :1], b_o[..., 1:2], b_o[..., 2:3]
    du_r, du_t = d_u[..., :1], d_u[..., 1:2]
    bu_r, bu_t = b_u[..., :1], b_u[..., 1:2]
    zero = np.zeros((1, 1))
    A = _blocks([[a_o + bo_d @ du_r @ sel_rate, bo_d @ c_u], [bu_r @ sel_rate, a_u]], shape)
    B = _blocks([[bo_th, bo_tau + bo_d @ du_t], [zero, bu_t]], shape)
    C = _blocks([[np.eye(2), np.zeros((2, 1))], [du_r @ sel_rate, c_u]], shape)
    D = _blocks([[np.zeros((2, 2))], [zero, du_t]], shape)
    return A, B, C, D


def _times(sample_time, shape):
    ts = np.asarray(sample_time, dtype=float)
    if not np.all(np.isfinite(ts) & (ts > 0)):
        raise DesignError(f"sample_time = {sample_time!r}: must be finite and > 0")
    return np.broadcast_to(ts, np.broadcast_shapes(shape, ts.shape))


def zoh(A, B, sample_time) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: Ad = e^(A T), Bd = int_0^T e^(A s) ds B.

    Uses the exponential of the augmented matrix [[A, B], [0, 0]] T, one stacked call for a batch:
    A (..., n, n), B (..., n, m) and `sample_time` (s, scalar or (...,)) broadcast.
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = B.shape[-2:]
    ts = _times(sample_time, np.broadcast_shapes(A.shape[:-2], B.shape[:-2]))
    aug = np.zeros(ts.shape + (n + m, n + m))
    aug[..., :n, :n], aug[..., :n, n:] = A, B
    e = expm(aug * ts[..., None, None])
    return e[..., :n, :n], e[..., :n, n:]


def foh(A, B, sample_time) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact first-order-hold (triangle) discretisation: x_{k+1} = Ad x_k + G0 u_k + G1 u_{k+1}.

    The input is taken linear between u_k and u_{k+1} over the sample. From the exponential
    of [[A, B, 0], [0, 0, I / T], [0, 0, 0]] T: its blocks E12 = int_0^T e^(A s) ds B and
    E13 (the response to the ramp) give G0 = E12 - E13, G1 = E13 (G0 + G1 is the ZOH input matrix).
    Batched like :func:`zoh`.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.control.estimator import foh
    >>> Ad, G0, G1 = foh(np.zeros((1, 1)), np.ones((1, 1)), 0.5)   # x' = u: trapezoidal rule
    >>> float(G0[0, 0]), float(G1[0, 0])
    (0.25, 0.25)
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = B.shape[-2:]
    ts = _times(sample_time, np.broadcast_shapes(A.shape[:-2], B.shape[:-2]))
    aug = np.zeros(ts.shape + (n + 2 * m, n + 2 * m))
    aug[..., :n, :n], aug[..., :n, n:n + m] = A, B
    aug[..., n:n + m, n + m:] = np.eye(m) / ts[..., None, None]
    e = expm(aug * ts[..., None, None])
    e12, e13 = e[..., :n, n:n + m], e[..., :n, n + m:]
    return e[..., :n, :n], e12 - e13, e13


def discretise_matrices(A, B, sample_time, hold: str = "zoh"):
    """The estimator (A, B) with inputs (theta, tau) sampled at T_s: (Ad, Bd, G1), batched like :func:`zoh`.

    The torque is held over the sample; theta is held too ("zoh", G1 None) or taken linear between
    theta_k and theta_{k+1} ("foh": the theta column of Bd is G0 and G1 multiplies theta_{k+1}).
    :meth:`Estimator.discretise` and the linear analysis both use it.
    """
    if hold not in HOLDS:
        raise DesignError(f"hold = {hold!r}: must be one of {', '.join(HOLDS)}")
    ad, bd = zoh(A, B, sample_time)
    if hold == "zoh":
        return ad, bd, None
    _, g0, g1 = foh(A, np.asarray(B, dtype=float)[..., :1], sample_time)
    bd = bd.copy()
    bd[..., 0] = g0[..., 0]
    return ad, bd, g1[..., 0]


class Estimator:
    """Observer + UDE of K joints in continuous time.

    Parameters
    ----------
    b : array_like (K,)
        Nominal input gains (1/(kg m^2)), > 0.
    observer_gain : array_like (K, 2)
        [beta1, beta2] per joint (see :func:`udesmc.control.observer.observer_gain`).
    tf : array_like (K,)
        UDE time constants t_f (s), > 0.

    Examples
    --------
    >>> from udesmc.control.estimator import Estimator
    >>> est = Estimator.from_poles([2.0], [[-20.0, -55.0]], [0.05])
    >>> est.charpoly(0).tolist()          # s^3 + beta1 s^2 + beta2 s + beta2/tf
    [1.0, 75.0, 1100.0, 22000.0]
    """

    def __init__(self, b, observer_gain, tf):
        self.b = check_positive(b, "b")
        k = self.b.shape[0]
        gain = np.asarray(observer_gain, dtype=float)
        if gain.shape != (k, 2) or not np.all(np.isfinite(gain)):
            raise DesignError(f"observer_gain: expected {k} finite pairs [beta1, beta2], got {observer_gain!r}")
        if np.any(gain <= 0):
            j = int(np.flatnonzero(np.any(gain <= 0, axis=1))[0])
            raise DesignError(f"observer_gain[joint {j + 1}] = {gain[j].tolist()}: beta1 and beta2 must be > 0 "
                              "(otherwise A - L C is not Hurwitz)")
        self.observer_gain = gain
        self.tf = check_positive(tf, "tf", k)
        self.n_joints = k

    @classmethod
    def from_poles(cls, b, observer_poles, tf) -> "Estimator":
        """Estimator whose observer A - L C has `observer_poles` (K, 2), Eq. (29)."""
        b = check_positive(b, "b")
        poles = np.asarray(observer_poles, dtype=complex)
        if poles.ndim == 1:
            poles = np.broadcast_to(poles, (b.shape[0], poles.shape[0]))
        return cls(b, observer_gain(poles), as_joint_array(tf, "tf", b.shape[0]))

    def matrices(self, joint: int):
        """Continuous (A, B, C, D) of joint `joint` (0-based)."""
        return estimator_matrices(self.b[joint], self.observer_gain[joint], self.tf[joint])

    def charpoly(self, joint: int) -> np.ndarray:
        """[1, beta1, beta2, beta2 / tf]: det(sI - A) of the estimator of `joint` (closed form)."""
        beta1, beta2 = self.observer_gain[joint]
        return np.array([1.0, beta1, beta2, beta2 / self.tf[joint]])

    def linear_system(self, joint: int, name: str = "estimator"):
        """The estimator of `joint` as a named ``control.StateSpace`` (inputs theta, tau)."""
        import control as ct

        A, B, C, D = self.matrices(joint)
        return ct.ss(A, B, C, D, inputs=list(INPUT_NAMES), outputs=list(OUTPUT_NAMES),
                     states=list(STATE_NAMES), name=name)

    def derivative(self, state, theta, tau) -> np.ndarray:
        """Continuous-time state derivative, `state` shape (3, K) = (x_hat1, x_hat2, z) rows."""
        x1, x2, z = state
        beta1, beta2 = self.observer_gain.T
        d_hat = (x2 - z) / self.tf
        e = theta - x1
        return np.stack([x2 + beta1 * e, self.b * tau + d_hat + beta2 * e, self.b * tau + d_hat])

    def discretise(self, sample_time: float, hold: str = "zoh") -> "DiscreteEstimator":
        """Exact discretisation at `sample_time` (s); the torque is always held over a sample.

        hold : "zoh" (the paper's runs: theta held over the sample too, which lags the angle by
            about half a sample) or "foh" (theta taken linear between theta_k and theta_{k+1}, a
            current estimator: the update from k to k+1 is completed when theta_{k+1} is measured,
            see :class:`DiscreteEstimator`).
        """
        ts = positive_scalar(sample_time, "sample_time")
        A, B, _, _ = estimator_matrices(self.b, self.observer_gain, self.tf)
        ad, bd, gb = discretise_matrices(A, B, ts, hold)
        return DiscreteEstimator(self, ts, ad, bd, gb)


class DiscreteEstimator:
    """The estimator sampled at T_s; state initially zero.

    With zero-order hold (``theta_next`` None) :meth:`step` is the whole update
    x_{k+1} = Ad x_k + Bd [theta_k, tau_k]. With first-order hold on theta
    (``theta_next`` = G1, the coefficient of theta_{k+1}) :meth:`step` computes
    Ad x_k + G0 theta_k + Bd_tau tau_k and :meth:`complete` adds G1 theta_{k+1}
    once theta_{k+1} is measured (the controller calls it at the start of its output).

    Attributes
    ----------
    Ad : ndarray (K, 3, 3), Bd : ndarray (K, 3, 2)
        Per-joint discrete matrices (inputs theta, tau; with FOH the theta column is G0).
    theta_next : ndarray (K, 3) or None
        G1 of the first-order hold.
    x_hat1, rate_hat, d_hat : ndarray (K,)
        Current outputs (rad, rad/s, rad/s^2).
    """

    def __init__(self, continuous: Estimator | None, sample_time: float, ad: np.ndarray, bd: np.ndarray,
                 theta_next: np.ndarray | None = None, inv_tf: np.ndarray | None = None):
        self.continuous, self.sample_time, self.Ad, self.Bd = continuous, sample_time, ad, bd
        self.theta_next = theta_next
        self.hold = "zoh" if theta_next is None else "foh"
        k = ad.shape[0]
        self.n_joints = k
        # one block matrix acting on [x_hat1 (K), x_hat2 (K), z (K), theta (K), tau (K)]
        big = np.zeros((3 * k, 5 * k))
        idx = np.arange(k)
        for i in range(3):
            for j in range(3):
                big[i * k + idx, j * k + idx] = ad[:, i, j]
            for j in range(2):
                big[i * k + idx, (3 + j) * k + idx] = bd[:, i, j]
        self._big = big
        self._gb = None if theta_next is None else np.asarray(theta_next, dtype=float).T.reshape(3 * k)
        self._pending = False
        self._theta3 = np.zeros(3 * k)
        self._buf = np.zeros(5 * k)
        self._inv_tf = 1.0 / continuous.tf if inv_tf is None else np.asarray(inv_tf, dtype=float)
        self.state = np.zeros(3 * k)
        self.reset()

    @classmethod
    def stack(cls, parts, n_joints: int, sample_time: float) -> "DiscreteEstimator":
        """ONE estimator whose lanes are those of `parts` side by side (B * K lanes).

        A part None (a controller without estimator) contributes K lanes with zero
        matrices: their state stays zero, so their rate_hat and d_hat are zero. With any
        part on first-order hold the stack is too (the others with G1 = 0), which gives
        every part its own update. Used by :class:`udesmc.control.bank.ControllerBank`.
        """
        k = int(n_joints)
        ad, bd, g1, inv_tf = [], [], [], []
        for d in parts:
            if d is not None and (d.n_joints != k or d.sample_time != sample_time):
                raise DesignError(f"cannot stack an estimator of {d.n_joints} joints at {d.sample_time} s "
                                  f"with {k} joints at {sample_time} s")
            ad.append(np.zeros((k, 3, 3)) if d is None else d.Ad)
            bd.append(np.zeros((k, 3, 2)) if d is None else d.Bd)
            g1.append(np.zeros((k, 3)) if d is None or d.theta_next is None else d.theta_next)
            inv_tf.append(np.zeros(k) if d is None else d._inv_tf)
        foh_any = any(d is not None and d.theta_next is not None for d in parts)
        return cls(None, sample_time, np.concatenate(ad), np.concatenate(bd),
                   np.concatenate(g1) if foh_any else None, np.concatenate(inv_tf))

    def reset(self) -> None:
        """Zero state (the paper's initial condition for the observer)."""
        self.state = np.zeros(3 * self.n_joints)
        self._pending = False
        self._outputs()

    def _outputs(self) -> None:
        k = self.n_joints
        self.x_hat1 = self.state[:k]
        self.rate_hat = self.state[k:2 * k]
        self.d_hat = (self.rate_hat - self.state[2 * k:]) * self._inv_tf

    def output_rows(self) -> np.ndarray:
        """(K, 2, 3): per lane the rows giving (rate_hat, d_hat) from the state (x_hat1, x_hat2, z):
        rate_hat = x_hat2 and d_hat = (x_hat2 - z) / t_f (Eq. 18), the outputs of :meth:`_outputs`
        as a matrix (the compiled sampled loop takes them as data)."""
        rows = np.zeros((self.n_joints, 2, 3))
        rows[:, 0, 1] = 1.0
        rows[:, 1, 1], rows[:, 1, 2] = self._inv_tf, -self._inv_tf
        return rows

    def lanes(self) -> np.ndarray:
        """The state as (K, 3) rows (x_hat1, x_hat2, z) per lane (a copy)."""
        return self.state.reshape(3, self.n_joints).T.copy()

    def step(self, theta, tau) -> None:
        """Advance one sample with theta (rad) and tau (N m) held, shape (K,)."""
        k = self.n_joints
        buf = self._buf
        buf[:3 * k] = self.state
        buf[3 * k:4 * k] = theta
        buf[4 * k:] = tau
        self.state = self._big @ buf
        if self._gb is not None:
            self._pending = True
        self._outputs()

    def complete(self, theta) -> None:
        """First-order hold: add G1 theta_{k+1} (rad) to the update begun by :meth:`step` (no-op otherwise)."""
        if self._pending:
            k = self.n_joints
            tb = self._theta3
            tb[:k] = theta
            tb[k:2 * k] = theta
            tb[2 * k:] = theta
            tb *= self._gb
            self.state += tb
            self._pending = False
            self.d_hat = (self.rate_hat - self.state[2 * k:]) * self._inv_tf
