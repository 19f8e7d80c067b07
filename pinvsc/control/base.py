"""The interface every controller implements, and the gain helpers they share.

A controller is a frozen dataclass whose fields hold its parameters (each a
scalar, a per-joint ``(n,)`` vector or a batch ``(K, n)`` / ``(K, 1)``) and
that names, as class attributes, what :func:`pinvsc.simulate` needs to run
it: its compiled **law**, its parameter names, the number of state
variables it keeps per loop, the internal signals it records, and its
initial state for a holding voltage. ``simulate`` composes the law with the
sensor, the drive and the plant; it never asks which class it holds, so a
new controller is one class in one file (see ``pd.py`` for the smallest).

The law is a numba function of one loop::

    law(e, ed, G, S, O, k, j, dt) -> u

* ``e``, ``ed``: the measured motor-shaft error and its rate [motor rad,
  rad/s] of run k, loop j;
* ``G (P, K, n)``: the parameters, rows in the order of ``params``;
* ``S (n_states, K, n)``: the law's own state, updated in place;
* ``O (len(traces), K, n)``: the internal signals it records, written;
* ``dt``: the sample period [s];
* returns the armature voltage [V] before the drive's ±U_max clip.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import fields, replace
from typing import ClassVar

import numpy as np

from pinvsc.control.registry import register  # the plugins machinery, controller instance
from pinvsc.plugins import describe_instance
from pinvsc.errors import ParameterError


def as_gain(name: str, value, allow_zero: bool = True) -> np.ndarray:
    """A validated gain array: finite, >= 0 (or > 0), at most 2-D (text and bools refused)."""
    try:
        if isinstance(value, (str, bytes, bool, np.bool_)) or value is None:
            raise TypeError
        arr = np.asarray(value, dtype=float)
        if arr.size == 0:
            raise ValueError
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"gain {name}={value!r} is not a number or array of numbers",
                             name=name, value=value) from exc
    if arr.ndim > 2:
        raise ParameterError(f"gain {name} has shape {arr.shape}; use a scalar, (n,) or (K, n)",
                             name=name, value=value)
    bad = ~np.isfinite(arr) | ((arr < 0) if allow_zero else (arr <= 0))
    if bad.any():
        need = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"gain {name}={value!r} must be finite and {need}", name=name, value=value)
    return arr


def expand_gain(name: str, arr: np.ndarray, n: int) -> np.ndarray:
    """Broadcast a scalar, (n,), (K, 1) or (K, n) gain to (K, n)."""
    if arr.ndim == 0:
        return np.full((1, n), float(arr))
    if arr.ndim == 1:
        if arr.shape[0] != n:
            raise ParameterError(
                f"gain {name} has {arr.shape[0]} entries but the arm has {n} joints; "
                "give one per joint, a scalar, or a (K, n) batch"
            )
        return arr[None, :].copy()
    if arr.shape[1] not in (1, n):
        raise ParameterError(f"gain {name} has shape {arr.shape}; expected (K, 1) or (K, {n})",
                             name=name, value=arr)
    return np.ascontiguousarray(np.broadcast_to(arr, (arr.shape[0], n)))


def voltage_share(voltage_limit) -> np.ndarray:
    """``U_max_j / max_i U_max_i`` per joint ``(n,)``: the share of a shared voltage gain loop j gets
    (exactly 1.0 on every joint when the drives have one U_max)."""
    u = np.asarray(voltage_limit, dtype=float)
    return u / u.max()


class Controller(ABC):
    """A sampled controller of K arms: measured ``(e, ed) -> U`` in every loop.

    Class attributes (each subclass sets them):
        params: the parameter names, in the row order of the law's ``G``.
        positive: those that must be > 0 (the others >= 0).
        n_states: state variables the law keeps per loop.
        traces: names of the internal signals the law records per loop.
        bounds: default search bounds ``{name: (lo, hi)}`` for :func:`pinvsc.optimize`.
        default_tune: the parameters :func:`pinvsc.optimize` tunes when ``tune=`` is not given
            (empty: every parameter in ``params``).
        voltages: the parameters that are voltage-scaled gains (their output is a share of the
            drive's voltage). A value shared by several loops is applied on loop j as
            ``value * U_max_j / max_i U_max_i`` (:func:`voltage_share`): the value is the one on the
            strongest drive, in its units, and a weak drive gets its share of it, so that one 12 V
            wrist does not cap 48 V shoulders. On an arm whose drives have one U_max the share is 1.
        integral_action: the law removes a steady error by itself (an integral term holds the load).

    The search a controller describes (:meth:`search_space`) is what tuning, gain maps, the
    command line and scenario files read: none of them names a law.
    """

    params: ClassVar[tuple[str, ...]] = ()
    positive: ClassVar[tuple[str, ...]] = ()
    n_states: ClassVar[int] = 0
    traces: ClassVar[tuple[str, ...]] = ()
    bounds: ClassVar[dict] = {}
    default_tune: ClassVar[tuple[str, ...]] = ()
    voltages: ClassVar[tuple[str, ...]] = ()
    integral_action: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs):
        """Register every subclass (:mod:`.registry`) so that its descriptions load back."""
        super().__init_subclass__(**kwargs)
        register(cls)

    def __post_init__(self) -> None:
        for name in self.params:
            object.__setattr__(self, name, as_gain(name, getattr(self, name), name not in self.positive))

    @classmethod
    def tuned_by_default(cls) -> tuple[str, ...]:
        """The parameters tuned when ``tune=`` is not given: ``default_tune``, else every parameter."""
        return tuple(cls.default_tune) or tuple(cls.params)

    @classmethod
    def search_space(cls) -> dict:
        """What a search of this law tunes by default: ``{"tune", "bounds", "voltages"}``."""
        return {"tune": cls.tuned_by_default(), "bounds": dict(cls.bounds), "voltages": tuple(cls.voltages)}

    def switches_by_design(self) -> bool:
        """Does the law reverse its voltage by design (a sign law)? Then the default search reports
        chattering instead of constraining it (:func:`pinvsc.sim.acceptance.default_constraints`)."""
        return False

    @property
    @abstractmethod
    def law(self):
        """The compiled law (a numba function, see the module doc)."""

    # ----------------------------------------------------------- parameters
    def gains(self, n: int) -> np.ndarray:
        """The parameters as one ``(P, K, n)`` array (rows in ``params`` order)."""
        g = [expand_gain(nm, getattr(self, nm), n) for nm in self.params]
        K = max((a.shape[0] for a in g), default=1)
        for nm, a in zip(self.params, g):
            if a.shape[0] not in (1, K):
                raise ParameterError(f"gain {nm} has a batch of {a.shape[0]}, others have {K}")
        return np.ascontiguousarray(np.stack([np.broadcast_to(a, (K, n)) for a in g]))

    def replace(self, **values) -> "Controller":
        """The same controller with some parameters (or other fields) replaced."""
        valid = [f.name for f in fields(self)]
        unknown = set(values) - set(valid)
        if unknown:
            raise ParameterError(f"{type(self).__name__} has no field {sorted(unknown)}; valid: {', '.join(valid)}")
        return replace(self, **values)

    def select(self, k: int, n: int) -> "Controller":
        """The controller of run k of a batch (K = 1) for an n-joint arm."""
        G = self.gains(n)
        return self.replace(**{nm: G[i, k].copy() for i, nm in enumerate(self.params)})

    def describe(self) -> dict:
        """The controller's type and every field, JSON-ready.

        ``type`` is the class name, ``class`` its ``"module:QualName"`` and, for a
        class defined outside pinvsc, ``source`` the absolute path of its module's
        file: what :func:`pinvsc.control.from_description` needs to rebuild
        it in another process.
        """
        return describe_instance(self)

    # -------------------------------------------------------- initial state
    def holding_error(self, u_hold: np.ndarray, G: np.ndarray) -> np.ndarray:
        """Motor error ``(K, n)`` at which the law outputs ``u_hold`` at rest (ed = 0).

        The default solves ``law(e, 0) = u_hold`` by Newton's method with a
        numerical slope, loop by loop, and returns 0 where the law cannot
        (a flat or switching law); subclasses with a closed form override it.
        """
        K, n = u_hold.shape
        e = np.zeros((K, n))
        law = self.law
        S0 = self.initial_law_state(u_hold, G)
        S = S0.copy()
        O = np.zeros((len(self.traces), K, n))

        def residual(x, k, j):
            S[:] = S0  # the law may update its state: evaluate it from the start state
            return law(x, 0.0, G, S, O, k, j, 1.0) - u_hold[k, j]

        for k in range(K):
            for j in range(n):
                x, tol = 0.0, 1e-12 * max(1.0, abs(u_hold[k, j]))
                for _ in range(20):
                    f = residual(x, k, j)
                    if abs(f) <= tol:
                        e[k, j] = x
                        break
                    h = 1e-6 * max(1.0, abs(x))
                    slope = (residual(x + h, k, j) - f) / h
                    if slope == 0.0 or not np.isfinite(slope):
                        break
                    x -= f / slope
        return e

    def initial_law_state(self, u_hold: np.ndarray, G: np.ndarray) -> np.ndarray:
        """The law's state ``(n_states, K, n)`` at the start, holding ``u_hold`` (default zeros)."""
        return np.zeros((self.n_states,) + u_hold.shape)
