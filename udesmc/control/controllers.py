"""The paper's three controllers, sampled at T_s with zero-order hold.

All three apply Eq. (11), tau = (u_d + v) / b with u_d = -d_hat. Beyond the paper, the
nominal model may be a full matrix: pass b as the nominal input matrix B0 = H0^-1 (K, K)
(Eq. 9 with H0 a constant full inertia matrix, :func:`udesmc.model.nominal.nominal_model`
``method="coupled"``); then tau = H0 (u_d + v) and each joint's estimator takes the
commanded acceleration a = B0 tau_used with unit input gain (``ctrl.b`` is then ones and
``ctrl.input_matrix`` is B0). With a vector b nothing changes.

Torque allocation (beyond the paper, off unless ``torque_limit`` is given): when a commanded
torque exceeds the limit, the controller applies instead the torque inside the box
|tau_i| <= limit whose nominal acceleration B0 tau is closest to the commanded one
(:func:`allocate_torque`). With a diagonal B0 that is plain clipping; with a coupled H0 it
keeps the direction of the joints' accelerations, which clipping joint by joint does not
(clipping tau = H0 a gives light distal joints the full limit and throws them).

1. :class:`SMC` (Table 3): Eq. (22) on the TRUE joint rates, no UDE (d_hat = 0);
   the paper gives this baseline no observer.
2. :class:`PDUDE` (Table 4): v = ref_acc - kd (rate_hat - ref_vel) - kp (theta - ref_pos),
   with the observer + UDE of :mod:`udesmc.control.estimator`.
3. :class:`SMCUDE` (Table 2): Eq. (30), Eq. (22) on the observed rate, with the UDE.

Per sample k the caller does ``tau = ctrl.output(theta_k, ref...)`` (from the
estimator state at k), applies tau (possibly saturated) and then
``ctrl.advance(theta_k, tau_used)`` to move the estimator to k + 1; which torque
the estimator takes (commanded or saturated) is the caller's choice.

:meth:`linear_feedback` gives the linear part of v, (kp, kv) with
v_lin = ref_acc - kv (rate - ref_vel) - kp (theta - ref_pos): the linear analysis
builds the loop "as implemented" from it and from the estimator matrices.
"""

from __future__ import annotations

import numpy as np

from ..errors import DesignError
from ..model import dense
from ._checks import HOLDS, as_joint_array, check_nonnegative, check_positive, nominal_input, positive_scalar
from .estimator import Estimator
from .allocation import allocate_torque
from .smc import feedback_law

__all__ = ["Controller", "SMC", "PDUDE", "SMCUDE", "allocate_torque", "from_design"]


