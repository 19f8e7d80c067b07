"""How much derivative gain a sampled drive loop takes before it limit-cycles.

Inside the boundary layer a VSC is a PD on the motor shaft; its derivative
part ``K_d = gamma K_sigma / delta (+ K_sigma lambda)`` [V s/rad] closes a
velocity loop around each motor. Sampled at ``T_s`` with ``d`` samples of
computation delay, through the armature's ``L/R`` lag, that loop is stable
only below a gain ``K_d,max``; at and beyond it the voltage flips every one
or two samples (the two-sample limit cycle that reads as chattering). Per
joint, with ``J`` the inertia the motor sees (:func:`apparent_inertia`:
``1 / (M^-1)_ii / N^2``, rotor included, the other joints free), the loop is

.. math:: J \\dot\\omega = K_t i, \\qquad L \\dot i = u - R i - K_e \\omega,
          \\qquad u_k = -K_d\\,\\omega_{k-d}

with u held over each period; :func:`derivative_gain_limit` finds the
``K_d`` at which the spectral radius of its exact discretisation reaches 1
(bisection in log K_d). ``pinvsc init`` sets ``K_sigma`` so that ``K_d`` is a
share of that bound (:mod:`pinvsc.scenario.starter`). On the SO-101 and
the UR5 the boundary-layer VSC limit-cycles from 0.5-0.8 of the bound on
(the loops couple through M(q)); a quarter of it, at the search box's
stiffest corner, leaves that margin twice wherever the search goes.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

DAMPING_SHARE = 0.25  # each loop's derivative gain, a share of the sampled loop's stability bound
LAMBDA = 20.0  # [1/s] the starting lambda
LAMBDA_MAX = 1000.0  # [1/s] the search box's largest lambda (init's [optimize] bounds)
LAMBDA_I = (LAMBDA / 2) ** 2  # [1/s^2] the integral's weight: a critically damped surface at the start lambda


def _closed_loop(kd: float, J: float, R: float, L: float, kt: float, ke: float, period: float,
                 delay: int) -> np.ndarray:
    """The closed loop's transition matrix over one period (state: the plant's, then the delayed voltages)."""
    if L > 0:
        A = np.array([[0.0, kt / J], [-ke / L, -R / L]])
        B = np.array([[0.0], [1.0 / L]])
    else:  # the current follows the voltage at once: i = (u - K_e w) / R
        A = np.array([[-kt * ke / (J * R)]])
        B = np.array([[kt / (J * R)]])
    m = A.shape[0]
    aug = np.zeros((m + 1, m + 1))
    aug[:m, :m], aug[:m, m:] = A * period, B * period
    E = expm(aug)
    Ad, Bd = E[:m, :m], E[:m, m:]
    n = m + delay
    T = np.zeros((n, n))
    T[:m, :m] = Ad
    if delay == 0:
        T[:m, :m] -= kd * Bd @ np.eye(1, m)  # u_k = -K_d w_k
        return T
    T[:m, n - 1:n] = Bd  # the voltage computed d samples ago is applied now
    if delay > 1:
        T[m + 1:n, m:n - 1] = np.eye(delay - 1)  # the delay line shifts
    T[m, :m] = -kd * np.eye(1, m)  # the voltage computed now, from w_k
    return T


def derivative_gain_limit(J: float, R: float, L: float, kt: float, ke: float, period: float,
                          delay: int = 0) -> float:
    """``K_d,max`` [V s/rad]: the derivative gain at which the sampled velocity loop turns unstable."""
    def stable(kd):
        return np.abs(np.linalg.eigvals(_closed_loop(kd, J, R, L, kt, ke, period, delay))).max() < 1.0

    lo, hi = 1e-12, 1.0
    while stable(hi) and hi < 1e12:
        lo, hi = hi, hi * 10.0
    for _ in range(60):  # bisection in log K_d, to 1e-6 relative
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        if hi / lo < 1 + 1e-6:
            break
    return float(lo)


def apparent_inertia(arm, q) -> np.ndarray:
    """``(n,)`` [kg m^2]: the inertia each motor sees at posture ``q`` with the other joints free,
    ``1 / (M^-1(q))_ii / N_i^2`` (``M`` with the rotors' ``N^2 J_m``); smaller than ``M_ii / N^2``, so the
    lighter (the worse) case of a loop among loops."""
    M = arm.mass_matrix(np.asarray(q, dtype=float))
    return 1.0 / np.diag(np.linalg.inv(M)) / arm.drive_arrays.gear_ratio**2


def starting_vsc(arm, q0, sample_period: float = 1e-3, delay: int = 1, lam_max: float = LAMBDA_MAX):
    """The module's starting VSC for ``arm`` at posture ``q0`` (per-joint ``K_sigma``, integral action).

    Each loop's derivative gain in the boundary layer, ``K_d = K_sigma (gamma / delta + lambda)``, is at
    most :data:`DAMPING_SHARE` of the bound at which the sampled velocity loop (period, ``delay``, the
    drive's L/R) turns unstable (:func:`derivative_gain_limit`) **anywhere in the search box**: at the
    box's stiffest corner, gamma at the drive's U_max and lambda at ``lam_max``. A search then cannot
    tune its way to the edge of the limit cycle, where a plant 20 % off the model starts to chatter.
    """
    from pinvsc.control.base import voltage_share
    from pinvsc.control.vsc import VSC

    D = arm.drive_arrays
    gamma, delta, lam = 0.5 * float(D.voltage_limit.max()), 0.05, LAMBDA  # each loop gets its U_max share
    inertia = apparent_inertia(arm, q0)
    kd_max = np.array([derivative_gain_limit(J, R, L, kt, ke, sample_period, delay) for J, R, L, kt, ke in zip(
        inertia, D.resistance, D.inductance, D.torque_constant, D.back_emf_constant)])
    stiffest = 2 * gamma * voltage_share(D.voltage_limit) / delta + lam_max
    k_sigma = DAMPING_SHARE * kd_max / stiffest
    return VSC(lam=lam, gamma=gamma, k_sigma=np.array([float(f"{k:.3g}") for k in k_sigma]), delta=delta,
               lam_i=LAMBDA_I)
