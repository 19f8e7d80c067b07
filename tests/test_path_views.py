"""Figures and animations of any tool path (issue 20, item 5).

A path that leaves its plane (a helix) is drawn on 3D axes, a plane one (a
circle, tilted or not) in its own plane with equal axes; the orientation
error e_r has its axis when the result carries it; the animation draws a
closed or back-and-forth path as a tube and the tool frame's axes as a
triad that follows the exact forward kinematics, with a translucent one at
the reference pose (none for orientation "free").
"""

from __future__ import annotations

import base64
import dataclasses
import json
import re
import shutil
import subprocess
import types
import warnings
from pathlib import Path as FilePath

import numpy as np
import pytest
import umsgpack

import pinvsc
from pinvsc.model.loading import example_robot
from pinvsc.paths.protocol import Path
from pinvsc.viz.animate import export_html
from pinvsc.viz.animate.tubes import tangents, tube
from pinvsc.viz.path_view import (PLANAR_TOLERANCE, is_planar, out_of_plane, path_plane,
                                  reference_extent)
from pinvsc.viz.plotting import ER_COLOR, auto_magnify, plot_comparison, plot_result
from browser_js import PIXELS_JS, REPORT_JS

CHROMIUM = FilePath("/usr/bin/chromium")
MOTOR = pinvsc.DCMotor(gear_ratio=100, rotor_inertia=2e-5, resistance=0.3, inductance=3e-4,
                       torque_constant=0.1, back_emf_constant=0.1, voltage_limit=48)
UR5_Q0 = np.array([0, -1.2, 1.5, -1.9, -1.57, 0.0])
FPS = 10.0


# -------------------------------------------------------------------- shapes
@dataclasses.dataclass(frozen=True, eq=False)
class HelixView(Path):
    """``turns`` turns of radius ``radius`` about +z from ``center``, rising ``rise`` [m]."""

    center: np.ndarray
    radius: float
    rise: float
    turns: float = 1.5

    def _angle(self, s):
        return 2 * np.pi * self.turns * np.asarray(s, dtype=float)

    def position(self, s):
        a = self._angle(s)
        return self.center + np.stack([self.radius * np.cos(a), self.radius * np.sin(a),
                                       self.rise * np.asarray(s, dtype=float)], axis=-1)

    def tangent(self, s):
        a, w = self._angle(s), 2 * np.pi * self.turns
        return np.stack([-self.radius * w * np.sin(a), self.radius * w * np.cos(a),
                         self.rise * np.ones_like(a)], axis=-1)

    @property
    def length(self) -> float:
        return float(np.hypot(2 * np.pi * self.turns * self.radius, self.rise))


@dataclasses.dataclass(frozen=True, eq=False)
class CircleView(Path):
    """A full circle about ``normal`` through ``center``, starting along ``u`` (square to ``normal``)."""

    center: np.ndarray
    radius: float
    normal: np.ndarray
    u: np.ndarray

    def _frame(self):
        n = np.asarray(self.normal, float) / np.linalg.norm(self.normal)
        return np.asarray(self.u, float), np.cross(n, self.u)

    def position(self, s):
        u, v = self._frame()
        a = 2 * np.pi * np.asarray(s, dtype=float)
        return self.center + self.radius * (np.cos(a)[..., None] * u + np.sin(a)[..., None] * v)

    def tangent(self, s):
        u, v = self._frame()
        a = 2 * np.pi * np.asarray(s, dtype=float)
        return 2 * np.pi * self.radius * (-np.sin(a)[..., None] * u + np.cos(a)[..., None] * v)

    @property
    def length(self) -> float:
        return 2 * np.pi * self.radius


