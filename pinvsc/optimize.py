"""Optimisation of the VSC gains with the paper's criteria (eqs. 7-10).

One entry point, :func:`optimize`, in scipy's spirit: a ``method=`` switch,
``bounds``, a ``seed``, and a :class:`scipy.optimize.OptimizeResult` with
``x, fun, nfev, nit, success, message`` plus the convergence ``history``, the
tuned ``controller`` and its final ``metrics``.

Layouts (which gains are free, and what they are scored on):

``shared``          one lambda and one gamma for all loops (Tables 3-4);
``per-loop``        lambda_i, gamma_i for every loop, one cost;
``joint-per-loop``  loop i's (lambda_i, gamma_i) minimise the criterion of its
                    own motor error e_i, the other loops at the start gains
                    (Tables 1-2); the tuned controller has every loop at its
                    own optimum;
``mixed``           the joint loops (default: the last) tuned as in
                    ``joint-per-loop``, then the tool loops (default: the
                    others) per loop on the tool-space criterion with the
                    joint loops fixed (Tables 5-6).

K_sigma and delta stay at the paper's values unless given. Every cost
evaluation of a population is ONE batched :func:`pinvsc.simulate` call.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeResult, differential_evolution, minimize

from .controllers import PAPER_DELTA, PAPER_GAMMA, PAPER_K_SIGMA, PAPER_LAMBDA, SWITCHES, VSC
from .errors import ChoiceError, OptimizationError, ParameterError
from .reference import Reference
from .results import CRITERIA
from .robot import Robot
from .simulate import simulate

SPACES = ("tool", "joint")
LAYOUTS = ("shared", "per-loop", "joint-per-loop", "mixed")
METHODS = ("nelder-mead", "differential-evolution")

DEFAULT_BOUNDS = {"lam": (1.0, 200.0), "gamma": (0.2, 12.0)}  # [1/s], [V]; the paper reports lambda up to 147
# Cost of a run that diverged (scored +inf for the record; the searches see
# this large finite value so that simplex arithmetic stays finite).
DIVERGED_COST = 1e12


@dataclass(frozen=True)
class Stage:
    """One search: which loops' (lambda, gamma) are free and what scores them.

    Attributes:
        loops: free loops (0-based); ``shared`` means one (lambda, gamma) for them all.
        shared: one gain pair drives every free loop.
        space: ``"tool"`` (criterion of e_w) or ``"joint"`` (sum over ``score_loops``
            of the criterion of e_i).
        score_loops: loops whose e_i scores a joint-space stage.
    """

    loops: tuple[int, ...]
    shared: bool
    space: str
    score_loops: tuple[int, ...]

    @property
    def dim(self) -> int:
        return 2 if self.shared else 2 * len(self.loops)

    def names(self) -> list[str]:
        if self.shared:
            return ["lam", "gamma"]
        return [f"{g}_{i + 1}" for i in self.loops for g in ("lam", "gamma")]

    def apply(self, X: np.ndarray, lam0: np.ndarray, gamma0: np.ndarray):
        """Gains ``(S, n)`` for the population ``X (S, dim)`` over the base gains."""
        S = X.shape[0]
        lam = np.repeat(lam0[None], S, axis=0)
        gamma = np.repeat(gamma0[None], S, axis=0)
        idx = list(self.loops)
        if self.shared:
            lam[:, idx] = X[:, [0]]
            gamma[:, idx] = X[:, [1]]
        else:
            lam[:, idx] = X[:, 0::2]
            gamma[:, idx] = X[:, 1::2]
        return lam, gamma


def _check_choice(name, value, valid):
    if value not in valid:
        raise ChoiceError(name, value, valid)


def _stages(layout: str, space: str | None, n: int, tool_loops, joint_loops):
    """The searches a layout runs, in order."""
    if layout == "shared":
        space = space or "tool"
        return [Stage(tuple(range(n)), True, space, tuple(range(n)))]
    if layout == "per-loop":
        space = space or "tool"
        return [Stage(tuple(range(n)), False, space, tuple(range(n)))]
    if layout == "joint-per-loop":
        if space not in (None, "joint"):
            raise ParameterError(
                f"layout='joint-per-loop' tunes each loop on its own joint error; space={space!r} "
                "does not apply (use space='joint' or leave it out)")
        return [Stage((i,), False, "joint", (i,)) for i in range(n)]
    # mixed
    if space not in (None, "tool"):
        raise ParameterError(f"layout='mixed' scores the tool loops in tool space; space={space!r} "
                             "does not apply (use space='tool' or leave it out)")
    if n < 2:
        raise OptimizationError(
            f"layout='mixed' needs at least 2 loops (tool loops and joint loops); the arm has {n}. "
            f"Valid layouts for it: 'shared', 'per-loop', 'joint-per-loop'")
    joint_loops = tuple(joint_loops) if joint_loops is not None else (n - 1,)
    tool_loops = tuple(tool_loops) if tool_loops is not None else tuple(i for i in range(n) if i not in joint_loops)
    for i in joint_loops + tool_loops:
        if not 0 <= i < n:
            raise OptimizationError(f"loop index {i} does not exist: the arm has loops 0..{n - 1}")
    if set(joint_loops) & set(tool_loops) or not joint_loops or not tool_loops:
        raise OptimizationError(f"mixed layout needs disjoint, non-empty tool_loops {tool_loops} "
                                f"and joint_loops {joint_loops}")
    return [Stage((i,), False, "joint", (i,)) for i in joint_loops] + [
        Stage(tool_loops, False, "tool", tool_loops)]


class Objective:
    """Batched cost of gain populations: one :func:`simulate` call per population."""

    def __init__(self, arm, ref, stage: Stage, criterion: str, switch: str, lam0, gamma0,
                 k_sigma, delta, ew_max_limit, sim_kwargs, chattering_limit=None):
        self.arm, self.ref, self.stage = arm, ref, stage
        self.criterion, self.switch = criterion, switch
        self.lam0, self.gamma0 = lam0, gamma0
        self.k_sigma, self.delta = k_sigma, delta
        self.ew_max_limit = ew_max_limit
        self.chattering_limit = chattering_limit
        self.sim_kwargs = {"record": "metrics", **sim_kwargs}
        self.nfev = 0
        self.best = (np.inf, None)
        self.history: list[tuple[int, float]] = []
        self.scale = 1.0

    def controller(self, X: np.ndarray) -> VSC:
        lam, gamma = self.stage.apply(np.atleast_2d(X), self.lam0, self.gamma0)
        n = self.arm.nv
        return VSC(lam, gamma, np.broadcast_to(self.k_sigma, (lam.shape[0], n)).copy(),
                   np.broadcast_to(self.delta, (lam.shape[0], n)).copy(), self.switch)

    def raw(self, X: np.ndarray):
        """Criterion values (inf when diverged) and the metrics arrays of a population."""
        X = np.atleast_2d(X)
        res = simulate(self.arm, self.ref, self.controller(X), **self.sim_kwargs)
        m = res.metrics_arrays()
        self.nfev += X.shape[0]
        if self.stage.space == "tool":
            cost = m[self.criterion]
        else:
            cost = m[f"{self.criterion}_joint"][:, list(self.stage.score_loops)].sum(axis=1)
        return cost, m

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Scaled, penalised costs of a population, recorded in ``best`` and ``history``."""
        out, cost = self.cost(X)
        for x, c, f in zip(np.atleast_2d(X), out, cost):
            if c < self.best[0]:
                self.best = (c, np.array(x, dtype=float))
        self.history.append((self.nfev, float(self.best[0] * self.scale)))
        return out

    def cost(self, X: np.ndarray):
        """Scaled, penalised costs (not recorded) and the raw criterion values."""
        cost, m = self.raw(X)
        out = cost / self.scale
        # constraints as penalties growing with the relative violation
        for limit, value in ((self.ew_max_limit, m["ew_max_mm"]),
                             (self.chattering_limit, m["chattering_max_hz"])):
            if limit is not None:
                over = np.maximum(value / limit - 1.0, 0.0)
                out = out + 10.0 * over * (1.0 + out)
        return np.where(np.isfinite(out), out, DIVERGED_COST), cost


