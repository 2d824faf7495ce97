"""The describing-function predictions against independent computations, and the limit-cycle study's parts.

* python-control's ``describing_function_response`` against :func:`harmonic_balance` (scipy root
  finding and the closed-form saturation describing function) on the paper's loops with the
  mismatch r the full model shows;
* the closed-form N(a) against python-control's ``saturation_nonlinearity``;
* the predicted stable cycle against a nonlinear simulation of the same SISO loop with the
  saturation (python-control ``nlsys``): the amplitude and frequency the simulation settles to;
* the study's measurement of amplitude and frequency on a synthetic signal, and its verdict rule.
"""

from __future__ import annotations

import numpy as np
import pytest

ct = pytest.importorskip("control")

from udesmc.config import load_gains  # noqa: E402
from udesmc.linear import LoopParameters  # noqa: E402
from udesmc.linear.describing import (describing_function, harmonic_balance, saturation_gain,  # noqa: E402
                                      saturation_loop)

LIMIT = 10.0


@pytest.fixture(scope="module")
def params():
    g = load_gains()
    b = np.full(6, 0.1)
    return {"pd-ude": LoopParameters.from_gains(g.pd_ude, b, linearise_switching=True),
            "smc-ude": LoopParameters.from_gains(g.smc_ude, b, linearise_switching=True)}


def test_saturation_gain_matches_python_control():
    F = ct.saturation_nonlinearity(LIMIT)
    for a in (0.5, 10.0, 10.001, 13.0, 40.0, 1e3, 1e5):
        assert saturation_gain(a, LIMIT) == pytest.approx(F.describing_function(a), rel=1e-13)


@pytest.mark.parametrize("name,j,r", [("pd-ude", 0, 14.2), ("pd-ude", 4, 8.7), ("smc-ude", 0, 6.7),
                                      ("smc-ude", 3, 6.9)])
def test_python_control_intersections_match_harmonic_balance(params, name, j, r):
    """Amplitude and frequency from python-control's describing_function_response (a coarse pass, then a
    fine local one, each with python-control's refinement) against the independent harmonic-balance solve:
    relative 1e-5 (observed 2e-7 to 3e-6). The balance itself holds to 1e-10."""
    p = params[name]
    dfa = describing_function(p, j, LIMIT, r=r)
    L, _ = saturation_loop(p, j, r)
    hb = harmonic_balance(L, LIMIT)
    assert len(hb) == len(dfa.predictions) == 1
    (a, w), pred = hb[0], dfa.predictions[0]
    assert pred.amplitude == pytest.approx(a, rel=1e-5) and pred.frequency == pytest.approx(w, rel=1e-5)
    assert abs(1.0 + saturation_gain(a, LIMIT) * dfa.response(w)[0]) < 1e-10


@pytest.mark.parametrize("name", ["pd-ude", "smc-ude"])
def test_no_cycle_on_the_controllers_own_model(params, name):
    """r = 1: the estimator sees the same saturated torque as the plant, so L is the PD part on the double
    integrator: it never reaches the negative real axis left of -1 and no limit cycle is predicted."""
    p = params[name]
    for j in range(6):
        dfa = describing_function(p, j, LIMIT, r=1.0)
        L, _ = saturation_loop(p, j, 1.0)
        assert dfa.predictions == [] and harmonic_balance(L, LIMIT) == [] and dfa.linear_stable


def test_predicted_stable_cycle_matches_a_simulation_of_the_same_loop(params):
    """The SISO loop tau_cmd = -L u, u = sat(tau_cmd), integrated by scipy (DOP853) from a small push, settles
    to the predicted stable cycle: amplitude within 15 % and frequency within 5 % (the describing function
    neglects the higher harmonics the saturation makes)."""
    from scipy.integrate import solve_ivp

    from udesmc.studies.limit_cycle import _peak_frequency

    p, j, r = params["pd-ude"], 0, 14.2
    pred = describing_function(p, j, LIMIT, r=r).stable_cycle
    assert pred is not None and pred.stable
    L, _ = saturation_loop(p, j, r)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (L.A, L.B, L.C, L.D))
    assert D[0, 0] == 0.0                               # no algebraic loop through the saturation
    T, dt = 3.0, 1e-3
    x0 = np.zeros(A.shape[0])
    x0[0] = 1e-3                                        # a small push: the loop at rest is unstable for r this large
    t = np.arange(0.0, T + dt / 2, dt)
    sol = solve_ivp(lambda t, x: A @ x + B[:, 0] * np.clip(-(C[0] @ x), -LIMIT, LIMIT), (0.0, T), x0,
                    method="DOP853", rtol=1e-9, atol=1e-12, t_eval=t)
    tau = -(C[0] @ sol.y)[t >= T / 2]
    amp = 0.5 * (tau.max() - tau.min())
    w = _peak_frequency(tau, dt)
    assert amp == pytest.approx(pred.amplitude, rel=0.15)
    assert w == pytest.approx(pred.frequency, rel=0.05)


