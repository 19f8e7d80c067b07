"""The arm's geometry in the animation: its URDF visual model and placements.

The visual geometry is placed with the *full* URDF model (locked joints
included, held at their locked positions; continuous joints as unlimited
revolute ones, as :func:`pinvsc.model.loading.build_model` builds it), so the parts
the locked joints carry sit where the reduced, simulated model has them. The
placements of every frame also give the scene's extent, from which
:func:`scene_camera` frames the view and :func:`floor_grid` lays the grid under the
arm.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinvsc.errors import RobotFileError
from pinvsc.model.loading import tool_frame_id

# Vertical field of view of Meshcat's default camera [deg].
CAMERA_FOV_DEG = 75.0
# Where the scene's centre shows below the middle of the view, as a fraction
# of the half-height (the legend takes the top left).
VIEW_DROP = 0.15
FIT_SHARE = 0.75  # of the view's half height (and half width) the scene's box may fill
MIN_ASPECT = 1.2  # width / height of the page's view, at least (a browser window is wider than tall)


def visual_model(arm):
    """The FULL model of the arm's URDF and its visual GeometryModel: :func:`visual_scene` without its stand-ins."""
    full, geom, _ = visual_scene(arm)
    return full, geom


def visual_scene(arm):
    """The FULL model of the arm's URDF, its visual GeometryModel, and the stand-ins drawn for missing meshes.

    The model is :func:`pinvsc.model.loading.build_model`'s, the one the arm was
    reduced from (continuous joints as unlimited revolute ones, nq = nv), so
    the arm's joint angles map onto it one to one. Locked joints stay in this
    model; :func:`to_full_q` puts them at their locked positions, which
    places the geometry exactly as the reduced model the arm simulates with.
    Meshes are looked up by :func:`pinvsc.model.packages.resolve_mesh`'s rule (the
    arm's ``package_dirs``, then the URDF's parent folders). A visual whose
    mesh is not there, or is a Git LFS pointer, is replaced by its link's
    stand-in (:mod:`pinvsc.viz.animate.stand_ins`; the
    :class:`~pinvsc.errors.MeshWarning` of :func:`pinvsc.model.packages.check_meshes`
    names the files, once).

    Args:
        arm: the :class:`pinvsc.Robot` of the result.

    Returns:
        ``(full, geom, stand_ins)``: the full ``pin.Model``, its visual
        ``pin.GeometryModel`` and :func:`~pinvsc.viz.animate.stand_ins.substitute`'s list.

    Raises:
        RobotFileError: the URDF or a mesh cannot be loaded, or Pinocchio
            found a mesh somewhere else than that rule says.
    """
    import xml.etree.ElementTree as ET

    from pinvsc.model.loading import build_model
    from pinvsc.model.packages import check_meshes
    from pinvsc.model.urdf import read_xml, urdf_bytes
    from pinvsc.viz.animate.stand_ins import substitute

    urdf = Path(arm.urdf_path)
    dirs = [str(d) for d in arm.package_dirs] + [str(p) for p in urdf.resolve().parents]
    xargs = dict(getattr(arm, "xacro_args", {}) or {})
    xacro = bool(getattr(arm, "xacro", False)) or None  # read as the arm was (a .urdf expanded on request)
    full, _ = build_model(urdf, arm.package_dirs, xargs, xacro)
    root = read_xml(urdf, arm.package_dirs, xargs, xacro)
    check_meshes(root, urdf, arm.package_dirs)  # said once: at the load already, unless a file went since
    stand_ins = substitute(root, urdf, arm.package_dirs)
    try:  # from the expanded text: a xacro file is URDF only after expansion
        text = (ET.tostring(root, encoding="unicode") if stand_ins
                else urdf_bytes(urdf, arm.package_dirs, xargs, xacro).decode("utf-8"))
        geom = pin.buildGeomFromUrdfString(full, text, pin.GeometryType.VISUAL, package_dirs=dirs)
    except Exception as exc:  # urdfdom / mesh lookup errors carry a useful text
        raise RobotFileError(
            f"the visual geometry of {str(urdf)!r} could not be loaded (package_dirs "
            f"searched: {dirs}): {exc}"
        ) from exc
    _check_mesh_paths(arm, geom, root)
    return full, geom, stand_ins


def _check_mesh_paths(arm, geom, root) -> None:
    """Each mesh Pinocchio loaded is a file :func:`pinvsc.model.packages.resolve_mesh` finds.

    Pinocchio also searches ``ROS_PACKAGE_PATH`` and the like; a package
    found there but not by the rule would animate other meshes than the ones
    the arm was checked with. ``root``: the URDF the geometry was built from
    (its stand-ins in).

    Raises:
        RobotFileError: a mesh of ``geom`` is not one the rule resolves.
    """
    from pinvsc.model.packages import resolve_mesh
    from pinvsc.model.urdf import read_visual_meshes

    urdf = Path(arm.urdf_path)
    expected = set()
    for _, filename in read_visual_meshes(root):
        found, _ = resolve_mesh(filename, urdf, arm.package_dirs)
        if found is not None:
            expected.add(Path(found).resolve())
    for g in geom.geometryObjects:
        mesh = Path(g.meshPath)  # a primitive's is "BOX", "CYLINDER", ...
        if mesh.is_absolute() and mesh.is_file() and mesh.resolve() not in expected:
            raise RobotFileError(
                f"visual {g.name!r} of {str(urdf)!r}: Pinocchio loaded the mesh {g.meshPath!r}, "
                f"which the URDF's mesh filenames do not resolve to (package_dirs: "
                f"{list(arm.package_dirs)}, then the URDF's parent folders)")


