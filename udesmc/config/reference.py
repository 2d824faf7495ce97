"""Joint reference trajectories of a scenario (position, rate, acceleration)."""

from __future__ import annotations

import math

import numpy as np

from ..config.scenario import ReferenceSpec
from ..util import libm

__all__ = ["reference", "smoothed_reference", "shaped_reference"]

#: sin and cos of the C library (:func:`udesmc.util.libm`: numpy's differ per CPU).
_sin, _cos = libm(math.sin), libm(math.cos)


def reference(spec: ReferenceSpec, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Evaluate the references at times `t` (s).

    Joint i follows ``A_i sin(w t)`` ("sin") or ``A_i (1 - cos(w t))``
    ("one_minus_cos") or stays at 0 ("zero") until ``stop_time``; after it the
    angle is held at its value at ``stop_time`` with zero rate and acceleration.

    Parameters
    ----------
    spec : ReferenceSpec
        The scenario's references: amplitudes A_i (rad), shape per joint, frequency w (rad/s)
        and stop time (s).
    t : float or array_like
        Times (s), any shape.

    Returns
    -------
    pos, vel, acc : ndarray, shape ``t.shape + (K,)``
        rad, rad/s, rad/s^2.

    Examples
    --------
    >>> from udesmc.config import load_scenario
    >>> from udesmc.config.reference import reference
    >>> pos, vel, acc = reference(load_scenario().reference, [0.0, 20.0])
    >>> pos.shape, float(vel[1, 0]), float(acc[1, 3])
    ((2, 6), 0.0, 0.0)
    """
    t = np.asarray(t, dtype=float)
    A = np.asarray(spec.amplitude)
    w = spec.frequency
    tc = np.minimum(t, spec.stop_time)[..., None]
    moving = (t < spec.stop_time)[..., None]
    s, c = _sin(w * tc), _cos(w * tc)
    kind = np.asarray(spec.shape)
    is_sin = kind == "sin"
    is_cos = kind == "one_minus_cos"
    pos = np.where(is_sin, A * s, np.where(is_cos, A * (1.0 - c), 0.0))
    vel = np.where(is_sin, A * w * c, np.where(is_cos, A * w * s, 0.0)) * moving
    acc = np.where(is_sin, -A * w**2 * s, np.where(is_cos, A * w**2 * c, 0.0)) * moving
    return pos, vel, acc


def _integral(spec: ReferenceSpec, t) -> np.ndarray:
    """The integral of the reference angle from 0 to `t` (rad s); before the start the references' own formulas."""
    t = np.asarray(t, dtype=float)
    A = np.asarray(spec.amplitude)
    w, ts = spec.frequency, spec.stop_time
    tc = np.minimum(t, ts)[..., None]
    kind = np.asarray(spec.shape)
    if w > 0.0:
        moving = np.where(kind == "sin", A * (1.0 - _cos(w * tc)) / w,
                          np.where(kind == "one_minus_cos", A * (tc - _sin(w * tc) / w), 0.0))
    else:
        moving = np.zeros(tc.shape[:-1] + A.shape)
    held, _, _ = reference(spec, ts)
    return moving + held * np.maximum(t - ts, 0.0)[..., None]


def smoothed_reference(spec: ReferenceSpec, t, window: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The references smoothed by a centred moving average of width `window` (s), with their rate and acceleration.

    ``r_w(t) = (1/T) int_{t - T/2}^{t + T/2} r(tau) dtau``, the references' own formulas before the start
    (so the start is left as it is: see :func:`shaped_reference` for that). Where the references'
    rate jumps (the stop) ``r_w`` has a continuous rate, and its acceleration changes by the jump over
    T. Tracking it needs the references T/2 ahead, which a predefined trajectory gives. Closed form:
    differences of the references' integral, angle and rate at t +- T/2.

    Parameters
    ----------
    spec : ReferenceSpec
    t : float or array_like
        Times (s).
    window : float
        T (s), > 0.

    Returns
    -------
    pos, vel, acc : ndarray, shape ``t.shape + (K,)``
        rad, rad/s, rad/s^2.

    Raises
    ------
    ValueError
        If `window` is not finite and > 0.
    """
    T = float(window)
    if not (np.isfinite(T) and T > 0.0):
        raise ValueError(f"window must be finite and > 0, got {window!r}")
    t = np.asarray(t, dtype=float)
    hi, lo = t + 0.5 * T, t - 0.5 * T
    p_hi, v_hi, _ = reference(spec, hi)
    p_lo, v_lo, _ = reference(spec, lo)
    pos = (_integral(spec, hi) - _integral(spec, lo)) / T
    return pos, (p_hi - p_lo) / T, (v_hi - v_lo) / T


def shaped_reference(spec: ReferenceSpec, t, window: float = 0.0, start: float = 0.0):
    """What a design beyond the paper tracks: the references smoothed (a centred moving average over the whole
    trajectory) and blended in from rest.

    ``r_s = r_w - c``: ``r_w`` the references smoothed over `window` (:func:`smoothed_reference`; the
    references themselves for 0), and over ``0 <= t < S`` (S = `start`) a blend from the robot's
    initial state (at rest at 0) into them,
    ``c(t) = (p0 + alpha t + beta t^2 / 2) (1 - t/S)^3`` with p0, alpha and beta such that r_s, its rate
    and its acceleration are zero at t = 0: r_s starts where the robot is, at rest, and joins r_w at
    S with a continuous angle, rate and acceleration. The run is still
    measured against the references themselves
    (:attr:`udesmc.config.design.Structure.reference_window`, ``reference_start``).

    Parameters
    ----------
    spec : ReferenceSpec
    t : float or array_like
        Times (s), >= 0.
    window : float
        Smoothing width (s), >= 0 (0: none).
    start : float
        Blend duration S (s), >= 0 (0: none).

    Returns
    -------
    pos, vel, acc : ndarray, shape ``t.shape + (K,)``
        rad, rad/s, rad/s^2.

    Raises
    ------
    ValueError
        If `window` or `start` is negative or not finite.
    """
    for name, v in (("window", window), ("start", start)):
        if not (np.isfinite(v) and v >= 0.0):
            raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
    t = np.asarray(t, dtype=float)
    base = (lambda u: smoothed_reference(spec, u, window)) if window > 0.0 else (lambda u: reference(spec, u))
    pos, vel, acc = base(t)
    if start == 0.0:
        return pos, vel, acc
    S = float(start)
    p0, v0, a0 = (np.asarray(x) for x in base(0.0))
    alpha = v0 + 3.0 * p0 / S
    beta = a0 + 6.0 * alpha / S - 6.0 * p0 / S**2
    u = np.clip(t / S, 0.0, 1.0)[..., None]
    tt = np.minimum(t, S)[..., None]
    one = 1.0 - u
    q, dq, ddq = one * one * one, -3.0 * (one * one) / S, 6.0 * one / S**2   # products, not numpy's pow (SIMD)
    p, dp = p0 + alpha * tt + 0.5 * beta * tt**2, alpha + beta * tt
    return pos - p * q, vel - (dp * q + p * dq), acc - (beta * q + 2.0 * dp * dq + p * ddq)
