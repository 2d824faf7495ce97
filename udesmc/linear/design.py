"""Gain design for one joint: controller gain K (Eq. 31), observer gain L (Eq. 29), k = D + eta,
and the placement of the observer + UDE as they are implemented.

Two forms:

* :func:`design_joint` -- the paper's way: observer poles (p1, p2) and t_f in, L out
  (closed form, handles repeated poles); reports the spectrum of the printed error
  system (Eq. 38-39) and of the loop as implemented, which differ
  (:mod:`udesmc.linear.error_system`).
* :func:`design_estimator` -- places the three poles of the observer and UDE together as
  implemented: s^3 + beta1 s^2 + beta2 s + beta2/t_f = (s - P1)(s - P2)(s - P3), so
  beta1 = c2, beta2 = c1, t_f = c1 / c0 with c the coefficients of the desired polynomial.
  Every set in the open left half-plane gives beta1, beta2, t_f > 0 (the coefficients of a
  Hurwitz polynomial are positive); a set with a non-positive coefficient cannot be placed
  with any t_f > 0 and is refused with that reason.

:func:`evaluate_designs` evaluates many candidate designs at once (spectra, stability margin,
damping, exact stable range of the input-gain ratio r), vectorised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control._checks import check_nonnegative, check_open_lhp, positive_scalar
from ..control._spectra import poly_from_roots, spectrum_match
from ..control.observer import observer_gain, plant_matrices
from ..errors import DesignError
from ..util import PlotResult, ToDict
from ._threads import small_matrix_work
from .error_system import printed_matrix, quadratic_roots
from .loop import compose, realisation
from .robustness import loop_parameters_of, stable_r_range

__all__ = ["require_margin", "controller_gain", "check_controllable_observable", "JointDesign", "design_joint", "EstimatorDesign",
           "design_estimator", "DesignBatch", "evaluate_designs"]


def controller_gain(lam: float, b: float) -> np.ndarray:
    """K = [0, lam / b] (Eq. 31), in N m per (rad, rad/s).

    Parameters
    ----------
    lam : float
        Sliding-surface slope lambda (1/s), > 0.
    b : float
        Nominal input gain b_ii (1/(kg m^2)), > 0.

    Returns
    -------
    ndarray (2,)
        The state feedback gain on (theta, theta_dot).

    Raises
    ------
    udesmc.errors.DesignError
        If `lam` or `b` is not finite and > 0.

    Examples
    --------
    >>> from udesmc.linear.design import controller_gain
    >>> controller_gain(6.5, 2.0).tolist()
    [0.0, 3.25]
    """
    return np.array([0.0, positive_scalar(lam, "lam") / positive_scalar(b, "b")])


def check_controllable_observable(b: float) -> None:
    """Raise DesignError unless (A, B) is controllable and (A, C) observable (Eq. 27-28).

    Parameters
    ----------
    b : float
        Input gain b_ii of the joint's plant (1/(kg m^2)).

    Raises
    ------
    udesmc.errors.DesignError
        If the rank test fails (b = 0 makes (A, B) uncontrollable).
    """
    A, B, _, C = plant_matrices(b)
    ctrb = np.hstack([B, A @ B])
    obsv = np.vstack([C, C @ A])
    if np.linalg.matrix_rank(ctrb) < 2:
        raise DesignError(f"(A, B) is not controllable for b = {b!r}")
    if np.linalg.matrix_rank(obsv) < 2:
        raise DesignError("(A, C) is not observable")


def _as_poles(poles, n: int, name: str) -> np.ndarray:
    p = check_open_lhp(poles, name)
    if p.ndim != 1 or p.size != n:
        raise DesignError(f"{name}: expected {n} poles, got {np.size(poles)}")
    return p


@dataclass
class JointDesign(ToDict):
    """Gains of one joint and the spectra they give.

    Attributes
    ----------
    b : float
        Nominal input gain (1/(kg m^2)).
    lam : float
        Sliding-surface slope (1/s).
    eta0 : float
        Reaching gain (rad/s^2), Eq. (25).
    D : float
        Bound of the UDE error (rad/s^2), Eq. (19), (24).
    tf : float
        UDE filter time constant (s).
    k_max : float
        D + eta0, the largest switching gain (rad/s^2), Eq. (24)-(25).
    K : ndarray (2,)
        Controller gain (Eq. 31), N m per (rad, rad/s).
    L : ndarray (2,)
        Observer gain [beta1, beta2] (1/s, 1/s^2), Eq. (29).
    observer_poles : ndarray (2,) complex
        The eigenvalues of A - L C (1/s), placed and verified.
    poles : ndarray (5,) complex
        Eigenvalues of the printed error system (Eq. 38), i.e. Eq. (39)'s roots (1/s).
    implemented : ndarray (5,) complex
        Eigenvalues of the loop as implemented with the printed K (1/s).
    implemented_linearised : ndarray (5,) complex
        The same with the switching term linearised (eta0 s).
    margin : float
        -max real part of `implemented_linearised` (1/s).
    """

    b: float
    lam: float
    eta0: float
    D: float
    tf: float
    K: np.ndarray
    L: np.ndarray
    observer_poles: np.ndarray
    poles: np.ndarray
    implemented: np.ndarray
    implemented_linearised: np.ndarray

    @property
    def k_max(self) -> float:
        return self.D + self.eta0

    @property
    def margin(self) -> float:
        return float(-np.max(self.implemented_linearised.real))

    def _dict_fields(self) -> dict:
        """Plain-data form: every attribute, ``k_max`` and ``margin`` included.

        Returns
        -------
        dict
            The fields by name (arrays as they are; :func:`udesmc.util.to_jsonable` makes them JSON).
        """
        return {"b": self.b, "lam": self.lam, "eta0": self.eta0, "D": self.D, "tf": self.tf, "k_max": self.k_max,
                "K": self.K, "L": self.L, "observer_poles": self.observer_poles, "poles": self.poles,
                "implemented": self.implemented, "implemented_linearised": self.implemented_linearised,
                "margin": self.margin}

    def plot(self):
        """Pole map: printed (Eq. 39) against implemented.

        Returns
        -------
        udesmc.util.PlotResult
            One axis: the Eq. (38)-(39) poles, the loop as implemented and the loop with the
            switching term linearised, real part (1/s, symlog) against imaginary part (rad/s).
        """
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6, 4))
        ax = fig.subplots()
        for z, m, lab in ((self.poles, "o", "Eq. (38)-(39)"), (self.implemented, "x", "as implemented"),
                          (self.implemented_linearised, "+", "implemented, eta0 s linearised")):
            ax.plot(np.real(z), np.imag(z), m, mfc="none", ms=9, label=lab)
        ax.axvline(0, color="0.6", lw=0.8)
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_xlabel("real part (1/s)")
        ax.set_ylabel("imaginary part (rad/s)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        return PlotResult(fig)


def _loop_matrix(kp, kv, beta1, beta2, tf) -> np.ndarray:
    """The loop as implemented (b_true = b) of the designs, (..., 5, 5), from the composer."""
    shape = np.broadcast_shapes(*(np.shape(x) for x in (kp, kv, beta1, beta2, tf)))
    A = compose(realisation(loop_parameters_of(kp, kv, beta1, beta2, tf))).A
    return A.reshape(shape + A.shape[-2:])


def _spectra(kp_printed, lam, eta0, beta1, beta2, tf):
    impl = np.sort_complex(np.linalg.eigvals(_loop_matrix(kp_printed, lam, beta1, beta2, tf)))
    lin = np.sort_complex(np.linalg.eigvals(_loop_matrix(eta0 * lam, lam + eta0, beta1, beta2, tf)))
    return impl, lin


@small_matrix_work
def design_joint(observer_poles, lam: float, tf: float, eta0: float = 0.1, D: float = 0.005,
                 b: float = 1.0) -> JointDesign:
    """Gains from desired observer poles and t_f, Eq. (29)-(31), (24)-(25).

    Parameters
    ----------
    observer_poles : array_like (2,)
        Desired eigenvalues of A - L C (1/s), open left half-plane (repeated poles allowed).
    lam : float
        Sliding-surface slope (1/s), > 0.
    tf : float
        UDE time constant (s), > 0.
    eta0 : float
        Reaching gain (rad/s^2), >= 0.
    D : float
        Bound of the UDE error (rad/s^2), >= 0.
    b : float
        Nominal input gain (1/(kg m^2)), > 0.

    Returns
    -------
    JointDesign
        The gains, the verified printed spectrum of Eq. (39) and the implemented spectra.

    Raises
    ------
    DesignError
        Naming the offending value.

    Examples
    --------
    >>> from udesmc.linear.design import design_joint
    >>> d = design_joint([-20.0, -55.0], lam=6.5, tf=0.05)
    >>> d.L.tolist(), d.K.tolist()
    ([75.0, 1100.0], [0.0, 6.5])
    >>> sorted(round(float(z.real), 6) for z in d.poles)
    [-55.0, -20.0, -20.0, -6.5, 0.0]
    """
    lam = positive_scalar(lam, "lam")
    tf = positive_scalar(tf, "tf")
    b = positive_scalar(b, "b")
    eta0 = float(check_nonnegative(eta0, "eta0")[0])
    D = float(check_nonnegative(D, "D")[0])
    poles = _as_poles(observer_poles, 2, "observer_poles")
    check_controllable_observable(b)
    L = observer_gain(poles)[0]
    K = controller_gain(lam, b)
    A = printed_matrix(0.0, lam, L[0], L[1], tf)
    pred = np.concatenate([quadratic_roots(lam, 0.0), poles, [-1.0 / tf]])
    m = spectrum_match(A, pred)
    if not m.ok:
        raise DesignError(f"the printed error system does not have the designed poles: {m!r}")
    impl, lin = _spectra(0.0, lam, eta0, L[0], L[1], tf)
    return JointDesign(b, lam, eta0, D, tf, K, L, np.sort_complex(poles), np.sort_complex(m.computed), impl, lin)


@dataclass
class EstimatorDesign(ToDict):
    """Observer gain and t_f placing the observer + UDE as implemented, see :func:`design_estimator`.

    Attributes
    ----------
    estimator_poles : ndarray (3,) complex
        The requested poles of s^3 + beta1 s^2 + beta2 s + beta2/t_f (1/s).
    L : ndarray (2,)
        [beta1, beta2] (1/s, 1/s^2).
    tf : float
        t_f (s).
    observer_poles : ndarray (2,) complex
        The eigenvalues of A - L C that result (what Table 2 would list) (1/s).
    implemented : ndarray (5,) complex
        Loop as implemented with the printed K (1/s).
    implemented_linearised : ndarray (5,) complex
        The same with eta0 s.
    joint : JointDesign
        The same gains as a :func:`design_joint` result (printed spectrum etc.).
    """

    estimator_poles: np.ndarray
    L: np.ndarray
    tf: float
    observer_poles: np.ndarray
    implemented: np.ndarray
    implemented_linearised: np.ndarray
    joint: JointDesign

    def _dict_fields(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            The attributes except `joint`, with its ``K``, ``poles`` and ``margin`` (1/s).
        """
        return {"estimator_poles": self.estimator_poles, "L": self.L, "tf": self.tf,
                "observer_poles": self.observer_poles, "implemented": self.implemented,
                "implemented_linearised": self.implemented_linearised, "K": self.joint.K,
                "poles": self.joint.poles, "margin": self.joint.margin}


