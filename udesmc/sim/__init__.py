"""Nonlinear time-domain verification: the paper's simulation study on the full free-floating model.

:mod:`~udesmc.sim.scenario` turns a scenario file into a run set-up,
:mod:`~udesmc.sim.engine` runs the sampled (:mod:`~udesmc.sim.sampled`) or continuous
(:mod:`~udesmc.sim.continuous_run`) closed loop, both from the loops' one definition (:mod:`~udesmc.sim.loop`),
:mod:`~udesmc.sim.results` holds the runs with their figures and
:mod:`~udesmc.sim.metrics` the measures of Table 5.
"""

from .engine import CONTROLLER_NAMES, closed_loop_rhs, paper_controllers, run, run_continuous
from .results import Study, TrackingResult
from .scenario import ScenarioSetup, prepare, true_plant

__all__ = ["CONTROLLER_NAMES", "closed_loop_rhs", "paper_controllers", "run", "run_continuous", "Study",
           "TrackingResult", "ScenarioSetup", "prepare", "true_plant"]
