"""The planar multi-arm free-floating manipulator model (sympy-derived, Eq. 1-10)."""

from .nominal import NominalModel, nominal_model
from .robot import SpaceRobot, load
from .summary import ModelSummary, summarize

__all__ = ["SpaceRobot", "load", "NominalModel", "nominal_model", "ModelSummary", "summarize"]
