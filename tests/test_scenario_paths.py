"""Scenario ``[path] kind``: every kind reads, builds on its own geometry and writes back; every bad
key or value is a ScenarioError naming ``[path] KEY`` (a CSV's line); ``pinvsc init --path`` writes a
circle or a square that builds, on a 6-joint arm and on the planar paper arm."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import PinvscError, ScenarioError, TrajectoryError
from pinvsc.scenario.files import load_scenario
from pinvsc.scenario.schema import PATH_COMMON, PATH_KINDS, bundled_scenario
from pinvsc.scenario.write import toml_text, tuned_scenario

PAPER_TEXT = bundled_scenario().read_text()
Q0 = "q0 = [1.23, -2.46, -0.34]"
DOWN = "tool_rpy = [0.0, 1.5707963267948966, 0.0]"  # the paper's tool, pointing down
# the paper arm's plane is the world's x-z plane (y = 0); its tool starts at (0.2, 0, 0) from Q0
PATHS = {
    "line": f'kind = "line"\nstart = [0.2, 0.0, 0.0]\nend = [0.2, 0.0, 0.05]\nduration = 1.0\n{Q0}\n{DOWN}',
    "waypoints": ('kind = "waypoints"\npoints = [[0.2, 0.0, 0.0], [0.24, 0.0, 0.0], [0.24, 0.0, 0.04], '
                  f'[0.2, 0.0, 0.04], [0.2, 0.0, 0.0]]\nblend_radius = 0.005\nduration = 2.0\n{Q0}\n{DOWN}'),
    "circle": ('kind = "circle"\ncenter = [0.24, 0.0, 0.0]\nradius = 0.04\nnormal = [0.0, 1.0, 0.0]\n'
               f'start_angle = 3.141592653589793\nduration = 2.0\n{Q0}\n{DOWN}'),
    "poses": f'kind = "poses"\nfile = "poses.csv"\n{Q0}',
    "joints": 'kind = "joints"\nfile = "joints.csv"',
}


def pose_rows(n: int = 5, timed: bool = True, turn_deg: float = 10.0) -> list[list[float]]:
    """Poses of the paper arm's tool: 5 cm up its plane, turning ``turn_deg`` about the world y axis."""
    s = np.linspace(0.0, 1.0, n)
    a = np.pi / 2 + np.radians(turn_deg) * s  # the tool about y (down at pi/2)
    rows = np.column_stack([0.2 + 0 * s, 0 * s, 0.05 * s, np.cos(a / 2), 0 * s, np.sin(a / 2), 0 * s])
    return (np.column_stack([2.0 * s, rows]) if timed else rows).tolist()


def csv_text(header: str, rows) -> str:
    return header + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n"


POSES_CSV = csv_text("t,x,y,z,qw,qx,qy,qz", pose_rows())
JOINTS_CSV = csv_text("t,joint1,joint2,joint3", [[0.0, 1.23, -2.46, -0.34], [0.5, 1.25, -2.40, -0.40],
                                                 [1.0, 1.30, -2.35, -0.45]])


def scenario(tmp_path: Path, path_text: str, name: str = "s.toml", files: dict | None = None) -> Path:
    """The bundled paper scenario with ``[path]`` = ``path_text`` (and ``files`` beside it)."""
    head, _, rest = PAPER_TEXT.partition("[path]")
    tail = rest[rest.index("\n[controller]"):]
    for fname, text in {"poses.csv": POSES_CSV, "joints.csv": JOINTS_CSV, **(files or {})}.items():
        (tmp_path / fname).write_text(text)
    out = tmp_path / name
    out.write_text(head + "[path]\n" + path_text + "\n" + tail)
    return out


def tool_positions(arm, ref, n: int = 200) -> np.ndarray:
    """The tool's position by forward kinematics of the joint reference at ``n`` instants of the path."""
    q = ref.sample(np.linspace(0.0, ref.duration, n))["q"]
    return np.array([arm.tool_position(qi) for qi in q])


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("kinds")
    return {kind: load_scenario(scenario(tmp, text, f"{kind}.toml")).build() for kind, text in PATHS.items()}