def to_full_q(arm, full: pin.Model):
    """A function mapping the arm's (reduced) configuration to the full model's.

    Args:
        arm: the :class:`pinvsc.Robot` (reduced model, locked joints).
        full: the full model of its URDF.

    Returns:
        ``to_full(q) -> qf``, locked joints at their locked positions.

    Raises:
        RobotFileError: a joint of the arm is missing from the URDF, or has
            another number of positions there.
    """
    q_base = pin.neutral(full)
    for name, value in arm.locked_joints.items():
        q_base[full.joints[full.getJointId(name)].idx_q] = value
    red_idx, full_idx = [], []
    for name in arm.joint_names:
        if not full.existJointName(name):
            raise RobotFileError(f"joint {name!r} of the arm is not in {str(arm.urdf_path)!r} any more")
        jr, jf = arm.model.joints[arm.model.getJointId(name)], full.joints[full.getJointId(name)]
        if jr.nq != jf.nq:
            raise RobotFileError(f"joint {name!r} has nq={jf.nq} in {str(arm.urdf_path)!r} but nq={jr.nq} "
                                 "in the simulated arm; re-simulate")
        red_idx.extend(range(jr.idx_q, jr.idx_q + jr.nq))
        full_idx.extend(range(jf.idx_q, jf.idx_q + jf.nq))
    red_idx, full_idx = np.array(red_idx), np.array(full_idx)

    def to_full(q: np.ndarray) -> np.ndarray:
        qf = q_base.copy()
        qf[full_idx] = q[red_idx]
        return qf

    return to_full


def _local_boxes(geom, meshes=None) -> list[np.ndarray | None]:
    """The 8 corners ``(8, 3)`` of each geometry's local bounding box (scaled), or None.

    ``meshes`` (per geometry, the drawn parts or None) gives the box of the
    drawn vertices (a glTF turned +Z up), else Pinocchio's box is used.
    """
    signs = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], dtype=float)
    out = []
    for i, g in enumerate(geom.geometryObjects):
        parts = meshes[i] if meshes is not None else None
        try:
            if parts:  # the file's vertices: the URDF's mesh scale still to apply
                points = np.concatenate([p.vertices for p in parts]).astype(float)
                lo, hi = points.min(axis=0), points.max(axis=0)
                scale = np.asarray(g.meshScale, dtype=float).ravel()
            else:  # Pinocchio's mesh, loaded with the scale applied already
                g.geometry.computeLocalAABB()
                lo = np.asarray(g.geometry.aabb_local.min_, dtype=float)
                hi = np.asarray(g.geometry.aabb_local.max_, dtype=float)
                scale = np.ones(3)
            corners = (lo + signs * (hi - lo)) * scale
            out.append(corners if np.isfinite(corners).all() else None)
        except Exception:  # a geometry type without a bounding box: its origin only
            out.append(None)
    return out


def frame_placements(full, geom, to_full, q_frames: np.ndarray, meshes=None):
    """The world placement of every geometry object at every frame.

    Args:
        full: the full model; ``geom`` its visual GeometryModel.
        geom: the visual GeometryModel.
        to_full: the reduced-to-full configuration map of :func:`to_full_q`.
        q_frames: the arm's joint positions at each frame ``(F, nv)``.
        meshes: per geometry object, its drawn parts or None (their boxes
            bound the scene instead of Pinocchio's).

    Returns:
        ``(placements, joint_points, box_points)``: per frame, the list of
        ``pin.SE3`` per geometry object; the joint origins of every frame
        ``(M, 3)`` [m]; the bounding-box corners (or origins) of the
        geometry at up to 12 frames ``(P, 3)`` [m], for the camera.
    """
    data, gdata = full.createData(), geom.createData()
    boxes = _local_boxes(geom, meshes)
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


def check_tool_frame(arm, full, to_full, q: np.ndarray) -> None:
    """Check that the full model puts the tool frame where the simulated arm has it.

    Raises:
        RobotFileError: the tool frames are more than 1 µm apart (the URDF
            changed since the simulation).
    """
    if not full.existFrame(arm.tool_frame):
        return
    data = full.createData()
    pin.framesForwardKinematics(full, data, to_full(q))
    off = np.linalg.norm(data.oMf[tool_frame_id(full, arm.tool_frame)].translation - arm.tool_position(q))
    if off > 1e-6:
        raise RobotFileError(f"{str(arm.urdf_path)!r} no longer matches the simulated arm "
                             f"(tool frame {off * 1e3:.3g} mm apart); re-simulate")



