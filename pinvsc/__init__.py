"""pinvsc: tune variable-structure controllers of electrically driven robot arms.

Pinocchio computes the rigid-body dynamics; pinvsc adds DC drives, joint
friction, tool-space references, sliding-mode controllers, batched
simulation, integral criteria, motor energy and gain optimisation.
"""

from .drives import DCMotor, Friction
from .errors import PinvscError
from .robot import Robot, load_paper_arm, paper_arm_urdf

__all__ = ["DCMotor", "Friction", "PinvscError", "Robot", "load_paper_arm", "paper_arm_urdf"]
__version__ = "0.1.0"
