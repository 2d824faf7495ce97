"""
A design under encoder profiles
===============================

The scenario's optional ``[sensors]`` table says what the controllers measure: the joint
angles quantised to an encoder of ``counts_per_rev`` counts per revolution (and noise and a
delay, here none). The tuned SMC + UDE design the package ships (``udesmc tune``'s result for
the embedded configuration) on the paper's study, with exact angles and under four encoders; each
line says what that encoder costs against exact angles. An observer's gain multiplies the encoder's
step: the larger :math:`\\beta_2`, the finer the encoder the design needs.
"""
import dataclasses

import matplotlib.pyplot as plt

import udesmc
from udesmc.config import data_path, load_designs, load_scenario
from udesmc.config.scenario import SensorSpec
from udesmc.sim.design import run_designs

base = load_scenario()
design = load_designs(data_path("tuned/tuned-smc-ude.toml"))
profiles = {"exact": None, **{f"{c} counts/rev": c for c in (2 ** 20, 2 ** 16, 4096, 1024)}}
rows = {}
for label, counts in profiles.items():
    sensors = None if counts is None else SensorSpec(noise=(0.0,) * base.n_joints, counts_per_rev=counts)
    scenario = dataclasses.replace(base, sensors=sensors)
    study = run_designs(udesmc.sim.prepare(scenario), design, duration=6.0)
    rows[label] = next(iter(study.table5().values()))
    ratio = rows[label].max() / rows["exact"].max()
    print(f"{label:>20}: largest Table 5 entry {rows[label].max():8.2f} % ({ratio:.2f} times exact angles)")
print("largest observer gain beta2 of the design:", f"{max(g[1] for g in design[0].observer_gain):.3g} 1/s^2")

# %%
fig, ax = plt.subplots(figsize=(6, 3.2))
for k, (label, row) in enumerate(rows.items()):
    ax.plot(range(1, len(row) + 1), row, "o-", label=label)
ax.set_xlabel("joint")
ax.set_ylabel("Table 5 entry (%)")
ax.set_yscale("log")
ax.set_title(f"{design[0].name} under encoder quantisation (6 s)")
ax.legend(fontsize="small")
