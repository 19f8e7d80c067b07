"""The interface every sensor implements: a compiled measurement law, its parameters, its per-loop state.

A sensor sits between the plant and the control law, sampled with the
controller: from the plant state it makes the motor-shaft angle and rate
the law sees. It is shaped like :class:`~pinvsc.control.Controller`: a
class whose fields are its parameters, naming as class attributes its
compiled **law** and the size of its per-loop state; every subclass
registers itself in ``SENSORS`` (a :class:`pinvsc.plugins.Registry`) under
its class name, ``module:QualName`` and its ``kind`` (the scenario's
``[sensor] type``: ``"encoder"`` for :class:`pinvsc.Sensor`), and
:meth:`SensorModel.describe` / :func:`sensor_from_description` round-trip it.

The law is a numba function of run k at one sample::

    law(X, N, S, noise, period, Mt, Z, first, k) -> None

* ``X (3, K, n)``: the plant state (q, v, I) [rad, rad/s, A];
* ``N (n,)``: the gear ratios (motor angle = N q);
* ``S (P,)``: the sensor's parameters, :meth:`SensorModel.parameters` (float64);
* ``noise (K, n)``: this sample's angle noise, :meth:`SensorModel.noise`;
* ``period``: the sample period [s];
* ``Mt (2, K, n)``: written: the measured motor angle ``Mt[0]`` and rate ``Mt[1]``;
* ``Z (n_states, K, n)``: the sensor's own state, updated in place (zeros at the start);
* ``first``: True at the first sample (no previous measurement);
* ``k``: the run.

The simulation loop (:mod:`pinvsc.sim.stepping`) calls the law itself, run
by run, as a first-class function (``pinvsc.sim.state.SENSOR_LAW_TYPE``),
with ``S = parameters(period)``, ``Z = initial_state(K, n)`` and the rows of
``noise(M + 1, K, n)``; a ``perfect`` sensor it does not call.
:meth:`SensorModel.measure` runs the law over a whole batch (for tests and
scripts).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numba import njit

from pinvsc.errors import ParameterError
from pinvsc.plugins import Registry, describe_instance

SENSORS = Registry("sensor", "SensorModel")


@njit(cache=False)
def measure_batch(law, X, N, S, noise, period, Mt, Z, first):
    """``law`` for every run of the batch (compiled once per law)."""
    for k in range(X.shape[1]):
        law(X, N, S, noise, period, Mt, Z, first, k)


class SensorModel(ABC):
    """A measurement law of K arms: plant state ``-> (theta, theta_dot)`` measured, every sample.

    Class attributes (each subclass may set them):
        kind: the scenario name it registers under (``[sensor] type``), "" for none.
        n_states: rows of the per-loop state ``Z``.
    """

    kind: ClassVar[str] = ""
    n_states: ClassVar[int] = 0

    def __init_subclass__(cls, **kwargs):
        """Register every subclass in ``SENSORS`` so that its descriptions load back."""
        super().__init_subclass__(**kwargs)
        SENSORS.register(cls, *((cls.kind,) if cls.__dict__.get("kind") else ()))

    @property
    @abstractmethod
    def law(self):
        """The compiled measurement law (a numba function, see the module doc)."""

    def parameters(self, period: float) -> np.ndarray:
        """The law's parameters ``S (P,)`` for a sample ``period`` [s] (default: none)."""
        return np.zeros(0)

    @property
    def perfect(self) -> bool:
        """True when the law measures the state exactly (the loop may then skip it)."""
        return False

    @property
    def draws_noise(self) -> bool:
        """Whether :meth:`noise` may differ at every sample (the memory a run needs for it); default:
        any sensor that measures."""
        return not self.perfect

    def noise(self, samples: int, K: int, n: int) -> np.ndarray:
        """Angle noise ``(samples, K, n)``, or ``(1, K, n)`` when it is the same at every sample."""
        return np.zeros((1, K, n))

    def initial_state(self, K: int, n: int) -> np.ndarray:
        """The state ``Z (max(n_states, 1), K, n)`` at the start: zeros."""
        return np.zeros((max(self.n_states, 1), K, n))

    def measure(self, X, N, noise, period, Mt, Z, first) -> None:
        """Run the law on every run of a batch: ``Mt`` written, ``Z`` updated (module doc)."""
        measure_batch(self.law, X, np.ascontiguousarray(N, dtype=float),
                      np.ascontiguousarray(self.parameters(period), dtype=float),
                      np.ascontiguousarray(noise, dtype=float), float(period), Mt, Z, bool(first))

    def describe(self) -> dict:
        """The sensor's class and every field, JSON-ready (what :func:`sensor_from_description` rebuilds)."""
        return describe_instance(self)


def check_sensor(sensor, argument: str = "sensor") -> None:
    """Refuse anything but a :class:`SensorModel`, naming the known types."""
    if not isinstance(sensor, SensorModel):
        raise ParameterError(f"{argument} must be a pinvsc.control.SensorModel (e.g. pinvsc.Sensor(...); known types: "
                             f"{', '.join(SENSORS.known_types())}), got {type(sensor).__name__}")


def sensor_from_description(d: dict, plugins=None) -> SensorModel:
    """The sensor a ``describe()`` dict describes; one without ``type`` and ``class`` is the encoder's
    (:meth:`pinvsc.Sensor.describe`, which keeps the fields alone). A user's class loads only from the
    code ``plugins`` opts into (:func:`pinvsc.optin.opt_in`)."""
    if isinstance(d, dict) and "type" not in d and "class" not in d:
        d = {"type": "encoder", **d}
    return SENSORS.from_description(d, lambda v: tuple(v) if isinstance(v, list) else v, plugins=plugins)
