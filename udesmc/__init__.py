"""udesmc: the composite hierarchical controller (UDE inner loop, chattering-eliminating
SMC outer loop, robust velocity observer) for multi-arm free-floating space manipulators.

Layers, bottom up: :mod:`udesmc.config` (TOML -> dataclasses), :mod:`udesmc.model`
(sympy-derived dynamics, Eq. 1-10), :mod:`udesmc.control` (UDE, SMC, observer,
Eq. 11-29), :mod:`udesmc.linear` (per-joint analysis, Eq. 26-39),
:mod:`udesmc.sim` (nonlinear closed loop), :mod:`udesmc.report`, :mod:`udesmc.cli`.
"""

__version__ = "0.1.0"

from .errors import ConfigError, DesignError, SimulationDiverged, UdesmcError, VerificationFailed
from . import model

__all__ = ["__version__", "UdesmcError", "ConfigError", "DesignError", "SimulationDiverged",
           "VerificationFailed"]
