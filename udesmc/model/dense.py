"""Small dense matrices, with the same bits on every machine: products, solves, inverses and the exponential.

numpy's ``@``, :func:`numpy.linalg.inv` and :func:`scipy.linalg.expm` call BLAS and LAPACK, whose kernels
are chosen for the CPU at run time (OpenBLAS's ``DYNAMIC_ARCH``): another CPU sums in another order, with or
without fused multiply-adds, and the results differ in their last bits. A loop that measures its angles
with an encoder turns such a difference into another rounding of some count, then into another trajectory:
the same design, run on the same files, printed 141 % on one machine and 148 % on another. The matrices a
sampled run is built from (the nominal model's inverse, the controllers' input matrices, the estimators'
discretisation) are therefore computed here, with numpy's elementwise operations in a fixed order: each
is one IEEE operation, correctly rounded whatever the CPU, so the result does not depend on the machine.

The sizes are those of a controller (at most a few tens of rows), batched over leading dimensions; the
cost is a Python loop over one matrix dimension. Accuracy: as LAPACK's (partial pivoting) and as
:func:`scipy.linalg.expm` (Pade (6, 6) with scaling and squaring, relative error below 1e-14 for the
estimators' matrices), checked against both in the tests.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["matmul", "solve", "inv", "expm", "norm1"]

#: Pade (6, 6) coefficients c_k = c_{k-1} (q - k + 1) / (k (2q - k + 1)), q = 6.
_PADE = (1.0, 1.0 / 2.0, 5.0 / 44.0, 1.0 / 66.0, 1.0 / 792.0, 1.0 / 15840.0, 1.0 / 665280.0)
#: The exponential's argument is halved until its 1-norm is at most this (the Pade error is then below 2e-17).
_THETA = 0.5


def matmul(a, b) -> np.ndarray:
    """``a @ b`` for stacks of matrices, summed over the inner index in order (machine-independent bits).

    Parameters
    ----------
    a : array_like (..., n, k)
    b : array_like (..., k, m)

    Returns
    -------
    ndarray (..., n, m)
        The leading dimensions broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.model.dense import matmul
    >>> matmul(np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[0.5], [0.25]])).ravel().tolist()
    [1.0, 2.5]
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim < 2 or b.ndim < 2 or a.shape[-1] != b.shape[-2]:
        raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not multiply as matrices")
    out = a[..., :, 0, None] * b[..., None, 0, :]
    for j in range(1, a.shape[-1]):
        out = out + a[..., :, j, None] * b[..., None, j, :]
    return out


def norm1(a) -> np.ndarray:
    """The 1-norm (largest column sum of |a|) of each matrix of a stack, summed in order.

    Parameters
    ----------
    a : array_like (..., n, m)

    Returns
    -------
    ndarray (...)
    """
    a = np.abs(np.asarray(a, dtype=float))
    s = a[..., 0, :]
    for i in range(1, a.shape[-2]):
        s = s + a[..., i, :]
    return s.max(axis=-1)