def require_margin(design: JointDesign, margin: float) -> JointDesign:
    """Check that every eigenvalue of the loop as implemented (switching term linearised) lies left of -margin.

    Returns the design unchanged when it does. The slowest eigenvalue with the
    linearised switching term is -eta0 (error dynamics (s + lam)(s + eta0)), so a
    margin M asks for eta0 >= M and lam >= M; the estimator's three poles are
    placed directly with :func:`design_estimator`.

    Parameters
    ----------
    design : JointDesign
        The design to check.
    margin : float
        Required stability margin M (1/s), finite and > 0.

    Returns
    -------
    JointDesign
        `design` itself.

    Raises
    ------
    DesignError
        Naming the eigenvalues right of -margin and what to change.
    """
    m = float(margin)
    if not (np.isfinite(m) and m > 0):
        raise DesignError(f"margin = {margin!r}: must be finite and > 0 (1/s)")
    spec = np.asarray(design.implemented_linearised)
    bad = spec[spec.real > -m * (1.0 - 1e-9)]
    if bad.size:
        shown = ", ".join(f"{complex(z).real:.6g}{complex(z).imag:+.6g}j" for z in bad)
        hints = []
        if design.eta0 < m * (1.0 - 1e-9):
            hints.append(f"eta0 >= {m:g}")
        if design.lam < m * (1.0 - 1e-9):
            hints.append(f"lambda >= {m:g}")
        if not hints or len(bad) > len(hints):
            hints.append("estimator poles left of the margin (place them with --estimator-poles)")
        raise DesignError(f"margin = {m:g} 1/s not met: eigenvalue(s) {shown} lie right of {-m:g}; "
                          f"needs {', '.join(hints)}")
    return design


