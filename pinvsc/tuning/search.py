"""Tuning a controller's parameters with the paper's criteria (eqs. 7-10).

One entry point, :func:`optimize`, in scipy's shape: the thing to tune
(``controller=``, which carries its own fixed values and start), a
``method=`` (a name or a callable), ``bounds``, ``constraints`` and the
solver's knobs in ``options=``, and one documented result type,
:class:`~pinvsc.tuning.result.TuningResult` (a :class:`scipy.optimize.OptimizeResult`).

Any controller can be tuned by parameter name (``controller=..., tune=(...)``);
the default is the paper's VSC with λ and γ free. Layouts (which loops are
free, and what they are scored on; :mod:`pinvsc.tuning.layouts`):

``shared``          one value of each tuned parameter for all loops (Tables 3-4);
``per-loop``        one value per loop, one cost;
``joint-per-loop``  loop i's parameters minimise the criterion of its own motor
                    error e_i, the other loops at the start values (Tables
                    1-2); the tuned controller has every loop at its own optimum;
``mixed``           the joint loops (default: the last) tuned as in
                    ``joint-per-loop``, then the tool loops (default: the
                    others) per loop on the tool-space criterion with the
                    joint loops fixed (Tables 5-6); ``MixedLayout(tool_loops=,
                    joint_loops=, joint_gains=)`` says which, and which joint
                    loops are tuned already.

Every cost evaluation of a population is ONE batched :func:`pinvsc.simulate`
call (:mod:`pinvsc.tuning.objective`); the searches are :mod:`pinvsc.tuning.methods`.
"""

from __future__ import annotations

import inspect
import sys
import time

import numpy as np

from pinvsc import checks
from pinvsc.control import VSC, Controller
from pinvsc.errors import ChoiceError
from pinvsc.model.robot import Robot
from pinvsc.paths.reference import Reference
from pinvsc.sim import acceptance
from pinvsc.sim.integrals import criteria
from pinvsc.sim.settings import SimSettings
from pinvsc.tuning.arguments import base_controller, check_inputs, refuse_moved, search_bounds, solver_options
from pinvsc.tuning.feasibility import START_SCAN_POINTS
from pinvsc.tuning.layouts import MixedLayout, layout_of, plan, stage_bounds, stage_start, start_values, with_shares
from pinvsc.tuning.objective import Objective, check_constraints
# re-exported: the choices and tables callers read here (scenario files, the command line, tests)
from pinvsc.tuning.arguments import OPTION_DEFAULTS  # noqa: F401
from pinvsc.tuning.layouts import LAYOUTS, SPACES  # noqa: F401
from pinvsc.tuning.methods import METHODS, method_name, run_search  # noqa: F401
from pinvsc.tuning.objective import CONSTRAINABLE, Stage, gains_on_bounds  # noqa: F401
from pinvsc.tuning.objective import basin_check as scan_basin
from pinvsc.tuning.result import Problem, TuningResult, final_result, stage_result

DEFAULT_BOUNDS = dict(VSC.bounds)  # the VSC's (kept for scripts); each controller class carries its own


def _check_choice(name, value, valid):
    # every choice is a name: anything else (an array, which `in` cannot compare) is refused as such
    if not isinstance(value, str) or value not in valid:
        raise ChoiceError(name, value, valid)


def _constraints(constraints, default_constraints, controller, ref) -> dict:
    """The given constraints over the defaults (at the demand the caller gives, or the default)."""
    checks.flag("default_constraints", default_constraints)
    if not default_constraints:
        return check_constraints(constraints)
    demand = check_constraints(constraints).get("ew_max_mm")  # the given ones, checked
    return check_constraints(constraints, acceptance.default_constraints(
        acceptance.DEMAND_MM if demand is None else demand, hold=ref.hold, switches=controller.switches_by_design()))


def search_constraints(controller, ref, constraints=None, default_constraints: bool = True) -> dict:
    """The constraints :func:`optimize` keeps for ``controller`` on ``ref`` (``constraints`` over the
    defaults, as ``optimize`` merges them): what ``pinvsc simulate`` judges a run against too."""
    return _constraints(constraints, default_constraints, controller, ref)


