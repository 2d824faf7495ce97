"""Uncertainty and disturbance estimator (UDE) of one joint, Eq. (14)-(18).

Eq. (14) estimates d = theta'' - b tau (Eq. 13 with u_d + v = b tau) through
the filter G_f = 1 / (1 + t_f s) of Eq. (15). Without an acceleration
measurement it is realised as

    z' = b tau + d_hat,    d_hat = (rate - z) / t_f,

so that (t_f s + 1) d_hat = s rate - b tau, i.e. d_hat = G_f (rate' - b tau):
exactly Eq. (14) when `rate` is the true joint rate (then d_hat = G_f d, Eq. 35,
and d_tilde' = -d_tilde / t_f + d', Eq. 36). Only joint positions are
measured, so the controllers feed it the observer's rate x_hat2; that changes
the estimation-error dynamics (see :mod:`udesmc.control.estimator`).
"""

from __future__ import annotations

import numpy as np

from ._checks import check_positive

__all__ = ["ude_matrices", "ude_estimate"]


def ude_matrices(b, tf) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time (A, B, C, D) of the UDE of one joint, Eq. (14)-(15), or of a batch (b, tf broadcast).

    State z (rad/s); inputs (rate rad/s, tau N m); output d_hat (rad/s^2):
    ``z' = (rate - z) / t_f + b tau``, ``d_hat = (rate - z) / t_f``.

    Parameters
    ----------
    b : float or array_like (...,)
        Nominal input gain b_ii (1/(kg m^2)), Eq. (10), > 0.
    tf : float or array_like (...,)
        Filter time constant t_f (s) of G_f = 1 / (1 + t_f s), Eq. (15), > 0.

    Returns
    -------
    A : ndarray (..., 1, 1)
    B : ndarray (..., 1, 2)
    C : ndarray (..., 1, 1)
    D : ndarray (..., 1, 2)
        With the leading dimensions of `b` and `tf`.

    Raises
    ------
    DesignError
        If `b` or `tf` is not finite and > 0.

    Examples
    --------
    >>> from udesmc.control.ude import ude_matrices
    >>> [m.tolist() for m in ude_matrices(2.0, 0.5)]
    [[[-2.0]], [[2.0, 2.0]], [[-2.0]], [[2.0, 0.0]]]
    """
    b, tf = np.broadcast_arrays(np.asarray(b, dtype=float), np.asarray(tf, dtype=float))
    check_positive(b.ravel(), "b")
    check_positive(tf.ravel(), "tf")
    inv = (1.0 / tf)[..., None, None]
    return -inv, np.concatenate([inv, b[..., None, None]], axis=-1), -inv, np.concatenate([inv, 0.0 * inv], axis=-1)


def ude_estimate(rate, z, tf) -> np.ndarray:
    """d_hat = (rate - z) / t_f (rad/s^2), the UDE output, vectorised over joints (Eq. 14).

    Parameters
    ----------
    rate : array_like, shape (K,)
        The joint rate the UDE takes (rad/s): the observer's x_hat2 in the controllers.
    z : array_like, shape (K,)
        The UDE state (rad/s).
    tf : array_like, shape (K,)
        Filter time constants t_f (s), Eq. (15).

    Returns
    -------
    ndarray, shape (K,)
        The estimate d_hat of the lumped uncertainty (rad/s^2).

    Examples
    --------
    >>> from udesmc.control.ude import ude_estimate
    >>> ude_estimate([1.0, 0.5], [0.5, 0.5], [0.05, 0.5]).tolist()
    [10.0, 0.0]
    """
    return (np.asarray(rate) - np.asarray(z)) / np.asarray(tf)
