"""Input checks shared by the controller blocks and the linear analysis.

Every check raises :class:`~udesmc.errors.DesignError` with a message naming
the quantity, the joint and the offending value; none uses ``assert``.
"""

from __future__ import annotations

import numpy as np

from ..config.design import HOLDS
from ..errors import DesignError

__all__ = ["positive_scalar", "as_joint_array", "check_positive", "check_nonnegative", "as_pole_pairs", "check_open_lhp",
           "nominal_input", "HOLDS"]



def positive_scalar(value, name: str) -> float:
    """A single finite number > 0 (e.g. a sample time in s).

    Parameters
    ----------
    value : object
        The value to check (anything ``float()`` accepts).
    name : str
        Its name in the error message.

    Returns
    -------
    float

    Raises
    ------
    DesignError
        Naming `name` and the value.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DesignError(f"{name} = {value!r}: expected a number") from None
    if not np.isfinite(v) or v <= 0:
        raise DesignError(f"{name} = {v!r}: must be finite and > 0")
    return v


def as_joint_array(value, name: str, n: int | None = None) -> np.ndarray:
    """Return `value` as a finite float array of shape (K,) (a scalar is broadcast to `n`).

    Parameters
    ----------
    value : float or array_like (K,)
        One value per joint, or one for all.
    name : str
        Its name in error messages.
    n : int, optional
        The number of joints K required; without it any length is accepted (a scalar gives 1).

    Returns
    -------
    ndarray (K,)
        A new float array.

    Raises
    ------
    DesignError
        If a value is not a finite real number or the length is not `n`.

    Examples
    --------
    >>> from udesmc.control._checks import as_joint_array
    >>> as_joint_array(0.05, "tf", 3).tolist()
    [0.05, 0.05, 0.05]
    >>> as_joint_array([0.05, float("nan")], "tf")
    Traceback (most recent call last):
    ...
    udesmc.errors.DesignError: tf[joint 2] = nan: must be finite
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DesignError(f"{name} = {value!r}: expected real numbers") from None
    if arr.ndim == 0:
        arr = np.full(1 if n is None else n, float(arr))
    if arr.ndim != 1:
        raise DesignError(f"{name}: expected one value per joint, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise DesignError(f"{name}: expected {n} values (one per joint), got {arr.shape[0]}")
    bad = ~np.isfinite(arr)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise DesignError(f"{name}[joint {j + 1}] = {float(arr[j])!r}: must be finite")
    return arr.copy()


def _first_bad(arr: np.ndarray, ok: np.ndarray, name: str, what: str) -> None:
    if not ok.all():
        j = int(np.flatnonzero(~ok)[0])
        raise DesignError(f"{name}[joint {j + 1}] = {float(arr[j])!r}: must be {what}")


def check_positive(value, name: str, n: int | None = None) -> np.ndarray:
    """`value` as a finite float array of shape (K,) with every entry > 0.

    Parameters
    ----------
    value : float or array_like (K,)
        One value per joint, or one for all.
    name : str
        Its name in error messages.
    n : int, optional
        The number of joints K required (see :func:`as_joint_array`).

    Returns
    -------
    ndarray (K,)

    Raises
    ------
    DesignError
        Naming the first joint whose value is not finite and > 0, or a wrong length.
    """
    arr = as_joint_array(value, name, n)
    _first_bad(arr, arr > 0, name, "> 0")
    return arr


def check_nonnegative(value, name: str, n: int | None = None) -> np.ndarray:
    """`value` as a finite float array of shape (K,) with every entry >= 0.

    Parameters
    ----------
    value : float or array_like (K,)
        One value per joint, or one for all.
    name : str
        Its name in error messages.
    n : int, optional
        The number of joints K required (see :func:`as_joint_array`).

    Returns
    -------
    ndarray (K,)

    Raises
    ------
    DesignError
        Naming the first joint whose value is not finite and >= 0, or a wrong length.
    """
    arr = as_joint_array(value, name, n)
    _first_bad(arr, arr >= 0, name, ">= 0")
    return arr


def check_open_lhp(poles, name: str) -> np.ndarray:
    """Return `poles` as a complex array after checking finiteness, Re < 0 and conjugate symmetry.

    Parameters
    ----------
    poles : array_like (m,) or (K, m)
        One set of poles (1/s), or one set per joint; each set must be closed under complex
        conjugation (so that real gains place it).
    name : str
        Their name in error messages.

    Returns
    -------
    ndarray (m,) or (K, m), complex

    Raises
    ------
    DesignError
        If the shape is not (m,) or (K, m), a pole is not finite or not in the open left
        half-plane, or a complex pole lacks its conjugate.

    Examples
    --------
    >>> from udesmc.control._checks import check_open_lhp
    >>> check_open_lhp([-3 + 4j, -3 - 4j], "poles").tolist()
    [(-3+4j), (-3-4j)]
    >>> check_open_lhp([[-1.0, -2.0], [-1.0, 0.5]], "poles")
    Traceback (most recent call last):
    ...
    udesmc.errors.DesignError: poles[joint 2] = [-1, 0.5]: pole 0.5 is not in the open left half-plane (real part must be < 0)
    """
    try:
        p = np.asarray(poles, dtype=complex)
    except (TypeError, ValueError):
        raise DesignError(f"{name} = {poles!r}: expected numbers") from None
    if p.ndim not in (1, 2) or p.size == 0:
        raise DesignError(f"{name}: expected a list of poles (or one list per joint), got shape {p.shape}")
    rows = p.reshape(-1, p.shape[-1])
    for j, row in enumerate(rows):
        label = f"{name}[joint {j + 1}]" if p.ndim == 2 else name
        if not np.all(np.isfinite(row)):
            raise DesignError(f"{label} = {_fmt(row)}: poles must be finite")
        if np.any(row.real >= 0):
            bad = row[row.real >= 0][0]
            raise DesignError(f"{label} = {_fmt(row)}: pole {_fmt1(bad)} is not in the open left half-plane "
                              "(real part must be < 0)")
        gap = np.abs(row[:, None] - row.conj()[None, :]).min(axis=1)
        if np.any(gap > 1e-9 * np.maximum(np.abs(row), 1.0)):
            raise DesignError(f"{label} = {_fmt(row)}: complex poles must come in conjugate pairs")
    return p


def as_pole_pairs(poles, n: int | None = None, name: str = "observer_poles") -> np.ndarray:
    """Observer pole pairs as a complex array of shape (K, 2), checked by :func:`check_open_lhp`.

    Parameters
    ----------
    poles : array_like (2,) or (K, 2)
        One pair of poles (1/s) for every joint, or a pair per joint.
    n : int, optional
        The number of joints K: a single pair is broadcast to it, and a (K, 2) array must
        have it; without it a single pair gives shape (1, 2).
    name : str
        Their name in error messages.

    Returns
    -------
    ndarray (K, 2), complex

    Raises
    ------
    DesignError
        As :func:`check_open_lhp`, or if a set is not a pair or there are not `n` pairs.
    """
    p = check_open_lhp(poles, name)
    if p.ndim == 1:
        p = p[None, :] if n is None else np.broadcast_to(p, (n, p.shape[0])).copy()
    if p.shape[-1] != 2:
        raise DesignError(f"{name}: expected a pair of poles per joint, got {p.shape[-1]}")
    if n is not None and p.shape[0] != n:
        raise DesignError(f"{name}: expected {n} pole pairs (one per joint), got {p.shape[0]}")
    return p


def _fmt1(z: complex) -> str:
    z = complex(z)
    return f"{z.real:g}" if z.imag == 0 else f"{z.real:g}{z.imag:+g}j"


def _fmt(row) -> str:
    return "[" + ", ".join(_fmt1(z) for z in np.ravel(row)) + "]"


def nominal_input(b) -> tuple[np.ndarray, np.ndarray | None]:
    """Split a nominal input description into (per-joint gain (K,), input matrix (K, K) or None).

    `b` is either the per-joint gains b_ii of Eq. (10), shape (K,), returned (checked) with
    None, or a nominal input matrix B0 = H0^-1 (1/(kg m^2)), shape (K, K), symmetric positive
    definite (Eq. 9 with a full H0): then the per-joint gain is 1 (the estimators take the
    commanded acceleration a = B0 tau) and B0 is returned.

    Parameters
    ----------
    b : array_like (K,) or (K, K)
        The per-joint gains b_ii or the input matrix B0 (1/(kg m^2)).

    Returns
    -------
    gain : ndarray (K,)
        The gains b_ii, or ones for a matrix.
    matrix : ndarray (K, K) or None
        A copy of B0, or None for per-joint gains.

    Raises
    ------
    DesignError
        If a gain is not finite and > 0, or the matrix is not square, finite, symmetric and
        positive definite.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.control._checks import nominal_input
    >>> gain, matrix = nominal_input(np.array([[2.0, 0.5], [0.5, 1.0]]))
    >>> gain.tolist(), matrix.shape
    ([1.0, 1.0], (2, 2))
    >>> nominal_input([2.0, 1.0])[1] is None
    True
    """
    arr = np.asarray(b, dtype=float) if not isinstance(b, np.ndarray) else b.astype(float)
    if arr.ndim != 2:
        return check_positive(b, "b"), None
    k = arr.shape[0]
    if arr.shape != (k, k) or not np.all(np.isfinite(arr)):
        raise DesignError(f"b: a nominal input matrix must be square and finite, got shape {arr.shape}")
    if not np.allclose(arr, arr.T, rtol=1e-10, atol=1e-12 * np.max(np.abs(arr))):
        raise DesignError("b: the nominal input matrix B0 = H0^-1 must be symmetric")
    ev = np.linalg.eigvalsh(0.5 * (arr + arr.T))
    if ev.min() <= 0:
        raise DesignError(f"b: the nominal input matrix must be positive definite (smallest eigenvalue {ev.min():g})")
    return np.ones(k), arr.copy()