@small_matrix_work
def design_estimator(estimator_poles, lam: float, eta0: float = 0.1, D: float = 0.005,
                     b: float = 1.0) -> EstimatorDesign:
    """beta1, beta2, t_f placing the three poles of the observer + UDE as implemented.

    Parameters
    ----------
    estimator_poles : array_like (3,)
        Desired roots of s^3 + beta1 s^2 + beta2 s + beta2/t_f (1/s), open left half-plane,
        complex ones in conjugate pairs.
    lam : float
        Sliding-surface slope (1/s), > 0.
    eta0 : float
        Reaching gain (rad/s^2), >= 0.
    D : float
        Bound of the UDE error (rad/s^2), >= 0.
    b : float
        Nominal input gain (1/(kg m^2)), > 0.

    Returns
    -------
    EstimatorDesign
        The gains and the verified spectra.

    Raises
    ------
    DesignError
        If a pole is not finite, complex without its conjugate, if no t_f > 0 can place the set
        (a non-positive coefficient), or if a pole is not in the open left half-plane.

    Examples
    --------
    >>> from udesmc.linear.design import design_estimator
    >>> d = design_estimator([-20.0, -30.0, -40.0], lam=6.5)
    >>> d.L.tolist(), round(d.tf, 6)
    ([90.0, 2600.0], 0.108333)
    """
    p = np.asarray(estimator_poles, dtype=complex).ravel()
    if p.size != 3:
        raise DesignError(f"estimator_poles: expected 3 poles (observer and UDE together), got {p.size}")
    if not np.all(np.isfinite(p)):
        raise DesignError(f"estimator_poles = {estimator_poles!r}: poles must be finite")
    c = poly_from_roots(p)
    if np.iscomplexobj(c):
        raise DesignError(f"estimator_poles = {estimator_poles!r}: complex poles must come in conjugate pairs")
    c2, c1, c0 = c[1], c[2], c[3]
    if c1 <= 0 or c0 <= 0 or c2 <= 0:
        raise DesignError(
            f"estimator_poles = {estimator_poles!r}: no t_f > 0 can place them: the implemented polynomial "
            f"s^3 + beta1 s^2 + beta2 s + beta2/t_f needs beta1 = {c2:g} > 0, beta2 = {c1:g} > 0 and "
            f"t_f = beta2 / (beta2/t_f) = {c1:g} / {c0:g} > 0")
    _as_poles(p, 3, "estimator_poles")
    beta1, beta2, tf = float(c2), float(c1), float(c1 / c0)
    obs = quadratic_roots(beta1, beta2)
    joint = design_joint(obs, lam, tf, eta0, D, b)
    A = _loop_matrix(0.0, joint.lam, beta1, beta2, tf)
    m = spectrum_match(A, np.concatenate([quadratic_roots(joint.lam, 0.0), p]))
    if not m.ok:
        raise DesignError(f"placement of the implemented loop failed verification: {m!r}")
    return EstimatorDesign(np.sort_complex(p), np.array([beta1, beta2]), tf, np.sort_complex(obs),
                           joint.implemented, joint.implemented_linearised, joint)


