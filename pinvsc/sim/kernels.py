"""Compiled pieces of the simulation's plant step and control step (numba), per run and joint.

The loop that calls them, once for every mode, is :mod:`pinvsc.sim.stepping`;
the rigid-body accelerations between the stages come from Pinocchio
(the reference method) or from its linearisation (:mod:`pinvsc.sim.multirate`).
The arrays (fields of :mod:`pinvsc.sim.state`) have these rows:

* ``P (13, n)`` per-joint parameters, rows ``P_*`` below;
* ``G (P, K, n)`` controller parameters; ``X (3, K, n)`` state q, v, I;
* ``S (8, K, n)`` stage buffers; ``C (4, K, n)`` applied voltage, measured errors and the
  chattering count's trigger side;
* ``A (8, K, n)`` accumulators (energy, losses, voltage statistics, peak current).
"""

from __future__ import annotations

import math

from numba import njit

# rows of P: E = exp(-h/tau_e), TAUH = tau_e / h, OME = (1 - E) tau_e / h, tau_e = L / R
P_N, P_KT, P_KE, P_R, P_E, P_TAUH, P_BV, P_FC, P_FS, P_VS, P_VEPS, P_UMAX, P_OME = range(13)
# rows of X
X_Q, X_V, X_I = range(3)
# rows of S
S_TAU0, S_A0, S_QS, S_VS, S_TAU1, S_A1, S_IBAR, S_B0 = range(8)
N_STAGE_ROWS = 8
# rows of C (the controller's own signals are in its trace array O); C_SIDE: the Schmitt trigger's
# side of the feedback voltage (+1 above +band, -1 below -band, 0 before either)
C_U, C_E, C_ED, C_SIDE = range(4)
N_SIGNAL_ROWS = 4
# rows of A
A_EPOS, A_ESIGNED, A_LOSSR, A_LOSSF, A_PEAK, A_SATTIME, A_REV, A_IPEAK = range(8)
N_ACCUMULATORS = 8


@njit(cache=True, inline="always")
def _friction(v, P, j):
    x = v / P[P_VS, j]
    stribeck = P[P_FC, j] + (P[P_FS, j] - P[P_FC, j]) * math.exp(-x * x)
    return P[P_BV, j] * v + stribeck * math.tanh(v / P[P_VEPS, j])


@njit(cache=True, inline="always")
def count_reversal(C, A, k, j, v, width):
    """The Schmitt trigger of loop (k, j) on the feedback voltage ``v`` [V], half-width ``width`` [V]:
    a reversal counts in ``A[A_REV]`` when ``v`` crosses from one side of the band to the other."""
    side = C[C_SIDE, k, j]
    if v > width:
        new = 1.0
    elif v < -width:
        new = -1.0
    else:  # inside the band the trigger keeps its side; with no band, 0 is a side of its own
        new = side if width > 0.0 else 0.0
    if new * side < 0.0:
        A[A_REV, k, j] += 1.0
    C[C_SIDE, k, j] = new


@njit(cache=True, inline="always")
def control_k(law, measured, theta_r, theta_rd, Mt, P, G, S, O, alive, C, A, period, B, slot, k, ff_now,
              ff_ahead, band):
    """Armature voltage of run k's loops, clipped to +-U_max.

    The step reads the measured motor angle and rate ``Mt (2, K, n)``
    (``measured``; a sensor's output) or, for the perfect sensor, the plant
    state ``X`` itself (pass ``X`` as ``Mt``: the motor angle and rate are
    N q, N v), and calls ``law`` for every loop; the feedforward
    ``ff_ahead (n,)`` (the table's row for the sample the voltage will be
    applied at, :mod:`pinvsc.sim.feedforward`) is added before the clip.

    Computation delay: with ``B`` of shape ``(d, K, n)`` (d >= 1 samples),
    the voltage computed now is stored in ``B[slot]`` and the one computed
    d samples ago (read from the same slot) is applied; ``d = 0`` (an
    empty ``B``) applies it at once. ``C[C_U]`` is always the applied
    voltage. Also accumulates, per loop, the peak |U|, the time at the
    voltage limit and the reversals of the feedback voltage (the applied
    one less ``ff_now``, the feedforward applied now) across the band
    ``+-band U_max`` (:func:`count_reversal`; ``band`` 0: every change of sign).
    """
    n = C.shape[2]
    for j in range(n):
        if measured:
            th, om = Mt[0, k, j], Mt[1, k, j]
        else:
            th, om = P[P_N, j] * Mt[X_Q, k, j], P[P_N, j] * Mt[X_V, k, j]
        e = theta_r[j] - th
        ed = theta_rd[j] - om
        u = law(e, ed, G, S, O, k, j, period) + ff_ahead[j]
        umax = P[P_UMAX, j]
        if u > umax:
            u = umax
        elif u < -umax:
            u = -umax
        if not alive[k]:
            u = 0.0
        if B.shape[0] > 0:
            applied = B[slot, k, j]
            B[slot, k, j] = u
            u = applied if alive[k] else 0.0
        count_reversal(C, A, k, j, u - ff_now[j] if alive[k] else 0.0, band * umax)
        if abs(u) > A[A_PEAK, k, j]:
            A[A_PEAK, k, j] = abs(u)
        if abs(u) >= umax:
            A[A_SATTIME, k, j] += period
        C[C_U, k, j] = u
        C[C_E, k, j] = e
        C[C_ED, k, j] = ed


