"""Drive data from any source (URDF Drake tags, pinvsc:motor, the auto rule, a scenario's [drives]),
the auto rule's voltage classes, and `pinvsc info` at the scenario's start posture."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import pinvsc
from pinvsc.model.autodrive import MIN_RESISTANCE, GEAR_RANGE, RULE_RANGES, auto_drive, drive_table, voltage_class
from pinvsc.cli.parser import main
from pinvsc.errors import DriveError, PinvscError
from pinvsc.scenario.schema import bundled_scenario

PAPER = pinvsc.paper_arm_urdf().read_text()
MOTOR = re.compile(r"<pinvsc:motor[^>]*/>", re.S)
ROS = """  <transmission name="ros_t{i}">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint{i}"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="ros_m{i}"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
"""


def _urdf(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def drake_only(tmp_path):
    """The paper arm with Drake's gear ratio and rotor inertia but no pinvsc:motor."""
    return _urdf(tmp_path, MOTOR.sub("", PAPER))


def ros_only(tmp_path):
    """The paper arm with ROS transmissions (mechanicalReduction only) instead of its drive data."""
    body = re.sub(r"  <transmission.*?</transmission>\n", "", PAPER, flags=re.S)
    ros = "".join(ROS.format(i=i) for i in (1, 2, 3))
    return _urdf(tmp_path, body.replace("</robot>", ros + "</robot>"))


def test_drake_tags_without_motor_load_with_auto(tmp_path):
    arm = pinvsc.Robot.from_urdf(drake_only(tmp_path), drives="auto")
    src = arm.drive_sources["joint1"]
    assert src["gear_ratio"] == src["rotor_inertia"] == "drake"
    assert {src[k] for k in ("resistance", "inductance", "torque_constant", "voltage_limit")} == {"auto"}
    assert arm.drives[0].gear_ratio == 990.0 and arm.drives[0].rotor_inertia == 1.1e-6  # the file's win
    table = drive_table(dict(zip(arm.joint_names, arm.drives)), None, arm.drive_sources)
    assert "N J_m drake; R L K_t K_e U_max auto" in table


def test_drake_tags_without_motor_are_refused_with_the_options(tmp_path):
    with pytest.raises(DriveError) as info:
        pinvsc.Robot.from_urdf(drake_only(tmp_path))
    msg = str(info.value)
    for part in ("joint 'joint1'", "'transmission1'", "resistance", "--drives auto", "[drives]",
                 "<transmission>", "--lock"):
        assert part in msg


def test_full_urdf_sources_and_given_drives():
    arm = pinvsc.load_paper_arm()
    assert set(arm.drive_sources["joint2"].values()) == {"drake", "pinvsc:motor"}
    arm = pinvsc.load_paper_arm(drives={"joint2": {"voltage_limit": 12.0}})
    assert arm.drive_sources["joint2"]["voltage_limit"] == "given" and arm.drives[1].voltage_limit == 12.0
    assert arm.drive_sources["joint2"]["resistance"] == "pinvsc:motor"


def _scenario(tmp_path, urdf, drives: str, q0=True):
    text = bundled_scenario().read_text().replace('urdf = "paper_arm"', f'urdf = "{urdf}"', 1)
    if not q0:
        text = re.sub(r"\nq0 = [^\n]*", "", text, count=1)
    path = tmp_path / "s.toml"
    path.write_text(text + "\n" + drives)
    return path


MOTOR_TABLE = """[drives]
resistance = 1.25
inductance = 2.5e-3
torque_constant = 0.00746
back_emf_constant = 0.00746
voltage_limit = 24
[drives.joints.joint3]
voltage_limit = 12
"""


def test_drake_tags_with_scenario_drives_and_info(tmp_path, capsys):
    from pinvsc.scenario.files import load_scenario

    path = _scenario(tmp_path, drake_only(tmp_path), MOTOR_TABLE)
    arm = load_scenario(path).build_arm()
    assert arm.drive_sources["joint1"]["gear_ratio"] == "drake"
    assert arm.drive_sources["joint1"]["resistance"] == "scenario"
    assert arm.drives[2].voltage_limit == 12.0 and arm.drives[0].voltage_limit == 24.0
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "N J_m drake; R L K_t K_e U_max scenario" in out
    # info at [path] q0, said so
    q0 = np.array([1.23, -2.46, -0.34])
    assert "([path] q0)" in out
    assert np.array2string(arm.gravity(q0), precision=4) in out


