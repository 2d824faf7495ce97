"""The scenario's joint-angle sensors: noise, encoder quantisation, measurement delay.

* On the double-integrator stand-in, the engine against an independent recursion written here (exact ZOH
  of each joint, the law fed Q(theta_{k-d} + n_k)): 1e-12 rad.
* On the full model with SMC + UDE: the compiled loop against the Python loop (1e-9 rad); the same seed
  gives the same run, another seed another; a delay of one sample changes the run; the measured angles
  the law took are what the spec says.
* The [sensors] table round trip and its bad values.
"""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
from scipy.linalg import expm

from udesmc.config import load_gains, load_scenario
from udesmc.config.scenario import SensorSpec, parse_scenario, scenario_to_toml
from udesmc.control import SMCUDE
from udesmc.errors import ConfigError
from udesmc.sim import engine, prepare

from test_sim_standin import TruePD, standin_setup


def _with(sc, **kw):
    return dataclasses.replace(sc, sensors=SensorSpec(**kw))


def _recursion(setup, kp, kd, n, spec):
    """Independent loop: each joint's exact ZOH map, the law on the measured angle and the true rate."""
    sc = setup.scenario
    Ts, K = sc.sample_time, sc.n_joints
    g, b = setup.true_robot.gain[3:], setup.b
    rp, rv, ra = setup.reference(np.arange(n + 1) * Ts)
    noise = spec.noise_sequence(n)
    q = spec.quantum
    th, om = np.zeros((n + 1, K)), np.zeros((n + 1, K))
    for i in range(K):
        aug = np.zeros((3, 3))
        aug[0, 1], aug[1, 2] = 1.0, g[i]
        E = expm(aug * Ts)
        Ad, Bd = E[:2, :2], E[:2, 2]
        x = np.zeros(2)
        for k in range(n):
            m = th[k - spec.delay, i] if k >= spec.delay else 0.0
            if noise is not None:
                m += noise[k, i]
            if q > 0:
                m = q * np.round(m / q)
            tau = (ra[k, i] - kd * (x[1] - rv[k, i]) - kp * (m - rp[k, i])) / b[i]
            u = np.clip(tau, -setup.saturation, setup.saturation) + setup.load_torque[i]
            x = Ad @ x + Bd * u
            th[k + 1, i], om[k + 1, i] = x
    return th, om


@pytest.mark.parametrize("kw", [dict(noise=(1e-3,) * 6, seed=4), dict(noise=(0.0,) * 6, counts_per_rev=4096),
                                dict(noise=(0.0,) * 6, delay=3),
                                dict(noise=(2e-4, 0, 1e-4, 0, 0, 3e-4), counts_per_rev=20000, delay=2, seed=9)])
def test_engine_equals_an_independent_recursion_with_sensors(kw):
    sc = _with(dataclasses.replace(load_scenario(), duration=0.6), **kw)
    setup = standin_setup(sc, gain_joint=[0.5, 1.0, 2.0, 0.5, 1.0, 2.0], b=[0.1, 0.2, 0.5, 0.1, 0.25, 0.4])
    r = engine.run(setup, [TruePD(30.0, 11.0, setup.b)])["true-pd"]
    th, om = _recursion(setup, 30.0, 11.0, sc.n_samples, sc.sensors)
    np.testing.assert_allclose(r.theta, th, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.theta_dot, om, rtol=0, atol=1e-12)
    exact = engine.run(standin_setup(dataclasses.replace(sc, sensors=None), gain_joint=[0.5, 1.0, 2.0, 0.5, 1.0, 2.0],
                                     b=[0.1, 0.2, 0.5, 0.1, 0.25, 0.4]), [TruePD(30.0, 11.0, setup.b)])["true-pd"]
    assert np.abs(r.theta - exact.theta).max() > 1e-9                      # the sensors changed the run


@pytest.fixture(scope="module")
def full(robot):
    sc = _with(dataclasses.replace(load_scenario(), duration=0.8), noise=(5e-4,) * 6, counts_per_rev=8192,
               delay=1, seed=2)
    st = prepare(sc, robot)
    g = load_gains().smc_ude
    make = lambda: SMCUDE(g.lam, g.eta0, g.D, g.tf, g.observer_poles, st.b * 2.0, sc.sample_time)  # noqa: E731
    return st, make


