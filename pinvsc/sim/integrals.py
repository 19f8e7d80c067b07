"""The integral criteria (eqs. 7-10) and the registry that names them.

A criterion maps an error trace ``err (..., T)`` over the recorded instants
``t (T,)`` to one number per trace. :data:`CRITERIA` holds the registered
names; :func:`SimResult.metrics_arrays` computes every registered criterion
of the tool-space error e_w (key ``NAME``), of each motor error e_i (key
``NAME_joint``), of the tool orientation error e_r (key ``NAME_rot``) and
of the pose error e_p = sqrt(e_w^2 + (L e_r)^2) (key ``NAME_pose``), so a
criterion added with :func:`register_criterion` is at once available to
:func:`pinvsc.optimize` and :func:`pinvsc.landscape`. The paper's study pins
its own four (:data:`PAPER_CRITERIA`).

The *spaces* a search scores in (:data:`SPACES`) name which of those keys a
criterion's cost reads: :func:`metric_key` is the one place that maps a
criterion and a space to its key, and :func:`space_cost` the one place that
turns a run's metrics into the cost (the joint space sums over the scored
loops), so that a new space is one entry of :data:`SPACE_KEYS`.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np

from pinvsc.errors import ChoiceError, ParameterError


def _iae(err, t):
    return np.trapezoid(np.abs(err), t, axis=-1)


def _ise(err, t):
    return np.trapezoid(err * err, t, axis=-1)


def _itae(err, t):
    return np.trapezoid(t * np.abs(err), t, axis=-1)


def _itse(err, t):
    return np.trapezoid(t * err * err, t, axis=-1)


_REGISTRY: dict[str, Callable] = {"IAE": _iae, "ISE": _ise, "ITAE": _itae, "ITSE": _itse}
PAPER_CRITERIA = ("IAE", "ISE", "ITAE", "ITSE")
# The paper's four (the name older code imports); criteria() lists every registered one.
CRITERIA = PAPER_CRITERIA


# space -> the suffix of its criteria's keys in SimResult.metrics_arrays:
# tool: e_w [m]; joint: each motor error e_i [motor rad], one value per joint (a search sums
# its scored loops); pose: e_p = sqrt(e_w^2 + (L e_r)^2) [m], L = SimSettings.pose_length.
SPACE_KEYS = {"tool": "", "joint": "_joint", "pose": "_pose"}
SPACES = tuple(SPACE_KEYS)
# Spaces whose criteria hold one value per joint (the rest: one value per run).
PER_JOINT_SPACES = ("joint",)
# The suffix of the criteria of the orientation error e_r alone [rad ...]: reported, not a space.
ROTATION_KEY = "_rot"


def metric_key(name: str, space: str) -> str:
    """The key of criterion ``name`` in ``space`` among the metrics (``ITAE``, ``ITAE_joint``, ``ITAE_pose``)."""
    if not isinstance(space, str) or space not in SPACE_KEYS:
        raise ChoiceError("space", space, SPACES)
    return name + SPACE_KEYS[space]


def space_cost(metrics: dict, name: str, space: str, loops=None):
    """The cost of criterion ``name`` in ``space`` of runs' ``metrics`` (``metrics_arrays``: ``(K,)``;
    ``metrics``: a number): the joint space sums ``loops`` (default: every loop)."""
    value = np.asarray(metrics[metric_key(name, space)], dtype=float)
    if space not in PER_JOINT_SPACES:
        return value
    return (value if loops is None else value[..., list(loops)]).sum(axis=-1)


def criterion(err: np.ndarray, t: np.ndarray, name: str) -> np.ndarray:
    """Integral criterion ``name`` of ``err`` (``(..., T)``) over ``t`` (``(T,)``).

    IAE = int |e| dt, ISE = int e^2 dt, ITAE = int t |e| dt, ITSE = int t e^2 dt,
    by the trapezoidal rule over the recorded instants.
    """
    if name not in _REGISTRY:
        raise ChoiceError("criterion", name, tuple(_REGISTRY))
    return _REGISTRY[name](err, t)


def criteria() -> tuple[str, ...]:
    """The names of every registered criterion."""
    return tuple(_REGISTRY)


def register_criterion(name: str, fn: Callable) -> None:
    """Add a criterion ``fn(err (..., T), t (T,)) -> (...)``; its name must be new."""
    if not isinstance(name, str) or not name.isidentifier():
        raise ParameterError(f"criterion name {name!r} must be an identifier")
    if name in _REGISTRY:
        raise ParameterError(f"criterion {name!r} is already registered; registered: {', '.join(_REGISTRY)}")
    if not callable(fn):
        raise ParameterError(f"criterion {name!r}: {fn!r} is not callable")
    _REGISTRY[name] = fn


def unregister_criterion(name: str) -> None:
    """Remove a criterion added by :func:`register_criterion` (the paper's four stay)."""
    if name in PAPER_CRITERIA:
        raise ParameterError(f"criterion {name!r} is one of the paper's and cannot be removed")
    _REGISTRY.pop(name, None)


def _importable(fn) -> bool:
    """Does ``fn`` pickle by reference: found again as ``module.qualname`` by a fresh process?"""
    import importlib
    import pickle

    module, qualname = getattr(fn, "__module__", None), getattr(fn, "__qualname__", "")
    if not module or "<" in qualname:  # a lambda or a function defined inside another
        return False
    if module == "__main__" and not getattr(sys.modules.get("__main__"), "__file__", None):
        return False  # an interactive session's: a spawned worker cannot import it
    try:
        obj = sys.modules.get(module) or importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
        pickle.dumps(fn)
    except Exception:  # noqa: BLE001 (not importable, not found, or not picklable)
        return False
    return obj is fn


def _resolve(ref: str):
    import importlib

    module, qualname = ref.split(":")
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def portable_criteria() -> tuple[tuple[str, object], ...]:
    """The criteria registered beyond the paper's four, as ``(name, reference)`` pairs a worker can load.

    The reference is ``"module:qualname"`` (the worker imports the module;
    one that fails there is a :class:`ParameterError` of the task, naming
    it, not a worker that cannot read its task), or for a script's
    ``__main__`` the function itself (a spawned worker re-imports the script;
    Dask pickles it by value). :func:`pinvsc.optimize_many` sends them with
    each task and the worker registers them (:func:`install_criteria`)
    before it runs, so a worker computes the same metrics as this process.

    Raises:
        ParameterError: a criterion is not a module-level function of an
            importable module (a lambda, a nested function, one typed into an
            interactive session): a worker could not load it.
    """
    out = []
    for name, fn in _REGISTRY.items():
        if name in PAPER_CRITERIA:
            continue
        if not _importable(fn):
            raise ParameterError(
                f"criterion {name!r} ({fn!r}) cannot be sent to worker processes: it must be a "
                "module-level function in an importable module (def it at the top level of a .py file "
                "on the workers' sys.path / PYTHONPATH, not a lambda or a nested function)")
        out.append((name, fn if fn.__module__ == "__main__" else f"{fn.__module__}:{fn.__qualname__}"))
    return tuple(out)


def install_criteria(pairs) -> None:
    """Register the ``(name, reference)`` pairs of :func:`portable_criteria` here (a worker),
    replacing a registration of the same name by another function; the paper's four are left alone.

    A reference is a function or ``"module:qualname"``.

    Raises:
        ParameterError: a module cannot be imported here, or lacks the function.
    """
    for name, ref in pairs:
        if name in PAPER_CRITERIA:
            continue
        if isinstance(ref, str):
            try:
                fn = _resolve(ref)
            except Exception as e:  # noqa: BLE001 (any failure of the user's module)
                raise ParameterError(
                    f"criterion {name!r}: cannot load {ref} in this worker ({type(e).__name__}: {e}); install "
                    "its module on the workers or put its folder on their PYTHONPATH") from e
        else:
            fn = ref
        if _REGISTRY.get(name) is not fn:
            _REGISTRY[name] = fn
