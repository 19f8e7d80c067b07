"""The path shapes of issue 20: geometry, timing within the limits, the orientation modes, bad input."""

from __future__ import annotations

import pickle
from pathlib import Path as FilePath

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import pinvsc
from pinvsc.errors import ParameterError, TrajectoryError
from pinvsc.paths import PATHS, Circle, JointTrajectory, Line, Poses, Waypoints
from pinvsc.paths.protocol import path_from_description

ROOT = FilePath(__file__).resolve().parents[1]
UR5_Q0 = np.array([3.2059, -0.1869, 1.3113, -2.2974, 4.8992, -2.9442])


@pytest.fixture(scope="module")
def ur5():
    return pinvsc.load_scenario(ROOT / "examples/arms/ur5/ur5.toml").build_arm()


@pytest.fixture(scope="module")
def p0(ur5):
    return ur5.tool_position(UR5_Q0)


def _fk_rotations(arm, q):
    return np.array([arm.tool_pose(qi).rotation for qi in q])


def _angles(Ra, Rb):
    return Rotation.from_matrix(np.einsum("kji,kjl->kil", Ra, Rb)).magnitude()


# ------------------------------------------------------------------ geometry
@pytest.mark.parametrize("path", [
    Circle([0.1, 0.2, 0.3], 0.04, [0.3, -0.2, 1.0], start_angle=0.4, turns=1.0),
    Circle([0.0, 0.0, 0.0], 0.5, [1.0, 0.0, 0.0], turns=-0.25),
    Waypoints([[0, 0, 0], [0.04, 0, 0], [0.04, 0.04, 0], [0, 0.04, 0.01]], blend_radius=0.01),
    Poses([[0, 0, 0], [0.02, 0.01, 0], [0.05, 0.0, 0.01]], [[1, 0, 0, 0], [0.9962, 0, 0, 0.0872], [0.9848, 0, 0, 0.1736]]),
], ids=["circle", "arc", "waypoints", "poses"])
def test_tangent_and_angular_rate_are_the_derivatives(path):
    s = np.linspace(0.01, 0.99, 37)
    h = 1e-6
    num = (path.position(s + h) - path.position(s - h)) / (2 * h)
    assert np.allclose(path.tangent(s), num, atol=1e-6 * max(1.0, path.length))
    assert path.position(0.3).shape == (3,) and path.position(s).shape == (37, 3)
    if path.rotation(0.5) is not None:
        R = path.rotation(s)
        dR = Rotation.from_matrix(np.einsum("kij,kjl->kil", path.rotation(s + h), np.transpose(R, (0, 2, 1))))
        assert np.allclose(path.angular_rate(s), dR.as_rotvec() / h, atol=1e-4)


def test_circle_geometry_arc_length_and_arc():
    c = Circle([0.1, 0.2, 0.3], 0.04, [0, 0, 2.0], start_angle=np.pi / 2)
    s = np.linspace(0, 1, 200)
    p = c.position(s)
    assert np.allclose(np.linalg.norm(p - c.center, axis=1), 0.04, atol=1e-15)
    assert np.allclose(p[:, 2], 0.3)
    assert np.allclose(p[0], [0.1, 0.24, 0.3]) and np.allclose(p[0], p[-1])
    assert np.allclose(np.linalg.norm(c.tangent(s), axis=1), c.length)  # s is proportional to arc length
    quarter = Circle([0, 0, 0], 1.0, [0, 0, 1], turns=0.25)
    assert quarter.length == pytest.approx(np.pi / 2)
    assert np.allclose(quarter.position(1.0), [0, 1, 0], atol=1e-15)  # counter-clockwise seen from +z


