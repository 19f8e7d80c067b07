"""pinvsc.export_html on real arms from example-robot-data.

UR5, Panda (fingers locked), xArm7, Kinova j2s6s200 (continuous joints),
Unitree Z1 (gripper locked) and TALOS's left arm (gripper locked): every
visual of the URDF is one scene object with geometry (Collada meshes of
several material groups included, in their colours), the floor grid lies
under the base, and the camera frames the arm and the path. In a real
headless Chromium (skipped when /usr/bin/chromium is absent), every link of
the UR5 page is on screen: its projected bounding box lies inside the view,
and hiding it changes the rendered pixels.
"""

from __future__ import annotations

import base64
import json
import math
import re
import shutil
import subprocess
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import pinvsc
from pinvsc.viz.animate import export_html, geometry
from pinvsc.model.loading import example_robot
from browser_js import PIXELS_JS, REPORT_JS

pytestmark = pytest.mark.slow  # the module's runs take seconds each: `pytest -m "not slow"` skips them

CHROMIUM = Path("/usr/bin/chromium")
HORIZON = 0.1
FPS = 30.0
MOTOR = pinvsc.DCMotor(gear_ratio=100, rotor_inertia=2e-5, resistance=0.3, inductance=3e-4,
                       torque_constant=0.1, back_emf_constant=0.1, voltage_limit=48)
# name: Robot.from_urdf keywords, start posture, tool path step [m]
ARMS = {
    "ur5": (dict(tool_frame="tool0"), [0, -1.2, 1.5, -1.9, -1.57, 0], [0, 0.08, 0]),
    "panda": (dict(tool_frame="panda_hand", locked_joints=["panda_finger_joint1", "panda_finger_joint2"]),
              [0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8], [0, 0.08, 0]),
    "xarm7": (dict(tool_frame="link_eef"), [0, -0.3, 0, 1.2, 0, 1.5, 0], [0, 0.08, 0]),
    "kinova": (dict(tool_frame="j2s6s200_end_effector"), [0, 2.9, 1.3, -2.07, 1.4, 0], [0, 0.08, 0]),
    "z1": (dict(tool_frame="link06", locked_joints=["jointGripper"]), [0, 1.5, -1.0, -0.5, 0, 0], [0, 0.08, 0]),
    "talos_arm": (dict(tool_frame="arm_left_7_link", locked_joints=["gripper_left_joint"]),
                  [0.6, 0.5, -1.2, 0.3, 0.2, 0.1], [0, 0, 0.05]),
}


# ------------------------------------------------------------------ helpers
def _commands(text: str) -> list[dict]:
    m = re.search(r"var pinvscCommands = \[(.*?)\];", text, re.S)
    assert m, "the page has no embedded Meshcat commands"
    return [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'"([A-Za-z0-9+/=]+)"', m.group(1))]


def _array(attribute: dict) -> np.ndarray:
    dtype = {"Float32Array": np.float32, "Uint32Array": np.uint32, "Uint16Array": np.uint16,
             "Int8Array": np.int8}[attribute["type"]]
    return np.frombuffer(attribute["array"].data, dtype=dtype)


def _transforms(cmds: list[dict]) -> dict[str, np.ndarray]:
    return {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in cmds if c["type"] == "set_transform"}


class Page:
    def __init__(self, name, res, path):
        self.name, self.res, self.path = name, res, path
        self.text = path.read_text(encoding="utf-8")
        self.cmds = _commands(self.text)
        self.root = res.arm.model.name or "robot"
        self.visuals = {c["path"]: c["object"] for c in self.cmds
                        if c["type"] == "set_object" and c["path"].startswith(f"/meshcat/{self.root}/visuals/")}
        self.meta = json.loads(re.search(r'id="pinvsc-animation">(.*?)</script>', self.text, re.S).group(1))
        self.decimated = {d["visual"] for d in self.meta["decimated"]}


