"""`pinvsc init` picks the moving chain itself: joints that cannot move the
tool frame are locked (named, with the reason), a link and a joint sharing a
name lock fine, a 5-joint arm gets a free orientation, and the path's IK is
accepted on its position and rotation residuals in units."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pinvsc
from pinvsc.errors import ChoiceError, ParameterError, ScenarioError, TrajectoryError
from pinvsc.model.loading import build_model, off_chain_joints, tool_chain
from pinvsc.paths.ik import IK_ROTATION_TOL, ik_residuals, position_tolerance
from pinvsc.paths.ik import solve_ik as _solve_ik
from pinvsc.paths.reference import paper_reference
from pinvsc.scenario.files import load_scenario
from pinvsc.scenario.schema import bundled_scenario

ARMS = Path(__file__).resolve().parent.parent / "examples" / "arms"
SO101 = ARMS / "so101" / "so101_new_calib.urdf"
SO100 = ARMS / "so100" / "so100.urdf"
# the posture init chose for the SO-101 before this change (shoulder_pan != 0): in-plane lines are +-z
SO101_Q0 = np.array([-0.5338, 0.2685, 0.094, -0.4797, 0.8162])


def _on_line(arm, ref) -> float:
    """Largest distance [m] of the tool at the reference's knots from its line."""
    x = np.array([arm.tool_position(q) for q in ref.q_knots])
    line = ref.start + ref.s_knots[:, None] * (ref.end - ref.start)
    return float(np.abs(x - line).max())


def test_the_chain_is_the_tool_frames_ancestors():
    for urdf, tool in ((SO101, "gripper_frame_link"), (SO100, "gripper")):
        full, _ = build_model(urdf)
        assert tool_chain(full, tool) == ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll"]
        assert off_chain_joints(full, tool) == ["gripper"]


def test_init_locks_the_gripper_names_it_and_frees_the_orientation(tmp_path):
    lines = []
    out = pinvsc.init_scenario(str(SO101), "gripper_frame_link", tmp_path / "so101.toml", drives="auto",
                               log=lines.append)
    said = "\n".join(lines)
    assert "locked joints that cannot move the tool frame 'gripper_frame_link'" in said and "gripper at 0" in said
    assert "orientation free" in lines[-1]
    text = out.read_text()
    data = tomllib.loads(text)
    assert data["arm"]["locked_joints"] == ["gripper"] and data["path"]["orientation"] == "free"
    assert "locked by init (gripper at 0): they cannot move the tool frame" in text
    assert "free: the arm has 5 moving joints (< 6)" in text
    sc = load_scenario(out)
    arm, ref, ctl, settings = sc.build()
    assert arm.nv == 5 and ref.orientation == "free"
    assert _on_line(arm, ref) < 1e-6
    res = pinvsc.simulate(arm, ref, ctl, settings.replace(horizon=0.5), sensor=sc.sensor)
    assert not res.metrics()["diverged"]


def test_a_joint_named_like_a_link_locks(tmp_path):
    # SO-100: link "gripper" (the wrist-roll body, the tool frame) and joint "gripper" (the jaw)
    arm = pinvsc.Robot.from_urdf(SO100, "gripper", drives="auto", locked_joints=["gripper"])
    assert arm.joint_names == ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll"]
    frame = arm.model.frames[arm.tool_frame_id]
    assert frame.name == "gripper" and frame.type == pin.FrameType.BODY
    full, _ = build_model(SO100)
    assert sorted(f.name for f in arm.model.frames) == sorted(f.name for f in full.frames)  # names given back
    lines = []
    out = pinvsc.init_scenario(str(SO100), "gripper", tmp_path / "so100.toml", drives="auto", log=lines.append)
    assert "gripper at 0" in lines[0]
    assert tomllib.loads(out.read_text())["arm"]["locked_joints"] == ["gripper"]


def test_a_given_lock_is_kept_and_not_named_again(tmp_path):
    lines = []
    out = pinvsc.init_scenario(str(SO101), "gripper_frame_link", tmp_path / "s.toml", drives="auto",
                               locked=["gripper"], log=lines.append)
    assert not any("cannot move the tool frame" in line for line in lines)
    assert tomllib.loads(out.read_text())["arm"]["locked_joints"] == ["gripper"]


