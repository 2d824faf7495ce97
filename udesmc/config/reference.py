"""Joint reference trajectories of a scenario (position, rate, acceleration)."""

from __future__ import annotations

import numpy as np

from ..config.scenario import ReferenceSpec

__all__ = ["reference"]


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
    s, c = np.sin(w * tc), np.cos(w * tc)
    kind = np.asarray(spec.shape)
    is_sin = kind == "sin"
    is_cos = kind == "one_minus_cos"
    pos = np.where(is_sin, A * s, np.where(is_cos, A * (1.0 - c), 0.0))
    vel = np.where(is_sin, A * w * c, np.where(is_cos, A * w * s, 0.0)) * moving
    acc = np.where(is_sin, -A * w**2 * s, np.where(is_cos, A * w**2 * c, 0.0)) * moving
    return pos, vel, acc