def test_info_without_q0_uses_the_neutral_posture_and_checks_the_path(tmp_path, capsys):
    path = _scenario(tmp_path, drake_only(tmp_path), MOTOR_TABLE, q0=False)
    assert main(["info", str(path)]) == 0
    assert "the neutral posture" in capsys.readouterr().out
    bad = _scenario(tmp_path, drake_only(tmp_path), MOTOR_TABLE)
    bad.write_text(re.sub(r'profile = "[^"]*"', 'profile = "wobbly"', bad.read_text(), count=1))
    assert main(["info", str(bad)]) == 2
    assert "profile" in capsys.readouterr().err


def test_ros_transmission_is_ignored_with_a_note(tmp_path):
    path = ros_only(tmp_path)
    with pytest.raises(DriveError, match="joint 'joint1'.*no <transmission> drive data"):
        pinvsc.Robot.from_urdf(path)
    arm = pinvsc.Robot.from_urdf(path, drives="auto")
    assert len(arm.drive_notes) == 1
    assert "3 <transmission> without drake:/pinvsc: drive data ignored" in arm.drive_notes[0]
    assert "mechanicalReduction" in arm.drive_notes[0]
    assert arm.drives[0].gear_ratio != 1.0  # the ROS reduction is not taken as N


def test_init_prints_sources_rule_and_note(tmp_path, capsys):
    from pinvsc.scenario.starter import init_scenario

    lines = []
    init_scenario(str(ros_only(tmp_path)), "tool", tmp_path / "a.toml", drives="auto",
                  q0=[1.23, -2.46, -0.34], log=lines.append)
    text = "\n".join(lines)
    assert "ROS transmissions" in text and "auto rule" in text and "source" in text
    # the moving links of the paper arm weigh more than 2 kg? either way the rule line says U_max classes
    assert "P < 20 W: 12 V" in text


@pytest.mark.parametrize("effort, velocity, volts", [
    (2.9, 4.7, 12.0),     # hobby servo (STS3215-like)
    (9.0, 1.22, 12.0),    # Gen3 wrist: 11 W
    (39.0, 1.3963, 24.0),  # Gen3 shoulder: 54 W
    (28.0, 3.2, 48.0),    # UR5 wrist: 90 W
    (150.0, 3.15, 48.0),  # UR5 shoulder: 472 W
])
def test_voltage_classes(effort, velocity, volts):
    d = auto_drive(effort, velocity)
    assert d.voltage_limit == volts
    assert d.gear_ratio * d.torque_constant * d.voltage_limit / d.resistance == pytest.approx(effort, rel=2e-3)


@settings(max_examples=200, deadline=None)
@given(effort=st.floats(0.1, 2000.0), velocity=st.floats(0.2, 20.0))
@example(effort=356.5, velocity=15.0625)  # R = 0.3003 Ohm, just above the floor: once judged by the floor's branch
def test_rule_stays_in_its_documented_ranges(effort, velocity):
    d = auto_drive(effort, velocity)
    p = effort * velocity
    assert d.voltage_limit == voltage_class(p) == (12.0 if p < 20 else 24.0 if p < 80 else 48.0)
    assert GEAR_RANGE[0] <= d.gear_ratio <= GEAR_RANGE[1]
    assert d.torque_constant == d.back_emf_constant
    stall = d.gear_ratio * d.torque_constant * d.voltage_limit / d.resistance
    rule = 0.7 * d.voltage_limit**2 / p
    if rule > MIN_RESISTANCE:  # R = 0.7 U^2 / P (to the gear's rounding), stall = effort
        assert stall == pytest.approx(effort, rel=2e-3)
        assert d.resistance == pytest.approx(rule, rel=2e-3)
    else:  # an effort beyond any small catalogue motor: R at its floor, the stall at most the effort
        assert d.resistance == pytest.approx(MIN_RESISTANCE, rel=1e-12) and stall <= effort * (1 + 2e-3)
    lo, hi = RULE_RANGES["power"]
    if lo <= p <= hi:
        r_lo, r_hi = RULE_RANGES["resistance"]
        assert r_lo * 0.999 <= d.resistance <= r_hi
    assert d.inductance == pytest.approx(1e-3 * d.resistance, rel=1e-2)


def test_hobby_arm_gets_12_volts():
    from pathlib import Path

    urdf = Path(__file__).resolve().parents[1] / "examples/arms/so101/so101_new_calib.urdf"
    arm = pinvsc.Robot.from_urdf(urdf, tool_frame="gripper_frame_link", drives="auto", locked_joints=["gripper"])
    assert {d.voltage_limit for d in arm.drives} == {12.0}  # P = 100 W by its placeholder limits


def test_errors_are_pinvsc_errors(tmp_path):
    bad = _urdf(tmp_path, MOTOR.sub('<pinvsc:motor resistnce="1"/>', PAPER, count=1))
    with pytest.raises(PinvscError, match="unknown attributes.*resistnce.*valid: resistance"):
        pinvsc.Robot.from_urdf(bad, drives="auto")
