"""A simulation result as a static Meshcat HTML animation.

:func:`export_html` writes one self-contained ``.html`` file (the Meshcat
viewer's JavaScript inline, every mesh and keyframe embedded) that any
browser opens from disk, offline, without a server: the arm's visual
geometry follows the recorded joint trajectory of one run, with the
reference tool path and the actual tool-tip path drawn in the scene.

No Meshcat server is started. :class:`meshcat.Visualizer` talks to a
"window"; here the window is :class:`_SceneRecorder`, which keeps the
scene tree exactly as Meshcat's zmq server would (``set_object`` /
``set_transform`` / ``set_property`` / ``delete`` / ``set_animation``) and
writes it out as the HTML the server's ``static_html()`` produces, except
that the commands are decoded synchronously and in order (no ``fetch`` of
data URLs) and the animation is replayed last, after the objects it moves.
Pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer` loads the
geometry (primitives, STL/OBJ/DAE meshes, URDF colours) into that viewer.
"""

from __future__ import annotations

import base64
import html as _html
import json
import math
import numbers
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import ParameterError, RobotFileError

__all__ = ["export_html"]

# Colours of the two paths (0xRRGGBB); the legend swatches use the same.
REF_COLOR = 0x202020
TOOL_COLOR = 0xE41A1C
# Most points per drawn path (the 1 ms records are thinned uniformly).
MAX_PATH_POINTS = 1500
# Most animation frames per file: a guard against runaway fps / speed
# combinations (50 000 frames are 28 minutes of playback at 30 fps).
MAX_FRAMES = 50_000
# Vertical field of view of Meshcat's default camera [deg].
CAMERA_FOV_DEG = 75.0


# --------------------------------------------------------------------- scene
class _SceneRecorder:
    """A server-less stand-in for ``meshcat.visualizer.ViewerWindow``.

    ``meshcat.Visualizer(window=_SceneRecorder())`` sends every command here;
    the recorder keeps Meshcat's scene tree (the same bookkeeping as
    ``meshcat.servers.zmqserver.ZMQWebSocketBridge``) and turns it into the
    msgpack command blobs a viewer replays.
    """

    web_url = None

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self._new_tree = SceneTree
        self.tree = SceneTree()
        self.animation: bytes | None = None

    @staticmethod
    def _pack(data: dict) -> bytes:
        import umsgpack

        return umsgpack.packb(data)

    def send(self, command) -> None:
        from meshcat.servers.tree import find_node

        data = command.lower()
        cmd = data["type"]
        path = [p for p in data.get("path", "").split("/") if p]
        if cmd == "set_animation":
            self.animation = self._pack(data)
        elif cmd == "set_object":
            node = find_node(self.tree, path)
            node.object = self._pack(data)
            node.properties = []
        elif cmd == "set_transform":
            find_node(self.tree, path).transform = self._pack(data)
        elif cmd == "set_property":
            find_node(self.tree, path).properties.append(self._pack(data))
        elif cmd == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = self._new_tree()
        else:  # capture_image and the like need a live browser
            raise NotImplementedError(f"meshcat command {cmd!r} has no meaning in a static file")

    def commands(self) -> list[bytes]:
        """The scene as msgpack blobs, parents before children, animation last."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def close(self) -> None:
        pass


def _meshcat_js() -> str:
    import meshcat

    js = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    try:
        text = js.read_text(encoding="utf-8")
    except OSError as exc:
        raise RobotFileError(f"the Meshcat viewer script {str(js)!r} cannot be read: {exc}") from None
    # Inline in <script>: a literal "</script" would end the element early.
    return text.replace("</script", "<\\/script")


def _json_in_html(obj) -> str:
    return json.dumps(obj).replace("</", "<\\/")


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
  body {{ margin: 0; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
  #pinvsc-legend {{
    position: absolute; left: 10px; top: 10px; padding: 6px 10px;
    background: rgba(255, 255, 255, 0.85); border-radius: 4px; pointer-events: none;
    font: 13px/1.45 sans-serif; color: #222;
  }}
  #pinvsc-legend .swatch {{ display: inline-block; width: 22px; height: 4px;
    vertical-align: middle; margin-right: 6px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="pinvsc-legend">
  <b>{title}</b><br>
  {legend}
</div>
<script>
{meshcat_js}
</script>
<script type="application/json" id="pinvsc-animation">{meta}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var pinvscCommands = [
{commands}
];
(function () {{
  function bytes(b64) {{
    var bin = atob(b64), out = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }}
  for (var i = 0; i < pinvscCommands.length; i++) {{
    viewer.handle_command_bytearray(bytes(pinvscCommands[i]));
  }}
}})();
</script>
</body>
</html>
"""


