"""The augmented error system of Eq. (37)-(38) and a numerical verification of Eq. (39).

Two objects per joint, both 5-state with states (e_c1, e_c2, e_o1, e_o2, d_tilde) and input d_dot:

(a) :func:`printed_matrix` / :func:`printed_system` -- the block matrix as printed,

        [[A - B K, -B K, 0], [0, A - L C, B_d], [0, 0, -1/t_f]];

(b) :func:`implemented_system` -- the loop as implemented, composed from the blocks as they run
    (plant, observer + UDE estimator, controller; :func:`udesmc.linear.loop.implemented_loop`),
    taken to error coordinates e_c = R - x, e_o = x - x_hat, d_tilde = d - d_hat. (The tests check
    the composer against ``control.interconnect`` of the same blocks and against the loop written
    out by hand.)

Why they differ: the UDE is fed the observer's rate, so d_hat' = (beta2/t_f) e_o1
(:mod:`udesmc.control.estimator`), and

    d_tilde' = -(beta2 / t_f) e_o1 + d_dot      instead of   d_tilde' = -d_tilde / t_f + d_dot  (Eq. 36).

The (e_o, d_tilde) block then has characteristic polynomial
s^3 + beta1 s^2 + beta2 s + beta2/t_f instead of (s^2 + beta1 s + beta2)(s + 1/t_f).
The e_c block is the same in both, with eigenvalues the roots of s^2 + kv s + kp:
{0, -lam} for K = [0, lam/b] (Eq. 31) -- marginal, not asymptotic -- and {-lam, -eta0}
with the switching term linearised (eta0 |1 - exp(-|s|)| sgn(s) ~ eta0 s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dataclasses import replace

from ..control._spectra import EPS, charpoly, poly_from_roots, spectrum_match
from ..errors import DesignError
from ..util import PlotResult, ToDict
from ._threads import small_matrix_work
from .joint import LoopParameters
from .loop import implemented_loop

__all__ = ["ERROR_STATES", "printed_matrix", "error_coordinates", "to_error_system", "printed_system",
           "implemented_system", "quadratic_roots", "eq39_spectrum", "JointVerification", "Eq39Verification",
           "verify_eq39", "classify_stability"]

ERROR_STATES = ("e_c1", "e_c2", "e_o1", "e_o2", "d_tilde")
LOOP_STATES = ("theta", "theta_dot", "x_hat1", "x_hat2", "z")


def _stack(rows, shape):
    out = np.zeros(shape + (len(rows), len(rows[0])))
    for i, row in enumerate(rows):
        for j, v in enumerate(row):
            out[..., i, j] = v
    return out


def printed_matrix(kp, kv, beta1, beta2, tf) -> np.ndarray:
    """System matrix of Eq. (38) as printed, (..., 5, 5), with K = [kp/b, kv/b] (Eq. 31: kp = 0, kv = lam).

    b cancels: B K = [[0, 0], [kp, kv]]. Arguments broadcast against each other.

    Parameters
    ----------
    kp : array_like
        Feedback on the angle error (1/s^2); 0 for the printed K of Eq. (31).
    kv : array_like
        Feedback on the rate error (1/s); lam for the printed K.
    beta1, beta2 : array_like
        Observer gain L (1/s, 1/s^2), Eq. (29).
    tf : array_like
        UDE time constant t_f (s), > 0.

    Returns
    -------
    ndarray (..., 5, 5)
        The matrix on (e_c1, e_c2, e_o1, e_o2, d_tilde), the broadcast shape of the inputs first.

    Examples
    --------
    >>> from udesmc.linear.error_system import printed_matrix
    >>> printed_matrix(0.0, 6.5, 75.0, 1100.0, 0.05).tolist()[1]
    [0.0, -6.5, 0.0, -6.5, 0.0]
    """
    kp, kv, beta1, beta2, tf = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (kp, kv, beta1, beta2, tf)))
    z = np.zeros(kp.shape)
    o = np.ones(kp.shape)
    return _stack([[z, o, z, z, z],
                   [-kp, -kv, -kp, -kv, z],
                   [z, z, -beta1, o, z],
                   [z, z, -beta2, z, o],
                   [z, z, z, z, -1.0 / tf]], kp.shape)


def error_coordinates(tf: float) -> np.ndarray:
    """T (6, 6): (e_c1, e_c2, e_o1, e_o2, d_tilde, d) = T (theta, theta_dot, x_hat1, x_hat2, z, d), references zero.

    Eq. (33)-(36): e_c = R - x, e_o = x - x_hat, d_tilde = d - d_hat with the UDE's
    d_hat = (z - x_hat2) / t_f.

    Parameters
    ----------
    tf : float
        UDE time constant t_f (s).

    Returns
    -------
    ndarray (6, 6)
        The invertible change of coordinates.
    """
    return np.array([[-1.0, 0, 0, 0, 0, 0],
                     [0, -1.0, 0, 0, 0, 0],
                     [1.0, 0, -1.0, 0, 0, 0],
                     [0, 1.0, 0, -1.0, 0, 0],
                     [0, 0, 0, -1.0 / tf, 1.0 / tf, 1.0],
                     [0, 0, 0, 0, 0, 1.0]])


def to_error_system(A5: np.ndarray, E: np.ndarray, tf: float) -> tuple[np.ndarray, np.ndarray]:
    """Loop (states (theta, theta_dot, x_hat1, x_hat2, z), input d) -> 5-state error system with input d_dot.

    Parameters
    ----------
    A5 : ndarray (5, 5)
        The loop's system matrix on (theta, theta_dot, x_hat1, x_hat2, z) (1/s units per entry).
    E : ndarray (5, 1)
        The loop's input matrix of d (rad/s^2).
    tf : float
        UDE time constant t_f (s) of the loop, for :func:`error_coordinates`.

    Returns
    -------
    A : ndarray (5, 5)
        The error system's matrix on (e_c1, e_c2, e_o1, e_o2, d_tilde).
    B : ndarray (5, 1)
        Its input matrix of d_dot.

    Raises
    ------
    DesignError
        If the error dynamics depend on d itself (b_true != b).
    """
    A6 = np.zeros((6, 6))
    A6[:5, :5], A6[:5, 5:] = A5, E
    B6 = np.zeros((6, 1))
    B6[5, 0] = 1.0                                   # d' = d_dot
    T = error_coordinates(tf)
    Ae = T @ A6 @ np.linalg.inv(T)
    Be = T @ B6
    leak = np.max(np.abs(Ae[:5, 5]))
    if leak > 1e-9 * max(1.0, np.abs(Ae).max()):
        raise DesignError(f"the error dynamics depend on d itself (coupling {leak:.3g}): "
                          "the 5-state error system needs b_true = b")
    return Ae[:5, :5], Be[:5]


def printed_system(params: LoopParameters, j: int):
    """Construction (a): Eq. (38) as printed for joint `j`, a ``control.StateSpace`` (input d_dot).

    Parameters
    ----------
    params : LoopParameters
        The loop's parameters (their kp, kv as K).
    j : int
        Joint index, 0-based.

    Returns
    -------
    control.StateSpace
        States and outputs :data:`ERROR_STATES`, input ``d_dot`` (rad/s^3), named ``eq38_joint<j+1>``.
    """
    import control as ct

    A = printed_matrix(params.kp[j], params.kv[j], params.beta1[j], params.beta2[j], params.tf[j])
    B = np.array([[0.0], [0.0], [0.0], [0.0], [1.0]])
    return ct.ss(A, B, np.eye(5), np.zeros((5, 1)), inputs=["d_dot"], outputs=list(ERROR_STATES),
                 states=list(ERROR_STATES), name=f"eq38_joint{j + 1}")


def implemented_system(params: LoopParameters, j: int, r: float = 1.0, in_error_coordinates: bool = True):
    """Construction (b): the loop as implemented of joint `j` (:func:`udesmc.linear.loop.implemented_loop`)
    as a ``control.StateSpace``.

    With `in_error_coordinates` (and r = 1) the result is the 5-state error system
    (states e_c1, e_c2, e_o1, e_o2, d_tilde; input d_dot); otherwise the loop in its own
    states (theta, theta_dot, x_hat1, x_hat2, z) with input d.

    Parameters
    ----------
    params : LoopParameters
        The loop's parameters.
    j : int
        Joint index, 0-based.
    r : float
        b_true / b_nominal of the plant (1: the controller's own model).
    in_error_coordinates : bool
        Return the 5-state error system (needs r = 1) instead of the loop's own states.

    Returns
    -------
    control.StateSpace

    Raises
    ------
    udesmc.errors.DesignError
        If `in_error_coordinates` is asked for with r != 1 (the errors then depend on d itself).
    """
    import control as ct

    loop = implemented_loop(params.joint(j), r=r)
    A, E = loop.A[0], loop.E[0]
    if not in_error_coordinates:
        return ct.ss(A, E, np.eye(5), np.zeros((5, 1)), inputs=["d"], outputs=list(LOOP_STATES),
                     states=list(LOOP_STATES), name=f"loop_joint{j + 1}")
    Ae, Be = to_error_system(A, E, params.tf[j])
    return ct.ss(Ae, Be, np.eye(5), np.zeros((5, 1)), inputs=["d_dot"], outputs=list(ERROR_STATES),
                 states=list(ERROR_STATES), name=f"implemented_joint{j + 1}")


def quadratic_roots(c1, c0) -> np.ndarray:
    """Roots of s^2 + c1 s + c0 (c1 > 0) without cancellation, shape (..., 2) complex.

    Parameters
    ----------
    c1, c0 : array_like
        The coefficients (c1 > 0), broadcast against each other.

    Returns
    -------
    ndarray (..., 2) complex
        The larger-magnitude root first; a complex pair as exact conjugates.

    Examples
    --------
    >>> from udesmc.linear.error_system import quadratic_roots
    >>> quadratic_roots(6.5, 0.0).tolist()
    [(-6.5+0j), 0j]
    >>> quadratic_roots(40.0, 400.0).tolist()
    [(-20+0j), (-20+0j)]
    """
    c1 = np.asarray(c1, dtype=float)
    c0 = np.asarray(c0, dtype=float)
    disc = np.sqrt((c1 * c1 - 4.0 * c0).astype(complex))
    q = -(c1 + disc) / 2.0                          # the larger-magnitude root (c1 > 0)
    other = np.where(q == 0, 0.0, c0 / np.where(q == 0, 1.0, q))
    other = np.where(disc.imag != 0, np.conj(q), other)   # a complex pair: exact conjugates
    return np.stack([q, other + 0j], axis=-1)


def eq39_spectrum(params: LoopParameters, j: int) -> np.ndarray:
    """Eq. (39): roots of |sI - (A - BK)|, |sI - (A - LC)| and s + 1/t_f for joint `j`, (5,) complex.

    Parameters
    ----------
    params : LoopParameters
        The loop's parameters.
    j : int
        Joint index, 0-based.

    Returns
    -------
    ndarray (5,) complex
        Roots of s^2 + kv s + kp, of s^2 + beta1 s + beta2, and -1/t_f (1/s).
    """
    return np.concatenate([quadratic_roots(params.kv[j], params.kp[j]),
                           quadratic_roots(params.beta1[j], params.beta2[j]),
                           [-1.0 / params.tf[j] + 0j]])


def classify_stability(eigs, tol: float) -> str:
    """"asymptotic" (all Re < -tol), "marginal" (an eigenvalue within tol of the imaginary axis) or "unstable".

    Parameters
    ----------
    eigs : array_like
        Eigenvalues of a continuous-time system (1/s).
    tol : float
        Tolerance on the real parts (1/s).

    Returns
    -------
    str
        ``"asymptotic"``, ``"marginal"`` or ``"unstable"``.
    """
    re = np.real(eigs)
    if np.any(re > tol):
        return "unstable"
    if np.any(re >= -tol):
        return "marginal"
    return "asymptotic"


@dataclass
class JointVerification(ToDict):
    """Eq. (39) checked for one joint (see :func:`verify_eq39` for how).

    Eigenvalues are in 1/s, complex arrays of shape (5,).

    Attributes
    ----------
    joint : int
        Joint number, 1-based.
    predicted : ndarray (5,)
        The roots of Eq. (39)'s three factors (:func:`eq39_spectrum`).
    computed : ndarray (5,)
        Eigenvalues of the printed matrix of Eq. (38), matched to `predicted`.
    computed_transformed : ndarray (5,)
        The same after the similarity transform to (theta, theta_dot, x_hat1, x_hat2, z).
    errors : ndarray (5,)
        Per predicted root, the larger of the two matching errors.
    multiplicity : ndarray (5,) of int
        Multiplicity of each predicted root.
    tolerance : ndarray (5,)
        Multiplicity-aware tolerance of each root (a double root: about sqrt(eps) relative).
    max_error : float
        max(errors).
    charpoly_error, charpoly_tolerance : float
        Largest relative difference of the characteristic-polynomial coefficients and its tolerance.
    ok : bool
        Whether Eq. (39) holds within the tolerances.
    zero_eigenvalue : bool
        Whether a predicted root is zero (K = [0, lam/b] as printed).
    stability : str
        :func:`classify_stability` of `predicted`.
    linearised : ndarray (5,)
        Eigenvalues of the loop as implemented with eta0 s linearised (sorted).
    linearised_stability : str
        Its classification.
    implemented : ndarray (5,)
        Eigenvalues of the loop as implemented with the printed K (sorted).
    implemented_charpoly, printed_charpoly : ndarray (6,)
        Characteristic-polynomial coefficients of the implemented error system and of Eq. (39).
    implemented_matches_eq39 : bool
        Whether the implemented spectrum equals Eq. (39)'s within tolerance.
    implemented_max_error : float
        Largest distance between the two spectra (1/s).
    implemented_stability : str
        Classification of `implemented`.
    verdict : str
        One sentence summing up the above (computed from the fields).
    """

    joint: int
    predicted: np.ndarray
    computed: np.ndarray
    computed_transformed: np.ndarray
    errors: np.ndarray
    multiplicity: np.ndarray
    tolerance: np.ndarray
    max_error: float
    charpoly_error: float
    charpoly_tolerance: float
    ok: bool
    zero_eigenvalue: bool
    stability: str
    linearised: np.ndarray
    linearised_stability: str
    implemented: np.ndarray
    implemented_charpoly: np.ndarray
    printed_charpoly: np.ndarray
    implemented_matches_eq39: bool
    implemented_max_error: float
    implemented_stability: str
    verdict: str

    def _dict_fields(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            Every field by name (arrays as they are).
        """
        keys = ("joint", "predicted", "computed", "computed_transformed", "errors", "multiplicity", "tolerance",
                "max_error", "charpoly_error", "charpoly_tolerance", "ok", "zero_eigenvalue", "stability",
                "linearised", "linearised_stability", "implemented", "implemented_charpoly", "printed_charpoly",
                "implemented_matches_eq39", "implemented_max_error", "implemented_stability", "verdict")
        return {k: getattr(self, k) for k in keys}


@dataclass
class Eq39Verification(ToDict):
    """Result of :func:`verify_eq39`: one :class:`JointVerification` per joint.

    ``ok`` is True when the eigenvalue identity of Eq. (39) holds numerically for every
    joint's printed block matrix; the stability verdicts and the comparison with the loop
    as implemented are reported beside it whatever they say.

    Parameters
    ----------
    joints : list of JointVerification
        One per joint, in joint order.
    params : LoopParameters, optional
        The parameters that were verified.
    """

    joints: list = field(default_factory=list)
    params: LoopParameters | None = None

    @property
    def ok(self) -> bool:
        return all(j.ok for j in self.joints)

    def _dict_fields(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            ``ok`` and ``joints`` (each :meth:`JointVerification.to_dict`).
        """
        return {"ok": self.ok, "joints": [j.to_dict() for j in self.joints]}

    def plot(self):
        """Pole map per joint: Eq. (39)'s prediction, the printed matrix's eigenvalues, the loop as
        implemented and with the switching term linearised.

        Returns
        -------
        udesmc.util.PlotResult
            One axis per joint, in joint order: real part (1/s, symlog) against imaginary part
            (rad/s).
        """
        import matplotlib
        from matplotlib.figure import Figure

        n = len(self.joints)
        cols = min(3, n)
        rows = -(-n // cols)
        fig = Figure(figsize=(4.2 * cols, 3.6 * rows))
        axes = fig.subplots(rows, cols, squeeze=False).ravel()
        for ax, jv in zip(axes, self.joints):
            ax.axvline(0.0, color="0.6", lw=0.8)
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.plot(jv.predicted.real, jv.predicted.imag, "o", mfc="none", ms=10, label="Eq. (39) predicted")
            ax.plot(jv.computed.real, jv.computed.imag, "x", ms=8, label="Eq. (38) matrix")
            ax.plot(jv.implemented.real, jv.implemented.imag, "s", mfc="none", ms=6, label="as implemented")
            ax.plot(jv.linearised.real, jv.linearised.imag, "+", ms=9, label="implemented, eta0 s linearised")
            ax.set_xscale("symlog", linthresh=1.0)
            # the verdict against the tolerances, not the error itself (rounding, which differs between machines)
            ax.set_title(f"joint {jv.joint}: Eq. (39) {'confirmed' if jv.ok else 'NOT confirmed'} "
                         f"(tolerance {float(np.max(jv.tolerance)):.1e} 1/s)", fontsize=9)
            ax.set_xlabel("real part (1/s)")
            ax.set_ylabel("imaginary part (rad/s)")
        for ax in axes[n:]:
            ax.set_visible(False)
        axes[0].legend(fontsize=7, loc="upper left")
        fig.suptitle("Closed-loop eigenvalues per joint")
        fig.tight_layout()
        return PlotResult(fig, axes[:n])


def _physical_map(tf: float) -> np.ndarray:
    """P (5, 5): error coordinates = P (theta, theta_dot, x_hat1, x_hat2, z) with d = 0."""
    return error_coordinates(tf)[:5, :5]


@small_matrix_work
def verify_eq39(params: LoopParameters, zero_tol: float | None = None) -> Eq39Verification:
    """Check Eq. (39) numerically for every joint.

    For each joint the printed matrix of Eq. (38) (:func:`printed_matrix`, with the printed K,
    i.e. without the switching term) is compared with the roots of the three factors of
    Eq. (39) (:func:`eq39_spectrum`): characteristic-polynomial coefficients (Faddeev-LeVerrier,
    no eigenvalues involved) and eigenvalues with multiplicity-aware tolerances
    (:func:`udesmc.control._spectra.spectrum_match`), both for the matrix itself and after the
    similarity transform to the implementation's states (theta, theta_dot, x_hat1, x_hat2, z),
    where a defective double eigenvalue (an observer pole equal to -1/t_f) is only good to about
    sqrt(eps).

    Parameters
    ----------
    params : LoopParameters
        Without linearisation (kp, kv) are the printed K = [0, lam/b]; the linearised spectrum
        is reported beside it.
    zero_tol : float, optional
        |eigenvalue| below which an eigenvalue counts as zero (default: the double-root tolerance).

    Returns
    -------
    Eq39Verification

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.config import load_gains
    >>> from udesmc.linear import LoopParameters, verify_eq39
    >>> v = verify_eq39(LoopParameters.from_gains(load_gains().smc_ude, np.ones(6)))
    >>> v.ok, [j.stability for j in v.joints][:2], v.joints[2].multiplicity.tolist()
    (True, ['marginal', 'marginal'], [1, 1, 1, 2, 2])
    """
    out = Eq39Verification(params=params)
    loops = implemented_loop(params)
    if params.law == "smc-ude" and not params.linearised:
        lin_params = replace(params, kp=params.eta0 * params.lam, kv=params.lam + params.eta0, linearised=True)
        lin_loops = implemented_loop(lin_params).A
    else:
        lin_loops = None
    for j in range(params.n_joints):
        kp, kv, b1, b2, tf = params.kp[j], params.kv[j], params.beta1[j], params.beta2[j], params.tf[j]
        A = printed_matrix(kp, kv, b1, b2, tf)
        pred = eq39_spectrum(params, j)
        direct = spectrum_match(A, pred)
        P = _physical_map(tf)
        A_phys = np.linalg.solve(P, A @ P)
        transformed = spectrum_match(A_phys, pred)
        errors = np.maximum(direct.errors, transformed.errors)
        tol = np.minimum(direct.tolerance, transformed.tolerance)
        ok = direct.ok and transformed.ok
        ztol = direct.scale * np.sqrt(EPS) if zero_tol is None else zero_tol
        zero = bool(np.any(np.abs(pred) <= ztol))
        stability = classify_stability(pred, ztol)
        # the loop as implemented (the composer of the control blocks) and with eta0 s linearised
        A_err, _ = to_error_system(loops.A[j], loops.E[j], tf)
        impl = np.linalg.eigvals(A_err)
        impl_match = spectrum_match(A_err, pred, computed=impl)
        lin_A = A_err if lin_loops is None else lin_loops[j]
        lin = np.linalg.eigvals(lin_A)
        impl_stab = classify_stability(impl, ztol)
        lin_stab = classify_stability(lin, ztol)
        parts = [("Eq. (39) confirmed" if ok else "Eq. (39) NOT confirmed")
                 + f" (max eigenvalue error {float(np.max(errors)):.2e}, charpoly error "
                   f"{max(direct.charpoly_error, transformed.charpoly_error):.1e})",
                 f"printed system {stability}" + (" (eigenvalue 0 from K = [0, lam/b])" if zero else ""),
                 f"as implemented {impl_stab}, " + ("same spectrum" if impl_match.ok else
                                                     f"spectrum differs by up to {impl_match.max_error:.3g} 1/s"),
                 f"with eta0 s linearised {lin_stab} (slowest {np.max(lin.real):.3g} 1/s)"]
        out.joints.append(JointVerification(
            joint=j + 1, predicted=pred, computed=direct.computed, computed_transformed=transformed.computed,
            errors=errors, multiplicity=direct.multiplicity, tolerance=tol, max_error=float(np.max(errors)),
            charpoly_error=max(direct.charpoly_error, transformed.charpoly_error),
            charpoly_tolerance=direct.charpoly_tolerance, ok=ok, zero_eigenvalue=zero, stability=stability,
            linearised=np.sort_complex(lin), linearised_stability=lin_stab, implemented=np.sort_complex(impl),
            implemented_charpoly=charpoly(A_err), printed_charpoly=poly_from_roots(pred),
            implemented_matches_eq39=impl_match.ok, implemented_max_error=impl_match.max_error,
            implemented_stability=impl_stab, verdict="; ".join(parts)))
    return out
