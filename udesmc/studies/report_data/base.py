"""What every finding is built on: plain-data records (``to_dict``), the phases of a run and the tolerances of the
verdicts.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from ...util import ToDict  # noqa: F401  (the results' to_dict, one mixin)

__all__ = ["PHASES", "Progress", "OBSERVER_TOLERANCE_PERCENT", "VALUES_TOLERANCE", "MOMENTUM_TOLERANCE",
           "beyond_tolerance"]


#: The parts of a run, in order: the start transient, tracking, and from the references' stop to the end.
PHASES = ("start", "tracking", "stop")


#: Progress callback: ``progress(step_label, done, total)``; the library never prints.
Progress = Callable[[str, int, int], None]


#: The observer claim holds when its rate error stays within this fraction of the largest reference rate (%).
OBSERVER_TOLERANCE_PERCENT = 10.0


#: Table 5's values count as reproduced when every entry is within this relative distance of the paper's.
VALUES_TOLERANCE = 0.25


#: With internal torques only the momentum is conserved when its drift stays within this (kg m/s, kg m^2/s).
MOMENTUM_TOLERANCE = 1e-6


def beyond_tolerance(value: float, tolerance: float) -> float | None:
    """`value` where it exceeds `tolerance`, else None: a figure that is only rounding below its tolerance is not
    kept (its digits differ between machines), its verdict is.

    Parameters
    ----------
    value, tolerance : float

    Returns
    -------
    float or None
    """
    return float(value) if value > tolerance else None


def _t(v) -> tuple:
    return tuple(float(x) for x in np.asarray(v, dtype=float).ravel())