def test_every_kind_reads_its_keys(tmp_path):
    sc = {k: load_scenario(scenario(tmp_path, t, f"{k}.toml")) for k, t in PATHS.items()}
    assert [s.path.kind for s in sc.values()] == list(PATHS)
    assert sc["line"].path.shape is None and sc["line"].path.end == (0.2, 0.0, 0.05)
    assert isinstance(sc["waypoints"].path.shape, pinvsc.paths.Waypoints)
    assert sc["waypoints"].path.shape.points.shape == (5, 3) and sc["waypoints"].path.shape.blend_radius == 0.005
    assert isinstance(sc["circle"].path.shape, pinvsc.paths.Circle) and sc["circle"].path.shape.radius == 0.04
    poses = sc["poses"].path
    assert isinstance(poses.shape, pinvsc.paths.Poses) and poses.file == (tmp_path / "poses.csv").resolve()
    # a timed file: its own times, no profile; a data path follows its rotations by default
    assert poses.duration is None and poses.profile is None and poses.orientation == "follow"
    assert sc["joints"].path.orientation == "follow" and sc["circle"].path.orientation == "hold"
    assert list(PATH_KINDS) == pinvsc.paths.PATHS.aliases  # the kinds are the registry's scenario names


def test_the_kinds_keys_are_the_path_classes_own():
    """PATH_KINDS is read from the classes (Path.scenario_keys), and gives the keys the format documents."""
    from pinvsc.paths import PATHS

    assert {k: set(v) for k, v in PATH_KINDS.items()} == {
        "line": {"start", "end", "offset", "tool_rpy"}, "waypoints": {"points", "blend_radius", "tool_rpy"},
        "circle": {"center", "radius", "normal", "turns", "start_angle", "tool_rpy"},
        "poses": {"file"}, "joints": {"file"}}
    assert all(PATH_KINDS[k] == PATHS.get(k).scenario_keys() for k in PATH_KINDS)


def test_every_kind_builds_on_its_own_geometry(built):
    arm, ref, _, _ = built["circle"]
    x = tool_positions(arm, ref)
    center = np.array([0.24, 0.0, 0.0])
    assert np.abs(np.linalg.norm(x - center, axis=1) - 0.04).max() < 1e-6  # on the circle
    assert np.abs(x[:, 1]).max() < 1e-6 and ref.duration == 2.0  # in its plane (normal y)
    arm, ref, _, _ = built["waypoints"]
    x = tool_positions(arm, ref)
    assert np.abs(x[:, 1]).max() < 1e-6 and np.abs(x - ref.sample(np.linspace(0, 2, 200))["x"]).max() < 1e-6
    assert x[:, 0].max() == pytest.approx(0.24, abs=1e-6) and x[:, 2].max() == pytest.approx(0.04, abs=1e-6)
    # the held orientation: the tool points down all along (tool_rpy)
    rot = np.array([arm.tool_pose(q).rotation for q in ref.q_knots])
    assert np.abs(rot - ref.rotation).max() < 1e-6 and ref.orientation == "hold"


def test_poses_follow_their_rotations_and_joint_rows_are_the_joints(built):
    arm, ref, _, _ = built["poses"]
    assert ref.orientation == "follow" and ref.profile == "timed" and ref.duration == 2.0
    r = ref.sample(np.array([0.0, 2.0]))
    turn = np.degrees(np.arccos((np.trace(r["R"][0].T @ r["R"][1]) - 1) / 2))
    assert turn == pytest.approx(10.0, abs=1e-6)  # the file's 10 deg about y
    q_end = ref.sample(np.array([2.0]))["q"][0]
    np.testing.assert_allclose(arm.tool_pose(q_end).rotation, r["R"][1], atol=1e-6)
    arm, ref, _, _ = built["joints"]
    assert ref.duration == 1.0 and ref.profile == "timed"
    np.testing.assert_allclose(ref.sample(np.array([0.5]))["q"][0], [1.25, -2.40, -0.40], atol=1e-12)


