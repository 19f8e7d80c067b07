"""xacro descriptions (pinvsc.model.xacro_files), package folders one level off, portable scenarios."""

from __future__ import annotations

import builtins
import shutil
import tomllib
import warnings
from pathlib import Path

import pytest

import pinvsc
from pinvsc.model import xacro_files
from pinvsc.errors import PackageNotFound, PinvscError, RobotFileError
from pinvsc.model.loading import build_model

DATA = Path(__file__).parent / "data" / "open_manipulator_x"
PKG = "open_manipulator_description"
XACRO = DATA / PKG / "urdf" / "open_manipulator_x" / "open_manipulator_x.urdf.xacro"
GRIPPER = ["gripper_left_joint", "gripper_right_joint"]
ARM_JOINTS = ["joint1", "joint2", "joint3", "joint4"]


def test_committed_xacro_loads():
    model, _ = build_model(XACRO, [str(DATA)])
    assert list(model.names)[1:] == ARM_JOINTS + GRIPPER
    arm = pinvsc.Robot.from_urdf(XACRO, tool_frame="end_effector_link", drives="auto",
                                 package_dirs=[str(DATA)], locked_joints=GRIPPER)
    assert arm.joint_names == ARM_JOINTS
    assert arm.model.existFrame("link5") and arm.model.existFrame("end_effector_link")


def test_xacro_args_change_the_names_and_survive_pickling():
    import pickle

    locked = ["left_" + n for n in GRIPPER]
    arm = pinvsc.Robot.from_urdf(XACRO, tool_frame="left_end_effector_link", drives="auto",
                                 package_dirs=[str(DATA)], locked_joints=locked, xacro_args={"prefix": "left_"})
    assert arm.joint_names == ["left_" + n for n in ARM_JOINTS]
    assert arm.xacro_args == {"prefix": "left_"}
    plain = pinvsc.Robot.from_urdf(XACRO, tool_frame="end_effector_link", drives="auto", locked_joints=GRIPPER)
    assert plain.joint_names == ARM_JOINTS
    assert pickle.loads(pickle.dumps(arm)).joint_names == arm.joint_names


def test_xacro_namespace_without_the_suffix_is_not_expanded_unless_asked(tmp_path):
    """Issue 31: a .urdf whose root declares the xacro namespace is code only when the caller says so."""
    tree = tmp_path / "tree"
    shutil.copytree(DATA, tree)
    top = tree / PKG / "urdf" / "open_manipulator_x" / "omx.urdf"
    top.write_bytes(XACRO.read_bytes())
    assert not xacro_files.is_xacro(top) and xacro_files.is_xacro(top, xacro=True)
    with pytest.raises(RobotFileError, match=r"is not read as xacro: only files named \.xacro.*xacro=True") as err:
        pinvsc.Robot.from_urdf(top, tool_frame="end_effector_link", drives="auto", locked_joints=GRIPPER)
    assert err.value.file == str(top)
    assert list(build_model(top, xacro=True)[0].names)[1:] == ARM_JOINTS + GRIPPER  # $(find) through the parents
    arm = pinvsc.Robot.from_urdf(top, tool_frame="end_effector_link", drives="auto", locked_joints=GRIPPER,
                                 xacro=True)
    assert arm.xacro and arm.joint_names == ARM_JOINTS
    import pickle

    assert pickle.loads(pickle.dumps(arm)).joint_names == ARM_JOINTS  # the flag travels with the arm
    plain = tree / "plain.urdf"  # an expanded URDF may keep the namespace declaration: it loads as a URDF
    plain.write_bytes(xacro_files.expand(XACRO, [str(DATA)]).replace(b"<robot ", b'<robot xmlns:xacro='
                                                                           b'"http://www.ros.org/wiki/xacro" ', 1))
    assert pinvsc.Robot.from_urdf(plain, tool_frame="end_effector_link", drives="auto",
                                  locked_joints=GRIPPER).joint_names == ARM_JOINTS


def test_missing_xacro_package_says_how_to_expand(monkeypatch, tmp_path):
    real = builtins.__import__

    def no_xacro(name, *args, **kwargs):
        if name == "xacro" or name.startswith("xacro."):
            raise ImportError("no xacro")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_xacro)
    monkeypatch.setattr(xacro_files, "_CACHE", {})
    with pytest.raises(RobotFileError, match=r"xacro package is not installed.*pip install xacro.*xacro .*> .*"
                                             r"open_manipulator_x\.urdf`"):
        build_model(XACRO, [str(DATA)])


def test_xacro_elements_in_a_plain_urdf_are_named(tmp_path):
    bad = tmp_path / "arm.urdf"
    bad.write_text('<robot name="a"><xacro:macro name="m"/></robot>')
    with pytest.raises(RobotFileError, match="looks like xacro"):
        pinvsc.Robot.from_urdf(bad)


def _outside_copy(tmp_path) -> Path:
    """The top xacro file alone, outside its package: $(find) needs the package folder."""
    top = tmp_path / "alone" / "omx.urdf.xacro"
    top.parent.mkdir(parents=True)
    top.write_bytes(XACRO.read_bytes())
    return top


@pytest.mark.parametrize("given", [DATA / PKG, DATA / PKG / "meshes", DATA.parent])
def test_package_dir_one_level_off_names_the_folder(tmp_path, given):
    with pytest.raises(PackageNotFound) as err:
        build_model(_outside_copy(tmp_path), [str(given)])
    text = str(err.value)
    assert f"package {PKG!r} not found" in text
    assert f"give the folder that contains {PKG}/, i.e. {str(DATA.resolve())!r}" in text
    assert list(build_model(_outside_copy(tmp_path / "b"), [str(DATA)])[0].names)[1:] == ARM_JOINTS + GRIPPER


