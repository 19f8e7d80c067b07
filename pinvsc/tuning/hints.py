"""What would help when tuned gains miss: hints that are true of the case they are printed for.

Each hint is chosen from the run's own figures and the controller's own
description (:class:`pinvsc.control.base.Controller`: its parameters,
``voltages``, ``integral_action``, :meth:`~pinvsc.control.base.Controller.switches_by_design`),
never from a fixed list: a hint to raise ``k_sigma`` is not printed where the loop
already limit-cycles, one to add a drive-limit constraint not where it is kept.
"""

from __future__ import annotations

import math

from pinvsc.sim.acceptance import CHATTERING_HZ, SETTLE_SHARE, verdict

FEEDFORWARD = 'model feedforward ([simulation] feedforward = "model": the model supplies the holding voltage)'
INTEGRAL_LAW = ('integral action, which holds the load at zero error (the VSC\'s [controller] lam_i, e.g. 100, '
                'or [controller] type = "super-twisting")')
LIMIT_KEYS = ("current_ratio_max", "effort_ratio_max")


def limit_cycles(metrics: dict) -> bool:
    """Does the worst motor reverse its voltage more than the chattering threshold in the hold?"""
    return metrics.get("chattering_hold_hz", 0.0) > CHATTERING_HZ


def stiffer(controller, metrics: dict) -> str | None:
    """How to make the law hold a load closer (None where a stiffer loop would make a limit cycle worse)."""
    params = controller.params
    if limit_cycles(metrics):
        return ("the hold's voltage reverses {:.3g} /s (a sampled limit cycle): a smaller k_sigma".format(
            metrics["chattering_hold_hz"]) if "k_sigma" in params else None)
    if "k_sigma" in params and "delta" in params:
        return "a stiffer boundary layer (larger k_sigma or smaller delta)"
    if controller.integral_action and "beta" in params:
        return ("a larger z_max if the integral term is clamped below the holding voltage (it then settles off "
                "target), else a faster integral term (larger beta)")
    return None


def steady_error_note(controller, metrics: dict, demand: float, feedforward: str = "none") -> str | None:
    """The note on a tool that settles away from its target (None when it does not)."""
    end, motion = metrics.get("ew_end_mm", 0.0), metrics.get("hold_motion_mm", float("inf"))
    if not (end > demand and motion <= SETTLE_SHARE * demand):
        return None
    cause = ("the integral term does not reach the holding voltage" if controller.integral_action
             else "the holding voltage against a law without integral action")
    helps = [h for h in (stiffer(controller, metrics), None if controller.integral_action else INTEGRAL_LAW,
                         FEEDFORWARD if feedforward == "none" else None) if h]
    return f"at rest the tool stays {end:.3g} mm from its target (a steady error: {cause}); " + "; ".join(helps)


def round_up(value: float, digits: int = 3) -> float:
    """``value`` rounded up to ``digits`` significant digits (a demand that the run then meets)."""
    if not math.isfinite(value) or value <= 0:
        return value
    step = 10.0 ** (math.floor(math.log10(value)) - digits + 1)
    return float(f"{math.ceil(value / step - 1e-9) * step:.{digits}g}")


def _tracking(controller, metrics: dict, limit: float, feedforward: str) -> list[str]:
    value = metrics["ew_max_mm"]
    out = [f"a larger demand if {round_up(value):g} mm is good enough for the task (--demand, [optimize] demand_mm)"]
    saturated = metrics.get("voltage_saturation_s", 0.0) > 0  # no voltage left: a law or a model cannot add any
    if metrics.get("ew_end_mm", 0.0) > limit and not controller.integral_action and not saturated:
        out.append(INTEGRAL_LAW)
    if feedforward != "model" and not saturated:  # true only where the run had less than the whole model
        out.append(FEEDFORWARD)
    if saturated:
        out.append(f"a stronger drive (a motor's voltage sits at U_max for {metrics['voltage_saturation_s']:.3g} s)")
    if metrics.get("ew_path_max_mm", 0.0) > limit:
        out.append("a slower path (a longer [path] duration)")
    return out


def _chattering(controller) -> list[str]:
    params = controller.params
    if controller.switches_by_design():
        return ["a continuous law (the VSC's switch = \"sat\", or super-twisting): this one reverses by design"]
    if "k_sigma" in params and "delta" in params:  # a boundary layer: inside it the loop is linear, of gain
        return ["a smaller k_sigma or a wider boundary layer (larger delta): inside the layer the sampled loop "
                "limit-cycles when its gain is too high for the period and delay"]
    gains = controller.voltages or controller.tuned_by_default()
    return [f"smaller gains ({', '.join(gains)}" + (", or a smaller k_sigma" if "k_sigma" in params else "") + ")"]


