"""
The torque limit, bracketed
===========================

What can any controller do under :math:`|\\tau_i| \\le 10` N m? :func:`udesmc.studies.bound.lower_bound`
computes, from the references and the robot alone, a Table 5 row that no controller can beat
over a window of the run (a linear program); the achievable side is the best row direct
optimal control reached, re-simulated on the plant (computed once with casadi and shipped).
"""
import matplotlib.pyplot as plt

import udesmc
from udesmc.studies.bound import limit_brackets

setup = udesmc.sim.prepare()
brackets = limit_brackets(setup, windows=("whole", "start", "stop"))
for window, b in brackets.items():
    low = b.lower.row_percent
    high = b.achievable.row_percent if b.achievable is not None else float("nan")
    print(f"{window:>6}: no controller below {low:6.2f} %, achieved {high:6.2f} %"
          + ("" if b.achievable is not None else f" ({b.missing_reason})"))

# %%
# The bracket per window:
fig, ax = plt.subplots(figsize=(6, 3))
for k, (window, b) in enumerate(brackets.items()):
    ax.plot([k, k], [b.lower.row_percent, b.achievable.row_percent if b.achievable else b.lower.row_percent],
            "-", lw=6, color="C0", alpha=0.4)
    ax.plot(k, b.lower.row_percent, "v", color="C3", label="lower bound" if k == 0 else None)
    if b.achievable is not None:
        ax.plot(k, b.achievable.row_percent, "^", color="C2", label="achieved" if k == 0 else None)
ax.set_xticks(range(len(brackets)), list(brackets))
ax.set_ylabel("largest Table 5 entry (%)")
ax.legend()
ax.set_title("The torque limit bracketed")