def test_untimed_poses_take_a_duration(tmp_path):
    files = {"p.csv": csv_text("x,y,z,qw,qx,qy,qz", pose_rows(timed=False))}
    sc = load_scenario(scenario(tmp_path, f'kind = "poses"\nfile = "p.csv"\nduration = 1.5\n'
                                          f'profile = "quintic"\n{Q0}', files=files))
    arm, ref, _, _ = sc.build()
    assert ref.duration == 1.5 and ref.profile == "quintic" and ref.orientation == "follow"
    free = load_scenario(scenario(tmp_path, f'kind = "poses"\nfile = "p.csv"\norientation = "free"\n{Q0}',
                                  "f.toml", files)).build()[1]
    assert free.orientation == "free" and free.duration > 0  # "shortest" by default
    assert np.abs(tool_positions(arm, free)[:, 1]).max() < 1e-6


def test_two_waypoints_are_the_line(tmp_path):
    line = load_scenario(scenario(tmp_path, PATHS["line"], "l.toml")).build()[1]
    two = load_scenario(scenario(tmp_path, 'kind = "waypoints"\npoints = [[0.2, 0.0, 0.0], [0.2, 0.0, 0.05]]\n'
                                           f'duration = 1.0\n{Q0}\n{DOWN}', "w.toml")).build()[1]
    t = np.linspace(0.0, 2.0, 300)
    a, b = line.sample(t), two.sample(t)
    for key in ("x", "q", "qd", "qdd"):
        np.testing.assert_allclose(b[key], a[key], atol=1e-9, rtol=0)
    assert two.hold == line.hold