def test_rounded_pi_passes_the_unit_tolerances():
    # the URDF's 3.14159 tilts the arm plane 2.65 urad: a held in-plane line misses it by
    # ~1e-7 m at its end with the plain IK (which the fixed 1e-8 rule refused at s ~ 0.05)
    arm = pinvsc.Robot.from_urdf(SO101, "gripper_frame_link", drives="auto", locked_joints=["gripper"])
    start = arm.tool_position(SO101_Q0)
    end = start + np.array([0.0, 0.0, 0.08])
    rot = arm.tool_pose(SO101_Q0).rotation
    _, err = _solve_ik(arm, pin.SE3(rot, end), SO101_Q0, position_only=False)
    assert err > 1e-8  # the old acceptance would refuse it
    ref = pinvsc.line_reference(arm, start, end, 2.0, q0=SO101_Q0, check=False)
    assert ref.orientation == "hold"
    tol = position_tolerance(0.08)
    for s, q in zip(ref.s_knots, ref.q_knots):
        pos, r = ik_residuals(arm, pin.SE3(ref.rotation, start + s * (end - start)), q)
        assert pos <= tol and r <= IK_ROTATION_TOL


def test_a_truly_unreachable_point_names_s_and_both_residuals():
    arm = pinvsc.Robot.from_urdf(SO101, "gripper_frame_link", drives="auto", locked_joints=["gripper"])
    start = arm.tool_position(SO101_Q0)
    with pytest.raises(TrajectoryError) as info:  # out of the arm plane with the orientation held
        pinvsc.line_reference(arm, start, start + [0.0, 0.08, 0.0], 2.0, q0=SO101_Q0, check=False)
    msg = str(info.value)
    assert "s = " in msg and "position" in msg and " m, tolerance 8e-09 m" in msg
    assert "rotation" in msg and "rad, tolerance 1e-06 rad" in msg
    # the same line with the orientation free is followed
    ref = pinvsc.line_reference(arm, start, start + [0.0, 0.08, 0.0], 2.0, q0=SO101_Q0, check=False,
                                orientation="free")
    assert _on_line(arm, ref) < 1e-6


def test_paper_arm_hold_is_unchanged_and_free_follows(arm):
    ref = paper_reference(arm)  # pinned before the orientation modes and the unit tolerances
    assert ref.orientation == "hold"
    # to 1e-13: the last bits move with the numpy/Pinocchio build (a fresh venv in Dec 2026 moved dq_ds[37][0]
    # by 4e-16); what the pin guards is the algorithm
    pinned = lambda a, b: np.allclose(a, b, rtol=1e-13, atol=0)  # noqa: E731
    assert pinned(ref.q_knots[100], [1.8653118119030334, -2.1598272970111703, -1.2762808416867595])
    assert pinned(ref.q_knots[-1], [1.8368763740659584, -1.4594553127334817, -1.9482173881273213])
    assert pinned(ref.dq_ds_knots[37], [1.5116705359970681, 0.494998271835581, -2.0066688078326487])
    assert pinned(float(ref.q_knots.sum()), -315.73006168577535)
    free = pinvsc.line_reference(arm, ref.start, ref.end, 4.44, q0=ref.q_knots[0], orientation="free",
                                 rotation=np.eye(3))  # ignored when free
    assert free.orientation == "free" and _on_line(arm, free) < 1e-6
    with pytest.raises(ParameterError, match="orientation='follow': the line path prescribes no tool orientation"):
        pinvsc.line_reference(arm, ref.start, ref.end, 4.44, orientation="follow")
    with pytest.raises(ChoiceError, match="orientation='up' is not valid; valid choices: 'hold', 'free', 'follow'"):
        pinvsc.line_reference(arm, ref.start, ref.end, 4.44, orientation="up")


@pytest.mark.parametrize("edit, match", [
    ('orientation = "follow"', r"\[path\] orientation = 'follow': a line prescribes no tool orientation to "
                               r"follow; valid for kind = 'line': hold, free"),
    ("orientation = 1", r"\[path\] orientation = 1; valid: hold, free, follow"),
    ('orientation = "free"', r"\[path\] tool_rpy: a tool orientation with orientation"),  # it has tool_rpy
])
def test_a_bad_path_orientation_is_refused(tmp_path, edit, match):
    text = bundled_scenario().read_text().replace("[path]", "[path]\n" + edit, 1)
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(path)


def test_a_free_scenario_builds_a_free_reference(tmp_path):
    text = "\n".join(line for line in bundled_scenario().read_text().splitlines() if not line.startswith("tool_rpy"))
    text = text.replace("[path]", '[path]\norientation = "free"', 1)
    path = tmp_path / "s.toml"
    path.write_text(text)
    arm, ref, _, _ = load_scenario(path).build()
    assert ref.orientation == "free" and _on_line(arm, ref) < 1e-6