@dataclass
class DesignBatch(ToDict):
    """Many candidate designs evaluated at once (arrays with the candidates' shape).

    Attributes
    ----------
    spectra : ndarray (..., 5) complex
        Eigenvalues of the loop as implemented with eta0 s linearised (error coordinates) (1/s).
    margin : ndarray (...,)
        -max real part (1/s).
    damping : ndarray (...,)
        Smallest damping ratio -Re(z)/|z| of the spectrum (-).
    r_min, r_max : ndarray (...,)
        Exact stable range of r = b_true / b_nominal (NaN if unstable at r = 1).
    stable : ndarray (...,) of bool
        margin > 0.
    """

    spectra: np.ndarray
    margin: np.ndarray
    damping: np.ndarray
    r_min: np.ndarray
    r_max: np.ndarray

    @property
    def stable(self) -> np.ndarray:
        return self.margin > 0


@small_matrix_work
def evaluate_designs(lam, eta0, beta1, beta2, tf) -> DesignBatch:
    """Spectra and margins of candidate designs of the loop as implemented, vectorised over the inputs.

    Parameters
    ----------
    lam : array_like
        Sliding-surface slopes (1/s).
    eta0 : array_like
        Reaching gains (rad/s^2); the switching term is linearised (kp = eta0 lam, kv = lam + eta0).
    beta1, beta2 : array_like
        Observer gains (1/s, 1/s^2).
    tf : array_like
        UDE time constants (s).
        All five broadcast against each other; the result has the broadcast shape.

    Returns
    -------
    DesignBatch

    Examples
    --------
    >>> import numpy as np
    >>> from udesmc.linear.design import evaluate_designs
    >>> d = evaluate_designs(np.array([7.0, 6.5]), 0.1, np.array([135.0, 75.0]), np.array([4050.0, 1100.0]), 0.05)
    >>> np.round(d.margin, 6).tolist()
    [0.1, 0.1]
    """
    lam, eta0, beta1, beta2, tf = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                                        for x in (lam, eta0, beta1, beta2, tf)))
    kp, kv = eta0 * lam, lam + eta0
    spectra = np.linalg.eigvals(_loop_matrix(kp, kv, beta1, beta2, tf))
    margin = -spectra.real.max(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(np.abs(spectra) > 0, -spectra.real / np.abs(spectra), 1.0)
    r_min, r_max = stable_r_range(kp, kv, beta1, beta2, tf)
    return DesignBatch(spectra, margin, zeta.min(axis=-1), r_min, r_max)
