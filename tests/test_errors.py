"""Tests of pinvsc.errors: each bad input raises the documented PinvscError
subclass, and its message names the culprit."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest

import pinvsc
from pinvsc import DCMotor, Robot
from pinvsc import errors
from pinvsc.errors import ChoiceError, DriveError, FrameNotFound, JointLimitError, JointNotFound, PinvscError, RobotFileError

PAPER_TEXT = pinvsc.paper_arm_urdf().read_text()
PAPER_JOINTS = ["joint1", "joint2", "joint3"]
MOTOR = DCMotor(100.0, 1e-5, 1.0, 1e-4, 0.05, 0.05, 24.0)


def write(tmp_path: Path, text: str, name: str = "arm.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def edit(old: str, new: str, count: int = 1) -> str:
    """Replace the first ``count`` matches of ``old`` in the paper arm's text.

    If ``old`` is not in the text literally, its quoted numbers match any
    quoted value, so the tests do not depend on calibrated parameter values.
    """
    if PAPER_TEXT.count(old) >= count:
        return PAPER_TEXT.replace(old, new, count)
    pattern = re.sub(r'"[-+0-9.eE\\]+"', '"[^"]*"', re.escape(old))
    found = len(re.findall(pattern, PAPER_TEXT))
    assert found >= count, old
    return re.sub(pattern, lambda m: new, PAPER_TEXT, count=count)


def test_all_errors_subclass_pinvsc_error():
    classes = [c for _, c in inspect.getmembers(errors, inspect.isclass)
               if issubclass(c, Exception) and not issubclass(c, Warning)]
    assert len(classes) >= 9
    for cls in classes:
        assert issubclass(cls, PinvscError), cls
    assert issubclass(ChoiceError, errors.ParameterError)
    assert issubclass(errors.LimitWarning, UserWarning)  # a warning, not an error: the run is complete


def test_missing_file(tmp_path):
    path = tmp_path / "no_such_arm.urdf"
    with pytest.raises(RobotFileError) as info:
        Robot.from_urdf(path)
    assert str(path) in str(info.value)


def test_directory_instead_of_file(tmp_path):
    with pytest.raises(RobotFileError, match=re.escape(str(tmp_path))):
        Robot.from_urdf(tmp_path)


def test_malformed_xml(tmp_path):
    path = write(tmp_path, PAPER_TEXT.replace("</robot>", ""), "broken.urdf")
    with pytest.raises(RobotFileError) as info:
        Robot.from_urdf(path)
    assert "broken.urdf" in str(info.value)
    assert "XML" in str(info.value)


def test_wrong_root_element(tmp_path):
    path = write(tmp_path, "<?xml version='1.0'?><sdf version='1.7'><model name='m'/></sdf>")
    with pytest.raises(RobotFileError, match="sdf"):
        Robot.from_urdf(path)


def test_invalid_urdf_model_is_robot_file_error(tmp_path):
    # well-formed XML that urdfdom rejects: a joint whose child link does not exist
    path = write(tmp_path, edit('<child link="link2"/>', '<child link="no_such_link"/>'))
    with pytest.raises(RobotFileError, match="could not be loaded"):
        Robot.from_urdf(path)


def test_revolute_joint_without_limit(tmp_path):
    path = write(tmp_path, edit('<limit lower="-3.1416" upper="3.1416" velocity="2.0" effort="25.0"/>', ""))
    with pytest.raises(JointLimitError) as info:
        Robot.from_urdf(path)
    assert "'joint2'" in str(info.value)
    assert "<limit>" in str(info.value)


def test_zero_velocity_limit(tmp_path):
    path = write(tmp_path, edit('velocity="3.0" effort="10.0"', 'velocity="0" effort="10.0"'))
    with pytest.raises(JointLimitError, match="'joint3'.*velocity"):
        Robot.from_urdf(path)


def test_unknown_tool_frame():
    with pytest.raises(FrameNotFound) as info:
        Robot.from_urdf(pinvsc.paper_arm_urdf(), tool_frame="gripper_tip")
    err = info.value
    assert "'gripper_tip'" in str(err)
    assert "'tool'" in str(err) and "'link2'" in str(err)
    assert err.name == "gripper_tip"
    assert "tool" in err.frames


@pytest.mark.parametrize(
    "element, old, new, field",
    [
        ("gear_ratio", '<drake:gear_ratio value="300"/>', '<drake:gear_ratio value="0"/>', "gear_ratio"),
        ("gear_ratio", '<drake:gear_ratio value="300"/>', '<drake:gear_ratio value="-300"/>', "gear_ratio"),
        ("rotor_inertia", '<drake:rotor_inertia value="3.0e-6"/>', '<drake:rotor_inertia value="0"/>', "rotor_inertia"),
        ("rotor_inertia", '<drake:rotor_inertia value="3.0e-6"/>', '<drake:rotor_inertia value="-1e-6"/>', "rotor_inertia"),
        ("resistance", 'resistance="1.0"', 'resistance="0.0"', "resistance"),
        ("resistance", 'resistance="1.0"', 'resistance="-2"', "resistance"),
    ],
)
def test_non_positive_drive_value_in_transmission(tmp_path, element, old, new, field):
    path = write(tmp_path, edit(old, new))  # first occurrence: transmission1 / joint1
    with pytest.raises(DriveError) as info:
        Robot.from_urdf(path)
    msg = str(info.value)
    assert field in msg
    assert "'transmission1'" in msg
    assert "'joint1'" in msg


def test_non_numeric_drive_value_in_transmission(tmp_path):
    path = write(tmp_path, edit('<drake:gear_ratio value="300"/>', '<drake:gear_ratio value="lots"/>'))
    with pytest.raises(DriveError, match="transmission1.*value='lots'"):
        Robot.from_urdf(path)


def test_incomplete_transmission(tmp_path):
    path = write(tmp_path, edit('<drake:rotor_inertia value="3.0e-6"/>', ""))
    with pytest.raises(DriveError) as info:
        Robot.from_urdf(path)
    # a partial transmission is drive data for the fields it gives; the rest must come from elsewhere
    msg = str(info.value)
    assert "'transmission1'" in msg and "rotor_inertia" in msg and "--drives auto" in msg


def test_missing_motor_attribute(tmp_path):
    path = write(tmp_path, edit('torque_constant="0.012"', ""))
    with pytest.raises(DriveError, match="joint1.*torque_constant.*transmission1"):
        Robot.from_urdf(path)


def test_bad_friction_in_urdf(tmp_path):
    path = write(tmp_path, edit('static="0.3"', 'static="0.00001"'))  # below coulomb
    with pytest.raises(DriveError, match="'joint1'.*static"):
        Robot.from_urdf(path)


def test_drive_spec_for_unknown_joint():
    with pytest.raises(JointNotFound) as info:
        pinvsc.load_paper_arm(drives={"joint7": MOTOR})
    msg = str(info.value)
    assert "'joint7'" in msg
    for j in PAPER_JOINTS:
        assert repr(j) in msg
    assert info.value.joints == PAPER_JOINTS


def test_drive_spec_for_locked_joint():
    with pytest.raises(JointNotFound, match="locked.*'joint3'"):
        pinvsc.load_paper_arm(locked_joints=["joint3"], drives={"joint3": MOTOR})


def test_drive_spec_of_wrong_type():
    with pytest.raises(DriveError, match="drives="):
        pinvsc.load_paper_arm(drives=[MOTOR, MOTOR, MOTOR])
    with pytest.raises(DriveError, match="'joint1'"):
        pinvsc.load_paper_arm(drives={"joint1": 42})


def test_drive_spec_field_dict_with_bad_value():
    # some fields over the file's are fine (per field); an unknown key or a bad value is not
    assert pinvsc.load_paper_arm(drives={"joint2": {"gear_ratio": 100.0}}).drives[1].gear_ratio == 100.0
    with pytest.raises(DriveError, match="'joint2'.*unknown keys.*gear_ration"):
        pinvsc.load_paper_arm(drives={"joint2": {"gear_ration": 100.0}})
    with pytest.raises(DriveError, match="'joint2'.*gear_ratio=-1"):
        pinvsc.load_paper_arm(drives={"joint2": {"gear_ratio": -1.0}})


def test_locked_joint_that_does_not_exist():
    with pytest.raises(JointNotFound) as info:
        pinvsc.load_paper_arm(locked_joints=["elbow"])
    msg = str(info.value)
    assert "'elbow'" in msg and "locked joint" in msg
    for j in PAPER_JOINTS:
        assert repr(j) in msg


def test_friction_spec_for_unknown_joint():
    with pytest.raises(JointNotFound, match="friction spec joint 'joint9'"):
        pinvsc.load_paper_arm(friction={"joint9": pinvsc.Friction()})


def test_errors_are_catchable_as_pinvsc_error(tmp_path):
    for call in (
        lambda: Robot.from_urdf(tmp_path / "missing.urdf"),
        lambda: pinvsc.load_paper_arm(locked_joints=["nope"]),
        lambda: Robot.from_urdf(pinvsc.paper_arm_urdf(), tool_frame="nope"),
        lambda: DCMotor(0, 1, 1, 1, 1, 1, 1),
    ):
        with pytest.raises(PinvscError):
            call()


def test_errors_survive_a_process_pool():
    # a worker's error comes back as itself (not BrokenProcessPool / TypeError on unpickling)
    import pickle

    from pinvsc.errors import ChoiceError, FrameNotFound, JointNotFound

    for err in (ChoiceError("switch", "x", ["sat", "sign"]), FrameNotFound("tip", ["tool"]),
                JointNotFound("j9", ["joint1"], what="locked joint")):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err) and back.__dict__ == err.__dict__


# --- errors keep what they know: the cause (``raise ... from exc``) and the values as attributes

def test_malformed_urdf_keeps_the_parse_error_and_the_file(tmp_path):
    import xml.etree.ElementTree as ET

    path = write(tmp_path, PAPER_TEXT.replace("</robot>", ""), "broken.urdf")
    with pytest.raises(RobotFileError) as info:
        Robot.from_urdf(path)
    assert isinstance(info.value.__cause__, ET.ParseError)
    assert info.value.file == str(path)


def test_urdf_that_is_a_folder_names_the_file(tmp_path):
    with pytest.raises(RobotFileError) as info:
        Robot.from_urdf(tmp_path)  # a folder: exists, cannot be read as a file
    assert info.value.file == str(tmp_path)


def test_non_numeric_drive_value_keeps_the_chain_and_names_the_joint():
    with pytest.raises(DriveError) as info:
        pinvsc.load_paper_arm(drives={"joint1": {"resistance": "lots"}})
    err = info.value
    assert err.joint == "joint1" and err.sources["resistance"] == "given" and err.sources["gear_ratio"] == "drake"
    inner = err.__cause__  # DCMotor's check of the value, then float()'s refusal
    assert isinstance(inner, DriveError) and str(inner) == "drive resistance='lots' is not a number"
    assert isinstance(inner.__cause__, ValueError) and "'lots'" in str(inner.__cause__)


def test_choice_error_carries_name_value_and_choices():
    from pinvsc.control.vsc import SWITCHES

    with pytest.raises(ChoiceError) as info:
        pinvsc.VSC(switch="nope")
    err = info.value
    assert (err.name, err.value, err.choices) == ("switch", "nope", list(SWITCHES))
    assert (err.parameter, err.valid) == (err.name, err.choices)  # the older spellings still read
    assert str(err) == f"switch='nope' is not valid; valid choices: {', '.join(map(repr, SWITCHES))}"


def test_structured_fields_survive_pickling():
    import pickle

    for err in (ChoiceError("switch", "nope", ["sign", "sat"]),
                errors.ParameterError("gain lam=-1 must be finite and >= 0", name="lam", value=-1),
                errors.ScenarioError("s.toml: [path] kind = 'x': no", file="s.toml", section="path", key="kind",
                                     value="x"),
                DriveError("joint 'j1': bad", joint="j1", sources={"resistance": "scenario"}),
                RobotFileError("URDF file 'a.urdf' cannot be read", file="a.urdf")):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err) and vars(back) == vars(err)


def test_fields_default_to_none_so_a_bare_message_still_works():
    assert vars(errors.ScenarioError("m")) == {"file": None, "section": None, "key": None, "value": None}
    assert vars(errors.ParameterError("m")) == {"name": None, "value": None}
    assert errors.ResourceError("m").name is None and RobotFileError("m").file is None
    assert DriveError("m").joint is None and DriveError("m").sources == {}  # a dict: callers look in it
    assert str(errors.ScenarioError("m")) == "m"


def test_bad_gain_names_the_gain_and_keeps_the_cause():
    with pytest.raises(errors.ParameterError) as info:
        pinvsc.VSC(lam="fast")
    assert (info.value.name, info.value.value) == ("lam", "fast")
    assert isinstance(info.value.__cause__, TypeError)


def test_bad_cli_value_keeps_the_cause_and_names_the_flag():
    from pinvsc.cli.commands import _grid, _parse_constraint

    with pytest.raises(errors.ParameterError) as info:
        _grid("1:x:5", "lam")
    assert isinstance(info.value.__cause__, ValueError)
    assert (info.value.name, info.value.value) == ("--lam", "1:x:5")
    with pytest.raises(errors.ScenarioError) as info:
        _parse_constraint("ew_max_mm=lots")
    assert isinstance(info.value.__cause__, ValueError)
    assert (info.value.key, info.value.value) == ("--constraint", "ew_max_mm=lots")


def test_cli_error_with_a_cause_prints_one_line(tmp_path, capsys):
    # a chained error (ScenarioError from json's ValueError) reaches the user as its message alone
    from pinvsc.cli import main

    bad = tmp_path / "gains.json"
    bad.write_text("{not json")
    assert main(["simulate", "--controller", str(bad), "--horizon", "0.1", "--out", str(tmp_path / "o")]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("pinvsc: error: --controller ") and "neither a scenario TOML" in lines[0]
    assert "Traceback" not in captured.err + captured.out and "caused" not in captured.err


def test_a_scenario_error_carries_its_file_section_and_key(tmp_path):
    """Callers read where a scenario is wrong from the error's fields, not from its message."""
    from pinvsc.errors import ScenarioError
    from pinvsc.scenario.files import load_scenario

    from pinvsc.scenario.schema import bundled_scenario

    text = bundled_scenario().read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("k_sigma = 0.01", "k_sigma = 0.01\nkappa = 3.0", 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    err = info.value
    assert (err.file, err.section, err.key) == (str(bad), "controller", "kappa")
    assert "[controller] kappa" in str(err)
    bad.write_text(text.replace("[simulation]", '[simulation]\nfeedforward = "inverse"', 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    assert (info.value.section, info.value.key) == ("simulation", "feedforward")
