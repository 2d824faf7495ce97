"""Shaped references (a design option beyond the paper): the smoothing, the blend from rest, and the loop's use of them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import quad

from udesmc.config import load_scenario
from udesmc.config.design import Structure, design_to_toml, load_designs, parse_designs
from udesmc.config.reference import reference, shaped_reference, smoothed_reference
from udesmc.errors import ConfigError
from udesmc.sim import compiled, engine, prepare
from udesmc.sim.design import build_controller, prepared, run_together

from test_sim_standin import TruePD


@pytest.fixture(scope="module")
def spec():
    return load_scenario().reference


@pytest.mark.parametrize("T", [0.3, 0.6, 1.7])
def test_smoothing_is_the_moving_average_by_quadrature(spec, T):
    """Against scipy's quad of the references themselves (their formulas before 0), 1e-12 rad."""
    for t in (0.0, 0.05, T / 2, 3.3, spec.stop_time - T / 2, spec.stop_time - 0.01, spec.stop_time,
              spec.stop_time + 0.2, spec.stop_time + T, 15.9):
        pos, vel, acc = smoothed_reference(spec, t, T)
        for j in range(len(spec.amplitude)):
            r = lambda u: reference(spec, u)[0][j] if u >= 0 else reference(spec, u)[0][j]
            want = quad(r, t - T / 2, t + T / 2, points=[spec.stop_time], epsabs=1e-14, epsrel=1e-13)[0] / T
            assert pos[j] == pytest.approx(want, abs=1e-12)
    h = 1e-5
    t = np.array([2.0, 7.1, spec.stop_time + 0.8])       # smooth points: rate and acceleration by differences
    p1, p0 = smoothed_reference(spec, t + h, T)[0], smoothed_reference(spec, t - h, T)[0]
    _, v, a = smoothed_reference(spec, t, T)
    np.testing.assert_allclose((p1 - p0) / (2 * h), v, atol=1e-8)
    v1, v0 = smoothed_reference(spec, t + h, T)[1], smoothed_reference(spec, t - h, T)[1]
    np.testing.assert_allclose((v1 - v0) / (2 * h), a, atol=1e-6)


def test_the_blend_starts_at_rest_and_joins_the_smoothed_references(spec):
    W, S = 0.6, 0.4
    pos, vel, acc = shaped_reference(spec, 0.0, W, S)
    assert np.abs(np.concatenate([pos, vel, acc])).max() < 1e-15            # the robot's initial state: rest at 0
    t = np.linspace(S, 16.0, 301)
    for a, b in zip(shaped_reference(spec, t, W, S), smoothed_reference(spec, t, W)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)                  # from S on: the smoothed references
    # continuous angle, rate and acceleration at S, and derivatives consistent inside the blend
    for d in range(3):
        np.testing.assert_allclose(shaped_reference(spec, S - 1e-9, W, S)[d], shaped_reference(spec, S, W, S)[d],
                                   atol=1e-7)
    h, tb = 1e-6, np.array([0.05, 0.2, 0.33])
    p1, p0 = shaped_reference(spec, tb + h, W, S)[0], shaped_reference(spec, tb - h, W, S)[0]
    v1, v0 = shaped_reference(spec, tb + h, W, S)[1], shaped_reference(spec, tb - h, W, S)[1]
    _, v, a = shaped_reference(spec, tb, W, S)
    np.testing.assert_allclose((p1 - p0) / (2 * h), v, atol=1e-8)
    np.testing.assert_allclose((v1 - v0) / (2 * h), a, atol=1e-5)
    # no shaping: the references themselves
    t = np.linspace(0.0, 16.0, 33)
    for a, b in zip(shaped_reference(spec, t), reference(spec, t)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="start"):
        shaped_reference(spec, t, 0.5, -1.0)