def _progress(enabled, total, desc):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, leave=False, file=sys.stderr, dynamic_ncols=True)


def _run_stage(obj: Objective, x0, bounds, method, seed, maxiter, popsize, xatol, fatol,
               progress, desc, callback):
    dim = obj.stage.dim
    x0 = np.asarray(x0, dtype=float)
    cost0, _ = obj.raw(x0[None])
    if not np.isfinite(cost0[0]) or cost0[0] <= 0:
        obj.scale = 1.0
    else:
        obj.scale = float(cost0[0])
    if method == "nelder-mead":
        maxfev = maxiter if maxiter is not None else 120 * dim
        bar = _progress(progress, maxfev, desc)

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
        r = minimize(f, x0, method="Nelder-Mead", bounds=bounds, callback=callback,
                     options={"maxfev": maxfev, "xatol": xatol, "fatol": fatol,
                              "initial_simplex": simplex, "adaptive": dim > 2})
        nit, success, message = r.nit, r.success, r.message
        if bar is not None:
            bar.close()
    else:
        maxiter = maxiter if maxiter is not None else 40
        bar = _progress(progress, maxiter, desc)

        def f(X):  # scipy passes (dim, S)
            return obj(np.asarray(X).T)

        def cb(intermediate_result=None, *args):
            if bar is not None:
                bar.update(1)
                bar.set_postfix(best=f"{obj.best[0] * obj.scale:.4g}")
            if callback is not None:
                return callback(intermediate_result)
            return False

        r = differential_evolution(
            f, bounds, x0=x0, popsize=popsize, maxiter=maxiter, seed=seed, tol=fatol,
            vectorized=True, updating="deferred", polish=False, callback=cb, init="sobol")
        nit, success, message = r.nit, r.success, r.message
        if bar is not None:
            bar.close()
    x_best = obj.best[1] if obj.best[1] is not None else np.asarray(r.x)
    return x_best, nit, bool(success), str(message)


