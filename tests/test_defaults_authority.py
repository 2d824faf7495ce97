"""The derived SMC baseline holds the known disturbance (issue: derived designs that hold).

Without a UDE, the switching term k(s) sgn(s), k = D + eta0 (1 - exp(-|s|)) (Eq. 24-25), is all that
opposes the load torque. At rest after the references stop, every joint's torque balances its load
exactly (the free-floating dynamics have no restoring force), so v_i / b_i = -tau_load,i and
k(s_i) = b_i |tau_load,i|: the held surface is s_i = -ln(1 - b_i |tau_load,i| / eta0_i) (D = 0) and the
held angle error |e_i| = s_i / lam_i. That closed form is the independent check of the rule below.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from udesmc.config import load_scenario
from udesmc.studies.defaults import AUTHORITY_FACTOR, smc_reaching_authority

TRI = """name = "tri"
[base]
mass = 60.0
inertia = 8.0
[[arms]]
mount = [0.5, 0.0]
mount_angle = 0.0
[[arms.links]]
mass = 3.0
length = 1.0
com = 0.5
inertia = 0.25
[[arms.links]]
mass = 2.0
length = 0.8
com = 0.4
inertia = 0.11
[[arms]]
mount = [-0.5, 0.2]
mount_angle = 3.0
[[arms.links]]
mass = 3.0
length = 1.0
com = 0.5
inertia = 0.25
[[arms.links]]
mass = 1.5
length = 0.7
com = 0.35
inertia = 0.06
[[arms]]
mount = [0.0, -0.5]
mount_angle = -1.57
[[arms.links]]
mass = 1.0
length = 0.6
com = 0.3
inertia = 0.03
"""


def test_authority_by_hand():
    sc = load_scenario()                       # load 0.5 N m, Eq. (40) amplitudes 0.03, 0.01, 0.003 per arm
    b = [0.2, 1.0, 3.0, 0.2, 1.0, 3.0]
    r = smc_reaching_authority(b, [1.5] * 6, [0.5] * 6, sc)
    dist = [0.1 + 0.03, 0.5 + 0.01, 1.5 + 0.003] * 2
    np.testing.assert_allclose(r.disturbance, dist, rtol=1e-12)
    np.testing.assert_allclose(r.required, np.multiply(AUTHORITY_FACTOR, dist), rtol=1e-12)
    np.testing.assert_allclose(r.authority, [2.0] * 6, rtol=1e-12)
    # 4 x 0.13 = 0.52 and 4 x 0.51 = 2.04 against 2.0: only joints 1 and 4 hold
    assert r.short == (2, 3, 5, 6) and not r.holds
    assert "joint 2" in r.describe() and "joint 1:" not in r.describe()
    assert smc_reaching_authority(b, [7.0] * 6, [0.0] * 6, sc).holds


@pytest.fixture(scope="module")
def tri_runs(tmp_path_factory):
    from udesmc.model import load
    from udesmc.sim.design import run_designs
    from udesmc.sim.scenario import prepare
    from udesmc.studies.defaults import derived_configuration

    p = tmp_path_factory.mktemp("tri") / "tri.toml"
    p.write_text(TRI)
    robot = load(str(p))
    scenario, designs = derived_configuration(robot)
    smc = designs[0]
    # short of the rule, as the rule before the check was on this robot's heavily loaded joints (b |tau_load| above
    # 1 rad/s^2, where the load dominates the Eq. 40 term): a reaching gain just above the load acceleration,
    # 1.25 b |tau_load|, against the rule's 4 x (load + Eq. 40); the other joints keep the SMC + UDE design's 2 rad/s^2
    load = np.asarray(smc.structure.b) * np.abs(np.asarray(scenario.actuator.load_torque))
    old = dataclasses.replace(smc, name="eta0-of-smc-ude",
                              eta0=tuple(float(1.25 * x if x > 1.0 else 2.0) for x in load))
    study = run_designs(prepare(scenario, robot), [smc, old])
    return scenario, smc, old, study


def _held_error(design, scenario):
    x = np.asarray(design.structure.b) * np.abs(scenario.actuator.load_torque) / np.asarray(design.eta0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(x < 1, -np.log(np.clip(1 - x, 1e-300, None)) / np.asarray(design.lam), np.inf)


def test_derived_smc_has_the_authority(tri_runs):
    scenario, smc, old, _ = tri_runs
    assert smc_reaching_authority(smc.structure.b, smc.eta0, smc.D, scenario).holds
    before = smc_reaching_authority(old.structure.b, old.eta0, old.D, scenario)
    assert not before.holds and len(before.short) >= 2          # this robot needs the check


def test_held_error_is_the_closed_form(tri_runs):
    scenario, smc, old, study = tri_runs
    short = smc_reaching_authority(old.structure.b, old.eta0, old.D, scenario).short
    j = np.asarray(short) - 1
    for d in (smc, old):
        final = np.abs(np.asarray(study[d.name].error, dtype=float)[-1])
        # the load dominates on these joints; the Eq. (40) term and the settling left account for the rest
        np.testing.assert_allclose(final[j], _held_error(d, scenario)[j], rtol=0.2)
    new_final = np.abs(np.asarray(study[smc.name].error, dtype=float)[-1])[j]
    old_final = np.abs(np.asarray(study[old.name].error, dtype=float)[-1])[j]
    assert np.all(new_final < old_final / 3), (new_final, old_final)
    assert math.isfinite(float(np.max(new_final)))


def test_the_derived_configuration_has_a_design_that_holds_under_the_encoder(tri_runs, tmp_path):
    """On this robot (whose derived SMC could not hold the load before the authority check) the design to use under
    the hardware profile is one of the derived designs, and it passes the one verdict rule."""
    from udesmc.model import load
    from udesmc.sim.scenario import prepare
    from udesmc.studies.sensors import sensor_study

    scenario, smc, old, _ = tri_runs
    p = tmp_path / "tri.toml"
    p.write_text(TRI)
    robot = load(str(p))
    from udesmc.studies.defaults import derived_configuration
    _, designs = derived_configuration(robot)
    st = sensor_study(prepare(scenario, robot), [*designs, old])
    rec = st.recommended()
    assert rec is not None and rec.name in {d.name for d in designs} and rec.passes(st.hardware)
    runs = {d.name: d.runs[st.hardware] for d in st.designs}
    assert runs[smc.name].verdict.passes
    assert runs[smc.name].largest_percent < runs[old.name].largest_percent / 3
