"""The arguments of :func:`pinvsc.optimize`: checked where they enter, the solver knobs of
``options=``, the controller to tune, and where the keywords of the old signature went."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from pinvsc import checks
from pinvsc.checks import callable_or_none, flag, real, whole
from pinvsc.control import VSC, Controller
from pinvsc.control.sensor_base import check_sensor
from pinvsc.errors import ChoiceError, OptimizationError, ParameterError
from pinvsc.model.robot import Robot
from pinvsc.paths.reference import Reference
from pinvsc.sim.settings import SimSettings, refuse_keywords

# Typo guards of pinvsc.optimize: beyond these a search would run for days.
MAX_ITER = 100_000
MAX_POPSIZE = 1_000
# The keys of ``options=`` for the built-in methods, with their defaults: the solver's knobs
# (maxiter None: the method's default budget) and the search's (basin_check None: 32 for
# Nelder-Mead, 0 otherwise; progress None: a bar when stderr is a terminal).
OPTION_DEFAULTS = {"maxiter": None, "popsize": 10, "xatol": 1e-3, "fatol": 1e-4, "seed": None,
                   "basin_check": None, "start_scan": None, "warm_start": True, "callback": None, "progress": None}
# The keys optimize itself reads, never passed on to a method of the caller's own.
SEARCH_KEYS = ("basin_check", "start_scan", "warm_start", "callback", "progress")


def _moved_to(key: str) -> str | None:
    """Where a keyword of the old signature of :func:`pinvsc.optimize` went, or None."""
    if key == "switch":
        return "switch= moved: give controller=VSC(switch='sign') (default VSC(switch='sat'))"
    if key in ("k_sigma", "delta"):
        return f"{key}= moved: give controller=VSC({key}=...)"
    if key in ("lam0", "gamma0"):
        return f"{key}= moved: give controller=VSC({key[:-1]}=...) or the start x0=[...]"
    if key in OPTION_DEFAULTS:
        return f"{key}= moved into options={{{key!r}: ...}}"
    if key in ("ew_max_limit", "chattering_limit"):
        metric = "ew_max_mm" if key == "ew_max_limit" else "chattering_max_hz"
        return f"{key}= moved into constraints={{{metric!r}: ...}}"
    if key in ("tool_loops", "joint_loops", "joint_gains"):
        return f"{key}= moved: give layout=pinvsc.MixedLayout({key}=...)"
    return None


def refuse_moved(where: str, given: Mapping, valid: Iterable[str]) -> None:
    """Refuse the keywords ``given`` that ``where`` does not take, saying where a moved one goes now
    (a simulation setting: :func:`pinvsc.sim.settings.refuse_keywords`'s message, as for every function
    that takes ``settings=``)."""
    for key in given:
        moved = _moved_to(key)
        if moved is not None:
            raise ParameterError(f"{where}: {moved}")
    refuse_keywords(where, given, tuple(valid))


def solver_options(method, options) -> tuple[dict, dict | None]:
    """The knobs of ``options=`` over :data:`OPTION_DEFAULTS`, checked, and the options a
    callable ``method`` receives (every key but :data:`SEARCH_KEYS`; None for a built-in method)."""
    if options is None:
        options = {}
    if not isinstance(options, Mapping):
        raise ParameterError(f"options={options!r} must be a dict of solver knobs, e.g. {{'xatol': 1e-4}}, "
                             f"got {type(options).__name__}")
    own = callable(method)
    for key in options:
        if not isinstance(key, str):
            raise ParameterError(f"options: key {key!r} must be a string")
        if not own and key not in OPTION_DEFAULTS:
            raise ParameterError(f"options: unknown key {key!r}; method {method!r} takes "
                                 + ", ".join(repr(k) for k in OPTION_DEFAULTS))
    knobs = {**OPTION_DEFAULTS, **{k: v for k, v in options.items() if k in OPTION_DEFAULTS}}
    checks.seed("options['seed']", knobs["seed"])
    whole("options['maxiter']", knobs["maxiter"], 1, MAX_ITER, allow_none=True)
    whole("options['popsize']", knobs["popsize"], 1, MAX_POPSIZE)
    whole("options['basin_check']", knobs["basin_check"], 0, MAX_ITER, allow_none=True)
    whole("options['start_scan']", knobs["start_scan"], 0, MAX_ITER, allow_none=True)
    real("options['xatol']", knobs["xatol"], 0.0)
    real("options['fatol']", knobs["fatol"], 0.0)
    flag("options['progress']", knobs["progress"], allow_none=True)
    flag("options['warm_start']", knobs["warm_start"])
    callable_or_none("options['callback']", knobs["callback"])
    if own and knobs["callback"] is not None:
        raise ParameterError("options['callback'] applies to the built-in methods; a method of your own is its "
                             "own loop (see its cost function)")
    return knobs, ({k: v for k, v in options.items() if k not in SEARCH_KEYS} if own else None)


def check_inputs(arm, ref, tune, bounds, settings, sensor) -> None:
    """Check the arguments of :func:`pinvsc.optimize` not checked where they are used."""
    if not isinstance(arm, Robot):
        raise ParameterError(f"arm must be a pinvsc.Robot (e.g. pinvsc.load_paper_arm()), got {type(arm).__name__}")
    if not isinstance(ref, Reference):
        raise ParameterError(f"ref must be a pinvsc.Reference, got {type(ref).__name__}")
    if settings is not None and not isinstance(settings, SimSettings):
        raise ParameterError(f"settings must be a pinvsc.SimSettings (e.g. dataclasses.replace(arm.sim_settings, "
                             f"sample_period=1e-3)), got {type(settings).__name__}")
    if sensor is not None:
        check_sensor(sensor)
    if tune is not None and (isinstance(tune, (str, bytes)) or not isinstance(tune, Iterable)
                             or not all(isinstance(t, str) for t in tune)):
        raise ParameterError(f"tune={tune!r} must be a sequence of parameter names, e.g. ('lam', 'gamma')")
    if bounds is not None and not isinstance(bounds, Mapping):
        raise OptimizationError(f"bounds={bounds!r} must be a dict {{name: (lo, hi)}}")


def base_controller(controller, tune):
    """The controller whose parameters are tuned (default the paper's ``VSC(switch="sat")``), and the tuned
    names (default the class's :meth:`~pinvsc.control.base.Controller.tuned_by_default`)."""
    if controller is None:
        controller = VSC()
    elif not isinstance(controller, Controller):
        raise ParameterError(f"controller must be a pinvsc controller, got {type(controller).__name__}")
    tune = tuple(tune) if tune is not None else controller.tuned_by_default()
    for name in tune:
        if name not in controller.params:
            raise ChoiceError("tuned parameter", name, controller.params)
    if not tune or len(set(tune)) != len(tune):
        raise ParameterError(f"tune={tune!r} must name distinct parameters of {type(controller).__name__}")
    return controller, tune


def search_bounds(controller, tune, bounds) -> dict:
    """``{name: (lo, hi)}`` of the tuned parameters: the controller class's, updated by ``bounds``, checked."""
    b = {name: controller.bounds.get(name) for name in tune}
    if bounds is not None:
        unknown = set(bounds) - set(tune)
        if unknown:
            raise OptimizationError(f"bounds has unknown keys {sorted(unknown)}; valid keys: "
                                    + ", ".join(repr(t) for t in tune))
        b.update(bounds)
    for name, pair in b.items():
        if pair is None:
            raise OptimizationError(f"no search bounds for {name!r}: give bounds={{{name!r}: (lo, hi)}}")
        b[name] = checks.bound_pair(f"bounds[{name!r}]", pair)
    return b
