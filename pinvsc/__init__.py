"""pinvsc: tune variable-structure controllers of electrically driven robot arms.

Pinocchio computes the rigid-body dynamics; pinvsc adds DC drives, joint
friction, tool-space references, sliding-mode controllers, batched
simulation, integral criteria, motor energy and gain optimisation.
"""

from . import errors
from .animate import export_html
from .controllers import PD, VSC, Controller, SuperTwisting, paper_vsc
from .drives import DCMotor, Friction
from .errors import PinvscError
from .landscape import Landscape, landscape
from .optimize import TuningResult, optimize, optimize_many
from .reference import Reference, line_reference, paper_reference, shortest_duration
from .results import SimResult
from .sensors import Sensor
from .robot import Robot, load_paper_arm, paper_arm_urdf
from .settings import SimSettings
from .simulate import simulate

__all__ = [
    "Controller", "Sensor", "SuperTwisting", "TuningResult",
    "DCMotor", "Friction", "Landscape", "export_html", "landscape", "PD", "PinvscError", "Reference", "Robot", "SimResult",
    "SimSettings", "VSC", "errors", "line_reference", "load_paper_arm", "paper_arm_urdf",
    "optimize", "optimize_many", "paper_reference", "paper_vsc", "shortest_duration", "simulate",
]
__version__ = "0.1.0"