def _page(title: str, legend_lines: list[str], meta: dict, commands: list[bytes]) -> str:
    blobs = ",\n".join('"' + base64.b64encode(c).decode("ascii") + '"' for c in commands)
    return _PAGE.format(
        title=_html.escape(title),
        legend="<br>\n  ".join(legend_lines),
        meshcat_js=_meshcat_js(),
        meta=_json_in_html(meta),
        commands=blobs,
    )


# ------------------------------------------------------------------ geometry
def _visual_model(arm):
    """The FULL model of the arm's URDF and its visual GeometryModel.

    Locked joints stay in this model; :func:`_to_full_q` puts them at their
    locked positions, which places the geometry exactly as the reduced model
    the arm simulates with.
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
    """A function mapping the arm's (reduced) configuration to the full model's."""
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


def _tube(points: np.ndarray, radius: float, sides: int = 8):
    """A closed-ring tube mesh (vertices, faces) along a polyline ``(N, 3)``."""
    import meshcat.geometry as mg

    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9
    p = points[keep]
    if len(p) < 2:
        return mg.Sphere(radius)
    tangent = np.gradient(p, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    # Ring frames by parallel transport of a first normal along the path.
    seed = np.eye(3)[np.argmin(np.abs(tangent[0]))]
    normal = np.cross(tangent[0], seed)
    normal /= np.linalg.norm(normal)
    normals = np.empty_like(p)
    for i, t in enumerate(tangent):
        normal = normal - (normal @ t) * t
        nn = np.linalg.norm(normal)
        if nn < 1e-9:  # a cusp: pick a fresh normal
            normal = np.cross(t, np.eye(3)[np.argmin(np.abs(t))])
            nn = np.linalg.norm(normal)
        normal = normal / nn
        normals[i] = normal
    binormals = np.cross(tangent, normals)
    ang = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.cos(ang)[None, :, None] * normals[:, None] + np.sin(ang)[None, :, None] * binormals[:, None]
    verts = (p[:, None] + radius * ring).reshape(-1, 3)
    i = np.arange(len(p) - 1)[:, None] * sides
    j = np.arange(sides)[None, :]
    a, b = i + j, i + (j + 1) % sides
    c, d = a + sides, b + sides
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3),
                            np.stack([a, d, c], -1).reshape(-1, 3)])
    return mg.TriangularMeshGeometry(verts, faces)


def _thin(points: np.ndarray, most: int = MAX_PATH_POINTS) -> np.ndarray:
    if len(points) <= most:
        return points
    idx = np.unique(np.linspace(0, len(points) - 1, most).round().astype(int))
    return points[idx]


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


def _camera(extent_points: np.ndarray, motion_points: np.ndarray):
    """Orbit centre and camera offset (world frame) that frame the scene.

    ``extent_points`` bound the scene (geometry box corners, paths);
    ``motion_points`` (joint origins, paths) decide the view direction: a
    planar motion is seen face on, along the normal of its plane.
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


# ---------------------------------------------------------------- validation
def _check_args(res, k, fps, speed, magnify):
    from .results import SimResult

    if not isinstance(res, SimResult):
        raise ParameterError(f"res must be a pinvsc.SimResult (from pinvsc.simulate), got {type(res).__name__}")
    K = res.K
    if isinstance(k, bool) or not isinstance(k, numbers.Integral) or not 0 <= int(k) < K:
        raise ParameterError(f"k={k!r} is not a run of this result; valid: an integer 0 <= k <= {K - 1}")

    def positive(name, value, upper=None):
        ok = (isinstance(value, numbers.Real) and not isinstance(value, bool)
              and math.isfinite(float(value)) and float(value) > 0
              and (upper is None or float(value) <= upper))
        if not ok:
            rng = f"0 < {name} <= {upper:g}" if upper is not None else "a finite number > 0"
            raise ParameterError(f"{name}={value!r} is not valid; valid range: {rng}")
        return float(value)

    return int(k), positive("fps", fps, 1000.0), positive("speed", speed), positive("magnify", magnify)


def _controller_label(desc: dict) -> str:
    def fmt(v):
        a = np.atleast_1d(np.asarray(v, dtype=float))
        if np.all(a == a[0]):
            return f"{a[0]:.4g}"
        return "[" + ", ".join(f"{x:.4g}" for x in a) + "]"

    names = {"lam": "&lambda;", "gamma": "&gamma;", "k_sigma": "K<sub>&sigma;</sub>",
             "delta": "&delta;", "kp": "K<sub>p</sub>", "kd": "K<sub>d</sub>"}
    kind = desc.get("type", "controller")
    head = f"{kind} {desc['switch']}" if "switch" in desc else kind
    gains = [f"{names.get(n, _html.escape(n))} = {fmt(v)}" for n, v in desc.items()
             if n not in ("type", "switch")]
    return _html.escape(head) + (": " + ", ".join(gains) if gains else "")