def test_waypoints_blend_within_radius_and_breakpoints():
    pts = np.array([[0, 0, 0], [0.04, 0, 0], [0.04, 0.04, 0], [0, 0.04, 0], [0, 0, 0]], float)
    w = Waypoints(pts, blend_radius=0.005)
    s = np.linspace(0, 1, 20001)
    p = w.position(s)
    assert np.abs(p[:, 2]).max() == 0.0
    for corner in pts[1:-1]:
        d = np.linalg.norm(p - corner, axis=1).min()  # the tool rounds the corner, within the blend radius
        assert 0.001 < d < 0.005
    # arc length: 4 sides of 4 cm, each 90 deg corner cut by 2 x 5 mm and rounded by a quarter circle of 5 mm
    assert w.length == pytest.approx(0.16 - 3 * (0.01 - np.pi / 2 * 0.005), rel=1e-12)
    assert np.allclose(np.linalg.norm(w.tangent(s), axis=1), w.length)
    b = w.breakpoints()
    assert len(b) == 6 and np.all(np.diff(b) > 0)
    assert np.allclose(w.tangent(b - 1e-9), w.tangent(b + 1e-9), atol=1e-5)  # tangent continuous at the blends


def test_two_waypoints_give_todays_line_reference(ur5, p0):
    end = p0 + [0.0, 0.08, 0.0]
    line = pinvsc.line_reference(ur5, p0, end, 1.0, q0=UR5_Q0)
    way = pinvsc.path_reference(ur5, Waypoints([p0, end]), 1.0, q0=UR5_Q0)
    t = np.linspace(0, line.horizon, 777)
    a, b = line.sample(t), way.sample(t)
    for key in a:
        assert np.max(np.abs(a[key] - b[key])) <= 1e-9, key


def test_circle_reference_lies_on_its_circle_and_plane(ur5, p0):
    normal = np.array([0.0, 0.0, 1.0])
    c = Circle(p0 - [0.04, 0.0, 0.0], 0.04, normal)
    ref = pinvsc.path_reference(ur5, c, 2.0, q0=UR5_Q0)
    r = ref.sample(np.linspace(0, 2.0, 200))
    for x in (r["x"], ur5.tool_position(r["q"])):  # the path, and the tool on the joint reference
        assert np.abs(np.linalg.norm(x - c.center, axis=1) - 0.04).max() < 1e-6
        assert np.abs((x - c.center) @ normal).max() < 1e-6
    assert _angles(r["R"], _fk_rotations(ur5, r["q"])).max() < 1e-6  # held
    assert np.allclose(r["R"], ref.rotation)


def test_square_reference_lies_in_its_plane_and_shortest_is_at_the_limit(ur5, p0):
    pts = [p0, p0 + [0.04, 0, 0], p0 + [0.04, 0.04, 0], p0 + [0, 0.04, 0], p0]
    ref = pinvsc.path_reference(ur5, Waypoints(pts, blend_radius=0.005), "shortest", q0=UR5_Q0)
    r = ref.sample(np.linspace(0, ref.duration, 200))
    for x in (r["x"], ur5.tool_position(r["q"])):
        assert np.abs(x[:, 2] - p0[2]).max() < 1e-6
    qd = ref.sample(np.linspace(0, ref.duration, 4001))["qd"]
    ratio = np.abs(qd).max(axis=0) / ur5.velocity_limits
    assert ratio.max() == pytest.approx(1.0, abs=1e-3)  # "shortest": one joint at its velocity limit
    assert ref.hold == pinvsc.paths.timing.default_hold(ref.duration)
    with pytest.raises(TrajectoryError, match="velocity limit"):
        pinvsc.path_reference(ur5, Waypoints(pts, blend_radius=0.005), 0.5 * ref.duration, q0=UR5_Q0)


# ----------------------------------------------------------- orientations
def _turning_poses(arm, p0, degrees=20.0, n=10, times=None):
    R0 = Rotation.from_matrix(arm.tool_pose(UR5_Q0).rotation)
    rots = [R0 * Rotation.from_rotvec([0, 0, np.radians(degrees) * i / (n - 1)]) for i in range(n)]
    pos = np.array([p0 + [0.0, 0.05 * i / (n - 1), 0.0] for i in range(n)])
    return Poses(pos, np.array([np.roll(r.as_quat(), 1) for r in rots]), times)