def test_the_default_kind_is_todays_line(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(PAPER_TEXT.replace("[path]", '[path]\nkind = "line"', 1))
    _, r, _, _ = load_scenario(path).build()
    _, bundled, _, _ = load_scenario(bundled_scenario()).build()
    assert r.q_knots.tolist() == bundled.q_knots.tolist() and r.dq_ds_knots.tolist() == bundled.dq_ds_knots.tolist()
    assert r.duration == bundled.duration == 4.44 and isinstance(r.path, pinvsc.paths.Line)
    # pinned before the [path] kinds (the bundled scenario's reference, built by line_reference then)
    assert float(bundled.q_knots.sum()) == -315.73006168577535


@pytest.mark.parametrize("kind", list(PATHS))
def test_write_back_round_trips_every_kind(tmp_path, kind):
    src = tmp_path / "src"
    src.mkdir()
    sc = load_scenario(scenario(src, PATHS[kind]))
    tuned = tmp_path / "elsewhere" / "tuned.toml"  # another folder: [path] file is written absolute
    tuned.parent.mkdir()
    tuned.write_text(toml_text(tuned_scenario(sc, sc.controller)))
    back = load_scenario(tuned)
    assert back.path == sc.path
    arm = sc.build_arm()
    a, b = sc.build_reference(arm), back.build_reference(arm)
    assert a.q_knots.tolist() == b.q_knots.tolist() and (a.duration, a.hold, a.orientation, a.profile) == (
        b.duration, b.hold, b.orientation, b.profile)
    if kind in ("poses", "joints"):
        assert Path(tomllib.loads(tuned.read_text())["path"]["file"]).is_absolute()


# ------------------------------------------------------------------ bad input names the key
def _pose_csv(rows, header="t,x,y,z,qw,qx,qy,qz"):
    return {"bad.csv": csv_text(header, rows)}


BAD_ROWS = pose_rows()
UNIT_OFF = [r if i != 2 else r[:4] + [r[4] * 1.1] + r[5:] for i, r in enumerate(BAD_ROWS)]
TIME_BACK = [r if i != 3 else [0.4] + r[1:] for i, r in enumerate(BAD_ROWS)]
WAY = 'kind = "waypoints"\nduration = 1.0\n'
CIRCLE = 'kind = "circle"\ncenter = [0.24, 0.0, 0.0]\nduration = 1.0\n'
POSES = 'kind = "poses"\nfile = "bad.csv"\n'


@pytest.mark.parametrize("path_text, files, match", [
    (WAY + "points = [[0.2, 0.0, 0.0]]", None, r"\[path\] points: points has 1 point\(s\); a path needs at least 2"),
    (WAY + "points = [[0.2, 0.0, 0.0], [0.2, 0.0, 0.0]]", None, r"\[path\] points: points 0 and 1 coincide"),
    (WAY + "points = [[0.2, 0.0], [0.2, 0.0, 0.1]]", None, r"\[path\] points\[0\] has 2 values; give 3"),
    (WAY + "points = [0.2, 0.0, 0.1]", None, r"\[path\] points: points must be a list of \[x, y, z\] points"),
    (WAY + "points = [[0.2, 0.0, 0.0], [0.3, 0.0, 0.0], [0.3, 0.0, 0.1]]", None,
     r"\[path\] points: points\[1\] .* is a corner .* give blend_radius > 0"),
    (WAY + "points = [[0.2, 0.0, 0.0], [0.3, 0.0, 0.0]]\nblend_radius = -0.01", None, r"\[path\] blend_radius"),
    (WAY, None, r"\[path\] points is required for kind = 'waypoints'"),
    (CIRCLE + "radius = 0.0", None, r"\[path\] radius: radius=0.0 is not valid: it must be a finite number > 0"),
    (CIRCLE + "radius = -0.04", None, r"\[path\] radius: radius=-0.04 is not valid: it must be a finite number > 0"),
    (CIRCLE + "radius = 0.04\nnormal = [0.0, 0.0, 0.0]", None, r"\[path\] normal: normal=\[0.0, 0.0, 0.0\] is zero"),
    (CIRCLE + "radius = 0.04\nturns = 0", None, r"\[path\] turns: turns=0"),
    (CIRCLE + "radius = 0.04\nnormal = [0.0, 1.0]", None, r"\[path\] normal has 2 values; give 3"),
    ('kind = "circle"\nradius = 0.04', None, r"\[path\] center is required for kind = 'circle'"),
    (POSES, _pose_csv(BAD_ROWS, "t,x,y,z,qw,qx,qy"), r"\[path\] file = 'bad.csv': poses file .*line 2: 8 values"),
    (POSES, _pose_csv(BAD_ROWS, "t,x,y,z,w,qx,qy,qz"), r"\[path\] file = 'bad.csv': .*header 't,x,y,z,w,qx,qy,qz'; "
                                                          r"expected 't,x,y,z,qw,qx,qy,qz'"),
    (POSES, {"bad.csv": "t,x,y,z,qw,qx,qy,qz\n0,0.2,0,0,1,0,0,zero\n"},
     r"\[path\] file = 'bad.csv': .*line 2, column 'qz': 'zero' is not a number"),
    (POSES, {"bad.csv": ""}, r"\[path\] file = 'bad.csv': poses file .* is empty"),
    (POSES, _pose_csv(UNIT_OFF), r"\[path\] file = 'bad.csv': the quaternion of pose line 4 of .*bad.csv' has norm"),
    (POSES, _pose_csv(TIME_BACK), r"\[path\] file = 'bad.csv': times must increase: line 5 has t = 0.4 s"),
    ('kind = "poses"', None, r"\[path\] file is required for kind = 'poses': a CSV file relative to the scenario, read by "
     r"Poses.from_csv: Poses from a CSV with the header t,x,y,z"),
    ('kind = "poses"\nfile = "none.csv"', None, r"\[path\] file = 'none.csv': poses file .* does not exist"),
    ('kind = "poses"\nfile = 3', None, r"\[path\] file = 3 must be a file name"),
    ('kind = "joints"\nfile = "bad.csv"', {"bad.csv": "x,q1\n0,1\n1,2\n"}, r"\[path\] file = 'bad.csv': joint "
                                                                           r"trajectory file .*header 'x,q1'"),
    ('kind = "joints"\nfile = "bad.csv"', {"bad.csv": "t,q1\n0,1\n0,2\n"}, r"times must increase: line 3"),
])
def test_a_bad_path_value_names_the_key(tmp_path, path_text, files, match):
    with pytest.raises(ScenarioError, match=match) as info:
        load_scenario(scenario(tmp_path, path_text, files=files))
    assert str(info.value).startswith("s.toml: [path]")


@pytest.mark.parametrize("path_text, match", [
    ('kind = "spiral"', r"\[path\] kind = 'spiral'; valid: " + ", ".join(pinvsc.paths.PATHS.aliases) + ", path/to/file.py:ClassName"),
    ("kind = 3", r"\[path\] kind = 3; valid: line"),
    (CIRCLE + "radius = 0.04\npoints = [[0.0, 0.0, 0.0]]",
     r"\[path\] points: not a key of kind = 'circle'; kind = 'circle' takes kind, duration, profile, blend, q0, "
     r"hold, orientation, center, radius, normal, start_angle, turns, tool_rpy"),
    ('kind = "line"\nend = [0.2, 0.0, 0.1]\nradius = 0.04', r"\[path\] radius: not a key of kind = 'line'"),
    (POSES + DOWN, r"\[path\] tool_rpy: not a key of kind = 'poses'; kind = 'poses' takes .*, file$"),
    (WAY + "points = [[0.2, 0.0, 0.0], [0.3, 0.0, 0.0]]\nend = [0.0, 0.0, 0.0]", r"\[path\] end: not a key of kind"),
    (CIRCLE + 'radius = 0.04\norientation = "follow"',
     r"\[path\] orientation = 'follow': a circle prescribes no tool orientation to follow; valid for kind = "
     r"'circle': hold, free"),
    ('kind = "joints"\nfile = "joints.csv"\norientation = "hold"',
     r"\[path\] orientation = 'hold': a joint trajectory's tool orientation is its own"),
    (POSES + 'orientation = "sideways"', r"\[path\] orientation = 'sideways'; valid: hold, free, follow"),
    ('kind = "poses"\nfile = "poses.csv"\nduration = 2.0', r"\[path\] duration: the poses file is timed "
                                                          r"\(its times last 2 s\).*remove duration"),
    ('kind = "joints"\nfile = "joints.csv"\nprofile = "quintic"', r"\[path\] profile: the joints file is timed"),
    (CIRCLE + "radius = 0.04\n" + DOWN + '\norientation = "free"', r"\[path\] tool_rpy: a tool orientation with"),
])
def test_a_key_of_another_kind_or_mode_is_refused(tmp_path, path_text, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(scenario(tmp_path, path_text.replace("bad.csv", "poses.csv")))


def test_a_pose_out_of_reach_names_its_row(tmp_path):
    rows = pose_rows()
    rows[3] = [rows[3][0], 0.65, 0.0, 0.0375] + rows[3][4:]  # line 5: beyond the 0.6 m arm's reach
    sc = load_scenario(scenario(tmp_path, POSES + Q0, files=_pose_csv(rows)))
    with pytest.raises(TrajectoryError, match=r"leaves the workspace: .*between the poses on lines 4 and 5 of '.*bad.csv'"):
        sc.build()


def test_a_joint_file_for_another_arm_names_the_file(tmp_path):
    sc = load_scenario(scenario(tmp_path, 'kind = "joints"\nfile = "j.csv"',
                                files={"j.csv": "t,q1,q2\n0,0,0\n1,0.1,0.1\n"}))
    with pytest.raises(ScenarioError, match=r"s.toml: \[path\] file: the joint trajectory has 2 joint columns; "
                                            r"the arm has 3"):
        sc.build()


def test_every_kind_key_is_a_path_key():
    from pinvsc.scenario.schema import SECTIONS

    keys = set(PATH_COMMON).union(*PATH_KINDS.values())
    assert keys == set(SECTIONS["path"])
    assert SECTIONS["path"][:2] == ("start", "end")  # "unknown key; valid: start, end, ..." as before


# ------------------------------------------------------------------ pinvsc init --path
def _init(tmp_path, urdf, tool, kind, **kw):
    lines = []
    out = pinvsc.init_scenario(urdf, tool, tmp_path / f"{kind}.toml", path=kind, log=lines.append, **kw)
    return out, lines[-1]


@pytest.mark.parametrize("urdf, tool, kw", [
    ("paper_arm", "tool", {}),
    ("ur5", "tool0", {"drives": "auto", "q0": [3.2059, -0.1869, 1.3113, -2.2974, 4.8992, -2.9442]}),
    ("so101", "gripper_frame_link", {"drives": "auto"}),  # 5 moving joints: orientation free
], ids=["paper_arm", "ur5", "so101"])
def test_init_writes_a_circle_and_a_square_that_build(tmp_path, urdf, tool, kw):
    so101 = Path(__file__).resolve().parents[1] / "examples" / "arms" / "so101" / "so101_new_calib.urdf"
    urdf = {"paper_arm": str(pinvsc.paper_arm_urdf()), "so101": str(so101)}.get(urdf, urdf)
    out, said = _init(tmp_path, urdf, tool, "circle", **kw)
    text = out.read_text()
    data = tomllib.loads(text)["path"]
    assert data["kind"] == "circle" and data["radius"] == 0.04 and data["duration"] >= 2.0
    assert "tool circle of radius 0.04 m" in said and "# [m] world; the circle starts at the tool at q0" in text
    arm, ref, _, _ = load_scenario(out).build()
    assert ref.orientation == ("hold" if arm.nv >= 6 else "free") == data["orientation"]
    x = tool_positions(arm, ref)
    c, n = np.array(data["center"]), np.array(data["normal"])
    assert np.abs(np.linalg.norm(x - c, axis=1) - 0.04).max() < 1e-6 and np.abs((x - c) @ n).max() < 1e-6
    np.testing.assert_allclose(x[0], arm.tool_position(np.array(data["q0"])), atol=2e-6)  # from the tool at q0
    out, said = _init(tmp_path, urdf, tool, "square", **kw)
    data = tomllib.loads(out.read_text())["path"]
    pts = np.array(data["points"])
    assert data["kind"] == "waypoints" and pts.shape == (5, 3) and data["blend_radius"] == 0.005
    assert np.array_equal(pts[0], pts[-1])  # closed
    np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), 0.04, atol=2e-6)
    arm, ref, _, _ = load_scenario(out).build()
    normal = np.cross(pts[1] - pts[0], pts[3] - pts[0])
    x = tool_positions(arm, ref)
    assert np.abs((x - pts[0]) @ (normal / np.linalg.norm(normal))).max() < 1e-6  # in its plane
    assert ref.duration >= 1.0 and round(ref.duration * 10) == ref.duration * 10  # a round duration