# ----------------------------------------------------------------------- api
def export_html(res, path, k: int = 0, fps: float = 30.0, speed: float = 1.0,
                magnify: float = 1.0, loop: bool = False) -> Path:
    """Write run ``k`` of ``res`` as a static, offline Meshcat HTML animation.

    The arm's visual geometry (from ``res.arm.urdf_path``; locked joints at
    their locked positions) follows the recorded joints ``res.traces["q"][k]``,
    sampled at ``fps`` frames per second of playback (joint angles linearly
    interpolated between the 1 ms records). The scene also holds the reference
    tool path (dark, wide, translucent) and the actual tool-tip path (red,
    narrow), each with a marker sphere moving along it.

    Args:
        res: a :class:`pinvsc.SimResult`.
        path: the ``.html`` file to write (written atomically: a temporary
            file in the same folder, then renamed).
        k: the run of the batch, ``0 <= k < res.K``.
        fps: animation frames per second of playback, ``0 < fps <= 1000``.
        speed: playback speed, simulated seconds per second (1 = real time,
            0.1 = ten times slower), > 0.
        magnify: draw the actual path as ``ref + magnify * (actual - ref)``
            (the tool-tip error is sub-millimetre: ``magnify=100`` makes it
            visible); 1 draws the true path. The arm itself is never
            magnified. > 0.
        loop: replay the animation endlessly instead of once.

    Returns:
        The path written.

    Raises:
        ParameterError: ``res``, ``k``, ``fps``, ``speed`` or ``magnify`` out
            of range, or ``path`` cannot be written.
        RobotFileError: the arm's URDF or meshes can no longer be loaded.
    """
    with warnings.catch_warnings():
        # meshcat.visualizer imports its zmq server module (never started
        # here), which imports the deprecated zmq.eventloop.ioloop.
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.geometry as mg
        from meshcat.animation import Animation
        from pinocchio.visualize import MeshcatVisualizer

    k, fps, speed, magnify = _check_args(res, k, fps, speed, magnify)
    path = Path(path)
    if path.is_dir():
        raise ParameterError(f"path={str(path)!r} is a directory; give the .html file to write")
    arm = res.arm

    # ---- the run: joint trajectory, tool paths (exact forward kinematics)
    t = np.asarray(res.t, dtype=float)
    q = np.asarray(res.traces["q"][k], dtype=float)
    x_ref = np.asarray(res.tool_ref, dtype=float)
    finite = np.isfinite(q).all(axis=1)
    last = len(t) if finite.all() else int(np.argmin(finite))
    if last < 1:
        raise ParameterError(f"run k={k} has no finite joint record to animate")
    t, q, x_ref = t[:last], q[:last], x_ref[:last]
    x_tool = arm.tool_position(q)
    x_shown = x_ref + magnify * (x_tool - x_ref)
    ew_max_mm = float(np.linalg.norm(x_tool - x_ref, axis=1).max() * 1e3)

    # ---- animation instants: frame i shows simulated time t0 + i * speed / fps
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
    q_frames = np.stack([np.interp(sim_t, t, q[:, j]) for j in range(q.shape[1])], axis=1)
    ref_frames = np.stack([np.interp(sim_t, t, x_ref[:, j]) for j in range(3)], axis=1)
    shown_frames = np.stack([np.interp(sim_t, t, x_shown[:, j]) for j in range(3)], axis=1)

    # ---- geometry and its placements at every frame
    full, geom = _visual_model(arm)
    to_full = _to_full_q(arm, full)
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
    if full.existFrame(arm.tool_frame):  # the full model must agree with the simulated one
        pin.framesForwardKinematics(full, data, to_full(q_frames[0]))
        off = np.linalg.norm(data.oMf[full.getFrameId(arm.tool_frame)].translation
                             - arm.tool_position(q_frames[0]))
        if off > 1e-6:
            raise RobotFileError(f"{str(arm.urdf_path)!r} no longer matches the simulated arm "
                                 f"(tool frame {off * 1e3:.3g} mm apart); re-simulate")

    paths_xyz = np.concatenate([x_ref, x_shown])
    center, offset = _camera(np.concatenate([np.concatenate(box_points), paths_xyz]),
                             np.concatenate([np.array(joint_points), paths_xyz]))
    extent = float(np.linalg.norm(offset))
    radius = max(2e-4, 0.0035 * extent)

    # ---- the scene, recorded without a server
    recorder = _SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    root = arm.model.name or "robot"
    viz = MeshcatVisualizer(full, None, geom)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # e.g. "no get_image" notices
        viz.initViewer(viewer=vis)
        viz.loadViewerModel(rootNodeName=root)
    nodes = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in geom.geometryObjects]
    scales = [np.asarray(g.meshScale, dtype=float).ravel() for g in geom.geometryObjects]

    def homogeneous(M: pin.SE3, scale=None) -> np.ndarray:
        T = M.homogeneous.copy()
        if scale is not None:
            T[:3, :3] = T[:3, :3] * scale[None, :]
        return T

    for node, M, s in zip(nodes, placements[0], scales):  # the first frame, also the still pose
        vis[node].set_transform(homogeneous(M, s))

    paths = {
        "paths/reference": (_tube(_thin(x_ref), radius), mg.MeshLambertMaterial(
            color=REF_COLOR, opacity=0.45, transparent=True)),
        "paths/tool": (_tube(_thin(x_shown), 0.45 * radius), mg.MeshLambertMaterial(color=TOOL_COLOR)),
        "markers/reference": (mg.Sphere(2.2 * radius), mg.MeshLambertMaterial(
            color=REF_COLOR, opacity=0.6, transparent=True)),
        "markers/tool": (mg.Sphere(1.6 * radius), mg.MeshLambertMaterial(color=TOOL_COLOR)),
    }
    for name, (shape, material) in paths.items():
        vis[name].set_object(shape, material)

    def at(p):
        T = np.eye(4)
        T[:3, 3] = p
        return T

    vis["markers/reference"].set_transform(at(ref_frames[0]))
    vis["markers/tool"].set_transform(at(shown_frames[0]))

    # Camera: Meshcat's orbit controls turn about the world origin (moving
    # /Cameras/default moves the camera, not the point it looks at), so the
    # scene is shifted to put its centre there: the robot, the paths, grid
    # and axes together (a translation; the arm's orientation is kept). The
    # camera sits at ``offset`` in its y-up frame: world (x, y, z) is
    # camera-frame (x, z, -y).
    for node in ("/meshcat", "/Grid", "/Axes"):
        vis[node].set_transform(at(-center))
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])])

    anim = Animation(default_framerate=fps)
    for i, f in enumerate(key_t):
        frame = anim.at_frame(vis, float(f))
        for node, M in zip(nodes, placements[i]):
            frame[node].set_transform(M.homogeneous)  # no scale: position + quaternion tracks
        frame["markers/reference"].set_transform(at(ref_frames[i]))
        frame["markers/tool"].set_transform(at(shown_frames[i]))
    vis.set_animation(anim, play=True, repetitions=math.inf if loop else 1)

    # ---- the page
    desc = res.controller.select(k, arm.nv).describe() if res.K > 1 else res.controller.describe()
    horizon = t_end - t0
    title = f"pinvsc: {root}, run {k} of {res.K}"
    ref_css, tool_css = f"#{REF_COLOR:06x}", f"#{TOOL_COLOR:06x}"
    mag_text = "" if magnify == 1.0 else f", deviation from the reference &times;{magnify:g}"
    legend = [
        _controller_label(desc),
        f'<span class="swatch" style="background:{ref_css};opacity:0.6"></span>reference tool path',
        f'<span class="swatch" style="background:{tool_css}"></span>actual tool-tip path{mag_text}',
        f"e<sub>w,max</sub> = {ew_max_mm:.4g} mm; {horizon:.3g} s simulated, "
        f"played at {speed:g}&times; real time, {fps:g} fps",
    ]
    if bool(res.diverged[k]):
        legend.append(f"<b>run diverged at t = {float(res.diverged_at[k]):.4g} s</b>")
    meta = {
        "generator": "pinvsc.export_html", "robot": root, "run": k, "runs": res.K,
        "frames": int(len(key_t)), "fps": fps, "speed": speed, "magnify": magnify,
        "t_start": t0, "t_end": t_end, "duration_s": float(key_t[-1] / fps),
        "ew_max_mm": ew_max_mm, "controller": desc, "nodes": nodes, "loop": bool(loop),
        "diverged": bool(res.diverged[k]),
    }
    return _write_atomic(path, _page(title, legend, meta, recorder.commands()))


def _umask() -> int:
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


def _write_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder.

    Missing parent folders are created (as :mod:`pinvsc.io` does); the file
    gets the usual ``0666 & ~umask`` mode, not ``mkstemp``'s private 0600,
    since an animation is meant to be shared.
    """
    for folder in path.parents:
        if folder.exists():
            if not folder.is_dir():
                raise ParameterError(f"path={str(path)!r} cannot be written: {str(folder)!r} is a file, "
                                     "not a folder")
            break
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        tmp = Path(tmp_name)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise ParameterError(f"path={str(path)!r} cannot be written: {exc.strerror or exc}") from None
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise
    return path
