"""Tuning a controller's parameters with the paper's criteria (eqs. 7-10).

One entry point, :func:`optimize`, in scipy's spirit: a ``method=`` switch,
``bounds``, a ``seed``, and one documented result type, :class:`TuningResult`
(a :class:`scipy.optimize.OptimizeResult`).

Any controller can be tuned by parameter name (``controller=..., tune=(...)``);
the default is the paper's VSC with λ and γ free. Layouts (which loops are
free, and what they are scored on):

``shared``          one value of each tuned parameter for all loops (Tables 3-4);
``per-loop``        one value per loop, one cost;
``joint-per-loop``  loop i's parameters minimise the criterion of its own motor
                    error e_i, the other loops at the start values (Tables
                    1-2); the tuned controller has every loop at its own optimum;
``mixed``           the joint loops (default: the last) tuned as in
                    ``joint-per-loop``, then the tool loops (default: the
                    others) per loop on the tool-space criterion with the
                    joint loops fixed (Tables 5-6).

Every cost evaluation of a population is ONE batched :func:`pinvsc.simulate`
call (:mod:`pinvsc.tuning.objective`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping

import numpy as np
from scipy.optimize import OptimizeResult

from pinvsc.sim import acceptance
from pinvsc import checks
from pinvsc.control import PAPER_DELTA, PAPER_GAMMA, PAPER_K_SIGMA, PAPER_LAMBDA, SWITCHES, VSC, Controller
from pinvsc.sim.integrals import criteria
from pinvsc.errors import ChoiceError, OptimizationError, ParameterError
from pinvsc.tuning.arguments import optimize_args
from pinvsc.tuning.evidence import checks_block
from pinvsc.tuning.objective import Objective, Stage, at_supply, bounds_message, gains_on_bounds, method_name, run_search
from pinvsc.tuning.objective import CONSTRAINABLE, check_constraints as _constraints  # noqa: F401 (CONSTRAINABLE re-exported)
from pinvsc.tuning.objective import basin_check as scan_basin
from pinvsc.paths.reference import Reference
from pinvsc.model.robot import Robot
from pinvsc.model.limits import limit_violations
from pinvsc.sim.loop import SIMULATE_KEYWORDS, simulate

SPACES = ("tool", "joint")
LAYOUTS = ("shared", "per-loop", "joint-per-loop", "mixed")
METHODS = ("nelder-mead", "differential-evolution")
# The solver knobs ``options=`` may carry for the built-in methods, with their keywords' defaults.
OPTION_DEFAULTS = {"maxiter": None, "popsize": 10, "xatol": 1e-3, "fatol": 1e-4}
DEFAULT_BOUNDS = dict(VSC.bounds)  # the VSC's; each controller class carries its own


class TuningResult(OptimizeResult):
    """The result of :func:`optimize` (a :class:`scipy.optimize.OptimizeResult`).

    Attributes:
        x: the tuned values, ``(dim,)``, named in ``x_names``.
        x_names: ``lam``, ``gamma`` (shared) or ``lam_1``, ``gamma_1`` ... (per loop).
        fun: the criterion at ``x`` (tool space: of e_w; joint space: summed over the scored loops).
        nfev: runs simulated; nit: iterations; success, message: as scipy's
            (the message also says when an optimum sits on a bound);
            status: scipy-like, 0 converged, 1 stopped on the evaluation
            budget, 3 every point diverged (the worst stage's).
        constraints: the constraints the search kept (``metric -> limit``;
            by default :func:`pinvsc.sim.acceptance.default_constraints`).
        checks: the verdict on the tuned gains over the path and the hold
            (:func:`pinvsc.sim.acceptance.verdict` plus the figures it rests on:
            what ``pinvsc optimize`` prints).
        history: ``(nfev, best so far)`` pairs of every stage.
        controller: the tuned controller (K = 1).
        metrics: its run's metrics (:meth:`SimResult.metrics`).
        stages: one :class:`TuningResult` per search (with ``loops``, ``space``).
        on_bounds: names of the tuned values that lie on a search bound.
        limits: sentences naming each joint whose peak torque or current at
            the optimum exceeds its limit (:func:`pinvsc.model.limits.limit_violations`);
            constrain ``effort_ratio_max`` / ``current_ratio_max`` to 1 to
            keep the search inside them.
        basin: the coarse scan of the box after the search (see
            :func:`pinvsc.tuning.objective.basin_check`), or None.
        layout, criterion, space, switch, method, tune: what was asked.
        settings: the search's settings and the simulation settings.
        wall_time: seconds.
    """

    def __repr__(self) -> str:  # scipy's repr fails on an empty nested dict
        return (f"TuningResult({', '.join(f'{n}={v:.6g}' for n, v in zip(self.x_names, self.x))}, "
                f"fun={self.fun:.6g}, success={self.success}, nfev={self.nfev})")

    def to_json(self) -> dict:
        """Every attribute, JSON-ready (what ``results.json`` stores)."""
        hist = np.array(self.history, dtype=float).reshape(-1, 2)
        out = {"x": [float(v) for v in self.x], "x_names": list(self.x_names), "fun": float(self.fun),
               "nfev": int(self.nfev), "nit": int(self.nit), "success": bool(self.success),
               "message": str(self.message), "controller": self.controller.describe(), "metrics": self.metrics,
               "on_bounds": list(self.on_bounds), "limits": list(self.get("limits", [])),
               "basin": self.basin, "wall_time_s": float(self.wall_time),
               "history": hist.tolist(), "status": int(self.get("status", 0)),
               "constraints": dict(self.get("constraints", {})), "checks": self.get("checks")}
        for key in ("layout", "criterion", "space", "switch", "method", "settings", "loops"):
            if key in self:
                out[key] = self[key]
        if "tune" in self:
            out["tune"] = list(self.tune)
        if "stages" in self:
            out["stages"] = [s.to_json() for s in self.stages]
        return out


def _check_choice(name, value, valid):
    # every choice is a name: anything else (an array, which `in` cannot compare) is refused as such
    if not isinstance(value, str) or value not in valid:
        raise ChoiceError(name, value, valid)


def _stages(layout: str, space: str | None, n: int, tool_loops, joint_loops, tune, warm: bool = False):
    """The searches a layout runs, in order.

    ``warm``: per-loop tool searches (``per-loop``, and ``mixed``'s tool
    loops) start from a shared search over the same loops, so that per-loop
    tuning can only improve on shared gains.
    """
    if layout in ("shared", "per-loop"):
        loops = tuple(range(n))
        last = Stage(loops, layout == "shared", space or "tool", loops, tune)
        return ([Stage(loops, True, space or "tool", loops, tune)] if warm and layout == "per-loop" else []) + [last]
    if layout == "joint-per-loop":
        if space not in (None, "joint"):
            raise ParameterError(
                f"layout='joint-per-loop' tunes each loop on its own joint error; space={space!r} "
                "does not apply (use space='joint' or leave it out)")
        return [Stage((i,), False, "joint", (i,), tune) for i in range(n)]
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
    return [Stage((i,), False, "joint", (i,), tune) for i in joint_loops] + (
        [Stage(tool_loops, True, "tool", tool_loops, tune)] if warm else []) + [
        Stage(tool_loops, False, "tool", tool_loops, tune)]


def _base_controller(controller, switch, lam0, gamma0, k_sigma, delta, tune):
    """The controller whose parameters are tuned, and the tuned names."""
    if controller is None:
        _check_choice("switch", switch, SWITCHES)
        controller = VSC(lam0, gamma0, k_sigma, delta, switch)
    elif not isinstance(controller, Controller):
        raise ParameterError(f"controller must be a pinvsc controller, got {type(controller).__name__}")
    tune = tuple(tune) if tune is not None else (("lam", "gamma") if {"lam", "gamma"} <= set(controller.params)
                                                 else tuple(controller.params))
    for name in tune:
        if name not in controller.params:
            raise ChoiceError("tuned parameter", name, controller.params)
    if not tune or len(set(tune)) != len(tune):
        raise ParameterError(f"tune={tune!r} must name distinct parameters of {type(controller).__name__}")
    return controller, tune


def _bounds(controller, tune, bounds) -> dict:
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


def _start_values(controller, tune, n, b, joint_gains, layout) -> dict:
    """Per-loop start values ``name -> (n,)`` of the tuned parameters, joint_gains applied."""
    G = controller.gains(n)
    if G.shape[1] != 1:
        raise ParameterError(f"the controller to tune must be one gain set, not a batch of {G.shape[1]}")
    base = {name: G[controller.params.index(name), 0].copy() for name in tune}
    for name in tune:
        lo, hi = b[name]
        if np.any(base[name] < lo) or np.any(base[name] > hi):
            values = np.unique(base[name])
            shown = f"{values[0]:g}" if values.size == 1 else str(values.tolist())
            raise OptimizationError(
                f"the start value {name}={shown} lies outside bounds[{name!r}] = ({lo}, {hi}); "
                "widen the bounds or give another start")
    for loop, values in dict(joint_gains or {}).items():
        if layout != "mixed":
            raise OptimizationError(f"joint_gains applies to layout='mixed' only, not {layout!r}")
        if not 0 <= int(loop) < n:
            raise OptimizationError(f"joint_gains loop {loop} does not exist: loops are 0..{n - 1}")
        if len(values) != len(tune):
            raise OptimizationError(f"joint_gains[{loop}] = {values!r} needs one value per tuned parameter {tune}")
        for name, v in zip(tune, values):
            base[name][int(loop)] = float(v)
    return base


def _stage_result(obj, stage, search, sb, basin, arm, ref, sim_kwargs, criterion, t0):
    """Simulate a stage's best point and pack the stage's :class:`TuningResult`."""
    x, nit, ok, msg, status = search
    ctl = obj.controller(x[None])
    run = simulate(arm, ref, ctl, **{**sim_kwargs, "record": "metrics"})
    m = run.metrics(demand_mm=obj.demand_mm)
    fun = m[criterion] if stage.space == "tool" else float(np.sum(np.array(m[f"{criterion}_joint"])[list(stage.score_loops)]))
    on_b = gains_on_bounds(x, stage.names(), sb)
    supply = float(arm.drive_arrays.voltage_limit.min())
    if basin is not None and basin["better_elsewhere"]:
        msg += (f"; a coarse scan of the box found a lower cost ({basin['grid_best_fun']:.4g} against "
                f"{basin['fun']:.4g}) at {np.round(basin['grid_best_x'], 4).tolist()}"
                + (", in another basin" if basin["other_basin"] else ""))
    if on_b:
        msg += "; " + bounds_message(x, stage.names(), sb, supply)
        on_b = [nm for nm, v in zip(stage.names(), x) if nm in on_b and not at_supply(nm, v, supply)]
    if m["diverged"]:
        ok, msg = False, msg + "; the run at the returned point diverged"
    limits = limit_violations(arm, m)
    if limits:
        msg += "; at the optimum " + "; ".join(limits)
    return TuningResult(
        x=x, x_names=stage.names(), fun=float(fun), nfev=obj.nfev, nit=nit, success=ok, message=msg, status=status,
        history=obj.history, loops=[i + 1 for i in stage.loops], space=stage.space,
        controller=ctl.select(0, arm.nv), metrics=m, settings=run.settings,
        wall_time=time.perf_counter() - t0, on_bounds=on_b, basin=basin, limits=limits)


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
    controller: Controller | None = None,
    tune=None,
    constraints: dict | None = None,
    default_constraints: bool = True,
    warm_start: bool = True,
    options: dict | None = None,
    **sim_kwargs,
) -> TuningResult:
    """Tune a controller's parameters by minimising an integral criterion.

    Args:
        arm, ref: the robot and the reference to follow.
        criterion: a registered criterion (``"IAE"``, ``"ISE"``, ``"ITAE"``,
            ``"ITSE"``, eqs. 7-10, or one added by :func:`pinvsc.sim.integrals.register_criterion`).
        space: ``"tool"`` (e_w, eq. 11) or ``"joint"`` (motor errors e_i, eq. 1;
            the sum over the scored loops). Default: the layout's own.
        switch: for the default VSC: ``"sign"`` or ``"sat"``.
        layout: see the module doc.
        method: ``"nelder-mead"`` (a simplex search from the start values, as
            MATLAB's fminsearch) or ``"differential-evolution"`` (global; each
            generation's whole population is one batched simulation), or a
            search of your own: a callable
            ``method(cost, x0, bounds, options) -> result``, called once per
            stage, where

            - ``cost(X)`` scores a population ``X (S, dim)`` (one point
              ``(dim,)`` is ``S = 1``) in ONE batched simulation and returns
              ``(S,)`` costs: the criterion scaled by its value at the start
              (the start scores 1), plus the constraints' penalties; a
              diverged run scores 1e12. Every point must be finite and
              inside ``bounds`` (else :class:`OptimizationError`);
            - ``x0 (dim,)`` is the stage's start, ``bounds (dim, 2)`` its
              box (rows ``lo, hi`` in the order of the result's ``x_names``);
            - ``options`` is a copy of ``options=``, plus ``maxiter`` and
              ``seed`` when those keywords are given;
            - ``result`` is a :class:`scipy.optimize.OptimizeResult` or any
              object (or dict) with ``x``, ``nit``, ``success``, ``message``
              and optionally ``status`` (default 0 when ``success``, else 1:
              stopped on its budget).

            The stage's ``x`` is the best point ``cost`` evaluated (the
            result's ``x`` when it evaluated none), ``nfev`` counts every
            run (the start's included), and ``method`` in the result is the
            function's ``module:qualname``. ``callback`` does not apply (the
            search is your loop); ``basin_check`` defaults to 0. Example:
            docs/controllers.md, "Your own search".
        bounds: ``{name: (lo, hi)}`` of the tuned parameters, finite with
            0 <= lo < hi <= 1e12 and hi/lo <= 1e12; default the controller
            class's ``bounds``. The start values must lie inside; the
            returned ``x`` always does.
        x0: start point of each stage (default: the controller's values).
        seed: for differential evolution and the basin scan (bit-identical reruns).
        ew_max_limit, chattering_limit: shorthands for
            ``constraints={"ew_max_mm": ..., "chattering_max_hz": ...}``
            (``ew_max_limit`` is the tracking demand).
        k_sigma, delta, lam0, gamma0: the default VSC's fixed and start values
            (the paper's non-optimal ones); ignored when ``controller`` is given.
        maxiter: Nelder-Mead: evaluations per stage (default 200 per tuned
            value: the budget scales with the number of gains); DE:
            generations (default 40, each of popsize x dim runs). A search
            that stops on it says so (``status`` 1, ``success`` False).
        popsize: DE population multiplier (population = popsize x dim).
        xatol, fatol: Nelder-Mead tolerances (fatol relative to the start cost;
            fatol is also DE's relative tolerance ``tol``).
        tool_loops, joint_loops: for ``layout="mixed"`` (0-based loop indices).
        joint_gains: for ``layout="mixed"``: ``{loop: (values of tune)}``
            already tuned in joint space; those joint stages are skipped.
        progress: a tqdm bar per stage (default: when stderr is a terminal).
        callback: passed to the scipy method.
        basin_check: after each search, score this many points spread over
            the box (one batched run) and report in ``basin`` whether a
            better point lies in another basin (default 32 for Nelder-Mead,
            0 to skip).
        controller: the controller to tune (K = 1); default the paper's VSC.
        tune: the names of its parameters to tune (default ``lam``, ``gamma``
            where the controller has them, else all its parameters).
        constraints: ``{metric: limit}``: a metric of
            :meth:`SimResult.metrics_arrays` (per run) that must stay <= limit,
            e.g. ``{"ew_max_mm": 0.5, "chattering_max_hz": 5}`` (penalties),
            merged over the defaults; a limit of None switches that default off.
        default_constraints: keep, over the path and the reference's hold,
            the tracking demand (``ew_max_mm`` <= :data:`pinvsc.sim.acceptance.DEMAND_MM`
            or the given ``ew_max_mm``), no chattering (<= :data:`pinvsc.sim.acceptance.CHATTERING_HZ`
            reversals/s on every motor;
            for the sign law reported, not constrained), settled in the hold
            and inside the drives' current and effort limits
            (:func:`pinvsc.sim.acceptance.default_constraints`). False: only
            ``constraints`` (the paper's own problem, as its study runs it).
        warm_start: per-loop tool searches (``per-loop``, ``mixed``) start
            from a shared search's optimum, so that they can only improve
            on shared gains (False: from the start values, as the paper's
            Tables 5-6; ignored when ``x0`` is given).
        options: solver knobs as one dict. For the built-in methods its keys
            are ``maxiter``, ``popsize``, ``xatol``, ``fatol`` (the keywords
            of the same names; another key is a :class:`ParameterError`);
            a knob given both ways with different values is a
            :class:`ParameterError` (a keyword left at its default yields
            to ``options``). For a callable ``method`` any keys go through
            to it.
        **sim_kwargs: passed to :func:`pinvsc.simulate` (``settings``,
            ``sample_period``, ``delay``, ``sensor`` ...; default the arm's own);
            an unknown keyword raises :class:`ParameterError` listing the valid ones.

    ``success`` is False when no point the search evaluated converged or when
    the returned point's run diverged.

    Returns:
        :class:`TuningResult`.
    """
    maxiter, popsize, xatol, fatol, search_options = _knobs(
        method, options, dict(maxiter=maxiter, popsize=popsize, xatol=xatol, fatol=fatol), seed, callback)
    loops = optimize_args(arm, ref, dict(
        seed=seed, maxiter=maxiter, popsize=popsize, basin_check=basin_check, xatol=xatol, fatol=fatol,
        progress=progress, callback=callback, tune=tune, bounds=bounds, joint_gains=joint_gains,
        tool_loops=tool_loops, joint_loops=joint_loops), sim_kwargs, SIMULATE_KEYWORDS)
    tool_loops, joint_loops = loops["tool_loops"], loops["joint_loops"]
    _check_choice("criterion", criterion, criteria())
    if space is not None:
        _check_choice("space", space, SPACES)
    _check_choice("layout", layout, LAYOUTS)
    if not callable(method):
        _check_choice("method", method, METHODS)
    base_ctl, tune = _base_controller(controller, switch, lam0, gamma0, k_sigma, delta, tune)
    b = _bounds(base_ctl, tune, bounds)
    checks.flag("default_constraints", default_constraints)
    checks.flag("warm_start", warm_start)
    demand = _constraints(constraints, ew_max_limit, chattering_limit).get("ew_max_mm")  # the given ones, checked
    cons = _constraints(constraints, ew_max_limit, chattering_limit,
                        _defaults(base_ctl, ref, demand) if default_constraints else None)
    n = arm.nv
    base = _start_values(base_ctl, tune, n, b, joint_gains, layout)
    stages = _stages(layout, space, n, tool_loops, joint_loops, tune, warm=warm_start and x0 is None)
    if joint_gains:
        skip = {int(k) for k in joint_gains}
        stages = [st for st in stages if not (st.space == "joint" and st.loops[0] in skip)]
    progress = sys.stderr.isatty() if progress is None else progress
    rng = np.random.default_rng(seed) if method == "differential-evolution" else None
    n_basin = (32 if method == "nelder-mead" else 0) if basin_check is None else int(basin_check)
    t0 = time.perf_counter()
    subs, start_base = [], {k: v.copy() for k, v in base.items()}
    for si, stage in enumerate(stages):
        ts0 = time.perf_counter()
        obj = Objective(arm, ref, stage, criterion, base_ctl, {k: v.copy() for k, v in base.items()}, cons, sim_kwargs)
        sb = np.array([b[name] for name in (stage.tune if stage.shared else [t for _ in stage.loops for t in stage.tune])],
                      dtype=float)
        start = _stage_start(stage, base, x0, sb, si)
        search = run_search(obj, start, sb, method, rng, maxiter, popsize, xatol, fatol, progress,
                            f"{layout}/{criterion} stage {si + 1}/{len(stages)}", callback, search_options)
        basin = (scan_basin(obj, search[0], sb, n_basin, seed if isinstance(seed, int) else None)
                 if n_basin > 0 else None)
        subs.append(_stage_result(obj, stage, search, sb, basin, arm, ref, sim_kwargs, criterion, ts0))
        tuned = stage.apply(search[0][None], obj.base)
        if layout != "joint-per-loop":  # joint-per-loop: each loop against the start values
            base = {k: v[0] for k, v in tuned.items()}
    return _final(arm, ref, base_ctl, tune, layout, stages, subs, start_base, base, criterion,
                  method_name(method), switch,
                  b, cons, seed, maxiter, popsize, sim_kwargs, t0)


def _differs(a, b) -> bool:
    """``a != b`` for any two values (arrays and odd objects included)."""
    if a is b:
        return False
    try:
        return not bool(a == b)
    except Exception:  # noqa: BLE001 (an array's ambiguous truth, a broken __eq__)
        return True


def _knobs(method, options, given: dict, seed, callback):
    """The solver knobs (``maxiter``, ``popsize``, ``xatol``, ``fatol``) from the keywords
    ``given`` and ``options``, and the options a callable ``method`` receives (else None)."""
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
    knobs = dict(given)
    for key, default in OPTION_DEFAULTS.items():
        if key not in options:
            continue
        if _differs(given[key], default) and _differs(given[key], options[key]):
            raise ParameterError(f"{key} is given twice: {key}={given[key]!r} and options[{key!r}]="
                                 f"{options[key]!r}; give it once")
        knobs[key] = options[key]
    search_options = None
    if own:
        if callback is not None:
            raise ParameterError("callback applies to the built-in methods; a method of your own is its own "
                                 "loop (see its cost function)")
        if "seed" in options and seed is not None and _differs(seed, options["seed"]):
            raise ParameterError(f"seed is given twice: seed={seed!r} and options['seed']={options['seed']!r}; "
                                 "give it once")
        search_options = dict(options)
        if knobs["maxiter"] is not None:
            search_options["maxiter"] = knobs["maxiter"]
        if seed is not None:
            search_options.setdefault("seed", seed)
    return knobs["maxiter"], knobs["popsize"], knobs["xatol"], knobs["fatol"], search_options


def _defaults(controller, ref, demand: float | None) -> dict:
    """The default constraints for this controller and reference, at the demand the caller gives (or the default)."""
    return acceptance.default_constraints(acceptance.DEMAND_MM if demand is None else demand,
                                          getattr(controller, "switch", None), ref.hold)


def _stage_start(stage, base, x0, sb, si) -> np.ndarray:
    if x0 is None:
        start = np.array([base[name][stage.loops[0]] for name in stage.tune] if stage.shared else
                         [base[name][i] for i in stage.loops for name in stage.tune], dtype=float)
    else:
        try:
            start = np.asarray(x0, dtype=float)
        except (TypeError, ValueError):
            raise OptimizationError(f"x0={x0!r} is not an array of numbers") from None
    if start.shape != (stage.dim,):
        raise OptimizationError(f"x0 has shape {start.shape}; stage {si} needs ({stage.dim},): {stage.names()}")
    if not np.all(np.isfinite(start)):
        raise OptimizationError(f"x0={start.tolist()} must be finite (no NaN or inf)")
    if np.any(start < sb[:, 0]) or np.any(start > sb[:, 1]):
        raise OptimizationError(f"x0 {start.tolist()} lies outside the bounds {sb.tolist()}")
    return start


def _final(arm, ref, base_ctl, tune, layout, stages, subs, start_base, base, criterion, method, switch, b, cons,
           seed, maxiter, popsize, sim_kwargs, t0) -> TuningResult:
    """The tuned controller of all stages and the whole result."""
    n = arm.nv
    if layout == "joint-per-loop":  # every loop at its own optimum
        base = {k: v.copy() for k, v in start_base.items()}
        for stage, sr in zip(stages, subs):
            for p, name in enumerate(tune):
                base[name][stage.loops[0]] = sr.x[p]
    controller = base_ctl.replace(**{k: np.asarray(v, dtype=float).copy() for k, v in base.items()})
    if layout == "joint-per-loop":  # a run no stage made
        run = simulate(arm, ref, controller, **{**sim_kwargs, "record": "metrics"})
        metrics, sim_settings = run.metrics(demand_mm=cons.get("ew_max_mm")), run.settings
    else:  # the last stage's run already is the tuned controller's
        metrics, sim_settings = subs[-1].metrics, subs[-1].settings
    if layout == "shared":
        x, x_names = np.array([base[name][0] for name in tune]), list(tune)
    else:
        x = np.array([base[name][i] for i in range(n) for name in tune])
        x_names = [f"{g}_{i + 1}" for i in range(n) for g in tune]
    space = "joint" if layout == "joint-per-loop" else stages[-1].space
    fun = metrics[criterion] if space == "tool" else float(np.sum(metrics[f"{criterion}_joint"]))
    basins = [sr.basin for sr in subs if sr.basin is not None]
    status = max(sr.status for sr in subs)
    on_bounds = list(dict.fromkeys(nm for sr in subs for nm in sr.on_bounds))
    return TuningResult(
        x=x, x_names=x_names, fun=float(fun), nfev=sum(sr.nfev for sr in subs), nit=sum(sr.nit for sr in subs),
        success=all(sr.success for sr in subs), message="; ".join(sr.message for sr in subs), status=status,
        constraints=cons, checks=checks_block(metrics, cons, status, on_bounds, base_ctl, ref),
        history=[h for sr in subs for h in sr.history], controller=controller, metrics=metrics, stages=subs,
        on_bounds=on_bounds,
        basin=basins[-1] if basins else None, limits=limit_violations(arm, metrics),
        layout=layout, criterion=criterion, space=space,
        switch=getattr(base_ctl, "switch", None), method=method, tune=tune,
        settings={"controller0": base_ctl.describe(), "bounds": b, "constraints": cons, "seed": seed,
                  "maxiter": maxiter, "popsize": popsize, "simulation": sim_settings,
                  **({"k_sigma": base_ctl.k_sigma.tolist(), "delta": base_ctl.delta.tolist()}
                     if isinstance(base_ctl, VSC) else {})},
        wall_time=time.perf_counter() - t0)


