"""Drive and friction specifications, and the joint friction model.

A drive is a permanent-magnet DC motor behind a gear of ratio ``N`` (motor
angle ``theta = N q``). Its armature obeys

.. math:: L_a \\dot I_a = U_a - R_a I_a - K_e \\dot\\theta,
          \\qquad \\tau_{joint} = N K_t I_a,

and its rotor adds ``N^2 J_m`` to the joint inertia (Pinocchio's
``model.armature``). Units are SI throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, make_dataclass

import numpy as np

from pinvsc.errors import DriveError

DRIVE_MAX = 1e6  # upper bound of every DCMotor field (SI units), so nothing downstream overflows
ARMATURE_MAX = 1e12  # upper bound of N^2 J_m [kg m^2 or kg]
RULES_DOC = "docs/urdf-drive-format.md, \"Physical rules\""

# The physical rules of a drive, one line a field: (lowest, highest, unit), both allowed; only the
# inductance may be 0 (the current then follows the voltage at once). The floors
# sit 100x or more below the smallest catalogue part (a 6 mm coreless motor: J_m 1e-10 kg m^2, K_t 2e-4
# N m/A, R 1e2 Ohm .. a 5 kW servo: R 0.05 Ohm): a value under them is a slip of units or a placeholder,
# and it makes the model degenerate (a motor without torque, a stall current U/R of 1e300 A).
DRIVE_RULES: dict[str, tuple[float, float, str]] = {
    "gear_ratio": (1e-3, DRIVE_MAX, "-"),
    "rotor_inertia": (1e-12, DRIVE_MAX, "kg m^2"),
    "resistance": (1e-4, DRIVE_MAX, "Ohm"),
    "inductance": (0.0, DRIVE_MAX, "H"),
    "torque_constant": (1e-6, DRIVE_MAX, "N m/A"),
    "back_emf_constant": (1e-6, DRIVE_MAX, "V s/rad"),
    "voltage_limit": (1e-1, DRIVE_MAX, "V"),
}
# K_e [V s/rad] and K_t [N m/A] are one constant in SI (the converted power K_e w I = K_t I w); a motor
# whose K_e is below K_t makes energy from nothing. Data sheets round them separately, so they may
# differ by this much (a larger ratio is a unit slip: V/krpm against V s/rad is a factor 104.7).
EMF_TOLERANCE = 0.10  # max(K_t, K_e) / min(K_t, K_e) <= 1 + EMF_TOLERANCE
FRICTION_MAX = 1e6  # [N m, N m s/rad]: the bound of <dynamics damping friction> (pinvsc.model.validation)
# The rules of Friction's fields, (lowest, highest, unit): viscous, coulomb and static may be 0 (the
# static term at least coulomb); the velocities have floors. v_eps above 0.1 rad/s switches
# friction off (tanh(v / v_eps) ~ 0 at every joint speed; 1e300 makes it exactly 0); below 1e-6 rad/s
# the tanh is a sign function at any step the simulator takes, only stiffer.
FRICTION_RULES: dict[str, tuple[float, float, str]] = {
    "viscous": (0.0, FRICTION_MAX, "N m s/rad"),
    "coulomb": (0.0, FRICTION_MAX, "N m"),
    "static": (0.0, FRICTION_MAX, "N m"),
    "stribeck_velocity": (1e-6, 1e3, "rad/s"),
    "regularization_velocity": (1e-6, 1e-1, "rad/s"),
}


def check_rule(kind: str, name: str, value, rules: dict) -> float:
    """``value`` as a float if ``rules[name]`` allows it, else :class:`DriveError` naming ``kind name`` and the range."""
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise DriveError(f"{kind} {name}={value!r} is not a number") from exc
    lo, hi, unit = rules[name]
    if not (math.isfinite(value) and lo <= value <= hi):
        raise DriveError(f"{kind} {name}={value!r} must be finite and in [{lo:g}, {hi:g}] {unit} ({RULES_DOC})")
    return value


def check_drive_field(name: str, value) -> float:
    """``value`` as a float if it is a valid value of the DCMotor field ``name``, else :class:`DriveError`."""
    return check_rule("drive", name, value, DRIVE_RULES)


def check_friction_field(name: str, value) -> float:
    """``value`` as a float if it is a valid value of the Friction field ``name``, else :class:`DriveError`."""
    return check_rule("friction", name, value, FRICTION_RULES)


def check_emf(torque_constant: float, back_emf_constant: float) -> None:
    """K_e and K_t agree to ``EMF_TOLERANCE``, else :class:`DriveError` naming both."""
    ratio = max(torque_constant, back_emf_constant) / min(torque_constant, back_emf_constant)
    if ratio > 1.0 + EMF_TOLERANCE:
        raise DriveError(
            f"drive torque_constant={torque_constant!r} N m/A and back_emf_constant={back_emf_constant!r} "
            f"V s/rad differ by a factor {ratio:.4g}: in SI they are the same constant (the energy balance "
            f"needs K_e = K_t), so they may differ by at most {EMF_TOLERANCE:.0%} ({RULES_DOC})")


@dataclass(frozen=True)
class DCMotor:
    """A DC motor with gearhead driving one joint.

    Every field is in its range of :data:`DRIVE_RULES` (at most ``DRIVE_MAX``, 1e6, and above a floor
    that no real motor is near), ``N^2 J_m`` is at most ``ARMATURE_MAX`` (1e12), so that no product
    of them overflows, and K_e and K_t agree to ``EMF_TOLERANCE`` (10 %): docs/urdf-drive-format.md,
    "Physical rules".

    Attributes:
        gear_ratio: N, motor angle over joint angle [-], > 0.
        rotor_inertia: J_m, rotor (and gear input) inertia [kg m^2], > 0.
        resistance: R_a, armature resistance [Ohm], > 0.
        inductance: L_a, armature inductance [H], >= 0 (0: current follows
            voltage instantly).
        torque_constant: K_t [N m / A], > 0.
        back_emf_constant: K_e [V s / rad], > 0; equal to K_t in SI (within 10 %).
        voltage_limit: U_max, the drive's voltage limit [V], > 0; the
            controller's output is clipped to +-U_max.
    """

    gear_ratio: float
    rotor_inertia: float
    resistance: float
    inductance: float
    torque_constant: float
    back_emf_constant: float
    voltage_limit: float

    def __post_init__(self) -> None:
        self._check_fields()
        check_emf(self.torque_constant, self.back_emf_constant)

    def _check_fields(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, check_drive_field(f.name, getattr(self, f.name)))
        self.check_armature(self.gear_ratio, self.rotor_inertia)

    @classmethod
    def with_model_error(cls, base: "DCMotor", **changes) -> "DCMotor":
        """``base`` with ``changes``, a model error drawn on purpose (the Monte Carlo's ``motor``, which
        scales K_t and K_e independently): every rule but K_e = K_t (:func:`check_emf`) applies."""
        motor = object.__new__(cls)
        for f in fields(cls):
            object.__setattr__(motor, f.name, changes.get(f.name, getattr(base, f.name)))
        motor._check_fields()
        return motor

    @staticmethod
    def check_armature(gear_ratio: float, rotor_inertia: float) -> None:
        """N^2 J_m <= ``ARMATURE_MAX``, else :class:`DriveError` naming both fields."""
        if gear_ratio**2 * rotor_inertia > ARMATURE_MAX:
            raise DriveError(f"drive gear_ratio={gear_ratio!r}, rotor_inertia={rotor_inertia!r}: "
                             f"the reflected inertia N^2 J_m = {gear_ratio**2 * rotor_inertia:g} must be "
                             f"<= {ARMATURE_MAX:g}")

    @property
    def armature(self) -> float:
        """Reflected rotor inertia N^2 J_m [kg m^2]."""
        return self.gear_ratio**2 * self.rotor_inertia

    @classmethod
    def from_dict(cls, spec: dict, where: str = "drive spec") -> "DCMotor":
        """Build from a mapping with this class's field names."""
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(spec) - set(names))
        missing = [n for n in names if n not in spec]
        if unknown or missing:
            raise DriveError(
                f"{where}: unknown keys {unknown}, missing keys {missing}; "
                f"a drive needs exactly: {', '.join(names)}"
            )
        return cls(**{n: spec[n] for n in names})


