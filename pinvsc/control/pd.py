"""PD baseline on motor-shaft errors."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from pinvsc.control.base import Controller


@njit(cache=True)
def law_pd(e, ed, G, S, O, k, j, dt):
    """``u = K_p e + K_d ed``."""
    a1 = G[0, k, j] * e
    a2 = G[1, k, j] * ed
    O[0, k, j] = a1
    O[1, k, j] = a2
    return a1 + a2


@dataclass(frozen=True)
class PD(Controller):
    """PD baseline on motor-shaft errors: ``U = K_p e + K_d ed`` [V].

    Args:
        kp: K_p [V / rad].
        kd: K_d [V s / rad].

    Traces: ``u1`` (K_p e), ``u2`` (K_d ed).
    """

    kp: object = 10.5
    kd: object = 0.9

    params: ClassVar[tuple[str, ...]] = ("kp", "kd")
    traces: ClassVar[tuple[str, ...]] = ("u1", "u2")
    bounds: ClassVar[dict] = {"kp": (0.1, 500.0), "kd": (0.0, 20.0)}  # [V/rad], [V s/rad]
    default_tune: ClassVar[tuple[str, ...]] = ("kp", "kd")
    # kp, kd are linear gains of the motor error, whose right size is the loop's (inertia, gear), not the
    # supply's: not voltage-scaled

    @property
    def law(self):
        return law_pd

    def holding_error(self, u_hold: np.ndarray, G: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(G[0] > 0, u_hold / G[0], 0.0)
