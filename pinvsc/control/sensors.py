"""What the controller measures: the motor-shaft angle and its rate.

:class:`Sensor`, the first :class:`~pinvsc.control.sensor_base.SensorModel`
(registered as ``"encoder"``), sits between the plant and the control law,
sampled with the controller. It models an incremental encoder on the motor shaft
(quantisation to ``2 pi / counts_per_rev`` motor rad), additive Gaussian
noise on the angle, and how the rate is obtained: exactly (a tachometer, or
the perfect sensor of an ideal simulation), by a backward difference of the
measured angle over one sample period, or by that difference through a
first-order low-pass filter. The default is the perfect sensor.

The computation delay is not the sensor's: it is a property of the digital
controller (:class:`pinvsc.SimSettings`), modelled once, there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from pinvsc.control.sensor_base import SensorModel
from pinvsc.errors import ChoiceError, ParameterError
from pinvsc.plugins import describe_instance

VELOCITY = ("exact", "difference", "filtered")
# rows of the sensor's own state Z: the previous measured angle, the filtered rate
Z_THETA, Z_OMEGA = range(2)


@dataclass(frozen=True)
class Sensor(SensorModel):
    """Measurement of the motor-shaft angle and rate, sampled with the controller (an encoder).

    Args:
        counts_per_rev: encoder counts per motor revolution (None: no
            quantisation); the angle is rounded to ``2 pi / counts_per_rev`` [rad].
        velocity: ``"exact"`` (the true rate), ``"difference"`` (backward
            difference of the measured angle over one sample period) or
            ``"filtered"`` (that difference through a first-order low-pass).
        cutoff_hz: the low-pass cut-off [Hz] for ``"filtered"``.
        noise_std: standard deviation of white Gaussian noise on the angle [motor rad].
        seed: seed of the noise: an int (run k of a batch uses ``seed + k``,
            so a batch equals K single runs seeded ``seed``, ``seed + 1`` ...),
            or a sequence of one seed per run. None with noise: unseeded.
    """

    counts_per_rev: int | None = None
    velocity: str = "exact"
    cutoff_hz: float | None = None
    noise_std: float = 0.0
    seed: object = None
    kind = "encoder"
    n_states = 2  # Z_THETA, Z_OMEGA

    @property
    def law(self):
        """:func:`encoder_k`, its parameters ``S = (mode, resolution, filter gain)``."""
        return encoder_k

    def parameters(self, period: float) -> np.ndarray:
        return np.array([float(self.mode()), self.resolution, self.filter_gain(period)])

    def __post_init__(self) -> None:
        if not isinstance(self.velocity, str) or self.velocity not in VELOCITY:
            raise ChoiceError("velocity", self.velocity, VELOCITY)
        c = self.counts_per_rev
        if c is not None and (isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 1):
            raise ParameterError(f"counts_per_rev={c!r} must be a whole number >= 1 (or None)")
        if self.velocity == "filtered":
            f = self.cutoff_hz
            if not isinstance(f, (int, float)) or isinstance(f, bool) or not (math.isfinite(f) and f > 0):
                raise ParameterError(f"cutoff_hz={f!r} must be a finite frequency > 0 [Hz] for velocity='filtered'")
        elif self.cutoff_hz is not None:
            raise ParameterError(f"cutoff_hz={self.cutoff_hz!r} applies to velocity='filtered' only")
        n = self.noise_std
        if not isinstance(n, (int, float)) or isinstance(n, bool) or not (math.isfinite(n) and n >= 0):
            raise ParameterError(f"noise_std={n!r} must be a finite number >= 0 [motor rad]")
        self._check_seed()

    def _check_seed(self) -> None:
        """The seed's form (its length is checked against the batch by :meth:`noise`)."""
        s = self.seed
        if s is None or (isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0):
            return
        try:
            if isinstance(s, (str, bytes, bool, np.bool_)):
                raise TypeError
            seeds = list(s)
        except TypeError:
            seeds = None
        if seeds is None or not seeds or not all(
                isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) and v >= 0 for v in seeds):
            raise ParameterError(f"seed={s!r} must be None, an int >= 0 or a sequence of ints >= 0 (one per run)")

    @property
    def resolution(self) -> float:
        """Angle quantum [motor rad], 0 for none."""
        return 0.0 if self.counts_per_rev is None else 2.0 * math.pi / self.counts_per_rev

    @property
    def perfect(self) -> bool:
        return self.counts_per_rev is None and self.velocity == "exact" and self.noise_std == 0

    @property
    def draws_noise(self) -> bool:
        return bool(self.noise_std)

    def mode(self) -> int:
        return VELOCITY.index(self.velocity)

    def filter_gain(self, period: float) -> float:
        """Discrete first-order low-pass gain ``1 - exp(-2 pi f_c T_s)`` (1 without a filter)."""
        if self.velocity != "filtered":
            return 1.0
        return -math.expm1(-2.0 * math.pi * self.cutoff_hz * period)

    def noise(self, samples: int, K: int, n: int) -> np.ndarray:
        """Angle noise ``(samples, K, n)`` [motor rad]; run k drawn from its own seeded generator."""
        if self.noise_std == 0:
            return np.zeros((1, K, n))
        seeds = self._seeds(K)
        out = np.empty((samples, K, n))
        for k, s in enumerate(seeds):
            out[:, k, :] = np.random.default_rng(s).standard_normal((samples, n)) * self.noise_std
        return out

    def _seeds(self, K: int) -> list:
        if self.seed is None:
            return [None] * K
        if isinstance(self.seed, (int, np.integer)) and not isinstance(self.seed, bool):
            if self.seed < 0:
                raise ParameterError(f"seed={self.seed!r} must be >= 0")
            return [int(self.seed) + k for k in range(K)]
        seeds = list(self.seed)
        if len(seeds) != K or not all(isinstance(s, (int, np.integer)) and s >= 0 for s in seeds):
            raise ParameterError(f"seed must be an int >= 0 or {K} ints >= 0 (one per run), got {self.seed!r}")
        return [int(s) for s in seeds]

    def describe(self) -> dict:
        """The one description format of every plug-in (``type``, ``class``, the fields); a seed sequence
        as a list. A description with the fields alone (files written before) still loads as the encoder."""
        out = describe_instance(self)
        if out["seed"] is not None and not isinstance(out["seed"], int):
            out["seed"] = [int(v) for v in self.seed]
        return out


