"""Plausible DC drives for a URDF that has none, from its effort and velocity limits.

A public URDF gives each joint an effort limit (the joint's torque rating)
and a velocity limit, but no motor. ``pinvsc init --drives auto`` (and
:func:`auto_drives`) sizes one permanent-magnet DC motor with gearhead per
joint by this rule (docs/bring-your-own-arm.md), every constant a round,
typical value of small servo drives:

1. the supply is ``U_max = 48 V`` (collaborative arms run on 48 V);
2. the gear ratio brings the joint velocity limit to a motor speed of
   600 rad/s (5,700 rpm): ``N = 600 / v_max``, rounded, kept within
   [5, 300] for revolute joints (a prismatic joint's N is in rad/m);
3. the back-EMF at the velocity limit takes 70 % of the supply, so the
   motor still has torque at full speed: ``K_e = 0.7 U_max / (N v_max)``,
   and ``K_t = K_e`` (SI, an ideal machine);
4. the stall torque at the joint equals the effort limit:
   ``N K_t U_max / R = effort``, so ``R = N K_t U_max / effort``;
5. the electrical time constant is 1 ms: ``L = 1e-3 R``;
6. the motor's mechanical time constant ``R J_m / (K_t K_e)`` is 5 ms:
   ``J_m = 5e-3 K_t K_e / R``.

The drive that results can hold and move what the URDF says the joint can,
no more; its numbers are a starting point to replace by the data sheet.
"""

from __future__ import annotations

import numpy as np

from .drives import DCMotor
from .errors import JointLimitError

VOLTAGE = 48.0  # U_max [V]
MOTOR_SPEED = 600.0  # motor speed at the joint velocity limit [rad/s]
GEAR_RANGE = (5.0, 300.0)  # revolute joints
BACK_EMF_SHARE = 0.7  # of U_max at the velocity limit
ELECTRICAL_TIME = 1e-3  # L / R [s]
MECHANICAL_TIME = 5e-3  # R J_m / (K_t K_e) [s]


def auto_drive(effort: float, velocity: float, prismatic: bool = False, voltage: float = VOLTAGE) -> DCMotor:
    """One drive by the module's rule for a joint with these URDF limits."""
    n = MOTOR_SPEED / velocity
    if not prismatic:
        n = float(np.clip(n, *GEAR_RANGE))
    n = float(max(1.0, round(n)))
    k = BACK_EMF_SHARE * voltage / (n * velocity)
    r = n * k * voltage / effort
    return DCMotor(gear_ratio=n, rotor_inertia=float(f"{MECHANICAL_TIME * k * k / r:.3g}"),
                   resistance=float(f"{r:.4g}"), inductance=float(f"{ELECTRICAL_TIME * r:.3g}"),
                   torque_constant=float(f"{k:.4g}"), back_emf_constant=float(f"{k:.4g}"),
                   voltage_limit=voltage)


def auto_drives(model, joint_names: list[str]) -> dict[str, DCMotor]:
    """A drive per driven joint of a Pinocchio ``model`` (its effort and velocity limits)."""
    out = {}
    for name in joint_names:
        jid = model.getJointId(name)
        i = model.joints[jid].idx_v
        effort, velocity = float(model.effortLimit[i]), float(model.velocityLimit[i])
        if not (np.isfinite(effort) and effort > 0 and np.isfinite(velocity) and velocity > 0):
            raise JointLimitError(
                f"joint {name!r}: --drives auto needs an effort and a velocity limit > 0 in its <limit>, "
                f"got effort={effort}, velocity={velocity}; give its drive in [drives.joints.{name}]")
        prismatic = model.joints[jid].shortname().replace("JointModel", "").startswith("P")
        out[name] = auto_drive(effort, velocity, prismatic)
    return out


def drive_table(drives: dict[str, DCMotor], effort: dict[str, float] | None = None) -> str:
    """The drives as a text table (what ``pinvsc init --drives auto`` prints)."""
    head = f"{'joint':<26}{'N':>6}{'J_m':>10}{'R':>9}{'L':>9}{'K_t=K_e':>9}{'U_max':>7}{'stall':>9}"
    lines = [head + ("  effort" if effort else "")]
    for name, d in drives.items():
        stall = d.gear_ratio * d.torque_constant * d.voltage_limit / d.resistance
        line = (f"{name:<26}{d.gear_ratio:>6g}{d.rotor_inertia:>10.3g}{d.resistance:>9.4g}"
                f"{d.inductance:>9.3g}{d.torque_constant:>9.4g}{d.voltage_limit:>7g}{stall:>9.4g}")
        lines.append(line + (f"  {effort[name]:g}" if effort else ""))
    return "\n".join(lines)
