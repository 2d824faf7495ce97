"""Per-joint linear analysis, Eq. (26)-(39): models, UDE filter, gain design, the error system, robustness.

python-control is imported only by the functions that return its objects, so the
numerical checks (and ``udesmc verify-eq39``) start fast.

Symbols (paper -> code): b_ii -> ``b``; lambda -> ``lam``; eta_0 -> ``eta0``; D -> ``D``;
t_f -> ``tf``; L = [beta_1, beta_2] -> ``observer_gain`` / ``beta1``, ``beta2``; K_ip = [0, lambda/b]
-> ``controller_gain()``, generalised to [kp/b, kv/b]; e_c, e_o, d_tilde -> states ``e_c1``, ``e_c2``,
``e_o1``, ``e_o2``, ``d_tilde``; G_f -> ``ude_filter``; r = b_true / b_nominal -> ``r``;
H*(q)^-1 of the true robot -> ``input_matrix``; the loop as implemented -> :func:`implemented_loop`
(the one composer of plant, estimator and controller, :mod:`udesmc.linear.loop`); T_s -> ``sample_time``;
beyond the paper, a full H0 (Eq. 9 kept as a matrix) -> ``nominal_matrix``, the loops then see H*^-1 H0
(``effective_input_matrices``); the estimator's hold -> ``hold`` ("zoh" as the paper, "foh").
"""

from .describing import JointDescribingFunction, LimitCyclePrediction, describing_function, harmonic_balance
from .design import (DesignBatch, EstimatorDesign, JointDesign, controller_gain, design_estimator, design_joint,
                     evaluate_designs)
from .error_system import (Eq39Verification, JointVerification, eq39_spectrum, implemented_system, printed_matrix,
                           printed_system, verify_eq39)
from .filter import FilterResponse, estimation_error_filter, filter_response, implemented_filter, ude_filter
from .joint import LoopParameters, controller_system, equivalent_ude, plant_system
from .loop import ImplementedLoop, implemented_loop
from .robustness import (CoupledLoop, InputGainSpread, MismatchSweep, coupled_eigenvalues, coupled_loop,
                         coupled_margins, effective_input_matrices, input_gain_spread, max_stable_sample_time,
                         mismatch_sweep, sampled_r_range, stable_r_range, tracking_error_amplitude)
from .search import ProposedDesign, propose_design

__all__ = ["LoopParameters", "plant_system", "controller_system", "equivalent_ude", "implemented_loop",
           "ImplementedLoop", "printed_matrix", "printed_system", "implemented_system", "eq39_spectrum",
           "verify_eq39", "Eq39Verification", "JointVerification",
           "ude_filter", "estimation_error_filter", "implemented_filter", "filter_response", "FilterResponse",
           "controller_gain", "design_joint", "design_estimator", "evaluate_designs", "JointDesign",
           "EstimatorDesign", "DesignBatch", "stable_r_range", "sampled_r_range", "max_stable_sample_time",
           "mismatch_sweep", "MismatchSweep", "input_gain_spread", "InputGainSpread", "coupled_loop", "CoupledLoop",
           "coupled_eigenvalues", "coupled_margins", "effective_input_matrices",
           "propose_design", "ProposedDesign", "tracking_error_amplitude"]
__all__ += ["describing_function", "harmonic_balance", "JointDescribingFunction", "LimitCyclePrediction"]
