"""The planar multi-arm free-floating manipulator model (sympy-derived, Eq. 1-10)."""

from .robot import SpaceRobot, load

__all__ = ["SpaceRobot", "load"]
