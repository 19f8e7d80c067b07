"""What a real arm's drives and gears allow: effort, current and holding checks.

Three limits a simulation can break without diverging:

- **effort**: the joint torque a drive applies, ``N K_t I_a``, against the
  URDF ``<limit effort>`` (the gearbox's and the joint's rating);
- **current**: the armature current against the stall current
  ``U_max / R_a`` (above it only back-driving or inductive transients push
  the current; a real amplifier would trip);
- **holding**: at the start the arm rests against gravity, which needs
  ``|g_i(q0)| <= N K_t U_max / R`` for every joint; beyond it the drives
  cannot hold the posture at all, an error before the run.

Metrics report the ratios (``effort_ratio_max``, ``current_ratio_max``);
:func:`pinvsc.simulate` warns with :class:`~pinvsc.errors.LimitWarning`
when a ratio exceeds 1, and :func:`pinvsc.optimize` takes them as
constraints.
"""

from __future__ import annotations

import warnings

import numpy as np

from pinvsc.errors import HoldingError, LimitWarning


def stall_current(arm) -> np.ndarray:
    """``U_max / R`` per joint [A]: the most current the voltage drives through a standing motor."""
    D = arm.drive_arrays
    return D.voltage_limit / D.resistance


def stall_torque(arm) -> np.ndarray:
    """``N K_t U_max / R`` per joint [N m or N]: the most a standing drive gives at the joint."""
    D = arm.drive_arrays
    return D.gear_ratio * D.torque_constant * stall_current(arm)


def drive_loads(arm, peak_current: np.ndarray, dead: np.ndarray) -> dict:
    """Peak current and torque per joint and their worst ratios to the limits, per run."""
    D = arm.drive_arrays
    torque = D.gear_ratio * D.torque_constant * peak_current
    cur_ratio = (peak_current / stall_current(arm)).max(axis=1)
    eff_ratio = (torque / arm.effort_limits).max(axis=1)
    return {"peak_current_A": np.where(dead[:, None], np.inf, peak_current),
            "peak_torque_Nm": np.where(dead[:, None], np.inf, torque),
            "current_ratio_max": np.where(dead, np.inf, cur_ratio),
            "effort_ratio_max": np.where(dead, np.inf, eff_ratio)}


def limit_violations(arm, metrics: dict) -> list[str]:
    """Sentences naming each joint whose peak torque or current exceeds its limit (one run's metrics)."""
    if metrics.get("diverged"):
        return []
    out = []
    torque, current = np.asarray(metrics["peak_torque_Nm"]), np.asarray(metrics["peak_current_A"])
    for j, name in enumerate(arm.joint_names):
        eff = arm.effort_limits[j]
        if torque[j] > eff:
            out.append(f"joint {name!r}: peak torque {torque[j]:.4g} N m exceeds its URDF effort limit "
                       f"{eff:.4g} N m ({torque[j] / eff:.2f}x)")
        i_stall = stall_current(arm)[j]
        if current[j] > i_stall:
            out.append(f"joint {name!r}: peak current {current[j]:.4g} A exceeds U_max/R = {i_stall:.4g} A "
                       f"({current[j] / i_stall:.2f}x)")
    return out


def warn_limits(result) -> None:
    """One :class:`LimitWarning` per run of ``result`` that broke a limit, naming the joints."""
    for k in range(result.K):
        found = limit_violations(result.arm, result.metrics(k))
        if found:
            run = f"run {k}: " if result.K > 1 else ""
            warnings.warn(f"{run}{'; '.join(found)}", LimitWarning, stacklevel=3)


def check_holding(arm, q: np.ndarray) -> None:
    """Raise :class:`HoldingError` if a drive cannot hold posture ``q`` against gravity."""
    g = np.asarray(arm.gravity(np.asarray(q, dtype=float)))
    limit = stall_torque(arm)
    bad = np.flatnonzero(np.abs(g) > limit)
    if bad.size:
        j = bad[np.argmax(np.abs(g[bad]) / limit[bad])]
        name = arm.joint_names[j]
        raise HoldingError(
            f"joint {name!r} needs {abs(g[j]):.4g} N m to hold the start posture against gravity, but its "
            f"drive gives at most {limit[j]:.4g} N m (N K_t U_max / R at stall); choose a stronger drive "
            f"(gear ratio, torque constant, voltage limit, resistance) or another start posture"
            + (f" ({bad.size} joints fall short)" if bad.size > 1 else ""))