# The directions the camera looks from (world frame, towards the scene's centre):
# iso from the front right and above; front from -y (the x-z plane face on:
# x to the right, z up); side from +x (y to the right); top from +z (x to the
# right, y up), tilted a little so that the orbit controls keep z as "up".
VIEWS = {"iso": (1.0, -0.7, 0.6), "front": (0.0, -1.0, 0.15), "side": (1.0, 0.0, 0.15),
         "top": (0.0, -0.05, 1.0)}


def scene_camera(extent_points: np.ndarray, view: str = "iso"):
    """Orbit centre and camera offset (world frame) that frame the scene.

    ``extent_points`` bound the scene (drawn geometry box corners, paths).
    The camera looks from the direction :data:`VIEWS` gives ``view``; the
    distance puts every corner of the box of ``extent_points`` inside
    :data:`FIT_SHARE` of the view, in perspective (a near corner looks
    larger), whatever the arm's size, so the whole arm, its base and the
    path are in view. The orbit centre is raised so that the
    box's centre shows :data:`VIEW_DROP` of the half-height below the
    middle of the view, clear of the legend (top left).

    Returns:
        ``(center, offset)``, each ``(3,)`` [m]: the camera is at
        ``center + offset`` and looks at ``center``.

    Raises:
        ParameterError: ``view`` is not one of :data:`VIEWS`.
    """
    from pinvsc.errors import ParameterError

    if view not in VIEWS:
        raise ParameterError(f"view={view!r} is not valid; valid: {', '.join(map(repr, VIEWS))}")
    lo, hi = extent_points.min(axis=0), extent_points.max(axis=0)
    center = 0.5 * (lo + hi)
    diag = max(float(np.linalg.norm(hi - lo)), 0.05)
    direction = np.array(VIEWS[view], dtype=float)
    direction /= np.linalg.norm(direction)
    half_height = math.tan(math.radians(CAMERA_FOV_DEG) / 2)  # at unit distance
    up = np.array([0, 0, 1.0]) - direction[2] * direction  # the view's up direction
    up = up / np.linalg.norm(up)
    right = np.cross(direction, up)
    # Every corner of the box inside the view, in perspective: a corner nearer the camera by
    # `depth` looks larger, so the distance is fitted corner by corner (FIT_SHARE of the half
    # height, the rest leaves room for VIEW_DROP and a margin), not by the diagonal alone.
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - center
    depth, vert, horiz = corners @ direction, np.abs(corners @ up), np.abs(corners @ right)
    reach = np.maximum(vert / FIT_SHARE, horiz / (FIT_SHARE * MIN_ASPECT)) / half_height
    dist = max(float(np.max(reach + depth)), 0.5 * diag / half_height)
    return center + VIEW_DROP * half_height * dist * up, dist * direction


def _nice_step(x: float) -> float:
    """The largest of 1, 2 or 5 x 10^k that is <= ``x`` (> 0)."""
    k = math.floor(math.log10(x))
    return max(m * 10.0 ** k for m in (1, 2, 5) if m * 10.0 ** k <= x * (1 + 1e-9))


def floor_grid(full, extent_points: np.ndarray, center: np.ndarray, offset: np.ndarray):
    """The floor grid under the arm: ``(origin, half, cell)`` [m].

    The grid lies at the scene's lowest point (the bottom of the base for an
    arm on a table), x-y centred on the arm's base (the origin of its first
    joint). Its cells are 1, 2 or 5 x 10^k m, about a quarter of the arm's
    horizontal reach; it spans that reach +20 %, but no part of it lies
    behind the camera (WebGL software renderers drop whole lines that cross
    the camera plane).

    Args:
        full: the full model (its first joint is the base).
        extent_points: the points that bound the scene ``(P, 3)`` [m].
        center: the orbit centre; ``offset`` the camera's offset from it.
        offset: the camera offset of :func:`scene_camera` [m].

    Returns:
        The grid's centre ``(3,)``, half its side and its cell size [m].
    """
    roots = [j for j in range(1, full.njoints) if full.parents[j] == 0]
    base = full.jointPlacements[roots[0]].translation if roots else np.zeros(3)
    origin = np.array([base[0], base[1], extent_points[:, 2].min()])
    reach = max(float(np.linalg.norm(extent_points[:, :2] - origin[:2], axis=1).max()), 0.05)
    cell = _nice_step(reach / 4)
    half = cell * math.ceil(1.2 * reach / cell)
    dist = float(np.linalg.norm(offset))
    view = -offset / dist  # camera -> orbit centre
    depth = (origin - (center + offset)) @ view  # of the grid's centre
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        slope = sx * view[0] + sy * view[1]  # depth change per metre of half side
        if slope < 0:
            half = min(half, (depth - 0.1 * dist) / -slope)
    half = max(cell * math.floor(half / cell + 1e-9), cell)
    return origin, half, cell

