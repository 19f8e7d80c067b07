"""What the animation draws: the arm's visual geometry, the paths, the frames.

The arm's visual geometry (loaded and placed by
:mod:`pinvsc.viz.animate.geometry`, turned into Meshcat objects by
:mod:`pinvsc.viz.animate.meshes`) goes into a Meshcat viewer whose window is a
:class:`~pinvsc.viz.animate.recorder.SceneRecorder` (no server is started).
The scene also holds the reference tool path and the actual tool-tip path
as tubes (:mod:`pinvsc.viz.animate.tubes`), a marker sphere on each, the
tool frame's axes and the reference's (:mod:`pinvsc.viz.animate.triads`),
a floor grid under the arm, the camera placement and one animation keyframe
per playback frame.
:func:`build_scene` returns the recorded commands for
:mod:`pinvsc.viz.animate.page` to embed.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from pinvsc.errors import ParameterError
from pinvsc.viz.animate.geometry import scene_camera, check_tool_frame, floor_grid, frame_placements, to_full_q, visual_scene
from pinvsc.viz.animate.meshes import load_arm, visual_meshes
from pinvsc.viz.animate.mesh_files import FACE_BUDGET
from pinvsc.viz.animate.recorder import SceneRecorder
from pinvsc.viz.animate.triads import (REF_TRIAD, TOOL_TRIAD, draw_triad, reference_poses, reference_rotations,
                                       tool_poses, triad_length)
from pinvsc.viz.animate.tubes import tube

# Colours of the two paths (0xRRGGBB); the legend swatches use the same.
REF_COLOR = 0x202020
TOOL_COLOR = 0xE41A1C
# Most points per drawn path (the 1 ms records are thinned uniformly).
MAX_PATH_POINTS = 1500
# Most animation frames per file: a guard against runaway fps / speed
# combinations (50 000 frames are 28 minutes of playback at 30 fps).
MAX_FRAMES = 50_000


def import_meshcat() -> None:
    """Import the Meshcat and Pinocchio viewer modules the scene needs.

    They are imported once here with the warning below silenced; the
    imports inside the functions of this package are then cache hits.
    """
    with warnings.catch_warnings():
        # meshcat.visualizer imports its zmq server module (never started
        # here), which imports the deprecated zmq.eventloop.ioloop.
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat  # noqa: F401
        import meshcat.geometry  # noqa: F401
        from meshcat.animation import Animation  # noqa: F401
        from pinocchio.visualize import MeshcatVisualizer  # noqa: F401


# ------------------------------------------------------------------ the run
@dataclass(frozen=True)
class Run:
    """One run of a result, up to its first non-finite joint record.

    Attributes:
        t: record times ``(N,)`` [s].
        q: joint positions ``(N, nv)`` [rad or m].
        x_ref: reference tool positions ``(N, 3)`` [m].
        x_shown: the drawn tool path ``x_ref + magnify * (actual - x_ref)``
            ``(N, 3)`` [m].
        ew_max_mm: the largest true tool-tip error [mm].
    """

    t: np.ndarray
    q: np.ndarray
    x_ref: np.ndarray
    x_shown: np.ndarray
    ew_max_mm: float


@dataclass(frozen=True)
class Frames:
    """The run sampled at the animation's frame instants.

    Attributes:
        t0: simulated time of the first frame [s].
        t_end: simulated time of the last frame [s].
        key_t: keyframe times in frames (Meshcat's clip unit), ``(F,)``.
        q: joint positions at each frame ``(F, nv)``.
        ref: reference marker positions ``(F, 3)`` [m].
        shown: drawn tool marker positions ``(F, 3)`` [m].
        sim_t: simulated time of each frame ``(F,)`` [s].
    """

    t0: float
    t_end: float
    key_t: np.ndarray
    q: np.ndarray
    ref: np.ndarray
    shown: np.ndarray
    sim_t: np.ndarray


@dataclass(frozen=True)
class Scene:
    """The recorded scene and what the page says about it.

    Attributes:
        commands: the Meshcat commands as msgpack blobs, animation last.
        root: the arm's node name under ``/meshcat``.
        nodes: the viewer node of each visual geometry object.
        frames: the sampled run (instants, joints, markers).
        ew_max_mm: the largest true tool-tip error of the run [mm].
        decimated: the visuals decimated for display, each
            ``{"visual", "file", "faces", "drawn"}``.
        view: the camera's view (:data:`~pinvsc.viz.animate.geometry.VIEWS`).
        triads: the animated triad nodes, ``{"tool": node, "reference": node
            or None (orientation "free")}``, and their ``"length_m"``.
        stand_ins: per link drawn without its visual meshes (missing, or Git
            LFS pointers), ``{"link", "files", "drawn"}``
            (:mod:`~pinvsc.viz.animate.stand_ins`).
    """

    commands: list[bytes]
    root: str
    nodes: list[str]
    frames: Frames
    ew_max_mm: float
    decimated: list
    view: str
    triads: dict
    stand_ins: list


def _run(res, k: int, magnify: float) -> Run:
    """Run ``k`` of ``res`` with exact forward-kinematics tool paths.

    Args:
        res: a :class:`pinvsc.SimResult`.
        k: the run of the batch (checked).
        magnify: the drawn deviation factor of the actual path (checked).

    Returns:
        The run, cut at its first non-finite joint record.

    Raises:
        ParameterError: the run has no finite joint record.
    """
    t = np.asarray(res.t, dtype=float)
    q = np.asarray(res.traces["q"][k], dtype=float)
    x_ref = np.asarray(res.tool_ref, dtype=float)
    finite = np.isfinite(q).all(axis=1)
    last = len(t) if finite.all() else int(np.argmin(finite))
    if last < 1:
        raise ParameterError(f"run k={k} has no finite joint record to animate")
    t, q, x_ref = t[:last], q[:last], x_ref[:last]
    x_tool = res.arm.tool_position(q)
    x_shown = x_ref + magnify * (x_tool - x_ref)
    ew_max_mm = float(np.linalg.norm(x_tool - x_ref, axis=1).max() * 1e3)
    return Run(t, q, x_ref, x_shown, ew_max_mm)


def _interp(sim_t: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each column of ``values`` (sampled at ``t``) linearly interpolated at ``sim_t``."""
    return np.stack([np.interp(sim_t, t, values[:, j]) for j in range(values.shape[1])], axis=1)


def _frames(run: Run, fps: float, speed: float) -> Frames:
    """Sample ``run`` at the frame instants: frame i shows ``t0 + i * speed / fps``.

    Args:
        run: the run to sample.
        fps: animation frames per second of playback.
        speed: simulated seconds per second of playback.

    Returns:
        The frames, the final instant ``t_end`` included.

    Raises:
        ParameterError: more than :data:`MAX_FRAMES` frames.
    """
    t = run.t
    t0, t_end = float(t[0]), float(t[-1])
    n_frames = (t_end - t0) * fps / speed + 2
    if n_frames > MAX_FRAMES:
        raise ParameterError(
            f"fps={fps:g} and speed={speed:g} give {n_frames:.0f} frames for {t_end - t0:.3g} s "
            f"simulated; at most {MAX_FRAMES} are written: lower fps or raise speed "
            f"(fps / speed <= {MAX_FRAMES / max(t_end - t0, 1e-9):.4g})")
    sim_t = np.arange(0.0, t_end - t0 + 1e-12, speed / fps) + t0
    if t_end - sim_t[-1] > 1e-9:
        sim_t = np.append(sim_t, t_end)
    key_t = (sim_t - t0) * fps / speed  # keyframe times in frames (meshcat's clip unit)
    return Frames(t0, t_end, key_t, _interp(sim_t, t, run.q),
                  _interp(sim_t, t, run.x_ref), _interp(sim_t, t, run.x_shown), sim_t)


# -------------------------------------------------------- drawing the scene
def _at(p) -> np.ndarray:
    """The 4x4 translation to the point ``p``."""
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _draw_paths(vis, run: Run, frames: Frames, radius: float) -> None:
    """The two path tubes and their marker spheres, at the first frame.

    Args:
        vis: the ``meshcat.Visualizer``.
        run: the run (reference and drawn tool paths).
        frames: the sampled run (first marker positions).
        radius: the reference tube's radius [m]; the rest scale with it.
    """
    import meshcat.geometry as mg

    paths = {
        "paths/reference": (tube(run.x_ref, radius, MAX_PATH_POINTS), mg.MeshLambertMaterial(
            color=REF_COLOR, opacity=0.45, transparent=True)),
        "paths/tool": (tube(run.x_shown, 0.45 * radius, MAX_PATH_POINTS), mg.MeshLambertMaterial(color=TOOL_COLOR)),
        "markers/reference": (mg.Sphere(2.2 * radius), mg.MeshLambertMaterial(
            color=REF_COLOR, opacity=0.6, transparent=True)),
        "markers/tool": (mg.Sphere(1.6 * radius), mg.MeshLambertMaterial(color=TOOL_COLOR)),
    }
    for name, (shape, material) in paths.items():
        vis[name].set_object(shape, material)
    vis["markers/reference"].set_transform(_at(frames.ref[0]))
    vis["markers/tool"].set_transform(_at(frames.shown[0]))


def _draw_triads(vis, res, frames: Frames, extent_points: np.ndarray, radius: float):
    """The tool frame's triad and, unless the orientation is free, the reference's
    (:mod:`~pinvsc.viz.animate.triads`), at the first frame.

    Returns:
        ``(poses, triads)``: each triad node's pose per frame ``(F, 4, 4)``,
        and :attr:`Scene.triads`.
    """
    length = triad_length(extent_points)
    draw_triad(vis, TOOL_TRIAD, length, 0.6 * radius)
    poses = {TOOL_TRIAD: tool_poses(res.arm, frames.q)}
    rotations = reference_rotations(res, frames.sim_t)
    if rotations is not None:
        draw_triad(vis, REF_TRIAD, length, 1.5 * radius, opacity=0.3)
        poses[REF_TRIAD] = reference_poses(frames.ref, rotations)
    for node, T in poses.items():
        vis[node].set_transform(T[0])
    return poses, {"tool": f"/meshcat/{TOOL_TRIAD}", "reference": f"/meshcat/{REF_TRIAD}" if rotations is not None
                   else None, "length_m": length}


def _draw_floor(vis, origin: np.ndarray, half: float, cell: float) -> None:
    """Meshcat's grid replaced by one under the arm (:func:`~pinvsc.viz.animate.geometry.floor_grid`).

    Lines every ``cell`` over a square of side ``2 * half`` centred on
    ``origin``, the two through the centre darker.
    """
    import meshcat.geometry as mg

    n = int(round(half / cell))
    ticks = np.arange(-n, n + 1) * cell
    along = np.tile([-half, half], len(ticks))
    across = np.repeat(ticks, 2)
    xy = np.concatenate([np.stack([across, along]), np.stack([along, across])], axis=1)
    points = np.vstack([xy + origin[:2, None], np.full(xy.shape[1], origin[2])]).astype(np.float32)
    grey = np.where(np.concatenate([across, across]) == 0, 0.27, 0.53).astype(np.float32)
    vis["/Grid"].set_object(mg.LineSegments(mg.PointsGeometry(points, color=np.tile(grey, (3, 1))),
                                            mg.LineBasicMaterial(vertexColors=True)))


def _aim_camera(vis, center: np.ndarray, offset: np.ndarray, axes: float) -> None:
    """Put the scene's ``center`` at the orbit centre and the camera at ``offset``.

    Meshcat's orbit controls turn about the world origin (moving
    /Cameras/default moves the camera, not the point it looks at), so the
    scene is shifted to put its centre there: the robot, the paths, grid
    and axes together (a translation; the arm's orientation is kept). The
    camera sits at ``offset`` in its y-up frame: world (x, y, z) is
    camera-frame (x, z, -y). Meshcat's world axes (0.5 m) are scaled to
    ``axes`` [m].
    """
    for node in ("/meshcat", "/Grid"):
        vis[node].set_transform(_at(-center))
    vis["/Axes"].set_transform(_at(-center) @ np.diag([axes / 0.5] * 3 + [1.0]))
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])])