def _simulate(name: str):
    kwargs, q0, step = ARMS[name]
    urdf, pkg = example_robot(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # peak torque above a URDF effort limit
        arm = pinvsc.Robot.from_urdf(urdf, drives=MOTOR, package_dirs=pkg, **kwargs)
        q0 = np.array(q0, dtype=float)
        p0 = arm.tool_position(q0)
        ref = pinvsc.line_reference(arm, p0, p0 + np.array(step), duration=1.0, q0=q0)
        return pinvsc.simulate(arm, ref, pinvsc.VSC(lam=20, gamma=6, k_sigma=0.01, delta=0.05),
                               settings=arm.sim_settings.replace(horizon=HORIZON))


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    folder, cache = tmp_path_factory.mktemp("arms"), {}

    def get(name: str) -> Page:
        if name not in cache:
            res = _simulate(name)
            cache[name] = Page(name, res, export_html(res, folder / f"{name}.html", fps=FPS))
        return cache[name]

    return get


def _pinocchio_visuals(arm):
    """Pinocchio's own model and visual GeometryModel of the URDF (continuous joints nq = 2)."""
    model = pin.buildModelFromUrdf(str(arm.urdf_path))
    dirs = list(arm.package_dirs) + [str(p) for p in Path(arm.urdf_path).resolve().parents]
    return model, pin.buildGeomFromUrdf(model, str(arm.urdf_path), pin.GeometryType.VISUAL, package_dirs=dirs)


def _world_boxes(page: Page) -> np.ndarray:
    """Corners of each visual's bounding box at the first frame (Pinocchio's boxes) ``(G, 8, 3)``."""
    arm = page.res.arm
    model, geom = _pinocchio_visuals(arm)
    q = pin.neutral(model)
    full_of = {n: model.joints[model.getJointId(n)] for n in list(model.names)[1:]}
    values = dict(arm.locked_joints) | dict(zip(arm.joint_names, page.res.traces["q"][0, 0]))
    for name, value in values.items():
        j = full_of[name]
        q[j.idx_q:j.idx_q + j.nq] = [math.cos(value), math.sin(value)] if j.nq == 2 else [value]
    data, gdata = model.createData(), geom.createData()
    pin.updateGeometryPlacements(model, data, geom, gdata, q)
    signs = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], dtype=float)
    out = []
    for g, M in zip(geom.geometryObjects, gdata.oMg):
        g.geometry.computeLocalAABB()
        lo, hi = np.array(g.geometry.aabb_local.min_), np.array(g.geometry.aabb_local.max_)
        corners = (lo + signs * (hi - lo)) * np.asarray(g.meshScale)
        out.append(corners @ M.rotation.T + M.translation)
    return np.array(out)


# ------------------------------------------------------ the scene, as data
@pytest.mark.parametrize("name", list(ARMS))
def test_every_visual_is_one_scene_object_with_geometry(pages, name):
    page = pages(name)
    arm = page.res.arm
    # Count the URDF's <visual> elements: that many objects, named as Pinocchio names them.
    n_urdf = len(ET.parse(arm.urdf_path).getroot().findall("link/visual"))
    _, geom = _pinocchio_visuals(arm)
    assert geom.ngeoms == n_urdf
    assert set(page.visuals) == {f"/meshcat/{page.root}/visuals/{g.name}" for g in geom.geometryObjects}
    for g in geom.geometryObjects:
        obj = page.visuals[f"/meshcat/{page.root}/visuals/{g.name}"]
        kind = obj["object"]["type"]
        if kind == "Mesh" and obj["geometries"][0]["type"] == "BufferGeometry":
            data = obj["geometries"][0]["data"]
            xyz = _array(data["attributes"]["position"]).reshape(-1, 3)
            index = _array(data["index"])
            assert len(xyz) >= 3 and len(index) >= 3 and index.max() < len(xyz), g.name
            assert len(_array(data["attributes"]["normal"])) == xyz.size, g.name
            groups, materials = data["groups"], obj["object"]["material"]
            materials = materials if isinstance(materials, list) else [materials]
            assert len(groups) == len(materials) >= 1, g.name
            assert sum(gr["count"] for gr in groups) == len(index) and all(gr["count"] > 0 for gr in groups)
            assert {m["uuid"] for m in obj["materials"]} == set(materials)
            # The vertices are the mesh Pinocchio loaded: the same bounding box (a
            # decimated mesh's within 3 % of its size: vertex clustering averages).
            g.geometry.computeLocalAABB()
            lo, hi = np.array(g.geometry.aabb_local.min_), np.array(g.geometry.aabb_local.max_)
            atol = 0.03 * np.linalg.norm(hi - lo) if g.name in page.decimated else 1e-5
            np.testing.assert_allclose(xyz.min(axis=0), lo, atol=atol, err_msg=g.name)
            np.testing.assert_allclose(xyz.max(axis=0), hi, atol=atol, err_msg=g.name)
        elif obj["geometries"][0]["type"] in ("_meshfile", "_meshfile_geometry"):  # STL, OBJ: the file
            raw = obj["geometries"][0]["data"]
            assert len(getattr(raw, "data", raw)) > 84, g.name  # more than an STL's header
        else:  # a primitive: positive sizes
            sizes = [v for k, v in obj["geometries"][0].items() if k in ("width", "height", "depth",
                                                                      "radius", "radiusTop")]
            assert sizes and min(sizes) > 0, (g.name, obj["geometries"][0])


