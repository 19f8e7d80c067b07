"""pinvsc: tune variable-structure controllers of electrically driven robot arms.

Pinocchio computes the rigid-body dynamics; pinvsc adds DC drives, joint
friction, tool-space references, sliding-mode controllers, batched
simulation, integral criteria, motor energy and gain optimisation.

The names below are imported on first use (PEP 562), so that ``import
pinvsc.errors`` or the command line's ``--help`` does not pay for Pinocchio,
numba and scipy.
"""

from __future__ import annotations

import importlib
import sys
from types import ModuleType

from . import errors
from .errors import PinvscError

_EXPORTS = {
    "export_html": "animate", "PD": "controllers", "VSC": "controllers", "Controller": "controllers",
    "SuperTwisting": "controllers", "paper_vsc": "controllers", "DCMotor": "drives", "Friction": "drives",
    "Landscape": "landscape", "landscape": "landscape", "TuningResult": "optimize", "optimize": "optimize",
    "optimize_many": "optimize", "Reference": "reference", "line_reference": "reference",
    "paper_reference": "reference", "shortest_duration": "reference", "SimResult": "results",
    "Sensor": "sensors", "Robot": "robot", "load_paper_arm": "robot", "paper_arm_urdf": "robot",
    "SimSettings": "settings", "simulate": "simulate", "Scenario": "scenario",
    "load_scenario": "scenario", "init_scenario": "init_scenario", "robustness": "robustness",
    "Perturbations": "robustness", "pareto": "pareto",
}

__all__ = sorted(["errors", "PinvscError", *_EXPORTS])
__version__ = "0.1.0"


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'pinvsc' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__


class _Package(ModuleType):
    """``pinvsc.simulate`` is the function even once the module ``pinvsc.simulate`` is imported.

    The import system binds each imported submodule on its package
    (``setattr(pinvsc, "simulate", <module>)``); for the functions that share
    a module's name that binding is skipped, so the attribute stays (or
    becomes, through ``__getattr__``) the function.
    """

    def __setattr__(self, name, value):
        if isinstance(value, ModuleType) and _EXPORTS.get(name) == name:
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
