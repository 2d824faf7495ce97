"""
A design for a robot that is not the paper's
============================================

Every command works for any valid robot file. Here a single arm of four links on a lighter
base: :func:`udesmc.studies.defaults.derived_configuration` derives its scenario and designs
(the rule is in its docstring), and the designs run on the full model of this robot.
"""
import tempfile
from pathlib import Path

import udesmc
from udesmc.sim.design import run_designs
from udesmc.studies.defaults import derived_configuration

ROBOT = """
name = "one-arm"
[base]
mass = 25.0          # kg
inertia = 4.0        # kg m^2

[[arms]]
mount = [0.5, 0.0]   # m, from the base centre of mass
mount_angle = 0.0    # rad
[[arms.links]]
mass = 3.0
length = 0.8
com = 0.4
inertia = 0.16
[[arms.links]]
mass = 2.0
length = 0.7
com = 0.35
inertia = 0.08
[[arms.links]]
mass = 1.5
length = 0.5
com = 0.25
inertia = 0.03
[[arms.links]]
mass = 1.0
length = 0.3
com = 0.15
inertia = 0.01
"""
folder = Path(tempfile.mkdtemp())
(folder / "one_arm.toml").write_text(ROBOT)
robot = udesmc.model.load(folder / "one_arm.toml")
scenario, designs = derived_configuration(robot)
print(f"{robot.n_joints} joints, {robot.n_dof} generalised coordinates")
print("derived scenario:", scenario.name, f"{scenario.duration} s,", f"|tau| <= {scenario.actuator.saturation} N m")
for d in designs:
    print("design", d.name, d.kind)

# %%
# Run them (8 s of the derived scenario) on the robot's full model:
setup = udesmc.sim.prepare(scenario, robot)
study = run_designs(setup, designs, duration=8.0)
for name, row in study.table5().items():
    print(f"{name:<22}" + " ".join(f"{x:7.2f}" for x in row), "(% of each reference's amplitude)")
study.plot("errors", title="Tracking errors, one arm of four links")