@pytest.mark.requires_c_kernel
def test_compiled_and_python_loops_agree_with_sensors(full):
    st, make = full
    a = engine.run(st, [make()], compiled=True)["smc-ude"]
    b = engine.run(st, [make()], compiled=False)["smc-ude"]
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.rate_hat, b.rate_hat, rtol=0, atol=1e-6)


def test_seed_and_delay_decide_the_run(full):
    st, make = full
    one = engine.run(st, [make()])["smc-ude"]
    again = engine.run(st, [make()])["smc-ude"]
    np.testing.assert_array_equal(one.x, again.x)
    other = dataclasses.replace(st, scenario=dataclasses.replace(
        st.scenario, sensors=dataclasses.replace(st.scenario.sensors, seed=3)))
    assert np.abs(engine.run(other, [make()])["smc-ude"].x - one.x).max() > 1e-9
    nodelay = dataclasses.replace(st, scenario=dataclasses.replace(
        st.scenario, sensors=dataclasses.replace(st.scenario.sensors, delay=0)))
    assert np.abs(engine.run(nodelay, [make()])["smc-ude"].x - one.x).max() > 1e-6


def test_sensors_table_round_trip_and_bad_values(tmp_path):
    sc = _with(load_scenario(), noise=(1e-4,) * 6, counts_per_rev=4096, delay=2, seed=5)
    text = scenario_to_toml(sc)
    assert parse_scenario(tomllib.loads(text), sc.source) == sc
    assert sc.sensors.quantum == pytest.approx(2 * np.pi / 4096)
    seq = sc.sensors.noise_sequence(50)
    np.testing.assert_array_equal(seq[:20], sc.sensors.noise_sequence(20))     # a shorter run: the same start
    for old, new, key in (("delay = 2", "delay = -1", "sensors.delay"), ("counts_per_rev = 4096", "counts_per_rev = 1.5",
                                                                          "sensors.counts_per_rev"),
                          ("seed = 5", "seed = 5\nbias = 1.0", "sensors.bias")):
        path = tmp_path / "bad.toml"
        path.write_text(text.replace(old, new), encoding="utf-8")
        with pytest.raises(ConfigError) as info:
            load_scenario(path)
        assert info.value.source == str(path) and info.value.key == key, str(info.value)


def test_campaign_draws_sensors_per_run(tmp_path):
    """Dispersed noise, counts and delay: each run its own (rounded) counts and delay and its own noise stream;
    a row equals the engine's run of its drawn configuration."""
    from udesmc.studies.campaign import CampaignSpec, _context, read_rows, run_campaign

    disp = tmp_path / "sensors.toml"
    disp.write_text('duration = 0.3\n'
                    '[sensor_noise]\ndistribution = "uniform"\nlow = 1e-5\nhigh = 1e-3\nrelative = false\n'
                    '[quantisation]\ndistribution = "log_uniform"\nlow = 1000.0\nhigh = 100000.0\nrelative = false\n'
                    '[delay]\ndistribution = "uniform"\nlow = 0.0\nhigh = 3.0\nrelative = false\n', encoding="utf-8")
    spec = CampaignSpec.create(disp, ("smc-ude",), seed=5, runs=4)
    run_campaign(spec, tmp_path / "store", in_process=True)
    rows = read_rows(tmp_path / "store").to_pylist()
    ctx = _context(spec)
    draws = [ctx.cfg.draw(i) for i in range(4)]
    seeds = {d.scenario.sensors.seed for d in draws}
    assert len(seeds) == 4                                                   # a noise stream per run
    for r, d in zip(rows, draws):
        m = d.scenario.sensors
        assert m.counts_per_rev == round(r["quantisation"]) and m.delay == round(r["delay"])
        assert m.noise[0] == r["sensor_noise_1"]
    setup = ctx.run_setup(draws[2])
    alone = ctx.designs(setup)["smc-ude"].run(keep_going=True)["smc-ude"]
    if alone.diverged is None:
        assert rows[2]["ratio_percent_1"] == pytest.approx(float(alone.metrics.ratio_percent[0]), rel=1e-13)
    bad = tmp_path / "relative.toml"
    bad.write_text('[delay]\ndistribution = "uniform"\nlow = 0.0\nhigh = 3.0\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="relative = false"):
        CampaignSpec.create(bad, ("smc",), seed=3, runs=2)