def test_poses_follow_turns_the_tool_about_its_axis(ur5, p0):
    ref = pinvsc.path_reference(ur5, _turning_poses(ur5, p0), 2.0, q0=UR5_Q0)
    assert ref.orientation == "follow"
    r = ref.sample(np.linspace(0, ref.horizon, 300))
    fk = _fk_rotations(ur5, r["q"])
    assert _angles(r["R"], fk).max() < 1e-6
    turn = Rotation.from_matrix(fk[0].T @ fk[-1])
    assert turn.magnitude() == pytest.approx(np.radians(20), abs=1e-6)
    assert np.allclose(turn.as_rotvec() / turn.magnitude(), [0, 0, 1], atol=1e-6)  # about the tool's z
    assert np.abs(ur5.tool_position(r["q"])[:, 0] - p0[0]).max() < 1e-6  # the positions stay on their line


def test_hold_and_free_ignore_the_poses_rotations(ur5, p0):
    poses = _turning_poses(ur5, p0)
    held = pinvsc.path_reference(ur5, poses, 2.0, q0=UR5_Q0, orientation="hold")
    r = held.sample(np.linspace(0, 2, 50))
    assert _angles(np.broadcast_to(held.rotation, r["R"].shape), _fk_rotations(ur5, r["q"])).max() < 1e-6
    free = pinvsc.path_reference(ur5, poses, 2.0, q0=UR5_Q0, orientation="free")
    rf = free.sample(np.linspace(0, 2, 50))
    assert np.abs(ur5.tool_position(rf["q"]) - rf["x"]).max() < 1e-6
    with pytest.raises(ParameterError, match="prescribes no tool orientation"):
        pinvsc.path_reference(ur5, Line(p0, p0 + [0, 0.05, 0]), 1.0, q0=UR5_Q0, orientation="follow")


def test_timed_poses_keep_their_times(ur5, p0):
    poses = _turning_poses(ur5, p0, times=np.linspace(1.0, 3.0, 10) ** 1.1)
    ref = pinvsc.path_reference(ur5, poses, q0=UR5_Q0)
    assert ref.profile == "timed" and ref.duration == pytest.approx(poses.times[-1] - poses.times[0])
    r = ref.sample(poses.times - poses.times[0])
    assert np.allclose(r["x"], poses.positions, atol=1e-12)
    assert np.abs(r["xd"][[0, -1]]).max() < 1e-12  # the position spline starts and ends at rest
    with pytest.raises(ParameterError, match="timed"):
        pinvsc.path_reference(ur5, poses, 2.0, q0=UR5_Q0)
    with pytest.raises(ParameterError, match="profile"):
        pinvsc.path_reference(ur5, poses, profile="quintic", q0=UR5_Q0)
    with pytest.raises(ParameterError, match="timed"):
        pinvsc.shortest_duration(ur5, poses)


def test_poses_csv_and_its_errors(ur5, p0, tmp_path):
    poses = _turning_poses(ur5, p0)
    rows = np.hstack([poses.positions, poses.quaternions])
    f = tmp_path / "poses.csv"
    f.write_text("x,y,z,qw,qx,qy,qz\n" + "\n".join(",".join(f"{v:.12g}" for v in row) for row in rows) + "\n")
    back = Poses.from_csv(f)
    assert back.times is None and np.allclose(back.positions, poses.positions)
    timed = tmp_path / "timed.csv"
    timed.write_text("t,x,y,z,qw,qx,qy,qz\n" + "\n".join(
        f"{0.2 * i:g}," + ",".join(f"{v:.12g}" for v in row) for i, row in enumerate(rows)))
    assert Poses.from_csv(timed).duration == pytest.approx(1.8)

    def bad(text, match):
        g = tmp_path / "bad.csv"
        g.write_text(text)
        with pytest.raises(ParameterError, match=match):
            Poses.from_csv(g)

    bad("x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,1\n1,0,0,0,0,0,1\n", "expected 't,x,y,z,qw,qx,qy,qz'")
    bad("x,y,z,qw,qx,qy,qz\n0,0,0,1,0,0,0\n1,0,zero,1,0,0,0\n", r"line 3, column 'z': 'zero' is not a number")
    bad("x,y,z,qw,qx,qy,qz\n0,0,0,1,0,0,0\n1,0,0,1,0,0\n", "line 3: 6 values")
    bad("x,y,z,qw,qx,qy,qz\n0,0,0,1,0,0,0\n1,0,0,0.5,0.5,0,0\n", r"line 3 of .* has norm 0.707")
    bad("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n1,1,0,0,1,0,0,0\n1,2,0,0,1,0,0,0\n", "must increase: line 4")
    bad("x,y,z,qw,qx,qy,qz\n0,0,0,1,0,0,0\n", "at least 2")
    bad("x,y,z,qw,qx,qy,qz\n0,0,0,1,0,0,0\n0,0,0,1,0,0,0\n", "same pose")
    with pytest.raises(ParameterError, match="does not exist"):
        Poses.from_csv(tmp_path / "missing.csv")
    far = rows.copy()
    far[6, :3] += [3.0, 0, 0]  # 3 m away: out of the UR5's reach
    f.write_text("x,y,z,qw,qx,qy,qz\n" + "\n".join(",".join(f"{v:.12g}" for v in row) for row in far))
    with pytest.raises(TrajectoryError, match=r"between the poses on lines 7 and 8 of '.*poses.csv'\) is not reachable"):
        pinvsc.path_reference(ur5, Poses.from_csv(f), 2.0, q0=UR5_Q0)


