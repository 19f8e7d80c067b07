"""Second-order sliding mode: the super-twisting algorithm on the paper's sigma."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from pinvsc.control.base import Controller
from pinvsc.control.vsc import PAPER_K_SIGMA, PAPER_LAMBDA, record_sigma_u1_u2, sliding_terms

# G rows: lam, k_sigma, alpha, beta, z_max; S rows: z; O rows: sigma, u1, u2
_LAM, _KS, _ALPHA, _BETA, _ZMAX = range(5)


@njit(cache=True)
def law_super_twisting(e, ed, G, S, O, k, j, dt):
    """``u = alpha sqrt|sigma| sgn(sigma) + z + K_sigma lambda ed``, ``z += dt beta sgn(sigma)``.

    The integral term z is clamped to ``+-z_max`` (anti-windup at the drive's
    voltage scale).
    """
    s, a2 = sliding_terms(e, ed, G[_LAM, k, j], G[_KS, k, j])
    sgn = (s > 0.0) - (s < 0.0)
    z = S[0, k, j]
    a1 = G[_ALPHA, k, j] * math.sqrt(abs(s)) * sgn + z
    zmax = G[_ZMAX, k, j]
    S[0, k, j] = min(max(z + dt * G[_BETA, k, j] * sgn, -zmax), zmax)
    return record_sigma_u1_u2(O, k, j, s, a1, a2)


@dataclass(frozen=True)
class SuperTwisting(Controller):
    """Super-twisting (second-order sliding-mode) controller on the paper's sliding variable.

    .. math::
        \\sigma = K_\\sigma (\\lambda e + \\dot e), \\quad
        U = \\alpha \\sqrt{|\\sigma|}\\,\\mathrm{sgn}(\\sigma) + z + K_\\sigma \\lambda \\dot e, \\quad
        \\dot z = \\beta\\,\\mathrm{sgn}(\\sigma)

    The control is continuous (no boundary layer): the discontinuity is
    moved into the derivative of z, which removes the chattering of the
    first-order law up to the sampling's own.

    Args:
        lam: lambda, slope of the sliding line [1/s].
        alpha: gain of the square-root term [V / sqrt(unit of sigma)].
        beta: integral gain [V/s].
        k_sigma: K_sigma, scale of sigma (as in :class:`VSC`), > 0.
        z_max: clamp of the integral term [V] (anti-windup), > 0.

    Traces: ``sigma``, ``u1`` (the twisting part with z), ``u2`` (K_sigma lambda ed).

    Its search (:meth:`~pinvsc.control.base.Controller.search_space`): ``lam``, ``alpha``, ``beta``
    tuned by default; ``alpha`` and ``beta`` are voltage gains (a shared value is the strongest
    drive's, each loop gets ``value * U_max_j / max U_max``); ``z_max`` is a clamp, not scaled.
    """

    lam: object = PAPER_LAMBDA
    alpha: object = 2.0
    beta: object = 20.0
    k_sigma: object = PAPER_K_SIGMA
    z_max: object = 24.0

    params: ClassVar[tuple[str, ...]] = ("lam", "k_sigma", "alpha", "beta", "z_max")
    positive: ClassVar[tuple[str, ...]] = ("k_sigma", "z_max")  # K_sigma = 0: sigma = 0, no control
    n_states: ClassVar[int] = 1
    traces: ClassVar[tuple[str, ...]] = ("sigma", "u1", "u2")
    bounds: ClassVar[dict] = {"lam": (1.0, 200.0), "alpha": (0.1, 200.0), "beta": (1.0, 1e5),
                              "k_sigma": (1e-3, 0.1)}
    default_tune: ClassVar[tuple[str, ...]] = ("lam", "alpha", "beta")
    # alpha [V / sqrt(sigma)] and beta [V/s] scale the law's voltage: voltage gains, each loop gets its
    # drive's share of a shared value. z_max is a clamp, not a gain: it is not scaled (set it per joint
    # at each drive's U_max).
    voltages: ClassVar[tuple[str, ...]] = ("alpha", "beta")
    integral_action: ClassVar[bool] = True

    @property
    def law(self):
        return law_super_twisting

    def holding_error(self, u_hold: np.ndarray, G: np.ndarray) -> np.ndarray:
        """At rest the integral term holds the arm: zero error."""
        return np.zeros_like(u_hold)

    def initial_law_state(self, u_hold: np.ndarray, G: np.ndarray) -> np.ndarray:
        return np.clip(u_hold, -G[_ZMAX], G[_ZMAX])[None].copy()
