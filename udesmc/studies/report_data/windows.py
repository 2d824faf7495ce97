"""Windows of a run (start, tracking, stop) and one controller's outcome in them; the start and stop transients'
peaks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..optimal import window_span
from .base import PHASES, ToDict, _t

__all__ = ["phase_windows", "phase_percent", "ControllerOutcome", "outcome", "StartStopPeaks", "start_stop_peaks",
           "LIMIT_WINDOWS", "BOUND_WINDOWS", "limit_span"]


def phase_windows(reference_spec, duration: float) -> dict:
    """{phase: (t0, t1)} (s): "start" the first quarter of the references' active time (3 s for the paper's
    12 s), "tracking" up to the stop, "stop" from the stop to the end of the run.

    Parameters
    ----------
    reference_spec : ReferenceSpec
        Its ``stop_time`` (s).
    duration : float
        The run (s).

    Returns
    -------
    dict
        {"start" | "tracking" | "stop": (t0, t1)} (s).
    """
    stop = float(min(reference_spec.stop_time, duration))
    t1 = 0.25 * stop
    return {"start": (0.0, t1), "tracking": (t1, stop), "stop": (stop, float(duration))}


def phase_percent(result, windows: dict) -> dict:
    """{phase: (K,) 100 max|e_i| / A_i (%) over the window}; NaN where the window holds no sample.

    Parameters
    ----------
    result : TrackingResult
    windows : dict
        From :func:`phase_windows` (s).
        A window is half-open, [t0, t1), except where it ends the run: then it holds the last sample too (the
        convention of the torque-limit bound's sample count, :mod:`udesmc.studies.optimal`).

    Returns
    -------
    dict
        {phase: (K,) array (%)}.
    """
    amp = np.asarray(result.setup.scenario.reference.amplitude, dtype=float)
    e = np.abs(result.error)
    end = float(result.setup.scenario.duration)
    out = {}
    for name, (lo, hi) in windows.items():
        sel = (result.t >= lo) & ((result.t <= hi) if hi >= end - 1e-9 else (result.t < hi))
        out[name] = 100.0 * e[sel].max(axis=0) / amp if sel.any() else np.full(amp.shape, np.nan)
    return out


@dataclass(frozen=True)
class ControllerOutcome(ToDict):
    """One controller's run on the full model, with its verdicts.

    Parameters
    ----------
    name : str
        The design (controller) name.
    table5_percent : tuple
        100 max|e_i| / A_i per joint (%).
    largest_percent : float
        Its largest entry (%).
    largest_joint : int
        1-based.
    phase_percent : dict
        {phase: per joint (%)}.
    largest_phase : str
        "start" | "tracking" | "stop", where the largest entry arises.
    diverged : bool
    diverged_at_s : float or None
        When it left the bounds (s).
    at_limit_fraction_percent : float
        Samples with some joint's applied torque at the limit (%).
    commanded_beyond_limit_percent : float
        Largest per joint fraction of samples with the commanded torque beyond the limit (%).
    tv_tau_Nm : float
        Largest total variation of tau (N m).
    rms_max_rad : float
        Largest RMS error (rad).
    base_attitude_max_rad : float
        Largest base attitude (rad).
    limit_window_percent : dict
        {window: per joint (%)}: the entries over the windows the torque limit is bracketed over
        (:data:`LIMIT_WINDOWS`, spans of :func:`udesmc.studies.optimal.window_span`).
    """

    name: str
    table5_percent: tuple
    largest_percent: float
    largest_joint: int
    phase_percent: dict
    largest_phase: str
    diverged: bool
    diverged_at_s: float | None
    at_limit_fraction_percent: float
    commanded_beyond_limit_percent: float
    tv_tau_Nm: float
    rms_max_rad: float
    base_attitude_max_rad: float
    limit_window_percent: dict = field(default_factory=dict)


def outcome(result) -> ControllerOutcome:
    """:class:`ControllerOutcome` of one :class:`~udesmc.sim.results.TrackingResult`.

    Parameters
    ----------
    result : TrackingResult

    Returns
    -------
    ControllerOutcome
    """
    m = result.metrics
    row = np.asarray(m.ratio_percent, dtype=float)
    sc = result.setup.scenario
    win = phase_percent(result, phase_windows(sc.reference, sc.duration))
    lim = phase_percent(result, {w: limit_span(sc, w) for w in LIMIT_WINDOWS})
    j = int(np.argmax(row))
    at_j = {p: (v[j] if np.isfinite(v[j]) else -np.inf) for p, v in win.items()}
    phase = max(PHASES, key=lambda p: at_j[p])
    at_limit = float(np.mean(np.any(np.abs(result.tau) >= result.setup.saturation * (1 - 1e-9), axis=1))) \
        if len(result.tau) else 0.0
    return ControllerOutcome(
        name=result.controller, table5_percent=_t(row), largest_percent=float(row[j]), largest_joint=j + 1,
        phase_percent={p: _t(v) for p, v in win.items()}, largest_phase=phase,
        diverged=result.diverged is not None, diverged_at_s=float(result.t[-1]) if result.diverged else None,
        at_limit_fraction_percent=100.0 * at_limit,
        commanded_beyond_limit_percent=100.0 * float(np.max(m.saturation_fraction)),
        tv_tau_Nm=float(np.max(m.tv_tau)), rms_max_rad=float(np.max(m.rms)),
        base_attitude_max_rad=float(m.base_attitude_max), limit_window_percent={w: _t(v) for w, v in lim.items()})


def _peak(lam, eta0, e0, edot0):
    """max_t>=0 |e(t)| of (s + lam)(s + eta0) e = 0 from e(0) = e0, e'(0) = edot0 (closed form)."""
    cand = [abs(e0)]
    if abs(eta0 - lam) <= 1e-12 * max(abs(lam), abs(eta0)):
        # a double root: e = (e0 + c t) exp(-lam t), c = edot0 + lam e0, extreme where lam (e0 + c t) = c
        c = edot0 + lam * e0
        if c != 0 and lam > 0:
            ts = edot0 / (lam * c)
            if ts > 0:
                cand.append(abs((e0 + c * ts) * np.exp(-lam * ts)))
        return max(cand)
    c1 = (edot0 + eta0 * e0) / (eta0 - lam)      # e = c1 exp(-lam t) + c2 exp(-eta0 t)
    c2 = e0 - c1
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = -(c2 * eta0) / (c1 * lam) if c1 != 0 else np.nan
        if np.isfinite(ratio) and ratio > 0:
            ts = np.log(ratio) / (eta0 - lam)
            if ts > 0:
                cand.append(abs(c1 * np.exp(-lam * ts) + c2 * np.exp(-eta0 * ts)))
    return max(cand)


@dataclass(frozen=True)
class StartStopPeaks(ToDict):
    """The linearised SMC + UDE transients per joint (switching term linearised: (s + lam)(s + eta0) e = 0).

    At the start the plant is at rest at q = 0: e(0) = -theta_d(0), e'(0) = -theta_d'(0) of that joint's own
    reference (its acceleration is fed forward and leaves no error in this model), so a joint whose reference
    starts at rest (A (1 - cos w t)) has a start peak of 0. At the stop the reference rate jumps to 0:
    e'(stop+) - e'(stop-) = theta_d'(stop-). Peaks in % of A, without saturation.

    Parameters
    ----------
    initial_rate_rad_s : tuple
        theta_d'(0) per joint (rad/s).
    initial_acceleration_rad_s2 : tuple
        theta_d''(0) per joint (rad/s^2).
    start_peak_percent : tuple
        Start peak per joint (% of A).
    stop_rate_jump_rad_s : tuple
        The reference rate just before the stop (rad/s).
    stop_peak_percent : tuple
        Stop peak per joint (% of A).
    slow_pole_1_s : tuple
        -eta0 per joint (1/s).
    """

    initial_rate_rad_s: tuple
    initial_acceleration_rad_s2: tuple
    start_peak_percent: tuple
    stop_rate_jump_rad_s: tuple
    stop_peak_percent: tuple
    slow_pole_1_s: tuple


def start_stop_peaks(reference, amplitude, lam, eta0, stop_time: float) -> StartStopPeaks:
    """:class:`StartStopPeaks` of the references `reference(t) -> (pos, vel, acc)` with SMC gains `lam`, `eta0`.

    Parameters
    ----------
    reference : callable
        t (s) -> (angles (rad), rates (rad/s), accelerations (rad/s^2)), each (n, K).
    amplitude : array_like
        A_i (rad).
    lam : array_like
        Sliding-surface slope (1/s), Eq. (20).
    eta0 : array_like
        Reaching gain (rad/s^2), Eq. (25).
    stop_time : float
        When the references stop (s).

    Returns
    -------
    StartStopPeaks
    """
    p0, v0, a0 = (np.asarray(x, dtype=float)[0] for x in reference(np.array([0.0])))
    vs = np.asarray(reference(np.array([np.nextafter(stop_time, 0.0)]))[1], dtype=float)[0]
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), v0.shape)
    lam = np.broadcast_to(np.asarray(lam, dtype=float), v0.shape)
    eta0 = np.broadcast_to(np.asarray(eta0, dtype=float), v0.shape)
    start = [100.0 * _peak(lam[j], eta0[j], -p0[j], -v0[j]) / amp[j] for j in range(v0.size)]
    stop = [100.0 * _peak(lam[j], eta0[j], 0.0, vs[j]) / amp[j] for j in range(v0.size)]
    return StartStopPeaks(_t(v0), _t(a0), _t(start), _t(vs), _t(stop), _t(-eta0))


#: The windows over which the torque limit is bracketed beside every row of the report.
#: The windows the torque limit is bracketed over by the lower bound and optimal control (udesmc.studies.bound).
BOUND_WINDOWS = ("whole", "start", "stop")


#: The windows the report shows: those, and the tracking phase between the start and the stop (its bracket is
#: [0, 0] where the references' own torque is within the limit: see :func:`limit_windows`).
LIMIT_WINDOWS = ("whole", "start", "tracking", "stop")


def limit_span(scenario, window: str) -> tuple:
    """The span (s) of a bracket window: :func:`udesmc.studies.optimal.window_span` for "whole", "start" and "stop";
    the tracking phase of :func:`phase_windows` (between the start window and the stop) for "tracking".

    Parameters
    ----------
    scenario : Scenario
    window : str
        One of :data:`LIMIT_WINDOWS`.

    Returns
    -------
    tuple
        (t0, t1) (s).
    """
    if window == "tracking":
        return phase_windows(scenario.reference, scenario.duration)["tracking"]
    return window_span(scenario, window)
