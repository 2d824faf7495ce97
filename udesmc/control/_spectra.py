"""Robust comparison of a computed spectrum with a predicted one.

Eigenvalues of a defective matrix are ill-conditioned: a Jordan block of size
m perturbed by machine precision moves its eigenvalue by about eps**(1/m), so
a double eigenvalue is only good to about sqrt(eps). The characteristic
polynomial's coefficients stay well conditioned. These helpers compare both:
coefficients (computed without eigenvalues, by the Faddeev-LeVerrier
recursion) and eigenvalues with tolerances that grow with multiplicity.
All functions accept a batch of matrices (..., n, n).
"""

from __future__ import annotations

import numpy as np

__all__ = ["charpoly", "poly_from_roots", "charpoly_error", "spectrum_match", "SpectrumMatch", "EPS"]

EPS = float(np.finfo(float).eps)
#: safety factor on the first-order perturbation bounds
SAFETY = 100.0


def charpoly(a) -> np.ndarray:
    """Coefficients of det(s I - A), highest power first (monic), by Faddeev-LeVerrier.

    Parameters
    ----------
    a : array_like, shape (..., n, n)
        One matrix or a batch.

    Returns
    -------
    ndarray, shape (..., n + 1)
        Coefficients c_0 = 1, c_1, ..., c_n of s^n + c_1 s^(n-1) + ... + c_n.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.control._spectra import charpoly
    >>> charpoly(np.array([[0.0, 1.0], [-2.0, -3.0]])).tolist()
    [1.0, 3.0, 2.0]
    """
    a = np.asarray(a)
    n = a.shape[-1]
    dtype = np.result_type(a.dtype, float)
    coeffs = np.zeros(a.shape[:-2] + (n + 1,), dtype=dtype)
    coeffs[..., 0] = 1.0
    eye = np.eye(n, dtype=dtype)
    m = np.zeros_like(a, dtype=dtype)
    for k in range(1, n + 1):
        m = a @ m + coeffs[..., k - 1, None, None] * eye      # M_k = A M_{k-1} + c_{k-1} I
        coeffs[..., k] = -np.trace(a @ m, axis1=-2, axis2=-1) / k
    return coeffs


def poly_from_roots(roots) -> np.ndarray:
    """Monic polynomial coefficients (highest first) with the given roots, batched over leading axes.

    Parameters
    ----------
    roots : array_like, shape (..., n)
        The roots, with multiplicity.

    Returns
    -------
    ndarray, shape (..., n + 1)
        Real when every imaginary part is negligible (conjugate roots), else complex.

    Examples
    --------
    >>> from udesmc.control._spectra import poly_from_roots
    >>> poly_from_roots([-1.0, -2.0]).tolist(), poly_from_roots([-3 + 4j, -3 - 4j]).tolist()
    ([1.0, 3.0, 2.0], [1.0, 6.0, 25.0])
    """
    r = np.asarray(roots, dtype=complex)
    c = np.zeros(r.shape[:-1] + (r.shape[-1] + 1,), dtype=complex)
    c[..., 0] = 1.0
    for k in range(r.shape[-1]):
        c[..., 1:k + 2] = c[..., 1:k + 2] - r[..., k, None] * c[..., 0:k + 1]
    if np.all(np.abs(c.imag) <= 1e-12 * (1 + np.abs(c.real))):
        return c.real.copy()
    return c


def charpoly_error(computed, predicted, scale) -> np.ndarray:
    """Largest coefficient difference of two monic polynomials in the normalised variable s / scale.

    ``max_k |c_k - p_k| / scale**k``: scale-free, so it can be compared with a
    small multiple of machine precision whatever the size of the poles.

    Parameters
    ----------
    computed, predicted : array_like, shape (..., n + 1)
        Monic coefficients, highest power first.
    scale : float or array_like (...)
        The size of the roots (1/s), e.g. max(1, ||A||, max |root|).

    Returns
    -------
    ndarray, shape (...)
        The largest normalised difference.

    Examples
    --------
    >>> from udesmc.control._spectra import charpoly_error
    >>> float(charpoly_error([1.0, 30.0, 200.0], [1.0, 30.0, 200.1], 10.0))
    0.001
    """
    c = np.asarray(computed)
    p = np.asarray(predicted)
    n = c.shape[-1] - 1
    scale = np.asarray(scale, dtype=float)[..., None]
    weights = scale ** np.arange(n + 1)
    return np.max(np.abs(c - p) / weights, axis=-1)