@njit(cache=True, inline="always")
def measure_k(X, N, mode, resolution, alpha, noise, period, Mt, Z, first, k):
    """Measured motor angle ``Mt[0]`` and rate ``Mt[1]`` of run k's loops.

    ``X (3, K, n)`` is the plant state (q, v, I), ``N (n,)`` the gear
    ratios, ``mode`` the index of the velocity method in ``VELOCITY``,
    ``noise (K, n)`` this sample's angle noise, ``Z (2, K, n)`` the sensor's
    state; ``first`` starts the difference from the current angle (zero rate).
    """
    n = X.shape[2]
    for j in range(n):
        th = N[j] * X[0, k, j] + noise[k, j]
        if resolution > 0.0:
            th = math.floor(th / resolution + 0.5) * resolution
        if mode == 0:
            om = N[j] * X[1, k, j]
        else:
            raw = 0.0 if first else (th - Z[Z_THETA, k, j]) / period
            if mode == 1:
                om = raw
            else:
                om = Z[Z_OMEGA, k, j] + alpha * (raw - Z[Z_OMEGA, k, j])
                Z[Z_OMEGA, k, j] = om
        Z[Z_THETA, k, j] = th
        Mt[0, k, j] = th
        Mt[1, k, j] = om


@njit(cache=True)
def encoder_k(X, N, S, noise, period, Mt, Z, first, k):
    """The encoder's law in the sensor contract (:mod:`.sensor_base`): :func:`measure_k` with
    ``S = (mode, resolution, alpha)``."""
    measure_k(X, N, int(S[0]), S[1], S[2], noise, period, Mt, Z, first, k)