def what_would_help(missed: list[dict], metrics: dict, controller, feedforward: str = "none") -> list[str]:
    """What would help, for the constraints ``missed`` (:func:`pinvsc.sim.acceptance.verdict`'s list);
    ``feedforward``: the runs' ``SimSettings.feedforward`` (the model is suggested only where it was off)."""
    out = []
    for m in missed:
        key = m["metric"]
        if key == "diverged":
            out.append("gains that keep the arm stable (narrower bounds around a start that does not diverge)")
        elif key == "ew_max_mm":
            out += _tracking(controller, metrics, m["limit"], feedforward)
        elif key.startswith("chattering"):
            out += _chattering(controller)
        elif key == "hold_motion_mm":
            out.append(f"the tool still moves {m['value']:.3g} mm over the hold's last half: "
                       + ("a smaller k_sigma (a limit cycle)" if "k_sigma" in controller.params and limit_cycles(metrics)
                          else "gains that settle faster, or a longer hold (it is still on its way)"))
        elif key in LIMIT_KEYS:
            out.append(limit_help(metrics, key))
    return list(dict.fromkeys(out))


def chatters(metrics: dict) -> bool:
    """Does the worst motor reverse its voltage more than the chattering threshold, on the path or in the hold?"""
    return max(metrics.get("chattering_max_hz", 0.0), metrics.get("chattering_hold_hz", 0.0)) > CHATTERING_HZ


def limit_help(metrics: dict, key: str) -> str:
    """What brings a drive limit (``current_ratio_max`` or ``effort_ratio_max``) back, chosen from the run:

    the loops chatter: a limit cycle's swings set the peak, so what stops the chattering; the effort
    limit and gravity alone at the path's ends needs more (``holding_effort_ratio`` > 1): no path or
    gains can, another posture or a lighter payload; otherwise the motion sets it: a slower path.
    """
    if chatters(metrics):
        return ("stop the chattering first: the voltage reverses many times a second and its swings set the "
                "peak (the chattering hints)")
    holding = metrics.get("holding_effort_ratio", 0.0)
    if key == "effort_ratio_max" and holding > 1.0:
        return (f"another start or end posture, or a lighter payload: gravity alone at the path's ends needs "
                f"{holding:.3g} x a joint's effort limit (no gains or slower path can hold it with less)")
    what = "torque" if key == "effort_ratio_max" else "current (the law braking a fast motor)"
    return f"a slower path (a longer [path] duration): the motion sets the peak {what}"


def holding_effort_ratio(arm, ref) -> float:
    """The largest ``|g_j(q)| / effort_j`` at the reference's start and end: gravity alone against the joints' limits."""
    import numpy as np

    q = ref.sample(np.array([0.0, ref.duration]))["q"]
    return float(max(np.max(np.abs(arm.gravity(qi)) / arm.effort_limits) for qi in q))


LIMIT_OF = {"peak torque": "effort_ratio_max", "peak current": "current_ratio_max"}  # limit_violations' words


def limit_advice(constraints: dict, text: str = "", default_constraints: bool = True,
                 metrics: dict | None = None) -> str:
    """What to do about the drive limit ``text`` (a :func:`pinvsc.model.limits.limit_violations` sentence)
    broken at the optimum: where the search kept that limit, what would help (:func:`limit_help`); where it
    did not, how to keep it: ``--within-limits`` after ``--no-default-constraints``, else the default the
    user switched off (``--constraint KEY=off``)."""
    keys = [k for words, k in LIMIT_OF.items() if words in text] or list(LIMIT_KEYS)
    kept = [k for k in keys if k in constraints]
    if kept:
        return "the search kept this limit and its best point still breaks it: " + limit_help(metrics or {}, kept[0])
    if not default_constraints:
        return ("add --within-limits to keep the search inside the drive limits (the default constraints are off: "
                "--no-default-constraints or [optimize] default_constraints = false)")
    return (f"the search did not keep {keys[0]}, a default constraint switched off: drop --constraint {keys[0]}=off "
            f"(or {keys[0]} = false from [optimize] constraints) to keep it")


def infeasible_message(metrics: dict, constraints: dict, controller, scans=(), feedforward: str = "none") -> str | None:
    """The message of a result whose best point misses a constraint (None when it meets them all):
    which constraint, by how much, and what would help. ``scans``: the stages' ``start_scan`` records."""
    v = verdict(metrics, constraints)
    if v["meets_all"]:
        return None
    text = "INFEASIBLE: the best point found " + ("diverged" if metrics.get("diverged")
                                                   else v["text"].replace("MISSES", "misses", 1))
    helps = what_would_help(v["missed"], metrics, controller, feedforward)
    empty = [s for s in scans if s and s["n_points"] > 0 and s["n_feasible"] == 0]
    if empty:
        text += (f"; none of the {empty[0]['n_points']} points scanned over the search box met the constraints "
                 "either (the box may hold no gains of this law that do)")
    return text + (". What would help: " + "; ".join(helps) if helps else "")
