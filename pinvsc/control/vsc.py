"""Variable-structure (sliding-mode) controller of the paper (eqs. 3, 5, 6)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from pinvsc.errors import ChoiceError, ParameterWarning
from pinvsc.control.base import Controller

SWITCHES = ("sign", "sat")

# The paper's non-optimal gains, used in every loop (NOTES.md).
PAPER_K_SIGMA = 0.01
PAPER_LAMBDA = 13.74
PAPER_GAMMA = 3.837
PAPER_DELTA = 0.05

# G rows: lam, gamma, k_sigma, delta, lam_i; S rows: the error's integral z; O rows: sigma, u1, u2
_LAM, _GAMMA, _KS, _DELTA, _LAMI = range(5)


@njit(cache=True, inline="always")
def sliding_terms(e, ed, lam, ks):
    """``sigma = K_sigma (lambda e + ed)`` (eq. 3) and the law's ``u2 = K_sigma lambda ed`` (eq. 5)."""
    return ks * (lam * e + ed), ks * lam * ed


@njit(cache=True, inline="always")
def record_sigma_u1_u2(O, k, j, s, a1, a2):
    """Record the traces ``sigma``, ``u1``, ``u2``; return ``u1 + u2``."""
    O[0, k, j] = s
    O[1, k, j] = a1
    O[2, k, j] = a2
    return a1 + a2


@njit(cache=True, inline="always")
def integral_sliding(e, ed, G, S, k, j, dt):
    """``sigma = K_sigma (lambda e + ed + lambda_i z)`` and ``u2 = K_sigma lambda ed``; z's update.

    z integrates the motor error (``z += dt e``) only while ``|sigma| < delta``
    (conditional integration: a saturated switching term, or a sign law far
    from its surface, does not wind it up) and is clamped to
    ``|K_sigma lambda_i z| <= delta`` (the integral alone at most fills the
    boundary layer, i.e. supplies at most gamma). With ``lambda_i = 0``
    sigma is eq. (3) to the last bit and z is never touched.
    """
    lam, ks, lami = G[_LAM, k, j], G[_KS, k, j], G[_LAMI, k, j]
    s, a2 = sliding_terms(e, ed, lam, ks)
    if lami != 0.0:
        s = ks * (lam * e + ed + lami * S[0, k, j])
        delta = G[_DELTA, k, j]
        if abs(s) < delta:
            zmax = delta / (ks * lami)
            S[0, k, j] = min(max(S[0, k, j] + dt * e, -zmax), zmax)
    return s, a2


@njit(cache=True)
def law_sign(e, ed, G, S, O, k, j, dt):
    """``u = gamma sgn(sigma) + K_sigma lambda ed``, ``sigma = K_sigma (lambda e + ed + lambda_i z)``."""
    s, a2 = integral_sliding(e, ed, G, S, k, j, dt)
    return record_sigma_u1_u2(O, k, j, s, G[_GAMMA, k, j] * ((s > 0.0) - (s < 0.0)), a2)


@njit(cache=True)
def law_sat(e, ed, G, S, O, k, j, dt):
    """``u = gamma sat(sigma / delta) + K_sigma lambda ed``."""
    s, a2 = integral_sliding(e, ed, G, S, k, j, dt)
    x = min(max(s / G[_DELTA, k, j], -1.0), 1.0)
    return record_sigma_u1_u2(O, k, j, s, G[_GAMMA, k, j] * x, a2)


