"""What one gain search minimises, and the searches themselves.

:class:`Stage` says which parameters of which loops are free and what
scores them; :class:`Objective` turns a population of free-parameter
vectors into costs with ONE batched :func:`pinvsc.simulate` call;
:func:`run_search` runs Nelder-Mead, differential evolution (the
:data:`SEARCHES` table) or a search of the caller's own on it;
:func:`gains_on_bounds` and :func:`basin_check` say whether the answer is
the arm's or the search box's.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution, minimize

from pinvsc.checks import is_real
from pinvsc.control import Controller
from pinvsc.sim.integrals import criteria
from pinvsc.errors import OptimizationError, ParameterError
from pinvsc.sim.loop import simulate

# Cost of a run that diverged (scored +inf for the record; the searches see
# this large finite value so that simplex arithmetic stays finite).
DIVERGED_COST = 1e12
# A gain within this share of its search range of a bound counts as on it.
BOUND_TOLERANCE = 5e-3
# Nelder-Mead's default budget: this many evaluations per tuned value (scipy's own default rule).
BUDGET_PER_PARAMETER = 200
# scipy-like status of a search: converged, stopped by its evaluation budget, nothing converged.
STATUS_CONVERGED, STATUS_BUDGET, STATUS_DIVERGED = 0, 1, 3
STATUS_TEXT = {STATUS_CONVERGED: "converged (tolerances met)", STATUS_BUDGET: "stopped on its evaluation budget",
               STATUS_DIVERGED: "every evaluated point diverged"}


def default_budget(method: str, dim: int) -> int:
    """Nelder-Mead: evaluations (200 per tuned value); differential evolution: generations (40)."""
    return BUDGET_PER_PARAMETER * dim if method == "nelder-mead" else 40


@dataclass(frozen=True)
class Stage:
    """One search: which parameters of which loops are free and what scores them.

    Attributes:
        loops: free loops (0-based).
        shared: one value of each tuned parameter drives every free loop.
        space: ``"tool"`` (criterion of e_w) or ``"joint"`` (sum over
            ``score_loops`` of the criterion of e_i).
        score_loops: loops whose e_i scores a joint-space stage.
        tune: the names of the tuned parameters.
    """

    loops: tuple[int, ...]
    shared: bool
    space: str
    score_loops: tuple[int, ...]
    tune: tuple[str, ...] = ("lam", "gamma")

    @property
    def dim(self) -> int:
        return len(self.tune) * (1 if self.shared else len(self.loops))

    def names(self) -> list[str]:
        if self.shared:
            return list(self.tune)
        return [f"{g}_{i + 1}" for i in self.loops for g in self.tune]

    def apply(self, X: np.ndarray, base: dict) -> dict:
        """Parameter arrays ``name -> (S, n)`` for the population ``X (S, dim)``.

        ``base`` holds every tuned parameter's current per-loop values ``(n,)``.
        """
        S = X.shape[0]
        out = {}
        idx = list(self.loops)
        m = len(self.tune)
        for p, name in enumerate(self.tune):
            arr = np.repeat(np.asarray(base[name], dtype=float)[None], S, axis=0)
            arr[:, idx] = X[:, [p]] if self.shared else X[:, p::m]
            out[name] = arr
        return out


class Objective:
    """Batched cost of parameter populations: one :func:`simulate` call per population.

    Args:
        arm, ref: the robot and reference.
        stage: the :class:`Stage`.
        criterion: the criterion's name.
        controller: the base controller (K = 1); the stage's parameters are replaced.
        base: the tuned parameters' per-loop values ``name -> (n,)``.
        constraints: ``metric -> limit`` (a metric of ``SimResult.metrics_arrays``
            that must stay <= limit), as penalties growing with the relative violation.
        settings, sensor: of every run (None: the arm's own :class:`~pinvsc.SimSettings`, the perfect sensor).
    """

    def __init__(self, arm, ref, stage: Stage, criterion: str, controller: Controller, base: dict,
                 constraints: dict, settings=None, sensor=None):
        if isinstance(settings, Mapping):  # tuning/search.py's keyword dict, until it passes settings=, sensor=
            settings, sensor = settings.get("settings"), settings.get("sensor", sensor)
        self.arm, self.ref, self.stage, self.criterion, self.settings, self.sensor = (
            arm, ref, stage, criterion, settings, sensor)
        self.base_controller, self.base = controller, base
        self.constraints = dict(constraints)
        # the demand that settle_time_s is measured against (the ew_max_mm constraint's, else the default)
        self.demand_mm = self.constraints.get("ew_max_mm")
        self.nfev = 0
        self.n_converged = 0  # evaluated points whose run did not diverge
        self.best = (np.inf, None)
        self.history: list[tuple[int, float]] = []
        self.scale = 1.0

    def controller(self, X: np.ndarray) -> Controller:
        """The batched controller of a population ``X (S, dim)``."""
        return self.base_controller.replace(**self.stage.apply(np.atleast_2d(X), self.base))

    def raw(self, X: np.ndarray):
        """Criterion values (inf when diverged) and the metrics arrays of a population."""
        X = np.atleast_2d(X)
        res = simulate(self.arm, self.ref, self.controller(X), self.settings, sensor=self.sensor, record="metrics")
        m = res.metrics_arrays(self.demand_mm)
        self.nfev += X.shape[0]
        self.n_converged += int(np.sum(~m["diverged"]))
        if self.stage.space == "tool":
            return m[self.criterion], m
        return m[f"{self.criterion}_joint"][:, list(self.stage.score_loops)].sum(axis=1), m

    def cost(self, X: np.ndarray):
        """Scaled, penalised costs (not recorded) and the raw criterion values."""
        cost, m = self.raw(X)
        out = cost / self.scale
        for metric, limit in self.constraints.items():
            over = np.maximum(np.asarray(m[metric], dtype=float) / limit - 1.0, 0.0)
            out = out + 10.0 * over * (1.0 + out)
        return np.where(np.isfinite(out), out, DIVERGED_COST), cost

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Scaled, penalised costs of a population, recorded in ``best`` and ``history``."""
        out, _ = self.cost(X)
        for x, c in zip(np.atleast_2d(X), out):
            if c < self.best[0]:
                self.best = (c, np.array(x, dtype=float))
        self.history.append((self.nfev, float(self.best[0] * self.scale)))
        return out


def progress_bar(enabled, total, desc):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, leave=False, file=sys.stderr, dynamic_ncols=True)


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
        except (TypeError, ValueError):
            raise OptimizationError(f"{name}: cost(X) needs an array of numbers of shape (S, {dim})") from None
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
        raise OptimizationError(f"{name} returned a result whose x, nit or status is not numeric: {e}") from None
    if x.shape != (dim,) or not np.all(np.isfinite(x)):
        raise OptimizationError(f"{name} returned x of shape {x.shape}; it must be finite, of shape ({dim},)")
    ok = bool(_field(r, "success"))
    if status is None:
        status = STATUS_CONVERGED if ok else STATUS_BUDGET
    return x, nit, ok, str(_field(r, "message")), status


