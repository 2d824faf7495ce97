"""udesmc: the composite hierarchical controller (UDE inner loop, chattering-eliminating
SMC outer loop, robust velocity observer) for multi-arm free-floating space manipulators.

Layers, bottom up (imports only point down; ``tests/test_layers.py`` checks it):
:mod:`udesmc.errors` and :mod:`udesmc.util`; :mod:`udesmc.config` (TOML -> dataclasses,
references); :mod:`udesmc.model` (sympy-derived dynamics, Eq. 1-10); :mod:`udesmc.control`
(UDE, SMC, observer, Eq. 11-29); :mod:`udesmc.linear` (per-joint analysis, Eq. 26-39) and
:mod:`udesmc.sim` (nonlinear closed loop) side by side; :mod:`udesmc.blocks` (the loop as
python-control blocks); :mod:`udesmc.studies` (what combines them); :mod:`udesmc.report`;
:mod:`udesmc.cli`. The subpackages are imported on first use (``udesmc.linear`` works after
``import udesmc``).
"""

from __future__ import annotations

import importlib

from ._version import __version__
from .errors import ConfigError, DesignError, SimulationDiverged, UdesmcError, VerificationFailed
from . import model

#: Subpackages importable as attributes of ``udesmc``, loaded when first used.
SUBPACKAGES = ("config", "model", "control", "linear", "sim", "blocks", "studies", "report", "util")

__all__ = ["__version__", "UdesmcError", "ConfigError", "DesignError", "SimulationDiverged",
           "VerificationFailed", *SUBPACKAGES]


def __getattr__(name: str):
    if name in SUBPACKAGES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(SUBPACKAGES))
