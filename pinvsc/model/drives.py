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


def check_drive_field(name: str, value) -> float:
    """``value`` as a float if it is a valid value of the DCMotor field ``name``, else :class:`DriveError`."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise DriveError(f"drive {name}={value!r} is not a number") from None
    lower_ok = value >= 0 if name == "inductance" else value > 0
    if not (math.isfinite(value) and lower_ok and value <= DRIVE_MAX):
        need = "in [0, " if name == "inductance" else "in (0, "
        raise DriveError(f"drive {name}={value!r} must be finite and {need}{DRIVE_MAX:g}]")
    return value


@dataclass(frozen=True)
class DCMotor:
    """A DC motor with gearhead driving one joint.

    Attributes:
        gear_ratio: N, motor angle over joint angle [-], > 0.

    Every field is at most ``DRIVE_MAX`` (1e6) and ``N^2 J_m`` at most
    ``ARMATURE_MAX`` (1e12), so that no product of them overflows.
        rotor_inertia: J_m, rotor (and gear input) inertia [kg m^2], > 0.
        resistance: R_a, armature resistance [Ohm], > 0.
        inductance: L_a, armature inductance [H], >= 0 (0: current follows
            voltage instantly).
        torque_constant: K_t [N m / A], > 0.
        back_emf_constant: K_e [V s / rad], > 0 (equal to K_t in SI for an
            ideal machine).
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
        for f in fields(self):
            object.__setattr__(self, f.name, check_drive_field(f.name, getattr(self, f.name)))
        self.check_armature(self.gear_ratio, self.rotor_inertia)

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

    Attributes:
        viscous: b_v [N m s / rad], >= 0 (URDF ``<dynamics damping>``).
        coulomb: F_c [N m], >= 0 (URDF ``<dynamics friction>``).
        static: F_s [N m], >= F_c (breakaway torque); defaults to F_c.
        stribeck_velocity: v_s [rad/s], > 0.
        regularization_velocity: v_eps [rad/s], > 0.
    """

    viscous: float = 0.0
    coulomb: float = 0.0
    static: float | None = None
    stribeck_velocity: float = 0.05
    regularization_velocity: float = 1e-3

    def __post_init__(self) -> None:
        if self.static is None:
            object.__setattr__(self, "static", self.coulomb)
        for name in ("viscous", "coulomb", "static"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise DriveError(f"friction {name}={v!r} must be finite and >= 0")
            object.__setattr__(self, name, v)
        for name in ("stribeck_velocity", "regularization_velocity"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise DriveError(f"friction {name}={v!r} must be finite and > 0")
            object.__setattr__(self, name, v)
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
