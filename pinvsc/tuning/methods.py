"""The searches :func:`pinvsc.optimize` runs on an :class:`~pinvsc.tuning.objective.Objective`.

:func:`run_search` runs Nelder-Mead, differential evolution (the
:data:`SEARCHES` table) or a search of the caller's own (a callable
``method(cost, x0, bounds, options)``, its ``cost`` being
:func:`population_cost`) from one start within one box.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.optimize import differential_evolution, minimize

from pinvsc.errors import OptimizationError
from pinvsc.tuning.objective import STATUS_BUDGET, STATUS_CONVERGED, STATUS_DIVERGED, Objective, default_budget
from pinvsc.tuning.feasibility import scan_for_start
from pinvsc.tuning.objective import progress_bar

METHODS = ("nelder-mead", "differential-evolution")


def _nelder_mead(obj, x0, bounds, knobs, bar, callback):
    maxiter, xatol, fatol = knobs["maxiter"], knobs["xatol"], knobs["fatol"]
    dim = obj.stage.dim
    maxfev = maxiter if maxiter is not None else default_budget("nelder-mead", dim)

    def f(x):
        val = obj(x[None])[0]
        if bar is not None:
            bar.update(1)
            bar.set_postfix(best=f"{obj.best[0] * obj.scale:.4g}")
        return val

    # initial simplex: 20 % steps along each gain (what fminsearch does with 5 %,
    # wider here because the optima lie far from the start)
    simplex = np.vstack([x0] + [x0 * (1 + 0.2 * np.eye(dim)[i]) for i in range(dim)])
    simplex = np.clip(simplex, bounds[:, 0], bounds[:, 1])
    return minimize(f, x0, method="Nelder-Mead", bounds=bounds, callback=callback,
                    options={"maxfev": maxfev, "xatol": xatol, "fatol": fatol,
                             "initial_simplex": simplex, "adaptive": dim > 2})


def _differential_evolution(obj, x0, bounds, knobs, bar, callback):
    maxiter, popsize, seed, fatol = knobs["maxiter"], knobs["popsize"], knobs["seed"], knobs["fatol"]

    def f(X):  # scipy passes (dim, S)
        return obj(np.asarray(X).T)

    def cb(intermediate_result=None, *args):
        if bar is not None:
            bar.update(1)
            bar.set_postfix(best=f"{obj.best[0] * obj.scale:.4g}")
        return callback(intermediate_result) if callback is not None else False

    return differential_evolution(f, bounds, x0=x0, popsize=popsize,
                                  maxiter=maxiter if maxiter is not None else default_budget("de", 0),
                                  seed=seed, tol=fatol, vectorized=True, updating="deferred", polish=False,
                                  callback=cb, init="sobol")


# The built-in searches by name: each is ``fn(obj, x0, bounds, knobs, bar, callback) -> OptimizeResult``,
# ``knobs`` holding ``maxiter``, ``popsize``, ``xatol``, ``fatol`` and ``seed``.
SEARCHES = {"nelder-mead": _nelder_mead, "differential-evolution": _differential_evolution}
# What a callable method's result must carry (``status`` is optional).
RESULT_FIELDS = ("x", "nit", "success", "message")


def method_name(method) -> str:
    """A method's name: the string itself, or ``module:qualname`` of a callable (what results store)."""
    if isinstance(method, str):
        return method
    name = getattr(method, "__qualname__", None) or type(method).__name__
    module = getattr(method, "__module__", None)
    return f"{module}:{name}" if module else name


def population_cost(obj: Objective, bounds, bar=None, name: str = "method"):
    """``cost(X (S, dim)) -> (S,)``: what a callable ``method`` minimises (one batched run per call).

    The costs are :class:`Objective`'s (scaled by the start's cost, penalised by
    the constraints, a diverged run ``DIVERGED_COST``) and are recorded in
    ``obj.best`` and ``obj.history``; ``X (dim,)`` is one point (``S = 1``).
    Points must be finite and inside ``bounds (dim, 2)``.
    """
    dim = obj.stage.dim
    bounds = np.asarray(bounds, dtype=float)

    def cost(X) -> np.ndarray:
        try:
            X = np.array(X, dtype=float)
        except (TypeError, ValueError) as exc:
            raise OptimizationError(f"{name}: cost(X) needs an array of numbers of shape (S, {dim})") from exc
        if X.ndim == 1:
            X = X[None]
        if X.ndim != 2 or X.shape[1] != dim or X.shape[0] == 0:
            raise OptimizationError(f"{name}: cost(X) takes a population of shape (S, {dim}) (or one point "
                                    f"({dim},)), got shape {X.shape}")
        if not np.all(np.isfinite(X)):
            raise OptimizationError(f"{name}: cost(X) got a point that is not finite (NaN or inf)")
        outside = np.any((X < bounds[:, 0]) | (X > bounds[:, 1]), axis=1)
        if np.any(outside):
            raise OptimizationError(f"{name}: cost(X) got {X[outside][0].tolist()}, outside the bounds "
                                    f"{bounds.tolist()}; keep the search inside them (e.g. np.clip)")
        out = obj(X)
        if bar is not None:
            bar.update(X.shape[0])
            bar.set_postfix(best=f"{obj.best[0] * obj.scale:.4g}")
        return out

    return cost


