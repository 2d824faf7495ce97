"""Stand-ins for the engine tests: the decoupled plant of udesmc.sim.decoupled and a stateless law.

The exact zero-order-hold solution of a double integrator is known in closed form, and RK4
reproduces it exactly (the solution is a quadratic in t), so tests can compare the engine
with an independent recursion.
"""

from __future__ import annotations

import numpy as np

from udesmc.sim.decoupled import DecoupledPlant


class FakeNominal:
    def __init__(self, b):
        self.method = "given"
        self.b = np.asarray(b, dtype=float)
        self.H0 = 1.0 / self.b


def standin_setup(scenario, gain_joint, b=None, perturbation=False):
    """A ScenarioSetup whose plant is the double integrator (true gains `gain_joint`) and nominal b."""
    from udesmc.sim.scenario import ScenarioSetup

    K = scenario.n_joints
    gain_joint = np.broadcast_to(np.asarray(gain_joint, dtype=float), (K,))
    plant = DecoupledPlant(np.r_[1.0, 1.0, 1.0, gain_joint])
    pert = None
    if perturbation:
        pert = (np.asarray(scenario.perturbation.amplitude), scenario.perturbation.wavenumber)
    return ScenarioSetup(scenario=scenario, robot=plant, true_robot=plant,
                         nominal=FakeNominal(gain_joint if b is None else b),
                         saturation=scenario.actuator.saturation,
                         load_torque=np.asarray(scenario.actuator.load_torque, dtype=float), perturbation=pert)


class TruePD:
    """A stateless law on the true rate: tau = (ref_acc - kd (rate - ref_vel) - kp (theta - ref_pos)) / b."""

    uses_true_rate = True

    def __init__(self, kp, kd, b, name="true-pd"):
        self.kp, self.kd, self.b, self.name = kp, kd, np.asarray(b, dtype=float), name
        self.advanced = []

    def reset(self):
        self.advanced = []

    @property
    def rate_hat(self):
        return np.zeros_like(self.b)

    @property
    def d_hat(self):
        return np.zeros_like(self.b)

    def output(self, theta, ref_pos, ref_vel, ref_acc, true_rate=None):
        v = ref_acc - self.kd * (true_rate - ref_vel) - self.kp * (theta - ref_pos)
        return v / self.b

    def advance(self, theta, tau_used):
        self.advanced.append(np.array(tau_used))


def test_standin_step_is_exact_for_a_held_force():
    """RK4 integrates a double integrator under a constant force exactly (the stand-in's premise)."""
    plant = DecoupledPlant(np.r_[1.0, 1.0, 1.0, np.full(6, 2.0)])
    x0 = np.r_[np.zeros(9), 0.1 * np.arange(9)]
    Q = np.arange(9.0)
    dt = 0.37
    x1 = plant.step(x0, Q, dt)
    acc = plant.gain * Q
    np.testing.assert_allclose(x1[:9], x0[:9] + x0[9:] * dt + 0.5 * acc * dt ** 2, atol=1e-14)
    np.testing.assert_allclose(x1[9:], x0[9:] + acc * dt, atol=1e-14)