@dataclass(frozen=True)
class VSC(Controller):
    """Variable-structure controller (eqs. 3, 5, 6).

    .. math::
        \\sigma = K_\\sigma (\\lambda e + \\dot e + \\lambda_i z), \\quad z = \\int e\\,dt, \\qquad
        U = \\gamma\\,\\mathrm{sgn}(\\sigma) + K_\\sigma \\lambda \\dot e
        \\quad\\text{or}\\quad
        U = \\gamma\\,\\mathrm{sat}(\\sigma/\\delta) + K_\\sigma \\lambda \\dot e

    Args:
        lam: lambda, slope of the sliding line [1/s].
        gamma: switching amplitude [V], >= 0 (0 switches the sliding term off: a
            :class:`~pinvsc.errors.ParameterWarning`).
        k_sigma: K_sigma, scale of sigma (units as in the paper, errors in motor rad), > 0
            (at 0 the law outputs U = 0 whatever the error).
        delta: boundary layer of ``sat`` (ignored by ``sign``), > 0.
        switch: ``"sign"`` or ``"sat"``.
        lam_i: lambda_i, weight of the error's integral z in sigma [1/s^2], >= 0;
            0 (the default) is the paper's law. z integrates only while
            ``|sigma| < delta`` and is clamped so that ``K_sigma lambda_i |z| <=
            delta`` (conditional integration, no windup; the integral alone
            supplies at most gamma): it removes the steady error a load leaves
            under the boundary layer (docs/extending.md, "Integral action").

    Traces: ``sigma``, ``u1`` (the switching part), ``u2`` (K_sigma lambda ed).

    Its search: ``lam``, ``gamma`` tuned by default; ``gamma`` is a voltage (a shared value is the
    strongest drive's, each loop gets ``gamma * U_max_j / max U_max``); the sign law switches by design.
    """

    lam: object = PAPER_LAMBDA
    gamma: object = PAPER_GAMMA
    k_sigma: object = PAPER_K_SIGMA
    delta: object = PAPER_DELTA
    switch: str = "sat"
    lam_i: object = 0.0

    params: ClassVar[tuple[str, ...]] = ("lam", "gamma", "k_sigma", "delta", "lam_i")
    n_states: ClassVar[int] = 1  # z, the error's integral (untouched while lam_i = 0)
    # K_sigma = 0 makes sigma and u2 vanish: U = 0, no control at all (the arm falls): refused
    positive: ClassVar[tuple[str, ...]] = ("k_sigma", "delta")
    traces: ClassVar[tuple[str, ...]] = ("sigma", "u1", "u2")
    bounds: ClassVar[dict] = {"lam": (1.0, 200.0), "gamma": (0.2, 12.0), "k_sigma": (1e-3, 0.1),
                              "delta": (1e-3, 1.0), "lam_i": (0.01, 1e4)}
    # [1/s], [V], [-], [-], [1/s^2]; the paper reports lambda up to 147
    default_tune: ClassVar[tuple[str, ...]] = ("lam", "gamma")
    # gamma is the switching amplitude [V]: a shared gamma is the strongest drive's, each loop gets its share
    voltages: ClassVar[tuple[str, ...]] = ("gamma",)

    def __post_init__(self) -> None:
        if not isinstance(self.switch, str) or self.switch not in SWITCHES:
            raise ChoiceError("switch", self.switch, SWITCHES)
        super().__post_init__()
        if np.any(np.asarray(self.gamma) == 0.0):
            # a valid law (U = K_sigma lambda ed, a damping term alone: the tests use it for a run that
            # strays), but not a sliding-mode controller: nothing pulls the error back (the paper arm's
            # line: 121 mm). Warned, not refused (docs/simulation.md, "Error control").
            warnings.warn("VSC gamma = 0 switches the sliding term off: U = K_sigma lambda ed alone does not "
                          "pull the error back (give gamma > 0, e.g. the paper's 3.837 V)", ParameterWarning,
                          stacklevel=3)

    @property
    def integral_action(self) -> bool:
        """With ``lam_i > 0`` in every loop the law holds a load at zero error."""
        return bool(np.all(np.asarray(self.lam_i) > 0))

    def switches_by_design(self) -> bool:
        """The sign law reverses the voltage at every crossing of sigma = 0."""
        return self.switch == "sign"

    @property
    def law(self):
        return law_sign if self.switch == "sign" else law_sat

    def holding_error(self, u_hold: np.ndarray, G: np.ndarray) -> np.ndarray:
        """Inside the boundary layer the law is ``gamma K_sigma lambda e / delta``; sign holds at e = 0,
        and so does a loop with integral action (its z holds the load)."""
        if self.switch == "sign":
            return np.zeros_like(u_hold)
        gain = G[_GAMMA] * G[_KS] * G[_LAM] / G[_DELTA]
        with np.errstate(divide="ignore", invalid="ignore"):
            held = (np.abs(u_hold) < G[_GAMMA]) & (gain > 0)
            return np.where(held & (G[_LAMI] == 0.0), u_hold / gain, 0.0)

    def initial_law_state(self, u_hold: np.ndarray, G: np.ndarray) -> np.ndarray:
        """z at rest: the integral that holds ``u_hold`` inside the boundary layer (sat), else 0."""
        z = np.zeros((1,) + u_hold.shape)
        if self.switch == "sat":
            with np.errstate(divide="ignore", invalid="ignore"):
                zs = u_hold * G[_DELTA] / (G[_GAMMA] * G[_KS] * G[_LAMI])
                z[0] = np.where((G[_LAMI] > 0) & (np.abs(u_hold) < G[_GAMMA]), zs, 0.0)
        return z


def paper_vsc(switch: str = "sat") -> VSC:
    """The paper's non-optimal gains in all loops (K_sigma 0.01, lambda 13.74, gamma 3.837, delta 0.05)."""
    return VSC(PAPER_LAMBDA, PAPER_GAMMA, PAPER_K_SIGMA, PAPER_DELTA, switch)
