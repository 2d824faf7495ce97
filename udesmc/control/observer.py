"""Robust velocity observer of one joint, Eq. (26)-(29), vectorised over the K joints.

The decoupled joint model (Eq. 26-28) in phase variables x = (theta, theta_dot):

    x' = A x + B tau + B_d d,  y = C x,   A = [[0, 1], [0, 0]], B = [0, b], B_d = [0, 1], C = [1, 0].

The observer (Eq. 29) uses the UDE estimate in place of d:

    x_hat' = A x_hat + B tau + B_d d_hat + L (theta - x_hat1),   L = [beta1, beta2].

For the phase-variable pair the characteristic polynomial of A - L C is
s**2 + beta1 s + beta2, so desired poles (p1, p2) give the closed form
beta1 = -(p1 + p2), beta2 = p1 p2. It handles repeated poles (which
``control.place`` refuses for a single-output system) and is verified after
placement with multiplicity-aware tolerances.
"""

from __future__ import annotations

import numpy as np

from ..errors import DesignError
from ._checks import as_pole_pairs, check_positive
from ._spectra import spectrum_match

__all__ = ["plant_matrices", "observer_gain", "observer_matrices"]


def plant_matrices(b: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A, B, B_d, C of the decoupled joint, Eq. (27)-(28), for input gain `b` (1/(kg m^2)).

    Parameters
    ----------
    b : float
        Nominal input gain b_ii (1/(kg m^2)), Eq. (10), > 0.

    Returns
    -------
    A : ndarray (2, 2)
        Double integrator in x = (theta rad, theta_dot rad/s).
    B : ndarray (2, 1)
        Torque input (N m), ``[0, b]``.
    B_d : ndarray (2, 1)
        Lumped-uncertainty input (rad/s^2), ``[0, 1]``.
    C : ndarray (1, 2)
        The measured angle, ``[1, 0]``.

    Raises
    ------
    DesignError
        If `b` is not a finite number > 0.

    Examples
    --------
    >>> from udesmc.control.observer import plant_matrices
    >>> A, B, Bd, C = plant_matrices(2.0)
    >>> A.tolist(), B.ravel().tolist(), Bd.ravel().tolist(), C.ravel().tolist()
    ([[0.0, 1.0], [0.0, 0.0]], [0.0, 2.0], [0.0, 1.0], [1.0, 0.0])
    """
    b = float(check_positive(b, "b")[0])
    return (np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [b]]), np.array([[0.0], [1.0]]),
            np.array([[1.0, 0.0]]))


def observer_gain(poles, verify: bool = True) -> np.ndarray:
    """Observer gain L = [beta1, beta2] placing the eigenvalues of A - L C, Eq. (29).

    Parameters
    ----------
    poles : array_like, shape (2,) or (K, 2)
        Desired observer poles (1/s) per joint: real, or a complex-conjugate pair;
        finite and in the open left half-plane. Repeated poles are allowed.
    verify : bool
        Check the eigenvalues of A - L C against `poles` after placement.

    Returns
    -------
    ndarray, shape (K, 2)
        beta1 (1/s) and beta2 (1/s^2) per joint.

    Raises
    ------
    DesignError
        If a pole is not finite, not in the open left half-plane, complex without its
        conjugate, gives a gain beyond floating point, or if the verification fails.

    Examples
    --------
    >>> from udesmc.control.observer import observer_gain
    >>> observer_gain([-20.0, -55.0]).tolist()
    [[75.0, 1100.0]]
    >>> observer_gain([[-20.0, -20.0], [-3 + 4j, -3 - 4j]]).tolist()
    [[40.0, 400.0], [6.0, 25.0]]
    """
    p = as_pole_pairs(poles)
    with np.errstate(over="ignore", invalid="ignore"):
        beta1 = -(p[:, 0] + p[:, 1])
        beta2 = p[:, 0] * p[:, 1]
    gain = np.stack([beta1.real, beta2.real], axis=1)
    bad = np.flatnonzero(~np.isfinite(gain).all(axis=1))
    if bad.size:
        j = int(bad[0])
        raise DesignError(f"observer poles {p[j].real.tolist()} of joint {j + 1} give a gain beyond floating point "
                          f"(beta1 = {gain[j, 0]:g}, beta2 = {gain[j, 1]:g}); give poles of magnitude below 1e150")
    if verify:
        for j in range(gain.shape[0]):
            key = p[j].tobytes()
            if key in _VERIFIED:                   # the same pole pair passed before (designs repeat them)
                continue
            a_lc = np.array([[-gain[j, 0], 1.0], [-gain[j, 1], 0.0]])
            m = spectrum_match(a_lc, p[j])
            if not m.ok:
                raise DesignError(f"observer placement for joint {j + 1} failed verification: {m!r}")
            if len(_VERIFIED) < 4096:
                _VERIFIED.add(key)
    return gain


#: pole pairs (their bytes) whose placement passed the verification in this process
_VERIFIED: set = set()


def observer_matrices(b, gain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time matrices of the observer Eq. (29) for one joint, or a batch of them.

    States (x_hat1 rad, x_hat2 rad/s); inputs (theta rad, tau N m, d_hat rad/s^2).

    Parameters
    ----------
    b : float or array_like (...,)
        Nominal input gain b_ii (1/(kg m^2)), Eq. (10), > 0.
    gain : array_like, shape (2,) or (..., 2)
        Observer gain L = [beta1 (1/s), beta2 (1/s^2)]; the leading dimensions broadcast against those of `b`.

    Returns
    -------
    A_o : ndarray (..., 2, 2)
        A - L C.
    B_o : ndarray (..., 2, 3)
        [L, B, B_d].
    C_o : ndarray (2, 2)
        The identity (outputs x_hat1, x_hat2).

    Raises
    ------
    DesignError
        If `b` is not finite and > 0.

    Examples
    --------
    >>> from udesmc.control.observer import observer_matrices
    >>> A_o, B_o, C_o = observer_matrices(2.0, [75.0, 1100.0])
    >>> A_o.tolist(), B_o.tolist()
    ([[-75.0, 1.0], [-1100.0, 0.0]], [[75.0, 0.0, 0.0], [1100.0, 2.0, 1.0]])
    """
    A, B1, Bd, C = plant_matrices(1.0)
    b = np.asarray(b, dtype=float)
    check_positive(b.ravel(), "b")
    L = np.asarray(gain, dtype=float)
    shape = np.broadcast_shapes(b.shape, L.shape[:-1])
    L = np.broadcast_to(L, shape + (2,))[..., :, None]
    B = np.broadcast_to(b, shape)[..., None, None] * B1          # [0, b]
    return A - L @ C, np.concatenate([L, B, np.broadcast_to(Bd, shape + (2, 1))], axis=-1), np.eye(2)