def _field(r, key):
    return r[key] if isinstance(r, Mapping) else getattr(r, key)


def _has(r, key) -> bool:
    return key in r if isinstance(r, Mapping) else hasattr(r, key)


def _own_result(r, name: str, dim: int):
    """``(x, nit, success, message, status)`` of a callable method's result, checked."""
    missing = [key for key in RESULT_FIELDS if not _has(r, key)]
    if missing:
        raise OptimizationError(
            f"{name} returned a {type(r).__name__} without {', '.join(missing)}: a method must return an "
            "OptimizeResult-like object with x, nit, success, message (and optionally status)")
    try:
        x = np.array(_field(r, "x"), dtype=float)
        nit = int(_field(r, "nit"))
        status = int(_field(r, "status")) if _has(r, "status") and _field(r, "status") is not None else None
    except (TypeError, ValueError) as e:
        raise OptimizationError(f"{name} returned a result whose x, nit or status is not numeric: {e}") from e
    if x.shape != (dim,) or not np.all(np.isfinite(x)):
        raise OptimizationError(f"{name} returned x of shape {x.shape}; it must be finite, of shape ({dim},)")
    ok = bool(_field(r, "success"))
    if status is None:
        status = STATUS_CONVERGED if ok else STATUS_BUDGET
    return x, nit, ok, str(_field(r, "message")), status


def run_search(obj: Objective, x0, bounds, method, knobs: dict, desc: str, options: dict | None = None):
    """One search from ``x0`` within ``bounds (dim, 2)``; returns ``(x, nit, success, message, status)``.

    ``method`` is a name of :data:`SEARCHES` or a callable
    ``method(cost, x0, bounds, options)`` (see :func:`pinvsc.optimize`; ``cost``
    is :func:`population_cost`, ``options`` a copy of ``options``).
    ``knobs`` holds ``maxiter``, ``popsize``, ``xatol``, ``fatol``, ``seed``
    (for differential evolution: a generator), ``callback`` and ``progress``, and
    optionally ``start_scan`` (points of the scan for a feasible start, 0: none) and
    ``scan_seed``; the scan's record is left in ``obj.start_scan``.
    ``x`` (the best point the search evaluated) lies inside ``bounds``;
    ``success`` is False when every evaluated point diverged or the search
    stopped on its budget; ``status`` is one of ``STATUS_TEXT`` (scipy's
    codes: 0 converged, 1 budget; 3 all diverged).

    The cost is scaled by its value at the start, so that the tolerances are relative.
    """
    x0 = np.asarray(x0, dtype=float)
    cost0, m0 = obj.raw(x0[None])
    # feasibility first: a start that misses a constraint is replaced by the best feasible point of a scan
    x0, cost0, obj.start_scan = scan_for_start(obj, x0, float(cost0[0]), m0, bounds, knobs.get("start_scan") or 0,
                                               knobs.get("scan_seed"))
    obj.scale = cost0 if np.isfinite(cost0) and cost0 > 0 else 1.0
    own = callable(method)
    maxiter = knobs["maxiter"]
    total = None if own else maxiter if maxiter is not None else default_budget(method, obj.stage.dim)
    bar = progress_bar(knobs["progress"], total, desc)
    try:
        if own:
            name = method_name(method)
            r = method(population_cost(obj, bounds, bar, name), x0.copy(), np.array(bounds, dtype=float),
                       dict(options or {}))
        else:
            r = SEARCHES[method](obj, x0, bounds, knobs, bar, knobs["callback"])
    finally:
        if bar is not None:
            bar.close()
    if own:
        x_r, nit, ok, msg, status = _own_result(r, name, obj.stage.dim)
    else:
        x_r, nit, ok, msg = np.asarray(r.x), int(r.nit), bool(r.success), str(r.message)
        status = STATUS_CONVERGED if ok else STATUS_BUDGET
    x_best = obj.best[1] if obj.best[1] is not None else x_r
    x_best = np.clip(x_best, bounds[:, 0], bounds[:, 1])  # never outside the box (a no-op for a search's own points)
    if not ok and status == STATUS_BUDGET:
        msg = (f"the search stopped on its evaluation budget (maxiter = {total}): {msg}" if not own else
               "the search stopped on its evaluation budget"
               + (f" (maxiter = {options['maxiter']})" if options and "maxiter" in options else "") + f": {msg}")
    if obj.n_converged == 0:
        ok, status = False, STATUS_DIVERGED
        msg = (f"every one of the {obj.nfev} points evaluated diverged: no gains in the box "
               f"{np.asarray(bounds).tolist()} keep the arm on the path; " + msg)
    return x_best, nit, ok, msg, status
