"""What a run is, decided before it runs: :func:`pinvsc.sim.loop.check_run`'s plan, the reference and
feedforward on the sample grid, and what is recorded.

These are what :func:`pinvsc.simulate` hands from one step to the next (checking, sampling the
reference, building the loop's state, the loop, the result) instead of a dozen positional values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RunPlan:
    """A checked run (:func:`pinvsc.sim.loop.check_run`).

    Attributes:
        settings: the :class:`~pinvsc.SimSettings` used (the arm's own when none were given).
        sensor: the :class:`~pinvsc.control.SensorModel` (the perfect sensor when none was given).
        gains: the controller's parameters ``(P, K, n)``.
        samples: the number of sample periods M on the horizon.
        record_every: the recording stride [samples].
        horizon: the simulated time [s].
        record: ``"full"`` or ``"metrics"``.
    """

    settings: object
    sensor: object
    gains: np.ndarray
    samples: int
    record_every: int
    horizon: float
    record: str = "full"

    @property
    def runs(self) -> int:
        """K, the runs in the batch."""
        return int(self.gains.shape[1])


@dataclass(frozen=True)
class SampledReference:
    """The reference and the feedforward at the M + 1 sample instants.

    Attributes:
        t: the sample instants ``(M + 1,)`` [s].
        values: :meth:`pinvsc.paths.reference.Reference.sample` at them (``q``, ``qd``, ``theta`` ...).
        feedforward: the table ``(M + 1 or 1, n)`` [V] (:func:`pinvsc.sim.feedforward.voltage_table`).
        feedforward_at_rest: its value ``(n,)`` [V] before the path starts.
    """

    t: np.ndarray
    values: dict
    feedforward: np.ndarray
    feedforward_at_rest: np.ndarray


@dataclass(frozen=True)
class Recording:
    """What the loop records: the trace ``names``, the recorded sample indices ``samples`` and ``split``,
    the sample where the path ends (the accumulators are kept there)."""

    names: tuple
    samples: np.ndarray
    split: int