# A gain within this share of its search range of a bound counts as on it.
BOUND_TOLERANCE = 5e-3


def gains_on_bounds(x, names, bounds) -> list[str]:
    """Names of the gains in ``x`` that lie on a bound (``"lam_1 = 200 (upper)"`` style entries
    are made by :func:`_bounds_message`; this returns the bare names).

    Args:
        x: gain values, ``(dim,)``.
        names: their names (``lam``, ``gamma_2`` ...).
        bounds: ``(dim, 2)`` lower and upper bounds.
    """
    out = []
    for name, v, (lo, hi) in zip(names, np.asarray(x, dtype=float), np.asarray(bounds, dtype=float)):
        tol = BOUND_TOLERANCE * (hi - lo)
        if v - lo <= tol or hi - v <= tol:
            out.append(name)
    return out


def _bounds_message(x, names, bounds) -> str:
    parts = []
    for name, v, (lo, hi) in zip(names, np.asarray(x, dtype=float), np.asarray(bounds, dtype=float)):
        if name in gains_on_bounds([v], [name], [(lo, hi)]):
            parts.append(f"{name} = {v:.4g} on its {'lower' if v - lo < hi - v else 'upper'} bound "
                         f"[{lo:g}, {hi:g}]")
    return ("optimum on a search bound: " + ", ".join(parts) + ". The criterion still falls beyond "
            "the box: the answer is set by the bounds, not by the arm. Widen bounds={...} or model what "
            "limits the gains (the controller period, delay and plant step: pinvsc.SimSettings)")


