"""The one verdict rule (udesmc.sim.verdict): stable on the whole run, inside the bounds, smooth."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from udesmc.sim import verdict as V


def _run(error, tau=None, limit=10.0, amplitude=0.2, diverged=None):
    """A stand-in TrackingResult: errors (n, K) at t in [0, 1], applied torques (n - 1, K)."""
    error = np.asarray(error, dtype=float)
    n, K = error.shape
    t = np.linspace(0.0, 1.0, n)
    tau = np.zeros((n - 1, K)) if tau is None else np.asarray(tau, dtype=float)
    ref = SimpleNamespace(amplitude=(amplitude,) * K)
    return SimpleNamespace(controller="x", diverged=diverged, t=t, wall_s=0.5, error=error, tau=tau,
                           setup=SimpleNamespace(saturation=limit, scenario=SimpleNamespace(reference=ref)))


T = np.linspace(0.0, 1.0, 1001)[:, None]
REF = 3.0 * np.sin(2 * np.pi * T[:-1])                     # a smooth reference torque, TV 12 N m


def test_error_part_of_the_rule():
    decaying = 0.05 * np.exp(-5 * T) * np.sin(40 * T)
    v = V.judge(_run(decaying, tau=REF), reference=REF)
    assert v.stable and v.smooth and v.passes and v.line().startswith("x: stable, smooth")
    assert v.measures["tv_ratio"] == pytest.approx(1.0, rel=1e-12)
    growing = 1e-6 * np.exp(12 * T) * np.sin(40 * T)        # below A = 0.2 rad, but it grows
    assert V.judge(_run(growing, tau=REF), reference=REF).status == "unstable"
    cycle = 0.5 * np.sin(40 * T)                             # bounded, larger than A = 0.2 rad
    v = V.judge(_run(cycle, tau=REF), reference=REF)
    assert v.status == "unstable" and v.measures["end_error"] == pytest.approx(2.5, rel=1e-3)
    d = V.judge(_run(cycle[:400], tau=REF[:399], diverged="state beyond the bound"), reference=REF)
    assert d.status == "diverged" and not d.inside_bounds and not d.stable and "diverged at t = 1 s" in d.line()


def test_saturated_limit_cycle_with_a_quiet_error_is_not_stable():
    """Bang-bang torque at the limit through the run while the error stays small and does not grow: the rule
    of the last tenth's error alone called this stable."""
    quiet = 0.01 * np.ones_like(T)
    bang = 10.0 * np.where(np.arange(1000) % 2 == 0, 1.0, -1.0)[:, None]
    v = V.judge(_run(quiet, tau=bang), reference=REF)
    assert v.measures["end_error"] < 1.0 and v.measures["growth"] <= V.GROWTH_LIMIT   # the old rule's conditions hold
    assert not v.stable and v.status == "unstable" and v.inside_bounds
    assert v.measures["limit_tenths"] == 10 and any("limit cycle" in r for r in v.reasons)
    # saturating only the last tenth is a cycle too; one tenth of a start transient is not
    late = np.where(np.arange(1000) >= 900, 10.0, 1.0)[:, None]
    assert not V.judge(_run(quiet, tau=late), reference=REF).stable
    start = np.where(np.arange(1000) < 100, 10.0, 1.0)[:, None]
    assert V.judge(_run(quiet, tau=start), reference=REF).stable


def test_torque_at_the_limit_most_of_the_time_is_not_smooth():
    quiet = 0.01 * np.ones_like(T)
    # at the limit 60 % of the samples, in blocks short enough to stay under the cycle rule's tenths
    hit = (np.arange(1000) % 100) < 60
    tau = np.where(hit, 10.0, 0.0)[:, None]
    v = V.judge(_run(quiet, tau=tau), reference=REF)
    assert v.measures["at_limit_share"] == pytest.approx(0.6, abs=1e-12)
    assert not v.smooth and not v.passes
    # a torque moving far more than the reference torque is not smooth either, even off the limit
    rough = 2.0 * np.where(np.arange(1000) % 2 == 0, 1.0, -1.0)[:, None]
    r = V.judge(_run(quiet, tau=rough), reference=REF)
    assert r.stable and not r.smooth
    assert r.measures["tv_ratio"] == pytest.approx(4.0 * 999 / np.abs(np.diff(REF, axis=0)).sum(), rel=1e-12)


def test_reference_torque_holds_the_plant_on_the_references():
    """H*(theta_d) (theta_d'' - g) from udesmc.sim.verdict against the plant's own right-hand side: applied on
    the reference state, the joints accelerate exactly as the references do."""
    from udesmc.config import load_scenario
    from udesmc.model import load
    from udesmc.sim.scenario import prepare

    setup = prepare(load_scenario(), load())
    robot = setup.true_robot
    N, K = robot.n_dof, robot.n_joints
    t = np.linspace(0.0, 11.9, 37)
    tau = V.reference_torque(setup, t)
    pos, vel, acc = setup.reference(t)
    x = V.reference_states(robot, pos, vel)
    Q = np.zeros((len(t), N))
    Q[:, N - K:] = tau + setup.load_torque
    qdd = robot.rhs(x, Q, perturbation=setup.perturbation)[:, 2 * N - K:]
    np.testing.assert_allclose(qdd, acc, rtol=0, atol=1e-9 * np.abs(acc).max())


def test_verdict_of_real_runs_under_the_encoder_profiles():
    """The sound design of the report on the paper's study: smooth and stable with exact angles; with a 14-bit
    encoder its estimator drives the torque into a saturated limit cycle (the first 3 s)."""
    from udesmc.config import load_scenario
    from udesmc.config.design import load_designs
    from udesmc.config.sensors import load_sensor_profile
    from udesmc.model import load
    from udesmc.sim.design import run_designs
    from udesmc.sim.scenario import prepare

    design = load_designs(Path(__file__).resolve().parents[1] / "reports" / "designs" / "sound-coupled-h0.toml")[0]
    robot, sc = load(), load_scenario()
    out = {}
    for name in ("exact", "encoder-14bit"):
        st = run_designs(prepare(load_sensor_profile(name).apply(sc), robot), [design], duration=3.0)
        out[name] = V.judge(st[design.name])
    assert out["exact"].stable and out["exact"].smooth
    assert out["encoder-14bit"].inside_bounds and not out["encoder-14bit"].stable
    assert not out["encoder-14bit"].smooth
