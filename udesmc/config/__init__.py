"""Configuration: TOML files -> validated frozen dataclasses (robot, gains, scenario)."""

from ._reader import data_path
from .gains import Gains, PDUDEGains, SMCGains, SMCUDEGains, load_gains
from .robot import Arm, Base, Link, RobotParams, load_robot
from .scenario import Scenario, load_scenario

__all__ = ["data_path", "Arm", "Base", "Link", "RobotParams", "load_robot", "Gains", "SMCUDEGains",
           "SMCGains", "PDUDEGains", "load_gains", "Scenario", "load_scenario"]
