"""Plausible DC drives for a URDF that has none, from its effort and velocity limits.

A public URDF gives each joint an effort limit (the joint's torque rating)
and a velocity limit, but no motor. ``pinvsc init --drives auto`` (and
:func:`auto_drives`) sizes one permanent-magnet DC motor with gearhead per
joint by this rule (docs/bring-your-own-arm.md), scaled by the joint's peak
mechanical power ``P = effort x velocity limit``:

1. the voltage class: ``U_max = 12 V`` for P < 20 W (hobby servo class),
   24 V for P < 80 W, 48 V above (industrial and collaborative arms). The
   thresholds are a factor 4 apart as the voltage doubles, so that the
   resistance below (R ~ U^2 / P) spans the same 5-20 Ohm band in every
   class. An arm whose moving links weigh under 2 kg in all is a hobby arm:
   its joints get 12 V whatever their limits say (hobby URDFs often carry
   placeholder limits: the SO-100's 35 N m, the SO-101's 10 N m at 10 rad/s);
2. the gear ratio brings the joint velocity limit to a motor speed of
   600 rad/s (5,700 rpm): ``N = 600 / v_max``, rounded, kept within
   [5, 300] for revolute joints (a prismatic joint's N is in rad/m);
3. the back-EMF at the velocity limit takes 70 % of the supply, so the
   motor still has torque at full speed: ``K_e = 0.7 U_max / (N v_max)``,
   and ``K_t = K_e`` (SI, an ideal machine);
4. the stall torque at the joint equals the effort limit:
   ``N K_t U_max / R = effort``, so ``R = N K_t U_max / effort = 0.7 U_max^2 / P``;
5. the electrical time constant is 1 ms: ``L = 1e-3 R``;
6. the motor's mechanical time constant ``R J_m / (K_t K_e)`` is 5 ms:
   ``J_m = 5e-3 K_t K_e / R`` (= 9.7e-9 kg m^2 per W of P when N is not clipped).

Ranges this gives (:data:`RULE_RANGES`): R in [5, 20] Ohm for 5 W <= P <= 320 W
(above 20 Ohm only for 12 V joints under 5 W, micro motors; below 5 Ohm only
for 48 V joints over 320 W, down to 0.32 Ohm at 5 kW); K_t = K_e = 0.014,
0.028, 0.056 N m/A at 12, 24, 48 V (more where N is clipped at 300); J_m
from 1e-8 kg m^2 (1 W) to 5e-5 kg m^2 (5 kW). The drive that results can
hold and move what the URDF says the joint can, no more; its numbers are
a starting point to replace by the data sheet.
"""

from __future__ import annotations

import numpy as np

from pinvsc.model.drives import DCMotor
from pinvsc.errors import DriveError, JointLimitError

VOLTAGE_CLASSES = ((20.0, 12.0, "hobby servo"), (80.0, 24.0, "mid-size"),
                   (float("inf"), 48.0, "industrial"))  # (P below [W], U_max [V], class)
HOBBY_MASS = 2.0  # [kg] an arm whose moving links weigh less is a hobby arm (12 V)
HOBBY_VOLTAGE = 12.0
MOTOR_SPEED = 600.0  # motor speed at the joint velocity limit [rad/s]
GEAR_RANGE = (5.0, 300.0)  # revolute joints
BACK_EMF_SHARE = 0.7  # of U_max at the velocity limit
ELECTRICAL_TIME = 1e-3  # L / R [s]
MECHANICAL_TIME = 5e-3  # R J_m / (K_t K_e) [s]
RULE_RANGES = {"resistance": (5.0, 20.2), "power": (5.0, 320.0)}  # R [Ohm] for P [W] in this span
# The smallest armature resistance the rule gives [Ohm]: small catalogue DC motors sit above it. An
# effort limit that would need less (a placeholder such as 1000 N m on a 0.5 kg hobby arm) is not
# followed: the stall torque then stays below the effort limit, and the printed table shows it.
MIN_RESISTANCE = 0.3


def voltage_class(power: float) -> float:
    """U_max [V] of a joint of peak mechanical power ``power`` = effort x velocity [W]."""
    return next(u for below, u, _ in VOLTAGE_CLASSES if power < below)


def auto_drive(effort: float, velocity: float, prismatic: bool = False, voltage: float | None = None) -> DCMotor:
    """One drive by the module's rule for a joint with these URDF limits (``voltage``: U_max, default its class)."""
    if voltage is None:
        voltage = voltage_class(effort * velocity)
    n = MOTOR_SPEED / velocity
    if not prismatic:
        n = float(np.clip(n, *GEAR_RANGE))
    n = float(max(1.0, round(n)))
    k = BACK_EMF_SHARE * voltage / (n * velocity)
    r = max(n * k * voltage / effort, MIN_RESISTANCE)
    return DCMotor(gear_ratio=n, rotor_inertia=float(f"{MECHANICAL_TIME * k * k / r:.3g}"),
                   resistance=float(f"{r:.4g}"), inductance=float(f"{ELECTRICAL_TIME * r:.3g}"),
                   torque_constant=float(f"{k:.4g}"), back_emf_constant=float(f"{k:.4g}"),
                   voltage_limit=voltage)