def test_ur5_multi_material_meshes_keep_every_group_and_colour(pages):
    # base.dae: one <geometry> of two <triangles> groups, Rohr (diffuse 0.5248) and
    # Scheibe (0.064); shoulder.dae: two geometries, one of them of two groups
    # (verbindung 0.1784, Scheibe) and the other of one (blau 0.3136 0.4344 0.512).
    # Meshcat's own Collada path lost the nested groups: the arm showed in pieces.
    page = pages("ur5")
    expected = {"base_link_0": [(0x868686, 1795), (0x101010, 137)],
                "shoulder_link_0": [(0x2D2D2D, 4054), (0x101010, 136), (0x506F83, 9302)]}
    for name, groups in expected.items():
        obj = page.visuals[f"/meshcat/ur5/visuals/{name}"]
        colour = {m["uuid"]: m["color"] for m in obj["materials"]}
        got = [(colour[obj["object"]["material"][g["materialIndex"]]], g["count"] // 3)
               for g in obj["geometries"][0]["data"]["groups"]]
        assert got == groups, name


def test_kinova_continuous_joints_are_placed_as_pinocchio_places_them(pages):
    page = pages("kinova")
    arm = page.res.arm
    model, geom = _pinocchio_visuals(arm)
    assert model.nq == 9 and model.nv == 6  # three continuous joints as (cos, sin)
    clips = {a["path"]: a["clip"] for a in page.cmds[-1]["animations"]}
    n_frames = len(clips[next(iter(page.visuals))]["tracks"][0]["keys"])
    sim_t = np.arange(n_frames) / FPS
    q = np.stack([np.interp(sim_t, page.res.t, page.res.traces["q"][0, :, j]) for j in range(arm.nv)], 1)
    data, gdata = model.createData(), geom.createData()
    for i in (0, n_frames - 1):
        qf = np.concatenate([[math.cos(v), math.sin(v)] if model.joints[j + 1].nq == 2 else [v]
                             for j, v in enumerate(q[i])])
        pin.updateGeometryPlacements(model, data, geom, gdata, qf)
        for g, M in zip(geom.geometryObjects, gdata.oMg):
            track = clips[f"/meshcat/{page.root}/visuals/{g.name}"]["tracks"]
            pos = np.array([t for t in track if t["name"] == ".position"][0]["keys"][i]["value"])
            np.testing.assert_allclose(pos, M.translation, atol=1e-9, err_msg=g.name)


@pytest.mark.parametrize("name", ["ur5", "talos_arm"])
def test_floor_grid_lies_under_the_base(pages, name):
    page = pages(name)
    (grid,) = [c["object"] for c in page.cmds if c["type"] == "set_object" and c["path"] == "/Grid"]
    assert grid["object"]["type"] == "LineSegments"
    xyz = _array(grid["geometries"][0]["data"]["attributes"]["position"]).reshape(-1, 3)
    boxes = _world_boxes(page).reshape(-1, 3)
    paths = np.concatenate([page.res.tool_ref, page.res.arm.tool_position(page.res.traces["q"][0])])
    lowest = min(boxes[:, 2].min(), paths[:, 2].min())
    np.testing.assert_allclose(xyz[:, 2], lowest, atol=2e-3)  # flat, at the arm's lowest point
    model = page.res.arm.model
    base = model.jointPlacements[1].translation  # the first joint's origin
    np.testing.assert_allclose(0.5 * (xyz.min(axis=0) + xyz.max(axis=0))[:2], base[:2], atol=1e-6)
    # It spans the arm's footprint, and moves with the arm when the scene is shifted.
    assert (xyz[:, :2].max(axis=0) >= boxes[:, :2].max(axis=0)).all()
    assert (xyz[:, :2].min(axis=0) <= boxes[:, :2].min(axis=0)).all()
    tf = _transforms(page.cmds)
    np.testing.assert_allclose(tf["/Grid"], tf["/meshcat"])


def _project(page: Page, points: np.ndarray, aspect: float = 4 / 3) -> np.ndarray:
    """Normalised device coordinates of world points in the page's initial view (75 deg, looking at 0)."""
    (pos,) = [c["value"] for c in page.cmds if c["type"] == "set_property" and c["path"].startswith("/Cameras")]
    cam = np.array([pos[0], -pos[2], pos[1]])  # camera-frame (x, z, -y) back to world
    shift = _transforms(page.cmds)["/meshcat"][:3, 3]
    forward = -cam / np.linalg.norm(cam)
    right = np.cross(forward, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = points + shift - cam
    depth = rel @ forward
    assert (depth > 0.01).all(), "a point behind the camera"
    t = math.tan(math.radians(75.0) / 2)
    return np.stack([rel @ right / depth / (t * aspect), rel @ up / depth / t], axis=1)


@pytest.mark.parametrize("name", list(ARMS))
def test_camera_frames_the_arm_and_the_path(pages, name):
    page = pages(name)
    boxes = _world_boxes(page).reshape(-1, 3)
    paths = np.concatenate([page.res.tool_ref, page.res.arm.tool_position(page.res.traces["q"][0])])
    ndc = _project(page, np.concatenate([boxes, paths]))
    assert np.abs(ndc).max() < 1.0, np.abs(ndc).max(axis=0)  # all on screen
    assert np.ptp(ndc[:, 1]) > 0.6 or np.ptp(ndc[:, 0]) > 0.6  # and not a speck: any arm size


# ----------------------------------------------------- real headless browser
# Injected into a copy of the page: after load, walk the three.js scene of
# the Meshcat viewer; for every visual node, its meshes, vertex counts and
# materials, its world bounding box projected by the camera, and the number
# of pixels that change when it alone is hidden.
_PROBE = """
<script>
window.addEventListener("load", function () { setTimeout(function () {
  var out = {error: null, nodes: {}};
  try {
    var THREE = MeshCat.THREE, r = viewer.renderer, cam = viewer.camera;
    var meta = JSON.parse(document.getElementById("pinvsc-animation").textContent);
""" + PIXELS_JS + """    viewer.scene.updateMatrixWorld(true);
    var all = pixels();
    meta.nodes.forEach(function (path) {
      var obj = viewer.scene_tree.find(["meshcat"].concat(path.split("/"))).object;
      var info = {meshes: 0, vertices: 0, bad_materials: 0, ndc: null, changed: 0, rgb: [0, 0, 0], world: null};
      obj.traverse(function (o) {
        if (!o.isMesh) return;
        info.meshes += 1;
        info.vertices += o.geometry.attributes.position ? o.geometry.attributes.position.count : 0;
        (Array.isArray(o.material) ? o.material : [o.material]).forEach(function (m) {
          if (!m || !m.isMaterial || !m.visible) info.bad_materials += 1;
        });
      });
      var box = new THREE.Box3().setFromObject(obj);
      if (!box.isEmpty()) {
        var lo = [9, 9, 9], hi = [-9, -9, -9];
        for (var c = 0; c < 8; c++) {
          var v = new THREE.Vector3(c & 4 ? box.max.x : box.min.x, c & 2 ? box.max.y : box.min.y,
                                    c & 1 ? box.max.z : box.min.z).project(cam).toArray();
          for (var k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], v[k]); hi[k] = Math.max(hi[k], v[k]); }
        }
        info.ndc = [lo, hi];
        // the box in the arm's world frame (z up), undoing /meshcat's shift and three.js's y-up
        // (the vertices' own box, not the transformed local box)
        var inv = viewer.scene_tree.find(["meshcat"]).object.matrixWorld.clone().invert();
        var wb = new THREE.Box3(), p = new THREE.Vector3();
        obj.traverse(function (o) {
          if (!o.isMesh || !o.geometry.attributes.position) return;
          var m = inv.clone().multiply(o.matrixWorld), a = o.geometry.attributes.position;
          for (var q = 0; q < a.count; q++) wb.expandByPoint(p.fromBufferAttribute(a, q).applyMatrix4(m));
        });
        info.world = [wb.min.toArray(), wb.max.toArray()];
      }
      obj.visible = false;
      var hidden = pixels();
      obj.visible = true;
      for (var i = 0; i < all.length; i += 4) {
        if (Math.abs(all[i] - hidden[i]) + Math.abs(all[i + 1] - hidden[i + 1]) +
            Math.abs(all[i + 2] - hidden[i + 2]) > 24) {
          info.changed += 1;
          for (var k = 0; k < 3; k++) info.rgb[k] += all[i + k];
        }
      }
      for (var k = 0; k < 3; k++) info.rgb[k] /= Math.max(info.changed, 1);
      out.nodes[path] = info;
    });
    out.pixels = w * h;
""" + REPORT_JS


def _chromium_probe(html: Path, tmp: Path) -> tuple[dict, str]:
    probe = tmp / "probe.html"
    probe.write_text(html.read_text(encoding="utf-8").replace("</body>", _PROBE + "</body>"), encoding="utf-8")
    cmd = [
        str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu",
        "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
        "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", f"--user-data-dir={tmp / 'profile'}",
        "--enable-logging=stderr", "--v=0",
        "--window-size=800,600", "--virtual-time-budget=5000", "--dump-dom", probe.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp)
    m = re.search(r'<pre id="pinvsc-probe">(.*?)</pre>', proc.stdout, re.S)
    assert m, proc.stderr[-2000:]
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&")), proc.stderr


@pytest.mark.skipif(not CHROMIUM.exists() or shutil.which(str(CHROMIUM)) is None,
                    reason="needs /usr/bin/chromium (Debian package chromium)")
def test_headless_chromium_shows_every_ur5_link(pages, tmp_path):
    page = pages("ur5")
    probe, log = _chromium_probe(page.path, tmp_path)
    consoles = [ln for ln in log.splitlines() if ":CONSOLE" in ln]
    assert not [ln for ln in consoles if "Uncaught" in ln or "Error" in ln], consoles
    assert probe["error"] is None, probe["error"]
    nodes = json.loads(re.search(r'id="pinvsc-animation">(.*?)</script>', page.text, re.S).group(1))["nodes"]
    assert len(nodes) == 7 and set(probe["nodes"]) == set(nodes)
    for path, info in probe["nodes"].items():
        assert info["meshes"] == 1 and info["vertices"] > 1000 and info["bad_materials"] == 0, (path, info)
        (lo, hi) = info["ndc"]
        assert -1 < min(lo[:2]) and max(hi[:2]) < 1 and -1 < lo[2] and hi[2] < 1, (path, info)  # in view
        # Hiding the link changes what is drawn: its mesh is on screen.
        assert info["changed"] > 0.0005 * probe["pixels"], (path, info)


# ------------------------------------------------------------ Collada files
_DAE = """<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
 <asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
 <library_effects><effect id="red-fx"><profile_COMMON><technique sid="t"><phong>
  <diffuse><color>1 0 0 1</color></diffuse></phong></technique></profile_COMMON></effect></library_effects>
 <library_materials><material id="red"><instance_effect url="#red-fx"/></material></library_materials>
 <library_geometries><geometry id="g"><mesh>
  <source id="p"><float_array id="pa" count="15">0 0 0 1 0 0 1 1 0 0 1 0 0 0 1</float_array>
   <technique_common><accessor source="#pa" count="5" stride="3"><param name="X" type="float"/>
   <param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
  <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
  {primitives}
 </mesh></geometry></library_geometries>
 <library_visual_scenes><visual_scene id="s"><node id="n">
  <matrix>1 0 0 0.5 0 1 0 0 0 0 1 0 0 0 0 1</matrix>
  <instance_geometry url="#g"><bind_material><technique_common>
   <instance_material symbol="red" target="#red"/></technique_common></bind_material></instance_geometry>
 </node></visual_scene></library_visual_scenes>
 <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>"""
_QUAD_AND_TRIANGLE = ('<polylist material="red" count="1"><input semantic="VERTEX" source="#v" offset="0"/>'
                      '<vcount>4</vcount><p>0 1 2 3</p></polylist>'
                      '<triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 4</p></triangles>')
_LINES_ONLY = '<lines count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1</p></lines>'


def test_collada_parts_one_per_colour_with_normals(tmp_path):
    from pinvsc.viz.animate.meshes import collada_parts

    dae = tmp_path / "quad.dae"
    dae.write_text(_DAE.format(primitives=_QUAD_AND_TRIANGLE))
    red, grey = collada_parts(dae, (0.5, 0.5, 0.5, 1.0))  # the triangle has no material: the URDF's colour
    assert red.rgba == (1.0, 0.0, 0.0, 1.0) and grey.rgba == (0.5, 0.5, 0.5, 1.0)
    assert red.faces.shape == (2, 3) and grey.faces.shape == (1, 3)  # the quad in two triangles
    np.testing.assert_allclose(red.vertices[:, 0].min(), 0.5)  # the node's transform applied
    np.testing.assert_allclose(red.normals, np.tile([0, 0, 1.0], (4, 1)), atol=1e-6)  # none in the file
    np.testing.assert_allclose(np.linalg.norm(grey.normals, axis=1), 1, atol=1e-6)


def test_collada_files_that_cannot_be_drawn_are_named(tmp_path):
    from pinvsc.viz.animate.meshes import collada_parts
    from pinvsc.errors import RobotFileError

    lines = tmp_path / "lines.dae"
    lines.write_text(_DAE.format(primitives=_LINES_ONLY))
    with pytest.raises(RobotFileError, match=re.escape(repr(str(lines))) + ".*no triangles"):
        collada_parts(lines, (1, 1, 1, 1))
    garbage = tmp_path / "garbage.dae"
    garbage.write_text("not a Collada file")
    with pytest.raises(RobotFileError, match=re.escape(repr(str(garbage))) + ".*cannot be read"):
        collada_parts(garbage, (1, 1, 1, 1))


def _paper_arm_with_a_collada_tool(tmp_path):
    """A short run of the paper arm whose tool box is a small Collada file beside its URDF."""
    from pinvsc.model.loading import paper_arm_urdf

    urdf = tmp_path / "arm.urdf"
    urdf.write_text(paper_arm_urdf().read_text().replace(
        '<geometry><box size="0.012 0.05 0.06"/></geometry>', '<geometry><mesh filename="tool.dae"/></geometry>'))
    (tmp_path / "tool.dae").write_text(_DAE.format(primitives=_QUAD_AND_TRIANGLE))
    arm = pinvsc.Robot.from_urdf(urdf, tool_frame="tool")
    res = pinvsc.simulate(arm, pinvsc.paper_reference(arm), pinvsc.paper_vsc("sat"),
                          settings=arm.sim_settings.replace(horizon=0.01))
    return res


def test_a_mesh_broken_after_the_simulation_is_named(tmp_path):
    from pinvsc.errors import RobotFileError

    res = _paper_arm_with_a_collada_tool(tmp_path)
    (tmp_path / "tool.dae").write_text("not a Collada file")
    with pytest.raises(RobotFileError, match=r"tool\.dae"):
        export_html(res, tmp_path / "arm.html")
    assert not (tmp_path / "arm.html").exists()


def test_without_pycollada_the_mesh_pinocchio_loaded_is_drawn(tmp_path, monkeypatch):
    import sys

    res = _paper_arm_with_a_collada_tool(tmp_path)
    monkeypatch.setitem(sys.modules, "collada", None)  # import collada fails
    with pytest.warns(UserWarning, match=r"visual 'link3_0'.*tool\.dae.*Pinocchio's mesh"):
        out = export_html(res, tmp_path / "arm.html")
    (obj,) = [c["object"] for c in _commands(out.read_text(encoding="utf-8"))
              if c["type"] == "set_object" and c["path"].endswith("/visuals/link3_0")]
    assert len(obj["geometries"][0]["data"]["groups"]) == 1 and len(obj["materials"]) == 1
    assert len(_array(obj["geometries"][0]["data"]["index"])) == 3 * 3  # the quad and the triangle
    rgb = [obj["materials"][0]["color"] >> k & 255 for k in (16, 8, 0)]
    np.testing.assert_allclose(rgb, np.array([0.2, 0.7, 0.3]) * 255, atol=1)  # the URDF's tool_green


# ------------------------------------------- Drake's iiwa14: glTF meshes
DRAKE = Path(__file__).parent / "data" / "drake_iiwa"
DRAKE_URDF = DRAKE / "drake_models" / "iiwa_description" / "urdf" / "iiwa14_no_collision.urdf"
DRAKE_MOTOR = pinvsc.DCMotor(gear_ratio=160, rotor_inertia=1.321e-4, resistance=0.3, inductance=3e-4,
                             torque_constant=0.1, back_emf_constant=0.1, voltage_limit=48)
# glTF +Y up -> URDF +Z up: +90 degrees about x (Drake's RenderEngineVtk::ImplementGltf)
ROT_X90 = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])


