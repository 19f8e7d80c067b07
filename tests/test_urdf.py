"""Tests of pinvsc.model.urdf: reading drive/friction data and writing it back."""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinvsc
from pinvsc import DCMotor, Robot
from pinvsc.model.drives import DRIVE_RULES
from pinvsc.model.loading import example_robot
from pinvsc.model.urdf import add_drives_to_urdf, read_drives, read_joints, read_xml
from pinvsc.errors import MeshWarning, PinvscError, RobotFileError


def _robots_dir() -> Path:
    import example_robot_data as erd

    return Path(erd.getModelPath("ur_description/urdf/ur5_robot.urdf"))


UR5_URDF = _robots_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
UR5_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]

def _paper_drives_by_regex() -> dict:
    """The paper arm's drive values, read with regular expressions (not the parser under test)."""
    import re

    text = pinvsc.paper_arm_urdf().read_text()
    out = {}
    for block in re.findall(r"<transmission.*?</transmission>", text, flags=re.S):
        joint = re.search(r'<joint name="([^"]+)"', block).group(1)
        num = lambda pat: float(re.search(pat, block, flags=re.S).group(1))  # noqa: E731
        out[joint] = DCMotor(
            num(r'gear_ratio value="([^"]+)"'), num(r'rotor_inertia value="([^"]+)"'),
            num(r'resistance="([^"]+)"'), num(r'inductance="([^"]+)"'),
            num(r'torque_constant="([^"]+)"'), num(r'back_emf_constant="([^"]+)"'),
            num(r'voltage_limit="([^"]+)"'))
    return out


PAPER_DRIVES = _paper_drives_by_regex()


def test_read_drives_paper_arm():
    drives = read_drives(read_xml(pinvsc.paper_arm_urdf()))
    assert set(PAPER_DRIVES) == {"joint1", "joint2", "joint3"}
    assert drives == PAPER_DRIVES
    assert pinvsc.load_paper_arm().drives == [PAPER_DRIVES[j] for j in ("joint1", "joint2", "joint3")]


def test_read_joints_paper_arm():
    joints = read_joints(read_xml(pinvsc.paper_arm_urdf()))
    assert {n: j.type for n, j in joints.items()} == {
        "joint1": "revolute", "joint2": "revolute", "wrist_mass_joint": "fixed",
        "joint3": "revolute", "tool_joint": "fixed",
    }
    assert all(joints[n].has_limit for n in ("joint1", "joint2", "joint3"))
    import re

    block = re.search(r'<joint name="joint2".*?</joint>', pinvsc.paper_arm_urdf().read_text(), flags=re.S).group(0)
    assert joints["joint2"].friction.static == float(re.search(r'static="([^"]+)"', block).group(1))


def test_ur5_has_no_pinvsc_drives():
    # the UR5 file has ros_control transmissions, which are not pinvsc drives
    assert "<transmission" in UR5_URDF.read_text()
    assert read_drives(read_xml(UR5_URDF)) == {}


def test_drive_round_trip_ur5(tmp_path):
    motors = {
        j: DCMotor(50.0 + 10 * i, 1e-5 * (i + 1), 0.5 + i, 1e-4, 0.04 + 0.001 * i, 0.04 + 0.001 * i, 48.0)
        for i, j in enumerate(UR5_JOINTS)
    }
    text = add_drives_to_urdf(UR5_URDF.read_text(), motors)
    path = tmp_path / "ur5_driven.urdf"
    path.write_text(text)
    assert read_drives(read_xml(path)) == motors
    # a copied URDF finds its meshes only through package_dirs (without them: a warning, the arm still loads)
    with pytest.warns(MeshWarning, match="package 'example-robot-data' not found in the folders searched"):
        Robot.from_urdf(path, tool_frame="tool0")
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshWarning)
        robot = Robot.from_urdf(path, tool_frame="tool0", package_dirs=example_robot("ur5")[1])
    assert robot.drives == [motors[j] for j in robot.joint_names]
    np.testing.assert_allclose(robot.model.armature, [motors[j].armature for j in robot.joint_names])
    # the original ros_control transmissions are still there
    root = ET.parse(path).getroot()
    assert len(root.findall("transmission")) == len(ET.parse(UR5_URDF).getroot().findall("transmission")) + 6


def test_drive_round_trip_small_urdf_without_namespaces(tmp_path):
    # the paper arm stripped of its drive data and namespace declarations
    text = pinvsc.paper_arm_urdf().read_text()
    text = text[: text.index("  <!-- Drives:")] + "</robot>\n"
    text = text.replace(' xmlns:drake="http://drake.mit.edu"', "")
    text = text.replace(' xmlns:pinvsc="https://github.com/pinvsc/pinvsc/xmlns/drive/1"', "")
    text = "\n".join(l for l in text.splitlines() if "<pinvsc:" not in l)
    bare = tmp_path / "bare.urdf"
    bare.write_text(text)
    assert read_drives(read_xml(bare)) == {}
    with pytest.raises(pinvsc.errors.DriveError):
        Robot.from_urdf(bare)

    driven = tmp_path / "driven.urdf"
    driven.write_text(add_drives_to_urdf(text, PAPER_DRIVES))
    robot = Robot.from_urdf(driven)
    assert robot.drives == list(PAPER_DRIVES.values())
    np.testing.assert_array_equal(robot.model.armature, pinvsc.load_paper_arm().model.armature)


