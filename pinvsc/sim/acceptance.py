"""What a tuned answer must meet to be trusted, and the verdict on it.

Gains are only as good as what they do once the arm stops. Every reference
has a hold phase (:func:`pinvsc.paths.reference.default_hold`), and by default
:func:`pinvsc.optimize` keeps its answer, over the path and the hold:

- within the tracking demand, ``ew_max_mm <= demand_mm`` (0.5 mm, the
  paper's demand, unless a scenario or the caller gives another);
- free of chattering, ``chattering_max_hz <= 5`` voltage reversals per
  second on every motor over the whole run, and ``chattering_hold_hz <= 5``
  over the hold alone (where a limit cycle shows; a law that reverses by design, the sign law,
  says so, :meth:`~pinvsc.control.base.Controller.switches_by_design`: for it the default reports
  chattering instead of constraining it);
- settled at the end of the hold, ``hold_motion_mm <= 0.2 demand_mm``: over
  the last half of the hold the tool stays that close to where it ends (a
  limit cycle moves it);
- inside the drives, ``current_ratio_max <= 1`` (peak current against
  U_max / R) and ``effort_ratio_max <= 1`` (peak torque against the URDF
  effort limit).

These are the single sources of those numbers; :func:`verdict` turns a
run's metrics into the block that ``pinvsc optimize`` prints and stores.
"""

from __future__ import annotations

import math

DEMAND_MM = 0.5  # [mm] tool-tip error allowed: the paper's demand (pinvsc.paper.data.EW_MAX_DEMAND_MM)
CHATTERING_HZ = 5.0  # [1/s] voltage reversals per second above which a motor chatters
SETTLE_SHARE = 0.2  # settled: the tool moves at most this share of the demand over the hold's last half
DRIVE_RATIO = 1.0  # peak current / stall current and peak torque / effort limit

# The constraints optimize sets by default, in the order the verdict names them.
DEFAULT_KEYS = ("ew_max_mm", "chattering_max_hz", "chattering_hold_hz", "hold_motion_mm", "current_ratio_max",
                "effort_ratio_max")
LABELS = {"ew_max_mm": "tracking demand (e_wmax, path and hold)", "chattering_max_hz": "no chattering",
          "chattering_hold_hz": "no chattering in the hold",
          "hold_motion_mm": "settled in the hold", "current_ratio_max": "peak current <= U_max/R",
          "effort_ratio_max": "peak torque <= effort limit"}
UNITS = {"ew_max_mm": "mm", "chattering_max_hz": "/s", "chattering_hold_hz": "/s", "hold_motion_mm": "mm", "current_ratio_max": "",
         "effort_ratio_max": ""}


def default_constraints(demand_mm: float = DEMAND_MM, switch: str | None = None, hold: float = 1.0,
                        switches: bool = False) -> dict:
    """The default constraints ``metric -> limit`` on a reference with ``hold`` [s].

    ``switches``: the law reverses its voltage by design
    (:meth:`pinvsc.control.base.Controller.switches_by_design`, the VSC's sign law): chattering is then
    reported, not constrained. ``switch="sign"`` says the same (the older spelling).
    """
    out = {"ew_max_mm": float(demand_mm), "chattering_max_hz": CHATTERING_HZ, "chattering_hold_hz": CHATTERING_HZ,
           "hold_motion_mm": SETTLE_SHARE * float(demand_mm), "current_ratio_max": DRIVE_RATIO,
           "effort_ratio_max": DRIVE_RATIO}
    drop = set()
    if switches or switch == "sign":  # reported, not constrained: the law reverses by design
        drop |= {"chattering_max_hz", "chattering_hold_hz"}
    if hold <= 0:  # nothing to settle in
        drop |= {"hold_motion_mm", "chattering_hold_hz"}
    out = {k: v for k, v in out.items() if k not in drop}
    return {key: out[key] for key in DEFAULT_KEYS if key in out}


def _fmt(value: float, unit: str) -> str:
    if not math.isfinite(value):
        return "inf"
    return f"{value:.4g}{(' ' + unit) if unit else ''}"


def verdict(metrics: dict, constraints: dict) -> dict:
    """The constraints met and missed by a run's ``metrics`` (a K = 1 :meth:`SimResult.metrics`).

    Returns ``{"meets_all", "missed": [{metric, value, limit, over}], "text"}``:
    ``text`` is "meets every constraint" or names each constraint missed and by how much.
    """
    missed = []
    if metrics.get("diverged"):
        return {"meets_all": False, "missed": [{"metric": "diverged"}], "text": "the run DIVERGED"}
    for key, limit in constraints.items():
        value = float(metrics[key])
        if not value <= limit:
            over = value / limit - 1.0 if limit > 0 else math.inf
            missed.append({"metric": key, "value": value, "limit": float(limit), "over": over})
    if not missed:
        return {"meets_all": True, "missed": [], "text": f"meets every constraint ({', '.join(constraints)})"
                if constraints else "no constraints were set"}
    parts = [f"{LABELS.get(m['metric'], m['metric'])}: {m['metric']} = {_fmt(m['value'], UNITS.get(m['metric'], ''))}"
             f" > {_fmt(m['limit'], UNITS.get(m['metric'], ''))}"
             + (f" (+{m['over']:.0%})" if math.isfinite(m["over"]) else "") for m in missed]
    return {"meets_all": False, "missed": missed, "text": "MISSES " + "; ".join(parts)}


