"""The tool frame's axes in the animation: a triad on the tool and one at the reference pose.

Each triad is three thin cylinders from the frame's origin along its x, y
and z axes, red, green and blue (matplotlib's tab colours, as in RViz). The
tool's triad is solid and rides on the arm: its pose at each frame is the
tool frame's exact forward kinematics at that frame's joints
(``arm.tool_pose``), true scale even when the drawn path is magnified. The
reference's triad is wider and translucent, like the reference tube, and
sits at the reference position with the reference rotation: the
``"R"`` of ``res.ref`` ``(T, 3, 3)`` when the result has it, else the
reference's constant ``rotation``; rotations between records are
interpolated by slerp. An orientation left ``"free"`` has no reference
rotation (the tool's follows from the position IK), so it has no reference
triad. The angle between the two triads is the orientation error e_r.

The triads are drawn over everything else (their materials have no depth
test and come last, with the transparent ones): a tool frame usually lies
inside the flange, the gripper or, on the paper arm, the wrist's mass,
where a depth-tested triad would not show.

A triad is :data:`TRIAD_SHARE` of the scene's extent long (the box around
the arm's drawn geometry and the paths: the arm's reach), and at least
:data:`TRIAD_MIN` [m].
"""

from __future__ import annotations

import numpy as np

TRIAD_SHARE = 0.08  # of the scene's extent (its bounding box's diagonal)
TRIAD_MIN = 0.05  # [m]: longer than the wrist or flange around most tool frames
AXIS_COLORS = (0xD62728, 0x2CA02C, 0x1F77B4)  # x, y, z (0xRRGGBB)
TOOL_TRIAD = "triads/tool"
REF_TRIAD = "triads/reference"


def triad_length(extent_points: np.ndarray) -> float:
    """The triads' length [m]: :data:`TRIAD_SHARE` of the diagonal of the box around ``extent_points``
    ``(P, 3)``, at least :data:`TRIAD_MIN`."""
    diag = float(np.linalg.norm(np.ptp(np.asarray(extent_points, dtype=float), axis=0)))
    return max(TRIAD_MIN, TRIAD_SHARE * diag)


def _axis_placement(axis: int, length: float) -> np.ndarray:
    """The 4x4 placement of a cylinder (three.js: along its local y, centred) as the triad's ``axis``."""
    T = np.eye(4)
    if axis == 0:  # y -> x: -90 degrees about z
        T[:3, :3] = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    elif axis == 2:  # y -> z: +90 degrees about x
        T[:3, :3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]
    T[:3, 3] = 0.5 * length * np.eye(3)[axis]
    return T


def draw_triad(vis, node: str, length: float, radius: float, opacity: float = 1.0) -> None:
    """Three cylinders under ``node`` (``node/x``, ``node/y``, ``node/z``), placed once in the node's
    frame; animating ``node`` moves them together. Drawn over the arm (module doc)."""
    import meshcat.geometry as mg

    for axis, (name, color) in enumerate(zip("xyz", AXIS_COLORS)):
        # three.js draws transparent materials after the opaque ones; without the depth test they
        # then show through the flange or gripper the tool frame usually sits in.
        material = mg.MeshLambertMaterial(color=color, opacity=opacity, transparent=True, depthTest=False,
                                          depthWrite=False)
        vis[f"{node}/{name}"].set_object(mg.Cylinder(length, radius), material)
        vis[f"{node}/{name}"].set_transform(_axis_placement(axis, length))


def tool_poses(arm, q_frames: np.ndarray) -> np.ndarray:
    """The tool frame's world pose at each frame's joints ``(F, 4, 4)`` (exact forward kinematics)."""
    return np.stack([arm.tool_pose(q).homogeneous for q in np.asarray(q_frames, dtype=float)])


def reference_rotations(res, sim_t: np.ndarray) -> np.ndarray | None:
    """The reference tool rotation at the simulated instants ``sim_t`` ``(F, 3, 3)``, None when the
    orientation is ``"free"`` (module doc)."""
    if getattr(res.reference, "orientation", "hold") == "free":
        return None
    R = res.ref.get("R")
    if R is None:
        return np.broadcast_to(np.asarray(res.reference.rotation, dtype=float), (len(sim_t), 3, 3)).copy()
    R = np.asarray(R, dtype=float)
    if np.ptp(R, axis=0).max() == 0.0:  # held: one rotation, bit for bit
        return np.broadcast_to(R[0], (len(sim_t), 3, 3)).copy()
    from scipy.spatial.transform import Rotation, Slerp

    t = np.asarray(res.t, dtype=float)
    return Slerp(t, Rotation.from_matrix(R))(np.clip(sim_t, t[0], t[-1])).as_matrix()


def reference_poses(positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """``(F, 4, 4)`` poses from positions ``(F, 3)`` and rotations ``(F, 3, 3)``."""
    T = np.broadcast_to(np.eye(4), (len(positions), 4, 4)).copy()
    T[:, :3, :3] = rotations
    T[:, :3, 3] = positions
    return T