def _basin_check(obj: "Objective", x_opt, bounds, n_points: int, seed) -> dict:
    """Does a coarse scan of the box find a better point in another basin than ``x_opt``?

    A scrambled Sobol sample of ``n_points`` gain sets (log-uniform in each
    gain; one batched run) is scored; if its best point beats ``x_opt``, the
    cost is sampled along the straight (log) line between the two (one more
    batched run of 9 points): a rise above both ends means a ridge between
    them, i.e. another basin.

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


def optimize(
    arm: Robot,
    ref: Reference,
    criterion: str = "ITAE",
    space: str | None = None,
    switch: str = "sat",
    layout: str = "shared",
    method: str = "nelder-mead",
    bounds=None,
    x0=None,
    seed=None,
    ew_max_limit: float | None = None,
    chattering_limit: float | None = None,
    k_sigma: float = PAPER_K_SIGMA,
    delta: float = PAPER_DELTA,
    lam0: float = PAPER_LAMBDA,
    gamma0: float = PAPER_GAMMA,
    maxiter: int | None = None,
    popsize: int = 10,
    xatol: float = 1e-3,
    fatol: float = 1e-4,
    tool_loops=None,
    joint_loops=None,
    joint_gains=None,
    progress: bool | None = None,
    callback=None,
    basin_check: int | None = None,
    **sim_kwargs,
) -> OptimizeResult:
    """Tune lambda and gamma of a VSC by minimising an integral criterion.

    Args:
        arm, ref: the robot and the reference to follow.
        criterion: ``"IAE"``, ``"ISE"``, ``"ITAE"`` or ``"ITSE"`` (eqs. 7-10).
        space: ``"tool"`` (e_w, eq. 11) or ``"joint"`` (motor errors e_i, eq. 1;
            the sum over the scored loops). Default: the layout's own.
        switch: ``"sign"`` or ``"sat"``.
        layout: see the module doc.
        method: ``"nelder-mead"`` (a simplex search from the start gains, as
            MATLAB's fminsearch) or ``"differential-evolution"`` (global; each
            generation's whole population is one batched simulation).
        bounds: ``{"lam": (lo, hi), "gamma": (lo, hi)}``; default
            ``DEFAULT_BOUNDS``. The start gains must lie inside.
        x0: start point of each stage (default: the start gains lam0, gamma0).
        seed: for differential evolution (bit-identical reruns).
        ew_max_limit: optional constraint e_wmax <= limit [mm] (a penalty).
        chattering_limit: optional constraint: every motor's voltage reverses
            sign at most this often [1/s] (a penalty), e.g. 5 for "no
            chattering" with saturation.
        k_sigma, delta: fixed at the paper's values unless given.
        lam0, gamma0: the start (and, for loops a stage leaves free, the
            fixed) gains: the paper's non-optimal values.
        maxiter: Nelder-Mead: evaluations per stage (default 120 x dim);
            DE: generations (default 40).
        popsize: DE population multiplier (population = popsize x dim).
        xatol, fatol: Nelder-Mead tolerances (fatol relative to the start cost).
        tool_loops, joint_loops: for ``layout="mixed"`` (0-based loop indices).
        joint_gains: for ``layout="mixed"``: ``{loop: (lam, gamma)}`` already
            tuned in joint space (e.g. from a ``joint-per-loop`` run); those
            joint stages are then skipped.
        progress: a tqdm bar per stage with the best value so far (default:
            when stderr is a terminal).
        basin_check: Nelder-Mead only: after the search, score this many
            gain sets spread over the box (one batched run) and report in
            ``basin`` whether a better point lies in another basin (default
            32 for Nelder-Mead, 0 to skip; the landscape of a sampled VSC has
            a second basin of chattering high-gain points).
        **sim_kwargs: passed to :func:`pinvsc.simulate` (``settings``,
            ``sample_period``, ``delay``, ``substeps`` ...; default the arm's own).

    Returns:
        ``OptimizeResult`` with ``x`` (the free gains, named in ``x_names``),
        ``fun`` (criterion at x), ``nfev`` (simulated runs), ``nit``,
        ``success``, ``message``, ``history`` (``(nfev, best)`` pairs),
        ``controller`` (the tuned :class:`VSC`), ``metrics`` (its run),
        ``stages`` (one sub-result per search), ``wall_time``,
        ``on_bounds`` (names of the tuned gains that lie on a search bound;
        the ``message`` says so and what to do) and ``basin`` (see
        ``basin_check``; None when skipped).
    """
    _check_choice("criterion", criterion, CRITERIA)
    if space is not None:
        _check_choice("space", space, SPACES)
    _check_choice("switch", switch, SWITCHES)
    _check_choice("layout", layout, LAYOUTS)
    _check_choice("method", method, METHODS)
    n = arm.nv
    b = dict(DEFAULT_BOUNDS)
    if bounds is not None:
        unknown = set(bounds) - set(b)
        if unknown:
            raise OptimizationError(f"bounds has unknown keys {sorted(unknown)}; valid keys: 'lam', 'gamma'")
        b.update(bounds)
    for name, (lo, hi) in b.items():
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
            raise OptimizationError(f"bounds[{name!r}] = ({lo}, {hi}) must be finite with 0 <= lo < hi")
    for name, value in (("lam", lam0), ("gamma", gamma0)):
        lo, hi = b[name]
        if not lo <= value <= hi:
            raise OptimizationError(
                f"the start value {name}={value} lies outside bounds[{name!r}] = ({lo}, {hi}); "
                "widen the bounds or give another start")
    if ew_max_limit is not None and not ew_max_limit > 0:
        raise ParameterError(f"ew_max_limit={ew_max_limit!r} must be > 0 [mm]")
    if chattering_limit is not None and not chattering_limit > 0:
        raise ParameterError(f"chattering_limit={chattering_limit!r} must be > 0 [reversals/s]")
    VSC(lam0, gamma0, k_sigma, delta, switch)  # validates the fixed gains
    stages = _stages(layout, space, n, tool_loops, joint_loops)
    lam = np.full(n, float(lam0))
    gamma = np.full(n, float(gamma0))
    if joint_gains:
        if layout != "mixed":
            raise OptimizationError(f"joint_gains applies to layout='mixed' only, not {layout!r}")
        for loop, (lj, gj) in dict(joint_gains).items():
            if not 0 <= int(loop) < n:
                raise OptimizationError(f"joint_gains loop {loop} does not exist: loops are 0..{n - 1}")
            lam[int(loop)], gamma[int(loop)] = float(lj), float(gj)
        stages = [st for st in stages if not (st.space == "joint" and st.loops[0] in
                                               {int(k) for k in joint_gains})]
    if progress is None:
        progress = sys.stderr.isatty()
    rng = np.random.default_rng(seed) if method == "differential-evolution" else None

    t0 = time.perf_counter()
    sub_results = []
    nfev = nit = 0
    success, messages = True, []
    for si, stage in enumerate(stages):
        obj = Objective(arm, ref, stage, criterion, switch, lam.copy(), gamma.copy(), k_sigma, delta,
                        ew_max_limit, sim_kwargs, chattering_limit)
        pair_bounds = [b["lam"], b["gamma"]]
        sb = np.array(pair_bounds * (stage.dim // 2), dtype=float)
        start = np.array([lam0, gamma0] * (stage.dim // 2), dtype=float) if x0 is None else \
            np.asarray(x0, dtype=float)
        if start.shape != (stage.dim,):
            raise OptimizationError(f"x0 has shape {start.shape}; stage {si} needs ({stage.dim},): {stage.names()}")
        if np.any(start < sb[:, 0]) or np.any(start > sb[:, 1]):
            raise OptimizationError(f"x0 {start.tolist()} lies outside the bounds {sb.tolist()}")
        desc = f"{layout}/{criterion}/{switch} stage {si + 1}/{len(stages)}"
        ts0 = time.perf_counter()
        xb, it, ok, msg = _run_stage(obj, start, sb, method, rng, maxiter, popsize, xatol, fatol,
                                     progress, desc, callback)
        n_basin = (32 if method == "nelder-mead" else 0) if basin_check is None else int(basin_check)
        basin = _basin_check(obj, xb, sb, n_basin, seed if isinstance(seed, int) else None) if n_basin > 0 else None
        if basin is not None and basin["better_elsewhere"]:
            msg += (f"; a coarse scan of the box found a lower cost ({basin['grid_best_fun']:.4g} against "
                    f"{basin['fun']:.4g}) at {np.round(basin['grid_best_x'], 4).tolist()}"
                    + (", in another basin" if basin["other_basin"] else ""))
        on_b = gains_on_bounds(xb, stage.names(), sb)
        if on_b:
            msg += "; " + _bounds_message(xb, stage.names(), sb)
        lam_b, gamma_b = stage.apply(xb[None], lam, gamma)
        stage_ctl = obj.controller(xb[None])
        stage_run = simulate(arm, ref, stage_ctl, **{**sim_kwargs, "record": "metrics"})
        stage_metrics = stage_run.metrics()
        if stage.space == "tool":
            stage_fun = stage_metrics[criterion]
        else:
            stage_fun = float(np.sum(np.array(stage_metrics[f"{criterion}_joint"])[list(stage.score_loops)]))
        sub_results.append(OptimizeResult(
            x=xb, x_names=stage.names(), fun=float(stage_fun), nfev=obj.nfev, nit=it, success=ok,
            message=msg, history=obj.history, loops=[i + 1 for i in stage.loops], space=stage.space,
            controller=stage_ctl.select(0, n), metrics=stage_metrics, settings=stage_run.settings,
            wall_time=time.perf_counter() - ts0, on_bounds=on_b, basin=basin))
        nfev += obj.nfev
        nit += it
        success &= ok
        messages.append(msg)
        if layout != "joint-per-loop":  # joint-per-loop: each loop against the start gains
            lam, gamma = lam_b[0], gamma_b[0]
    if layout == "joint-per-loop":
        for stage, sr in zip(stages, sub_results):
            i = stage.loops[0]
            lam[i], gamma[i] = sr.x
    controller = VSC(lam.copy(), gamma.copy(), k_sigma, delta, switch)
    if layout == "joint-per-loop":  # every loop at its own optimum: a run no stage made
        final_settings = simulate(arm, ref, controller, **{**sim_kwargs, "record": "metrics"})
        metrics = final_settings.metrics()
        final_settings = final_settings.settings
    else:  # the last stage's run already is the tuned controller's
        metrics = sub_results[-1].metrics
        final_settings = sub_results[-1].settings
    if layout == "shared":
        x = np.array([lam[0], gamma[0]])
        x_names = ["lam", "gamma"]
    else:
        x = np.ravel(np.column_stack([lam, gamma]))
        x_names = [f"{g}_{i + 1}" for i in range(n) for g in ("lam", "gamma")]
    final_space = "joint" if layout == "joint-per-loop" else (stages[-1].space)
    if final_space == "tool":
        fun = metrics[criterion]
    else:
        fun = float(np.sum(metrics[f"{criterion}_joint"]))
    on_bounds = list(dict.fromkeys(nm for sr in sub_results for nm in sr.on_bounds))
    basins = [sr.basin for sr in sub_results if sr.basin is not None]
    return OptimizeResult(
        x=x, x_names=x_names, fun=float(fun), nfev=nfev, nit=nit, success=success,
        on_bounds=on_bounds, basin=basins[-1] if basins else None,
        message="; ".join(messages), history=[h for sr in sub_results for h in sr.history],
        controller=controller, metrics=metrics, stages=sub_results, layout=layout,
        criterion=criterion, space=final_space, switch=switch, method=method,
        settings={"k_sigma": k_sigma, "delta": delta, "lam0": lam0, "gamma0": gamma0,
                  "bounds": b, "seed": seed, "maxiter": maxiter, "popsize": popsize,
                  "ew_max_limit": ew_max_limit, "chattering_limit": chattering_limit,
                  "simulation": final_settings},
        wall_time=time.perf_counter() - t0,
    )


def _optimize_task(kwargs: dict) -> OptimizeResult:
    kwargs = dict(kwargs)
    kwargs.setdefault("threads", 1)
    kwargs.setdefault("progress", False)
    return optimize(**kwargs)


def optimize_many(tasks: list[dict], executor=None, max_workers: int | None = None,
                  progress: bool | None = None, on_result=None):
    """Run several :func:`optimize` calls through a ``concurrent.futures.Executor``.

    Args:
        tasks: keyword arguments of each :func:`optimize` call (``arm`` and
            ``ref`` included; both pickle).
        executor: any ``concurrent.futures.Executor`` (a dask
            ``Client.get_executor()`` for a cluster); default: a process pool
            (spawned workers, one simulation thread each) on this machine.
        max_workers: for the default pool (default: the number of cores).
        progress: one bar over the tasks (default: when stderr is a terminal).
        on_result: called as ``on_result(index, result)`` as each one finishes.

    Returns:
        the results in the order of ``tasks``.
    """
    import concurrent.futures as cf
    import multiprocessing as mp
    import os

    own = executor is None
    if own:
        workers = max_workers or min(len(tasks), os.cpu_count() or 1)
        executor = cf.ProcessPoolExecutor(max_workers=max(1, workers), mp_context=mp.get_context("spawn"))
    if progress is None:
        progress = sys.stderr.isatty()
    bar = _progress(progress, len(tasks), "optimisations")
    try:
        futures = [executor.submit(_optimize_task, t) for t in tasks]
        index = {f: i for i, f in enumerate(futures)}
        results = [None] * len(tasks)
        for f in cf.as_completed(futures):
            results[index[f]] = f.result()
            if on_result is not None:
                on_result(index[f], results[index[f]])
            if bar is not None:
                bar.update(1)
        return results
    finally:
        if bar is not None:
            bar.close()
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
