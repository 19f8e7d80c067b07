"""The perturbation contract: a draw/apply pair, and the built-in perturbations of the Monte Carlo.

A :class:`Perturbation` changes one thing between the plant the gains were
tuned on and one they meet. :meth:`~Perturbation.draw` draws its random
values for one plant from a seeded ``numpy.random.Generator`` (a dict,
JSON-ready: it is stored in the :class:`~pinvsc.analyses.monte_carlo.RobustnessResult`'s
samples); :meth:`~Perturbation.apply` applies what was drawn to a
:class:`Trial`, the run in the making: the arm's changes (the keywords of
:meth:`pinvsc.Robot.perturbed`), the sensor's (the keywords of
:class:`pinvsc.Sensor`), the controller period's factor and any other
keyword of :func:`pinvsc.simulate` (``delay`` ...). Every subclass
registers itself in ``PERTURBATIONS`` (a :class:`pinvsc.plugins.Registry`)
under its class name, ``module:QualName`` and its ``kind``.

The built-ins are what :class:`~pinvsc.analyses.monte_carlo.Perturbations`
has always drawn, in the same order from the same generator (the same
numbers for the same seed); a user's perturbation is one class, given as
``Perturbations(extra=(MyPerturbation(...),))`` and drawn from a generator
of its own, so that adding it leaves the built-ins' draws as they were.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from pinvsc.plugins import Registry, describe_instance

PERTURBATIONS = Registry("perturbation", "Perturbation")


@dataclass
class Trial:
    """One perturbed run in the making: what :meth:`Perturbation.apply` changes.

    Attributes:
        arm: the nominal arm (read it, do not change it).
        payload_frame: where a payload goes (None: the tool frame).
        plant: keywords of ``arm.perturbed`` (``payload_kg``, ``body_scale``, ``drives``, ``frictions``).
        sensor: keywords of :class:`pinvsc.Sensor` (``counts_per_rev``, ``noise_std``, ``velocity`` ...).
        period_factor: the controller's sample period is multiplied by it (the plant step kept).
        settings: fields of the run's :class:`~pinvsc.SimSettings` to change (``delay`` ...).
    """

    arm: object
    payload_frame: str | None = None
    plant: dict = field(default_factory=dict)
    sensor: dict = field(default_factory=dict)
    period_factor: float = 1.0
    settings: dict = field(default_factory=dict)

    def perturbed_arm(self):
        """The nominal arm with ``plant`` applied."""
        return self.arm.perturbed(payload_frame=self.payload_frame, **self.plant)


class Perturbation(ABC):
    """A draw/apply pair (module doc). Class attribute ``kind``: the name it registers under."""

    kind: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        PERTURBATIONS.register(cls, *((cls.kind,) if cls.__dict__.get("kind") else ()))

    @abstractmethod
    def draw(self, rng: np.random.Generator, arm) -> dict:
        """The values of one plant, drawn from ``rng`` (JSON-ready)."""

    @abstractmethod
    def apply(self, sample: dict, trial: Trial) -> None:
        """Apply the values :meth:`draw` gave (``sample`` holds every part's) to ``trial``."""

    def describe(self) -> dict:
        """The class and the fields, JSON-ready (``PERTURBATIONS.from_description`` rebuilds it)."""
        return describe_instance(self, tuples_as_lists=True)


def uniform_scale(rng, half_width: float, size):
    """Factors ``U(1 - half_width, 1 + half_width)`` of shape ``size``, as lists."""
    return rng.uniform(1 - half_width, 1 + half_width, size).tolist()


@dataclass(frozen=True)
class Payload(Perturbation):
    """A point mass at the payload frame: ``U(lo, hi)`` times ``reference_kg`` (``in_kg``: drawn in kilograms)."""

    lo: float = 0.0
    hi: float = 0.0
    reference_kg: float = 1.0
    in_kg: bool = False
    kind = "payload"

    def draw(self, rng, arm) -> dict:
        value = float(rng.uniform(self.lo, self.hi))
        return {"payload": None if self.in_kg else value, "payload_kg": value * self.reference_kg}

    def apply(self, sample, trial) -> None:
        trial.plant["payload_kg"] = sample["payload_kg"]


@dataclass(frozen=True)
class LinkMass(Perturbation):
    """Each driven joint's body (mass and rotational inertia) times ``U(1 - half_width, 1 + half_width)``."""

    half_width: float = 0.0
    kind = "link_mass"

    def draw(self, rng, arm) -> dict:
        return {"body_scale": uniform_scale(rng, self.half_width, arm.nv)}

    def apply(self, sample, trial) -> None:
        trial.plant["body_scale"] = sample["body_scale"]


@dataclass(frozen=True)
class FrictionScale(Perturbation):
    """Viscous, Coulomb and static friction of each joint times ``U(1 - half_width, 1 + half_width)``."""

    half_width: float = 0.0
    kind = "friction"

    def draw(self, rng, arm) -> dict:
        return {"friction_scale": uniform_scale(rng, self.half_width, arm.nv)}

    def apply(self, sample, trial) -> None:
        from pinvsc.model.drives import Friction

        trial.plant["frictions"] = [
            Friction(f.viscous * s, f.coulomb * s, f.static * s, f.stribeck_velocity, f.regularization_velocity)
            for f, s in zip(trial.arm.frictions, sample["friction_scale"])]


@dataclass(frozen=True)
class MotorConstants(Perturbation):
    """K_t, K_e and R of each drive, each times ``U(1 - half_width, 1 + half_width)``."""

    half_width: float = 0.0
    kind = "motor"

    def draw(self, rng, arm) -> dict:
        return {"motor_scale": uniform_scale(rng, self.half_width, (arm.nv, 3))}

    def apply(self, sample, trial) -> None:
        from pinvsc.model.drives import DCMotor

        # K_t and K_e drawn apart on purpose: the one place the K_e = K_t rule is not applied
        trial.plant["drives"] = [
            DCMotor.with_model_error(d, torque_constant=d.torque_constant * s[0], back_emf_constant=d.back_emf_constant * s[1],
                    resistance=d.resistance * s[2]) for d, s in zip(trial.arm.drives, sample["motor_scale"])]


@dataclass(frozen=True)
class EncoderCounts(Perturbation):
    """Encoder counts per motor revolution, one of ``choices`` (None: no quantisation)."""

    choices: tuple = (None,)
    kind = "counts_per_rev"

    def draw(self, rng, arm) -> dict:
        return {"counts_per_rev": self.choices[int(rng.integers(len(self.choices)))]}

    def apply(self, sample, trial) -> None:
        trial.sensor["counts_per_rev"] = sample["counts_per_rev"]


@dataclass(frozen=True)
class AngleNoise(Perturbation):
    """White Gaussian noise on the measured angle, standard deviation ``U(lo, hi)`` [motor rad]."""

    lo: float = 0.0
    hi: float = 0.0
    kind = "noise_std"

    def draw(self, rng, arm) -> dict:
        return {"noise_std": float(rng.uniform(self.lo, self.hi))}

    def apply(self, sample, trial) -> None:
        trial.sensor["noise_std"] = sample["noise_std"]


@dataclass(frozen=True)
class PeriodScale(Perturbation):
    """The controller's sample period times ``U(lo, hi)`` (the plant step kept)."""

    lo: float = 1.0
    hi: float = 1.0
    kind = "sample_period"

    def draw(self, rng, arm) -> dict:
        return {"period_factor": float(rng.uniform(self.lo, self.hi))}

    def apply(self, sample, trial) -> None:
        trial.period_factor *= sample["period_factor"]


ARM_PARTS = (Payload(), LinkMass(), FrictionScale(), MotorConstants())  # the built-ins that change the arm
