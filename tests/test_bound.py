"""The torque-limit lower bound with its assumptions: window, initial state, set time, per-joint resolution."""

from __future__ import annotations

import json

import numpy as np
import pytest

from udesmc.config import load_scenario
from udesmc.errors import ConfigError
from udesmc.sim import prepare
from udesmc.studies import bound as B
from udesmc.studies.bound import (Bracket, LowerBound, limit_brackets, lower_bound, min_max_tracking_error,
                                  window_span)


@pytest.fixture(scope="module")
def setup(robot):
    return prepare(load_scenario(), robot)


@pytest.fixture(scope="module")
def along(setup):
    return B._AlongReference(setup, setup.sample_time)


@pytest.fixture(scope="module")
def cands(along):
    return B._directions(along, 20)


@pytest.fixture(scope="module")
def whole(setup, along, cands):
    return lower_bound(setup, "whole", "rest", _ref=along, _cands=cands)


def test_ramp_from_rest_and_on_its_rate():
    """A ramp z_d = v t: from rest the lag is v^2 / (2 a) (to the grid's resolution a h^2); started on its rate, 0."""
    h, v, a = 0.001, 0.5, 2.0
    t = np.arange(0.0, 2.0, h)
    e, _ = min_max_tracking_error(v * t, a, h)
    assert abs(e - v * v / (2 * a)) <= a * h * h + 1e-9
    e0, _ = min_max_tracking_error(v * t, a, h, v0=v)
    assert e0 <= 1e-9


def test_non_uniform_grid_is_the_uniform_one_where_it_is_uniform_and_a_valid_relaxation():
    """Steps (n-1,) all equal give the scalar-step optimum; a coarser patch in the middle can only lower it
    (fewer constraints), never raise it above the fine grid's optimum."""
    h, v, a = 0.002, 0.5, 2.0
    t = np.arange(0.0, 1.0 + h / 2, h)
    zd = v * t - 0.3 * np.maximum(t - 0.6, 0.0)              # a ramp with a kink at 0.6 s
    e_uni, _ = min_max_tracking_error(zd, a, h)
    e_arr, _ = min_max_tracking_error(zd, a, np.full(t.size - 1, h))
    np.testing.assert_allclose(e_arr, e_uni, rtol=1e-7, atol=1e-12)
    keep = np.r_[np.arange(0, 150), np.arange(150, 400, 10), np.arange(400, t.size)]
    e_mix, _ = min_max_tracking_error(zd[keep], a, np.diff(t[keep]))
    assert e_mix <= e_uni + 1e-9
    # a kink of rate change dv alone (started on the rate): the error swings by dv^2 / (8 a) around the
    # kink, and an offset built up before it halves the largest one: dv^2 / (16 a)
    e_k, _ = min_max_tracking_error(zd, a, h, v0=v, count=t >= 0.0)
    assert abs(e_k - 0.3 ** 2 / (16 * a)) <= a * h * h


def test_windows_and_bad_options(setup):
    sc = setup.scenario
    assert window_span(sc, "whole") == (0.0, sc.duration)
    assert window_span(sc, "start") == (0.0, B.START_WINDOW_S)
    assert window_span(sc, "stop") == (sc.reference.stop_time - B.STOP_LEAD_S, sc.duration)
    with pytest.raises(ConfigError, match="window"):
        lower_bound(setup, "middle")
    with pytest.raises(ConfigError, match="initial_state"):
        lower_bound(setup, "whole", "moving")
    with pytest.raises(ConfigError, match="achievable"):
        limit_brackets(setup, achievable="maybe")


def test_whole_run_from_rest_set_at_the_start(whole, along):
    """The audit's numbers: 6.17 % with a = 2.3775 rad/s^2; the optimum is reached at 0.14 s, not at one
    of the many tied later nodes (the old code reported 2.68 s), and counting only up to the set time
    already gives it while counting up to one step before does not."""
    lb = whole
    assert isinstance(lb, LowerBound) and lb.window_s == (0.0, 16.0) and lb.initial_state == "rest"
    assert abs(lb.row_percent - 6.1715) < 5e-3
    assert abs(lb.accel_limit - 2.3775) < 1e-3
    assert lb.set_time_s < 0.2                     # the old behaviour: 2.68 s
    r = B._programme(along, lb.direction, np.arange(0, along.t.size, 20), lb.window_s, "rest")
    zd, a, h, z0, v0, count, opt = r[3]
    k = int(round(lb.set_time_s / lb.grid_step_s))
    at = min_max_tracking_error(zd[:k + 1], a, h[:k], count=count[:k + 1])[0]
    before = min_max_tracking_error(zd[:k], a, h[:k - 1], count=count[:k])[0]
    assert abs(at - opt) < 1e-5 * opt
    assert before < opt * (1 - 1e-4)
    d = lb.to_dict()
    json.dumps(d)
    assert set(d) >= {"window", "window_s", "initial_state", "row_percent", "per_joint_percent",
                      "per_joint_resolved", "set_time_s", "grid_step_s", "direction", "accel_limit"}


def test_per_joint_on_the_fine_grid_is_positive_or_flagged(setup, whole, cands):
    """On the 1 ms grid joints 2 and 3 are about 0.14 and 0.12 % (the old 5 ms grid gave 0); every value is
    either resolved and positive or flagged as below the grid's resolution."""
    lb = whole
    per, ok = lb.per_joint_percent, lb.per_joint_resolved
    assert lb.per_joint_grid_step_s == pytest.approx(0.001)
    np.testing.assert_allclose(per[:3], [0.336, 0.142, 0.115], atol=3e-3)
    assert ok[:3].all()
    assert np.all((per > 0) | ~ok)
    # the 5 ms grid (over the start, where the whole run's values are set): zeros for joints 2-6, and they
    # are flagged, not reported as bounds
    coarse = lower_bound(setup, "start", "rest", joint_dt=0.005, _cands=cands)
    assert np.all(coarse.per_joint_percent[1:] < 1e-6)
    assert not coarse.per_joint_resolved[1:].any()
    assert np.all(per <= lb.row_percent + 1e-9)


def test_on_the_reference_the_start_bound_vanishes_and_the_stop_bound_is_small(setup, along, cands):
    """The 6.17 % is set by the start from rest: started on the reference it is 0; the stop window from the
    reference (the braking before the stop counted) is far smaller than the start from rest."""
    on = lower_bound(setup, "start", "on_reference", _ref=along, _cands=cands)
    assert on.row_percent < 1e-6 and not on.per_joint_resolved.any()
    stop = lower_bound(setup, "stop", _ref=along, _cands=cands)
    assert stop.initial_state == "on_reference"
    assert 0.5 < stop.row_percent < 3.0
    assert stop.set_time_s >= stop.window_s[0]


def test_brackets_without_the_achievable_side(setup):
    br = limit_brackets(setup, ("start",), achievable="none")
    b = br["start"]
    assert isinstance(b, Bracket) and b.achievable is None and b.missing_reason
    assert abs(b.lower.row_percent - 6.1715) < 5e-3
    json.dumps(b.to_dict())