@pytest.fixture(scope="module")
def drake_page(tmp_path_factory):
    folder = tmp_path_factory.mktemp("drake")
    # The file as it is: its <transmission> elements carry drake:gear_ratio /
    # drake:rotor_inertia, the motor comes from the explicit drives; the meshes
    # are found by package://drake_models/... in tests/data/drake_iiwa.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        arm = pinvsc.Robot.from_urdf(DRAKE_URDF, tool_frame="iiwa_link_ee", drives=DRAKE_MOTOR,
                                     package_dirs=[str(DRAKE.resolve())])
        q0 = np.array([0, 0.6, 0, -1.2, 0, 0.9, 0])
        p0 = arm.tool_position(q0)
        ref = pinvsc.line_reference(arm, p0, p0 + np.array([0, 0.08, 0]), duration=1.0, q0=q0)
        res = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=20, gamma=6, k_sigma=0.01, delta=0.05),
                              settings=arm.sim_settings.replace(horizon=HORIZON))
    with warnings.catch_warnings():
        warnings.simplefilter("error", pinvsc.errors.MeshWarning)  # every mesh is drawn as its file says
        return Page("drake_iiwa", res, export_html(res, folder / "iiwa.html", fps=FPS))


def _gltf_expected(page: Page, i: int = 0):
    """Per glTF visual: its world box at the first frame by Drake's rule, and its file's baseColorFactor.

    Read independently of pinvsc: the file's JSON (colour) and trimesh's raw
    scene (vertices), turned +90 degrees about x, placed by Pinocchio.
    """
    import trimesh

    model, geom = _pinocchio_visuals(page.res.arm)
    data, gdata = model.createData(), geom.createData()
    pin.updateGeometryPlacements(model, data, geom, gdata, page.res.traces["q"][0, i])
    out = {}
    for g, M in zip(geom.geometryObjects, gdata.oMg):
        scene = trimesh.load(g.meshPath, force="scene", process=False)
        xyz = scene.to_geometry().vertices @ ROT_X90.T
        world = xyz @ M.rotation.T + M.translation
        (material,) = json.loads(Path(g.meshPath).read_text())["materials"]
        out[g.name] = (world.min(axis=0), world.max(axis=0), material["pbrMetallicRoughness"]["baseColorFactor"])
    return model, data, out


