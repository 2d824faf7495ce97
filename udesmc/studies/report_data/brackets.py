"""The torque-limit brackets: what no controller with |tau| <= limit can beat, per window, and a run's ratio to it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bound import limit_brackets, tracking_torque
from .base import ToDict, _t
from .windows import ControllerOutcome, LIMIT_WINDOWS, limit_span

__all__ = ["LimitBound", "limit_bound", "LimitWindow", "limit_windows", "LimitRatio", "limit_ratios"]


@dataclass(frozen=True)
class LimitBound(ToDict):
    """The torque limit's lower bound as the report shows it: "no controller can do better than row_percent".

    window : the window over which max |e| is taken; initial_state : the plant's state at t = 0;
    achievable_percent : the best row found by optimal control (None when not available) and missing_reason.

    Parameters
    ----------
    row_percent : float
        The bound on the largest entry of a Table 5 row (%).
    window : str
    window_s : tuple
        (t0, t1) (s).
    initial_state : str
    accel_limit_rad_s2 : float
        (rad/s^2).
    achievable_percent : float or None
        (%).
    missing_reason : str
    source : str
        The function that computed it.
    """

    row_percent: float
    window: str
    window_s: tuple
    initial_state: str
    accel_limit_rad_s2: float
    achievable_percent: float | None
    missing_reason: str
    source: str


def limit_bound(setup, brackets: dict | None = None) -> LimitBound:
    """The lower bound the report renders: the "whole" window of :func:`udesmc.studies.bound.limit_brackets`
    (plant at rest at q = 0), with the achievable side where a result is cached or shipped.

    Parameters
    ----------
    setup : ScenarioSetup
    brackets : dict, optional
        ``limit_brackets(setup, ..., achievable="cached")`` already computed (it must hold "whole");
        default: computed here.

    Returns
    -------
    LimitBound
    """
    if brackets is None:
        brackets = limit_brackets(setup, windows=("whole",), achievable="cached")
    br = brackets["whole"]
    lo = br.lower
    ach = None if br.achievable is None else float(br.achievable.row_percent)
    return LimitBound(float(lo.row_percent), lo.window, _t(lo.window_s), lo.initial_state,
                      float(lo.accel_limit), ach, br.missing_reason, "udesmc.studies.bound.limit_brackets")


@dataclass(frozen=True)
class LimitWindow(ToDict):
    """The torque limit bracketed over one window: [no controller can do better, achieved by optimal control].

    Parameters
    ----------
    window : str
        "whole", "start", "tracking" or "stop" (:func:`limit_span`).
    window_s : tuple
        (t0, t1) (s) over which max |e| is taken.
    initial_state : str
        "rest" (at rest at q = 0 at t = 0) or "on_reference" (on the reference at t0).
    lower_row_percent : float
        No controller makes every entry of the row smaller over the window (%).
    lower_per_joint_percent : tuple
        No controller makes joint i's entry smaller (%), each joint alone.
    lower_resolved : tuple of bool
        False where the per-joint value is at or below the grid's resolution (zero cannot be told apart).
    achievable_row_percent : float or None
        The largest entry of one optimal-control run minimising the row, re-simulated on the plant (%);
        None when it is not available.
    achievable_per_joint_percent : tuple or None
        That run's entries (%).
    missing_reason : str
        Why the achievable side is missing ("" when it is there).
    reference_torque_Nm : float or None
        For the tracking phase: the largest torque that holds the joints on the references there
        (:func:`udesmc.studies.bound.tracking_torque`); None for the other windows.
    """

    window: str
    window_s: tuple
    initial_state: str
    lower_row_percent: float
    lower_per_joint_percent: tuple
    lower_resolved: tuple
    achievable_row_percent: float | None
    achievable_per_joint_percent: tuple | None
    missing_reason: str
    reference_torque_Nm: float | None = None


def limit_windows(setup, windows=LIMIT_WINDOWS, brackets: dict | None = None) -> dict:
    """{window: :class:`LimitWindow`} from :func:`udesmc.studies.bound.limit_brackets` (cached results only:
    the optimal-control side is read, never solved).

    The tracking phase ("tracking") is bracketed without a solve: on the references at its start, a controller that
    knows the plant holds the joints on them when the torque that takes (:func:`udesmc.studies.bound.tracking_torque`)
    is within the limit, so its bracket is [0, 0] %; beyond the limit its lower side is 0 and the achievable side is
    not computed.

    Parameters
    ----------
    setup : ScenarioSetup
    windows : sequence of str
    brackets : dict, optional
        ``limit_brackets(setup, windows, achievable="cached")`` of the windows other than "tracking", already
        computed; default: computed here.

    Returns
    -------
    dict
    """
    solved = tuple(w for w in windows if w != "tracking")
    if brackets is None:
        brackets = limit_brackets(setup, windows=solved, achievable="cached") if solved else {}
    K = setup.n_joints
    out = {}
    for w in windows:
        if w == "tracking":
            span = limit_span(setup.scenario, w)
            need = tracking_torque(setup, span)
            ok = need <= setup.saturation
            out[w] = LimitWindow(
                window=w, window_s=_t(span), initial_state="on_reference", lower_row_percent=0.0,
                lower_per_joint_percent=(0.0,) * K, lower_resolved=(True,) * K,
                achievable_row_percent=0.0 if ok else None, achievable_per_joint_percent=(0.0,) * K if ok else None,
                missing_reason="" if ok else (f"The references need {need:.3g} N m in the tracking phase, beyond the "
                                              f"limit {setup.saturation:g} N m."),
                reference_torque_Nm=float(need))
            continue
        br = brackets[w]
        lo, ach = br.lower, br.achievable
        out[w] = LimitWindow(
            window=w, window_s=_t(lo.window_s), initial_state=lo.initial_state,
            lower_row_percent=float(lo.row_percent), lower_per_joint_percent=_t(lo.per_joint_percent),
            lower_resolved=tuple(bool(x) for x in lo.per_joint_resolved),
            achievable_row_percent=None if ach is None else float(ach.row_percent),
            achievable_per_joint_percent=None if ach is None else _t(ach.per_joint_percent),
            missing_reason=br.missing_reason)
    return out


@dataclass(frozen=True)
class LimitRatio(ToDict):
    """A run's largest entry over one bracket window against the bracket (:func:`limit_ratios`).

    Parameters
    ----------
    window : str
    entry_percent : float
        The run's largest entry over the window (%).
    over_lower : float or None
        entry / the lower bound (-); None when the bound is 0.
    over_achievable : float or None
        entry / the achievable row (-); None without an achievable side.
    """

    window: str
    entry_percent: float
    over_lower: float | None
    over_achievable: float | None


def limit_ratios(run: ControllerOutcome, brackets: dict) -> dict:
    """{window: :class:`LimitRatio`}: how many times the bracket's sides a run's largest entry is, per window.

    Parameters
    ----------
    run : ControllerOutcome
        Its ``limit_window_percent`` over the windows.
    brackets : dict
        {window: :class:`LimitWindow`} (:func:`limit_windows`).

    Returns
    -------
    dict
        In the order of `brackets`.
    """
    out = {}
    for w, b in brackets.items():
        v = float(np.nanmax(run.limit_window_percent[w]))
        out[w] = LimitRatio(window=w, entry_percent=v,
                            over_lower=v / b.lower_row_percent if b.lower_row_percent > 0 else None,
                            over_achievable=v / b.achievable_row_percent if b.achievable_row_percent else None)
    return out