def _plain_urdf(tmp_path, mesh: str) -> Path:
    path = tmp_path / "one.urdf"
    path.write_text(f"""<robot name="one"><link name="base"/>
  <link name="l1"><visual><geometry><mesh filename="{mesh}"/></geometry></visual>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="tool"/><joint name="t" type="fixed"><parent link="l1"/><child link="tool"/></joint></robot>""")
    return path


def test_mesh_package_one_level_off_differs_from_a_missing_mesh(tmp_path):
    # meshes are needed only where something is drawn: a mesh not found is a warning (pinvsc.model.packages)
    from pinvsc.errors import MeshWarning

    mesh = f"package://{PKG}/meshes/open_manipulator_x/link1.stl"
    urdf = _plain_urdf(tmp_path, mesh)
    with pytest.warns(MeshWarning, match=rf"package {PKG!r} not found.*i\.e\. {str(DATA.resolve())!r}"):
        pinvsc.Robot.from_urdf(urdf, drives="auto", package_dirs=[str(DATA / PKG)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshWarning)
        assert pinvsc.Robot.from_urdf(urdf, drives="auto", package_dirs=[str(DATA)]).nv == 1
    (tmp_path / "b").mkdir()
    urdf = _plain_urdf(tmp_path / "b", f"package://{PKG}/meshes/no_such.stl")
    with pytest.warns(MeshWarning, match="has no such files") as said:
        pinvsc.Robot.from_urdf(urdf, drives="auto", package_dirs=[str(DATA)])
    assert "not found in the folders searched" not in str(said[0].message)


def _init(tmp_path, *extra) -> Path:
    from pinvsc.cli.parser import main

    out = tmp_path / "scenarios" / "omx.toml"
    out.parent.mkdir(parents=True)
    urdf = tmp_path / "arm" / PKG / "urdf" / "open_manipulator_x" / XACRO.name
    code = main(["init", "--urdf", str(urdf), "--tool-frame", "end_effector_link", "--drives", "auto",
                 "--package-dir", str(tmp_path / "arm"), "--lock", GRIPPER[0], "--lock", GRIPPER[1],
                 "-o", str(out), *extra])
    assert code == 0
    return out


def test_init_writes_relative_paths_that_survive_a_move(tmp_path):
    from pinvsc.scenario.files import load_scenario

    shutil.copytree(DATA, tmp_path / "a" / "arm")
    out = _init(tmp_path / "a", "--xacro-arg", "prefix:=")
    arm_section = tomllib.loads(out.read_text())["arm"]
    assert arm_section["urdf"] == f"../arm/{PKG}/urdf/open_manipulator_x/{XACRO.name}"
    assert arm_section["package_dirs"] == ["../arm"]
    assert arm_section["xacro_args"] == {"prefix": ""}
    shutil.move(tmp_path / "a", tmp_path / "moved")
    arm = load_scenario(tmp_path / "moved" / "scenarios" / "omx.toml").build_arm()
    assert arm.joint_names == ARM_JOINTS
    assert Path(arm.urdf_path).is_relative_to(tmp_path / "moved")


def test_scenario_xacro_args_are_checked(tmp_path):
    from pinvsc.errors import ScenarioError
    from pinvsc.scenario.files import load_scenario

    sc = tmp_path / "s.toml"
    sc.write_text(f'[arm]\nurdf = "{XACRO}"\ntool_frame = "end_effector_link"\nxacro_args = ["prefix"]\n'
                  "[path]\noffset = [0, 0, 0.01]\n")
    with pytest.raises(ScenarioError, match="xacro_args must be a table"):
        load_scenario(sc).build_arm()


def test_bad_xacro_arg_flag():
    from pinvsc.cli.parser import main

    with pytest.raises(PinvscError, match="NAME:=VALUE"):
        from pinvsc.cli.setup import xacro_flags

        xacro_flags(["prefix=left_"])
    assert main(["init", "--urdf", str(XACRO), "--tool-frame", "x", "--xacro-arg", "oops"]) != 0


def test_an_expanded_urdf_keeping_the_namespace_and_commented_expressions_is_a_urdf(tmp_path):
    """xacro's own output keeps xmlns:xacro and the comments, ${...} in them (example-robot-data's TALOS arm)."""
    text = xacro_files.expand(XACRO, [str(DATA)]).replace(
        b"<robot ", b'<robot xmlns:xacro="http://www.ros.org/wiki/xacro" ', 1).replace(
        b"</robot>", b'<!-- <limit soft_lower_limit="${-140.0 * deg_to_rad}"/> $(arg x) --></robot>')
    tree = tmp_path / "tree"  # the URDF beside its package folder: package:// found through the parents
    shutil.copytree(DATA, tree)
    (tree / "arm.urdf").write_bytes(text)
    assert pinvsc.Robot.from_urdf(tree / "arm.urdf", tool_frame="end_effector_link", drives="auto",
                                  locked_joints=GRIPPER).joint_names == ARM_JOINTS
    (tree / "arm.urdf").write_bytes(text.replace(b'name="link5"', b'name="${prefix}link5"'))
    with pytest.raises(RobotFileError, match="substitutions"):  # in an attribute: not a URDF
        pinvsc.Robot.from_urdf(tree / "arm.urdf", tool_frame="end_effector_link", drives="auto",
                               locked_joints=GRIPPER)
