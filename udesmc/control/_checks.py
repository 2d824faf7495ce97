"""Input checks shared by the controller blocks and the linear analysis.

Every check raises :class:`~udesmc.errors.DesignError` with a message naming
the quantity, the joint and the offending value; none uses ``assert``.
"""

from __future__ import annotations

import numpy as np

from ..errors import DesignError

__all__ = ["positive_scalar", "as_joint_array", "check_positive", "check_nonnegative", "as_pole_pairs", "check_open_lhp",
           "nominal_input", "HOLDS"]

#: How the sampled estimator treats the measured angle between samples (see :mod:`udesmc.control.estimator`).
HOLDS = ("zoh", "foh")


def positive_scalar(value, name: str) -> float:
    """A single finite number > 0 (e.g. a sample time in s).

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

    Raises
    ------
    DesignError
        If a value is not a finite real number or the length is not `n`.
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
    """Finite and > 0, shape (K,)."""
    arr = as_joint_array(value, name, n)
    _first_bad(arr, arr > 0, name, "> 0")
    return arr


def check_nonnegative(value, name: str, n: int | None = None) -> np.ndarray:
    """Finite and >= 0, shape (K,)."""
    arr = as_joint_array(value, name, n)
    _first_bad(arr, arr >= 0, name, ">= 0")
    return arr


def check_open_lhp(poles, name: str) -> np.ndarray:
    """Return `poles` as a complex array after checking finiteness, Re < 0 and conjugate symmetry.

    `poles` has shape (m,) for one set or (K, m) for one set per joint; each set
    must be closed under complex conjugation (so that real gains place it).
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
    """Observer pole pairs as a complex array of shape (K, 2), checked by :func:`check_open_lhp`."""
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

    `b` is either the per-joint gains b_ii of Eq. (10), shape (K,), returned as they are with
    None, or a nominal input matrix B0 = H0^-1 (1/(kg m^2)), shape (K, K), symmetric positive
    definite (Eq. 9 with a full H0): then the per-joint gain is 1 (the estimators take the
    commanded acceleration a = B0 tau) and B0 is returned.

    Raises
    ------
    DesignError
        If a gain is not finite and > 0, or the matrix is not square, finite, symmetric and
        positive definite.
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
