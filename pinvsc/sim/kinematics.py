"""The tool's pose along a batch of runs: expansions of the forward kinematics about the reference joints.

:attr:`SimResult.tool <pinvsc.sim.results.SimResult.tool>` expands the tool
position to second order (:func:`tool_expansion`, position Jacobian and
Hessian), cached per reference and kinematics (:func:`kinematic_key`); runs
that stray more than :data:`TAYLOR_LIMIT` from the reference use the exact
forward kinematics (:func:`exact_poses`).

The orientation error e_r(t) is the angle of ``R_ref(t)^T R(q(t))``:
``R(q)`` is the tool frame's rotation in the world, ``R_ref(t)`` the
reference's: ``ref["R"]`` when the reference gives it (the path's ``R(s(t))``
for ``orientation="follow"``), else its constant ``rotation`` (``"hold"``);
for ``orientation="free"`` the reference rotation is ``R(q_ref(t))`` itself,
the forward kinematics at the reference joints (the path prescribes no
orientation, so e_r says how far the tool turns from the reference joint
path's own orientation).

As the tool position (:attr:`SimResult.tool`), the rotation is expanded to
second order about the reference joints, once per reference and kinematics
(cached in ``reference.cache``): with the tool's LOCAL angular Jacobian
``J_b(q_ref)`` and its derivative ``H[:, j, l] = dJ_b[:, j] / dq_l`` (central
differences), the rotation vector of ``R(q_ref)^T R(q_ref + dq)`` is

    Omega = J_b dq + 1/2 dq^T H dq + O(dq^3)

(the Magnus expansion along the straight joint segment; its commutator term
is third order). The reference's own residual ``M0 = R_ref^T R(q_ref) =
Exp(phi0)`` (the spline and IK residual, ~1e-6 rad; the identity for
``"free"``) is composed with it: ``e_r`` is the angle of ``M0 Exp(Omega)``
(Rodrigues' formula, one compiled pass over the runs and instants), exact
whatever the residual, up to Omega's own third-order remainder. Where the
residual is below ``RESIDUAL_NEGLIGIBLE`` everywhere (a held orientation the
IK reaches), ``e_r = |phi0 + Omega|`` instead: the composition's
Baker-Campbell-Hausdorff term ``1/2 phi0 x Omega`` would change it by less
than 1e-9 of itself. Runs that stray more than ``TAYLOR_LIMIT`` rad from the
reference get the exact forward kinematics instead (:func:`exact_poses`).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pinocchio as pin
from numba import njit

from pinvsc.model.robot import Robot

# Beyond this joint deviation from the reference [rad], the tool position is
# computed by exact forward kinematics instead of the second-order expansion
# (truncation error ~ lever * dq^3 / 6, i.e. < 1e-7 m for a 0.6 m arm).
TAYLOR_LIMIT = 1e-2
# Central-difference step of the rotation Jacobian's derivative [rad] (as the position expansion's).
FD_STEP = 1e-5
# Below this reference residual |phi0| [rad], e_r = |phi0 + Omega| (what the exact composition would
# change is below 1e-9 of e_r); above it, the angle of Exp(phi0) Exp(Omega) itself.
RESIDUAL_NEGLIGIBLE = 2e-9


def kinematic_key(arm: Robot) -> str:
    """A fingerprint of what the tool's forward kinematics depend on: joint types, parents and
    placements, the tool frame's joint and placement. Arms that differ only in inertia (a
    perturbed plant, a payload) share it, and so share their tool expansion."""
    m, frame = arm.model, arm.model.frames[arm.tool_frame_id]
    h = hashlib.sha1(" ".join(j.shortname() for j in m.joints).encode())
    h.update(np.asarray(m.parents, dtype=np.int64).tobytes())
    h.update(np.array([pl.homogeneous for pl in m.jointPlacements]).tobytes())
    h.update(np.int64(frame.parentJoint).tobytes() + frame.placement.homogeneous.tobytes())
    return h.hexdigest()


def tool_expansion(arm: Robot, q_ref: np.ndarray):
    """FK of the tool at the reference, its Jacobian and Hessian (position rows).

    Returns ``p (T, 3)``, ``J (T, 3, n)``, ``H (T, 3, n, n)``; H by central
    differences of Pinocchio's frame Jacobian (step 1e-5 rad).
    """
    model, data, fid = arm.model, arm.model.createData(), arm.tool_frame_id
    T, n = q_ref.shape
    p = np.empty((T, 3))
    J = np.empty((T, 3, n))
    H = np.empty((T, 3, n, n))
    eps = 1e-5
    for i, q in enumerate(q_ref):
        pin.forwardKinematics(model, data, q)
        p[i] = pin.updateFramePlacement(model, data, fid).translation
        J[i] = np.reshape(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED), (6, n))[:3]
        for j in range(n):
            dq = np.zeros(n)
            dq[j] = eps
            jp = np.reshape(pin.computeFrameJacobian(model, data, q + dq, fid, pin.LOCAL_WORLD_ALIGNED), (6, n))[:3]
            jm = np.reshape(pin.computeFrameJacobian(model, data, q - dq, fid, pin.LOCAL_WORLD_ALIGNED), (6, n))[:3]
            H[i, :, :, j] = (jp - jm) / (2 * eps)
    return p, J, H


def rotation_expansion(arm: Robot, q_ref: np.ndarray):
    """The tool's rotation at the reference, its LOCAL angular Jacobian and that Jacobian's derivative.

    Returns ``R (T, 3, 3)``, ``J (T, 3, n)``, ``H (T, 3, n, n)`` with
    ``H[t, :, j, l] = dJ[t, :, j] / dq_l`` by central differences (step :data:`FD_STEP`).
    """
    model, data, fid = arm.model, arm.model.createData(), arm.tool_frame_id
    T, n = q_ref.shape
    R = np.empty((T, 3, 3))
    J = np.empty((T, 3, n))
    H = np.empty((T, 3, n, n))
    for i, q in enumerate(q_ref):
        pin.forwardKinematics(model, data, q)
        R[i] = pin.updateFramePlacement(model, data, fid).rotation
        J[i] = np.reshape(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL), (6, n))[3:]
        for j in range(n):
            dq = np.zeros(n)
            dq[j] = FD_STEP
            jp = np.reshape(pin.computeFrameJacobian(model, data, q + dq, fid, pin.LOCAL), (6, n))[3:]
            jm = np.reshape(pin.computeFrameJacobian(model, data, q - dq, fid, pin.LOCAL), (6, n))[3:]
            H[i, :, :, j] = (jp - jm) / (2 * FD_STEP)
    return R, J, H


def exact_poses(arm: Robot, q: np.ndarray):
    """The tool's exact forward kinematics along one run's joints ``q (T, n)``: ``p (T, 3)``, ``R (T, 3, 3)``.

    The same Pinocchio calls as :meth:`Robot.tool_position` (so the same positions, bit for bit).
    """
    model, data, fid = arm.model, arm.model.createData(), arm.tool_frame_id
    p = np.empty((q.shape[0], 3))
    R = np.empty((q.shape[0], 3, 3))
    for i, qi in enumerate(np.asarray(q, dtype=float)):
        pin.forwardKinematics(model, data, qi)
        M = pin.updateFramePlacement(model, data, fid)
        p[i], R[i] = M.translation, M.rotation
    return p, R


def rotation_angle(M: np.ndarray) -> np.ndarray:
    """The angle [rad] in [0, pi] of rotations ``M (..., 3, 3)``: atan2(|sin|, cos), accurate near 0 and pi."""
    tr = np.trace(M, axis1=-2, axis2=-1)
    w = np.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]], axis=-1)
    return np.arctan2(0.5 * np.linalg.norm(w, axis=-1), 0.5 * (tr - 1.0))


def reference_rotations(reference, ref: dict) -> np.ndarray | None:
    """The reference tool rotation at the recorded instants, ``(T, 3, 3)``; None for ``orientation="free"``
    (the reference rotation is then the forward kinematics at the reference joints)."""
    if getattr(reference, "orientation", "hold") == "free":
        return None
    if "R" in ref:
        return np.asarray(ref["R"], dtype=float)
    return np.broadcast_to(np.asarray(reference.rotation, dtype=float), (ref["q"].shape[0], 3, 3))


def residuals(R_ref: np.ndarray | None, R: np.ndarray):
    """The reference's own residual against the FK at its joints: ``M0 = R_ref^T R (T, 3, 3)`` and its
    rotation vector ``phi0 = log3(M0) (T, 3)`` (identity and zeros for ``R_ref=None``, the free orientation)."""
    if R_ref is None:
        return np.broadcast_to(np.eye(3), R.shape).copy(), np.zeros((R.shape[0], 3))
    M0 = np.einsum("tji,tjk->tik", R_ref, R)
    return M0, np.array([pin.log3(m) for m in M0])


def contraction(J: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``G (T, m, 3)``: the expansion's coefficients against the features ``[dq, dq_j dq_l (j <= l)]``
    (``m = n + n (n + 1) / 2``; H symmetrised, its off-diagonal pairs counted once, the 1/2 folded in)."""
    n = J.shape[-1]
    j, l = np.triu_indices(n)
    Hs = 0.5 * (H + np.swapaxes(H, -1, -2))
    quad = Hs[:, :, j, l] * np.where(j == l, 0.5, 1.0)
    return np.ascontiguousarray(np.concatenate([J, quad], axis=-1).transpose(0, 2, 1))


