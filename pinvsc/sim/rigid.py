"""The multirate method's rigid-body linearisation, compiled: ABA and its exact derivatives, per run.

At each linearisation point ``(q0, v0, tau0)`` the multirate integrator
(:mod:`pinvsc.sim.multirate`) needs ``a0 = ABA(q0, v0, tau0)``, its
derivatives ``A_q``, ``A_v`` and ``M^-1(q0)``: what Pinocchio's
``computeABADerivatives`` returns, the rotor inertia (``model.armature``)
included. :func:`linearise` computes them for one run inside the compiled
loop, from the model exported once into an array (:func:`export`), so
that a batch needs no Python call per run and is linearised on the loop's
threads. In the world frame (:mod:`pinvsc.sim.spatial`): a forward pass
(placements, axes S, velocities, bias accelerations, world inertias,
momenta, bias forces, the inertias' rates), the subtrees' composites,
``M`` (CRBA with the armature), ``b = RNEA(q0, v0, 0)``, a Cholesky
factorisation, ``M^-1`` and ``a0 = M^-1 (tau0 - b)``; then the analytic
derivatives of ``tau = RNEA(q, v, a0)`` (a change of ``q_k`` moves joint
k's subtree rigidly about ``S_k``: each entry is a dot product of an axis
with a few composites, as in Carpentier and Mansard's RNEA derivatives),
and ``A_q = -M^-1 dtau/dq``, ``A_v = -M^-1 dtau/dv``. They agree with
Pinocchio's to rounding (``tests/test_rigid.py``; docs/simulation.md).

Joints: one degree of freedom (``nq = nv = 1``), revolute or prismatic
about or along a fixed axis (Pinocchio's RX, RY, RZ, RevoluteUnaligned,
PX, PY, PZ, PrismaticUnaligned), every joint pinvsc loads from a URDF.
For any other model :func:`export` returns None and the runs are
linearised by Pinocchio from Python (:class:`pinvsc.sim.multirate.Dynamics`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pinvsc.sim import spatial as sp

# The joints linearise() supports: revolute (kind 0) or prismatic (kind 1) about or along a fixed axis.
REVOLUTE, PRISMATIC = 0, 1
JOINT_KINDS = {"JointModelRX": REVOLUTE, "JointModelRY": REVOLUTE, "JointModelRZ": REVOLUTE,
               "JointModelRevoluteUnaligned": REVOLUTE, "JointModelPX": PRISMATIC, "JointModelPY": PRISMATIC,
               "JointModelPZ": PRISMATIC, "JointModelPrismaticUnaligned": PRISMATIC}

# The model's row of each joint in the array linearise() reads (Linearisation.body, (n, N_BODY)):
B_PARENT, B_KIND = 0, 1  # the parent joint's index (-1: the root's child), REVOLUTE or PRISMATIC
B_AXIS = 2  # (3) the joint's unit axis in its own frame
B_RP, B_PP = 5, 14  # (9, 3) its placement in its parent's frame: rotation (row-major) and translation
B_MASS, B_H = 17, 18  # the body's mass, its first moment (3: mass x centre of mass) in the joint's frame
B_IO = 21  # (6) its rotational inertia about the joint frame's origin: xx yy zz xy xz yz
B_ARM = 27  # the rotor inertia on M's diagonal (model.armature)
B_G = 28  # (3) gravity's linear acceleration (model.gravity), on every row
N_BODY = 31


def no_model() -> np.ndarray:
    """An empty body array: the loop yields to Python for the linearisation (Pinocchio's)."""
    return np.zeros((0, N_BODY))


def unsupported(model) -> str | None:
    """Why :func:`linearise` cannot compute ``model``'s dynamics (a joint's type, size or motion), or None."""
    return _rows(model)[1]


def export(model) -> np.ndarray | None:
    """``model``'s (a ``pin.Model``) joints, placements, inertias, armature and gravity as the body array
    of :func:`linearise` (rows ``B_*``), or None for a model it does not support (:func:`unsupported`)."""
    return _rows(model)[0]


def _joint(jm) -> tuple[int, np.ndarray] | None:
    """A joint's kind and unit axis in its frame, read off its motion subspace (Pinocchio's (linear,
    angular) order) and checked against its placement at an angle or a displacement; None if they differ."""
    kind = JOINT_KINDS[jm.shortname()]
    data = jm.createData()
    q = np.zeros(jm.idx_q + 1)
    q[jm.idx_q] = 0.7  # calc reads the joint's own entry of a configuration
    jm.calc(data, q)
    S = np.asarray(data.S, dtype=float).reshape(6)
    axis = S[3:] if kind == REVOLUTE else S[:3]
    if kind == REVOLUTE:
        K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        R, p = np.eye(3) + math.sin(0.7) * K + (1.0 - math.cos(0.7)) * K @ K, np.zeros(3)
    else:
        R, p = np.eye(3), 0.7 * axis
    M = data.M
    error = max(np.abs(M.rotation - R).max(), np.abs(M.translation - p).max(), abs(np.dot(axis, axis) - 1.0))
    return (kind, axis) if error < 1e-12 else None


def _rows(model) -> tuple[np.ndarray | None, str | None]:
    """The body array of :func:`export`, or None and the reason."""
    n = model.njoints - 1
    if model.nq != n or model.nv != n:
        return None, f"the model has nq={model.nq}, nv={model.nv} for {n} joints"
    B = np.zeros((n, N_BODY))
    armature = np.asarray(model.armature, dtype=float).reshape(n)
    gravity = np.asarray(model.gravity.linear, dtype=float).reshape(3)
    for j in range(n):
        jm, name = model.joints[j + 1], model.names[j + 1]
        if jm.shortname() not in JOINT_KINDS:
            return None, f"joint {name!r} is a {jm.shortname()}"
        if jm.nq != 1 or jm.nv != 1 or jm.idx_q != j or jm.idx_v != j:
            return None, f"joint {name!r} has nq={jm.nq}, nv={jm.nv} at q[{jm.idx_q}], v[{jm.idx_v}]"
        joint = _joint(jm)
        if joint is None:
            return None, f"joint {name!r} ({jm.shortname()}) does not move about or along a fixed axis"
        I, X = model.inertias[j + 1], model.jointPlacements[j + 1]
        B[j, B_PARENT] = model.parents[j + 1] - 1
        B[j, B_KIND], B[j, B_AXIS:B_AXIS + 3] = joint
        B[j, B_RP:B_RP + 9] = np.asarray(X.rotation, dtype=float).reshape(9)
        B[j, B_PP:B_PP + 3] = np.asarray(X.translation, dtype=float).reshape(3)
        m, c, Ic = float(I.mass), np.asarray(I.lever, dtype=float).reshape(3), np.asarray(I.inertia, dtype=float)
        Io = Ic + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))  # about the origin: Ic - m [c]x^2
        B[j, B_MASS], B[j, B_H:B_H + 3] = m, m * c
        B[j, B_IO:B_IO + 6] = Io[0, 0], Io[1, 1], Io[2, 2], Io[0, 1], Io[0, 2], Io[1, 2]
        B[j, B_ARM], B[j, B_G:B_G + 3] = armature[j], gravity
    return B, None


