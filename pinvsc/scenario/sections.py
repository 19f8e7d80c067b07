"""Reading the scenario sections that become the API's own objects: ``[controller]``, ``[simulation]``,
``[sensor]`` and ``[optimize]``, each value checked where it is read."""

from __future__ import annotations

import numpy as np

from pinvsc.errors import PinvscError, ScenarioError
from pinvsc.scenario.schema import OptimizeSpec, ScenarioFile, choice, number, plugin_class, vector

# [simulation] key -> (a whole number, > 0)
SIMULATION_KEYS = {"sample_period": (False, True), "substeps": (True, True), "delay": (True, False),
                   "horizon": (False, True), "dynamics_every": (True, True), "pose_length": (False, True),
                   "chattering_band": (False, False)}


def controller_class(sc: ScenarioFile, kind):
    """The class ``[controller] type`` names, through ``CONTROLLERS``: a registered name (``vsc``, ``pd``,
    ``super-twisting``, a class name), ``"file.py:ClassName"`` (relative to the scenario's folder) or
    ``"module:ClassName"`` (an importable module)."""
    from pinvsc.control import CONTROLLERS

    return plugin_class(sc, CONTROLLERS, "controller", "type", kind)


def controller_value(sc: ScenarioFile, cls, key: str, value):
    """One ``[controller]`` value for ``cls``: the VSC's switch, a parameter (number or per-joint list), or
    another field of a user class (as written: the class checks it)."""
    from pinvsc.control import VSC

    if key == "switch" and issubclass(cls, VSC):
        return choice(sc, "controller", key, value, ("sat", "sign"))
    if key not in cls.params:
        return value
    if isinstance(value, list):
        return np.array(vector(sc, "controller", key, value))
    return number(sc, "controller", key, value, positive=False)


def construct(sc: ScenarioFile, section: str, cls, kwargs: dict):
    """``cls(**kwargs)``, its refusal a :class:`ScenarioError` naming the file's ``[section]``."""
    try:
        return cls(**kwargs)
    except PinvscError as exc:
        raise ScenarioError(f"{sc.where(section)}: {exc}", file=str(sc.source), section=section) from exc
    except TypeError as exc:
        raise ScenarioError(f"{sc.where(section)}: {cls.__name__} cannot be built: {exc}",
                            file=str(sc.source), section=section) from exc


def field_names(cls) -> list[str]:
    """A controller class's parameters and its other fields (the VSC's ``switch``)."""
    from dataclasses import fields, is_dataclass

    extra = [f.name for f in fields(cls) if f.name not in cls.params] if is_dataclass(cls) else []
    return list(cls.params) + extra


def other_laws_keys(sc: ScenarioFile, section: str, cls, keys) -> list[str]:
    """The ``keys`` that ``cls`` lacks but another built-in law has (the previous law's values, left
    when only ``[controller] type`` was changed): returned to be skipped, with a warning naming them."""
    import warnings

    from pinvsc.control import CONTROLLERS
    from pinvsc.errors import ParameterWarning

    theirs = {k for other in CONTROLLERS.scenario_names().values() if other is not cls for k in field_names(other)}
    skipped = [k for k in keys if k not in field_names(cls) and k in theirs]
    if skipped:
        tune = ", ".join(cls.tuned_by_default())
        warnings.warn(f"{sc.where(section)}: {', '.join(skipped)} ignored: {cls.__name__} has no such parameter "
                      f"(the values of another law, left when [controller] type was changed; {cls.__name__} tunes "
                      f"{tune} by default, within its class's bounds where [optimize] bounds gives none)",
                      ParameterWarning, stacklevel=2)
    return skipped


def controller_spec(sc: ScenarioFile):
    """The controller of ``[controller]`` (``type`` and its parameters), built and checked; the keys of
    another built-in law (``gamma`` after ``type = "super-twisting"``) are skipped with a warning."""
    spec = sc.section("controller")
    cls = controller_class(sc, spec.pop("type", "vsc"))
    valid = field_names(cls)
    skipped = other_laws_keys(sc, "controller", cls, list(spec))
    kwargs = {}
    for key, value in spec.items():
        if key in skipped:
            continue
        if key not in valid:
            raise ScenarioError(f"{sc.where('controller', key)}: not a parameter of {cls.__name__}; "
                                f"valid: {', '.join(valid)}", file=str(sc.source), section='controller', key=key)
        kwargs[key] = controller_value(sc, cls, key, value)
    return construct(sc, "controller", cls, kwargs)


def simulation_spec(sc: ScenarioFile) -> dict:
    """``[simulation]``: the :class:`~pinvsc.SimSettings` fields the file sets (over the arm's own),
    each checked by SimSettings' own ranges."""
    from pinvsc.sim.settings import SimSettings

    spec = sc.section("simulation")
    out = {}
    for key, (integer, positive) in SIMULATION_KEYS.items():
        if key in spec:
            out[key] = number(sc, "simulation", key, spec[key], positive=positive, integer=integer)
    if "feedforward" in spec:
        from pinvsc.sim.settings import FEEDFORWARDS

        out["feedforward"] = choice(sc, "simulation", "feedforward", spec["feedforward"], FEEDFORWARDS)
    for key, value in out.items():
        try:
            SimSettings(**{key: value})
        except PinvscError as exc:
            raise ScenarioError(f"{sc.where('simulation', key)} = {spec[key]!r}: {exc}",
                                file=str(sc.source), section='simulation', key=key) from exc
    return out


def sensor_class(sc: ScenarioFile, kind):
    """The class ``[sensor] type`` names, through ``SENSORS``: a registered name (``"encoder"``, a class
    name, ``"module:ClassName"``) or ``"file.py:ClassName"`` (relative to the scenario's folder)."""
    from pinvsc.control import SENSORS

    return plugin_class(sc, SENSORS, "sensor", "type", kind)