def _search_knobs(knobs: dict, method) -> dict:
    """The knobs each search reads: the progress bar, DE's generator, the start scan's points and seed."""
    seed = knobs["seed"]
    n_scan = ((START_SCAN_POINTS if method == "nelder-mead" else 0) if knobs["start_scan"] is None
              else int(knobs["start_scan"]))
    return {**knobs, "progress": sys.stderr.isatty() if knobs["progress"] is None else knobs["progress"],
            "seed": np.random.default_rng(seed) if method == "differential-evolution" else None,
            "start_scan": n_scan, "scan_seed": seed if isinstance(seed, int) else None}


def optimize(
    arm: Robot,
    ref: Reference,
    controller: Controller | None = None,
    *,
    criterion: str = "ITAE",
    space: str | None = None,
    layout: str | MixedLayout = "shared",
    tune=None,
    bounds=None,
    x0=None,
    constraints: dict | None = None,
    default_constraints: bool = True,
    method="nelder-mead",
    options: dict | None = None,
    settings: SimSettings | None = None,
    sensor=None,
    **moved,
) -> TuningResult:
    """Tune a controller's parameters by minimising an integral criterion.

    Args:
        arm, ref: the robot and the reference to follow.
        controller: the controller to tune (K = 1): its values are the start
            of the search and the fixed values of the parameters not tuned
            (e.g. ``VSC(switch="sign", k_sigma=0.02)``); default the paper's
            ``VSC(switch="sat")`` at its non-optimal gains.
        criterion: a registered criterion (``"IAE"``, ``"ISE"``, ``"ITAE"``,
            ``"ITSE"``, eqs. 7-10, or one added by :func:`pinvsc.sim.integrals.register_criterion`).
        space: ``"tool"`` (e_w, eq. 11), ``"joint"`` (motor errors e_i, eq. 1;
            the sum over the scored loops) or ``"pose"`` (the pose error
            e_p = sqrt(e_w^2 + (L e_r)^2), position and orientation, L =
            ``settings.pose_length``, default 0.1 m/rad; the metrics'
            ``NAME_pose``). Default: the layout's own. ``"pose"`` applies
            where ``"tool"`` does (``shared``, ``per-loop``, ``mixed``'s tool loops).
        layout: a name (see the module doc) or a :class:`~pinvsc.tuning.layouts.MixedLayout`
            (``"mixed"`` with its tool loops, joint loops and joint gains already tuned).
        tune: the names of the controller's parameters to tune (default the
            class's :meth:`~pinvsc.control.base.Controller.tuned_by_default`: the
            VSC's ``lam``, ``gamma``; super-twisting's ``lam``, ``alpha``,
            ``beta``; PD's ``kp``, ``kd``; a class without ``default_tune``: all
            its parameters).
        bounds: ``{name: (lo, hi)}`` of the tuned parameters, finite with
            0 <= lo < hi <= 1e12 and hi/lo <= 1e12; default the controller
            class's ``bounds``. The start values must lie inside; the
            returned ``x`` always does. A voltage gain (the class's
            ``voltages``, the VSC's ``gamma``) shared by several loops is the
            value on the strongest drive: loop j gets ``value * U_max_j / max U_max``
            (on an arm whose drives have one U_max, the value itself).
        x0: start point of each stage (default: the controller's values).
        constraints: ``{metric: limit}``: a metric of
            :meth:`SimResult.metrics_arrays` (per run) that must stay <= limit,
            e.g. ``{"ew_max_mm": 0.5, "chattering_max_hz": 5}`` (penalties),
            merged over the defaults; a limit of None switches that default off.
            ``ew_max_mm`` is the tracking demand.
        default_constraints: keep, over the path and the reference's hold,
            the tracking demand (``ew_max_mm`` <= :data:`pinvsc.sim.acceptance.DEMAND_MM`
            or the given ``ew_max_mm``), no chattering (<= :data:`pinvsc.sim.acceptance.CHATTERING_HZ`
            reversals/s on every motor; for the sign law reported, not
            constrained), settled in the hold and inside the drives' current
            and effort limits (:func:`pinvsc.sim.acceptance.default_constraints`).
            False: only ``constraints`` (the paper's own problem, as its study runs it).
        method: ``"nelder-mead"`` (a simplex search from the start values, as
            MATLAB's fminsearch), ``"differential-evolution"`` (global; each
            generation's whole population is one batched simulation), or a
            search of your own (see below).
        options: the knobs, as scipy's ``minimize(options=)``; for the
            built-in methods another key is a :class:`ParameterError`:

            - ``maxiter``: Nelder-Mead: evaluations per stage (default 200 per
              tuned value); DE: generations (default 40, each of popsize x dim
              runs). A search that stops on it says so (``status`` 1, ``success`` False);
            - ``popsize``: DE population multiplier (population = popsize x dim; 10);
            - ``xatol``, ``fatol``: Nelder-Mead tolerances (1e-3, 1e-4; fatol
              relative to the start cost, and DE's relative tolerance ``tol``);
            - ``seed``: for differential evolution and the basin scan (bit-identical reruns);
            - ``start_scan``: when a stage's start point misses a constraint (or
              diverges), score this many points spread over the box first (one
              batched run) and start from the best feasible one (default 32 for
              Nelder-Mead, else 0); the result's ``start_scan`` says what it did;
            - ``basin_check``: after each search, score this many points spread
              over the box (one batched run) and report in ``basin`` whether a
              better point lies in another basin (default 32 for Nelder-Mead, else 0);
            - ``warm_start``: per-loop tool searches (``per-loop``, ``mixed``)
              start from a shared search's optimum, so that they can only
              improve on shared gains (default True; False: from the start
              values, as the paper's Tables 5-6; ignored when ``x0`` is given);
            - ``callback``: passed to the scipy method;
            - ``progress``: a tqdm bar per stage (default: when stderr is a terminal).
        settings: the :class:`pinvsc.SimSettings` of every run (default the
            arm's own, ``arm.sim_settings``; one field changed:
            ``dataclasses.replace(arm.sim_settings, sample_period=1e-3)``).
        sensor: what the controller measures (:class:`pinvsc.Sensor`; default perfect).
        **moved: a keyword of the old signature (``switch``, ``maxiter``,
            ``ew_max_limit``, ``sample_period`` ...) is a :class:`ParameterError`
            saying where it goes now.

    A search of your own is a callable ``method(cost, x0, bounds, options) -> result``,
    called once per stage, where

    - ``cost(X)`` scores a population ``X (S, dim)`` (one point ``(dim,)`` is
      ``S = 1``) in ONE batched simulation and returns ``(S,)`` costs: the
      criterion scaled by its value at the start (the start scores 1), plus
      the constraints' penalties; a diverged run scores 1e12. Every point must
      be finite and inside ``bounds`` (else :class:`OptimizationError`);
    - ``x0 (dim,)`` is the stage's start, ``bounds (dim, 2)`` its box (rows
      ``lo, hi`` in the order of the result's ``x_names``);
    - ``options`` is a copy of ``options=`` without the keys optimize reads
      itself (``basin_check``, ``warm_start``, ``progress``; ``callback`` is
      refused: the search is your loop);
    - ``result`` is a :class:`scipy.optimize.OptimizeResult` or any object (or
      dict) with ``x``, ``nit``, ``success``, ``message`` and optionally
      ``status`` (default 0 when ``success``, else 1: stopped on its budget).

    The stage's ``x`` is the best point ``cost`` evaluated (the result's ``x``
    when it evaluated none), ``nfev`` counts every run (the start's included),
    and ``method`` in the result is the function's ``module:qualname``;
    ``basin_check`` defaults to 0. Example: docs/controllers.md, "Your own search".

    ``success`` is False when no point the search evaluated converged, when
    the returned point's run diverged, or when it misses a constraint: then
    ``status`` is 4 (infeasible) and ``message`` names the constraints missed,
    by how much, and what would help.

    Returns:
        :class:`~pinvsc.tuning.result.TuningResult`.
    """
    refuse_moved("optimize", moved, KEYWORDS)
    check_inputs(arm, ref, tune, bounds, settings, sensor)
    knobs, own_options = solver_options(method, options)
    _check_choice("criterion", criterion, criteria())
    if space is not None:
        _check_choice("space", space, SPACES)
    layout, mixed = layout_of(layout)
    mixed = mixed.checked(arm.nv) if mixed is not None else None
    if not callable(method):
        _check_choice("method", method, METHODS)
    base_ctl, tune = base_controller(controller, tune)
    b = search_bounds(base_ctl, tune, bounds)
    cons = _constraints(constraints, default_constraints, base_ctl, ref)
    base = start_values(base_ctl, tune, arm.nv, b, mixed.joint_gains if mixed is not None else None)
    stages = with_shares(plan(layout, mixed, space, arm.nv, tune, warm=knobs["warm_start"] and x0 is None),
                         base_ctl, arm.drive_arrays.voltage_limit)
    seed = knobs["seed"]
    search_knobs = _search_knobs(knobs, method)
    n_basin = (32 if method == "nelder-mead" else 0) if knobs["basin_check"] is None else int(knobs["basin_check"])
    problem = Problem(arm, ref, base_ctl, tune, layout, criterion, method_name(method), b, cons, knobs,
                      settings, sensor)
    t0 = time.perf_counter()
    subs, start_base, running = [], {k: v.copy() for k, v in base.items()}, None
    try:
        for si, stage in enumerate(stages):
            ts0 = time.perf_counter()
            obj = Objective(arm, ref, stage, criterion, base_ctl, {k: v.copy() for k, v in base.items()}, cons,
                            settings, sensor)
            running = (stage, obj)
            sb = stage_bounds(stage, b)
            search = run_search(obj, stage_start(stage, base, x0, sb, si), sb, method, search_knobs,
                                f"{layout}/{criterion} stage {si + 1}/{len(stages)}", own_options)
            basin = (scan_basin(obj, search[0], sb, n_basin, seed if isinstance(seed, int) else None)
                     if n_basin > 0 else None)
            subs.append(stage_result(problem, obj, stage, search, sb, basin, ts0))
            running = None
            if layout != "joint-per-loop":  # joint-per-loop: each loop against the start values
                base = {k: v[0] for k, v in stage.apply(search[0][None], obj.base).items()}
        return final_result(problem, stages, subs, start_base, base, t0)
    except KeyboardInterrupt as exc:  # Ctrl-C (or SIGTERM in the CLI): hand back what was found
        raise SearchInterrupted(best_so_far(problem, stages, subs, start_base, base, running, t0)) from exc


