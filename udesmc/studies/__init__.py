"""Studies that combine the layers below: the paper's study, the stability study, the sound designs
beyond the paper and the torque-limit bound.

Each study computes typed results from the model, the controller blocks, the linear analysis and
the simulation; the report renders them. Modules: :mod:`~udesmc.studies.paper` (Table 5 and the
linear-against-nonlinear comparison), :mod:`~udesmc.studies.stability` (Eq. 39, the mismatch and
sampling analysis, the coupled loop), :mod:`~udesmc.studies.sound` (designs from the linear tools,
run on the scenario), :mod:`~udesmc.studies.bound` (what no controller with |tau| <= limit can beat).
"""