@njit(cache=True, inline="always")
def stage0_kj(X, C, P, S, k, j):
    """First-stage joint torque ``N K_t Ibar0 - b(v)`` of run k, joint j, into ``S[S_TAU0]``.

    ``Ibar0`` is the mean current over the step for a back-EMF frozen at the
    step's start (ETD1), ``f0/R + (I0 - f0/R) (1 - E) tau_e / h``.
    """
    v = X[X_V, k, j]
    f0 = C[C_U, k, j] - P[P_KE, j] * P[P_N, j] * v
    i_ss = f0 / P[P_R, j]
    ibar = i_ss + (X[X_I, k, j] - i_ss) * P[P_OME, j]
    # b(v) at the step's start: the previous corrector's end-of-step friction
    # (same v, same value), or init_friction's / a freeze's
    S[S_TAU0, k, j] = P[P_N, j] * P[P_KT, j] * ibar - S[S_B0, k, j]


@njit(cache=True, inline="always")
def _current_shape(i0, f0, f1, R, tauh, h):
    """Coefficients of ``I(s) = alpha + beta s + c exp(-s / tau_e)`` over a step."""
    df = (f1 - f0) / R
    alpha = f0 / R - df * tauh
    beta = df / h
    c = i0 - f0 / R + df * tauh
    return alpha, beta, c


@njit(cache=True, inline="always")
def predictor_kj(h, X, C, P, S, k, j):
    """Heun predictor for (q, v); mean current over the step for the second stage.

    With the back-EMF linear between the step's start and the predicted end,
    the current is ``I(s) = alpha + beta s + c exp(-s / tau_e)`` (ETD2) and
    the second stage uses its exact mean ``Ibar``.
    """
    v = X[X_V, k, j]
    S[S_QS, k, j] = X[X_Q, k, j] + h * v
    vs = v + h * S[S_A0, k, j]
    S[S_VS, k, j] = vs
    U = C[C_U, k, j]
    f0 = U - P[P_KE, j] * P[P_N, j] * v
    f1 = U - P[P_KE, j] * P[P_N, j] * vs
    alpha, beta, c = _current_shape(X[X_I, k, j], f0, f1, P[P_R, j], P[P_TAUH, j], h)
    ibar = alpha + 0.5 * beta * h + c * P[P_OME, j]
    S[S_IBAR, k, j] = ibar
    S[S_TAU1, k, j] = P[P_N, j] * P[P_KT, j] * ibar - _friction(vs, P, j)