class Controller:
    """Common part of the three controllers (not used directly).

    Parameters
    ----------
    b : array_like (K,) or (K, K)
        Nominal input gains b_ii (1/(kg m^2)), Eq. (10), or a nominal input matrix B0 = H0^-1
        (see the module notes).
    sample_time : float or None
        Controller period T_s (s). None gives the continuous-time description only
        (what the linear analysis reads); :meth:`output` of a controller with an
        estimator then refuses to run.
    estimator : Estimator or None
    hold : {"zoh", "foh"}
        How the sampled estimator treats the measured angle between samples
        (:meth:`udesmc.control.Estimator.discretise`); "zoh" in the paper's runs.
    torque_limit : float or None
        With a value (N m), torque allocation under the limit (see the module notes); None in
        the paper's runs (the actuator clips).
    """

    name = "controller"
    uses_true_rate = False

    def __init__(self, b, sample_time, estimator: Estimator | None, hold: str = "zoh", torque_limit=None):
        self.b, self.input_matrix = nominal_input(b)
        self.torque_limit = None if torque_limit is None else positive_scalar(torque_limit, "torque_limit")
        self._B0 = np.diag(self.b) if self.input_matrix is None else self.input_matrix
        self.n_joints = self.b.shape[0]
        self._inv_b = 1.0 / self.b
        self._H0 = None if self.input_matrix is None else dense.inv(self.input_matrix)   # machine-independent bits
        if hold not in HOLDS:
            raise DesignError(f"hold = {hold!r}: must be one of {', '.join(HOLDS)}")
        self.hold = hold
        self.estimator = estimator
        if estimator is None:
            self.sample_time = None if sample_time is None else positive_scalar(sample_time, "sample_time")
            self._disc = None
        else:
            self._disc = None if sample_time is None else estimator.discretise(sample_time, hold)
            self.sample_time = None if sample_time is None else self._disc.sample_time
        self._zeros = np.zeros(self.n_joints)
        self._law = None
        self.reset()

    def reset(self) -> None:
        """Zero estimator state (the paper's initial condition)."""
        if self._disc is not None:
            self._disc.reset()
        self._rate = self._zeros.copy()

    @property
    def rate_hat(self) -> np.ndarray:
        """Joint rate used by the feedback (rad/s): observed, or the true rate for SMC."""
        return self._disc.rate_hat if self._disc is not None else self._rate

    @property
    def d_hat(self) -> np.ndarray:
        """UDE estimate (rad/s^2); zeros without UDE."""
        return self._disc.d_hat if self._disc is not None else self._zeros

    def law_gains(self) -> tuple[np.ndarray, ...]:  # pragma: no cover
        """This controller's parameters of :func:`udesmc.control.smc.feedback_law` (the one
        definition of the three laws); each subclass gives its own.

        Returns
        -------
        kp : ndarray (K,)
            Proportional gain (1/s^2).
        kv : ndarray (K,)
            Rate gain (1/s).
        lam : ndarray (K,)
            Surface slope lambda (1/s), Eq. (20).
        D : ndarray (K,)
            Constant part of the switching gain (rad/s^2), Eq. (24).
        eta0 : ndarray (K,)
            Reaching gain (rad/s^2), Eq. (25).

        Raises
        ------
        NotImplementedError
            In this base class.
        """
        raise NotImplementedError

    def _feedback(self, theta, rate, ref_pos, ref_vel, ref_acc) -> np.ndarray:
        if self._law is None:
            self._law = tuple(np.asarray(g, dtype=float) for g in self.law_gains())
        return feedback_law(theta, rate, ref_pos, ref_vel, ref_acc, *self._law)[0]

    def output(self, theta, ref_pos, ref_vel, ref_acc, true_rate=None) -> np.ndarray:
        """Commanded torque tau (N m), Eq. (11), at the current sample.

        tau = (u_d + v) / b with u_d = -d_hat from the estimator state at this sample (zero
        without UDE) and v the feedback law at the rate the controller has (observed, or the
        true rate); tau = H0 (u_d + v) with a nominal input matrix. With ``hold="foh"`` the
        estimator update begun by the last :meth:`advance` is first completed with `theta`.

        Parameters
        ----------
        theta : array_like (K,)
            Joint angles theta_k measured at this sample (rad).
        ref_pos, ref_vel, ref_acc : array_like (K,)
            Reference angle (rad), rate (rad/s) and acceleration (rad/s^2) at this sample.
        true_rate : array_like (K,), optional
            The true joint rates (rad/s): required by a controller on the true rates
            (``uses_true_rate``, the SMC baseline), ignored by the others. Such a controller
            has no state and also takes rows (n, K) of samples in every argument (without
            torque allocation, which acts on one sample).

        Returns
        -------
        ndarray (K,)
            The commanded torque tau (N m), (n, K) for rows of samples; with a `torque_limit`
            that it exceeds, the allocated torque of :func:`allocate_torque` instead.

        Raises
        ------
        DesignError
            If a controller on the true rates gets no `true_rate`, or a controller with an
            estimator was built without a sample time.
        """
        if self.uses_true_rate:
            if true_rate is None:
                raise DesignError(f"{self.name}: output() needs true_rate (this controller uses the true joint rates)")
            self._rate = np.asarray(true_rate, dtype=float)
            a = self._feedback(theta, self._rate, ref_pos, ref_vel, ref_acc)
        else:
            d = self._disc
            if d is None:
                raise DesignError(f"{self.name}: no sample_time was given, so the estimator cannot run")
            if d.theta_next is not None:
                d.complete(theta)
            a = self._feedback(theta, d.rate_hat, ref_pos, ref_vel, ref_acc) - d.d_hat
        tau = a * self._inv_b if self._H0 is None else a @ self._H0
        lim = self.torque_limit
        if lim is not None and np.ndim(tau) == 1 and np.abs(tau).max() > lim:
            return allocate_torque(self._B0, a, lim)
        return tau

    def torque_matrix(self) -> np.ndarray:
        """M (K, K) with tau = M a, Eq. (11): diag(1/b), or H0 with a nominal input matrix.

        Returns
        -------
        ndarray (K, K)
            A new matrix M (N m s^2/rad): diag(1/b_ii), or H0^T = H0 (H0 is symmetric).
        """
        return np.diag(self._inv_b) if self._H0 is None else self._H0.T.copy()

    def advance(self, theta, tau_used) -> None:
        """Move the estimator over one sample period with theta (rad) and the torque it takes (N m).

        With a nominal input matrix the estimator takes a = B0 tau_used (rad/s^2). With
        ``hold="foh"`` the update is completed by the next :meth:`output` (theta_{k+1}).
        A controller without estimator (the SMC baseline) has nothing to advance.

        Parameters
        ----------
        theta : array_like (K,)
            The joint angles theta_k given to :meth:`output` at this sample (rad).
        tau_used : array_like (K,)
            The torque the estimator takes over the sample (N m): the commanded torque or the
            saturated one, the caller's choice.
        """
        if self._disc is not None:
            self._disc.step(theta, tau_used if self.input_matrix is None else tau_used @ self.input_matrix)

    def linear_feedback(self, linearise_switching: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kv) of the linear part of v, v_lin = ref_acc - kv (rate - ref_vel) - kp (theta - ref_pos).

        Parameters
        ----------
        linearise_switching : bool
            Replace the switching term k sgn(s) of Eq. (22) by its linearisation eta0 s near
            s = 0 (sliding-mode controllers); a law without switching term ignores it.

        Returns
        -------
        kp : ndarray (K,)
            Gain on the angle error (1/s^2).
        kv : ndarray (K,)
            Gain on the rate error (1/s).

        Raises
        ------
        NotImplementedError
            In this base class.
        """
        raise NotImplementedError

    @property
    def has_ude(self) -> bool:
        """True when the controller cancels d_hat (u_d = -d_hat)."""
        return self.estimator is not None


def _estimator(b, observer_poles, observer_gain, tf) -> Estimator:
    """The observer + UDE from pole pairs (Eq. 29) or, with `observer_poles` None, from the gain [beta1, beta2]."""
    gain = nominal_input(b)[0]
    if observer_poles is None:
        if observer_gain is None:
            raise DesignError("give observer_poles or observer_gain")
        return Estimator(gain, observer_gain, as_joint_array(tf, "tf", gain.size))
    if observer_gain is not None:
        raise DesignError("give observer_poles or observer_gain, not both")
    return Estimator.from_poles(gain, observer_poles, tf)


class _SlidingMode(Controller):
    def __init__(self, lam, eta0, D, b, sample_time, estimator, hold="zoh", torque_limit=None):
        n = nominal_input(b)[0].size
        self.lam = check_positive(lam, "lam", n)
        self.eta0 = check_nonnegative(eta0, "eta0", n)
        self.D = check_nonnegative(D, "D", n)
        super().__init__(b, sample_time, estimator, hold, torque_limit)

    def law_gains(self):
        """Eq. (22): kp = 0, kv = lam.

        Returns
        -------
        kp, kv, lam, D, eta0 : ndarray (K,)
            Zeros (1/s^2), lam (1/s), lam (1/s), D (rad/s^2), eta0 (rad/s^2).
        """
        return np.zeros(self.n_joints), self.lam, self.lam, self.D, self.eta0

    def linear_feedback(self, linearise_switching=False):
        """Linear part of Eq. (22): kv = lam, kp = 0; with the switching term linearised
        (k sgn(s) ~ eta0 s near s = 0) kv = lam + eta0 and kp = eta0 lam.

        Parameters
        ----------
        linearise_switching : bool
            Include the linearised switching term.

        Returns
        -------
        kp : ndarray (K,)
            Gain on the angle error (1/s^2).
        kv : ndarray (K,)
            Gain on the rate error (1/s).
        """
        if linearise_switching:
            return self.eta0 * self.lam, self.lam + self.eta0
        return np.zeros(self.n_joints), self.lam.copy()


class SMC(_SlidingMode):
    """Controller 1: chattering-eliminating SMC on the true joint rates, no UDE (Table 3).

    Eq. (22) with d_hat = 0: v = ref_acc - lam (rate - ref_vel) - k sgn(s), k of Eq. (24)-(25),
    on the TRUE joint rates (``uses_true_rate``); tau of Eq. (11). No state: :meth:`output`
    needs `true_rate`, :meth:`advance` does nothing.

    Parameters
    ----------
    lam : float or array_like (K,)
        Slope lambda of the sliding surface (1/s), Eq. (20), > 0.
    eta0 : float or array_like (K,)
        Reaching gain eta_0 (rad/s^2), Eq. (25), >= 0.
    D : float or array_like (K,)
        Constant part D of the switching gain (rad/s^2), Eq. (24), >= 0 (without UDE there is no
        estimation error to cover; Table 3 may leave it 0).
    b : array_like (K,) or (K, K)
        Nominal input gains b_ii (1/(kg m^2)), Eq. (10), or a nominal input matrix B0 = H0^-1
        (see the module notes).
    sample_time : float, optional
        Controller period T_s (s), > 0; the law has no state, so it runs without one.
    torque_limit : float, optional
        Torque allocation under this limit (N m), see the module notes; None (default) in the
        paper's runs.

    Raises
    ------
    DesignError
        If a gain is not finite and positive (lam, b) or non-negative (eta0, D), or has not K entries.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.config import load_gains
    >>> from udesmc.control import SMC
    >>> c = SMC.from_gains(load_gains().smc, np.ones(6), 0.001)
    >>> c.output(np.zeros(6), np.zeros(6), np.zeros(6), np.ones(6), true_rate=np.zeros(6)).tolist()
    [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    """

    name = "smc"
    uses_true_rate = True

    def __init__(self, lam, eta0, D, b, sample_time=None, torque_limit=None):
        super().__init__(lam, eta0, D, b, sample_time, None, torque_limit=torque_limit)

    @classmethod
    def from_gains(cls, gains, b, sample_time=None) -> "SMC":
        """From :class:`udesmc.config.SMCGains` (Table 3).

        Parameters
        ----------
        gains : udesmc.config.SMCGains
            lam (1/s), eta0 and D (rad/s^2) per joint.
        b : array_like (K,) or (K, K)
            Nominal input gains (1/(kg m^2)) or input matrix B0, as for :class:`SMC`.
        sample_time : float, optional
            T_s (s).

        Returns
        -------
        SMC
            Without torque allocation.
        """
        return cls(gains.lam, gains.eta0, gains.D, b, sample_time)


class SMCUDE(_SlidingMode):
    """Controller 3: SMC + UDE + robust velocity observer (Table 2), Eq. (30).

    Eq. (22) on the observed rate x_hat2 of the observer (Eq. 29) with u_d = -d_hat of the UDE
    (Eq. 14-18), tau of Eq. (11). Give the observer as `observer_poles` or as `observer_gain`,
    not both.

    Parameters
    ----------
    lam : float or array_like (K,)
        Slope lambda of the sliding surface (1/s), Eq. (20), > 0.
    eta0 : float or array_like (K,)
        Reaching gain eta_0 (rad/s^2), Eq. (25), >= 0.
    D : float or array_like (K,)
        Bound D on the UDE estimation error |d_tilde| (rad/s^2), Eq. (19), (24), >= 0.
    tf : float or array_like (K,)
        UDE filter time constant t_f (s), Eq. (15), > 0.
    observer_poles : array_like (2,) or (K, 2), or None
        Eigenvalues of A - L C of each joint's observer (1/s), Eq. (29), in the open left
        half-plane: one pair for every joint or a pair per joint. None: `observer_gain` gives
        the observer.
    b : array_like (K,) or (K, K)
        Nominal input gains b_ii (1/(kg m^2)), Eq. (10), or a nominal input matrix B0 = H0^-1
        (see the module notes).
    sample_time : float or None
        Controller period T_s (s), > 0. None gives the continuous-time description only (what
        the linear analysis reads); :meth:`output` then refuses to run.
    hold : {"zoh", "foh"}
        How the sampled estimator treats the measured angle between samples
        (:meth:`udesmc.control.Estimator.discretise`); "zoh" in the paper's runs.
    torque_limit : float, optional
        Torque allocation under this limit (N m), see the module notes; None (default) in the
        paper's runs.
    observer_gain : array_like (K, 2), optional
        The observer gain [beta1 (1/s), beta2 (1/s^2)] per joint, instead of `observer_poles`.

    Raises
    ------
    DesignError
        If both or neither of `observer_poles` and `observer_gain` are given, a pole is not in the
        open left half-plane, or a gain is out of range (see :class:`SMC`, :class:`Estimator`).

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.config import load_gains
    >>> from udesmc.control import SMCUDE
    >>> c = SMCUDE.from_gains(load_gains().smc_ude, np.full(6, 2.0), 0.001)
    >>> c.output(np.zeros(6), np.zeros(6), np.zeros(6), np.ones(6)).tolist()
    [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
    """

    name = "smc-ude"

    def __init__(self, lam, eta0, D, tf, observer_poles, b, sample_time, hold="zoh", torque_limit=None,
                 observer_gain=None):
        est = _estimator(b, observer_poles, observer_gain, tf)
        super().__init__(lam, eta0, D, b, sample_time, est, hold, torque_limit)

    @classmethod
    def from_gains(cls, gains, b, sample_time, hold="zoh") -> "SMCUDE":
        """From :class:`udesmc.config.SMCUDEGains` (Table 2).

        Parameters
        ----------
        gains : udesmc.config.SMCUDEGains
            lam (1/s), eta0 and D (rad/s^2), tf (s) and the observer pole pairs (1/s) per joint.
        b : array_like (K,) or (K, K)
            Nominal input gains (1/(kg m^2)) or input matrix B0, as for :class:`SMCUDE`.
        sample_time : float or None
            T_s (s); None: the continuous-time description only.
        hold : {"zoh", "foh"}
            The sampled estimator's hold.

        Returns
        -------
        SMCUDE
            Without torque allocation.
        """
        return cls(gains.lam, gains.eta0, gains.D, gains.tf, gains.observer_poles, b, sample_time, hold)


class PDUDE(Controller):
    """Controller 2: PD + UDE with the robust velocity observer (Table 4).

    v = ref_acc - kd (rate_hat - ref_vel) - kp (theta - ref_pos) on the observed rate, with
    u_d = -d_hat of the UDE (Eq. 14-18) and tau of Eq. (11). Give the observer as
    `observer_poles` or as `observer_gain`, not both.

    Parameters
    ----------
    kp : float or array_like (K,)
        Proportional gain on the angle error (1/s^2), > 0.
    kd : float or array_like (K,)
        Derivative gain on the rate error (1/s), > 0.
    tf : float or array_like (K,)
        UDE filter time constant t_f (s), Eq. (15), > 0.
    observer_poles : array_like (2,) or (K, 2), or None
        Eigenvalues of A - L C of each joint's observer (1/s), Eq. (29), in the open left
        half-plane: one pair for every joint or a pair per joint. None: `observer_gain` gives
        the observer.
    b : array_like (K,) or (K, K)
        Nominal input gains b_ii (1/(kg m^2)), Eq. (10), or a nominal input matrix B0 = H0^-1
        (see the module notes).
    sample_time : float or None
        Controller period T_s (s), > 0. None gives the continuous-time description only (what
        the linear analysis reads); :meth:`output` then refuses to run.
    hold : {"zoh", "foh"}
        How the sampled estimator treats the measured angle between samples
        (:meth:`udesmc.control.Estimator.discretise`); "zoh" in the paper's runs.
    torque_limit : float, optional
        Torque allocation under this limit (N m), see the module notes; None (default) in the
        paper's runs.
    observer_gain : array_like (K, 2), optional
        The observer gain [beta1 (1/s), beta2 (1/s^2)] per joint, instead of `observer_poles`.

    Raises
    ------
    DesignError
        If both or neither of `observer_poles` and `observer_gain` are given, a pole is not in the
        open left half-plane, or a gain is not finite and > 0.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.config import load_gains
    >>> from udesmc.control import PDUDE
    >>> c = PDUDE.from_gains(load_gains().pd_ude, np.ones(6), 0.001)
    >>> c.output(np.full(6, 0.1), np.zeros(6), np.zeros(6), np.zeros(6))[:2].tolist()
    [-1.2000000000000002, -1.3]
    """

    name = "pd-ude"

    def __init__(self, kp, kd, tf, observer_poles, b, sample_time, hold="zoh", torque_limit=None,
                 observer_gain=None):
        gain = nominal_input(b)[0]
        self.kp = check_positive(kp, "kp", gain.size)
        self.kd = check_positive(kd, "kd", gain.size)
        super().__init__(b, sample_time, _estimator(b, observer_poles, observer_gain, tf), hold, torque_limit)

    @classmethod
    def from_gains(cls, gains, b, sample_time, hold="zoh") -> "PDUDE":
        """From :class:`udesmc.config.PDUDEGains` (Table 4).

        Parameters
        ----------
        gains : udesmc.config.PDUDEGains
            kp (1/s^2), kd (1/s), tf (s) and the observer pole pairs (1/s) per joint.
        b : array_like (K,) or (K, K)
            Nominal input gains (1/(kg m^2)) or input matrix B0, as for :class:`PDUDE`.
        sample_time : float or None
            T_s (s); None: the continuous-time description only.
        hold : {"zoh", "foh"}
            The sampled estimator's hold.

        Returns
        -------
        PDUDE
            Without torque allocation.
        """
        return cls(gains.kp, gains.kd, gains.tf, gains.observer_poles, b, sample_time, hold)

    def law_gains(self):
        """v = ref_acc - kd (rate - ref_vel) - kp (theta - ref_pos): no switching term.

        Returns
        -------
        kp, kv, lam, D, eta0 : ndarray (K,)
            kp (1/s^2), kd (1/s), and zeros for lam, D and eta0.
        """
        z = np.zeros(self.n_joints)
        return self.kp, self.kd, z, z, z

    def linear_feedback(self, linearise_switching=False):
        """(kp, kd): the PD law is linear.

        Parameters
        ----------
        linearise_switching : bool
            Ignored: the law has no switching term.

        Returns
        -------
        kp : ndarray (K,)
            Copy of the proportional gain (1/s^2).
        kv : ndarray (K,)
            Copy of the derivative gain kd (1/s).
        """
        return self.kp.copy(), self.kd.copy()


def from_design(design, b, sample_time=None, torque_limit=None) -> Controller:
    """The controller a :class:`udesmc.config.design.Design` describes, for the nominal input `b`.

    The one place a design's kind and gains become a controller object: :class:`SMC` (Table 3),
    :class:`PDUDE` (Table 4) or :class:`SMCUDE` (Table 2), with the design's hold and observer, named
    after the design. What else a run of the design takes (its nominal model, estimator feed, reference
    shape) is :func:`udesmc.sim.design.prepared`'s.

    Parameters
    ----------
    design : Design
        Its ``kind``, gains and ``structure.hold``.
    b : array_like (K,) or (K, K)
        Nominal input gains b_ii (1/(kg m^2)), Eq. (10), or the nominal input matrix B0 = H0^-1.
    sample_time : float, optional
        T_s (s); None: the continuous-time description the linear analysis reads.
    torque_limit : float, optional
        Torque allocation under this limit (N m); None: none (the actuator clips).

    Returns
    -------
    SMC, PDUDE or SMCUDE

    Raises
    ------
    DesignError
        For gains the controller refuses (naming them).
    """
    hold = design.structure.hold
    if design.kind == "smc":
        c = SMC(design.lam, design.eta0, design.D, b, sample_time, torque_limit=torque_limit)
    elif design.kind == "pd-ude":
        c = PDUDE(design.kp, design.kd, design.tf, design.observer_poles, b, sample_time, hold, torque_limit,
                  observer_gain=design.observer_gain)
    else:
        c = SMCUDE(design.lam, design.eta0, design.D, design.tf, design.observer_poles, b, sample_time, hold,
                   torque_limit, observer_gain=design.observer_gain)
    c.name = design.name
    return c
