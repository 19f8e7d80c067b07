"""The time scaling of a path: ``s(t / T)`` by a trapezoidal-velocity or quintic profile, and the hold.

Because velocity scales with ``1/T`` and acceleration with ``1/T^2``, the
shortest duration the joint limits allow follows in closed form from the
peaks at T = 1 (:func:`pinvsc.shortest_duration`).
"""

from __future__ import annotations

import numpy as np

from pinvsc.errors import ChoiceError, ParameterError

PROFILES = ("trapezoid", "quintic")
# A timed path (poses or joint rows with their times) is followed at its own
# times: s = t / T, the path's parameter already being time.
TIMED = "timed"
MAX_DURATION = 1e9  # [s] (about 30 years): beyond, the timing's 1/T^2 arithmetic overflows
# The hold phase: after its duration a reference stays at its end point for
# `hold` seconds, so that a run shows what the gains do once the arm stops
# (docs/simulation.md, "The hold phase"). Default for any path but the paper's:
HOLD_MIN = 1.0  # [s]
HOLD_SHARE = 0.25  # of the path's duration
MAX_HOLD = 1e6  # [s]


def default_hold(duration: float) -> float:
    """The default hold [s] after a path of ``duration`` [s]: max(1 s, 25 % of the duration)."""
    return float(max(HOLD_MIN, HOLD_SHARE * float(duration)))


def time_scaling(tau: np.ndarray, profile: str, blend: float = 0.25):
    """Normalised timing ``s(tau)``, ``ds/dtau``, ``d2s/dtau2`` for tau in [0, 1].

    ``trapezoid``: constant acceleration for the first ``blend`` of the time,
    constant velocity, constant deceleration for the last ``blend``.
    ``quintic``: ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero velocity and
    acceleration at both ends). ``timed`` (:data:`TIMED`): ``s = tau``, for a
    path whose parameter is already its time (its own rest at the ends).
    """
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    if profile == TIMED:
        return tau, np.ones_like(tau), np.zeros_like(tau)
    if profile == "quintic":
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        sd = 30 * tau**2 * (1 - tau) ** 2
        sdd = 60 * tau * (1 - tau) * (1 - 2 * tau)
        return s, sd, sdd
    if profile == "trapezoid":
        if not 0 < blend <= 0.5:
            raise ParameterError(f"blend={blend!r} must be in (0, 0.5] (fraction of the duration)")
        vmax = 1.0 / (1.0 - blend)
        amax = vmax / blend
        s = np.where(
            tau < blend,
            0.5 * amax * tau**2,
            np.where(tau <= 1 - blend, 0.5 * amax * blend**2 + vmax * (tau - blend),
                     1.0 - 0.5 * amax * (1 - tau) ** 2),
        )
        sd = np.where(tau < blend, amax * tau, np.where(tau <= 1 - blend, vmax, amax * (1 - tau)))
        sdd = np.where(tau < blend, amax, np.where(tau <= 1 - blend, 0.0, -amax))
        return s, sd, sdd
    raise ChoiceError("profile", profile, PROFILES)