def test_measurement_of_a_synthetic_cycle():
    from types import SimpleNamespace

    from udesmc.studies.limit_cycle import measure_cycle

    dt, K = 1e-3, 2
    t = np.arange(0.0, 4.0 + dt / 2, dt)
    w = 31.0
    tau = np.zeros((t.size - 1, K))
    tau[:, 0] = -0.5 + 30.0 * np.sin(w * t[:-1])
    x = np.zeros((t.size, 2 * (K + 3)))
    x[:, 3] = 0.02 * np.sin(w * t + 0.3)
    res = SimpleNamespace(t=t, x=x, tau_cmd=tau, ref=(np.zeros((t.size, K)),))
    m = measure_cycle(res, 0, LIMIT, 1.0, 0.05)
    assert m.amplitude_tau == pytest.approx(30.0, rel=1e-4)
    assert m.amplitude_error == pytest.approx(0.02, rel=1e-4)
    assert m.frequency == pytest.approx(w, rel=2e-3)
    assert m.present and 0.6 < m.saturated_fraction < 0.8
    quiet = measure_cycle(res, 1, LIMIT, 1.0, 0.05)
    assert not quiet.present and quiet.saturated_fraction == 0.0


def test_verdict_rule():
    from udesmc.linear.describing import LimitCyclePrediction
    from udesmc.studies.limit_cycle import MeasuredCycle, _verdict

    pred = LimitCyclePrediction(amplitude=60.0, frequency=50.0, gain=0.2, error_amplitude=0.01, stable=True,
                                growth_below=1.0, growth_above=-1.0)
    near = MeasuredCycle(66.0, 0.01, 45.0, 0.9, True)
    far = MeasuredCycle(600.0, 0.1, 30.0, 0.9, True)
    none = MeasuredCycle(0.1, 0.001, 2.0, 0.0, False)
    assert _verdict(pred, near, 0.2)[2] and _verdict(pred, near, 0.2)[4] == pytest.approx(0.1)
    assert not _verdict(pred, far, 0.2)[2]
    assert _verdict(None, none, 0.2)[2] and not _verdict(None, near, 0.2)[2] and not _verdict(pred, none, 0.2)[2]


def test_report_cache_computes_once_then_reads(tmp_path, monkeypatch, setup):
    """The report section's cache: the first call computes and writes atomically, the second reads the same
    result; another configuration (other designs, another window) has another key; the file a design came from
    does not count."""
    import dataclasses

    import udesmc.studies.limit_cycle as lc
    from udesmc.config.design import load_designs
    from udesmc.report.blocks import cached_limit_cycle_study

    calls = []

    def fake(setup_, designs_, settle):
        calls.append(designs_)
        return {"designs": [d.name for d in designs_], "n": len(calls), "settle": settle}

    monkeypatch.setattr(lc, "limit_cycle_study", fake)
    designs = load_designs()
    first, cached1 = cached_limit_cycle_study(setup, designs, folder=tmp_path)
    second, cached2 = cached_limit_cycle_study(setup, designs, folder=tmp_path)
    assert (cached1, cached2) == (False, True) and first == second and len(calls) == 1
    moved = [dataclasses.replace(d, source="/elsewhere/d.toml") for d in designs]
    assert cached_limit_cycle_study(setup, moved, folder=tmp_path)[1]
    other = [dataclasses.replace(d, tf=(0.04,) * d.n_joints) if d.tf is not None else d for d in designs]
    _, cached3 = cached_limit_cycle_study(setup, other, folder=tmp_path)
    _, cached4 = cached_limit_cycle_study(setup, designs, folder=tmp_path, settle=0.5)
    assert not cached3 and not cached4 and len(calls) == 3
    assert not [p for p in (tmp_path / "limit_cycle").iterdir() if p.suffix != ".npz"]   # no temporary left
