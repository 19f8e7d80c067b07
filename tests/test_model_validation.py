"""Issue 10: a URDF describing an impossible arm is refused when it is loaded, naming the culprit."""

from __future__ import annotations

import re

import pytest

import pinvsc
from pinvsc.errors import DriveError, JointLimitError, ModelError, PinvscError, RobotFileError
from pinvsc.model.loading import example_robot
from pinvsc.model.robot import load_robot

PAPER = pinvsc.paper_arm_urdf().read_text()
LINK1_INERTIA = '<inertia ixx="0" ixy="0" ixz="0" iyy="0.01125" iyz="0" izz="0.01125"/>'
TRANSMISSION1 = PAPER[PAPER.index('  <transmission name="transmission1">'):
                      PAPER.index("  </transmission>") + len("  </transmission>\n")]


def _mutated(tmp_path, old: str, new: str, text: str = PAPER):
    assert text.count(old) >= 1, old
    path = tmp_path / "mutated.urdf"
    path.write_text(text.replace(old, new, 1))
    return path


def _refused(path, error: type, *fragments: str, **kwargs) -> str:
    with pytest.raises(error) as info:
        load_robot(path, **kwargs)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "heavy", "", "1_5", "1.5 2"])
def test_bad_number_in_mass_names_the_link(tmp_path, bad):
    path = _mutated(tmp_path, '<mass value="1.5"/>', f'<mass value="{bad}"/>')
    _refused(path, ModelError, "link 'link1'", "<inertial><mass> value", "[0, 1e+06]")


@pytest.mark.parametrize("bad", ["nan", "inf", "text", ""])
def test_bad_number_in_inertia_names_the_link_and_attribute(tmp_path, bad):
    path = _mutated(tmp_path, 'iyy="0.0075"', f'iyy="{bad}"')
    _refused(path, ModelError, "link 'link2'", "<inertial><inertia> iyy")


def test_two_transmissions_for_one_joint(tmp_path):
    second = TRANSMISSION1.replace('name="transmission1"', 'name="transmission1_again"')
    path = _mutated(tmp_path, TRANSMISSION1, TRANSMISSION1 + second)
    _refused(path, ModelError, "joint 'joint1'", "'transmission1'", "'transmission1_again'")


def test_two_actuators_in_one_transmission(tmp_path):
    actuator = TRANSMISSION1[TRANSMISSION1.index("    <actuator"):TRANSMISSION1.index("  </transmission>")]
    path = _mutated(tmp_path, TRANSMISSION1, TRANSMISSION1.replace(actuator, actuator * 2))
    _refused(path, ModelError, "transmission 'transmission1'", "2 <actuator>", "exactly one")


def test_utf16_declared_and_used(tmp_path):
    path = tmp_path / "utf16.urdf"
    path.write_bytes(PAPER.replace('<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-16"?>')
                     .encode("utf-16"))
    _refused(path, RobotFileError, "UTF-16 or UTF-32", "UTF-8")


def test_bytes_that_are_not_utf8(tmp_path):
    path = tmp_path / "latin1.urdf"
    path.write_bytes(PAPER.replace("Drive data use", "Drive donn\u00e9es").encode("latin-1"))
    _refused(path, RobotFileError, "not valid UTF-8", "0xe9", "line ")


def test_utf8_declaration_still_loads(tmp_path):
    path = _mutated(tmp_path, '<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-8"?>')
    assert load_robot(path).nv == 3


@pytest.mark.parametrize("bad", ["nan", "inf", "ten"])
def test_bad_drive_value_names_the_transmission(tmp_path, bad):
    path = _mutated(tmp_path, 'resistance="2.0"', f'resistance="{bad}"')
    _refused(path, DriveError, "transmission 'transmission3'", "resistance")


def test_tool_origin_1e300(tmp_path):
    old = '<child link="tool"/>\n    <origin xyz="0 0 0" rpy="0 0 0"/>'
    path = _mutated(tmp_path, old, old.replace('xyz="0 0 0"', 'xyz="1e300 0 0"'))
    _refused(path, ModelError, "joint 'tool_joint'", "<origin> xyz", "[-1000, 1000]")


@pytest.mark.parametrize("attr, bad", [("velocity", "fast"), ("effort", "1e300"), ("lower", "nan")])
def test_bad_limit_number(tmp_path, attr, bad):
    limit = '<limit lower="-6.2832" upper="6.2832" velocity="3.0" effort="10.0"/>'
    path = _mutated(tmp_path, limit, re.sub(rf'\b{attr}="[^"]*"', f'{attr}="{bad}"', limit))
    _refused(path, JointLimitError, "joint 'joint3'", f"<limit> {attr}")


def test_parser_diagnostics_are_in_the_message(tmp_path):
    path = _mutated(tmp_path, '<child link="link2"/>', '<child link="link2x"/>')
    message = _refused(path, RobotFileError, "link2x", "joint2")
    assert "could not be loaded" in message


def test_build_model_restores_stderr(tmp_path, capfd):
    import os

    from pinvsc.model.loading import build_model

    path = _mutated(tmp_path, 'name="link3"', 'name="link2"')
    before = os.fstat(2)
    with pytest.raises(RobotFileError, match="link2"):
        build_model(path)
    assert os.fstat(2).st_ino == before.st_ino
    os.write(2, b"after\n")
    assert "after" in capfd.readouterr().err


def test_paper_arm_loads():
    arm = pinvsc.load_paper_arm()
    assert arm.joint_names == ["joint1", "joint2", "joint3"]