def test_init_path_flags_are_checked(tmp_path):
    from pinvsc.cli import main

    urdf = str(pinvsc.paper_arm_urdf())
    with pytest.raises(ScenarioError, match=r"--path 'spiral'; valid: line, circle, square"):
        pinvsc.init_scenario(urdf, "tool", tmp_path / "a.toml", path="spiral")
    with pytest.raises(ScenarioError, match=r"--length and --direction shape the tool line \(--path line\)"):
        pinvsc.init_scenario(urdf, "tool", tmp_path / "a.toml", path="circle", direction="+x")
    assert main(["init", "--urdf", urdf, "--tool-frame", "tool", "--path", "square", "-o",
                 str(tmp_path / "sq.toml")]) == 0
    assert tomllib.loads((tmp_path / "sq.toml").read_text())["path"]["kind"] == "waypoints"
    assert main(["init", "--urdf", urdf, "--tool-frame", "tool", "--path", "circle", "--length", "0.1", "-o",
                 str(tmp_path / "c.toml")]) != 0
    assert not (tmp_path / "c.toml").exists()


def test_init_line_is_unchanged(tmp_path):
    # the default path writes today's file (examples/arms/ur5/ur5.toml was written so)
    committed = Path(__file__).resolve().parents[1] / "examples" / "arms" / "ur5" / "ur5.toml"
    out, said = _init(tmp_path, "ur5", "tool0", "line", drives="auto")
    assert out.read_text() == committed.read_text()
    assert re.search(r"tool line 0.08 m along \+y in 1 s, orientation hold", said)