class SearchInterrupted(KeyboardInterrupt):
    """:func:`optimize` stopped by Ctrl-C; ``best`` is :func:`best_so_far`'s dict (the exception's cause:
    the original interrupt)."""

    def __init__(self, best: dict):
        super().__init__("the search was interrupted")
        self.best = best


def best_so_far(p, stages, subs, start_base, base, running, t0) -> dict:
    """The best gains an interrupted search evaluated, JSON-ready and marked ``"interrupted": True``.

    The finished stages' optima with the running stage's best point (``running = (stage, objective)``)
    applied; not simulated again, so no metrics: ``cost`` is the running stage's best penalised
    criterion (as ``history`` records it), or the last finished stage's criterion.
    """
    joint = p.layout == "joint-per-loop"
    gains = {k: np.asarray(v, dtype=float).copy() for k, v in (start_base if joint else base).items()}
    for stage, sr in zip(stages, subs) if joint else ():
        for i, name in enumerate(p.tune):
            gains[name][stage.loops[0]] = sr.x[i]
    cost, nfev = (subs[-1].fun if subs else None), sum(sr.nfev for sr in subs)
    if running is not None:
        stage, obj = running
        nfev += obj.nfev
        if obj.best[1] is not None:
            loops = list(stage.loops)
            for name, v in stage.apply(obj.best[1][None], obj.base).items():
                gains[name][loops] = v[0][loops]
            cost = float(obj.best[0] * obj.scale)
    shared = p.layout == "shared"
    x_names = list(p.tune) if shared else [f"{g}_{i + 1}" for i in range(p.arm.nv) for g in p.tune]
    strongest = int(np.argmax(p.arm.drive_arrays.voltage_limit))  # shared: the values on the strongest drive
    x = [float(gains[g][strongest]) for g in p.tune] if shared else [float(gains[g][i]) for i in range(p.arm.nv)
                                                                     for g in p.tune]
    ctl = p.controller.replace(**gains)
    return {"interrupted": True, "x": x, "x_names": x_names, "cost": cost, "nfev": int(nfev),
            "stages_done": len(subs), "stages": len(stages), "controller": ctl.describe(),
            "layout": p.layout, "criterion": p.criterion, "switch": getattr(p.controller, "switch", None),
            "method": p.method, "tune": list(p.tune), "wall_time_s": time.perf_counter() - t0,
            "message": f"interrupted in stage {len(subs) + (running is not None)} of {len(stages)} after "
                       f"{nfev} runs: the best gains evaluated so far, not a converged optimum (not re-simulated)"}


# The keywords optimize takes (after arm and ref), what a wrong one is told.
KEYWORDS = tuple(inspect.signature(optimize).parameters)[2:-1]
