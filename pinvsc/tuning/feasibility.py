"""Feasibility first: is a point inside the constraints, and where to start a search when the start is not.

:func:`feasible` judges a population's runs against a search's constraints;
:func:`scan_for_start` is the batched scan of the box that
:func:`pinvsc.optimize` runs before a local search whose start point misses a
constraint (``options={"start_scan": N}``): one compiled call of ``N`` gain
sets spread over the box, the best feasible one becomes the start. The
search's result records it as ``start_scan``.
"""

from __future__ import annotations

import numpy as np

from pinvsc.tuning.objective import box_sample

# Points of the start scan by default (Nelder-Mead and a search of your own; 0 for differential
# evolution, whose first generation already spreads over the box).
START_SCAN_POINTS = 32


def feasible(metrics: dict, constraints: dict) -> np.ndarray:
    """``(K,)`` bools: the runs of ``metrics`` (:meth:`SimResult.metrics_arrays`) that did not diverge and
    meet every constraint ``metric <= limit``."""
    ok = ~np.asarray(metrics["diverged"], dtype=bool)
    for key, limit in constraints.items():
        ok &= np.asarray(metrics[key], dtype=float) <= limit
    return ok


def missed_at(metrics: dict, constraints: dict, k: int = 0) -> list[str]:
    """The constraints run ``k`` misses (``["diverged"]`` for a run that diverged)."""
    if bool(np.asarray(metrics["diverged"])[k]):
        return ["diverged"]
    return [key for key, limit in constraints.items() if not float(np.asarray(metrics[key])[k]) <= limit]


def scan_for_start(obj, x0: np.ndarray, cost0: float, m0: dict, bounds, n_points: int, seed):
    """``(start, cost, record)``: ``x0`` if it is feasible, else the best feasible of ``n_points`` gain sets
    spread over ``bounds`` (:func:`~pinvsc.tuning.objective.box_sample`, one batched run; ``x0`` when none is).

    ``cost0`` and ``m0`` are the start's criterion and metrics (its run is not repeated). ``record``:
    ``{"start_feasible", "start_missed", "n_points", "n_feasible", "picked", "picked_cost"}``
    (``picked`` None when the start was kept).
    """
    missed = missed_at(m0, obj.constraints)
    record = {"start_feasible": not missed, "start_missed": missed, "n_points": 0, "n_feasible": 0,
              "picked": None, "picked_cost": None}
    if not missed or n_points <= 0:
        return x0, cost0, record
    X = box_sample(bounds, n_points, seed)
    cost, m = obj.raw(X)
    ok = feasible(m, obj.constraints) & np.isfinite(cost)
    record.update(n_points=int(n_points), n_feasible=int(ok.sum()))
    if not ok.any():
        return x0, cost0, record
    i = int(np.flatnonzero(ok)[np.argmin(cost[ok])])
    record.update(picked=X[i].tolist(), picked_cost=float(cost[i]))
    return X[i].copy(), float(cost[i]), record