# ------------------------------------------------------------------ fuzz: random bad values, no raw traceback
from datetime import date, timedelta  # noqa: E402

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

# values a TOML file can hold that no [path] key takes (no key is a table or a date, every number is finite)
NO_KEY_TAKES = [math_nan := float("nan"), float("inf"), -float("inf"), {}, {"x": 1.0}, date(2024, 1, 1),
                [math_nan], [[0.2, 0.0, math_nan], [0.3, 0.0, 0.0]], [float("inf"), 0.0, 0.0]]
MAYBE = st.one_of(
    st.sampled_from([0, 0.0, -1.0, 1e300, -1e-9, 3, True, False, "", "shortest", "line", "free", "follow",
                     "poses.csv", "joints.csv", "../s.toml", "nope.csv", ".", [], [0.0], [0.2, 0.0, 0.0],
                     [[0.2, 0.0, 0.0]], [[0.2, 0.0, 0.0], [0.2, 0.0, 0.0]], [[0.2, 0.0, 0.0], [0.24, 0.0, 0.03]],
                     [0.0, 0.0, 0.0], [0.0, 1e-300, 0.0], [[1, 2], [3]], ["a", "b", "c"], [1.23, -2.46]]),
    st.floats(-10.0, 10.0, allow_nan=False),
    st.text(max_size=5),
    st.lists(st.floats(-1.0, 1.0, allow_nan=False), max_size=4),
)
BAD_VALUE = st.one_of(st.sampled_from(NO_KEY_TAKES).map(lambda v: (True, v)), MAYBE.map(lambda v: (False, v)))
KIND_KEY = st.sampled_from([(kind, key) for kind in PATHS for key in PATH_COMMON + PATH_KINDS[kind]])


@pytest.fixture(scope="module")
def fuzz_files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    return {kind: scenario(tmp, text, f"{kind}.toml") for kind, text in PATHS.items()}


@settings(max_examples=200, derandomize=True, deadline=timedelta(seconds=20), database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(kind_key=KIND_KEY, value=BAD_VALUE, other_kind=st.sampled_from(list(PATHS)))
def test_fuzz_path_keys_give_only_pinvsc_errors(fuzz_files, kind_key, value, other_kind):
    """One [path] key of one kind set to a random value (or a key of another kind): the scenario loads and
    builds, or a PinvscError says why; a value no key takes is refused."""
    kind, key = kind_key
    must_refuse, value = value
    if key == "kind" and not must_refuse and not isinstance(value, str):
        value = other_kind  # another kind's name: the file's keys then belong to the wrong kind, mostly
    overrides = {f"path.{key}": value}
    try:
        sc = load_scenario(fuzz_files[kind], overrides)
        sc.build()
        refused = False
    except PinvscError:
        refused = True
    if must_refuse:
        assert refused, f"[path] {key} = {value!r} (kind = {kind!r}) was accepted"
