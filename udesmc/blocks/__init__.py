"""The paper's Figure 2 as python-control blocks: each block a ``control.NonlinearIOSystem`` with
named signals, built from the definitions the simulation engine runs, joined by ``control.interconnect``.

Importing this package imports python-control.
"""

from .loop import (ESTIMATORS, Connection, DiagramLayout, closed_loop, connection_rows, diagram_layout,
                   diagram_plot, equilibrium_state, loop_setup, make_design, pick_design, plot_diagram)
from .systems import (LAW_PARAMS, actuator_block, coordinate_names, estimator_block, law_block, observer_block,
                      plant_block, reference_block, torque_block, ude_block, vector)

__all__ = ["closed_loop", "loop_setup", "make_design", "pick_design", "connection_rows", "Connection", "diagram_plot",
           "diagram_layout", "DiagramLayout", "equilibrium_state", "ESTIMATORS", "plant_block", "actuator_block", "law_block", "torque_block",
           "observer_block", "ude_block", "estimator_block", "reference_block", "vector", "coordinate_names",
           "LAW_PARAMS"]