@dataclass(frozen=True)
class Friction:
    """Joint friction: viscous + Coulomb + static (Stribeck) terms.

    .. math:: b(\\dot q) = b_v \\dot q + \\left(F_c + (F_s - F_c)
              e^{-(\\dot q / v_s)^2}\\right) \\tanh(\\dot q / v_\\epsilon)

    The ``tanh`` replaces ``sign`` so that friction is a smooth, single-valued
    function of velocity: at ``v = 0`` it is exactly zero, and it reaches 99 %
    of its sliding value at ``|v| = 2.65 v_eps``. ``v_eps`` is a numerical
    regularisation (see docs/simulation.md, "The model"), not a physical parameter.

    The ranges are :data:`FRICTION_RULES` (docs/urdf-drive-format.md, "Physical rules").

    Attributes:
        viscous: b_v [N m s / rad], in [0, 1e6] (URDF ``<dynamics damping>``).
        coulomb: F_c [N m], in [0, 1e6] (URDF ``<dynamics friction>``).
        static: F_s [N m], in [F_c, 1e6] (breakaway torque); defaults to F_c.
        stribeck_velocity: v_s [rad/s], in [1e-6, 1e3].
        regularization_velocity: v_eps [rad/s], in [1e-6, 0.1].
    """

    viscous: float = 0.0
    coulomb: float = 0.0
    static: float | None = None
    stribeck_velocity: float = 0.05
    regularization_velocity: float = 1e-3

    def __post_init__(self) -> None:
        if self.static is None:
            object.__setattr__(self, "static", self.coulomb)
        for f in fields(self):
            object.__setattr__(self, f.name, check_friction_field(f.name, getattr(self, f.name)))
        if self.static < self.coulomb:
            raise DriveError(
                f"friction static={self.static} is below coulomb={self.coulomb}; "
                "the breakaway torque must be at least the sliding torque"
            )