def run_search(obj: Objective, x0, bounds, method, seed, maxiter, popsize, xatol, fatol, progress, desc,
               callback, options: dict | None = None):
    """One search from ``x0`` within ``bounds (dim, 2)``; returns ``(x, nit, success, message, status)``.

    ``method`` is a name of :data:`SEARCHES` or a callable
    ``method(cost, x0, bounds, options)`` (see :func:`pinvsc.optimize`; ``cost``
    is :func:`population_cost`, ``options`` a copy of ``options``).
    ``x`` (the best point the search evaluated) lies inside ``bounds``;
    ``success`` is False when every evaluated point diverged or the search
    stopped on its budget; ``status`` is one of ``STATUS_TEXT`` (scipy's
    codes: 0 converged, 1 budget; 3 all diverged).

    The cost is scaled by its value at the start, so that the tolerances are relative.
    """
    x0 = np.asarray(x0, dtype=float)
    cost0, _ = obj.raw(x0[None])
    obj.scale = float(cost0[0]) if np.isfinite(cost0[0]) and cost0[0] > 0 else 1.0
    own = callable(method)
    total = None if own else maxiter if maxiter is not None else default_budget(method, obj.stage.dim)
    bar = progress_bar(progress, total, desc)
    try:
        if own:
            name = method_name(method)
            r = method(population_cost(obj, bounds, bar, name), x0.copy(), np.array(bounds, dtype=float),
                       dict(options or {}))
        else:
            knobs = {"maxiter": maxiter, "popsize": popsize, "xatol": xatol, "fatol": fatol, "seed": seed}
            r = SEARCHES[method](obj, x0, bounds, knobs, bar, callback)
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


def gains_on_bounds(x, names, bounds) -> list[str]:
    """Names of the entries of ``x`` that lie on a bound of ``bounds (dim, 2)``.

    "On" means within ``BOUND_TOLERANCE`` of the range from a bound, measured
    in log scale where the lower bound is > 0 (gains span decades), else linearly.
    """
    out = []
    for name, v, (lo, hi) in zip(names, np.asarray(x, dtype=float), np.asarray(bounds, dtype=float)):
        if lo > 0 and v > 0:
            d_lo, d_hi, span = np.log(v / lo), np.log(hi / v), np.log(hi / lo)
        else:
            d_lo, d_hi, span = v - lo, hi - v, hi - lo
        if min(d_lo, d_hi) <= BOUND_TOLERANCE * span:
            out.append(name)
    return out


def at_supply(name: str, value: float, supply: float | None) -> bool:
    """Is ``name`` a switching gain in volts (``gamma``, ``gamma_i``) at the drives' supply voltage?"""
    return supply is not None and name.split("_")[0] == "gamma" and value >= supply * (1 - 1e-3)


