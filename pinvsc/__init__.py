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
import os

# OpenMP's idle threads sleep instead of spinning (docs/simulation.md, "Threads on a busy machine"):
# with GNU OpenMP's default spin, a batch split over 2 threads ran 8x SLOWER than on one thread while
# another process kept the second core busy (7.8 s against 1.0 s, K = 32 UR5 runs); asleep, 0.53 s.
# Read by libgomp when it loads (with Pinocchio or numba's threads): a value the user set is kept.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from pinvsc import errors
from pinvsc.errors import PinvscError

_EXPORTS = {
    "export_html": "viz.animate", "PD": "control", "VSC": "control", "Controller": "control",
    "SuperTwisting": "control", "paper_vsc": "control", "Sensor": "control.sensors",
    "DCMotor": "model.drives", "Friction": "model.drives", "Robot": "model.robot",
    "load_paper_arm": "model.robot", "paper_arm_urdf": "model.loading", "example_robot": "model.loading",
    "Reference": "paths.reference", "line_reference": "paths.reference",
    "paper_reference": "paths.reference", "shortest_duration": "paths.reference", "path_reference": "paths.reference",
    "Line": "paths", "Waypoints": "paths", "Circle": "paths", "Poses": "paths", "JointTrajectory": "paths",
    "SimSettings": "sim.settings", "simulate": "sim.loop", "SimResult": "sim.results",
    "register_criterion": "sim.integrals", "metric_key": "sim.integrals",
    "TuningResult": "tuning.result", "optimize": "tuning.search", "optimize_many": "tuning.parallel",
    "MixedLayout": "tuning.layouts", "dask_executor": "tuning.parallel",
    "Landscape": "analyses.gain_map", "landscape": "analyses.gain_map", "robustness": "analyses.monte_carlo",
    "Perturbations": "analyses.monte_carlo", "pareto": "analyses.tradeoff",
    "Scenario": "scenario.spec", "load_scenario": "scenario.files", "init_scenario": "scenario.starter",
    "run_study": "paper.study",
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
