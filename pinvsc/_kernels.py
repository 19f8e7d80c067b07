"""Compiled inner loops of the simulation (numba), one call per stage.

Arrays are batch-first ``(K, n)``; per-joint parameters are ``(n,)``. The
rigid-body dynamics are not here: Pinocchio's ``abaInParallel`` is called
between these stages (see :mod:`pinvsc.simulate`). Each function loops over
the K x n entries once, so a stage costs well under a microsecond for the
paper arm, and Pinocchio's ABA stays the dominant cost.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MODE_SIGN, MODE_SAT, MODE_PD = 0, 1, 2


@njit(cache=True, inline="always")
def _friction(v, bv, fc, fs, vs, veps):
    x = v / vs
    return bv * v + (fc + (fs - fc) * math.exp(-x * x)) * math.tanh(v / veps)


@njit(cache=True)
def control(theta_r, theta_rd, q, v, N, mode, p1, p2, p3, p4, umax, alive,
            U, e_out, ed_out, sigma, u1, u2):
    """Armature voltage of every loop (eqs. 1-6), clipped to +-umax.

    VSC (mode 0 sign, 1 sat): p1 = lambda, p2 = gamma, p3 = K_sigma, p4 = delta,
    ``sigma = K_sigma (lambda e + ed)``, ``u1 = gamma sgn(sigma)`` or
    ``gamma sat(sigma / delta)``, ``u2 = K_sigma lambda ed``.
    PD (mode 2): p1 = K_p, p2 = K_d, ``u1 = K_p e``, ``u2 = K_d ed``.
    """
    K, n = q.shape
    for k in range(K):
        for j in range(n):
            e = theta_r[j] - N[j] * q[k, j]
            ed = theta_rd[j] - N[j] * v[k, j]
            if mode == MODE_PD:
                s = 0.0
                a1 = p1[k, j] * e
                a2 = p2[k, j] * ed
            else:
                s = p3[k, j] * (p1[k, j] * e + ed)
                if mode == MODE_SIGN:
                    a1 = p2[k, j] * ((s > 0.0) - (s < 0.0))
                else:
                    x = s / p4[k, j]
                    if x > 1.0:
                        x = 1.0
                    elif x < -1.0:
                        x = -1.0
                    a1 = p2[k, j] * x
                a2 = p3[k, j] * p1[k, j] * ed
            u = a1 + a2
            if u > umax[j]:
                u = umax[j]
            elif u < -umax[j]:
                u = -umax[j]
            if not alive[k]:
                u = 0.0
            U[k, j] = u
            e_out[k, j] = e
            ed_out[k, j] = ed
            sigma[k, j] = s
            u1[k, j] = a1
            u2[k, j] = a2


@njit(cache=True)
def joint_torque(I, v, N, Kt, bv, fc, fs, vs, veps, tau):
    """Joint torque of the drives minus friction: ``N K_t I - b(v)``."""
    K, n = I.shape
    for k in range(K):
        for j in range(n):
            tau[k, j] = N[j] * Kt[j] * I[k, j] - _friction(v[k, j], bv[j], fc[j], fs[j], vs[j], veps[j])


@njit(cache=True)
def predictor(h, q, v, I, a0, U, E, N, Kt, Ke, R, bv, fc, fs, vs, veps, qs, vs_, Is, tau1):
    """Heun predictor for (q, v), exponential (ETD1) step for the current."""
    K, n = q.shape
    for k in range(K):
        for j in range(n):
            qs[k, j] = q[k, j] + h * v[k, j]
            vs_[k, j] = v[k, j] + h * a0[k, j]
            f0 = U[k, j] - Ke[j] * N[j] * v[k, j]
            Is[k, j] = E[j] * I[k, j] + (1.0 - E[j]) * f0 / R[j]
            tau1[k, j] = N[j] * Kt[j] * Is[k, j] - _friction(vs_[k, j], bv[j], fc[j], fs[j], vs[j], veps[j])


@njit(cache=True)
def corrector(h, q, v, I, a0, vs_, a1, U, E, phi, N, Kt, Ke, R, bv, fc, fs, vs, veps,
              e_pos, e_signed, loss_r, loss_f, tau_next):
    """Heun corrector for (q, v), ETD2 for the current, energy bookkeeping.

    The current solves ``L dI/dt = f(t) - R I`` exactly for ``f = U - K_e N v``
    linear over the step (Cox-Matthews ETD2); ``phi = 1 - (1 - E) / (h R / L)``.
    Power and losses are integrated with the trapezoidal rule. Updates
    q, v, I in place and writes the torque for the next step's first stage.
    """
    K, n = q.shape
    for k in range(K):
        for j in range(n):
            v0 = v[k, j]
            i0 = I[k, j]
            f0 = U[k, j] - Ke[j] * N[j] * v0
            f1 = U[k, j] - Ke[j] * N[j] * vs_[k, j]
            i1 = E[j] * i0 + (1.0 - E[j]) * f0 / R[j] + (f1 - f0) / R[j] * phi[j]
            v1 = v0 + 0.5 * h * (a0[k, j] + a1[k, j])
            q[k, j] = q[k, j] + 0.5 * h * (v0 + vs_[k, j])
            v[k, j] = v1
            I[k, j] = i1
            p0 = U[k, j] * i0
            p1 = U[k, j] * i1
            e_signed[k, j] += 0.5 * h * (p0 + p1)
            e_pos[k, j] += 0.5 * h * (max(p0, 0.0) + max(p1, 0.0))
            loss_r[k, j] += 0.5 * h * R[j] * (i0 * i0 + i1 * i1)
            b0 = _friction(v0, bv[j], fc[j], fs[j], vs[j], veps[j])
            b1 = _friction(v1, bv[j], fc[j], fs[j], vs[j], veps[j])
            loss_f[k, j] += 0.5 * h * (b0 * v0 + b1 * v1)
            tau_next[k, j] = N[j] * Kt[j] * i1 - b1


@njit(cache=True)
def check_alive(q, v, I, lower, upper, margin, alive):
    """Flag runs whose state is not finite or left the joint limits by ``margin``.

    A dead run is frozen: velocity and current zeroed, position kept finite.
    Returns the number of runs that died in this call.
    """
    K, n = q.shape
    died = 0
    for k in range(K):
        if not alive[k]:
            v[k, :] = 0.0
            I[k, :] = 0.0
            continue
        bad = False
        for j in range(n):
            x = q[k, j]
            if not (math.isfinite(x) and math.isfinite(v[k, j]) and math.isfinite(I[k, j])):
                bad = True
            elif x < lower[j] - margin or x > upper[j] + margin:
                bad = True
        if bad:
            alive[k] = False
            died += 1
            for j in range(n):
                if not math.isfinite(q[k, j]):
                    q[k, j] = 0.0
                v[k, j] = 0.0
                I[k, j] = 0.0
    return died


def warm_up() -> None:
    """Compile every kernel once (numba caches the machine code on disk)."""
    K, n = 1, 1
    z = np.zeros((K, n))
    p = np.ones(n)
    alive = np.ones(K, dtype=np.bool_)
    control(p, p, z, z, p, 1, z + 1, z + 1, z + 1, z + 1, p, alive, z.copy(), z.copy(),
            z.copy(), z.copy(), z.copy(), z.copy())
    joint_torque(z, z, p, p, p, p, p, p, p, z.copy())
    predictor(1e-4, z, z, z, z, z, p, p, p, p, p, p, p, p, p, p, z.copy(), z.copy(), z.copy(), z.copy())
    corrector(1e-4, z.copy(), z.copy(), z.copy(), z, z, z, z, p, p, p, p, p, p, p, p, p, p, p,
              z.copy(), z.copy(), z.copy(), z.copy(), z.copy())
    check_alive(z.copy(), z.copy(), z.copy(), p - 2, p, 0.1, alive)