def test_design_files_carry_the_options_and_refuse_bad_values(tmp_path):
    d = load_designs("reports/designs/sound-coupled-h0.toml", 6)[0]
    shaped = dataclasses.replace(d, structure=dataclasses.replace(d.structure, reference_window=0.6,
                                                                  reference_start=0.3))
    path = tmp_path / "shaped.toml"
    path.write_text(design_to_toml([shaped]))
    assert load_designs(path, 6)[0] == shaped
    assert "reference_window" not in design_to_toml([d])                     # the paper's files are unchanged
    assert Structure().reference_window == Structure().reference_start == 0.0
    bad = path.read_text().replace("reference_start = 0.3", "reference_start = -0.3")
    with pytest.raises(ConfigError, match=r"structure\.reference_start.*-0\.3"):
        parse_designs(__import__("tomllib").loads(bad), "bad.toml", 6)


class Recorder(TruePD):
    """A law on the true rates that records the references the loop gives it."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.seen = []

    def reset(self):
        super().reset()
        self.seen = []

    def output(self, theta, ref_pos, ref_vel, ref_acc, true_rate=None):
        self.seen.append(np.concatenate([ref_pos, ref_vel, ref_acc]))
        return super().output(theta, ref_pos, ref_vel, ref_acc, true_rate)


def test_each_controller_is_given_its_own_shaped_references_and_measured_against_the_scenarios(robot):
    sc = load_scenario()
    setup = prepare(sc, robot)
    plain = Recorder(30.0, 11.0, setup.b, name="plain")
    shaped = Recorder(30.0, 11.0, setup.b, name="shaped")
    study = engine.run(setup, [plain, shaped], duration=0.5, reference_shapes=[(0.0, 0.0), (0.6, 0.3)])
    t = np.arange(500) * sc.sample_time
    for c, (w, s) in ((plain, (0.0, 0.0)), (shaped, (0.6, 0.3))):
        want = np.concatenate(shaped_reference(sc.reference, t, w, s), axis=1)
        np.testing.assert_allclose(np.array(c.seen), want, rtol=0, atol=1e-15)
    for r in study.results.values():                                          # the error is to the references
        np.testing.assert_array_equal(r.ref[0], reference(sc.reference, r.t)[0])
    a, b = (study.results[n].tau_cmd for n in ("plain", "shaped"))
    assert np.abs(a - b).max() > 1e-3


def test_shaped_designs_run_compiled_batched_as_each_alone_and_refuse_the_continuous_loop(robot):
    sc = load_scenario()
    setup = prepare(sc, robot)
    d = load_designs("reports/designs/sound-coupled-h0.toml", 6)[0]
    shapes = [(0.0, 0.0), (0.6, 0.3), (0.4, 0.0)]
    designs = [dataclasses.replace(d, name=f"s{i}", structure=dataclasses.replace(
        d.structure, reference_window=w, reference_start=s)) for i, (w, s) in enumerate(shapes)]
    from udesmc.sim.design import design_setup

    setup = design_setup(d, setup)                                              # one nominal model for all three
    runs = [prepared(x, setup) for x in designs]
    together = run_together(runs, setup=setup, duration=1.0)
    python = run_together([prepared(x, setup) for x in designs], setup=setup, duration=1.0, compiled=False)
    for x in designs:
        alone = prepared(x, setup).run(duration=1.0)
        np.testing.assert_array_equal(together[x.name].x, alone[x.name].x)
        np.testing.assert_allclose(python[x.name].x, alone[x.name].x, rtol=0, atol=1e-11)
    assert np.abs(together["s0"].tau_cmd - together["s1"].tau_cmd).max() > 1e-3
    plain = engine.run(setup, [runs[1].controller], duration=1.0)            # the controller alone: the references as they are
    np.testing.assert_array_equal(plain["s1"].x, together["s0"].x)
    with pytest.raises(ConfigError, match="shaped references"):             # ... so a shaped design's is refused alone
        build_controller(designs[1], setup)
    with pytest.raises(ConfigError, match="sampled loop only"):
        runs[1].run_continuous(0.001, duration=0.01)
    from udesmc.blocks import closed_loop

    with pytest.raises(ConfigError, match=r"structure\.reference_window"):
        closed_loop(robot, designs[1])
