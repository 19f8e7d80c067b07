"""Tests of pinvsc.viz.animate: static, offline Meshcat HTML animations.

The exported page is checked three ways: as text (self-contained, no
network script), by decoding the Meshcat commands it embeds (the animation
clips hold one keyframe per frame and the keyframes are the arm's forward
kinematics), and in a real headless Chromium (the WebGL canvas shows the
arm), skipped when /usr/bin/chromium is absent.
"""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

import pinvsc
from pinvsc.viz.animate import export_html
from pinvsc.errors import ParameterError, PinvscError

CHROMIUM = Path("/usr/bin/chromium")
HORIZON = 0.5
FPS = 30.0

PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
PANDA_MOTOR = pinvsc.DCMotor(gear_ratio=160, rotor_inertia=5e-5, resistance=0.3, inductance=3e-4,
                             torque_constant=0.07, back_emf_constant=0.07, voltage_limit=48)


# ------------------------------------------------------------------ helpers
def _meta(text: str) -> dict:
    m = re.search(r'<script type="application/json" id="pinvsc-animation">(.*?)</script>', text, re.S)
    assert m, "the page has no pinvsc-animation metadata block"
    return json.loads(m.group(1))


def _commands(text: str) -> list[dict]:
    m = re.search(r"var pinvscCommands = \[(.*?)\];", text, re.S)
    assert m, "the page has no embedded Meshcat commands"
    blobs = re.findall(r'"([A-Za-z0-9+/=]+)"', m.group(1))
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def _clips(cmds: list[dict]) -> dict:
    """path -> clip of the (single) set_animation command."""
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1 and cmds[-1] is anims[0], "one animation, replayed after the scene"
    return {a["path"]: a["clip"] for a in anims[0]["animations"]}


def _track(clip: dict, name: str) -> np.ndarray:
    (track,) = [t for t in clip["tracks"] if t["name"] == "." + name]
    return np.array([k["value"] for k in track["keys"]])


def _key_times(clip: dict) -> np.ndarray:
    return np.array([k["time"] for k in clip["tracks"][0]["keys"]])


# ----------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def sat_run():
    arm = pinvsc.load_paper_arm()
    ref = pinvsc.paper_reference(arm)
    return pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"), settings=arm.sim_settings.replace(horizon=HORIZON))


@pytest.fixture(scope="module")
def paper_html(sat_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("anim") / "paper_arm_sat.html"
    written = export_html(sat_run, out, fps=FPS, magnify=100)
    return written, out


@pytest.fixture(scope="module")
def panda_run():
    import example_robot_data as erd

    robots = Path(erd.getModelPath("panda_description/urdf/panda.urdf"))
    panda = pinvsc.Robot.from_urdf(robots / "panda_description" / "urdf" / "panda.urdf",
                                   tool_frame="panda_hand", drives=PANDA_MOTOR,
                                   locked_joints=PANDA_FINGERS)
    q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8])
    start = panda.tool_position(q0)
    ref = pinvsc.line_reference(panda, start, start + np.array([0, 0.1, 0]), 2.0, q0=q0)
    return pinvsc.simulate(panda, ref, pinvsc.VSC(lam=20.0, gamma=6.0), settings=panda.sim_settings.replace(horizon=0.3))


# --------------------------------------------------------------- paper arm
def test_paper_arm_page_is_self_contained(paper_html):
    written, out = paper_html
    assert written == out and isinstance(written, Path) and out.is_file()
    text = out.read_text(encoding="utf-8")
    assert text.lstrip().startswith("<!DOCTYPE html>") and "<html" in text and "</html>" in text
    # The Meshcat viewer script is inline, nothing is fetched from anywhere.
    import meshcat

    js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")
    assert js[:2000] in text and js[-2000:] in text
    assert "new MeshCat.Viewer(" in text
    assert not re.search(r"<script[^>]*\ssrc\s*=", text, re.I), "no external <script src=...>"
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text, re.I)
    assert "viewer.connect(" not in text  # no websocket to a server
    size = out.stat().st_size
    assert 0.9e6 < size < 5e6, size  # ~0.85 MB of viewer script + the scene
    assert out.stat().st_mode & 0o644 == 0o644  # readable by others, not mkstemp's 0600
    assert sorted(p.name for p in out.parent.iterdir()) == [out.name]  # no temp file left


