"""The arm's geometry in the animation: its URDF visual model and placements.

The visual geometry is placed with the *full* URDF model (locked joints
included, held at their locked positions), so the parts the locked joints
carry sit where the reduced, simulated model has them. The placements of
every frame also give the scene's extent, from which :func:`_camera` frames
the view.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import RobotFileError

# Vertical field of view of Meshcat's default camera [deg].
CAMERA_FOV_DEG = 75.0


def _visual_model(arm):
    """The FULL model of the arm's URDF and its visual GeometryModel.

    Locked joints stay in this model; :func:`_to_full_q` puts them at their
    locked positions, which places the geometry exactly as the reduced model
    the arm simulates with.

    Args:
        arm: the :class:`pinvsc.Robot` of the result.

    Returns:
        ``(full, geom)``: the full ``pin.Model`` and its visual
        ``pin.GeometryModel``.

    Raises:
        RobotFileError: the URDF or a mesh cannot be loaded.
    """
    urdf = Path(arm.urdf_path)
    # package://NAME/... is looked up as DIR/NAME/... for DIR in package_dirs:
    # the arm's own folders first, then the URDF's parent folders (which is
    # where example-robot-data style trees keep their packages).
    dirs = [str(d) for d in arm.package_dirs] + [str(p) for p in urdf.resolve().parents]
    try:
        full = pin.buildModelFromUrdf(str(urdf))
        geom = pin.buildGeomFromUrdf(full, str(urdf), pin.GeometryType.VISUAL, package_dirs=dirs)
    except Exception as exc:  # urdfdom / mesh lookup errors carry a useful text
        raise RobotFileError(
            f"the visual geometry of {str(urdf)!r} could not be loaded (package_dirs "
            f"searched: {dirs}): {exc}"
        ) from None
    return full, geom


def _to_full_q(arm, full: pin.Model):
    """A function mapping the arm's (reduced) configuration to the full model's.

    Args:
        arm: the :class:`pinvsc.Robot` (reduced model, locked joints).
        full: the full model of its URDF.

    Returns:
        ``to_full(q) -> qf``, locked joints at their locked positions.

    Raises:
        RobotFileError: a joint of the arm is missing from the URDF.
    """
    q_base = pin.neutral(full)
    for name, value in arm.locked_joints.items():
        q_base[full.joints[full.getJointId(name)].idx_q] = value
    red_idx, full_idx = [], []
    for name in arm.joint_names:
        if not full.existJointName(name):
            raise RobotFileError(f"joint {name!r} of the arm is not in {str(arm.urdf_path)!r} any more")
        jr, jf = arm.model.joints[arm.model.getJointId(name)], full.joints[full.getJointId(name)]
        red_idx.extend(range(jr.idx_q, jr.idx_q + jr.nq))
        full_idx.extend(range(jf.idx_q, jf.idx_q + jf.nq))
    red_idx, full_idx = np.array(red_idx), np.array(full_idx)

    def to_full(q: np.ndarray) -> np.ndarray:
        qf = q_base.copy()
        qf[full_idx] = q[red_idx]
        return qf

    return to_full


def _local_boxes(geom) -> list[np.ndarray | None]:
    """The 8 corners ``(8, 3)`` of each geometry's local bounding box (scaled), or None."""
    signs = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], dtype=float)
    out = []
    for g in geom.geometryObjects:
        try:
            g.geometry.computeLocalAABB()
            lo = np.asarray(g.geometry.aabb_local.min_, dtype=float)
            hi = np.asarray(g.geometry.aabb_local.max_, dtype=float)
            scale = np.asarray(g.meshScale, dtype=float).ravel()
            corners = (lo + signs * (hi - lo)) * scale
            out.append(corners if np.isfinite(corners).all() else None)
        except Exception:  # a geometry type without a bounding box: its origin only
            out.append(None)
    return out


def _placements(full, geom, to_full, q_frames: np.ndarray):
    """The world placement of every geometry object at every frame.

    Args:
        full: the full model; ``geom`` its visual GeometryModel.
        geom: the visual GeometryModel.
        to_full: the reduced-to-full configuration map of :func:`_to_full_q`.
        q_frames: the arm's joint positions at each frame ``(F, nv)``.

    Returns:
        ``(placements, joint_points, box_points)``: per frame, the list of
        ``pin.SE3`` per geometry object; the joint origins of every frame
        ``(M, 3)`` [m]; the bounding-box corners (or origins) of the
        geometry at up to 12 frames ``(P, 3)`` [m], for the camera.
    """
    data, gdata = full.createData(), geom.createData()
    boxes = _local_boxes(geom)
    box_frames = set(np.linspace(0, len(q_frames) - 1, min(len(q_frames), 12)).round().astype(int))
    placements = []  # per frame: list of SE3 per geometry object
    joint_points, box_points = [], []
    for i, qk in enumerate(q_frames):
        pin.forwardKinematics(full, data, to_full(qk))
        pin.updateGeometryPlacements(full, data, geom, gdata)
        placements.append([gdata.oMg[g].copy() for g in range(geom.ngeoms)])
        joint_points.extend(data.oMi[j].translation.copy() for j in range(full.njoints))
        if i in box_frames:
            for M, corners in zip(placements[-1], boxes):
                box_points.append(M.translation[None] if corners is None
                                  else corners @ M.rotation.T + M.translation)
    return placements, np.array(joint_points), np.concatenate(box_points)


def _check_tool_frame(arm, full, to_full, q: np.ndarray) -> None:
    """Check that the full model puts the tool frame where the simulated arm has it.

    Raises:
        RobotFileError: the tool frames are more than 1 µm apart (the URDF
            changed since the simulation).
    """
    if not full.existFrame(arm.tool_frame):
        return
    data = full.createData()
    pin.framesForwardKinematics(full, data, to_full(q))
    off = np.linalg.norm(data.oMf[full.getFrameId(arm.tool_frame)].translation - arm.tool_position(q))
    if off > 1e-6:
        raise RobotFileError(f"{str(arm.urdf_path)!r} no longer matches the simulated arm "
                             f"(tool frame {off * 1e3:.3g} mm apart); re-simulate")



def _camera(extent_points: np.ndarray, motion_points: np.ndarray):
    """Orbit centre and camera offset (world frame) that frame the scene.

    ``extent_points`` bound the scene (geometry box corners, paths);
    ``motion_points`` (joint origins, paths) decide the view direction: a
    planar motion is seen face on, along the normal of its plane.

    Returns:
        ``(center, offset)``, each ``(3,)`` [m].
    """
    lo, hi = extent_points.min(axis=0), extent_points.max(axis=0)
    center = 0.5 * (lo + hi)
    diag = max(float(np.linalg.norm(hi - lo)), 0.2)
    points = motion_points
    _, s, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    if len(s) == 3 and s[2] < 0.05 * s[0]:
        view = vt[2]
        if view @ np.array([0.1, -1.0, 0.3]) < 0:
            view = -view
        view = view + (0.25 * np.array([0, 0, 1.0]) if abs(view[2]) < 0.9 else 0.3 * np.array([0, -1.0, 0]))
    else:
        view = np.array([1.0, -0.7, 0.6])
    view /= np.linalg.norm(view)
    dist = 0.5 * diag / math.tan(math.radians(CAMERA_FOV_DEG) / 2) * 1.3
    return center, dist * view
