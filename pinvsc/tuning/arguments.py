"""The arguments of :func:`pinvsc.optimize` that are checked where they enter, not where they are used."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from pinvsc.checks import callable_or_none, flag, indices, keywords, real, seed, whole
from pinvsc.errors import OptimizationError, ParameterError
from pinvsc.model.robot import Robot
from pinvsc.paths.reference import Reference

# Typo guards of pinvsc.optimize: beyond these a search would run for days.
MAX_ITER = 100_000
MAX_POPSIZE = 1_000


def optimize_args(arm, ref, a: dict, sim_kwargs: dict, sim_keywords) -> dict:
    """Check the arguments of :func:`pinvsc.optimize` not checked where they are used.

    ``a`` holds them by name; returns those normalised (loop indices as ints).
    """
    keywords("optimize (keywords passed on to simulate)", sim_kwargs, sim_keywords)
    if not isinstance(arm, Robot):
        raise ParameterError(f"arm must be a pinvsc.Robot (e.g. pinvsc.load_paper_arm()), got {type(arm).__name__}")
    if not isinstance(ref, Reference):
        raise ParameterError(f"ref must be a pinvsc.Reference, got {type(ref).__name__}")
    seed("seed", a["seed"])
    whole("maxiter", a["maxiter"], 1, MAX_ITER, allow_none=True)
    whole("popsize", a["popsize"], 1, MAX_POPSIZE)
    whole("basin_check", a["basin_check"], 0, MAX_ITER, allow_none=True)
    real("xatol", a["xatol"], 0.0)
    real("fatol", a["fatol"], 0.0)
    flag("progress", a["progress"], allow_none=True)
    callable_or_none("callback", a["callback"])
    tune = a["tune"]
    if tune is not None and (isinstance(tune, (str, bytes)) or not isinstance(tune, Iterable)
                             or not all(isinstance(t, str) for t in tune)):
        raise ParameterError(f"tune={tune!r} must be a sequence of parameter names, e.g. ('lam', 'gamma')")
    if a["bounds"] is not None and not isinstance(a["bounds"], Mapping):
        raise OptimizationError(f"bounds={a['bounds']!r} must be a dict {{name: (lo, hi)}}")
    n = arm.nv
    gains = a["joint_gains"]
    if gains is not None:
        if not isinstance(gains, Mapping):
            raise OptimizationError(f"joint_gains={gains!r} must be a dict {{loop: (values of tune)}}")
        for loop, values in gains.items():
            whole("joint_gains loop", loop, 0, n - 1, what="a loop index")
            if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
                raise OptimizationError(f"joint_gains[{loop!r}]={values!r} must be a sequence of numbers")
            for v in values:
                real(f"joint_gains[{loop!r}] entry", v, 0.0)
    return {"tool_loops": indices("tool_loops", a["tool_loops"], n),
            "joint_loops": indices("joint_loops", a["joint_loops"], n)}