@njit(cache=True, inline="always")
def corrector_kj(h, X, C, P, S, A, k, j):
    """Heun corrector for (q, v), ETD2 end current, exact energy integrals.

    ``int U I ds = U h Ibar`` and ``int R I^2 ds`` are integrated exactly for
    the current's shape over the step (so fast current ripple under sign
    control is counted right); eq. (12) counts ``U h Ibar`` when it is
    positive and the current keeps its sign over the step, else the
    trapezoidal rule of the positive part. Friction loss: trapezoidal rule.
    Updates X in place.
    """
    N, R, E, tauh = P[P_N, j], P[P_R, j], P[P_E, j], P[P_TAUH, j]
    U = C[C_U, k, j]
    v0 = X[X_V, k, j]
    i0 = X[X_I, k, j]
    vs = S[S_VS, k, j]
    f0 = U - P[P_KE, j] * N * v0
    f1 = U - P[P_KE, j] * N * vs
    alpha, beta, c = _current_shape(i0, f0, f1, R, tauh, h)
    i1 = alpha + beta * h + c * E
    v1 = v0 + 0.5 * h * (S[S_A0, k, j] + S[S_A1, k, j])
    X[X_Q, k, j] += 0.5 * h * (v0 + vs)
    X[X_V, k, j] = v1
    X[X_I, k, j] = i1
    if abs(i1) > A[A_IPEAK, k, j]:
        A[A_IPEAK, k, j] = abs(i1)
    ome = P[P_OME, j]  # (1 - E) tau_e / h
    tau = tauh * h
    int_i = h * S[S_IBAR, k, j]
    int_i2 = (alpha * alpha * h + alpha * beta * h * h + beta * beta * h * h * h / 3.0
              + 2.0 * c * (alpha * ome * h + beta * (tau * ome * h - tau * h * E))
              + c * c * 0.5 * tau * (1.0 - E * E))
    work = U * int_i
    A[A_ESIGNED, k, j] += work
    if i0 * i1 >= 0.0:
        A[A_EPOS, k, j] += max(work, 0.0)
    else:
        A[A_EPOS, k, j] += 0.5 * h * (max(U * i0, 0.0) + max(U * i1, 0.0))
    A[A_LOSSR, k, j] += R * int_i2
    b1 = _friction(v1, P, j)
    A[A_LOSSF, k, j] += 0.5 * h * (S[S_B0, k, j] * v0 + b1 * v1)
    S[S_B0, k, j] = b1  # the next step's b(v0)


@njit(cache=True, inline="always")
def check_alive_k(X, S, lower, upper, margin, alive, k):
    """Flag run k if its state is not finite or left the joint limits by ``margin``; False if it died now.

    A dead run is frozen: velocity and current zeroed, position kept finite.
    """
    n = X.shape[2]
    bad = False
    for j in range(n):
        x = X[X_Q, k, j]
        if not (math.isfinite(x) and math.isfinite(X[X_V, k, j]) and math.isfinite(X[X_I, k, j])):
            bad = True
        elif x < lower[j] - margin or x > upper[j] + margin:
            bad = True
    if bad:
        alive[k] = False
        for j in range(n):
            if not math.isfinite(X[X_Q, k, j]):
                X[X_Q, k, j] = 0.0
        freeze_k(X, S, k)
    return not bad


@njit(cache=True, inline="always")
def freeze_k(X, S, k):
    """Zero the velocity and current of run k (and the friction kept for its next step: b(0) = 0)."""
    for j in range(X.shape[2]):
        X[X_V, k, j] = 0.0
        X[X_I, k, j] = 0.0
        S[S_B0, k, j] = 0.0


@njit(cache=True)
def init_friction(X, P, S):
    """The friction at the initial velocity, for the first step (later steps reuse the corrector's)."""
    for k in range(X.shape[1]):
        for j in range(X.shape[2]):
            S[S_B0, k, j] = _friction(X[X_V, k, j], P, j)


@njit(cache=True, inline="always")
def linearised_accelerations(Minv, Aq, Av, a0, q0, v0, t0, Y, row_q, row_v, S, row_tau, row_a, k):
    """Run k's ``qdd`` from the model linearised at the last evaluation, into ``S[row_a, k]``.

    ``qdd = a0 + A_q (q - q0) + A_v (v - v0) + M^-1 (tau - tau0)`` (the
    fields of :data:`pinvsc.sim.state.Linearisation`); q and v are rows
    ``row_q``, ``row_v`` of ``Y`` (the state, or the predicted stage), tau
    row ``row_tau`` of ``S``.
    """
    n = a0.shape[1]
    for i in range(n):
        acc = a0[k, i]
        for j in range(n):
            acc += (Aq[k, i, j] * (Y[row_q, k, j] - q0[k, j]) + Av[k, i, j] * (Y[row_v, k, j] - v0[k, j])
                    + Minv[k, i, j] * (S[row_tau, k, j] - t0[k, j]))
        S[row_a, k, i] = acc


@njit(cache=True, inline="always")
def copy_runs(dst, src, k0, k1):
    """``dst[:, k0:k1] = src[:, k0:k1]`` for two ``(rows, K, n)`` arrays, element by element: a slice
    assignment from an array would compile numba's shape-mismatch message (string formatting, about
    2 s of the first compile)."""
    for a in range(src.shape[0]):
        for b in range(k0, k1):
            for c in range(src.shape[2]):
                dst[a, b, c] = src[a, b, c]


@njit(cache=True, inline="always")
def keep_state(q0, v0, t0, X, S, k):
    """Run k's state and last torque, the point of the next linearisation."""
    for i in range(X.shape[2]):
        q0[k, i] = X[X_Q, k, i]
        v0[k, i] = X[X_V, k, i]
        t0[k, i] = S[S_TAU1, k, i]