def sensor_value(sc: ScenarioFile, cls, key: str, value):
    """One ``[sensor]`` value: the encoder's fields checked as numbers (``velocity`` by the encoder), another
    class's as written (the class checks it)."""
    from pinvsc.control.sensors import Sensor

    if not issubclass(cls, Sensor) or key == "velocity":
        return value
    if key in ("counts_per_rev", "seed"):
        return number(sc, "sensor", key, value, positive=key == "counts_per_rev", integer=True)
    return number(sc, "sensor", key, value, positive=key == "cutoff_hz")


def sensor_spec(sc: ScenarioFile):
    """``[sensor]``: the sensor ``type`` names (default the encoder, :class:`~pinvsc.Sensor`) of its fields
    (None without the section: the perfect sensor)."""
    if "sensor" not in sc.data:
        return None
    from dataclasses import fields, is_dataclass

    spec = sc.section("sensor")
    cls = sensor_class(sc, spec.pop("type", "encoder"))
    valid = [f.name for f in fields(cls)] if is_dataclass(cls) else []
    kwargs = {}
    for key, value in spec.items():
        if key not in valid:
            raise ScenarioError(f"{sc.where('sensor', key)}: unknown key; valid: {', '.join(valid + ['type'])}",
                                file=str(sc.source), section='sensor', key=key)
        kwargs[key] = sensor_value(sc, cls, key, value)
    return construct(sc, "sensor", cls, kwargs)


def optimize_spec(sc: ScenarioFile, controller=None) -> OptimizeSpec:
    """``[optimize]``: the keyword arguments of :func:`pinvsc.optimize` it sets, checked (``maxiter``,
    ``seed``, ``basin_check``, ``start_scan``, ``popsize`` in ``options``, ``demand_mm`` as the ``ew_max_mm``
    constraint). ``controller``: the scenario's; ``bounds`` of another built-in law's parameters are
    skipped with a warning (a scenario whose ``[controller] type`` alone was changed)."""
    from pinvsc.sim.integrals import criteria
    from pinvsc.tuning.search import LAYOUTS, METHODS, SPACES

    spec = sc.section("optimize")
    out = {}
    for key, valid in (("criterion", criteria()), ("space", SPACES), ("layout", LAYOUTS), ("method", METHODS)):
        if key in spec:
            out[key] = choice(sc, "optimize", key, spec[key], valid)
    options = {key: number(sc, "optimize", key, spec[key], positive=key in ("maxiter", "popsize"), integer=True)
               for key in ("maxiter", "seed", "basin_check", "start_scan", "popsize") if key in spec}
    if options:  # the solver's knobs: optimize(options=...), checked as optimize checks them (seed >= 0 ...)
        from pinvsc.tuning.arguments import solver_options

        try:
            solver_options(out.get("method", "nelder-mead"), options)
        except PinvscError as exc:
            raise ScenarioError(f"{sc.where('optimize')}: {exc}", file=str(sc.source), section='optimize') from exc
        out["options"] = options
    for key in ("bounds", "constraints"):
        if key in spec and not isinstance(spec[key], dict):
            raise ScenarioError(f"{sc.where('optimize', key)} must be a table, e.g. {key} = "
                                + ("{ lam = [1, 200] }" if key == "bounds" else "{ effort_ratio_max = 1.0 }"),
                                file=str(sc.source), section='optimize', key=key)
    if "bounds" in spec:
        skipped = other_laws_keys(sc, "optimize", type(controller), spec["bounds"]) if controller is not None else []
        out["bounds"] = {k: tuple(vector(sc, "optimize", f"bounds.{k}", v, 2)) for k, v in spec["bounds"].items()
                         if k not in skipped}
    out.update(constraints_spec(sc, spec))
    if "default_constraints" in spec:
        if not isinstance(spec["default_constraints"], bool):
            raise ScenarioError(f"{sc.where('optimize', 'default_constraints')} = {spec['default_constraints']!r} "
                                "must be true or false",
                                file=str(sc.source), section='optimize', key='default_constraints')
        out["default_constraints"] = spec["default_constraints"]
    if "tune" in spec:
        if not isinstance(spec["tune"], list) or not all(isinstance(t, str) for t in spec["tune"]):
            raise ScenarioError(f"{sc.where('optimize', 'tune')} must be a list of parameter names",
                                file=str(sc.source), section='optimize', key='tune')
        out["tune"] = list(spec["tune"])
    demand = out.get("constraints", {}).get("ew_max_mm") if "demand_mm" in spec else None
    return OptimizeSpec(out, demand)


def constraints_spec(sc: ScenarioFile, spec: dict) -> dict:
    """``[optimize] constraints`` (``metric = limit`` or ``false``: that default off) and ``demand_mm``."""
    from pinvsc.sim.integrals import criteria
    from pinvsc.tuning.objective import CONSTRAINABLE

    cons = {}
    for key, value in spec.get("constraints", {}).items():
        if key not in CONSTRAINABLE + criteria():
            raise ScenarioError(f"{sc.where('optimize', f'constraints.{key}')}: unknown metric; valid: "
                                f"{', '.join(CONSTRAINABLE + criteria())}",
                                file=str(sc.source), section='optimize', key=f'constraints.{key}')
        cons[key] = None if value is False else number(sc, "optimize", f"constraints.{key}", value)
    if "demand_mm" in spec:
        cons["ew_max_mm"] = number(sc, "optimize", "demand_mm", spec["demand_mm"])
    return {"constraints": cons} if cons else {}
