"""A payload captured at an end effector: the scenario's [payload] table, the composite last link, campaigns.

* The composite link against a second construction: the robot's kinetic energy with the payload equals the
  bare robot's plus the payload's own, 1/2 m_p |v_p|^2 + 1/2 I_p w^2, with v_p from the payload's position
  written here from the robot file's geometry and differentiated numerically (1e-7 relative).
* Total mass, the scenario file round trip, a payload on an arm the robot lacks (naming the file and key).
* A campaign dispersing the payload mass: the drawn masses are in the rows, the runs differ, and a row equals
  the engine's run of its drawn configuration.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest

from udesmc.config import load_scenario
from udesmc.config.scenario import PayloadSpec, parse_scenario, scenario_to_toml
from udesmc.errors import ConfigError
from udesmc.sim import prepare


def _payload_point(params, arm: int, offset: float, q: np.ndarray) -> tuple[np.ndarray, float]:
    """(position of the payload's CoM (2,), absolute angle of the last link) from the robot's geometry."""
    x0, y0, th0 = q[:3]
    j = 3 + sum(len(a.links) for a in params.arms[:arm - 1])
    a = params.arms[arm - 1]
    c, s = math.cos(th0), math.sin(th0)
    p = np.array([x0 + c * a.mount[0] - s * a.mount[1], y0 + s * a.mount[0] + c * a.mount[1]])
    phi = th0 + a.mount_angle
    for k, link in enumerate(a.links):
        phi += q[j + k]
        u = np.array([math.cos(phi), math.sin(phi)])
        p = p + (link.length + (offset if k == len(a.links) - 1 else 0.0)) * u
    return p, phi


def test_composite_link_has_the_kinetic_energy_of_link_plus_payload(robot):
    params = robot.params
    mp, Ip, d, arm = 3.0, 0.4, 0.25, 2
    loaded = robot.with_params(params.with_payload(arm, mp, Ip, d))
    assert loaded.params.total_mass == pytest.approx(params.total_mass + mp, rel=1e-15)
    rng = np.random.default_rng(5)
    N = robot.n_dof
    for _ in range(5):
        q, qd = rng.normal(0.0, 0.7, N), rng.normal(0.0, 1.0, N)
        T = 0.5 * qd @ loaded.mass_matrix(q) @ qd
        T0 = 0.5 * qd @ robot.mass_matrix(q) @ qd
        h = 1e-6
        (pa, phi), (pb, _) = _payload_point(params, arm, d, q + h * qd), _payload_point(params, arm, d, q - h * qd)
        v = (pa - pb) / (2 * h)
        j0 = 3 + sum(len(a.links) for a in params.arms[:arm - 1])
        w = qd[2] + qd[j0:j0 + len(params.arms[arm - 1].links)].sum()
        want = T0 + 0.5 * mp * v @ v + 0.5 * Ip * w ** 2
        assert T == pytest.approx(want, rel=1e-7)
    assert params.with_payload(1, 0.0, 0.0, 0.3) is params             # nothing held: the same robot


def test_scenario_payload_round_trip_and_bad_arm(robot, tmp_path):
    sc = dataclasses.replace(load_scenario(), payload=PayloadSpec(arm=1, mass=2.5, inertia=0.1, offset=0.2))
    text = scenario_to_toml(sc)
    assert parse_scenario(tomllib.loads(text), sc.source) == sc
    st = prepare(sc, robot)
    base = prepare(load_scenario(), robot)
    assert st.true_robot.params.total_mass == pytest.approx(base.true_robot.params.total_mass + 2.5)
    np.testing.assert_array_equal(st.b, base.b)                            # the controllers do not know it
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("arm = 1", "arm = 7"), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        prepare(load_scenario(path), robot)
    assert info.value.source == str(path) and info.value.key == "payload.arm"
    path.write_text(text.replace("mass = 2.5", "mass = -1.0"), encoding="utf-8")
    with pytest.raises(ConfigError, match="payload.mass"):
        load_scenario(path)


def test_campaign_disperses_the_payload_mass(tmp_path):
    from udesmc.studies.campaign import CampaignSpec, _context, read_rows, run_campaign

    disp = tmp_path / "payload.toml"
    disp.write_text('duration = 0.3\n[payload_mass]\ndistribution = "uniform"\nlow = 1.0\nhigh = 6.0\n'
                    'relative = false\n', encoding="utf-8")
    spec = CampaignSpec.create(disp, ("smc",), seed=3, runs=3)
    run_campaign(spec, tmp_path / "store", in_process=True)
    rows = read_rows(tmp_path / "store").to_pylist()
    masses = [r["payload_mass"] for r in rows]
    assert all(1.0 <= m <= 6.0 for m in masses) and len(set(masses)) == 3
    assert len({r["ratio_percent_1"] for r in rows}) == 3                  # the runs differ
    ctx = _context(spec)
    draw = ctx.cfg.draw(1)
    assert draw.scenario.payload == PayloadSpec(arm=1, mass=masses[1], inertia=0.0, offset=0.0)
    setup = ctx.run_setup(draw)
    alone = ctx.designs(setup)["smc"].run(keep_going=True)["smc"]
    assert rows[1]["ratio_percent_1"] == pytest.approx(float(alone.metrics.ratio_percent[0]), rel=1e-13)
    bad = tmp_path / "relative.toml"
    bad.write_text('[payload_mass]\ndistribution = "uniform"\nlow = 1.0\nhigh = 6.0\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="relative = false"):
        CampaignSpec.create(bad, ("smc",), seed=3, runs=2)
