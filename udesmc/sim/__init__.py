"""Nonlinear time-domain verification: the paper's simulation study on the full free-floating model.

:mod:`~udesmc.sim.scenario` turns a scenario file into a run set-up,
:mod:`~udesmc.sim.design` runs designs (each its own controller and nominal model; what
``udesmc simulate`` calls), :mod:`~udesmc.sim.engine` runs the sampled (:mod:`~udesmc.sim.sampled`) or continuous
(:mod:`~udesmc.sim.continuous_run`) closed loop, both from the loops' one definition (:mod:`~udesmc.sim.loop`),
:mod:`~udesmc.sim.verdict` judges a run (the one verdict rule),
:mod:`~udesmc.sim.results` holds the runs with their figures and
:mod:`~udesmc.sim.metrics` the measures of Table 5.
"""

from .design import DesignRun, build_controller, design_setup, prepared, run_designs, run_together
from .engine import CONTROLLER_NAMES, closed_loop_rhs, paper_controllers, run, run_continuous
from .metrics import TrackingMetrics, tracking_metrics
from .results import Study, TrackingResult
from .scenario import ScenarioSetup, prepare, true_plant
from .verdict import THRESHOLDS, Verdict, judge, rule_text

__all__ = ["CONTROLLER_NAMES", "closed_loop_rhs", "paper_controllers", "run", "run_continuous", "Study",
           "TrackingResult", "ScenarioSetup", "prepare", "true_plant", "run_designs", "prepared", "run_together", "DesignRun",
           "build_controller",
           "design_setup", "judge", "Verdict", "rule_text", "THRESHOLDS", "TrackingMetrics", "tracking_metrics"]
