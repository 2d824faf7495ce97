"""
The UDE filter and the filter as implemented
============================================

The UDE estimates the lumped disturbance through the filter :math:`G_f(s) = 1/(1 + t_f s)` of
Eq. (15). In the loop as implemented the UDE takes the observer's rate instead of the true one,
so the transfer function :math:`d \\to \\hat d` becomes

.. math:: \\frac{\\beta_2 / t_f}{s^3 + \\beta_1 s^2 + \\beta_2 s + \\beta_2 / t_f},

the observer + UDE together. Both have unit DC gain; they part above a few rad/s.
Joint 1 of the paper's SMC + UDE design (Table 2: observer poles -45, -90; t_f = 0.05 s).
"""
import control as ct
import numpy as np

import udesmc
from udesmc.config import load_gains

setup = udesmc.sim.prepare()                     # the paper's study, nominal b of Eq. (10)
params = udesmc.linear.LoopParameters.from_gains(load_gains().smc_ude, setup.b)
G = udesmc.linear.ude_filter(params.tf[0])
G_impl = udesmc.linear.implemented_filter(params.beta1[0], params.beta2[0], params.tf[0])
print("G_f poles:", G.poles())
print("as implemented, poles:", np.sort_complex(G_impl.poles()).round(2))
print("DC gains:", float(G.dcgain()), round(float(G_impl.dcgain()), 12))

# %%
# The Bode plot, from python-control (a ``ControlPlot``):
omega = np.logspace(-1, 3, 400)
plot = ct.bode_plot([G, G_impl], omega, label=["G_f(s), Eq. (15)", "d -> d_hat as implemented"])
plot.figure.suptitle("UDE filter, joint 1")

# %%
# The package's own frequency-response object gives the bandwidth and the attenuation at a
# reference frequency beside the curves:
response = udesmc.linear.filter_response(params.tf[0])
print(type(response).__name__, "bandwidth (rad/s):", response.bandwidth)
response.plot()