# The per-joint scratch of linearise(), W[k, j, :] (world-frame quantities of joint j of run k). The offsets
# are int64 scalars, not ints: numba would compile a helper once per literal int offset it is passed.
_OFFSETS = dict(
    W_R=0, W_P=9, W_S=12, W_V=18, W_AB=24,  # rotation (row-major), origin, axis S, velocity, bias acceleration
    W_I=30,  # the body's inertia (10, pinvsc.sim.spatial)
    W_U=40, W_AL=46, W_DA=52,  # u = v_parent x S, alpha = a_parent x S + v_parent x u, the acceleration's share of a0
    # the subtree's composites, one block: inertia (10), inertia rate (10), momentum (6), bias force (6)
    W_IC=58, W_VC=68, W_HC=78, W_FB=84,
    W_G=90,  # the subtree's force's share of a0 (6)
    W_Y=96, W_Z=102,  # y = Ic S, z = Vc S - S x* hc (6 each)
    W_MAT=108)  # then four rows of n: M (then its Cholesky factor, then the factor's inverse), dtau/dq, dtau/dv, M^-1
W_R, W_P, W_S, W_V, W_AB, W_I, W_U, W_AL, W_DA, W_IC, W_VC, W_HC, W_FB, W_G, W_Y, W_Z, W_MAT = (
    np.int64(v) for v in _OFFSETS.values())
