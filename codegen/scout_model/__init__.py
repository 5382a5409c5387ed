"""scout_model: robot description -> symbolic and numeric model -> SDC -> SDRE laws, IK,
trajectories, cooperative load distribution and the ideal-torque simulation."""
from .laws import make_law, psa_law
from .model import Robot, load_robot
from .payload import Payload
from .riccati import exact_sdre_gain
from .robot import RobotDescriptionError, load_spec
from .sdc import sdc

__all__ = ["Payload", "Robot", "RobotDescriptionError", "exact_sdre_gain", "load_robot", "load_spec",
           "make_law", "psa_law", "sdc"]