def moving_mass(model) -> float:
    """The mass [kg] of the links that move (every body but those fixed to the world)."""
    return float(sum(model.inertias[j].mass for j in range(1, model.njoints)))


def rule_text(model=None) -> str:
    """The rule in two lines (what init and info print with the table)."""
    classes = ", ".join(f"P < {b:g} W: {u:g} V" if np.isfinite(b) else f"else {u:g} V"
                        for b, u, _ in VOLTAGE_CLASSES)
    text = (f"auto rule (docs/bring-your-own-arm.md): P = effort x velocity; U_max {classes}; "
            f"moving mass < {HOBBY_MASS:g} kg: {HOBBY_VOLTAGE:g} V (hobby arm); N = {MOTOR_SPEED:g} rad/s / v_max "
            f"in [{GEAR_RANGE[0]:g}, {GEAR_RANGE[1]:g}];\n  K_t = K_e = {BACK_EMF_SHARE:g} U_max / (N v_max); "
            f"R = N K_t U_max / effort (stall = effort), at least {MIN_RESISTANCE:g} Ohm; L = {ELECTRICAL_TIME * 1e3:g} ms x R; "
            f"J_m = {MECHANICAL_TIME * 1e3:g} ms x K_t K_e / R")
    if model is not None and moving_mass(model) < HOBBY_MASS:
        text += (f"\n  this arm's moving links weigh {moving_mass(model):.3g} kg: a hobby arm, {HOBBY_VOLTAGE:g} V "
                 "on every joint (its limits' P would say more)")
    return text


def auto_drives(model, joint_names: list[str]) -> dict[str, DCMotor]:
    """A drive per driven joint of a Pinocchio ``model`` (its effort and velocity limits, its moving mass)."""
    hobby = moving_mass(model) < HOBBY_MASS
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
        try:
            out[name] = auto_drive(effort, velocity, prismatic, HOBBY_VOLTAGE if hobby else None)
        except DriveError as exc:  # limits so far out that the rule's drive breaks a physical rule
            raise DriveError(f"joint {name!r}: --drives auto from effort={effort:g}, velocity={velocity:g}: "
                             f"{exc}; give its drive in [drives.joints.{name}]") from exc
    return out


FIELD_LABELS = {"gear_ratio": "N", "rotor_inertia": "J_m", "resistance": "R", "inductance": "L",
                "torque_constant": "K_t", "back_emf_constant": "K_e", "voltage_limit": "U_max"}


def source_text(sources: dict[str, str]) -> str:
    """``field -> source`` of one joint, short: ``"auto"``, or ``"N J_m drake; R L K_t K_e U_max auto"``."""
    groups: dict[str, list[str]] = {}
    for field, label in FIELD_LABELS.items():
        if field in sources:
            groups.setdefault(sources[field], []).append(label)
    if len(groups) == 1:
        return next(iter(groups))
    return "; ".join(f"{' '.join(labels)} {src}" for src, labels in groups.items())


def drive_table(drives: dict[str, DCMotor], effort: dict[str, float] | None = None,
                sources: dict[str, dict[str, str]] | None = None) -> str:
    """The drives as a text table (what ``pinvsc init`` and ``pinvsc info`` print), with where each value came from."""
    head = f"{'joint':<26}{'N':>6}{'J_m':>10}{'R':>9}{'L':>9}{'K_t=K_e':>9}{'U_max':>7}{'stall':>9}"
    lines = [head + (f"{'effort':>8}" if effort else "") + ("  source" if sources else "")]
    for name, d in drives.items():
        stall = d.gear_ratio * d.torque_constant * d.voltage_limit / d.resistance
        kt = f"{d.torque_constant:.4g}" if d.torque_constant == d.back_emf_constant else \
            f"{d.torque_constant:.3g}/{d.back_emf_constant:.3g}"
        line = (f"{name:<26}{d.gear_ratio:>6g}{d.rotor_inertia:>10.3g}{d.resistance:>9.4g}"
                f"{d.inductance:>9.3g}{kt:>9}{d.voltage_limit:>7g}{stall:>9.4g}")
        line += f"{effort[name]:>8g}" if effort else ""
        lines.append(line + (f"  {source_text(sources.get(name, {}))}" if sources else ""))
    return "\n".join(lines)
