"""Chattering-eliminating sliding-mode feedback, Eq. (20)-(25), vectorised over joints.

    s = (rate - ref_vel) + lam (theta - ref_pos)                 sliding surface
    k = D + eta0 |1 - exp(-|s|)|                                 Eq. (24)-(25)
    v = ref_acc - lam (rate - ref_vel) - k sgn(s)                Eq. (22)

`rate` is the joint rate the controller has: the observer's x_hat2 for SMC + UDE
(Eq. 30), the true rate for the SMC baseline. Near s = 0 the switching term
k sgn(s) is D sgn(s) + eta0 |s| sgn(s) + O(s^2) = D sgn(s) + eta0 s + O(s^2):
the reaching gain eta0 acts as a linear gain on s, which is what moves the
zero eigenvalue of Eq. (38) to about -eta0 (see :mod:`udesmc.linear.error_system`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["sliding_surface", "switching_gain", "smc_feedback", "feedback_law"]


def sliding_surface(theta, rate, ref_pos, ref_vel, lam) -> np.ndarray:
    """s = (rate - ref_vel) + lam (theta - ref_pos) (rad/s), Eq. (20)-(23).

    Parameters
    ----------
    theta, rate : array_like, shape (K,)
        Joint angles (rad) and the rates the controller has (rad/s).
    ref_pos, ref_vel : array_like, shape (K,)
        Reference angles (rad) and rates (rad/s).
    lam : array_like, shape (K,)
        Surface slopes lambda (1/s).

    Returns
    -------
    ndarray, shape (K,)
        The sliding variable s (rad/s).

    Examples
    --------
    >>> from udesmc.control.smc import sliding_surface
    >>> float(sliding_surface(0.1, 0.5, 0.0, 0.2, 7.0))
    1.0
    """
    return (np.asarray(rate) - ref_vel) + np.asarray(lam) * (np.asarray(theta) - ref_pos)


def switching_gain(s, D, eta0) -> np.ndarray:
    """k = D + eta0 |1 - exp(-|s|)| (rad/s^2), Eq. (24)-(25).

    Parameters
    ----------
    s : array_like, shape (K,)
        Sliding variable (rad/s).
    D : array_like, shape (K,)
        Bound on the estimation error |d_tilde| of Eq. (19) (rad/s^2).
    eta0 : array_like, shape (K,)
        Reaching gain eta_0 of Eq. (25) (rad/s^2).

    Returns
    -------
    ndarray, shape (K,)
        The switching gain k (rad/s^2).

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.control.smc import switching_gain
    >>> float(switching_gain(np.log(2.0), 0.005, 0.1))
    0.055
    """
    return np.asarray(D) + np.asarray(eta0) * np.abs(1.0 - np.exp(-np.abs(s)))


def feedback_law(theta, rate, ref_pos, ref_vel, ref_acc, kp, kv, lam, D, eta0, fn=np):
    """The feedback v (rad/s^2) of all three controllers and the surface s (rad/s), Eq. (22) with a PD part.

        e = theta - ref_pos,  e_rate = rate - ref_vel,  s = e_rate + lam e
        v = ref_acc - kv e_rate - kp e - k sgn(s),  k = D + eta0 |1 - exp(-|s|)|  (Eq. 24-25)

    Eq. (22) is kp = 0, kv = lam; the PD law of Table 4 is lam = D = eta0 = 0. This is the
    one definition of the law: the numpy evaluation (`fn` = numpy, any broadcastable arrays)
    and the compiled closed loop (``fn`` = sympy, printed to C by
    :func:`udesmc.sim.compiled.law_source`) are both this function.

    Parameters
    ----------
    theta, rate : array_like or sympy expressions
        Joint angles (rad) and the rates the controller has (rad/s).
    ref_pos, ref_vel, ref_acc : array_like or sympy expressions
        Reference angle (rad), rate (rad/s) and acceleration (rad/s^2).
    kp : array_like
        Proportional gain (1/s^2); 0 in the SMC laws.
    kv : array_like
        Rate gain (1/s); lambda in the SMC laws.
    lam : array_like
        Surface slope lambda (1/s), Eq. (20).
    D : array_like
        Bound of Eq. (19) (rad/s^2).
    eta0 : array_like
        Reaching gain of Eq. (25) (rad/s^2).
    fn : module or namespace
        Where ``exp``, ``abs`` and ``sign`` come from: ``numpy`` (default), or a namespace of the
        sympy functions (``exp=sympy.exp, abs=sympy.Abs, sign=sympy.sign``) for code printing.

    Returns
    -------
    v : ndarray or sympy expression
        The feedback output (rad/s^2).
    s : ndarray or sympy expression
        The sliding variable (rad/s).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> import sympy as sp
    >>> from udesmc.control.smc import feedback_law
    >>> e, ed, lam = sp.symbols("e ed lam")
    >>> fn = SimpleNamespace(exp=sp.exp, abs=sp.Abs, sign=sp.sign)
    >>> feedback_law(e, ed, 0, 0, 0, 4, 2, 0, 0, 0, fn=fn)[0]    # the PD law of Table 4
    -4*e - 2*ed
    >>> feedback_law(e, ed, 0, 0, 0, 0, lam, lam, 0, 0, fn=fn)   # Eq. (22) with D = eta0 = 0
    (-ed*lam, e*lam + ed)
    """
    e_pos = theta - ref_pos
    e_rate = rate - ref_vel
    s = e_rate + lam * e_pos
    # 1 - exp(-|s|) >= 0 needs no second abs
    k = D + eta0 * (1.0 - fn.exp(-fn.abs(s)))
    return ref_acc - kv * e_rate - kp * e_pos - k * fn.sign(s), s


def smc_feedback(theta, rate, ref_pos, ref_vel, ref_acc, lam, D, eta0) -> tuple[np.ndarray, np.ndarray]:
    """Feedback output v (rad/s^2) of Eq. (22) and the surface s (rad/s).

    :func:`feedback_law` with kp = 0 and kv = lam.

    Parameters
    ----------
    theta, rate : array_like, shape (K,)
        Joint angles (rad) and the rates the controller has (rad/s).
    ref_pos, ref_vel, ref_acc : array_like, shape (K,)
        Reference angle (rad), rate (rad/s) and acceleration (rad/s^2).
    lam : array_like, shape (K,)
        Surface slope lambda (1/s), Eq. (20).
    D : array_like, shape (K,)
        Bound of Eq. (19) (rad/s^2).
    eta0 : array_like, shape (K,)
        Reaching gain of Eq. (25) (rad/s^2).

    Returns
    -------
    v : ndarray, shape (K,)
        The feedback output (rad/s^2), Eq. (22).
    s : ndarray, shape (K,)
        The sliding variable (rad/s).

    Examples
    --------
    >>> from udesmc.control.smc import smc_feedback
    >>> v, s = smc_feedback(0.0, 0.0, 0.0, 0.0, 1.5, 7.0, 0.005, 0.1)
    >>> float(v), float(s)
    (1.5, 0.0)
    """
    lam = np.asarray(lam)
    return feedback_law(np.asarray(theta), np.asarray(rate), ref_pos, ref_vel, ref_acc, 0.0, lam, lam, D, eta0)