class SpectrumMatch:
    """Result of :func:`spectrum_match` for one matrix.

    Parameters
    ----------
    computed, predicted : ndarray (n,) complex
        Paired eigenvalues (see Attributes).
    errors : ndarray (n,)
        |computed - predicted| per pair.
    multiplicity : ndarray (n,) int
        Multiplicity of each predicted eigenvalue.
    tolerance : ndarray (n,)
        Allowed error per pair.
    cp_err, cp_tol : float
        Characteristic-polynomial error and its tolerance.
    scale : float
        max(1, ||B||_2, max |predicted|), B the balanced A.

    Attributes
    ----------
    computed, predicted : ndarray (n,) complex
        Eigenvalues, `computed` reordered to pair with `predicted`.
    errors : ndarray (n,)
        |computed - predicted| per pair.
    multiplicity : ndarray (n,) int
        Multiplicity of each predicted eigenvalue (clustered within the tolerance of a double root).
    tolerance : ndarray (n,)
        Allowed error per pair: scale * (SAFETY * eps)**(1/m), and for a simple eigenvalue
        near another one SAFETY * eps * scale**2 / gap (capped at the double-root value);
        scale = max(1, ||B||_2, max |predicted|), B the balanced A (:func:`scipy.linalg.matrix_balance`),
        whose norm is the scale of the eigenvalue solver's rounding (it balances first). An isolated simple eigenvalue gets its
        first-order bound SAFETY * eps * scale * kappa_i instead where that is tighter (kappa_i its
        condition number in B): a badly scaled matrix (observer gains of 1e5)
        no longer widens the tolerance of a well-conditioned eigenvalue to hundreds of 1/s.
    charpoly_error : float
        :func:`charpoly_error` of det(sI - A) against the predicted polynomial.
    charpoly_tolerance : float
        SAFETY * n * eps.
    scale : float
        max(1, ||B||_2, max |predicted|), B the balanced A.
    max_error : float
        The largest of `errors`.
    eigen_ok, charpoly_ok : bool
        Every pair within its tolerance; the polynomial within its tolerance.
    ok : bool
        Both.
    """

    def __init__(self, computed, predicted, errors, multiplicity, tolerance, cp_err, cp_tol, scale):
        self.computed, self.predicted = computed, predicted
        self.errors, self.multiplicity, self.tolerance = errors, multiplicity, tolerance
        self.charpoly_error, self.charpoly_tolerance, self.scale = float(cp_err), float(cp_tol), float(scale)
        self.max_error = float(np.max(errors)) if errors.size else 0.0
        self.eigen_ok = bool(np.all(errors <= tolerance))
        self.charpoly_ok = bool(cp_err <= cp_tol)
        self.ok = self.eigen_ok and self.charpoly_ok

    def __repr__(self) -> str:
        return (f"SpectrumMatch(ok={self.ok}, max_error={self.max_error:.3g}, "
                f"charpoly_error={self.charpoly_error:.3g}, multiplicity={self.multiplicity.tolist()})")


