"""The achievable side of the torque-limit bracket: direct optimal control (casadi), re-simulated, cached."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import transcription_rollout
from udesmc.config import load_scenario
from udesmc.sim import prepare
from udesmc.studies import optimal as O
from udesmc.studies.bound import Achievable, limit_brackets

casadi = pytest.importorskip("casadi", reason="the optimal control needs the udesmc[bound] extra (casadi)")


@pytest.fixture(scope="module")
def setup(robot):
    return prepare(load_scenario(), robot)


def test_casadi_model_is_the_compiled_plant(setup):
    """The sympy model lambdified to casadi against the generated kernel (a separate code path), with the load
    and Eq. (40): the same accelerations to 1e-9 relative at random states."""
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    f = O.casadi_dynamics(robot, setup.perturbation)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=2 * N)
        Q = np.r_[np.zeros(N - K), rng.uniform(-10, 10, K)]
        want = robot.rhs(x, Q, perturbation=setup.perturbation)[N:]
        got = np.asarray(f(x, Q), dtype=float).ravel()
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.max(np.abs(want)))


def test_short_stop_solve_converges_is_honest_and_above_the_lower_bound(setup):
    """0.3 s across the stop (11.9 to 12.2 s, from the reference): the solve converges; the optimiser's claim is its
    transcription's own rollout of its torque (1e-5 relative, the solver's tolerance); the torque re-simulated on
    the engine's plant reproduces the recorded row and is no better than the LP lower bound of every joint and of
    the row's direction over the same span (two independent computations bracket the same quantity).

    The transcription (torque held 20 ms, RK4 at 20 ms) claims less than the 1 ms re-simulation gives (9.2 against
    13.8 % seen), which is why the re-simulated row is the number reported."""
    span = (11.9, 12.2)
    d = O.solve_window(setup, "stop", O.OCPOptions(control_step=0.02, max_iter=150), span=span)
    assert d["status"] == "Solve_Succeeded", d["status"]
    assert d["tau"].shape == (300, setup.n_joints)
    # IPOPT meets the box to its constraint tolerance; the re-simulation clips the torque to the limit
    assert np.max(np.abs(d["tau"])) <= setup.saturation * (1 + 1e-3)
    per_t = transcription_rollout(setup, "stop", d)
    np.testing.assert_allclose(d["optimiser_per_joint_percent"], per_t, rtol=1e-5)
    assert d["optimiser_row_percent"] == pytest.approx(float(per_t.max()), rel=1e-5)
    # re-simulating the optimal torque reproduces the recorded row
    x0 = O._initial_state(setup, "stop", span[0])
    th = O.resimulate(setup, x0, d["tau"], span[0])
    ts = span[0] + np.arange(th.shape[0]) * setup.sample_time
    keep = ts < span[1] - 1e-9
    e = th[keep] - setup.reference(ts[keep])[0]
    amp = np.asarray(setup.scenario.reference.amplitude)
    np.testing.assert_allclose(100 * np.max(np.abs(e), axis=0) / amp, d["per_joint_percent"], rtol=1e-12)
    assert d["row_percent"] == pytest.approx(float(np.max(d["per_joint_percent"])), rel=1e-12)
    # the LP lower bound over the same span, from the reference: per joint (1 ms grid) and along the row's directions
    from udesmc.studies import bound as B

    ref = B._AlongReference(setup, setup.sample_time)
    nodes = np.arange(ref.t.size)
    for i, u in enumerate(np.eye(setup.n_joints)):
        low = 100.0 * B._programme(ref, u, nodes, span, "on_reference")[0] / amp[i]
        assert d["per_joint_percent"][i] >= low, i
    rows = [100.0 * B._programme(ref, u, nodes[::20], span, "on_reference")[0] / np.abs(u).sum() / amp.max()
            for u in B._directions(ref, 20)]
    assert max(rows) > 1.0 and d["row_percent"] >= max(rows)


def test_cache_is_read_not_solved(setup, tmp_path, monkeypatch):
    """achievable="cached" never solves; "solve" solves once, writes the cache atomically, and later reads it."""
    monkeypatch.setenv("UDESMC_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(O, "shipped_path", lambda *a, **k: tmp_path / "nowhere.json")   # only the user's cache
    calls = []
    K = setup.n_joints

    def fake_solve(setup_, window, options=O.OCPOptions(), **kw):
        calls.append(window)
        per = np.arange(1.0, K + 1.0) * (2.0 if window == "start" else 1.0)
        return {"window": window, "window_s": (0.0, 3.0), "initial_state": "rest", "row_percent": float(per.max()),
                "per_joint_percent": per, "optimiser_row_percent": float(per.max()) - 0.1,
                "optimiser_per_joint_percent": per, "wall_s": 1.0, "solver": "stand-in", "status": "ok",
                "control_step_s": 0.01, "integration_step_s": 0.01, "tau": np.zeros((3, K)), "t0": 0.0}

    monkeypatch.setattr(O, "solve_window", fake_solve)
    a, why = O.achievable(setup, "start")
    assert a is None and "--solve" in why and not calls
    a, why = O.achievable(setup, "whole", solve=True)
    assert isinstance(a, Achievable) and why == "" and calls == ["start", "stop"]
    np.testing.assert_allclose(a.per_joint_percent, np.arange(1.0, K + 1.0) * 2.0)
    assert "start" in a.note and "stop" in a.note
    files = list((tmp_path / "optimal").iterdir())
    assert len(files) == 2 and not any(f.name.endswith(".tmp") for f in files)
    json.loads(files[0].read_text())
    br = limit_brackets(setup, ("start",), achievable="cached")
    assert br["start"].achievable.row_percent == 2.0 * K and calls == ["start", "stop"]
    assert br["start"].missing_reason == ""
