"""The search's coordinates of an SMC + UDE design (Eq. (15), Eq. (29)) and back."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...config.design import Design
from ...errors import DesignError
from .options import _PER_JOINT, _SHAPING, SHAPING_RANGE

__all__ = ["estimator_from_poles", "design_vector", "vector_design"]

def estimator_from_poles(a, rho):
    """beta_1, beta_2 (Eq. 29) and t_f (Eq. 15) placing the implemented estimator at -a, -a rho, -a rho^2.

    The observer + UDE as implemented has the characteristic polynomial
    s^3 + beta_1 s^2 + beta_2 s + beta_2 / t_f, so
    (s + a)(s + a rho)(s + a rho^2) gives beta_1 = a (1 + rho + rho^2),
    beta_2 = a^2 rho (1 + rho + rho^2) and beta_2 / t_f = a^3 rho^3.

    Parameters
    ----------
    a : array_like
        The slowest pole's magnitude (1/s), > 0.
    rho : array_like
        The spacing between the poles, > 1.

    Returns
    -------
    beta1 : ndarray (1/s)
    beta2 : ndarray (1/s^2)
    tf : ndarray (s)
    """
    a, rho = np.asarray(a, dtype=float), np.asarray(rho, dtype=float)
    s = 1.0 + rho + rho * rho
    beta1 = a * s
    beta2 = a * a * rho * s
    return beta1, beta2, beta2 / (a ** 3 * rho ** 3)


def _poles_of(beta1, beta2, tf) -> np.ndarray:
    """The implemented estimator's three poles per joint, (K, 3), sorted by magnitude."""
    out = []
    for b1, b2, t in zip(beta1, beta2, tf):
        r = np.roots([1.0, b1, b2, b2 / t])
        out.append(r[np.argsort(np.abs(r))])
    return np.array(out)


def design_vector(design: Design, shaping: bool = False) -> np.ndarray:
    """The search's coordinates of an SMC + UDE design: per joint ln lam, ln eta0, ln a, ln(rho - 1); with
    `shaping`, then ln of the shaped references' window and of their blend time (s).

    a and rho come from the magnitudes of the implemented estimator's poles (slowest a, spacing the
    square root of the fastest over the slowest), so a design whose poles are not -a, -a rho, -a rho^2
    is mapped to the nearest such placement.

    Parameters
    ----------
    design : Design
        Kind "smc-ude", with observer_gain or observer_poles.
    shaping : bool
        Also the window and blend time (the design's ``reference_window`` and ``reference_start``, > 0).

    Returns
    -------
    ndarray, shape (4 K,) or (4 K + 2,)

    Raises
    ------
    DesignError
        For another kind of design, or `shaping` for a design without shaped references.
    """
    if design.kind != "smc-ude":
        raise DesignError(f"design {design.name!r}: tune optimises SMC + UDE designs, not {design.kind!r}")
    from ...control.observer import observer_gain

    if design.observer_gain is not None:
        L = np.asarray(design.observer_gain, dtype=float)
    else:
        L = observer_gain(np.asarray(design.observer_poles, dtype=complex))
    mag = np.abs(_poles_of(L[:, 0], L[:, 1], np.asarray(design.tf, dtype=float)))
    a = mag[:, 0]
    rho = np.maximum(np.sqrt(mag[:, 2] / mag[:, 0]), 1.0 + 1e-3)
    lam, eta0 = np.asarray(design.lam, dtype=float), np.maximum(np.asarray(design.eta0, dtype=float), 1e-6)
    x = np.stack([np.log(lam), np.log(eta0), np.log(a), np.log(rho - 1.0)], axis=1).ravel()
    if not shaping:
        return x
    st = design.structure
    if not (st.reference_window and st.reference_window > 0 and st.reference_start and st.reference_start > 0):
        raise DesignError(f"design {design.name!r}: searching the shaped references needs a reference_window and a "
                          "reference_start > 0 to start from")
    return np.r_[x, np.log(st.reference_window), np.log(st.reference_start)]


def vector_design(x, template: Design, name: str) -> Design:
    """The SMC + UDE design at the search's coordinates `x` (see :func:`design_vector`), structure and D of `template`.

    Parameters
    ----------
    x : array_like, shape (4 K,) or (4 K + 2,)
        With 4 K + 2 coordinates, the last two set the shaped references' window and blend time.
    template : Design
    name : str

    Returns
    -------
    Design
    """
    K = template.n_joints
    x = np.asarray(x, dtype=float)
    if x.size == K * _PER_JOINT + _SHAPING:
        lo, hi = SHAPING_RANGE
        st = dataclasses.replace(template.structure, reference_window=float(np.clip(np.exp(x[-2]), lo, hi)),
                                 reference_start=float(np.clip(np.exp(x[-1]), lo, hi)))
        template = dataclasses.replace(template, structure=st)
        x = x[:-_SHAPING]
    v = x.reshape(K, _PER_JOINT)
    lam, eta0, a, rho = np.exp(v[:, 0]), np.exp(v[:, 1]), np.exp(v[:, 2]), 1.0 + np.exp(v[:, 3])
    beta1, beta2, tf = estimator_from_poles(a, rho)
    return dataclasses.replace(template, name=name, lam=tuple(map(float, lam)), eta0=tuple(map(float, eta0)),
                               tf=tuple(map(float, tf)), observer_poles=None,
                               observer_gain=tuple((float(p), float(q)) for p, q in zip(beta1, beta2)),
                               source="<tune>")


