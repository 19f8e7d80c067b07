"""What ``pinvsc optimize`` prints and stores about tuned gains: the figures past the path, the search, the verdict.

The verdict itself is :func:`pinvsc.sim.acceptance.verdict`; this module adds
how the search ended (:data:`~pinvsc.tuning.objective.STATUS_TEXT`) and the
notes a user needs to read the figures.
"""

from __future__ import annotations

import math

from pinvsc.sim.acceptance import DEMAND_MM, verdict
from pinvsc.tuning.hints import limit_advice, steady_error_note
from pinvsc.tuning.objective import STATUS_TEXT


# The figures the verdict rests on, in the order they are printed.
BLOCK_KEYS = ("ew_path_max_mm", "ew_max_mm", "ew_end_mm", "er_path_max_deg", "er_max_deg", "er_end_deg",
              "settle_time_s", "hold_motion_mm", "energy_path_J", "energy_hold_J", "chattering_path_hz",
              "chattering_hold_hz", "ripple_hold_v", "current_ratio_max", "effort_ratio_max", "hold_s", "diverged")


def checks_block(metrics: dict, constraints: dict, status: int, on_bounds, controller, ref,
                 feedforward: str = "none", at_supply=()) -> dict:
    """What ``pinvsc optimize`` prints and stores about tuned gains: the figures, the search, the verdict."""
    block = {key: metrics[key] for key in BLOCK_KEYS if key in metrics}
    notes = []
    if controller.switches_by_design() and "chattering_max_hz" not in constraints:
        notes.append(f"{type(controller).__name__} reverses by design, so chattering is reported, not constrained")
    steady = (steady_error_note(controller, metrics, constraints.get("ew_max_mm", DEMAND_MM), feedforward)
              if ref.hold > 0 else None)
    if steady is not None:
        notes.append(steady)
    if ref.hold <= 0:
        notes.append("no hold phase: the run ends with the path (nothing shows what the gains do once the arm stops)")
    block.update(status=int(status), search=STATUS_TEXT.get(int(status), str(status)), on_bounds=list(on_bounds),
                 at_supply=list(at_supply),
                 notes=notes, **{f"verdict_{k}": v for k, v in verdict(metrics, constraints).items()})
    return block


def format_block(block: dict) -> list[str]:
    """The lines ``pinvsc optimize`` prints for a :func:`checks_block`."""
    def v(key, unit="", fmt=".4g"):
        x = block.get(key)
        return "n/a" if x is None else ("inf" if not math.isfinite(x) else f"{x:{fmt}}{unit}")

    hold = block.get("hold_s", 0.0)
    lines = [
        f"  e_wmax: path {v('ew_path_max_mm', ' mm')}, path + {hold:g} s hold {v('ew_max_mm', ' mm')}; "
        f"end error {v('ew_end_mm', ' mm')}, "
        + (f"within the demand {v('settle_time_s', ' s')} after the path, " if math.isfinite(
            block.get("settle_time_s", math.inf)) else "NOT within the demand at the end, ")
        + f"motion over the hold's last half {v('hold_motion_mm', ' mm')}",
        f"  e_rmax (tool orientation): path {v('er_path_max_deg', ' deg')}, path + {hold:g} s hold "
        f"{v('er_max_deg', ' deg')}; end error {v('er_end_deg', ' deg')}",
        f"  energy: path {v('energy_path_J', ' J')}, hold {v('energy_hold_J', ' J')}; chattering (worst motor): "
        f"path {v('chattering_path_hz', ' /s', '.3g')}, hold {v('chattering_hold_hz', ' /s', '.3g')}; "
        f"voltage ripple over the hold's last half {v('ripple_hold_v', ' V rms', '.3g')}",
        f"  drives: peak current {v('current_ratio_max', ' x U_max/R', '.3g')}, "
        f"peak torque {v('effort_ratio_max', ' x effort limit', '.3g')}",
        f"  search: {block.get('search')}" + (f"; on a search bound: {', '.join(block['on_bounds'])}"
                                             if block.get("on_bounds") else "; inside the search box")
        + (f"; at the drives' supply voltage (a physical bound): {', '.join(block['at_supply'])}"
           if block.get("at_supply") else ""),
    ]
    lines += [f"  note: {n}" for n in block.get("notes", [])]
    lines.append(f"verdict: {block.get('verdict_text')}")
    return lines


def optimum_warnings(opt, default_constraints: bool = True, holding: float | None = None) -> list[str]:
    """The warnings ``pinvsc optimize`` prints about a tuned result, each hint true of it.

    The budget: raising ``--maxiter`` only where the search stopped on it (status 1). An optimum on a
    search bound: widening the bounds; modelling the computation delay only where the run had none. A
    lower cost the basin scan found: differential evolution only where the search was not one already.
    A drive limit broken: :func:`pinvsc.tuning.hints.limit_advice` (``default_constraints``: whether the
    search started from the default constraints; ``holding``: the arm's
    :func:`~pinvsc.tuning.hints.holding_effort_ratio` on the reference).
    """
    out = []
    if opt.get("status", 0) == 1:
        out.append("the search stopped on its evaluation budget, not on its tolerances: raise --maxiter (or "
                   "[optimize] maxiter) to let it finish")
    if opt.on_bounds:
        sim = (opt.get("settings") or {}).get("simulation")
        delay = getattr(sim, "delay", None)
        out.append(f"the optimum has {', '.join(opt.on_bounds)} on a search bound: the box, not the arm, sets the "
                   "answer. Widen the bounds (--bounds NAME=LO,HI)"
                   + (", or model what limits a real controller's gains: this run has no computation delay "
                      "(--delay 1)" if delay == 0 else ""))
    if opt.basin is not None and opt.basin["better_elsewhere"]:
        other = " in another basin" if opt.basin["other_basin"] else ""
        fix = ("raise --maxiter (the differential evolution stopped short of it)" if opt.get("method") ==
               "differential-evolution" else "try --method differential-evolution")
        out.append(f"a coarse scan found a lower cost at {opt.basin['grid_best_x']}{other}; {fix}")
    seen = {**(opt.get("metrics") or {}), **({} if holding is None else {"holding_effort_ratio": holding})}
    for text in opt.get("limits", []):
        out.append(f"at the optimum {text}; {limit_advice(opt.get('constraints', {}), text, default_constraints, seen)}")
    return out