N_WORK = int(W_MAT)  # + 4 n


def work_shape(K: int, n: int) -> tuple[int, int, int]:
    """The shape of :func:`linearise`'s scratch ``W`` for K runs of n joints."""
    return (K, n, N_WORK + 4 * n)


@njit(cache=True, no_cpython_wrapper=True)
def _placement(B, q, w, j):
    """Joint j's world placement (rotation, origin) into ``w[j]``; its world axis S."""
    par = int(B[j, B_PARENT])
    if par < 0:  # the parent is the world
        for i in range(9):
            w[j, W_R + i] = B[j, B_RP + i]
        for i in range(3):
            w[j, W_P + i] = B[j, B_PP + i]
    else:
        for r in range(3):
            x0, x1, x2 = w[par, W_R + 3 * r], w[par, W_R + 3 * r + 1], w[par, W_R + 3 * r + 2]
            for c in range(3):
                w[j, W_R + 3 * r + c] = x0 * B[j, B_RP + c] + x1 * B[j, B_RP + 3 + c] + x2 * B[j, B_RP + 6 + c]
            w[j, W_P + r] = w[par, W_P + r] + x0 * B[j, B_PP] + x1 * B[j, B_PP + 1] + x2 * B[j, B_PP + 2]
    # the axis in the world: the placement's rotation applied to the joint's axis e
    ex, ey, ez = B[j, B_AXIS], B[j, B_AXIS + 1], B[j, B_AXIS + 2]
    ax = w[j, W_R] * ex + w[j, W_R + 1] * ey + w[j, W_R + 2] * ez
    ay = w[j, W_R + 3] * ex + w[j, W_R + 4] * ey + w[j, W_R + 5] * ez
    az = w[j, W_R + 6] * ex + w[j, W_R + 7] * ey + w[j, W_R + 8] * ez
    if B[j, B_KIND] == PRISMATIC:
        w[j, W_P] += q * ax
        w[j, W_P + 1] += q * ay
        w[j, W_P + 2] += q * az
        return 0.0, 0.0, 0.0, ax, ay, az
    # R <- R (c 1 + s [e]x + (1 - c) e e^T): column i becomes c R_i + s a x R_i + (1 - c) e_i a
    cq, sq = math.cos(q), math.sin(q)
    for c in range(3):
        r0, r1, r2 = w[j, W_R + c], w[j, W_R + 3 + c], w[j, W_R + 6 + c]
        x0, x1, x2 = sp.cross(ax, ay, az, r0, r1, r2)
        ec = (1.0 - cq) * B[j, B_AXIS + c]
        w[j, W_R + c] = cq * r0 + sq * x0 + ec * ax
        w[j, W_R + 3 + c] = cq * r1 + sq * x1 + ec * ay
        w[j, W_R + 6 + c] = cq * r2 + sq * x2 + ec * az
    m0, m1, m2 = sp.cross(w[j, W_P], w[j, W_P + 1], w[j, W_P + 2], ax, ay, az)
    return ax, ay, az, m0, m1, m2