def _animate(vis, nodes: list[str], placements: list, frames: Frames, fps: float, loop: bool,
             poses: dict[str, np.ndarray]) -> None:
    """One keyframe per frame for every geometry object, both markers and the triads.

    Args:
        vis: the ``meshcat.Visualizer``.
        nodes: the viewer node of each geometry object.
        placements: per frame, the ``pin.SE3`` of each geometry object.
        frames: the sampled run (keyframe times, marker positions).
        fps: the clip's frame rate [frames per second of playback].
        loop: repeat endlessly instead of once.
        poses: more nodes to move (the triads), each with its pose per frame ``(F, 4, 4)``.
    """
    from meshcat.animation import Animation

    anim = Animation(default_framerate=fps)
    for i, f in enumerate(frames.key_t):
        frame = anim.at_frame(vis, float(f))
        for node, M in zip(nodes, placements[i]):
            frame[node].set_transform(M.homogeneous)  # no scale: position + quaternion tracks
        frame["markers/reference"].set_transform(_at(frames.ref[i]))
        frame["markers/tool"].set_transform(_at(frames.shown[i]))
        for node, T in poses.items():
            frame[node].set_transform(T[i])
    vis.set_animation(anim, play=True, repetitions=math.inf if loop else 1)


def build_scene(res, k: int, fps: float, speed: float, magnify: float, loop: bool,
                view: str = "iso", face_budget: int = FACE_BUDGET) -> Scene:
    """Record the Meshcat scene of run ``k`` of ``res``, without a server.

    Args:
        res: a :class:`pinvsc.SimResult`.
        k: the run of the batch (checked by the caller).
        fps: animation frames per second of playback (checked).
        speed: simulated seconds per second of playback (checked).
        magnify: the drawn deviation factor of the actual path (checked).
        loop: replay the animation endlessly instead of once.
        view: the camera's view, ``"iso"``, ``"front"``, ``"side"`` or ``"top"``.
        face_budget: most triangles drawn per mesh file (bigger ones are decimated).

    Returns:
        The recorded scene.

    Raises:
        ParameterError: no finite joint record, or too many frames.
        RobotFileError: the arm's URDF or meshes can no longer be loaded, or
            no longer match the simulated arm.
    """
    import meshcat

    arm = res.arm
    run = _run(res, k, magnify)
    frames = _frames(run, fps, speed)
    full, geom, stand_ins = visual_scene(arm)
    to_full = to_full_q(arm, full)
    meshes, decimated = visual_meshes(geom, face_budget)  # the drawn triangles, also for the camera
    placements, _, box_points = frame_placements(full, geom, to_full, frames.q, meshes)
    check_tool_frame(arm, full, to_full, frames.q[0])  # the full model must agree with the simulated one

    paths_xyz = np.concatenate([run.x_ref, run.x_shown])
    center, offset = scene_camera(np.concatenate([box_points, paths_xyz]), view)
    radius = max(2e-4, 0.0035 * float(np.linalg.norm(offset)))

    recorder = SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    root = arm.model.name or "robot"
    nodes = load_arm(vis, full, geom, root, placements[0], meshes)
    _draw_paths(vis, run, frames, radius)
    poses, triads = _draw_triads(vis, res, frames, np.concatenate([box_points, paths_xyz]), radius)
    origin, half, cell = floor_grid(full, np.concatenate([box_points, paths_xyz]), center, offset)
    _draw_floor(vis, origin, half, cell)
    _aim_camera(vis, center, offset, axes=2 * cell)
    _animate(vis, nodes, placements, frames, fps, loop, poses)
    return Scene(recorder.commands(), root, nodes, frames, run.ew_max_mm, decimated, view, triads, stand_ins)