def _motor_values(field):
    lo, hi, _ = DRIVE_RULES[field]
    return st.floats(max(lo, 1e-6), min(hi, 1e4), allow_nan=False, allow_infinity=False)


# every field anywhere in its range (docs/urdf-drive-format.md, "Physical rules"), K_e within 10 % of K_t
motor = st.builds(lambda n, j, r, lo, k, ratio, u: DCMotor(n, j, r, lo, k, k * ratio, u),
                  *[_motor_values(f) for f in ("gear_ratio", "rotor_inertia", "resistance", "inductance")],
                  st.floats(1e-5, 1e3), st.floats(1 / 1.09, 1.09), _motor_values("voltage_limit"))


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(motors=st.lists(motor, min_size=3, max_size=3))
def test_drive_round_trip_exact_floats(tmp_path, motors):
    drives = dict(zip(("joint1", "joint2", "joint3"), motors))
    text = pinvsc.paper_arm_urdf().read_text()
    text = text[: text.index("  <!-- Drives:")] + "</robot>\n"
    path = tmp_path / "rt.urdf"
    path.write_text(add_drives_to_urdf(text, drives))
    assert read_drives(read_xml(path)) == drives  # repr() round trip is exact


def test_add_drives_requires_closing_robot_tag():
    with pytest.raises(RobotFileError, match="</robot>"):
        add_drives_to_urdf("<robot name='x'>", {"j": PAPER_DRIVES["joint1"]})


def test_add_drives_does_not_duplicate_namespaces():
    text = add_drives_to_urdf(pinvsc.paper_arm_urdf().read_text(), {})
    assert text.count("xmlns:drake=") == 1
    assert text.count("xmlns:pinvsc=") == 1


def test_yourdfpy_loads_paper_arm():
    yourdfpy = pytest.importorskip("yourdfpy")
    urdf = yourdfpy.URDF.load(str(pinvsc.paper_arm_urdf()))
    assert urdf.actuated_joint_names == ["joint1", "joint2", "joint3"]
    assert {l.name for l in urdf.robot.links} >= {"base_link", "link1", "link2", "wrist_mass", "link3", "tool"}
    urdf.update_cfg(np.zeros(3))
    tool = urdf.get_transform("tool", "base_link")
    np.testing.assert_allclose(tool[:3, 3], [0.6, 0.0, 0.0], atol=1e-12)
    # and its forward kinematics agrees with Pinocchio's
    arm = pinvsc.load_paper_arm()
    q = np.array([0.3, -0.7, 1.1])
    urdf.update_cfg(q)
    np.testing.assert_allclose(urdf.get_transform("tool", "base_link")[:3, 3], arm.tool_position(q), atol=1e-12)


def test_yourdfpy_loads_round_tripped_ur5(tmp_path):
    yourdfpy = pytest.importorskip("yourdfpy")
    motor = DCMotor(100.0, 1e-5, 1.0, 1e-4, 0.05, 0.05, 48.0)
    path = tmp_path / "ur5_driven.urdf"
    path.write_text(add_drives_to_urdf(UR5_URDF.read_text(), {j: motor for j in UR5_JOINTS}))
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False)
    assert urdf.actuated_joint_names == UR5_JOINTS


# ------------------------------------------------------------ <pinvsc:controller>
def _with_controller(tmp_path, element: str):
    text = pinvsc.paper_arm_urdf().read_text()
    start = text.index("<pinvsc:controller")
    end = text.index("/>", start) + 2
    path = tmp_path / "arm.urdf"
    path.write_text(text[:start] + element + text[end:])
    return path


def test_paper_arm_reads_its_digital_controller():
    from pinvsc.model.urdf import read_controller, read_xml

    arm = pinvsc.load_paper_arm()
    st = read_controller(read_xml(pinvsc.paper_arm_urdf()))
    assert st is not None and arm.sim_settings == st
    assert st.sample_period > 0 and st.substeps >= 1 and st.delay >= 0


def test_controller_element_values_and_defaults(tmp_path):
    arm = pinvsc.Robot.from_urdf(_with_controller(tmp_path, '<pinvsc:controller sample_period="1e-3"/>'))
    assert (arm.sim_settings.sample_period, arm.sim_settings.delay, arm.sim_settings.substeps) == (1e-3, 0, 1)
    arm = pinvsc.Robot.from_urdf(_with_controller(tmp_path, "<!-- none -->"))
    assert arm.sim_settings == pinvsc.SimSettings()
    own = pinvsc.SimSettings(sample_period=2e-4, delay=2)
    assert pinvsc.load_paper_arm(sim_settings=own).sim_settings == own


@pytest.mark.parametrize("element, culprit", [
    ('<pinvsc:controller delay="1"/>', "sample_period"),
    ('<pinvsc:controller sample_period="fast"/>', "sample_period"),
    ('<pinvsc:controller sample_period="0"/>', "sample_period"),
    ('<pinvsc:controller sample_period="1e-3" delay="0.5"/>', "delay"),
    ('<pinvsc:controller sample_period="1e-3" substeps="0"/>', "substeps"),
    ('<pinvsc:controller sample_period="1e-3" period="2"/>', "period"),
])
def test_bad_controller_element(tmp_path, element, culprit):
    with pytest.raises(PinvscError) as info:
        pinvsc.Robot.from_urdf(_with_controller(tmp_path, element))
    assert culprit in str(info.value)
