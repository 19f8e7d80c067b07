"""What one gain search minimises, and how its answer is judged.

:class:`Stage` says which parameters of which loops are free and what
scores them; :class:`Objective` turns a population of free-parameter
vectors into costs with ONE batched :func:`pinvsc.simulate` call (the
searches run on it: :mod:`pinvsc.tuning.methods`);
:func:`gains_on_bounds` and :func:`basin_check` say whether the answer is
the arm's or the search box's; :func:`check_constraints` what it must meet.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from pinvsc.checks import is_real
from pinvsc.progress import progress_bar  # noqa: F401 (its home before; the searches import it from here)
from pinvsc.control import Controller
from pinvsc.sim.integrals import criteria, space_cost
from pinvsc.errors import ParameterError
from pinvsc.tuning.lockstep import simulate_metrics

# Cost of a run that diverged (scored +inf for the record; the searches see
# this large finite value so that simplex arithmetic stays finite).
DIVERGED_COST = 1e12
# A gain within this share of its search range of a bound counts as on it.
BOUND_TOLERANCE = 5e-3
# Nelder-Mead's default budget: this many evaluations per tuned value (scipy's own default rule).
BUDGET_PER_PARAMETER = 200
# scipy-like status of a search: converged, stopped by its evaluation budget, nothing converged, and
# (of the whole result) converged or not, its best point misses a constraint: never a success.
STATUS_CONVERGED, STATUS_BUDGET, STATUS_DIVERGED, STATUS_INFEASIBLE = 0, 1, 3, 4
STATUS_TEXT = {STATUS_CONVERGED: "converged (tolerances met)", STATUS_BUDGET: "stopped on its evaluation budget",
               STATUS_DIVERGED: "every evaluated point diverged",
               STATUS_INFEASIBLE: "INFEASIBLE: the best point found misses a constraint"}


def default_budget(method: str, dim: int) -> int:
    """Nelder-Mead: evaluations (200 per tuned value); differential evolution: generations (40)."""
    return BUDGET_PER_PARAMETER * dim if method == "nelder-mead" else 40


@dataclass(frozen=True)
class Stage:
    """One search: which parameters of which loops are free and what scores them.

    Attributes:
        loops: free loops (0-based).
        shared: one value of each tuned parameter drives every free loop.
        space: ``"tool"`` (criterion of e_w), ``"joint"`` (sum over
            ``score_loops`` of the criterion of e_i) or ``"pose"`` (criterion
            of e_p = sqrt(e_w^2 + (L e_r)^2)); :data:`pinvsc.sim.integrals.SPACES`.
        score_loops: loops whose e_i scores a joint-space stage.
        tune: the names of the tuned parameters.
        shares: ``name -> (n,)`` for the tuned voltage gains of a shared stage: loop j gets
            ``value * shares[name][j]`` (:func:`pinvsc.control.base.voltage_share`); the others get the value.
    """

    loops: tuple[int, ...]
    shared: bool
    space: str
    score_loops: tuple[int, ...]
    tune: tuple[str, ...] = ("lam", "gamma")
    shares: dict = field(default=None, compare=False)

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
        shares = self.shares or {}
        for p, name in enumerate(self.tune):
            arr = np.repeat(np.asarray(base[name], dtype=float)[None], S, axis=0)
            if self.shared and name in shares:
                arr[:, idx] = X[:, [p]] * np.asarray(shares[name], dtype=float)[idx]
            else:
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
        settings, sensor: passed to :func:`simulate` (default the arm's settings, the perfect sensor).
    """

    def __init__(self, arm, ref, stage: Stage, criterion: str, controller: Controller, base: dict,
                 constraints: dict, settings=None, sensor=None):
        self.arm, self.ref, self.stage, self.criterion = arm, ref, stage, criterion
        self.base_controller, self.base = controller, base
        self.constraints = dict(constraints)
        # the demand that settle_time_s is measured against (the ew_max_mm constraint's, else the default)
        self.demand_mm = self.constraints.get("ew_max_mm")
        self.settings, self.sensor = settings, sensor
        self.nfev = 0
        self.n_converged = 0  # evaluated points whose run did not diverge
        self.best = (np.inf, None)
        self.history: list[tuple[int, float]] = []
        self.scale = 1.0
        self.start_scan = None  # what the scan for a feasible start did (pinvsc.tuning.feasibility)

    def controller(self, X: np.ndarray) -> Controller:
        """The batched controller of a population ``X (S, dim)``."""
        return self.base_controller.replace(**self.stage.apply(np.atleast_2d(X), self.base))

    def raw(self, X: np.ndarray):
        """Criterion values (inf when diverged) and the metrics arrays of a population."""
        X = np.atleast_2d(X)
        res = simulate_metrics(self.arm, self.ref, self.controller(X), settings=self.settings, sensor=self.sensor)
        m = res.metrics_arrays(self.demand_mm)
        self.nfev += X.shape[0]
        self.n_converged += int(np.sum(~m["diverged"]))
        return space_cost(m, self.criterion, self.stage.space, self.stage.score_loops), m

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


