"""
Eq. (39): the spectra and the robustness ranges in r
====================================================

Eq. (39) factors the characteristic polynomial of the augmented error system of Eq. (38) into
those of the controller, the observer and the UDE filter. :func:`udesmc.linear.verify_eq39`
checks it numerically for every joint, and sets the printed system beside the loop as
implemented (the UDE fed by the observer's rate).

The loop's robustness to a wrong input gain is a range of :math:`r = b_{true} / b_{nominal}`
around 1 in which it stays stable, in continuous time and sampled at :math:`T_s`.
"""
import numpy as np

import udesmc
from udesmc.config import load_gains

setup = udesmc.sim.prepare()
params = udesmc.linear.LoopParameters.from_gains(load_gains().smc_ude, setup.b)
result = udesmc.linear.verify_eq39(params)
print("Eq. (39) holds for every printed block matrix:", result.ok)
for j in result.joints:
    print(f"joint {j.joint}: max error {j.max_error:.2e}, verdict: {j.verdict}")

# %%
# The pole map of each joint: Eq. (39)'s prediction, the printed matrix and the loop as
# implemented.
result.plot()

# %%
# The r-robustness ranges: exact in continuous time, and on a grid with bisection for the
# sampled loop (T_s = 1 ms).
for j in range(setup.robot.n_joints):
    sampled = udesmc.linear.sampled_r_range(params, j, setup.scenario.sample_time)
    print(f"joint {j + 1}: sampled stable r in [{sampled[0]:.3f}, {sampled[1]:.3f}]")
sweep = udesmc.linear.mismatch_sweep(params, r=np.linspace(0.2, 3.0, 57), sample_time=setup.scenario.sample_time)
sweep.plot()
