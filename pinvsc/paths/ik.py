"""Inverse kinematics of the tool onto a path point: the solve each knot of the reference makes.

At each knot (:mod:`pinvsc.paths.knots`: where they go and how many) the
tool frame is solved onto the path (Pinocchio's frame Jacobian, damped least
squares, warm-started along the path) with a constant tool orientation
(``"hold"``), the path's own rotations (``"follow"``) or the position alone
(``"free"``, :data:`ORIENTATIONS`); the joint tangent is ``q'(s) = J^+
x'(s)``, with ``x'(s)`` the path's tangent and (when followed) angular rate.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pinvsc import checks
from pinvsc.errors import ParameterError, TrajectoryError
from pinvsc.model.robot import Robot

# The tool orientation along a path: "hold" keeps the start's (or the given
# rotation), "free" solves the position alone and lets the orientation follow
# (arms with fewer than 6 moving joints), "follow" turns the tool with the
# path's own R(s) (poses). The one list of choices.
ORIENTATIONS = ("hold", "free", "follow")
# IK acceptance, each residual in its unit (the solve itself iterates towards 1e-10):
IK_POSITION_SHARE = 1e-7  # position tolerance, of the line's length
IK_POSITION_FLOOR = 1e-9  # [m] at least
IK_ROTATION_TOL = 1e-6  # [rad]
STALL_STEP = 1e-13  # [rad] an IK step this small ends the solve (it has stalled)
REFINE_ITERS = 10  # Gauss-Newton steps of the tolerance-weighted solve of a missed held point


def solve_ik(arm: Robot, target: pin.SE3, q_start: np.ndarray, position_only: bool,
              tol: float = 1e-10, iters: int = 200, damping: float = 1e-8, rotation_weight: float = 1.0):
    """Damped least squares IK of the tool frame; returns (q, residual norm).

    ``rotation_weight`` scales the rotation rows [m/rad] (1: metres and
    radians alike, as the path's IK has always done).
    """
    model, data, fid = arm.model, arm.model.createData(), arm.tool_frame_id
    q = q_start.copy()
    err = np.inf
    for _ in range(iters):
        pin.forwardKinematics(model, data, q)
        oMf = pin.updateFramePlacement(model, data, fid)
        J = np.reshape(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED), (6, model.nv))
        e = np.concatenate([target.translation - oMf.translation,
                            pin.log3(target.rotation @ oMf.rotation.T)])
        if position_only:
            e, J = e[:3], J[:3]
        elif rotation_weight != 1.0:
            e, J = e * row_weights(rotation_weight), J * row_weights(rotation_weight)[:, None]
        err = np.linalg.norm(e)
        if err < tol:
            break
        dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(J.shape[0]), e)
        step = np.linalg.norm(dq)
        if step < STALL_STEP:  # a least-squares optimum short of the target: more steps do not move
            break
        if step > 0.5:  # keep Newton steps local: the path is followed, not jumped
            dq *= 0.5 / step
        q = pin.integrate(model, q, dq)
    return q, err


def row_weights(rotation_weight: float) -> np.ndarray:
    return np.array([1.0, 1.0, 1.0, rotation_weight, rotation_weight, rotation_weight])


def position_tolerance(length: float) -> float:
    """The IK's position acceptance [m] on a line of ``length`` [m]: 1e-7 of it, at least 1e-9 m."""
    return max(IK_POSITION_SHARE * float(length), IK_POSITION_FLOOR)


def ik_residuals(arm: Robot, target: pin.SE3, q) -> tuple[float, float]:
    """``(position [m], rotation [rad])`` residuals of the tool frame at ``q`` against ``target``."""
    pose = arm.tool_pose(q)
    return (float(np.linalg.norm(target.translation - pose.translation)),
            float(np.linalg.norm(pin.log3(target.rotation @ pose.rotation.T))))


def solve_point(arm: Robot, target: pin.SE3, q, orientation: str, pos_tol: float):
    """IK of one path point, accepted on its residuals in units: ``(q, position [m], rotation [rad], ok)``.

    A held orientation the first solve misses (e.g. a 5-joint arm whose
    rounded URDF angles tilt its plane by a few microradians) is solved
    again with the rows weighted by their tolerances, so that the miss goes
    where the tolerance is; a point the first solve reaches is not touched.
    """
    free = orientation == "free"
    q, _ = solve_ik(arm, target, q, position_only=free)
    pos, rot = ik_residuals(arm, target, q)
    if not free and (pos > pos_tol or rot > IK_ROTATION_TOL):
        q2, _ = solve_ik(arm, target, q, position_only=False, iters=REFINE_ITERS,
                          rotation_weight=pos_tol / IK_ROTATION_TOL)
        pos2, rot2 = ik_residuals(arm, target, q2)
        if max(pos2 / pos_tol, rot2 / IK_ROTATION_TOL) < max(pos / pos_tol, rot / IK_ROTATION_TOL):
            q, pos, rot = q2, pos2, rot2
    return q, pos, rot, pos <= pos_tol and (free or rot <= IK_ROTATION_TOL)


def path_rotation(arm: Robot, path, q_guess, rotation, orientation, pos_tol):
    """The orientation of a path: the path's at its start ("follow"), the given one ("hold"), else the
    tool's at the start point reached from the guess."""
    start = path.position(0.0)
    if orientation == "follow":
        R0 = path.rotation(0.0)
        if R0 is None:
            raise ParameterError(f"orientation='follow': the {path.kind or type(path).__name__} path prescribes no "
                                 "tool orientation; use 'hold' (keep the start's) or 'free' (position only)")
        if rotation is not None:
            raise ParameterError("rotation= applies to orientation='hold'; with 'follow' the path's rotations are used")
        return np.asarray(R0, dtype=float)
    if rotation is not None and orientation == "hold":
        return checks.rotation("rotation", rotation)
    q_first, _ = solve_ik(arm, pin.SE3(np.eye(3), start), q_guess, position_only=True)
    err = float(np.linalg.norm(start - arm.tool_position(q_first)))
    if err > pos_tol:
        raise TrajectoryError(
            f"the start point {start.tolist()} is not reachable by the tool frame "
            f"{arm.tool_frame!r} (IK residual {err:.3g} m at t = 0, tolerance {pos_tol:.3g} m)"
        )
    return arm.tool_pose(q_first).rotation


def unreachable(point, where: str, pos, rot, pos_tol, orientation) -> TrajectoryError:
    held = orientation != "free"
    how = {"hold": "with the tool orientation kept constant", "follow": "with the path's tool orientation",
           "free": "by the tool (orientation free)"}[orientation]
    return TrajectoryError(
        f"the tool path leaves the workspace: point {np.round(point, 6).tolist()} "
        f"({where}) is not reachable " + how
        + f" (IK residuals: position {pos:.3g} m, tolerance {pos_tol:.3g} m; rotation {rot:.3g} rad"
        + (f", tolerance {IK_ROTATION_TOL:.3g} rad)" if held else ", not held)")
    )
