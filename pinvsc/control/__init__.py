"""Controllers: each law in its own class and file (see :mod:`.base` for the interface).

All act on motor-shaft errors (eqs. 1-2 of the paper), ``e = theta_r -
theta`` and ``ed = thetad_r - thetad`` with ``theta = N q`` [motor rad], as
measured by the sensor, and output the armature voltage [V], clipped to the
drive's ``U_max``. Gains are scalars (the same in every loop), per-joint
vectors ``(n,)``, or a batch of K gain sets ``(K, n)`` (``(K, 1)`` for K
shared gain sets): a batched controller makes :func:`pinvsc.simulate` run K
arms in lock-step.

Sensors follow the same contract (:mod:`.sensor_base`: ``SensorModel``, the
``SENSORS`` registry); :class:`Sensor` (:mod:`.sensors`) is the encoder.
"""

from pinvsc.control.base import Controller, as_gain, expand_gain
from pinvsc.control.pd import PD
from pinvsc.control.super_twisting import SuperTwisting
from pinvsc.control.vsc import PAPER_DELTA, PAPER_GAMMA, PAPER_K_SIGMA, PAPER_LAMBDA, SWITCHES, VSC, paper_vsc
from pinvsc.control.registry import CONTROLLERS, known_types, lookup, register
from pinvsc.control.sensor_base import SENSORS, SensorModel, sensor_from_description
from pinvsc.control.sensors import Sensor  # registers the "encoder"

register(VSC, "vsc")  # the scenario's [controller] type names of the built-ins
register(PD, "pd")
register(SuperTwisting, "super-twisting")
SCENARIO_NAMES = CONTROLLERS.scenario_names()  # a live view of the registry: name -> class


def from_description(d: dict, plugins=None):
    """The controller a :meth:`Controller.describe` dict (a TuningResult's ``controller``) describes.

    The class is found by its ``class`` entry (``"module:QualName"``: registered, or, only from the
    code ``plugins`` opts into (:func:`pinvsc.optin.opt_in`: ``.py`` files, folders, module names),
    imported or loaded from the ``source`` file), else by ``type`` (a registered class name, as in
    descriptions written before ``class`` existed). A description never loads code by its own word.
    """
    import numpy as np

    return CONTROLLERS.from_description(d, lambda v: np.asarray(v, dtype=float) if isinstance(v, list) else v,
                                        plugins=plugins)


__all__ = ["CONTROLLERS", "Controller", "PD", "from_description", "PAPER_DELTA", "PAPER_GAMMA", "PAPER_K_SIGMA",
           "PAPER_LAMBDA", "SENSORS", "SWITCHES", "Sensor", "SensorModel", "SuperTwisting", "VSC", "as_gain",
           "expand_gain", "known_types", "lookup", "paper_vsc", "register", "sensor_from_description"]