def solve(a, b) -> np.ndarray:
    """The solution x of ``a x = b`` for stacks of square matrices: Gaussian elimination, partial pivoting.

    Parameters
    ----------
    a : array_like (..., n, n)
    b : array_like (..., n, m) or (..., n)
        One right-hand side per column (or one vector).

    Returns
    -------
    ndarray
        Shaped like `b` with the leading dimensions broadcast.

    Raises
    ------
    numpy.linalg.LinAlgError
        If some matrix of the stack is singular (a zero pivot) or not finite.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.model.dense import solve
    >>> solve(np.array([[0.0, 2.0], [4.0, 0.0]]), np.array([2.0, 8.0])).tolist()
    [2.0, 1.0]
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim < 2 or a.shape[-1] != a.shape[-2]:
        raise ValueError(f"solve: a of shape {a.shape} is not a (stack of) square matrices")
    vector = b.ndim == a.ndim - 1 and b.shape[-1] == a.shape[-1]
    if vector:
        b = b[..., None]
    n, m = a.shape[-1], b.shape[-1]
    if b.shape[-2] != n:
        raise ValueError(f"solve: b of shape {b.shape} does not match a of shape {a.shape}")
    batch = np.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    w = np.concatenate([np.broadcast_to(a, batch + (n, n)), np.broadcast_to(b, batch + (n, m))], axis=-1)
    if not np.all(np.isfinite(w)):
        raise np.linalg.LinAlgError("solve: the matrix or the right-hand side is not finite")
    w = w.reshape((-1, n, n + m)).copy()
    rows = np.arange(w.shape[0])
    for k in range(n):
        p = k + np.argmax(np.abs(w[:, k:, k]), axis=1)
        top = w[rows, p].copy()
        w[rows, p] = w[:, k]
        w[:, k] = top
        pivot = w[:, k, k]
        if np.any(pivot == 0.0):
            raise np.linalg.LinAlgError("solve: singular matrix")
        f = w[:, k + 1:, k] / pivot[:, None]
        w[:, k + 1:, k:] = w[:, k + 1:, k:] - f[:, :, None] * w[:, None, k, k:]
    x = np.empty((w.shape[0], n, m))
    for k in range(n - 1, -1, -1):
        s = w[:, k, n:]
        for j in range(k + 1, n):
            s = s - w[:, k, j, None] * x[:, j]
        x[:, k] = s / w[:, k, k, None]
    x = x.reshape(batch + (n, m))
    return x[..., 0] if vector else x


def inv(a) -> np.ndarray:
    """The inverse of each square matrix of a stack (:func:`solve` against the identity).

    Parameters
    ----------
    a : array_like (..., n, n)

    Returns
    -------
    ndarray (..., n, n)

    Raises
    ------
    numpy.linalg.LinAlgError
        If some matrix is singular or not finite.
    """
    a = np.asarray(a, dtype=float)
    return solve(a, np.broadcast_to(np.eye(a.shape[-1]), a.shape))


def expm(a) -> np.ndarray:
    """The matrix exponential of each square matrix of a stack: Pade (6, 6) with scaling and squaring.

    Each matrix is halved s times until its 1-norm is at most 1/2 (s chosen per matrix from a norm summed
    in order, so the same on every machine), the Pade approximant is solved for, and squared s times.

    Parameters
    ----------
    a : array_like (..., n, n)

    Returns
    -------
    ndarray (..., n, n)
        Non-finite, without a warning, where the exponential is beyond floating point (e.g. a UDE time
        constant of 1e-300 s over a sample of 1e-3 s).

    Raises
    ------
    numpy.linalg.LinAlgError
        If some matrix is not finite.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.model.dense import expm
    >>> expm(np.array([[0.0, 0.5], [0.0, 0.0]])).tolist()      # nilpotent: I + A
    [[1.0, 0.5], [0.0, 1.0]]
    """
    a = np.asarray(a, dtype=float)
    if a.ndim < 2 or a.shape[-1] != a.shape[-2]:
        raise ValueError(f"expm: a of shape {a.shape} is not a (stack of) square matrices")
    if not np.all(np.isfinite(a)):
        raise np.linalg.LinAlgError("expm: the matrix is not finite")
    n = a.shape[-1]
    flat = a.reshape((-1, n, n))
    norms = norm1(flat)
    steps = np.array([max(0, math.frexp(v / _THETA)[1]) if v > _THETA else 0 for v in norms.tolist()], dtype=int)
    out = np.empty_like(flat)
    for s in np.unique(steps).tolist():       # one batch per number of squarings
        idx = np.nonzero(steps == s)[0]
        x = flat[idx] * (0.5 ** s)                 # a power of two: exact
        eye = np.broadcast_to(np.eye(n), x.shape)
        power = eye
        num = eye * _PADE[0]
        den = eye * _PADE[0]
        for k in range(1, len(_PADE)):
            power = matmul(power, x)
            term = power * _PADE[k]
            num = num + term
            den = den + term if k % 2 == 0 else den - term
        r = solve(den, num)
        with np.errstate(over="ignore", invalid="ignore"):     # an exponential beyond floating point: inf/nan
            for _ in range(s):                               # entries, which a run meets as non-finite (diverges)
                r = matmul(r, r)
        out[idx] = r
    return out.reshape(a.shape)