def test_drake_gltf_visuals_are_placed_and_coloured_as_drake_draws_them(drake_page):
    page = drake_page
    model, data, expected = _gltf_expected(page)
    assert len(expected) == 15 and len(page.visuals) == 15  # 15 <visual>s, all .gltf
    tf = _transforms(page.cmds)
    for name, (lo, hi, factor) in expected.items():
        obj = page.visuals[f"/meshcat/{page.root}/visuals/{name}"]
        xyz = _array(obj["geometries"][0]["data"]["attributes"]["position"]).reshape(-1, 3)
        T = tf[f"/meshcat/{page.root}/visuals/{name}"]
        world = xyz @ T[:3, :3].T + T[:3, 3]
        np.testing.assert_allclose(world.min(axis=0), lo, atol=1e-5, err_msg=name)
        np.testing.assert_allclose(world.max(axis=0), hi, atol=1e-5, err_msg=name)
        # The file's baseColorFactor, not the URDF default (white): orange 1 0.15 0, greys, black.
        (material,) = obj["materials"]
        np.testing.assert_allclose([material["color"] >> k & 255 for k in (16, 8, 0)],
                                   np.array(factor[:3]) * 255, atol=1, err_msg=name)
    # The arm is in one piece: each moving link's drawn box (all its visuals) holds the
    # origin of the joint that carries it (a glTF left +Y up would leave link 1 beside joint 2).
    for j in range(1, model.njoints):
        link = f"iiwa_link_{j}_"
        lo = np.min([v[0] for k, v in expected.items() if k.startswith(link)], axis=0)
        hi = np.max([v[1] for k, v in expected.items() if k.startswith(link)], axis=0)
        origin = data.oMi[j].translation
        assert (origin > lo - 0.01).all() and (origin < hi + 0.01).all(), (link, origin, lo, hi)