def base_name(name: str) -> str:
    """The parameter of a result's value name: ``gamma`` of ``gamma`` and ``gamma_3``, ``k_sigma`` of ``k_sigma_2``."""
    head, _, tail = name.rpartition("_")
    return head if head and tail.isdigit() else name


def at_supply(name: str, value: float, supply: float | None, voltages=("gamma",)) -> bool:
    """Is ``name`` (``gamma``, ``gamma_i``) an amplitude in volts (a name of ``voltages``, the controller's
    :attr:`~pinvsc.control.base.Controller.voltages`) at the strongest drive's U_max ``supply``?"""
    return supply is not None and base_name(name) in voltages and value >= supply * (1 - 1e-3)


def bounds_message(x, names, bounds, supply: float | None = None, voltages=("gamma",), delay: int | None = None) -> str:
    """What an optimum on a bound means, and what to do.

    A voltage gain (a name of ``voltages``) at the strongest drive's U_max
    ``supply`` [V] is on a physical bound, not a search bound: it is named as the supply.
    ``delay``: the run's computation delay [samples]; without one (0) the model lacks what limits the
    gains of a real controller, and the message says so (with one, it does not suggest it).
    """
    parts, volts = [], []
    for name, v, (lo, hi) in zip(names, np.asarray(x, dtype=float), np.asarray(bounds, dtype=float)):
        if not gains_on_bounds([v], [name], [(lo, hi)]):
            continue
        if at_supply(name, v, supply, voltages):
            volts.append(f"{name} = {v:.4g} V")
        else:
            parts.append(f"{name} = {v:.4g} on its {'lower' if v - lo < hi - v else 'upper'} bound "
                         f"[{lo:g}, {hi:g}]")
    out = []
    if parts:
        model = ("; or model what limits a real controller's gains: this run has no computation delay "
                 "(SimSettings(delay=1), [simulation] delay = 1)" if delay == 0 else "")
        out.append("optimum on a search bound: " + ", ".join(parts) + ". The best point found is on the bound: "
                   "the box, not the arm, sets the answer. Widen bounds={...}" + model)
    if volts:
        out.append(", ".join(volts) + f" is the strongest drive's supply voltage U_max = {supply:g} V: the law asks "
                   "for the full voltage, a physical bound that no wider box can lift (a stronger drive could)")
    return "; ".join(out)


def box_sample(bounds, n_points: int, seed) -> np.ndarray:
    """``(n_points, dim)`` parameter sets spread over the box ``bounds (dim, 2)``: a scrambled Sobol
    sample, log-uniform in each parameter (gains span decades; a lower bound 0 is taken as 1e-12)."""
    from scipy.stats import qmc

    bounds = np.asarray(bounds, dtype=float)
    lo, hi = np.log(bounds[:, 0].clip(1e-12)), np.log(bounds[:, 1])
    u = qmc.Sobol(d=len(lo), scramble=True, seed=seed if seed is not None else 0).random(n_points)
    return np.exp(lo + u * (hi - lo))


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
    X = box_sample(bounds, n_points, seed)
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
                 "hold_motion_mm", "energy_path_J", "energy_hold_J", "chattering_path_hz", "chattering_hold_hz",
                 "er_max_deg", "er_rms_deg", "er_path_max_deg", "er_end_deg")


def check_constraints(constraints, defaults: dict | None = None) -> dict:
    """The constraints of :func:`pinvsc.optimize` as one dict metric -> limit, checked.

    ``constraints`` is merged over ``defaults`` (a value of None switches that default off).
    """
    if constraints is not None and not isinstance(constraints, Mapping):
        raise ParameterError(f"constraints must be a dict metric -> limit, got {type(constraints).__name__}")
    valid = CONSTRAINABLE + criteria()
    for key in constraints or {}:
        if key not in valid:
            raise ParameterError(f"constraints: unknown metric {key!r}; valid: {', '.join(repr(v) for v in valid)}")
    out = {k: v for k, v in {**(defaults or {}), **(constraints or {})}.items() if v is not None}
    for key, value in out.items():
        if not (is_real(value) and np.isfinite(float(value)) and value > 0):
            raise ParameterError(f"constraints[{key!r}]={value!r} must be a finite number > 0")
    return out
