"""The ``Path`` protocol: the tool's way through space, apart from its timing.

A path is a curve of the tool in world coordinates over a path parameter
``s`` in [0, 1] (proportional to arc length for a position path): its
position ``p(s)``, its tangent ``p'(s) = dp/ds``, and, when the path
prescribes it, the tool orientation ``R(s)`` with its rate ``w(s)`` (the
angular velocity per unit of ``s``). The reference layer
(:mod:`pinvsc.paths.reference`) solves the IK at knots of ``s`` and times
``s(t)`` separately (:mod:`pinvsc.paths.timing`), so a new shape is one
class: a subclass of :class:`Path` that implements ``position``,
``tangent`` and ``length`` (and ``rotation``/``angular_rate`` when it
turns the tool).

Every subclass registers itself in ``PATHS`` (a :class:`pinvsc.plugins.Registry`)
under its class name, ``module:QualName`` and its ``kind`` (the scenario's
``[path] kind``: ``"line"`` for :class:`~pinvsc.paths.line.Line`).

The keys a class takes in a scenario's ``[path]`` (besides the ones every
kind takes: kind, duration, profile, blend, q0, hold, orientation) are its
own to say, :meth:`Path.scenario_keys`: by default its constructor's
dataclass fields; ``file`` alone for a class read from a CSV (it has a
``from_csv`` classmethod); ``offset`` besides for a two-point path (fields
``start`` and ``end``: the end given from the start); and ``tool_rpy`` (the
orientation held) when it prescribes no orientation. A class sets
``scenario_fields`` to name its fields otherwise. The scenario layer
(:mod:`pinvsc.scenario.path_section`) reads nothing else.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from pinvsc.plugins import Registry, describe_instance

PATHS = Registry("path", "Path")


class Path(ABC):
    """A tool path over ``s`` in [0, 1] (module doc): subclasses implement position, tangent and length.

    Class attributes:
        kind: the scenario name it registers under (``[path] kind``), "" for none.
        oriented: the path prescribes the tool orientation (``orientation="follow"`` by default).
        joint_space: the path is given in joint space (:meth:`joint_knots`); its tool path is the FK.
        scenario_fields: the constructor arguments a scenario's ``[path]`` gives (None: the dataclass
            fields, :meth:`scenario_keys`).
    """

    kind: ClassVar[str] = ""
    scenario_fields: ClassVar[tuple[str, ...] | None] = None  # None: the dataclass fields (scenario_keys)
    oriented: ClassVar[bool] = False  # prescribes the tool's orientation R(s): followed by default
    joint_space: ClassVar[bool] = False  # given as joint rows (joint_knots), not solved by IK

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        PATHS.register(cls, *((cls.kind,) if cls.__dict__.get("kind") else ()))

    @classmethod
    def scenario_arguments(cls) -> tuple[str, ...]:
        """The constructor arguments a scenario gives: ``scenario_fields``, else the dataclass init fields."""
        from dataclasses import fields, is_dataclass

        if cls.scenario_fields is not None:
            return tuple(cls.scenario_fields)
        return tuple(f.name for f in fields(cls) if f.init) if is_dataclass(cls) else ()

    @classmethod
    def reads_file(cls) -> bool:
        """Whether a scenario gives it as a CSV ``file`` (the class has a ``from_csv`` classmethod)."""
        return callable(getattr(cls, "from_csv", None))

    @classmethod
    def two_point(cls) -> bool:
        """Whether it is a two-point path (fields ``start``, ``end``): built with the arm, the start
        defaulting to the tool at ``q0``, the end given or ``offset`` from the start."""
        return not cls.reads_file() and cls.scenario_arguments()[:2] == ("start", "end")

    @classmethod
    def scenario_keys(cls) -> tuple[str, ...]:
        """The ``[path]`` keys of this kind, besides the ones every kind takes (module doc)."""
        if cls.reads_file():
            keys = ("file",)
        elif cls.two_point():
            keys = ("start", "end", "offset") + cls.scenario_arguments()[2:]
        else:
            keys = cls.scenario_arguments()
        held = not (cls.oriented or cls.joint_space)  # a position path: the orientation held, tool_rpy
        return keys + (("tool_rpy",) if held and "tool_rpy" not in keys else ())

    @abstractmethod
    def position(self, s):
        """Tool position ``p(s)`` [m]: ``(3,)`` for a scalar ``s``, ``(S, 3)`` for ``(S,)``."""

    @abstractmethod
    def tangent(self, s):
        """``dp/ds`` [m per unit s], shaped like :meth:`position`."""

    @property
    @abstractmethod
    def length(self) -> float:
        """The path's length [m] (it scales the IK's position tolerance)."""

    def rotation(self, s):
        """The tool orientation ``R(s)`` the path prescribes, ``(3, 3)``; None: not prescribed
        (the reference holds the tool's start orientation, or leaves it free)."""
        return None

    def angular_rate(self, s):
        """The tool's angular velocity per unit ``s`` [rad], ``(3,)`` (zero: a constant orientation)."""
        return np.zeros(3)

    @property
    def duration(self) -> float | None:
        """The path's own duration [s] when it is timed (poses or joint rows with times), else None:
        a timed path is followed at its times (profile ``"timed"``); an untimed one is timed by a profile."""
        return None

    def breakpoints(self) -> np.ndarray:
        """Values of ``s`` where the path's curvature jumps (a blend's ends) or its data lie (a pose):
        the IK places knots there, so that no spline piece straddles a kink."""
        return np.empty(0)

    def where(self, s: float) -> str:
        """Where ``s`` lies, in the user's terms, for error messages (a pose's row, a corner)."""
        return f"s = {float(s):.3f} along the {self.kind or 'path'}"

    def joint_knots(self, arm, n_knots: int):
        """``(s, q, dq/ds)`` knots when the path is given in joint space (no IK), else None."""
        return None

    def describe(self) -> dict:
        """The path's class and fields, JSON-ready (:data:`PATHS` rebuilds it: ``PATHS.from_description``)."""
        return describe_instance(self)


def path_from_description(d: dict, plugins=None) -> Path:
    """The path a :meth:`Path.describe` dict describes (lists become arrays); a user's class loads only
    from the code ``plugins`` opts into (:func:`pinvsc.optin.opt_in`)."""
    return PATHS.from_description(d, _numbers, plugins=plugins)


def _numbers(value):
    """A list of numbers as an array; any other value (a list of names) as it is."""
    if isinstance(value, list):
        try:
            return np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            return value
    return value
