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

from ..errors import DesignError
from ..model.dense import expm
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
        UDE filter time constant t_f (s), Eq. (15); the leading dimensions broadcast against those of `b`.

    Returns
    -------
    A : ndarray (..., 3, 3)
        States (x_hat1 rad, x_hat2 rad/s, z rad/s).
    B : ndarray (..., 3, 2)
        Inputs (theta rad, tau N m).
    C : ndarray (..., 3, 3)
        Outputs (x_hat1, x_hat2, d_hat rad/s^2).
    D : ndarray (..., 3, 2)
        Each with the broadcast leading dimensions of the arguments (none for scalars).

    Raises
    ------
    DesignError
        If `b` or `tf` is not finite and > 0.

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

    Uses the exponential of the augmented matrix [[A, B], [0, 0]] T, one stacked call for a batch.

    Parameters
    ----------
    A : ndarray (..., n, n)
        Continuous-time state matrix (1/s).
    B : ndarray (..., n, m)
        Continuous-time input matrix.
    sample_time : float or ndarray (...,)
        Sample time T (s); broadcasts against the leading dimensions of `A` and `B`.

    Returns
    -------
    Ad : ndarray (..., n, n)
    Bd : ndarray (..., n, m)

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.control.estimator import zoh
    >>> Ad, Bd = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), 0.5)
    >>> Ad.tolist(), Bd.ravel().tolist()        # double integrator: [[1, T], [0, 1]], [T^2/2, T]
    ([[1.0, 0.5], [0.0, 1.0]], [0.125, 0.5])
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

    Parameters
    ----------
    A : ndarray (n, n)
        Continuous-time state matrix (1/s).
    B : ndarray (n, m)
        Continuous-time input matrix.
    sample_time : float
        Sample time T (s).

    Returns
    -------
    Ad : ndarray (n, n)
        e^(A T).
    G0 : ndarray (n, m)
        Coefficient of u_k.
    G1 : ndarray (n, m)
        Coefficient of u_{k+1}.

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

    Parameters
    ----------
    A : ndarray (..., 3, 3)
        The estimator's continuous state matrix (1/s), :func:`estimator_matrices`.
    B : ndarray (..., 3, 2)
        Its input matrix, inputs (theta rad, tau N m).
    sample_time : float or ndarray (...,)
        T_s (s).
    hold : {"zoh", "foh"}
        How theta is taken between samples.

    Returns
    -------
    Ad : ndarray (..., 3, 3)
    Bd : ndarray (..., 3, 2)
        Inputs (theta_k, tau_k); with "foh" the theta column is G0.
    G1 : ndarray (..., 3) or None
        What multiplies theta_{k+1} ("foh"); None with "zoh".

    Raises
    ------
    DesignError
        If `hold` is not "zoh" or "foh".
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

    Raises
    ------
    DesignError
        If a gain b or t_f is not finite and > 0, or `observer_gain` is not K finite pairs of
        positive numbers (otherwise A - L C is not Hurwitz).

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
        """Estimator whose observer A - L C has `observer_poles` (K, 2), Eq. (29).

        Parameters
        ----------
        b : array_like (K,)
            Nominal input gains (1/(kg m^2)), > 0.
        observer_poles : array_like (2,) or (K, 2)
            Observer poles (1/s) per joint, or one pair for every joint
            (see :func:`udesmc.control.observer.observer_gain`).
        tf : float or array_like (K,)
            UDE time constants t_f (s), > 0.

        Returns
        -------
        Estimator

        Raises
        ------
        DesignError
            If a pole is not in the open left half-plane, or a gain or t_f is not > 0.
        """
        b = check_positive(b, "b")
        poles = np.asarray(observer_poles, dtype=complex)
        if poles.ndim == 1:
            poles = np.broadcast_to(poles, (b.shape[0], poles.shape[0]))
        return cls(b, observer_gain(poles), as_joint_array(tf, "tf", b.shape[0]))

    def matrices(self, joint: int):
        """Continuous (A, B, C, D) of joint `joint` (0-based), see :func:`estimator_matrices`.

        Parameters
        ----------
        joint : int
            Joint index, 0-based.

        Returns
        -------
        A, B, C, D : ndarray
        """
        return estimator_matrices(self.b[joint], self.observer_gain[joint], self.tf[joint])

    def charpoly(self, joint: int) -> np.ndarray:
        """[1, beta1, beta2, beta2 / tf]: det(sI - A) of the estimator of `joint` (closed form).

        Parameters
        ----------
        joint : int
            Joint index, 0-based.

        Returns
        -------
        ndarray (4,)
            Coefficients, highest power first (1, 1/s, 1/s^2, 1/s^3).
        """
        beta1, beta2 = self.observer_gain[joint]
        return np.array([1.0, beta1, beta2, beta2 / self.tf[joint]])

    def linear_system(self, joint: int, name: str = "estimator"):
        """The estimator of `joint` as a named ``control.StateSpace`` (inputs theta, tau).

        Parameters
        ----------
        joint : int
            Joint index, 0-based.
        name : str
            The system's name (for ``control.interconnect``).

        Returns
        -------
        control.StateSpace
            States ``x_hat1, x_hat2, z``; inputs ``theta, tau``; outputs ``x_hat1, x_hat2, d_hat``.

        Examples
        --------
        >>> from udesmc.control.estimator import Estimator
        >>> sys = Estimator.from_poles([2.0], [-20.0, -55.0], 0.05).linear_system(0)
        >>> sys.input_labels, sys.output_labels
        (['theta', 'tau'], ['x_hat1', 'x_hat2', 'd_hat'])
        """
        import control as ct

        A, B, C, D = self.matrices(joint)
        return ct.ss(A, B, C, D, inputs=list(INPUT_NAMES), outputs=list(OUTPUT_NAMES),
                     states=list(STATE_NAMES), name=name)

    def derivative(self, state, theta, tau) -> np.ndarray:
        """Continuous-time state derivative (Eq. 14 and 29 with the UDE fed by x_hat2).

        Parameters
        ----------
        state : array_like (3, K)
            Rows x_hat1 (rad), x_hat2 (rad/s), z (rad/s).
        theta : array_like (K,)
            Measured joint angles (rad).
        tau : array_like (K,)
            Joint torques the estimator takes (N m).

        Returns
        -------
        ndarray (3, K)
            The derivative of `state` (rad/s, rad/s^2, rad/s^2).
        """
        x1, x2, z = state
        beta1, beta2 = self.observer_gain.T
        d_hat = (x2 - z) / self.tf
        e = theta - x1
        return np.stack([x2 + beta1 * e, self.b * tau + d_hat + beta2 * e, self.b * tau + d_hat])

    def discretise(self, sample_time: float, hold: str = "zoh") -> "DiscreteEstimator":
        """Exact discretisation at `sample_time` (s); the torque is always held over a sample.

        Parameters
        ----------
        sample_time : float
            Sample time T_s (s), > 0.
        hold : {"zoh", "foh"}
            "zoh" (the paper's runs: theta held over the sample too, which lags the angle by
            about half a sample) or "foh" (theta taken linear between theta_k and theta_{k+1}, a
            current estimator: the update from k to k+1 is completed when theta_{k+1} is measured,
            see :class:`DiscreteEstimator`).

        Returns
        -------
        DiscreteEstimator
            State zero.

        Raises
        ------
        DesignError
            If `sample_time` is not finite and > 0 or `hold` is not one of ``HOLDS``.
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
    Usually built by :meth:`Estimator.discretise` or :meth:`stack`.

    Parameters
    ----------
    continuous : Estimator or None
        The continuous estimator sampled (None for a stack of several).
    sample_time : float
        Sample time T_s (s).
    ad : ndarray (K, 3, 3)
        Per-lane state transition matrices Ad.
    bd : ndarray (K, 3, 2)
        Per-lane input matrices (inputs theta, tau; with FOH the theta column is G0).
    theta_next : ndarray (K, 3), optional
        G1 of the first-order hold; None for zero-order hold.
    inv_tf : ndarray (K,), optional
        1 / t_f per lane (1/s); default from `continuous`.

    Attributes
    ----------
    Ad : ndarray (K, 3, 3)
        `ad`.
    Bd : ndarray (K, 3, 2)
        `bd`.
    theta_next : ndarray (K, 3) or None
        G1 of the first-order hold.
    hold : {"zoh", "foh"}
        Which hold `theta_next` gives.
    x_hat1, rate_hat, d_hat : ndarray (K,)
        Current outputs (rad, rad/s, rad/s^2).

    Examples
    --------
    >>> from udesmc.control.estimator import Estimator
    >>> est = Estimator.from_poles([2.0], [-20.0, -55.0], 0.05).discretise(1e-3)
    >>> est.step([0.01], [0.0])
    >>> est.hold, float(est.x_hat1[0]) > 0, float(est.rate_hat[0]) > 0
    ('zoh', True, True)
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

        Parameters
        ----------
        parts : sequence of DiscreteEstimator or None
            The estimators to stack, in lane order.
        n_joints : int
            K, the lanes of each part.
        sample_time : float
            T_s (s) every part must have.

        Returns
        -------
        DiscreteEstimator
            ``len(parts) * K`` lanes, state zero.

        Raises
        ------
        DesignError
            If a part has another number of joints or another sample time.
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
        """Per lane the rows giving (rate_hat, d_hat) from the state (x_hat1, x_hat2, z).

        rate_hat = x_hat2 and d_hat = (x_hat2 - z) / t_f (Eq. 18): the outputs as a matrix (the
        compiled sampled loop takes them as data).

        Returns
        -------
        ndarray (K, 2, 3)
            Rows (rate_hat, d_hat) per lane (1 and 1/s entries).
        """
        rows = np.zeros((self.n_joints, 2, 3))
        rows[:, 0, 1] = 1.0
        rows[:, 1, 1], rows[:, 1, 2] = self._inv_tf, -self._inv_tf
        return rows

    def lanes(self) -> np.ndarray:
        """The state as (K, 3) rows (x_hat1, x_hat2, z) per lane (a copy).

        Returns
        -------
        ndarray (K, 3)
            x_hat1 (rad), x_hat2 (rad/s), z (rad/s) per lane.
        """
        return self.state.reshape(3, self.n_joints).T.copy()

    def step(self, theta, tau) -> None:
        """Advance one sample with theta and tau held (with FOH, :meth:`complete` finishes it).

        Parameters
        ----------
        theta : array_like (K,)
            Measured angles theta_k (rad).
        tau : array_like (K,)
            Torques tau_k held over the sample (N m).
        """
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
        """First-order hold: add G1 theta_{k+1} to the update begun by :meth:`step` (no-op otherwise).

        Parameters
        ----------
        theta : array_like (K,)
            The angles theta_{k+1} just measured (rad).
        """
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
