"""The four laws and their gain conditions: numpy/scipy only, no ROS.

Installed as ``planar_arm_sim.controllers``.
"""

from planar_arm_sim.controllers.conditions import (  # noqa: F401
    find_equilibria, GainError, validate, ValidationResult)
from planar_arm_sim.controllers.laws import ControlLaw, LAW_NAMES, LawError  # noqa: F401
