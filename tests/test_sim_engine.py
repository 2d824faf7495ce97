"""The sampled and continuous closed loops against independent computations (stand-in plant)."""

import dataclasses

import numpy as np
import pytest
from scipy.linalg import expm

from udesmc.config import load_scenario
from udesmc.errors import ConfigError, SimulationDiverged
from udesmc.sim import engine

from test_sim_standin import TruePD, standin_setup


def short_scenario(**changes):
    sc = load_scenario()
    return dataclasses.replace(sc, duration=changes.pop("duration", 2.0), **changes)


def zoh_recursion(setup, kp, kd, n):
    """Independent closed loop: exact ZOH discretisation of each joint's double integrator."""
    sc = setup.scenario
    Ts = sc.sample_time
    g = setup.true_robot.gain[3:]
    b = setup.b
    t = np.arange(n + 1) * Ts
    rp, rv, ra = setup.reference(t)
    th = np.zeros((n + 1, 6))
    om = np.zeros((n + 1, 6))
    for i in range(6):
        A = np.array([[0.0, 1.0], [0.0, 0.0]])
        Bm = np.array([[0.0], [g[i]]])
        aug = np.zeros((3, 3))
        aug[:2, :2], aug[:2, 2:] = A, Bm
        E = expm(aug * Ts)
        Ad, Bd = E[:2, :2], E[:2, 2:]
        x = np.zeros(2)
        for k in range(n):
            tau = (ra[k, i] - kd * (x[1] - rv[k, i]) - kp * (x[0] - rp[k, i])) / b[i]
            u = np.clip(tau, -setup.saturation, setup.saturation) + setup.load_torque[i]
            x = Ad @ x + Bd[:, 0] * u
            th[k + 1, i], om[k + 1, i] = x
    return th, om


def test_sampled_loop_matches_exact_zoh_recursion():
    sc = short_scenario(duration=1.0)
    setup = standin_setup(sc, gain_joint=[0.5, 1.0, 2.0, 0.5, 1.0, 2.0], b=[0.1, 0.2, 0.5, 0.1, 0.25, 0.4])
    study = engine.run(setup, [TruePD(30.0, 11.0, setup.b)])
    r = study["true-pd"]
    th, om = zoh_recursion(setup, 30.0, 11.0, sc.n_samples)
    np.testing.assert_allclose(r.theta, th, atol=1e-12)
    np.testing.assert_allclose(r.theta_dot, om, atol=1e-12)
    assert r.t[-1] == pytest.approx(1.0)
    # the saturation was active (the initial reference rate needs a large torque) and is reported
    assert r.metrics.saturation_fraction.max() > 0
    assert np.all(np.abs(r.tau) <= setup.saturation)


def test_batched_plants_equal_single_runs():
    sc = short_scenario(duration=0.5)
    setup = standin_setup(sc, gain_joint=1.3, b=1.0)
    a, b = TruePD(20.0, 9.0, setup.b, "a"), TruePD(5.0, 3.0, setup.b, "b")
    both = engine.run(setup, [a, b])
    alone = engine.run(setup, [TruePD(5.0, 3.0, setup.b, "b")])
    np.testing.assert_array_equal(both["b"].x, alone["b"].x)
    assert not np.allclose(both["a"].x, both["b"].x)


@pytest.mark.parametrize("option, anti_windup, expect", [("commanded", False, "cmd"), ("saturated", False, "sat"),
                                                         ("commanded", True, "sat")])
def test_estimator_torque_option(option, anti_windup, expect):
    sc = short_scenario(duration=0.2)
    setup = standin_setup(sc, gain_joint=1.0, b=0.05)     # small b: large commands, saturated
    c = TruePD(10.0, 5.0, setup.b)
    r = engine.run(setup, [c], estimator_torque=option, anti_windup=anti_windup)["true-pd"]
    used = np.array(c.advanced)
    np.testing.assert_array_equal(used, r.tau_cmd if expect == "cmd" else r.tau)
    assert np.any(r.tau_cmd != r.tau)
    assert r.options["anti_windup"] is anti_windup