def friction_torque(frictions: "FrictionArrays", v: np.ndarray) -> np.ndarray:
    """Friction torque opposing joint velocity ``v`` (shape ``(..., n)``)."""
    v = np.asarray(v, dtype=float)
    f = frictions
    stribeck = f.coulomb + (f.static - f.coulomb) * np.exp(-((v / f.stribeck_velocity) ** 2))
    return f.viscous * v + stribeck * np.tanh(v / f.regularization_velocity)


def _arrays_class(spec, name: str, doc: str):
    """A frozen dataclass with one ``(n,)`` array per field of the spec dataclass ``spec``,
    and ``stack(items)`` building it from one spec per joint."""
    cls = make_dataclass(name, [(f.name, np.ndarray) for f in fields(spec)], frozen=True)
    cls.__doc__ = doc
    cls.stack = classmethod(lambda c, items: c(**{f.name: np.array([getattr(it, f.name) for it in items],
                                                                      dtype=float) for f in fields(c)}))
    cls.__module__ = __name__
    return cls


FrictionArrays = _arrays_class(Friction, "FrictionArrays",
                               "Per-joint friction parameters (the fields of Friction) stacked as ``(n,)`` arrays.")
DriveArrays = _arrays_class(DCMotor, "DriveArrays",
                            "Per-joint drive parameters (the fields of DCMotor) stacked as ``(n,)`` arrays.")


def armature_voltage(drives: "DriveArrays", torque: np.ndarray, velocity: np.ndarray, period: float) -> np.ndarray:
    """The drive model inverted on a sample grid: the armature voltage that makes each joint's torque.

    ``torque`` and ``velocity`` ``(T, n)`` are the joint torque the drive must
    give and the joint velocity at T instants ``period`` [s] apart. The current is
    ``I = tau / (N K_t)``; over the interval from instant k to k + 1 the
    voltage held constant is

    .. math:: U_k = R \\frac{I_k + I_{k+1}}{2} + L \\frac{I_{k+1} - I_k}{T_s}
              + K_e N \\frac{\\dot q_k + \\dot q_{k+1}}{2},

    the armature equation ``L dI/dt = U - R I - K_e N qd`` averaged over the
    interval (trapezoidal rule; second order in ``T_s`` on a smooth reference,
    and a step of torque is spread over one interval). The last instant has no
    interval after it: the static ``R I + K_e N qd``. Returns ``(T, n)`` [V],
    before the ±U_max clip.
    """
    torque = np.asarray(torque, dtype=float)
    velocity = np.asarray(velocity, dtype=float)
    current = torque / (drives.gear_ratio * drives.torque_constant)
    emf = drives.back_emf_constant * drives.gear_ratio * velocity
    u = drives.resistance * current + emf  # the static part, at every instant
    if len(u) > 1:
        u[:-1] = (0.5 * drives.resistance * (current[:-1] + current[1:])
                  + drives.inductance * np.diff(current, axis=0) / period
                  + 0.5 * (emf[:-1] + emf[1:]))
    return u