@pytest.mark.parametrize("name, tool, locked", [
    ("ur5", "tool0", None),
    ("panda", "panda_hand", ["panda_finger_joint1", "panda_finger_joint2"]),
    ("kinova", "j2s6s200_end_effector", None),
    ("xarm7", "link_eef", None),
    ("z1", "link06", ["jointGripper"]),
])
def test_example_robot_data_arms_still_load(name, tool, locked):
    path, dirs = example_robot(name)
    robot = load_robot(path, tool_frame=tool, drives="auto", locked_joints=locked, package_dirs=dirs)
    assert robot.nv >= 6
    assert all(m.armature > 0 for m in robot.drives)


def test_panda_mimic_finger_must_be_locked():
    path, dirs = example_robot("panda")
    with pytest.raises(ModelError, match="panda_finger_joint2.*mimics.*panda_finger_joint1"):
        load_robot(path, tool_frame="panda_hand", drives="auto", package_dirs=dirs)


def test_errors_are_pinvsc_errors():
    assert issubclass(ModelError, RobotFileError) and issubclass(DriveError, PinvscError)


def test_continuous_joint_on_unaligned_axis_loads(tmp_path):
    # found by the fuzz test: a continuous joint about -y (Pinocchio's RevoluteUnboundedUnaligned)
    import numpy as np

    path = _mutated(tmp_path, '<joint name="joint1" type="revolute">', '<joint name="joint1" type="continuous">')
    robot, paper = load_robot(path), pinvsc.load_paper_arm()
    q = np.array([0.3, -0.2, 0.1])
    assert robot.model.nq == robot.nv == 3
    np.testing.assert_allclose(robot.tool_position(q), paper.tool_position(q), atol=1e-12)


# One mutation of the paper arm's URDF each, refused naming the culprit: (id, old, new, class, fragments)
MUTATIONS = [
    ('missing_inertia_attribute', 'iyy="0.0075" ', "",
     ModelError, ("link 'link2'", "'iyy' is missing",)),
    ('bad_inertial_origin', '<origin xyz="0.15 0 0" rpy="0 0 0"/>\n      <mass value="1.0"/>', '<origin xyz="0.15 nan 0" rpy="0 0 0"/>\n      <mass value="1.0"/>',
     ModelError, ("link 'link2'", "<inertial><origin> xyz", "[-1000, 1000]",)),
    ('negative_mass', '<mass value="1.5"/>', '<mass value="-1.5"/>',
     ModelError, ("link 'link1'", "mass> value", "-1.5", "[0, 1e+06]",)),
    ('zero_mass_with_inertia', '<mass value="1.5"/>', '<mass value="0"/>',
     ModelError, ("link 'link1'", "value=0", "nonzero <inertia>",)),
    ('inertia_not_positive_semidefinite', LINK1_INERTIA, LINK1_INERTIA.replace('ixy="0"', 'ixy="0.01"'),
     ModelError, ("link 'link1'", "not positive semi-definite",)),
    ('inertia_breaks_triangle_inequality', LINK1_INERTIA, '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.01125"/>',
     ModelError, ("link 'link1'", "triangle inequality",)),
    ('transmission_of_a_missing_joint', '<joint name="joint1"><hardwareInterface>', '<joint name="joint9"><hardwareInterface>',
     ModelError, ("transmission 'transmission1'", "'joint9'", "does not exist", "'joint1'",)),
    ('mimic_of_existing_joint_is_refused', '<limit lower="-3.1416" upper="3.1416" velocity="2.0" effort="25.0"/>', '<limit lower="-3.1416" upper="3.1416" velocity="2.0" effort="25.0"/><mimic joint="joint1"/>',
     ModelError, ("joint 'joint2'", "mimics joint 'joint1'", "locked_joints",)),
    ('mimic_of_missing_joint_is_refused', '<limit lower="-3.1416" upper="3.1416" velocity="2.0" effort="25.0"/>', '<limit lower="-3.1416" upper="3.1416" velocity="2.0" effort="25.0"/><mimic joint="ghost"/>',
     ModelError, ("joint 'joint2'", "'ghost'", "no such joint",)),
    ('unknown_encoding', '<?xml version="1.0"?>', '<?xml version="1.0" encoding="klingon"?>',
     RobotFileError, ("encoding='klingon'", "UTF-8",)),
    ('utf16_declared_but_utf8_bytes', '<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-16"?>',
     RobotFileError, ("encoding='UTF-16'", "UTF-8",)),
    ('gear_ratio_1e300_names_the_transmission', '<drake:gear_ratio value="990"/>', '<drake:gear_ratio value="1e300"/>',
     DriveError, ("transmission 'transmission1'", "gear_ratio=1e+300", "[0.001, 1e+06]",)),
    ('huge_rotor_inertia_reflected', '<drake:gear_ratio value="990"/>\n      <drake:rotor_inertia value="1.1e-6"/>', '<drake:gear_ratio value="1e6"/>\n      <drake:rotor_inertia value="1e3"/>',
     DriveError, ("transmission 'transmission1'", "N^2 J_m", "1e+12",)),
    ('zero_axis', '<axis xyz="0 -1 0"/>', '<axis xyz="0 0 0"/>',
     ModelError, ("joint 'joint1'", "<axis> xyz", "zero length",)),
    ('unknown_joint_type', '<joint name="wrist_mass_joint" type="fixed">', '<joint name="wrist_mass_joint" type="glued">',
     ModelError, ("joint 'wrist_mass_joint'", "type='glued'", "revolute",)),
]


@pytest.mark.parametrize("old, new, cls, fragments", [m[1:] for m in MUTATIONS], ids=[m[0] for m in MUTATIONS])
def test_a_mutation_is_refused_naming_the_culprit(tmp_path, old, new, cls, fragments):
    _refused(_mutated(tmp_path, old, new), cls, *fragments)
