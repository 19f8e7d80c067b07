"""The integral criteria (eqs. 7-10) and the registry that names them.

A criterion maps an error trace ``err (..., T)`` over the recorded instants
``t (T,)`` to one number per trace. :data:`CRITERIA` holds the registered
names; :func:`SimResult.metrics_arrays` computes every registered criterion
of the tool-space error e_w (key ``NAME``) and of each motor error e_i (key
``NAME_joint``), so a criterion added with :func:`register_criterion` is
at once available to :func:`pinvsc.optimize` and :func:`pinvsc.landscape`.
The paper's study pins its own four (:data:`PAPER_CRITERIA`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .errors import ChoiceError, ParameterError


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
