"""
The paper's study and Table 5
=============================

The three controllers of the paper (SMC, PD + UDE, SMC + UDE, gains of Tables 2-4) on the full
free-floating model of the paper's study: +20 % link masses and inertias, :math:`|\\tau| \\le 10` N m, a
0.5 N m load and the perturbation of Eq. (40). Table 5 is 100 max|e_i| / A_i per joint; this
run's values beside the paper's.
"""
import udesmc
from udesmc.config import load_gains
from udesmc.studies.paper import PAPER_TABLE5, paper_study

setup = udesmc.sim.prepare()
study = paper_study(setup, load_gains())
table = study.table5()
print(f"{'controller':<10}" + "".join(f"{'joint ' + str(j + 1):>10}" for j in range(setup.robot.n_joints)))
for name, row in table.items():
    print(f"{name:<10}" + "".join(f"{x:10.2f}" for x in row) + "   this run (%)")
    if name in PAPER_TABLE5:
        print(f"{'':<10}" + "".join(f"{x:10.2f}" for x in PAPER_TABLE5[name]) + "   the paper (%)")
for name, r in study.results.items():
    print(name, "diverged at t = %.3f s" % r.t[-1] if r.diverged else "ran the whole 16 s")

# %%
# Figure 5 of the paper, for this run: the tracking errors of every controller.
study.plot("errors")