def _tilted(deg: float):
    """A normal tilted ``deg`` from +z towards -y, and an in-plane start direction (+x)."""
    a = np.radians(deg)
    return np.array([0.0, -np.sin(a), np.cos(a)]), np.array([1.0, 0.0, 0.0])


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def ur5():
    urdf, pkg = example_robot("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # peak torque above a URDF effort limit
        return pinvsc.Robot.from_urdf(urdf, drives=MOTOR, package_dirs=pkg, tool_frame="tool0")


def _run(arm, path, duration=1.0, hold=0.1, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ref = pinvsc.path_reference(arm, path, duration, q0=UR5_Q0, hold=hold, **kwargs)
        return pinvsc.simulate(arm, ref, pinvsc.VSC(lam=20, gamma=6, k_sigma=0.01, delta=0.05),
                               check_limits=False)


@pytest.fixture(scope="module")
def helix_run(ur5):
    p0 = ur5.tool_position(UR5_Q0)
    return _run(ur5, HelixView(p0 - [0.04, 0.0, 0.0], 0.04, 0.03))


@pytest.fixture(scope="module")
def circle_run(ur5):
    n, u = _tilted(30.0)
    p0 = ur5.tool_position(UR5_Q0)
    return _run(ur5, CircleView(p0 - 0.04 * u, 0.04, n, u))


def _fk_er(res):
    """The true orientation error of each run [rad] ``(K, T)``: the angle of R_ref^T R (a held rotation)."""
    arm, R_ref = res.arm, res.reference.rotation
    out = []
    for q in res.traces["q"]:
        R = np.stack([arm.tool_pose(qk).rotation for qk in q])
        out.append(np.arccos(np.clip((np.einsum("ij,tij->t", R_ref, R) - 1) / 2, -1.0, 1.0)))
    return np.array(out)


# ------------------------------------------------------------- planarity
@pytest.mark.parametrize("ratio, planar", [(0.5 * PLANAR_TOLERANCE, True), (2 * PLANAR_TOLERANCE, False)])
def test_planarity_is_the_third_singular_value_against_the_first(ratio, planar):
    # Two whole turns of radius r rising h: RMS radial extent r / sqrt(2), RMS rise h / sqrt(12),
    # so s3 / s1 is about h / (r sqrt(6)) (8 % less: the rise correlates a little with sin(angle),
    # which tilts the best-fit plane).
    r = 0.04
    helix = HelixView(np.zeros(3), r, ratio * r * np.sqrt(6), turns=2.0)
    pts = helix.position(np.linspace(0, 1, 4001))
    assert out_of_plane(pts) == pytest.approx(ratio, rel=0.1)
    assert is_planar(pts) is planar
    still = np.concatenate([pts, np.repeat(pts[-1:], 8000, axis=0)])  # a long hold at the end
    assert out_of_plane(still) == out_of_plane(pts)  # weighs the path, not the wait


def test_path_plane_of_curves_is_their_plane_right_and_up():
    circle = CircleView(np.array([0.3, 0.1, 0.5]), 0.05, np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    pts = circle.position(np.linspace(0, 1, 400))
    origin, along, across = path_plane(pts)
    np.testing.assert_allclose(origin, pts[0])
    np.testing.assert_allclose(along, [1, 0, 0], atol=1e-12)  # an x-z circle: x to the right, z up
    np.testing.assert_allclose(across, [0, 0, 1], atol=1e-12)
    flat = CircleView(np.zeros(3), 0.05, np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
    _, along, across = path_plane(flat.position(np.linspace(0, 1, 400)))
    np.testing.assert_allclose(along, [1, 0, 0], atol=1e-12)  # horizontal: x to the right, y up
    np.testing.assert_allclose(across, [0, 1, 0], atol=1e-12)
    n, u = _tilted(30.0)
    _, along, across = path_plane(CircleView(np.zeros(3), 0.05, n, u).position(np.linspace(0, 1, 400)))
    assert abs(along @ n) < 1e-12 and abs(across @ n) < 1e-12 and abs(along @ across) < 1e-12
    # up is as near world z as the plane allows: the in-plane maximum of z is sqrt(1 - n_z^2) = sin 30 deg
    assert across[2] == pytest.approx(np.sqrt(1.0 - n[2] ** 2), abs=1e-9)


# ----------------------------------------------------------------- figures
def test_a_helix_is_drawn_in_3d_at_one_scale(helix_run):
    import matplotlib.pyplot as plt

    assert not is_planar(helix_run.tool_ref)
    fig = plot_result(helix_run)
    ax = fig.axes[0]
    assert ax.name == "3d" and "3D" in ax.get_title()
    ref_line = ax.get_lines()[0]
    x, y, z = ref_line.get_data_3d()
    np.testing.assert_allclose(np.stack([x, y, z], 1), (helix_run.tool_ref - helix_run.tool_ref[0]) * 1e3,
                               atol=1e-9)
    assert np.ptp(z) == pytest.approx(30.0, rel=1e-6)  # the 3 cm rise [mm]
    # one scale on the three axes: the box's sides are proportional to the axes' ranges
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    box = np.asarray(ax.get_box_aspect(), dtype=float)
    np.testing.assert_allclose(box / box.max(), spans / spans.max(), rtol=1e-9)
    assert [a.name for a in fig.axes[1:4]] == ["rectilinear"] * 3
    plt.close(fig)


def test_a_figure_passed_in_gets_the_panel_kind_the_path_needs(helix_run, circle_run):
    import matplotlib.pyplot as plt

    fig = plot_result(circle_run)
    plot_result(helix_run, fig=fig)  # a plane panel replaced by 3D axes in the same place
    kinds = sorted(a.name for a in fig.axes)
    assert kinds == ["3d"] + ["rectilinear"] * 4  # the three time panels and one e_r axis, not two
    assert [a.get_ylabel() for a in fig.axes].count("e_r [deg]") == 1
    (ax3,) = [a for a in fig.axes if a.name == "3d"]
    assert ax3.get_subplotspec().get_geometry()[2] == 0  # the top-left panel
    plot_result(circle_run, fig=fig)  # and back: a plane panel at the top left, the e_w panel in its place
    assert sorted(a.name for a in fig.axes) == ["rectilinear"] * 5
    (top_left,) = [a for a in fig.axes if a.get_subplotspec().get_geometry()[2] == 0]
    assert top_left.name == "rectilinear" and "in its plane" in top_left.get_title()
    assert [a.get_ylabel() for a in fig.axes].count("e_w [mm]") == 1
    plt.close(fig)


def test_a_tilted_circle_is_drawn_as_a_circle_in_its_plane(circle_run):
    import matplotlib.pyplot as plt

    assert is_planar(circle_run.tool_ref)
    fig = plot_result(circle_run)
    ax = fig.axes[0]
    assert ax.name == "rectilinear" and "in its plane" in ax.get_title()
    assert ax.get_aspect() == 1.0  # equal axes: a circle is round
    origin, along, across = path_plane(circle_run.tool_ref, circle_run.tool[0])
    n, _ = _tilted(30.0)
    assert abs(along @ n) < 1e-9 and abs(across @ n) < 1e-9  # the panel's axes span the circle's plane
    centre = (circle_run.reference.path.center - origin) * 1e3
    u, v = ax.get_lines()[0].get_data()
    radii = np.hypot(u - centre @ along, v - centre @ across)
    np.testing.assert_allclose(radii, 40.0, atol=1e-6)  # every reference point 40 mm from the centre
    assert np.ptp(u) == pytest.approx(80.0, abs=0.01) and np.ptp(v) == pytest.approx(80.0, abs=0.01)
    assert "normal world (" in ax.get_title()  # a tilted plane: its normal is no world axis
    plt.close(fig)


def test_the_orientation_error_has_its_axis(circle_run):
    import matplotlib.pyplot as plt

    res = circle_run
    er = res.er  # SimResult's expansion, against exact forward kinematics:
    np.testing.assert_allclose(er, _fk_er(res), rtol=0, atol=1e-9)
    assert 0 < er.max() < np.radians(5)
    fig = plot_result(res)
    (twin,) = [a for a in fig.axes if a.get_ylabel() == "e_r [deg]"]
    assert twin.get_position().bounds == pytest.approx(fig.axes[1].get_position().bounds)  # on the e_w panel
    (line,) = twin.get_lines()
    np.testing.assert_allclose(line.get_ydata(), np.degrees(er[0]))
    assert line.get_color() == ER_COLOR
    legend = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert "e_r (orientation)" in legend and "hold" in legend
    # the three time plots keep their places
    assert [a.get_ylabel() for a in fig.axes[1:4]] == ["e_w [mm]", "motor error [rad]", "U_a [V]"]
    both = plot_comparison({"a": res, "b": res})
    assert [a.get_ylabel() for a in both.axes][-1] == "e_r [deg]" and len(both.axes) == 4
    np.testing.assert_allclose(both.axes[3].get_lines()[0].get_ydata(), np.degrees(er[0]))
    plt.close("all")


def test_the_magnification_of_a_closed_path_uses_its_extent():
    circle = CircleView(np.zeros(3), 0.04, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    p0 = circle.position(0.0)
    ref = types.SimpleNamespace(start=p0, end=circle.position(1.0), path=circle)
    assert np.linalg.norm(ref.end - ref.start) < 1e-12  # its end points alone: no length
    assert reference_extent(ref) == pytest.approx(0.08, rel=1e-3)  # the diameter
    assert auto_magnify(ref, 1.0) == 5.0  # 8 mm wanted for 1 mm: x5
    line = pinvsc.paths.Line(np.zeros(3), np.array([0.0, 0.3, 0.4]))
    assert reference_extent(types.SimpleNamespace(start=line.start, end=line.end, path=line)) == \
        pytest.approx(0.5, rel=1e-12)


# --------------------------------------------------------------- animation
def _commands(text: str) -> list[dict]:
    m = re.search(r"var pinvscCommands = \[(.*?)\];", text, re.S)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'"([A-Za-z0-9+/=]+)"', m.group(1))]


def _meta(text: str) -> dict:
    return json.loads(re.search(r'id="pinvsc-animation">(.*?)</script>', text, re.S).group(1))


def _clips(cmds) -> dict:
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    return {a["path"]: a["clip"] for a in anim["animations"]}


def _track(clip, name) -> np.ndarray:
    (track,) = [t for t in clip["tracks"] if t["name"] == "." + name]
    return np.array([k["value"] for k in track["keys"]])


def _frames_q(res, n):
    sim_t = np.arange(n) / FPS
    return sim_t, np.stack([np.interp(sim_t, res.t, res.traces["q"][0, :, j]) for j in range(res.arm.nv)], 1)


def _quat_xyzw(R):
    import pinocchio as pin

    q = pin.Quaternion(np.asarray(R)).coeffs()  # x, y, z, w
    return np.asarray(q) * (1 if q[3] >= 0 else -1)


def _same_rotations(quats, rotations):
    for qa, R in zip(quats, rotations):
        qb = _quat_xyzw(R)
        assert min(np.abs(qa - qb).max(), np.abs(qa + qb).max()) < 1e-9


@pytest.fixture(scope="module")
def helix_page(helix_run, tmp_path_factory):
    out = export_html(helix_run, tmp_path_factory.mktemp("views") / "helix.html", fps=FPS, magnify=10)
    return out, out.read_text(encoding="utf-8")


def test_the_tool_frames_triad_follows_the_forward_kinematics(helix_run, helix_page):
    _, text = helix_page
    cmds, meta = _commands(text), _meta(text)
    assert meta["triads"]["tool"] == "/meshcat/triads/tool"
    assert meta["triads"]["reference"] == "/meshcat/triads/reference"
    length = meta["triads"]["length_m"]
    assert 0.05 <= length < 0.2  # at least 5 cm, about 8 % of the UR5's scene
    cylinders = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"
                 and c["path"].startswith("/meshcat/triads/")}
    assert set(cylinders) == {f"/meshcat/triads/{w}/{a}" for w in ("tool", "reference") for a in "xyz"}
    for path, obj in cylinders.items():
        geometry, material = obj["geometries"][0], obj["materials"][0]
        assert geometry["type"] == "CylinderGeometry" and geometry["height"] == pytest.approx(length)
        assert material["depthTest"] is False  # drawn over the flange the frame sits in
        assert material["opacity"] == (1.0 if "/tool/" in path else 0.3)
    colours = {c["path"].rsplit("/", 1)[1]: c["object"]["materials"][0]["color"] for c in cmds
               if c["type"] == "set_object" and c["path"].startswith("/meshcat/triads/tool/")}
    assert colours == {"x": 0xD62728, "y": 0x2CA02C, "z": 0x1F77B4}

    clips = _clips(cmds)
    n = meta["frames"]
    _, q = _frames_q(helix_run, n)
    pos, quat = _track(clips["/meshcat/triads/tool"], "position"), _track(clips["/meshcat/triads/tool"], "quaternion")
    assert pos.shape == (n, 3) and quat.shape == (n, 4)
    poses = [helix_run.arm.tool_pose(qk) for qk in q]
    np.testing.assert_allclose(pos, [M.translation for M in poses], atol=1e-9)  # true scale, not magnified
    _same_rotations(quat, [M.rotation for M in poses])
    assert np.ptp(pos, axis=0).max() > 0.05  # it moves with the run
    # the reference's triad: at the reference marker, with the held rotation
    ref_pos = _track(clips["/meshcat/triads/reference"], "position")
    np.testing.assert_allclose(ref_pos, _track(clips["/meshcat/markers/reference"], "position"), atol=1e-12)
    _same_rotations(_track(clips["/meshcat/triads/reference"], "quaternion"), [helix_run.reference.rotation] * n)
    legend = text.split('id="pinvsc-legend"')[1].split("</div>")[0]
    assert "tool frame axes x, y, z" in legend and "translucent" in legend


def test_the_reference_triad_follows_res_ref_R(helix_run, tmp_path):
    # a reference rotation that turns 40 degrees about world z over the run (the "R" of a "follow" path)
    ang = np.radians(40.0) * helix_run.t / helix_run.t[-1]
    c, s = np.cos(ang), np.sin(ang)
    Rz = np.zeros((len(ang), 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
    R = Rz @ helix_run.reference.rotation
    res = dataclasses.replace(helix_run, ref={**helix_run.ref, "R": R}, _cache={})
    text = export_html(res, tmp_path / "follow.html", fps=FPS).read_text(encoding="utf-8")
    n = _meta(text)["frames"]
    sim_t = np.arange(n) / FPS
    quat = _track(_clips(_commands(text))["/meshcat/triads/reference"], "quaternion")
    a = np.radians(40.0) * sim_t / helix_run.t[-1]
    want = [np.array([[np.cos(x), -np.sin(x), 0], [np.sin(x), np.cos(x), 0], [0, 0, 1]]) @ res.reference.rotation
            for x in a]
    _same_rotations(quat, want)  # slerp between the records is exact for a rotation about one axis


def test_free_orientation_has_no_reference_triad(ur5, tmp_path):
    p0 = ur5.tool_position(UR5_Q0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ref = pinvsc.line_reference(ur5, p0, p0 + [0.0, 0.05, 0.0], 0.3, q0=UR5_Q0, hold=0.0, orientation="free")
        res = pinvsc.simulate(ur5, ref, pinvsc.VSC(lam=20, gamma=6, k_sigma=0.01, delta=0.05), check_limits=False)
    text = export_html(res, tmp_path / "free.html", fps=FPS).read_text(encoding="utf-8")
    meta, cmds = _meta(text), _commands(text)
    assert meta["triads"]["reference"] is None
    assert not [c for c in cmds if c.get("path", "").startswith("/meshcat/triads/reference")]
    assert set(c for c in _clips(cmds) if "triads" in c) == {"/meshcat/triads/tool"}
    assert "orientation free" in text.split('id="pinvsc-legend"')[1].split("</div>")[0]


def _tube_centres(points, radius=1e-3, sides=8):
    mesh = tube(points, radius, most=10_000, sides=sides)
    verts = np.asarray(mesh.vertices, dtype=float).reshape(-1, sides, 3)
    return mesh, verts


@pytest.mark.parametrize("shape", ["closed circle", "back and forth", "square corners", "helix"])
def test_tubes_follow_any_path(shape):
    s = np.linspace(0, 1, 301)
    if shape == "closed circle":
        pts = CircleView(np.zeros(3), 0.05, np.array([0, 0, 1.0]), np.array([1.0, 0, 0])).position(s)
    elif shape == "back and forth":  # out along x and back the same way
        pts = np.outer(np.concatenate([np.linspace(0, 1, 51), np.linspace(1, 0, 51)[1:]]), [0.1, 0, 0])
    elif shape == "square corners":
        corners = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0], [0, 0, 0]], dtype=float)
        pts = np.concatenate([np.linspace(a, b, 20, endpoint=False) for a, b in zip(corners, corners[1:])]
                             + [corners[-1:]])
    else:
        pts = HelixView(np.zeros(3), 0.04, 0.03).position(s)
    mesh, verts = _tube_centres(pts)
    assert np.isfinite(verts).all()
    assert len(verts) == len(pts) and np.asarray(mesh.faces).shape == (2 * 8 * (len(pts) - 1), 3)
    # each ring is centred on its point, radius 1 mm, square to the path's tangent there (to the
    # float32 the mesh is sent in)
    np.testing.assert_allclose(verts.mean(axis=1), pts, rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.linalg.norm(verts - pts[:, None], axis=-1), 1e-3, rtol=1e-5)
    t = tangents(pts)
    assert np.abs(np.einsum("nsk,nk->ns", verts - pts[:, None], t)).max() < 1e-8


# ----------------------------------------------------- real headless browser
_PROBE = """
<script>
window.addEventListener("load", function () { setTimeout(function () {
  var out = {error: null};
  try {
    var r = viewer.renderer, cam = viewer.camera, THREE = MeshCat.THREE;
""" + PIXELS_JS + """    var triads = viewer.scene_tree.find(["meshcat", "triads"]).object;
    var all = pixels();
    triads.visible = false;
    var hidden = pixels();
    out.changed = 0; out.rgb = [0, 0, 0];
    for (var i = 0; i < all.length; i += 4) {
      if (Math.abs(all[i] - hidden[i]) + Math.abs(all[i + 1] - hidden[i + 1]) + Math.abs(all[i + 2] - hidden[i + 2]) > 24) {
        out.changed += 1;
        var mx = Math.max(all[i], all[i + 1], all[i + 2]);
        for (var k = 0; k < 3; k++) if (all[i + k] == mx) out.rgb[k] += 1;
      }
    }
""" + REPORT_JS


@pytest.mark.skipif(not CHROMIUM.exists() or shutil.which(str(CHROMIUM)) is None,
                    reason="needs /usr/bin/chromium (Debian package chromium)")
@pytest.mark.slow
def test_headless_chromium_shows_the_triads(helix_page, tmp_path):
    html, text = helix_page
    probe = tmp_path / "probe.html"
    probe.write_text(text.replace("</body>", _PROBE + "</body>"), encoding="utf-8")
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
           "--use-angle=swiftshader", "--disable-quic", "--no-first-run", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
           "--window-size=800,600", "--virtual-time-budget=5000", "--dump-dom", probe.resolve().as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    m = re.search(r'<pre id="pinvsc-probe">(.*?)</pre>', proc.stdout, re.S)
    assert m, proc.stderr[-2000:]
    out = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert out["error"] is None, out["error"]
    assert out["changed"] > 50, out  # hiding the triads changes what is drawn: they are on screen
    assert all(c > 0.05 * out["changed"] for c in out["rgb"]), out  # in red, green and blue