@njit(cache=True, no_cpython_wrapper=True)
def _world_inertia(B, w, j):
    """Body j's inertia in the world into ``w[j, W_I:]`` and its composite's:
    ``h = R h_l + m p``, ``Io = R Io_l R^T - [p][R h_l] - [R h_l][p] - m [p][p]``."""
    m = B[j, B_MASS]
    r00, r01, r02 = w[j, W_R], w[j, W_R + 1], w[j, W_R + 2]
    r10, r11, r12 = w[j, W_R + 3], w[j, W_R + 4], w[j, W_R + 5]
    r20, r21, r22 = w[j, W_R + 6], w[j, W_R + 7], w[j, W_R + 8]
    hl0, hl1, hl2 = B[j, B_H], B[j, B_H + 1], B[j, B_H + 2]
    y0 = r00 * hl0 + r01 * hl1 + r02 * hl2
    y1 = r10 * hl0 + r11 * hl1 + r12 * hl2
    y2 = r20 * hl0 + r21 * hl1 + r22 * hl2
    px, py, pz = w[j, W_P], w[j, W_P + 1], w[j, W_P + 2]
    i00, i11, i22 = B[j, B_IO], B[j, B_IO + 1], B[j, B_IO + 2]
    i01, i02, i12 = B[j, B_IO + 3], B[j, B_IO + 4], B[j, B_IO + 5]
    # T = R Io_l, then the upper triangle of T R^T
    t00, t01, t02 = r00 * i00 + r01 * i01 + r02 * i02, r00 * i01 + r01 * i11 + r02 * i12, r00 * i02 + r01 * i12 + r02 * i22
    t10, t11, t12 = r10 * i00 + r11 * i01 + r12 * i02, r10 * i01 + r11 * i11 + r12 * i12, r10 * i02 + r11 * i12 + r12 * i22
    t20, t21, t22 = r20 * i00 + r21 * i01 + r22 * i02, r20 * i01 + r21 * i11 + r22 * i12, r20 * i02 + r21 * i12 + r22 * i22
    pp = px * px + py * py + pz * pz
    ph2 = 2.0 * (px * y0 + py * y1 + pz * y2)
    inertia = (m, y0 + m * px, y1 + m * py, y2 + m * pz,
               t00 * r00 + t01 * r01 + t02 * r02 + ph2 - 2.0 * y0 * px + m * (pp - px * px),
               t10 * r10 + t11 * r11 + t12 * r12 + ph2 - 2.0 * y1 * py + m * (pp - py * py),
               t20 * r20 + t21 * r21 + t22 * r22 + ph2 - 2.0 * y2 * pz + m * (pp - pz * pz),
               t00 * r10 + t01 * r11 + t02 * r12 - y0 * py - px * y1 - m * px * py,
               t00 * r20 + t01 * r21 + t02 * r22 - y0 * pz - px * y2 - m * px * pz,
               t10 * r20 + t11 * r21 + t12 * r22 - y1 * pz - py * y2 - m * py * pz)
    for i in range(10):
        w[j, W_I + i] = inertia[i]
        w[j, W_IC + i] = inertia[i]


@njit(cache=True, no_cpython_wrapper=True)
def _motion(B, w, j, S, qd):
    """Joint j's velocity, bias acceleration and u; its body's momentum, bias force and inertia rate
    (each also its composite's start)."""
    par = int(B[j, B_PARENT])
    if par < 0:
        vl, al = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, -B[j, B_G], -B[j, B_G + 1], -B[j, B_G + 2])
    else:
        vl, al = sp.get6(w, par, W_V), sp.get6(w, par, W_AB)
    v = sp.axpy(qd, S, vl)
    sp.set6(w, j, W_S, S)
    sp.set6(w, j, W_V, v)
    sp.set6(w, j, W_AB, sp.axpy(qd, sp.motion_cross(v, S), al))
    sp.set6(w, j, W_U, sp.motion_cross(vl, S))
    h = sp.inertia_times(w, j, W_I, v)
    sp.set6(w, j, W_HC, h)
    sp.set6(w, j, W_FB, sp.add(sp.inertia_times(w, j, W_I, sp.get6(w, j, W_AB)), sp.force_cross(v, h)))
    # the inertia's rate v * I: h' = w x h + m u, Io' = [w]Io - Io[w] - [u][h] - [h][u]
    m, hx, hy, hz = w[j, W_I], w[j, W_I + 1], w[j, W_I + 2], w[j, W_I + 3]
    xx, yy, zz, xy, xz, yz = w[j, W_I + 4], w[j, W_I + 5], w[j, W_I + 6], w[j, W_I + 7], w[j, W_I + 8], w[j, W_I + 9]
    w0, w1, w2, u0, u1, u2 = v
    d0, d1, d2 = sp.cross(w0, w1, w2, hx, hy, hz)
    # with A = [w] Io (columns w x Io_c): A + A^T + 2 (u.h) 1 - h u^T - u h^T
    c00, c10, c20 = sp.cross(w0, w1, w2, xx, xy, xz)
    c01, c11, c21 = sp.cross(w0, w1, w2, xy, yy, yz)
    c02, c12, c22 = sp.cross(w0, w1, w2, xz, yz, zz)
    uh = 2.0 * (u0 * hx + u1 * hy + u2 * hz)
    rate = (0.0, d0 + m * u0, d1 + m * u1, d2 + m * u2, 2.0 * c00 + uh - 2.0 * hx * u0,
            2.0 * c11 + uh - 2.0 * hy * u1, 2.0 * c22 + uh - 2.0 * hz * u2, c01 + c10 - hx * u1 - u0 * hy,
            c02 + c20 - hx * u2 - u0 * hz, c12 + c21 - hy * u2 - u1 * hz)
    for i in range(10):
        w[j, W_VC + i] = rate[i]


