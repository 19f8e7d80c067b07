"""What :func:`pinvsc.optimize` returns: :class:`TuningResult`, one for each search and one for them all."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeResult

from pinvsc.control import Controller
from pinvsc.model.limits import limit_violations
from pinvsc.model.robot import Robot
from pinvsc.paths.reference import Reference
from pinvsc.sim.integrals import space_cost
from pinvsc.tuning.lockstep import simulate_metrics
from pinvsc.tuning.evidence import checks_block
from pinvsc.tuning.hints import holding_effort_ratio, infeasible_message
from pinvsc.tuning.objective import STATUS_DIVERGED, STATUS_INFEASIBLE, at_supply, bounds_message, gains_on_bounds


class TuningResult(OptimizeResult):
    """The result of :func:`optimize` (a :class:`scipy.optimize.OptimizeResult`).

    Attributes:
        x: the tuned values, ``(dim,)``, named in ``x_names``.
        x_names: ``lam``, ``gamma`` (shared) or ``lam_1``, ``gamma_1`` ... (per loop).
        fun: the criterion at ``x`` (tool space: of e_w; joint space: summed over the scored loops;
            pose space: of e_p, the metrics' ``NAME_pose``).
        nfev: runs simulated; nit: iterations; success, message: as scipy's
            (the message also says when an optimum sits on a bound);
            status: scipy-like, 0 converged, 1 stopped on the evaluation
            budget, 3 every point diverged (the worst stage's), 4 infeasible:
            the returned point misses a constraint (``success`` is then False and
            ``message`` says which, by how much, and what would help).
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
        start_scan: what the scan for a feasible start did before each search
            (:func:`pinvsc.tuning.feasibility.scan_for_start`: was the start
            feasible, what it missed, points scanned and feasible, the start picked),
            one record a stage (a stage's result: its own record).
        layout, criterion, space, switch, method, tune: what was asked (``layout`` by name).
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
               "constraints": dict(self.get("constraints", {})), "checks": self.get("checks"),
               "start_scan": self.get("start_scan")}
        for key in ("layout", "criterion", "space", "switch", "method", "settings", "loops"):
            if key in self:
                out[key] = self[key]
        if "tune" in self:
            out["tune"] = list(self.tune)
        if "stages" in self:
            out["stages"] = [s.to_json() for s in self.stages]
        return out


@dataclass(frozen=True)
class Problem:
    """What :func:`pinvsc.optimize` was asked, checked: what every result of its searches records."""

    arm: Robot
    ref: Reference
    controller: Controller  # the start (K = 1)
    tune: tuple[str, ...]
    layout: str
    criterion: str
    method: str  # its name (a callable's module:qualname)
    bounds: dict
    constraints: dict
    knobs: dict  # the options' values (seed, maxiter, popsize ...)
    settings: object = None
    sensor: object = None

    def run(self, controller):
        """The tuned controller's run (metrics only)."""
        return simulate_metrics(self.arm, self.ref, controller, settings=self.settings, sensor=self.sensor)


def stage_result(p: Problem, obj, stage, search, sb, basin, t0) -> TuningResult:
    """Simulate a stage's best point and pack the stage's :class:`TuningResult`."""
    x, nit, ok, msg, status = search
    arm, criterion = p.arm, p.criterion
    ctl = obj.controller(x[None])
    run = p.run(ctl)
    m = run.metrics(demand_mm=obj.demand_mm)
    fun = space_cost(m, criterion, stage.space, stage.score_loops)
    on_b = gains_on_bounds(x, stage.names(), sb)
    supply = float(arm.drive_arrays.voltage_limit.max())  # a shared voltage gain is the strongest drive's
    volts = type(p.controller).voltages
    if basin is not None and basin["better_elsewhere"]:
        msg += (f"; a coarse scan of the box found a lower cost ({basin['grid_best_fun']:.4g} against "
                f"{basin['fun']:.4g}) at {np.round(basin['grid_best_x'], 4).tolist()}"
                + (", in another basin" if basin["other_basin"] else ""))
    if on_b:
        delay = (p.settings if p.settings is not None else arm.sim_settings).delay
        msg += "; " + bounds_message(x, stage.names(), sb, supply, volts, delay)
        on_b = [nm for nm, v in zip(stage.names(), x) if nm in on_b and not at_supply(nm, v, supply, volts)]
    if m["diverged"]:
        ok, msg = False, msg + "; the run at the returned point diverged"
    limits = limit_violations(arm, m)
    if limits:
        msg += "; at the optimum " + "; ".join(limits)
    return TuningResult(
        x=x, x_names=stage.names(), fun=float(fun), nfev=obj.nfev, nit=nit, success=ok, message=msg, status=status,
        history=obj.history, loops=[i + 1 for i in stage.loops], space=stage.space,
        controller=ctl.select(0, arm.nv), metrics=m, settings=run.settings,
        wall_time=time.perf_counter() - t0, on_bounds=on_b, basin=basin, limits=limits, start_scan=obj.start_scan)


def final_result(p: Problem, stages, subs, start_base, base, t0) -> TuningResult:
    """The tuned controller of all stages and the whole result."""
    n, tune, layout, criterion, cons = p.arm.nv, p.tune, p.layout, p.criterion, p.constraints
    if layout == "joint-per-loop":  # every loop at its own optimum
        base = {k: v.copy() for k, v in start_base.items()}
        for stage, sr in zip(stages, subs):
            for i, name in enumerate(tune):
                base[name][stage.loops[0]] = sr.x[i]
    controller = p.controller.replace(**{k: np.asarray(v, dtype=float).copy() for k, v in base.items()})
    if layout == "joint-per-loop":  # a run no stage made
        run = p.run(controller)
        metrics, sim_settings = run.metrics(demand_mm=cons.get("ew_max_mm")), run.settings
    else:  # the last stage's run already is the tuned controller's
        metrics, sim_settings = subs[-1].metrics, subs[-1].settings
    if layout == "shared":  # the values on the strongest drive (a voltage gain's share there is 1)
        strongest = int(np.argmax(p.arm.drive_arrays.voltage_limit))
        x, x_names = np.array([base[name][strongest] for name in tune]), list(tune)
    else:
        x = np.array([base[name][i] for i in range(n) for name in tune])
        x_names = [f"{g}_{i + 1}" for i in range(n) for g in tune]
    space = "joint" if layout == "joint-per-loop" else stages[-1].space
    fun = space_cost(metrics, criterion, space)
    basins = [sr.basin for sr in subs if sr.basin is not None]
    status = max(sr.status for sr in subs)
    on_bounds = list(dict.fromkeys(nm for sr in subs for nm in sr.on_bounds))
    base_ctl = p.controller
    scans = [sr.start_scan for sr in subs]
    success, message = all(sr.success for sr in subs), "; ".join(sr.message for sr in subs)
    feedforward = (p.settings if p.settings is not None else p.arm.sim_settings).feedforward
    supply = float(p.arm.drive_arrays.voltage_limit.max())
    at_u_max = [nm for nm, v in zip(x_names, x) if at_supply(nm, float(v), supply, p.controller.voltages)]
    seen = {**metrics, "holding_effort_ratio": holding_effort_ratio(p.arm, p.ref)}  # the limit hints read it
    infeasible = infeasible_message(seen, cons, base_ctl, scans, feedforward)
    if infeasible is not None:  # feasibility first: never a success at a point that misses a constraint
        success, message = False, f"{infeasible}; the search itself: {message}"
        status = status if status == STATUS_DIVERGED else STATUS_INFEASIBLE
    fixed = {name: np.asarray(getattr(base_ctl, name)).tolist() for name in base_ctl.params if name not in tune}
    return TuningResult(
        x=x, x_names=x_names, fun=float(fun), nfev=sum(sr.nfev for sr in subs), nit=sum(sr.nit for sr in subs),
        success=success, message=message, status=status, start_scan=scans,
        constraints=cons, checks=checks_block(metrics, cons, status, on_bounds, base_ctl, p.ref, feedforward,
                                                        at_u_max),
        history=[h for sr in subs for h in sr.history], controller=controller, metrics=metrics, stages=subs,
        on_bounds=on_bounds,
        basin=basins[-1] if basins else None, limits=limit_violations(p.arm, metrics),
        layout=layout, criterion=criterion, space=space,
        switch=getattr(base_ctl, "switch", None), method=p.method, tune=tune,
        settings={"controller0": base_ctl.describe(), "bounds": p.bounds, "constraints": cons,
                  "seed": p.knobs["seed"], "maxiter": p.knobs["maxiter"], "popsize": p.knobs["popsize"],
                  "simulation": sim_settings, **fixed},  # the parameters not tuned, e.g. the VSC's k_sigma, delta
        wall_time=time.perf_counter() - t0)
