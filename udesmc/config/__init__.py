"""Configuration: TOML files -> validated frozen dataclasses (robot, gains, scenario, design)."""

from ._reader import check_private_folder, data_path
from .design import Design, Structure, design_to_toml, load_designs
from .gains import Gains, PDUDEGains, SMCGains, SMCUDEGains, load_gains
from .robot import Arm, Base, Link, RobotParams, load_robot
from .scenario import Scenario, load_scenario
from .sensors import SensorProfile, load_sensor_profile

__all__ = ["data_path", "check_private_folder", "Arm", "Base", "Link", "RobotParams", "load_robot", "Gains", "SMCUDEGains",
           "SMCGains", "PDUDEGains", "load_gains", "Scenario", "load_scenario", "Design", "Structure",
           "load_designs", "design_to_toml", "SensorProfile", "load_sensor_profile"]