@njit(cache=True, no_cpython_wrapper=True)
def _accumulate(B, w, o, size):
    """Each subtree's sum of ``w[:, o:o + size]``, from the leaves up (a parent comes before its children)."""
    for j in range(B.shape[0] - 1, 0, -1):
        par = int(B[j, B_PARENT])
        if par >= 0:
            for i in range(o, o + size):
                w[par, i] += w[j, i]


@njit(cache=True, no_cpython_wrapper=True)
def _mass_matrix(B, w):
    """M (lower triangle; row j: the joints up its chain, M_ji = y_j . S_i) with the armature, y, z;
    the rows of M, dtau/dq and dtau/dv zeroed first."""
    n = B.shape[0]
    oM = W_MAT
    for j in range(n):
        for i in range(3 * n):
            w[j, oM + i] = 0.0
        S = sp.get6(w, j, W_S)
        y = sp.inertia_times(w, j, W_IC, S)
        sp.set6(w, j, W_Y, y)
        z = sp.inertia_times(w, j, W_VC, S)
        x = sp.force_cross(S, sp.get6(w, j, W_HC))
        sp.set6(w, j, W_Z, (z[0] - x[0], z[1] - x[1], z[2] - x[2], z[3] - x[3], z[4] - x[4], z[5] - x[5]))
        w[j, oM + j] = sp.dot(y, S) + B[j, B_ARM]
        i = int(B[j, B_PARENT])
        while i >= 0:
            w[j, oM + i] = sp.dot(y, sp.get6(w, i, W_S))
            i = int(B[i, B_PARENT])


@njit(cache=True, no_cpython_wrapper=True)
def _inverse(n, w):
    """M^-1 into the fourth row block: Cholesky M = L L^T in place, L^-1 in place (by columns; a
    column's later rows still read L's diagonal), then M^-1 = L^-T L^-1."""
    oM, oI = W_MAT, W_MAT + 3 * n
    for j in range(n):
        s = w[j, oM + j]
        for i in range(j):
            s -= w[j, oM + i] * w[j, oM + i]
        d = math.sqrt(s)
        w[j, oM + j] = d
        for r in range(j + 1, n):
            s = w[r, oM + j]
            for i in range(j):
                s -= w[r, oM + i] * w[j, oM + i]
            w[r, oM + j] = s / d
    for j in range(n):
        w[j, oM + j] = 1.0 / w[j, oM + j]
        for r in range(j + 1, n):
            s = 0.0
            for i in range(j, r):
                s -= w[r, oM + i] * w[i, oM + j]
            w[r, oM + j] = s / w[r, oM + r]
    for r in range(n):
        for c in range(r + 1):
            s = 0.0
            for i in range(r, n):
                s += w[i, oM + r] * w[i, oM + c]
            w[r, oI + c] = s
            w[c, oI + r] = s


@njit(cache=True, no_cpython_wrapper=True)
def _accelerations(B, w, a):
    """The accelerations' shares of a0 (``a`` (n,)), alpha = a_parent x S + v_parent x u, and the forces'
    shares I da, summed over each subtree."""
    for j in range(B.shape[0]):
        par = int(B[j, B_PARENT])
        S = sp.get6(w, j, W_S)
        if par < 0:
            dal = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            al = (0.0, 0.0, 0.0, -B[j, B_G], -B[j, B_G + 1], -B[j, B_G + 2])
            vl = dal
        else:
            dal = sp.get6(w, par, W_DA)
            al = sp.add(sp.get6(w, par, W_AB), dal)
            vl = sp.get6(w, par, W_V)
        da = sp.axpy(a[j], S, dal)
        sp.set6(w, j, W_DA, da)
        sp.set6(w, j, W_AL, sp.add(sp.motion_cross(al, S), sp.motion_cross(vl, sp.get6(w, j, W_U))))
        sp.set6(w, j, W_G, sp.inertia_times(w, j, W_I, da))
    _accumulate(B, w, W_G, W_Y - W_G)