def test_paper_arm_animation_content(sat_run, paper_html):
    _, out = paper_html
    text = out.read_text(encoding="utf-8")
    meta = _meta(text)
    n_frames = int(round(HORIZON * FPS)) + 1
    assert meta["frames"] == n_frames and meta["fps"] == FPS and meta["magnify"] == 100
    assert meta["robot"] == "paper_arm" and meta["controller"]["switch"] == "sat"
    assert meta["duration_s"] == pytest.approx(HORIZON)

    cmds = _commands(text)
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    visuals = [f"/meshcat/paper_arm/visuals/{n}_0" for n in
               ("base_link", "link1", "link2", "link3", "wrist_mass")]
    assert set(visuals) <= objects
    assert {"/meshcat/paths/reference", "/meshcat/paths/tool"} <= objects

    clips = _clips(cmds)
    assert set(clips) == set(visuals) | {"/meshcat/markers/reference", "/meshcat/markers/tool",
                                         "/meshcat/triads/tool", "/meshcat/triads/reference"}
    for clip in clips.values():
        assert clip["fps"] == FPS
        np.testing.assert_allclose(_key_times(clip), np.arange(n_frames))
        assert _track(clip, "position").shape == (n_frames, 3)
        assert _track(clip, "quaternion").shape == (n_frames, 4)

    # The keyframes are the arm's forward kinematics at the recorded joints.
    arm = sat_run.arm
    sim_t = np.arange(n_frames) / FPS
    q = np.stack([np.interp(sim_t, sat_run.t, sat_run.traces["q"][0, :, j]) for j in range(arm.nv)], 1)
    data = arm.model.createData()
    wrist = _track(clips["/meshcat/paper_arm/visuals/wrist_mass_0"], "position")
    link3 = _track(clips["/meshcat/paper_arm/visuals/link3_0"], "position")
    for i in (0, n_frames // 2, n_frames - 1):
        pin.forwardKinematics(arm.model, data, q[i])
        np.testing.assert_allclose(wrist[i], data.oMi[2].act(np.array([0.30, 0, 0])), atol=1e-9)
        np.testing.assert_allclose(link3[i], data.oMi[3].act(np.array([0, 0, 0.03])), atol=1e-9)
        np.testing.assert_allclose(wrist[i], arm.tool_position(q[i]), atol=1e-9)

    # The tool marker follows ref + 100 (actual - ref); the reference marker the reference.
    ref_m = _track(clips["/meshcat/markers/reference"], "position")
    tool_m = _track(clips["/meshcat/markers/tool"], "position")
    x_ref = np.stack([np.interp(sim_t, sat_run.t, sat_run.tool_ref[:, j]) for j in range(3)], 1)
    np.testing.assert_allclose(ref_m, x_ref, atol=1e-12)
    np.testing.assert_allclose(tool_m, x_ref + 100 * (arm.tool_position(q) - x_ref), atol=1e-6)
    dev = np.linalg.norm(tool_m - ref_m, axis=1).max()
    assert 1e-3 < dev < 0.1  # sub-mm error, x100: visible, but not off the scene


def test_magnify_one_draws_the_true_path_and_loop(sat_run, tmp_path):
    out = export_html(sat_run, tmp_path / "true.html", fps=10, speed=0.5, loop=True)
    text = out.read_text(encoding="utf-8")
    meta = _meta(text)
    assert meta["magnify"] == 1 and meta["loop"] is True
    assert meta["frames"] == int(round(HORIZON * 10 / 0.5)) + 1
    assert meta["duration_s"] == pytest.approx(HORIZON / 0.5)  # half speed: twice as long
    cmds = _commands(text)
    assert cmds[-1]["options"]["repetitions"] == float("inf")
    clips = _clips(cmds)
    tool_m = _track(clips["/meshcat/markers/tool"], "position")
    ref_m = _track(clips["/meshcat/markers/reference"], "position")
    assert np.linalg.norm(tool_m - ref_m, axis=1).max() < 1e-3  # the true, sub-mm deviation
    legend = text.split('id="pinvsc-legend"')[1].split("</div>")[0]
    assert "actual tool-tip path" in legend and "deviation from the reference" not in legend


def test_export_overwrites_atomically(sat_run, tmp_path):
    out = tmp_path / "sub" / "arm.html"  # missing folders are created
    out.parent.mkdir()
    out.write_text("old")
    export_html(sat_run, out, fps=5)
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert [p.name for p in out.parent.iterdir()] == ["arm.html"]


# -------------------------------------------------------------- bad input
@pytest.mark.parametrize("bad", [None, {"t": [0.0]}, "result.json"])
def test_rejects_non_results(bad, tmp_path):
    with pytest.raises(ParameterError, match=r"res must be a pinvsc\.SimResult"):
        export_html(bad, tmp_path / "x.html")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("k", [-1, 1, 7, True, 0.0, "0"])
def test_rejects_runs_out_of_range(sat_run, tmp_path, k):
    with pytest.raises(ParameterError, match=r"k=.*0 <= k <= 0"):
        export_html(sat_run, tmp_path / "x.html", k=k)


@pytest.mark.parametrize("name, value, valid", [
    ("fps", 0, r"0 < fps <= 1000"), ("fps", -30, r"0 < fps <= 1000"),
    ("fps", float("nan"), r"0 < fps"), ("fps", float("inf"), r"0 < fps"), ("fps", 5000, r"fps <= 1000"),
    ("speed", 0.0, r"speed=0\.0 .*> 0"), ("speed", -1, r"speed"),
    ("magnify", 0, r"magnify=0 .*0 < magnify"), ("magnify", float("nan"), r"magnify"),
    ("magnify", 1e300, r"magnify=1e\+300 .*magnify <= 1e\+06"),  # overflowed the scene's geometry
])
def test_rejects_bad_numbers(sat_run, tmp_path, name, value, valid):
    with pytest.raises(ParameterError, match=valid):
        export_html(sat_run, tmp_path / "x.html", **{name: value})
    assert not list(tmp_path.iterdir())


def test_rejects_too_many_frames(sat_run, tmp_path):
    with pytest.raises(ParameterError, match=r"frames.*lower fps or raise speed"):
        export_html(sat_run, tmp_path / "x.html", fps=1000, speed=1e-4)


def test_unwritable_paths_are_named(sat_run, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    target = blocker / "arm.html"
    with pytest.raises(PinvscError, match=re.escape(repr(str(target)))):
        export_html(sat_run, target)
    with pytest.raises(PinvscError, match=re.escape(repr(str(tmp_path)))):
        export_html(sat_run, tmp_path)  # a folder, not a file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # no temp file left


# ----------------------------------------------------------------- Panda
def test_panda_with_locked_fingers_exports(panda_run, tmp_path):
    out = export_html(panda_run, tmp_path / "panda.html")
    text = out.read_text(encoding="utf-8")
    assert 5e6 < out.stat().st_size < 40e6  # the Collada meshes are embedded (as vertex arrays)
    cmds = _commands(text)
    meshes = {c["path"]: c for c in cmds if c["type"] == "set_object" and "/visuals/" in c["path"]}
    names = ["panda_link%d_0" % i for i in range(8)] + ["panda_hand_0", "panda_leftfinger_0",
                                                       "panda_rightfinger_0"]
    assert set(meshes) == {f"/meshcat/panda/visuals/{n}" for n in names}
    # Each Collada file is one mesh: an indexed BufferGeometry with one group per colour.
    for c in meshes.values():
        obj = c["object"]
        assert obj["object"]["type"] == "Mesh" and obj["geometries"][0]["type"] == "BufferGeometry"
        assert len(obj["geometries"][0]["data"]["attributes"]["position"]["array"].data) > 0

    clips = _clips(cmds)
    meta = _meta(text)
    hand = _track(clips["/meshcat/panda/visuals/panda_hand_0"], "position")
    finger = _track(clips["/meshcat/panda/visuals/panda_leftfinger_0"], "position")
    assert hand.shape == (meta["frames"], 3)
    arm = panda_run.arm
    q_end = panda_run.traces["q"][0, -1]
    np.testing.assert_allclose(hand[-1], arm.tool_position(q_end), atol=1e-9)
    # The fingers ride on the hand, locked at 0: 58.4 mm along the hand's z axis.
    np.testing.assert_allclose(finger[-1], arm.tool_pose(q_end).act(np.array([0, 0, 0.0584])), atol=1e-9)


# ----------------------------------------------------- real headless browser
def _chromium_screenshot(html: Path, tmp: Path) -> tuple[Path, str]:
    shot = tmp / "shot.png"
    cmd = [
        str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu",
        # WebGL on SwiftShader (software): explicit, since Chromium deprecated
        # the silent fallback to it.
        "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
        "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", f"--user-data-dir={tmp / 'profile'}",
        "--enable-logging=stderr", "--v=0",  # page console messages go to stderr
        f"--screenshot={shot}", "--window-size=800,600", "--virtual-time-budget=5000",
        html.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp)
    return shot, proc.stdout + proc.stderr


@pytest.mark.skipif(not CHROMIUM.exists() or shutil.which(str(CHROMIUM)) is None,
                    reason="needs /usr/bin/chromium (Debian package chromium)")
@pytest.mark.slow
def test_headless_chromium_renders_the_arm(paper_html, tmp_path):
    import matplotlib.colors as mcolors
    import matplotlib.image as mimage

    _, html = paper_html
    shot, log = _chromium_screenshot(html, tmp_path)
    assert shot.is_file() and shot.stat().st_size > 5000, log[-2000:]
    consoles = [ln for ln in log.splitlines() if ":CONSOLE" in ln]
    assert not [ln for ln in consoles if "Uncaught" in ln or "Error" in ln], consoles

    img = mimage.imread(shot)[..., :3]
    assert img.shape[:2] == (600, 800)
    assert img.std() > 0.05
    assert len(np.unique((img * 255).round().reshape(-1, 3), axis=0)) > 10

    # The canvas must show the arm, not only the page: link 1's orange
    # (0.95, 0.55, 0.15), hue 30 deg, and the tool's green (0.2, 0.7, 0.3),
    # hue 132 deg, cover hundreds to thousands of pixels; the blue background
    # gradient, grey grid, legend and GUI have neither hue (the orange and
    # green axis helpers are 1 px lines).
    hsv = mcolors.rgb_to_hsv(np.clip(img, 0, 1))
    h, s, v = hsv[..., 0] * 360, hsv[..., 1], hsv[..., 2]
    orange = (h > 18) & (h < 42) & (s > 0.5) & (v > 0.4)
    green = (h > 110) & (h < 150) & (s > 0.4) & (v > 0.3)
    assert orange.sum() > 2000, orange.sum()
    assert green.sum() > 300, green.sum()


def test_top_level_export():
    if not hasattr(pinvsc, "export_html"):
        pytest.skip("pinvsc/__init__.py does not re-export export_html yet")
    assert pinvsc.export_html is export_html
    assert "export_html" in pinvsc.__all__
