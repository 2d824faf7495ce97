"""Controller blocks, Eq. (11)-(30): UDE, chattering-eliminating SMC, robust velocity
observer, the observer + UDE estimator, and the paper's three controllers.

Importing this package does not import python-control (its import takes seconds);
only the methods that return ``control`` objects import it.
"""

from .controllers import PDUDE, SMC, SMCUDE, Controller
from .estimator import DiscreteEstimator, Estimator, estimator_matrices, zoh
from .observer import observer_gain, observer_matrices, plant_matrices
from .smc import sliding_surface, smc_feedback, switching_gain
from .ude import ude_estimate, ude_matrices

__all__ = ["Controller", "SMC", "PDUDE", "SMCUDE", "Estimator", "DiscreteEstimator", "estimator_matrices", "zoh",
           "observer_gain", "observer_matrices", "plant_matrices", "sliding_surface", "smc_feedback",
           "switching_gain", "ude_estimate", "ude_matrices"]