def _condition_numbers(a: np.ndarray, pred: np.ndarray) -> tuple[float, np.ndarray]:
    """(||B||_2, kappa) of the balanced matrix B = D^-1 A D: the eigenvalue condition numbers
    kappa_i = ||y_i|| ||x_i|| / |y_i^H x_i| of B, paired with `pred` (LAPACK's eigenvalue solvers balance
    first, so their error is about eps ||B|| kappa_i for a simple eigenvalue, however large ||A|| is)."""
    from scipy.linalg import eig, matrix_balance
    from scipy.optimize import linear_sum_assignment

    if a.size == 0 or not np.all(np.isfinite(a)):
        return float("inf"), np.full(pred.size, np.inf)
    b, _ = matrix_balance(a, permute=False)
    w, vl, vr = eig(b, left=True, right=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / np.abs(np.sum(np.conj(vl) * vr, axis=0))
    kappa = np.where(np.isfinite(kappa), kappa, np.inf)
    rows, cols = linear_sum_assignment(np.abs(w[:, None] - pred[None, :]))
    out = np.full(pred.size, np.inf)
    out[cols] = kappa[rows]
    return float(np.linalg.norm(b, 2)), out


def _multiplicity_and_tolerance(pred: np.ndarray, scale: float, simple_bound=None) -> tuple[np.ndarray, np.ndarray]:
    """Multiplicity of each predicted root and the eigenvalue tolerance it gets.

    A cluster of m roots within scale sqrt(delta) (delta = SAFETY eps) is an m-fold root, good to
    scale delta^(1/m). Nearby roots make a root more sensitive still: to first order its error is
    delta scale / prod_j min(1, |lambda_i - lambda_j| / scale)^(1/m), never looser than if all the
    roots within scale delta^(1/n) formed one cluster.
    """
    n = pred.size
    delta = SAFETY * EPS
    dist = np.abs(pred[:, None] - pred[None, :])
    cluster = dist <= scale * np.sqrt(delta)
    mult = cluster.sum(axis=1)
    tol = scale * delta ** (1.0 / mult)
    rel = np.minimum(np.where(cluster, 1.0, dist / scale), 1.0)
    with np.errstate(divide="ignore"):
        near = scale * (delta / np.prod(rel, axis=1)) ** (1.0 / mult)
    wide = (dist <= scale * delta ** (1.0 / max(n, 2))).sum(axis=1)
    cap = scale * delta ** (1.0 / np.maximum(wide, mult))
    simple_cap = np.where(wide > mult, cap, scale * np.sqrt(delta))     # an isolated simple root: sqrt(delta)
    if simple_bound is not None:      # its first-order bound, where known and tighter: delta ||B|| kappa
        simple_cap = np.where(wide > mult, simple_cap, np.minimum(simple_cap, simple_bound))
    tol = np.maximum(tol, np.minimum(near, np.where(mult == 1, simple_cap, cap)))
    if simple_bound is not None:
        tol = np.where((mult == 1) & (wide == 1), np.minimum(tol, np.maximum(simple_bound, delta * scale)), tol)
    return mult, tol


def spectrum_match(a, predicted, computed=None) -> SpectrumMatch:
    """Compare the spectrum of `a` (n, n) with `predicted` roots (n,), robustly.

    Parameters
    ----------
    a : array_like (n, n)
        The matrix.
    predicted : array_like (n,)
        The eigenvalues it should have, with multiplicity.
    computed : array_like (n,), optional
        Eigenvalues already computed (default ``numpy.linalg.eigvals(a)``).

    Returns
    -------
    SpectrumMatch
        The pairing (by a minimum-cost assignment), the errors, tolerances and verdict.

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.control._spectra import spectrum_match
    >>> m = spectrum_match(np.array([[-2.0, 1.0], [0.0, -2.0]]), [-2.0, -2.0])
    >>> m.ok, m.multiplicity.tolist()
    (True, [2, 2])
    """
    from scipy.optimize import linear_sum_assignment

    a = np.asarray(a, dtype=float)
    pred = np.asarray(predicted, dtype=complex).ravel()
    comp = np.linalg.eigvals(a) if computed is None else np.asarray(computed, dtype=complex).ravel()
    b_norm, kappa = _condition_numbers(a, pred)
    # LAPACK balances before it solves, so the balanced norm is the scale of its rounding errors
    scale = max(1.0, min(float(np.linalg.norm(a, 2)), b_norm), float(np.max(np.abs(pred), initial=0.0)))
    cost = np.abs(comp[:, None] - pred[None, :])
    rows, cols = linear_sum_assignment(cost)
    paired = np.empty_like(pred)
    paired[cols] = comp[rows]
    errors = np.abs(paired - pred)
    simple = SAFETY * EPS * scale * kappa
    mult, tol = _multiplicity_and_tolerance(pred, scale, simple)
    cp_err = charpoly_error(charpoly(a), poly_from_roots(pred), scale)
    cp_tol = SAFETY * a.shape[0] * EPS
    return SpectrumMatch(paired, pred, errors, mult, tol, cp_err, cp_tol, scale)