def test_drake_page_is_small_and_decimates_nothing(drake_page):
    assert drake_page.meta["decimated"] == [] and drake_page.meta["view"] == "iso"
    assert drake_page.path.stat().st_size < 2.0e6


@pytest.mark.skipif(not CHROMIUM.exists() or shutil.which(str(CHROMIUM)) is None,
                    reason="needs /usr/bin/chromium (Debian package chromium)")
def test_headless_chromium_draws_the_drake_arm_in_place_and_in_colour(drake_page, tmp_path):
    page = drake_page
    probe, log = _chromium_probe(page.path, tmp_path)
    consoles = [ln for ln in log.splitlines() if ":CONSOLE" in ln]
    assert not [ln for ln in consoles if "Uncaught" in ln or "Error" in ln], consoles
    assert probe["error"] is None, probe["error"]
    model, data, expected = _gltf_expected(page, -1)  # the page has played its 0.1 s: the last frame
    seen, orange = [], []
    for path, info in probe["nodes"].items():
        name = path.rsplit("/", 1)[-1]
        lo, hi, factor = expected[name]
        assert info["meshes"] == 1 and info["bad_materials"] == 0, (path, info)
        (nlo, nhi) = info["ndc"]
        assert -1 < min(nlo[:2]) and max(nhi[:2]) < 1, (path, info)  # in view
        # The box three.js draws (the arm's world frame) is the expected one: the
        # link's vertices lie around its frame, by the file's transforms and Drake's rule.
        # A glTF left +Y up, or without its node transforms, is off by about the link's size.
        np.testing.assert_allclose(np.array(info["world"]), [lo, hi], atol=1e-3, err_msg=name)
        if info["changed"] < 0.0005 * probe["pixels"]:  # hidden behind the arm in this view, or tiny
            continue
        seen.append(name)
        rgb = np.array(info["rgb"]) / 255  # the mean colour of the pixels the visual covers
        assert rgb.min() < 0.6, (name, rgb)  # not white: the file's colours
        if factor[1] < 0.2:  # the orange covers
            orange.append(name)
            assert rgb[0] > 0.5 and rgb[0] > 2 * rgb[1] and rgb[0] > 2 * rgb[2], (name, rgb)
    assert len(seen) >= 10 and orange, (seen, orange)