# ---------------------------------------------------------- joint rows
def test_joint_trajectory_rows_csv_and_its_tool_path(ur5, tmp_path):
    q = np.array([UR5_Q0, UR5_Q0 + 0.1, UR5_Q0 + 0.05])
    jt = JointTrajectory([0.0, 1.0, 2.5], q)
    ref = pinvsc.path_reference(ur5, jt)
    assert (ref.profile, ref.duration, ref.orientation) == ("timed", 2.5, "follow")
    r = ref.sample(np.array([0.0, 1.0, 2.5, 3.0]))
    assert np.allclose(r["q"], np.vstack([q, q[-1]]), atol=1e-12)
    assert np.allclose(r["x"], ur5.tool_position(r["q"]), atol=1e-12)
    assert _angles(r["R"], _fk_rotations(ur5, r["q"])).max() < 1e-9
    assert np.abs(r["qd"][[0, 2, 3]]).max() < 1e-9  # at rest at both ends (clamped spline), and in the hold
    names = list(ur5.joint_names)
    f = tmp_path / "joints.csv"
    order = names[::-1]
    f.write_text("t," + ",".join(order) + "\n" + "\n".join(
        f"{t}," + ",".join(f"{v:.15g}" for v in row[::-1]) for t, row in zip([0, 1, 2.5], q)))
    again = pinvsc.path_reference(ur5, JointTrajectory.from_csv(f))
    assert np.allclose(again.q_knots, ref.q_knots)
    f.write_text("t,q1,q2\n0,0,0\n1,0.1,0.1\n")
    with pytest.raises(ParameterError, match="2 joint columns; the arm has 6"):
        pinvsc.path_reference(ur5, JointTrajectory.from_csv(f))
    f.write_text("t," + ",".join(["nope"] + names[1:]) + "\n0" + ",0" * 6 + "\n1" + ",0.1" * 6 + "\n")
    with pytest.raises(ParameterError, match="nope"):
        pinvsc.path_reference(ur5, JointTrajectory.from_csv(f))
    with pytest.raises(ParameterError, match="follow"):
        pinvsc.path_reference(ur5, jt, orientation="hold")
    with pytest.raises(ParameterError, match="must increase"):
        JointTrajectory([0.0, 1.0, 1.0], q)
    copy = pickle.loads(pickle.dumps(ref))
    assert np.allclose(copy.sample(np.array([1.7]))["x"], ref.sample(np.array([1.7]))["x"])


# --------------------------------------------------------- other arms, bad input
def test_five_joint_arm_follows_waypoints_free():
    arm = pinvsc.load_scenario(ROOT / "examples/arms/so101/so101.toml").build_arm()
    sc = pinvsc.load_scenario(ROOT / "examples/arms/so101/so101.toml")
    q0 = np.array(sc.path.q0)
    p = arm.tool_position(q0)
    path = Waypoints([p, p + [0.0, 0.0, 0.03], p + [0.0, 0.03, 0.03]], blend_radius=0.01)
    ref = pinvsc.path_reference(arm, path, "shortest", q0=q0, orientation="free")
    r = ref.sample(np.linspace(0, ref.duration, 200))
    assert np.abs(arm.tool_position(r["q"]) - r["x"]).max() < 1e-6
    with pytest.raises(TrajectoryError, match="not reachable with the tool orientation kept constant"):
        pinvsc.path_reference(arm, path, 1.0, q0=q0, orientation="hold")


