"""xacro substitution arguments (pinvsc.model.xacro_args) and `pinvsc expand` (pinvsc.cli.xacro_command):
an argument without a value is named with the file's others and how to pass it, and the expansion
command the error prints works when run (issue 32)."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import pinvsc
from pinvsc.cli.exit_codes import EXIT_BAD_INPUT
from pinvsc.cli.parser import main
from pinvsc.errors import RobotFileError, ScenarioError, XacroArgumentMissing
from pinvsc.model import xacro_files
from pinvsc.model.xacro_args import declared_arguments

DATA = Path(__file__).parent / "data"
UR_PKG = DATA / "ur_description"
UR = UR_PKG / "ur_description" / "urdf" / "ur.urdf.xacro"
NS = 'xmlns:xacro="http://www.ros.org/wiki/xacro"'
INERTIAL = ('<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
            '</inertial>')


def _run_printed(command: str, cwd: Path, **values) -> subprocess.CompletedProcess:
    """The printed ``pinvsc expand ...`` with each ``NAME:=VALUE`` given a value, run as a shell user would."""
    words = shlex.split(command)
    assert words[:2] == ["pinvsc", "expand"], command
    for name, value in values.items():
        words = [f"{name}:={value}" if w == f"{name}:=VALUE" else w for w in words]
    assert not any(w.endswith(":=VALUE") for w in words), words
    return subprocess.run([sys.executable, "-m", "pinvsc.cli", *words[1:]], cwd=cwd, capture_output=True,
                          text=True, timeout=300, env=dict(os.environ, PYTHONWARNINGS="ignore"))


def test_ur_without_name_names_the_argument_and_how_to_pass_it(tmp_path):
    with pytest.raises(XacroArgumentMissing) as err:
        xacro_files.expand(UR, [], {"ur_type": "ur10e"})
    e, text = err.value, str(err.value)
    assert e.argument == "name" and e.file == str(UR.resolve())
    import pickle

    assert pickle.loads(pickle.dumps(e)).command == e.command
    assert "--xacro-arg name:=VALUE" in text and "xacro_args = { name = \"VALUE\" }" in text
    assert "root element" in text and "its default 'ur' does not apply there" in text
    assert e.arguments["ur_type"] == "ur5x" and "ur_type ('ur5x')" in text  # the others, with defaults
    assert "Undefined substitution argument" not in text
    # the printed command, with the argument added, expands the file (and the same URDF as the loader)
    done = _run_printed(e.command, tmp_path, name="ur")
    assert done.returncode == 0, done.stderr
    out = tmp_path / "ur.urdf"
    assert out.read_bytes() == xacro_files.expand(UR, [], {"ur_type": "ur10e", "name": "ur"})
    assert out.read_bytes().count(b"<joint ") == 12


def test_ur_loaded_by_init_without_name_is_a_clean_cli_error(tmp_path, capsys):
    code = main(["init", "--urdf", str(UR), "--tool-frame", "tool0", "--xacro-arg", "ur_type:=ur10e",
                 "-o", str(tmp_path / "ur.toml")])
    said = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT
    assert "needs the argument 'name'" in said and "--xacro-arg name:=VALUE" in said
    assert "Traceback" not in said and not (tmp_path / "ur.toml").exists()


def _mini(root: Path) -> Path:
    """A top file outside its package that includes a macro file using $(arg name), declared nowhere."""
    pkg = root / "pkgs" / "mini_description" / "urdf"
    pkg.mkdir(parents=True)
    (pkg / "arm_macro.xacro").write_text(
        f'<robot {NS}><xacro:arg name="size" default="0.1"/><xacro:macro name="arm">'
        f'<link name="$(arg name)_base"/><link name="$(arg name)_l1">{INERTIAL}</link>'
        '<joint name="$(arg name)_j1" type="revolute"><parent link="$(arg name)_base"/>'
        '<child link="$(arg name)_l1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/>'
        '</joint><link name="$(arg name)_tool"/><joint name="$(arg name)_t" type="fixed">'
        '<parent link="$(arg name)_l1"/><child link="$(arg name)_tool"/><origin xyz="0 0 $(arg size)"/></joint>'
        '</xacro:macro></robot>')
    top = root / "work dir" / "mini.urdf.xacro"  # a space in the path: the printed command quotes it
    top.parent.mkdir()
    top.write_text(f'<robot name="mini" {NS}><xacro:arg name="colour" default="grey"/>'
                   '<xacro:include filename="$(find mini_description)/urdf/arm_macro.xacro"/><xacro:arm/></robot>')
    return top


def test_an_argument_declared_nowhere_is_named_with_the_declared_ones(tmp_path):
    top = _mini(tmp_path)
    dirs = [str(tmp_path / "pkgs")]
    with pytest.raises(XacroArgumentMissing) as err:
        pinvsc.Robot.from_urdf(top, tool_frame="arm_tool", drives="auto", package_dirs=dirs,
                               xacro_args={"size": "0.2"})
    e, text = err.value, str(err.value)
    assert e.argument == "name" and "no <xacro:arg> declares it" in text
    assert e.arguments == {"colour": "grey", "size": "0.1"}  # the top file's and the included file's
    assert "--package-dir" in e.command and "size:=0.2" in e.command
    done = _run_printed(e.command, tmp_path, name="arm")
    assert done.returncode == 0, done.stderr
    urdf = tmp_path / "mini.urdf"
    assert b'name="arm_j1"' in urdf.read_bytes() and b'xyz="0 0 0.2"' in urdf.read_bytes()
    arm = pinvsc.Robot.from_urdf(top, tool_frame="arm_tool", drives="auto", package_dirs=dirs,
                                 xacro_args={"size": "0.2", "name": "arm"})
    assert arm.joint_names == ["arm_j1"]


def test_declarations_of_includes_are_read_where_their_names_can_be_worked_out(tmp_path):
    top = _mini(tmp_path)
    find = {"mini_description": tmp_path / "pkgs" / "mini_description"}.get
    assert declared_arguments(top, find, {}) == {"colour": "grey", "size": "0.1"}
    assert declared_arguments(top, lambda pkg: None, {}) == {"colour": "grey"}  # the include not found
    ur = declared_arguments(UR, {"ur_description": UR_PKG / "ur_description"}.get, {})
    assert list(ur)[:3] == ["name", "ur_type", "tf_prefix"] and len(ur) >= 12


def test_expand_command_writes_prints_and_refuses(tmp_path, capsys):
    top = _mini(tmp_path)
    out = tmp_path / "mini.urdf"
    args = [str(top), "--package-dir", str(tmp_path / "pkgs"), "--xacro-arg", "name:=a"]
    assert main(["expand", *args, "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out and b'name="a_j1"' in out.read_bytes()
    assert main(["expand", *args]) == 0
    assert capsys.readouterr().out.encode() == out.read_bytes()  # without -o: printed
    assert main(["expand", *args, "-o", str(top)]) == EXIT_BAD_INPUT  # never over the xacro file
    assert "is the xacro file itself" in capsys.readouterr().err
    plain = tmp_path / "mini_copy.urdf"
    shutil.copy(top, plain)
    assert main(["expand", str(plain), "--package-dir", str(tmp_path / "pkgs"), "--xacro-arg", "name:=b"]) \
        == EXIT_BAD_INPUT
    assert "is not named .xacro" in capsys.readouterr().err
    assert main(["expand", str(plain), "--xacro", "--package-dir", str(tmp_path / "pkgs"), "--xacro-arg",
                 "name:=b", "-o", str(tmp_path / "b.urdf")]) == 0


def test_init_xacro_flag_is_written_to_the_scenario(tmp_path):
    omx = DATA / "open_manipulator_x"
    shutil.copytree(omx, tmp_path / "arm")
    folder = tmp_path / "arm" / "open_manipulator_description" / "urdf" / "open_manipulator_x"
    plain = folder / "omx.urdf"  # xacro content under a URDF's name
    plain.write_bytes((folder / "open_manipulator_x.urdf.xacro").read_bytes())
    out = tmp_path / "omx.toml"
    base = ["init", "--urdf", str(plain), "--tool-frame", "end_effector_link", "--drives", "auto",
            "--lock", "gripper_left_joint", "--lock", "gripper_right_joint", "-o", str(out)]
    assert main(base) == EXIT_BAD_INPUT  # a .urdf is not expanded unless asked
    assert main([*base, "--xacro"]) == 0
    assert tomllib.loads(out.read_text())["arm"]["xacro"] is True
    from pinvsc.scenario.files import load_scenario

    assert load_scenario(out).build_arm().joint_names == ["joint1", "joint2", "joint3", "joint4"]
    out.write_text(out.read_text().replace("xacro = true", 'xacro = "yes"'))
    with pytest.raises(ScenarioError, match=r"\[arm\] xacro = 'yes' must be true or false") as err:
        load_scenario(out).build_arm()
    assert (err.value.section, err.value.key) == ("arm", "xacro")


def test_a_bad_xacro_flag_in_python_is_named(tmp_path):
    with pytest.raises(RobotFileError, match="xacro must be True, False or None"):
        pinvsc.Robot.from_urdf(_mini(tmp_path), xacro="yes")
