"""The e_wmax-E trade-off: the Pareto front of tuned gains, tool-tip error against motor energy.

:func:`pareto` finds it by an epsilon-constraint sweep with the existing
optimisers (docs/robustness.md says why not a multi-objective library):

1. a coarse log-spaced scan of the search box (one batched simulation)
   gives the energy range and first candidates;
2. the smallest e_wmax without an energy budget (Nelder-Mead on e_wmax,
   from the scan's best point);
3. for each of ``budgets`` energy levels, geometric between the scan's
   least energy and step 2's, the smallest e_wmax with ``E <= budget`` (a
   constraint of :func:`pinvsc.optimize`), started from the scan's best
   point within the budget;
4. every point met (scan, sweep, and the ``marks``: the non-optimal gains,
   each criterion's optimum) is a candidate; the front is the candidates no
   other beats in both e_wmax and E. So the front is monotone by
   construction (less energy never gives less error along it), and it
   contains or dominates every marked point.

e_wmax is minimised as a temporary criterion ``EWMAX`` (the largest
tool-tip error over time), registered for the sweep and removed after.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field

import numpy as np

from pinvsc.errors import ParameterError
from pinvsc.sim.settings import refuse_keywords

SWEEP_CRITERION = "EWMAX"


@contextlib.contextmanager
def _ewmax_criterion():
    from pinvsc.sim.integrals import criteria, register_criterion, unregister_criterion

    if SWEEP_CRITERION in criteria():  # a caller's own registration stays
        yield
        return
    register_criterion(SWEEP_CRITERION, lambda err, t: np.max(np.abs(err), axis=-1))
    try:
        yield
    finally:
        unregister_criterion(SWEEP_CRITERION)


@dataclass
class ParetoFront:
    """Candidates and the non-dominated ones, e_wmax [mm] against E [J].

    Attributes:
        points: every candidate, ``{"x": {name: value}, "ew_max_mm", "energy_J", "source"}``.
        front: indices into ``points`` of the front, by increasing energy.
        marks: name -> point of the marked controllers (also candidates).
    """

    points: list
    front: list
    marks: dict = field(default_factory=dict)
    tune: tuple = ("lam", "gamma")
    wall_time: float = 0.0

    def front_points(self) -> list[dict]:
        return [self.points[i] for i in self.front]

    def dominates_or_contains(self, point: dict, rtol: float = 1e-12) -> bool:
        """Is ``point`` on the front or beaten (not worse in both, better in one) by a front point?"""
        for p in self.front_points():
            if p["ew_max_mm"] <= point["ew_max_mm"] * (1 + rtol) and p["energy_J"] <= point["energy_J"] * (1 + rtol):
                return True
        return False

    def to_json(self) -> dict:
        return {"points": self.points, "front": self.front, "marks": self.marks, "tune": list(self.tune),
                "wall_time_s": self.wall_time}

    def plot(self, ax=None, paper: dict | None = None):
        from pinvsc.viz.plotting import plot_pareto

        return plot_pareto(self, ax=ax, paper=paper)


def non_dominated(points: list[dict]) -> list[int]:
    """Indices of the points no other beats in both e_wmax and E, sorted by energy (ties: error)."""
    finite = [i for i, p in enumerate(points) if np.isfinite(p["ew_max_mm"]) and np.isfinite(p["energy_J"])]
    order = sorted(finite, key=lambda i: (points[i]["energy_J"], points[i]["ew_max_mm"]))
    front, best = [], np.inf
    for i in order:
        if points[i]["ew_max_mm"] < best:
            front.append(i)
            best = points[i]["ew_max_mm"]
    return front


def _point(x: dict, metrics: dict, source: str) -> dict:
    return {"x": {k: float(v) for k, v in x.items()}, "ew_max_mm": float(metrics["ew_max_mm"]),
            "energy_J": float(metrics["energy_J"]), "source": source}


def _scan(arm, ref, controller, tune, bounds, grid: int, sim: dict) -> list[dict]:
    from pinvsc.sim.loop import simulate

    axes = [np.geomspace(*bounds[name], grid) for name in tune]
    mesh = np.meshgrid(*axes, indexing="ij")
    values = {name: m.ravel()[:, None] for name, m in zip(tune, mesh)}
    res = simulate(arm, ref, controller.replace(**values), record="metrics", check_limits=False, **sim)
    m = res.metrics_arrays()
    return [_point({n: values[n][k, 0] for n in tune}, {"ew_max_mm": m["ew_max_mm"][k], "energy_J": m["energy_J"][k]},
                   "scan") for k in range(values[tune[0]].shape[0])]


def pareto(arm, ref, controller=None, switch: str = "sat", tune=("lam", "gamma"), bounds=None,
           budgets: int = 6, grid: int = 8, maxiter: int = 40, marks: dict | None = None,
           progress: bool | None = None, settings=None, sensor=None, **moved) -> ParetoFront:
    """The e_wmax-E Pareto front of ``controller``'s ``tune`` parameters (module docstring).

    Args:
        arm, ref: the robot and the reference.
        controller: the controller whose parameters are tuned (shared by every
            loop); default the paper's VSC with ``switch``.
        tune, bounds: the tuned parameters and their box (default the controller's bounds).
        budgets: energy levels of the sweep; grid: scan points per axis; maxiter: per search.
        marks: ``{name: controller}`` to place among the candidates (the
            non-optimal gains, each criterion's optimum ...).
        settings, sensor: of every run (:func:`pinvsc.simulate`'s; default the arm's settings,
            the perfect sensor).
    """
    from functools import partial

    from pinvsc.control import paper_vsc
    from pinvsc.sim.loop import simulate
    from pinvsc.tuning.lockstep import LockStep
    from pinvsc.tuning.search import optimize

    refuse_keywords("pareto", moved, ("settings", "sensor"))
    sim = {"settings": settings, "sensor": sensor}
    t0 = time.perf_counter()
    ctl = paper_vsc(switch) if controller is None else controller
    tune = tuple(tune)
    b = {name: tuple(map(float, (bounds or {}).get(name, type(ctl).bounds.get(name, (None, None))))) for name in tune}
    for name, (lo, hi) in b.items():
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise ParameterError(f"pareto bounds[{name!r}] = ({lo}, {hi}) must be finite with 0 < lo < hi")
    if not (isinstance(budgets, int) and budgets >= 1 and isinstance(grid, int) and grid >= 2):
        raise ParameterError(f"budgets={budgets!r} must be >= 1 and grid={grid!r} >= 2 (whole numbers)")
    points = _scan(arm, ref, ctl, tune, b, grid, sim)
    mark_points = {}
    for name, mc in (marks or {}).items():
        m = simulate(arm, ref, mc, record="metrics", check_limits=False, **sim).metrics()
        x = {n: float(np.ravel(getattr(mc, n))[0]) for n in tune if hasattr(mc, n)}
        mark_points[name] = _point(x, m, f"mark: {name}")
        points.append(mark_points[name])
    common = dict(controller=ctl, tune=tune, bounds=b, criterion=SWEEP_CRITERION, space="tool",
                  options={"maxiter": maxiter, "basin_check": 0, "progress": False}, default_constraints=False, **sim)
    import sys

    from pinvsc.tuning.objective import progress_bar

    bar = progress_bar(sys.stderr.isatty() if progress is None else progress, budgets + 1, "Pareto searches")
    with _ewmax_criterion():
        best = min((p for p in points if p["source"] == "scan"), key=lambda p: p["ew_max_mm"])
        free = optimize(arm, ref, x0=[best["x"][n] for n in tune], **common)
        if bar is not None:
            bar.update(1)
        points.append(_point(dict(zip(tune, free.x)), free.metrics, "min e_wmax"))
        e_lo = min(p["energy_J"] for p in points if np.isfinite(p["energy_J"]))
        e_hi = free.metrics["energy_J"]
        levels = np.geomspace(e_lo, e_hi, budgets + 2)[1:-1] if e_hi > e_lo * 1.001 else []
        searches = []  # one per budget, each from the best scan point inside it: independent of each other
        for level in levels:
            inside = [p for p in points if p["energy_J"] <= level and p["source"] == "scan"]
            if inside:
                start = min(inside, key=lambda p: p["ew_max_mm"])
                searches.append((float(level), partial(optimize, arm, ref, x0=[start["x"][n] for n in tune],
                                                       constraints={"energy_J": float(level)}, **common)))
        # in lock-step: every search's runs of an iteration in one batch, the same optima as one by one
        done = LockStep().run([job for _, job in searches],
                              on_result=None if bar is None else (lambda i, r: bar.update(1)))
        for (level, _), opt in zip(searches, done):
            points.append(_point(dict(zip(tune, opt.x)), opt.metrics, f"E <= {level:.4g} J"))
    if bar is not None:
        bar.close()
    return ParetoFront(points, non_dominated(points), mark_points, tune, time.perf_counter() - t0)