@pytest.mark.parametrize("make, match", [
    (lambda: Waypoints([[0, 0, 0]]), "at least 2"),
    (lambda: Waypoints([[0, 0, 0], [0, 0, 0], [1, 0, 0]]), r"points 0 and 1 coincide"),
    (lambda: Waypoints([[0, 0], [1, 0]]), r"\[x, y, z\]"),
    (lambda: Waypoints([[0, 0, 0], [1, 0, np.nan]]), "finite"),
    (lambda: Waypoints([[0, 0, 0], [1, 0, 0], [1, 1, 0]]), r"points\[1\].*corner.*blend_radius > 0"),
    (lambda: Waypoints([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], blend_radius=0.6),
     r"blend_radius=0.6 m is too large for the 1 m segment from points\[1\] to points\[2\]"),
    (lambda: Waypoints([[0, 0, 0], [1, 0, 0], [1, 1, 0]], blend_radius=1.5), "too large"),
    (lambda: Waypoints([[0, 0, 0], [1, 0, 0], [0, 0, 0]], blend_radius=0.1), "turns back"),
    (lambda: Waypoints([[0, 0, 0], [1, 0, 0]], blend_radius=-1), "blend_radius"),
    (lambda: Circle([0, 0, 0], 0.0, [0, 0, 1]), "radius"),
    (lambda: Circle([0, 0, 0], -0.1, [0, 0, 1]), "radius"),
    (lambda: Circle([0, 0, 0], 0.1, [0, 0, 0]), "normal.*zero"),
    (lambda: Circle([0, 0, 0], 0.1, [0, 0, 1], turns=0), "turns"),
    (lambda: Circle([0, 0], 0.1, [0, 0, 1]), "center"),
    (lambda: Poses([[0, 0, 0], [1, 0, 0]], [[1, 0, 0, 0]]), "one .* per position"),
    (lambda: Poses([[0, 0, 0], [1, 0, 0]], [[1, 0, 0, 0], [2, 0, 0, 0]]), "row 1 has norm 2"),
    (lambda: Poses([[0, 0, 0], [1, 0, 0]], [[1, 0, 0, 0]] * 2, times=[1.0, 0.5]), "must increase"),
    (lambda: JointTrajectory([0.0], [[0.0, 0.0]]), "at least 2 rows"),
], ids=lambda v: v if isinstance(v, str) else "")
def test_bad_shapes_are_refused_naming_the_key(make, match):
    with pytest.raises(ParameterError, match=match):
        make()


def test_path_reference_refuses_non_paths_and_missing_duration(ur5, p0):
    with pytest.raises(ParameterError, match="path must be a pinvsc.paths.Path"):
        pinvsc.path_reference(ur5, [p0, p0])
    with pytest.raises(ParameterError, match="duration is needed"):
        pinvsc.path_reference(ur5, Line(p0, p0 + [0, 0.05, 0]))
    with pytest.raises(ParameterError, match="orientation"):
        pinvsc.path_reference(ur5, Line(p0, p0 + [0, 0.05, 0]), 1.0, orientation="sideways")


@pytest.mark.parametrize("path", [
    Line([0, 0, 0], [1, 0, 0]),
    Waypoints([[0, 0, 0], [1, 0, 0], [1, 1, 0]], blend_radius=0.2),
    Circle([0, 0, 0], 0.1, [0, 1, 1], start_angle=0.3, turns=0.5),
    Poses([[0, 0, 0], [1, 0, 0]], [[1, 0, 0, 0], [0, 0, 0, 1]], times=[0.0, 2.0]),
    JointTrajectory([0.0, 1.0], [[0.0, 0.1], [0.2, 0.3]], joint_names=("a", "b")),
], ids=lambda p: p.kind)
def test_every_shape_is_registered_and_rebuilt_from_its_description(path):
    assert PATHS.lookup(path.kind) is type(path)
    d = path.describe()
    import json

    assert path_from_description(json.loads(json.dumps(d))) == path