def expanded_error(residual, G: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """``e_r (K, T)`` [rad] of joint deviations ``dq (K, T, n)`` from the expansion (module doc):
    ``residual`` of :func:`residuals`, ``G`` of :func:`contraction`; one compiled pass over the runs
    and instants."""
    M0, phi0 = (np.ascontiguousarray(a, dtype=float) for a in residual)
    compose = bool(np.linalg.norm(phi0, axis=-1).max(initial=0.0) > RESIDUAL_NEGLIGIBLE)
    return _expanded_error(np.ascontiguousarray(G, dtype=float), M0, phi0, np.ascontiguousarray(dq, dtype=float),
                           compose)


@njit(cache=True)
def _composed_angle(M0, t, w0, w1, w2, E):
    """The angle of ``M0[t] Exp(w)`` (Rodrigues' formula; series below 1e-4 rad)."""
    th2 = w0 * w0 + w1 * w1 + w2 * w2
    if th2 < 1e-8:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = np.sqrt(th2)
        a, b = np.sin(th) / th, (1.0 - np.cos(th)) / th2
    w = (w0, w1, w2)
    for i in range(3):
        for j in range(3):
            E[i, j] = b * w[i] * w[j] + (1.0 - b * th2 if i == j else 0.0)
    E[0, 1] -= a * w2
    E[1, 0] += a * w2
    E[0, 2] += a * w1
    E[2, 0] -= a * w1
    E[1, 2] -= a * w0
    E[2, 1] += a * w0
    tr, s0, s1, s2 = 0.0, 0.0, 0.0, 0.0
    for i in range(3):
        tr += M0[t, i, 0] * E[0, i] + M0[t, i, 1] * E[1, i] + M0[t, i, 2] * E[2, i]
    for l in range(3):  # the skew part of P = M0 E
        s0 += M0[t, 2, l] * E[l, 1] - M0[t, 1, l] * E[l, 2]
        s1 += M0[t, 0, l] * E[l, 2] - M0[t, 2, l] * E[l, 0]
        s2 += M0[t, 1, l] * E[l, 0] - M0[t, 0, l] * E[l, 1]
    return np.arctan2(0.5 * np.sqrt(s0 * s0 + s1 * s1 + s2 * s2), 0.5 * (tr - 1.0))


@njit(cache=True)
def _expanded_error(G, M0, phi0, dq, compose):
    K, T, n = dq.shape
    m = G.shape[1]
    out = np.empty((K, T))
    f = np.empty(m)
    E = np.empty((3, 3))
    for k in range(K):
        for t in range(T):
            c = n
            for a in range(n):
                f[a] = dq[k, t, a]
                for b in range(a, n):
                    f[c] = dq[k, t, a] * dq[k, t, b]
                    c += 1
            w0 = 0.0
            w1 = 0.0
            w2 = 0.0
            for c in range(m):
                w0 += G[t, c, 0] * f[c]
                w1 += G[t, c, 1] * f[c]
                w2 += G[t, c, 2] * f[c]
            if compose:  # the residual composed exactly: the angle of M0 Exp(Omega)
                out[k, t] = _composed_angle(M0, t, w0, w1, w2, E)
            else:
                x0, x1, x2 = phi0[t, 0] + w0, phi0[t, 1] + w1, phi0[t, 2] + w2
                out[k, t] = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    return out
