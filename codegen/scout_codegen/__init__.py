"""scout_codegen: robot description -> symbolic model -> SDC -> SDRE laws -> C and Python."""
from .laws import make_law, psa_law
from .model import Robot, load_robot
from .riccati import exact_sdre_gain
from .robot import RobotDescriptionError, load_spec
from .sdc import sdc

__all__ = ["Robot", "RobotDescriptionError", "exact_sdre_gain", "load_robot", "load_spec",
           "make_law", "psa_law", "sdc"]
