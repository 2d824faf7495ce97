"""Per-joint linear analysis, Eq. (26)-(39): models, UDE filter, gain design, the error system, robustness."""

from .error_system import (Eq39Verification, JointVerification, implemented_error_matrix, implemented_matrix,
                           implemented_system, loop_from_blocks, predicted_spectrum, printed_matrix, printed_system,
                           verify_eq39)
from .joint import LoopParameters, controller_system, equivalent_ude, plant_system

__all__ = ["LoopParameters", "plant_system", "controller_system", "equivalent_ude", "printed_matrix",
           "printed_system", "implemented_matrix", "implemented_error_matrix", "implemented_system",
           "loop_from_blocks", "predicted_spectrum", "verify_eq39", "Eq39Verification", "JointVerification"]