@njit(cache=True, no_cpython_wrapper=True)
def _torque_derivatives(B, w):
    """d tau_j / dq_c and d tau_j / dv_c (second and third row blocks). j at or below c:
    ``y_j . alpha_c + z_j . u_c`` and ``z_j . S_c + 2 y_j . u_c``; j above c: ``S_j . P_c``, ``S_j . Q_c``
    with ``P = S x* F + Ic alpha + Vc u + u x* hc``, ``Q = Vc S + S x* hc + 2 Ic u``."""
    n = B.shape[0]
    oQ, oV = W_MAT + n, W_MAT + 2 * n
    for c in range(n):
        S, u, al = sp.get6(w, c, W_S), sp.get6(w, c, W_U), sp.get6(w, c, W_AL)
        y, z = sp.get6(w, c, W_Y), sp.get6(w, c, W_Z)
        w[c, oQ + c] = sp.dot(y, al) + sp.dot(z, u)
        w[c, oV + c] = sp.dot(z, S) + 2.0 * sp.dot(y, u)
        r = int(B[c, B_PARENT])
        if r < 0:
            continue
        hc = sp.get6(w, c, W_HC)
        F = sp.add(sp.get6(w, c, W_FB), sp.get6(w, c, W_G))
        P = sp.add(sp.add(sp.force_cross(S, F), sp.inertia_times(w, c, W_IC, al)),
                   sp.add(sp.inertia_times(w, c, W_VC, u), sp.force_cross(u, hc)))
        Q = sp.add(sp.add(sp.inertia_times(w, c, W_VC, S), sp.force_cross(S, hc)),
                   sp.inertia_times(w, c, W_IC, sp.axpy(2.0, u, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0))))
        while r >= 0:
            Sr, ur, alr = sp.get6(w, r, W_S), sp.get6(w, r, W_U), sp.get6(w, r, W_AL)
            w[r, oQ + c] = sp.dot(Sr, P)  # row r above column c
            w[r, oV + c] = sp.dot(Sr, Q)
            w[c, oQ + r] = sp.dot(y, alr) + sp.dot(z, ur)  # row c below column r
            w[c, oV + r] = sp.dot(z, Sr) + 2.0 * sp.dot(y, ur)
            r = int(B[r, B_PARENT])


@njit(cache=True, error_model="numpy")
def linearise(lin, k):
    """Run k's linearisation at ``(q0[k], v0[k], tau0[k])`` into ``a0[k]``, ``Aq[k]``, ``Av[k]``,
    ``Minv[k]`` (the fields of :data:`pinvsc.sim.state.Linearisation`, ``body`` the model, ``W`` the
    scratch): what ``pin.computeABADerivatives`` gives, to rounding. A state that is not finite gives NaN."""
    B, q, v, tau0, a0, w = lin.body, lin.q0[k], lin.v0[k], lin.tau0[k], lin.a0[k], lin.W[k]
    n = B.shape[0]
    for j in range(n):
        S = _placement(B, q[j], w, j)
        _world_inertia(B, w, j)
        _motion(B, w, j, S, v[j])
    _accumulate(B, w, W_IC, W_G - W_IC)  # composite inertia, inertia rate, momentum and bias force
    _mass_matrix(B, w)
    _inverse(n, w)
    oQ, oV, oI = W_MAT + n, W_MAT + 2 * n, W_MAT + 3 * n
    for r in range(n):  # a0 = M^-1 (tau0 - b), b = RNEA(q0, v0, 0) = S . Fb
        s = 0.0
        for c in range(n):
            s += w[r, oI + c] * (tau0[c] - sp.dot(sp.get6(w, c, W_S), sp.get6(w, c, W_FB)))
        a0[r] = s
    _accelerations(B, w, a0)
    _torque_derivatives(B, w)
    Aq, Av, Minv = lin.Aq[k], lin.Av[k], lin.Minv[k]
    for r in range(n):
        for c in range(n):
            sq = 0.0
            sv = 0.0
            for i in range(n):
                mi = w[r, oI + i]
                sq += mi * w[i, oQ + c]
                sv += mi * w[i, oV + c]
            Aq[r, c] = -sq
            Av[r, c] = -sv
            Minv[r, c] = w[r, oI + c]