# ------------------------------------------------- glTF and OBJ, in small
def test_gltf_node_transform_and_base_colour(tmp_path):
    import trimesh

    from pinvsc.viz.animate.mesh_files import trimesh_parts

    box = trimesh.creation.box((0.1, 0.2, 0.3))
    box.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[1.0, 0.5, 0.0, 1.0]))
    scene = trimesh.Scene()
    T = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])
    T[:3, 3] = [0.0, 0.5, 0.0]
    scene.add_geometry(box, node_name="n", transform=T)
    for name in ("box.gltf", "box.glb"):
        scene.export(tmp_path / name)
        assert "matrix" in json.dumps(json.loads((tmp_path / "box.gltf").read_text())["nodes"])
        (part,) = trimesh_parts(tmp_path / name, (0.5, 0.5, 0.5, 1.0))
        np.testing.assert_allclose(part.rgba, (1.0, 128 / 255, 0.0, 1.0), atol=1e-3)
        # the node turns the box 90 deg about y-up's z and moves it +0.5 along glTF y (up),
        # then glTF +Y up becomes +Z up: (x, y, z) -> (x, -z, y)
        world = (np.asarray(box.vertices) @ T[:3, :3].T + T[:3, 3]) @ ROT_X90.T
        np.testing.assert_allclose(part.vertices.min(axis=0), world.min(axis=0), atol=1e-6)
        np.testing.assert_allclose(part.vertices.max(axis=0), world.max(axis=0), atol=1e-6)
        np.testing.assert_allclose(0.5 * (part.vertices.min(axis=0) + part.vertices.max(axis=0)), [0, 0, 0.5],
                                   atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(part.normals, axis=1), 1, atol=1e-5)


