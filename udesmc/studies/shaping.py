"""What shaped references do to a run measured against the references themselves (beyond the paper).

A design with ``structure.reference_window`` W tracks the scenario's references smoothed by a centred moving average
of width W over the whole trajectory (:func:`udesmc.config.reference.smoothed_reference`), and with
``reference_start`` S blended in from rest over the first S seconds (:func:`udesmc.config.reference.shaped_reference`).
Its Table 5 entries are still measured against the references, so they hold the distance between the two
trajectories, which no tuning removes: on a sinusoid ``A sin(w t)`` (or ``A (1 - cos(w t))``) the moving average is
the same sinusoid scaled by ``sinc(w W / 2) = sin(w W / 2) / (w W / 2)``, an amplitude offset of
``1 - sinc(w W / 2)`` (2.35 % of A for the paper's w = 0.4 pi rad/s and W = 0.6 s) through the motion, and larger
where the window straddles the stop (the references' rate jumps there).

:func:`shaping_offset` computes that distance from the scenario's references at the run's sample instants, per
joint and per window of the report, beside the closed form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..util import ToDict

__all__ = ["ShapingOffset", "shaping_offset", "own_error_percent", "sinc_offset", "OFFSET_RTOL"]

#: The offset computed from the references over the motion agrees with the closed form within this relative
#: tolerance: the samples (T_s apart) miss a sinusoid's peak by at most 1 - cos(w T_s / 2), 2e-7 for the paper's.
OFFSET_RTOL = 1e-4


def sinc_offset(frequency: float, window: float) -> float:
    """The moving average's amplitude offset on a sinusoid: ``1 - sin(x) / x``, ``x = w W / 2``.

    Parameters
    ----------
    frequency : float
        w (rad/s).
    window : float
        W (s), >= 0.

    Returns
    -------
    float
        The offset as a fraction of the amplitude (0 for W = 0 or w = 0).

    Examples
    --------
    >>> from udesmc.studies.shaping import sinc_offset
    >>> round(100 * sinc_offset(0.4 * 3.141592653589793, 0.6), 4)
    2.3519
    """
    x = 0.5 * float(frequency) * float(window)
    return 0.0 if x == 0.0 else float(1.0 - np.sin(x) / x)


@dataclass(frozen=True)
class ShapingOffset(ToDict):
    """How far the shaped references lie from the references (:func:`shaping_offset`).

    Attributes
    ----------
    window_s : float
        W, the moving average's width (s).
    start_s : float
        S, the blend from rest (s).
    motion_span_s : tuple
        (S', stop - W/2) (s): the motion clear of the start (S' the later of S and the start window's W/2) and of
        the stop, where only the amplitude offset separates the two.
    motion_percent : tuple
        Per joint, 100 max |r_s - r| / A_i over `motion_span_s` (%), from the references at the run's samples.
    sinc_percent : float or None
        100 (1 - sinc(w W / 2)) (%): the closed form of `motion_percent` for sinusoidal references (None when a joint
        is not sinusoidal).
    agrees : bool or None
        Every `motion_percent` of a moving joint within :data:`OFFSET_RTOL` of `sinc_percent`.
    window_percent : dict
        {window: per joint 100 max |r_s - r| / A_i over it (%)}: the smallest entry a design that tracks the shaped
        references exactly would show there.
    """

    window_s: float
    start_s: float
    motion_span_s: tuple
    motion_percent: tuple
    sinc_percent: float | None
    agrees: bool | None
    window_percent: dict

    def _dict_fields(self) -> dict:
        """Plain-data form (JSON-ready).

        Returns
        -------
        dict
        """
        return {"window_s": self.window_s, "start_s": self.start_s, "motion_span_s": list(self.motion_span_s),
                "motion_percent": list(self.motion_percent), "sinc_percent": self.sinc_percent,
                "agrees": self.agrees, "window_percent": {k: list(v) for k, v in self.window_percent.items()}}


def _max_in(t, d, lo: float, hi: float, end: float) -> np.ndarray:
    """Per joint max of d over [lo, hi) (and hi itself where it ends the run), the report's window convention."""
    sel = (t >= lo) & ((t <= hi) if hi >= end - 1e-9 else (t < hi))
    return d[sel].max(axis=0) if sel.any() else np.full(d.shape[1], np.nan)


def shaping_offset(scenario, window: float, start: float, windows: dict) -> ShapingOffset:
    """The distance between the shaped references and the references, at the scenario's sample instants.

    Parameters
    ----------
    scenario : Scenario
        Its references, sample time and duration.
    window, start : float
        The design's ``reference_window`` and ``reference_start`` (s).
    windows : dict
        {name: (t0, t1)} (s): the windows to take the maximum over (the report's, e.g.
        :func:`udesmc.studies.report_data.limit_span` of each).

    Returns
    -------
    ShapingOffset
    """
    from ..config.reference import reference, shaped_reference

    spec = scenario.reference
    T = float(scenario.duration)
    t = np.arange(int(round(T / scenario.sample_time)) + 1) * float(scenario.sample_time)
    r, _, _ = reference(spec, t)
    rs, _, _ = shaped_reference(spec, t, window, start)
    amp = np.asarray(spec.amplitude, dtype=float)
    d = 100.0 * np.abs(rs - r) / amp
    stop = float(min(spec.stop_time, T))
    span = (max(float(start), 0.5 * float(window)), stop - 0.5 * float(window))
    motion = _max_in(t, d, span[0], span[1], T) if span[1] > span[0] else np.full(amp.shape, np.nan)
    shapes = set(spec.shape)
    sinusoid = shapes <= {"sin", "one_minus_cos", "zero"} and shapes != {"zero"}
    sinc = 100.0 * sinc_offset(spec.frequency, window) if sinusoid else None
    moving = np.array([s != "zero" for s in spec.shape])
    agrees = None
    if sinc is not None and np.all(np.isfinite(motion)):
        agrees = bool(np.all(np.abs(motion[moving] - sinc) <= OFFSET_RTOL * max(sinc, 1e-300)))
    per = {name: tuple(float(x) for x in _max_in(t, d, lo, hi, T)) for name, (lo, hi) in windows.items()}
    return ShapingOffset(float(window), float(start), (float(span[0]), float(span[1])),
                         tuple(float(x) for x in motion), sinc, agrees, per)


def own_error_percent(result, window: float, start: float, windows: dict) -> dict:
    """A run's error from the shaped references it tracked (not from the references it is measured against).

    Parameters
    ----------
    result : TrackingResult
        The run of a design with ``reference_window`` `window` and ``reference_start`` `start`.
    window, start : float
        (s).
    windows : dict
        {name: (t0, t1)} (s).

    Returns
    -------
    dict
        {name: per joint 100 max |theta_i - r_s,i| / A_i over the window (%)}.
    """
    from ..config.reference import shaped_reference

    spec = result.setup.scenario.reference
    rs, _, _ = shaped_reference(spec, result.t, window, start)
    d = 100.0 * np.abs(result.theta - rs) / np.asarray(spec.amplitude, dtype=float)
    end = float(result.setup.scenario.duration)
    return {name: tuple(float(x) for x in _max_in(result.t, d, lo, hi, end)) for name, (lo, hi) in windows.items()}
