"""The robot model (calib/robot.yaml) and its kinematics over the native core."""

from .model import JointSpec, RobotModel, read_robot_model
from .robot import Robot, load_robot

__all__ = ["JointSpec", "Robot", "RobotModel", "load_robot", "read_robot_model"]