def test_divergence_raises_with_time_state_and_partial():
    sc = short_scenario(duration=2.0)
    setup = standin_setup(sc, gain_joint=1.0, b=1.0)
    bad = TruePD(-50.0, -5.0, setup.b, "bad")             # positive feedback: leaves the bounds
    with pytest.raises(SimulationDiverged) as info:
        engine.run(setup, [bad, TruePD(20.0, 9.0, setup.b, "good")])
    err = info.value
    assert "'bad'" in str(err) and "theta_" in str(err) and f"t = {err.time:.6g} s" in str(err)
    assert 0 < err.time < 2.0
    part = err.partial["bad"]
    assert part.t[-1] == pytest.approx(err.time)
    assert np.max(np.abs(part.theta[-1])) > sc.bounds.joint_angle
    assert np.all(np.abs(part.theta[:-1]) <= sc.bounds.joint_angle)
    # keep_going: the diverged plant is marked and stopped, the other runs to the end
    study = engine.run(setup, [TruePD(-50.0, -5.0, setup.b, "bad"), TruePD(20.0, 9.0, setup.b, "good")],
                       keep_going=True)
    assert study["bad"].diverged and study["bad"].t[-1] == pytest.approx(err.time)
    assert study["good"].diverged is None and study["good"].t[-1] == pytest.approx(2.0)
    np.testing.assert_array_equal(study["good"].x, engine.run(setup, [TruePD(20.0, 9.0, setup.b, "good")])["good"].x)


def test_non_finite_state_is_divergence():
    sc = short_scenario(duration=0.1)
    setup = standin_setup(sc, gain_joint=1.0, b=1.0)

    class NaNLaw(TruePD):
        def output(self, theta, ref_pos, ref_vel, ref_acc, true_rate=None):
            return np.full(6, np.nan)

    with pytest.raises(SimulationDiverged, match="non-finite"):
        engine.run(setup, [NaNLaw(1.0, 1.0, setup.b, "nan")])


def test_bad_arguments_are_refused():
    sc = short_scenario(duration=0.1)
    setup = standin_setup(sc, gain_joint=1.0, b=1.0)
    c = TruePD(1.0, 1.0, setup.b)
    with pytest.raises(ConfigError, match="estimator_torque"):
        engine.run(setup, [c], estimator_torque="both")
    with pytest.raises(ConfigError, match="duration"):
        engine.run(setup, [c], duration=5.0)
    with pytest.raises(ConfigError, match="controller"):
        engine.paper_controllers(None, setup.b, 0.001, names=["lqr"])

    class Stateful(TruePD):
        uses_true_rate = False

    with pytest.raises(ConfigError, match="continuous mode"):
        engine.run_continuous(setup, Stateful(1.0, 1.0, setup.b), 0.001)
    with pytest.raises(ConfigError, match="step"):
        engine.run_continuous(setup, c, 0.003)


def test_continuous_mode_matches_solve_ivp_on_standin():
    from scipy.integrate import solve_ivp

    sc = short_scenario(duration=1.0)
    setup = standin_setup(sc, gain_joint=[0.5, 1.0, 2.0, 0.5, 1.0, 2.0], b=1.0)
    c = TruePD(4.0, 3.0, setup.b)                          # no saturation: a smooth ODE
    r = engine.run_continuous(setup, c, 0.002)
    f = engine.closed_loop_rhs(setup, c)
    ref = solve_ivp(f, (0.0, 1.0), np.zeros(18), method="DOP853", rtol=1e-10, atol=1e-12, t_eval=r.t)
    assert np.max(np.abs(r.tau_cmd)) < setup.saturation
    np.testing.assert_allclose(r.x, ref.y.T, atol=1e-9)


def test_scalar_reference_equals_the_reference_module():
    from udesmc.config.reference import reference

    spec = load_scenario().reference
    spec = dataclasses.replace(spec, shape=("sin", "one_minus_cos", "zero", "sin", "one_minus_cos", "zero"))
    ref = engine.scalar_reference(spec)
    for t in (0.0, 0.37, 5.5, np.nextafter(spec.stop_time, 0.0), spec.stop_time, 13.0, 16.0):
        for a, b in zip(ref(float(t)), reference(spec, t)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)


def test_continuous_divergence_keeps_the_partial_run():
    sc = short_scenario(duration=2.0)
    setup = standin_setup(sc, gain_joint=1.0, b=1.0)
    with pytest.raises(SimulationDiverged) as info:
        engine.run_continuous(setup, TruePD(-50.0, -5.0, setup.b, "bad"), 0.001)
    err = info.value
    part = err.partial
    assert part.t[-1] == pytest.approx(err.time) and 0 < err.time < 2.0
    assert np.max(np.abs(part.theta[-1])) > sc.bounds.joint_angle
    np.testing.assert_array_equal(part.x[-1], err.state)