def test_obj_mtl_colours_and_a_texture_warns(tmp_path):
    from pinvsc.viz.animate.mesh_files import trimesh_parts
    from pinvsc.errors import MeshWarning

    (tmp_path / "t.mtl").write_text("newmtl red\nKd 0.8 0.1 0.1\nnewmtl blue\nKd 0.1 0.2 0.9\n")
    (tmp_path / "t.obj").write_text("mtllib t.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n"
                                    "usemtl red\nf 1 2 3\nf 1 3 4\nusemtl blue\nf 1 2 5\n")
    parts = sorted(trimesh_parts(tmp_path / "t.obj", (1, 1, 1, 1)), key=lambda p: len(p.faces))
    assert [len(p.faces) for p in parts] == [1, 2]
    np.testing.assert_allclose(parts[0].rgba[:3], [0.1, 0.2, 0.9], atol=3e-3)
    np.testing.assert_allclose(parts[1].rgba[:3], [0.8, 0.1, 0.1], atol=3e-3)
    np.testing.assert_allclose(parts[1].vertices.max(axis=0), [1, 1, 0])  # OBJ: no axis change
    # A texture is not drawn: its mean colour, with a warning naming the file.
    from PIL import Image

    Image.new("RGB", (4, 4), (0, 255, 0)).save(tmp_path / "green.png")
    (tmp_path / "t.mtl").write_text("newmtl red\nKd 1 1 1\nmap_Kd green.png\nnewmtl blue\nKd 0.1 0.2 0.9\n")
    (tmp_path / "t.obj").write_text((tmp_path / "t.obj").read_text().replace("v 0 0 1\n", "v 0 0 1\nvt 0 0\nvt 1 0\nvt 1 1\n")
                                    .replace("f 1 2 3\nf 1 3 4", "f 1/1 2/2 3/3\nf 1/1 3/3 4/2"))
    with pytest.warns(MeshWarning, match=r"t\.obj.*texture is not drawn.*mean colour"):
        parts = trimesh_parts(tmp_path / "t.obj", (1, 1, 1, 1))
    assert any(np.allclose(p.rgba[:3], [0, 1, 0], atol=0.02) for p in parts), [p.rgba for p in parts]


def test_decimation_keeps_the_shape_within_the_budget():
    import trimesh

    from pinvsc.viz.animate.mesh_files import MeshPart, decimate

    sphere = trimesh.creation.icosphere(subdivisions=6, radius=0.1)  # 81920 faces
    part = MeshPart(sphere.vertices.astype(np.float32), sphere.vertex_normals.astype(np.float32),
                    sphere.faces.astype(np.uint32), (1, 0, 0, 1))
    (small,) = decimate([part], 5000)
    assert 2500 < len(small.faces) <= 5000 and small.rgba == (1, 0, 0, 1)
    np.testing.assert_allclose(np.linalg.norm(small.vertices, axis=1), 0.1, atol=0.004)
    assert decimate([part], 100_000) == [part]


def test_scaled_stl_boxes_and_the_camera_fit_a_xacro_arm():
    """OpenManipulator-X (xacro, STL in mm with scale 0.001): Pinocchio loads its meshes scaled, so
    their boxes are not scaled again; the camera puts every corner of the scene inside the view."""
    from pinvsc.viz.animate.geometry import FIT_SHARE, scene_camera, _local_boxes, visual_model

    omx = Path(__file__).parent / "data" / "open_manipulator_x"
    arm = pinvsc.Robot.from_urdf(
        omx / "open_manipulator_description/urdf/open_manipulator_x/open_manipulator_x.urdf.xacro",
        tool_frame="end_effector_link", drives="auto", package_dirs=[str(omx)],
        locked_joints=["gripper_left_joint", "gripper_right_joint"])
    full, geom = visual_model(arm)
    boxes = [b for b in _local_boxes(geom) if b is not None]
    sizes = [float(np.linalg.norm(b.max(axis=0) - b.min(axis=0))) for b in boxes]
    assert 0.01 < max(sizes) < 0.5  # metres: a link of a 0.4 m arm, not of a 400 m one
    points = np.concatenate(boxes)
    for view in ("iso", "front", "side", "top"):
        center, offset = scene_camera(points, view)
        d = offset / np.linalg.norm(offset)
        up = np.array([0, 0, 1.0]) - d[2] * d
        up /= np.linalg.norm(up)
        rel = points - (center + offset)  # from the camera
        along = -(rel @ d)  # distance in front of the camera
        tan_half = math.tan(math.radians(geometry.CAMERA_FOV_DEG) / 2)
        assert np.all(along > 0) and np.all(np.abs(rel @ up) / along <= tan_half)
        assert FIT_SHARE < 1
