"""
The nonlinear loop as python-control blocks
===========================================

:func:`udesmc.blocks.closed_loop` builds the loop the simulation runs (plant, actuator with
its saturation, references, observer + UDE, the SMC law) as a :class:`control.InterconnectedSystem`;
python-control's :func:`control.input_output_response` then integrates it. One second of the
paper's SMC + UDE design on the paper's study.
"""
import control as ct
import matplotlib.pyplot as plt
import numpy as np

import udesmc

sys = udesmc.blocks.closed_loop()                  # the paper's robot, study and SMC + UDE design
print(f"{type(sys).__name__} {sys.name!r}: {sys.nstates} states, {sys.ninputs} inputs, {sys.noutputs} outputs")
for sub in sys.syslist:
    print(f"  {sub.name:<10} {type(sub).__name__:<18} {sub.ninputs:3d} inputs {sub.noutputs:3d} outputs")
print("first connections:")
for row in udesmc.blocks.connection_rows(sys)[:6]:
    print("  ", row)

# %%
# The block diagram:
diagram = udesmc.blocks.diagram_plot(sys)

# %%
# A one-second response from rest, integrated by scipy through python-control:
setup = udesmc.blocks.loop_setup()
t = np.linspace(0.0, 1.0, 201)
response = ct.input_output_response(sys, t, 0.0, np.zeros(sys.nstates), solve_ivp_method="LSODA")
labels = response.output_labels
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
for j in range(setup.robot.n_joints):
    ax1.plot(response.time, response.outputs[labels.index(f"theta[{j}]")], label=f"theta[{j}]")
    ax2.plot(response.time, response.outputs[labels.index(f"tau_sat[{j}]")], label=f"tau_sat[{j}]")
ax1.set_ylabel("joint angle (rad)")
ax2.set_ylabel("applied torque (N m)")
ax2.set_xlabel("t (s)")
ax1.legend(ncol=3, fontsize="small")
ax1.set_title("SMC + UDE, ct.input_output_response, 1 s")
