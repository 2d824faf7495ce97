"""Noise amplification of the loop as implemented (udesmc.linear.noise).

* The state-space system from the angle-measurement error to the commanded torque against the simulation:
  on the double-integrator stand-in, the engine's commanded torque with Gaussian angle noise minus the
  noise-free run equals the system's response to the same noise sequence (the loop is linear there), for a
  PD + UDE with each hold and an SMC + UDE (its switching term off, eta0 = D = 0): 1e-9 N m.
* Its H2 norm against the impulse response summed by hand, its peak gain against a dense frequency grid.
* A design with a fast estimator is flagged, the same law with a slow one is not.
* On the full model, the torque RMS predicted for 20-bit quantisation against the simulated one in the
  tracking phase (the linear regime: the runs stay off the torque limit): within a factor 1.5 per joint.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from udesmc.config import load_scenario
from udesmc.config.scenario import SensorSpec
from udesmc.control import PDUDE, SMCUDE
from udesmc.linear.noise import FLAG_FRACTION, noise_amplification, noise_system, quantisation_sigma
from udesmc.sim import engine

from test_sim_standin import standin_setup

GAIN = np.array([0.5, 1.0, 2.0, 0.5, 1.0, 2.0])
B = np.array([0.4, 1.1, 1.5, 0.6, 0.9, 2.5])


def _controllers(ts):
    return [PDUDE(25.0, 10.0, 0.05, (-60.0, -80.0), B, ts, "zoh", None),
            PDUDE(25.0, 10.0, 0.05, (-60.0, -80.0), B, ts, "foh", None),
            SMCUDE(np.full(6, 5.0), np.zeros(6), np.zeros(6), 0.05, (-60.0, -80.0), B, ts, "foh", None)]


@pytest.mark.parametrize("which", [0, 1, 2])
def test_noise_system_equals_the_simulated_loop(which):
    sc = dataclasses.replace(load_scenario(), duration=0.4)
    sc = dataclasses.replace(sc, actuator=dataclasses.replace(sc.actuator, saturation=1e9,
                                                              load_torque=(0.0,) * 6))
    ts = sc.sample_time
    noisy = dataclasses.replace(sc, sensors=SensorSpec(noise=(1e-4, 2e-4, 3e-4, 1e-4, 2e-4, 3e-4), seed=3))
    runs = []
    for s in (sc, noisy):
        setup = standin_setup(s, gain_joint=GAIN, b=B)
        c = _controllers(ts)[which]
        st = "saturated"
        runs.append(engine.run(setup, [c], estimator_torque=st)[c.name])
    c = _controllers(ts)[which]
    A, Bn, C, D, G = noise_system(c, np.diag(GAIN), ts, c.hold)
    nu = noisy.sensors.noise_sequence(noisy.n_samples)
    x = -G @ nu[0]                                                    # the loop at rest: x_0 = 0
    tau = np.zeros_like(nu)
    for k in range(len(nu)):
        tau[k] = C @ x + D @ nu[k]
        x = A @ x + Bn @ nu[k]
    diff = runs[1].tau_cmd - runs[0].tau_cmd
    assert np.abs(diff).max() > 1e-3                                  # the noise moves the torque
    np.testing.assert_allclose(diff, tau[:len(diff)], rtol=0, atol=1e-9)


def test_norms_against_the_impulse_response_and_a_frequency_grid():
    ts = 1e-3
    c = _controllers(ts)[1]
    na = noise_amplification(c, np.diag(GAIN), ts, sigma=1.0, torque_limit=10.0, hold="foh")
    A, Bn, C, D, _ = noise_system(c, np.diag(GAIN), ts, "foh")
    h = [D]
    x = Bn.copy()
    for _ in range(20000):                                            # the impulse response, summed by hand
        h.append(C @ x)
        x = A @ x
    h = np.array(h)                                                   # (steps, K out, K in)
    np.testing.assert_allclose(na.h2_norm, np.sqrt((h ** 2).sum(axis=(0, 2))), rtol=1e-9)
    np.testing.assert_allclose(na.predicted_rms, na.h2_norm, rtol=0)  # sigma = 1
    w = np.linspace(1e-3, math.pi / ts, 20001)
    z = np.exp(1j * w * ts)
    for j in (0, 3):
        resp = np.abs([C[j] @ np.linalg.solve(zk * np.eye(A.shape[0]) - A, Bn[:, j]) + D[j, j] for zk in z[::20]])
        assert na.peak_gain[j] == pytest.approx(resp.max(), rel=2e-3)


def test_fast_estimator_flagged_slow_one_not():
    """The same SMC + UDE law with its estimator's poles at -2500 1/s (near pi / T = 3142 rad/s) and at -60 1/s:
    the fast one passes a 17-bit encoder's counts to the torque beyond the flag's fraction of the limit."""
    ts, limit = 1e-3, 10.0
    sigma = quantisation_sigma(2 ** 17)
    M = np.diag(GAIN)
    fast = SMCUDE(np.full(6, 10.0), np.full(6, 3.0), np.full(6, 0.1), 0.0004, (-2500.0, -2500.0), B, ts, "foh", None)
    slow = SMCUDE(np.full(6, 10.0), np.full(6, 3.0), np.full(6, 0.1), 0.05, (-60.0, -60.0), B, ts, "foh", None)
    f = noise_amplification(fast, M, ts, sigma, limit, hold="foh")
    s = noise_amplification(slow, M, ts, sigma, limit, hold="foh")
    assert f.fastest_pole > 1000 and s.fastest_pole < 100
    assert f.flagged and np.max(f.predicted_rms) > FLAG_FRACTION * limit
    assert not s.flagged and np.max(s.predicted_rms) < FLAG_FRACTION * limit
    assert f.to_dict()["flagged"] is True and s.to_dict()["flagged"] is False


def test_predicted_torque_noise_agrees_with_the_full_model():
    """The sound diagonal-b design of the report and the paper's SMC under a 20-bit encoder on the paper's study:
    every joint's simulated torque noise RMS over the tracking phase within a factor 1.5 of the prediction."""
    from udesmc.config.design import load_designs
    from udesmc.config.sensors import load_sensor_profile
    from udesmc.model import load
    from udesmc.studies.defaults import configuration
    from udesmc.sim.scenario import prepare
    from udesmc.studies.sensors import AGREEMENT_FACTOR, sensor_study
    from pathlib import Path

    cfg = configuration()
    here = Path(__file__).resolve().parents[1]
    designs = [cfg.designs[0], load_designs(here / "reports" / "designs" / "sound-diagonal-b.toml")[0]]
    setup = prepare(cfg.scenario, load())
    s = sensor_study(setup, designs, profiles=["exact", "encoder-20bit"], hardware="encoder-20bit", duration=8.0)
    agree = {a.design: a for a in s.agreement()}
    assert AGREEMENT_FACTOR == 1.5
    for name in ("paper-smc", "sound-diagonal-b"):
        a = agree[name]
        assert a.linear, name
        assert np.all(a.ratio > 1 / 1.5) and np.all(a.ratio < 1.5), (name, a.ratio)
        assert a.within
    assert load_sensor_profile("encoder-20bit").counts_per_rev == 2 ** 20