def bounds_message(x, names, bounds, supply: float | None = None) -> str:
    """What an optimum on a bound means, and what to do.

    A ``gamma`` at the drives' supply voltage ``supply`` [V] is on a
    physical bound, not a search bound: it is named as the supply.
    """
    parts, volts = [], []
    for name, v, (lo, hi) in zip(names, np.asarray(x, dtype=float), np.asarray(bounds, dtype=float)):
        if not gains_on_bounds([v], [name], [(lo, hi)]):
            continue
        if at_supply(name, v, supply):
            volts.append(f"{name} = {v:.4g} V")
        else:
            parts.append(f"{name} = {v:.4g} on its {'lower' if v - lo < hi - v else 'upper'} bound "
                         f"[{lo:g}, {hi:g}]")
    out = []
    if parts:
        out.append("optimum on a search bound: " + ", ".join(parts) + ". The criterion still falls beyond "
                   "the box: the answer is set by the bounds, not by the arm. Widen bounds={...} or model what "
                   "limits the gains (the controller period, delay and plant step: pinvsc.SimSettings)")
    if volts:
        out.append(", ".join(volts) + f" is the drives' supply voltage U_max = {supply:g} V: the law asks for "
                   "the full voltage, a physical bound that no wider box can lift (a stronger drive could)")
    return "; ".join(out)


def basin_check(obj: Objective, x_opt, bounds, n_points: int, seed) -> dict:
    """Does a coarse scan of the box find a better point in another basin than ``x_opt``?

    A scrambled Sobol sample of ``n_points`` parameter sets (log-uniform in
    each; one batched run) is scored; if its best point beats ``x_opt``, the
    cost is sampled along the straight (log) line between the two (one more
    batched run of 9 points): a rise above both ends means a ridge between
    them, i.e. another basin. Neither run enters the search's history.

    Returns:
        ``{"grid_best_x", "grid_best_fun", "fun", "better_elsewhere",
        "other_basin", "n_points"}`` (costs as the search saw them).
    """
    from scipy.stats import qmc

    lo, hi = np.log(bounds[:, 0].clip(1e-12)), np.log(bounds[:, 1])
    u = qmc.Sobol(d=len(lo), scramble=True, seed=seed if seed is not None else 0).random(n_points)
    X = np.exp(lo + u * (hi - lo))
    f_all, _ = obj.cost(np.vstack([X, np.asarray(x_opt, dtype=float)[None]]))
    f_grid, f_opt = f_all[:-1], float(f_all[-1])
    i = int(np.argmin(f_grid))
    out = {"grid_best_x": X[i].tolist(), "grid_best_fun": float(f_grid[i] * obj.scale),
           "fun": f_opt * obj.scale, "better_elsewhere": bool(f_grid[i] < f_opt), "other_basin": False,
           "n_points": int(n_points)}
    if f_grid[i] < f_opt:
        s = np.linspace(0.0, 1.0, 11)[1:-1, None]
        a, b = np.log(np.asarray(x_opt, dtype=float)), np.log(X[i])
        f_line, _ = obj.cost(np.exp(a + s * (b - a)))
        out["other_basin"] = bool(np.max(f_line) > max(f_opt, f_grid[i]) * 1.001)
    return out


# Per-run metrics a constraint may bound (besides the registered criteria).
CONSTRAINABLE = ("ew_max_mm", "ew_rms_mm", "energy_J", "signed_energy_J", "peak_voltage_V",
                 "voltage_saturation_s", "chattering_hz", "chattering_max_hz",
                 "effort_ratio_max", "current_ratio_max", "ew_path_max_mm", "ew_end_mm", "settle_time_s",
                 "hold_motion_mm", "energy_path_J", "energy_hold_J", "chattering_path_hz", "chattering_hold_hz")


def check_constraints(constraints, ew_max_limit, chattering_limit, defaults: dict | None = None) -> dict:
    """The constraints of :func:`pinvsc.optimize` as one dict metric -> limit, checked.

    ``constraints`` is merged over ``defaults`` (a value of None switches
    that default off); ``ew_max_limit``, ``chattering_limit`` are shorthands.
    """
    if constraints is not None and not isinstance(constraints, dict):
        raise ParameterError(f"constraints must be a dict metric -> limit, got {type(constraints).__name__}")
    valid = CONSTRAINABLE + criteria()
    for key in constraints or {}:
        if key not in valid:
            raise ParameterError(f"constraints: unknown metric {key!r}; valid: {', '.join(repr(v) for v in valid)}")
    out = {**(defaults or {}), **(constraints or {})}
    for key, value in (("ew_max_mm", ew_max_limit), ("chattering_max_hz", chattering_limit)):
        if value is not None:
            out[key] = value
    out = {k: v for k, v in out.items() if v is not None}
    names = {"ew_max_mm": "ew_max_limit", "chattering_max_hz": "chattering_limit"}
    for key, value in out.items():
        if not (is_real(value) and np.isfinite(float(value)) and value > 0):
            raise ParameterError(f"{names.get(key, f'constraints[{key!r}]')}={value!r} must be a finite number > 0")
    return out
