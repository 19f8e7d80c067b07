"""Issue 31, items 2 and 4: no input is ever an output, and every input is bounded.

- every command refuses an output path that is (symbolic links resolved, hard links by inode) one of its
  inputs: the scenario, the URDF, a mesh, the path's CSV, a controller file, user code; the input is untouched;
- TOML and JSON inputs nest at most 32 levels and hold texts of at most 4096 characters: deeper or longer is a
  clean error naming the file and key (never a RecursionError traceback, never 10 MB echoed);
- a payload offset beyond the arm's reach is refused naming ``[arm] payload.offset`` and the reach;
- the IK knots follow the path: a 100-turn circle stays on its circle within the IK's position tolerance;
- a long path shows the IK's progress.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

import pinvsc
from pinvsc.cli.parser import main
from pinvsc.errors import ParameterError, ParameterWarning, ScenarioError
from pinvsc.io import read_json
from pinvsc.scenario.schema import bundled_scenario

ROOT = Path(__file__).parents[1]
QUICK = ["--horizon", "0.2"]
UR5_Q0 = np.array([3.2059, -0.1869, 1.3113, -2.2974, 4.8992, -2.9442])


@pytest.fixture
def own_arm(tmp_path):
    """A copy of the paper arm with a visual mesh (``link1.stl``), and a scenario of it (``sc.toml``)."""
    text = pinvsc.paper_arm_urdf().read_text()
    link = '<link name="link1">'
    assert link in text
    text = text.replace(link, link + '<visual><geometry><mesh filename="link1.stl"/></geometry></visual>', 1)
    (tmp_path / "arm.urdf").write_text(text)
    (tmp_path / "link1.stl").write_text("solid link1\nendsolid link1\n")
    scenario = bundled_scenario().read_text().replace('urdf = "paper_arm"', 'urdf = "arm.urdf"')
    assert 'urdf = "arm.urdf"' in scenario
    (tmp_path / "sc.toml").write_text(scenario)
    return tmp_path


def _snapshot(folder: Path) -> dict:
    return {p.name: (p.read_bytes() if p.is_file() else None) for p in sorted(folder.iterdir())}


def _refused(capsys, argv, folder, said):
    """``main(argv)`` refuses with exit 2 naming ``said``; nothing in ``folder`` changes."""
    before = _snapshot(folder)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "of this command: writing there would replace it" in err and said in err, err
    assert _snapshot(folder) == before, "an input changed, or a file was written"
    return err


# ------------------------------------------------------------------ no input is an output
def test_animate_refuses_to_write_over_the_scenarios_urdf(own_arm, capsys):
    """The probe: ``animate SCENARIO --out arm.urdf`` replaced the URDF by HTML, rc 0."""
    _refused(capsys, ["animate", str(own_arm / "sc.toml"), "--out", str(own_arm / "arm.urdf"), *QUICK],
             own_arm, "input URDF")


def test_init_refuses_to_write_over_its_urdf(own_arm, capsys):
    """The probe: ``init --urdf arm.urdf -o arm.urdf`` replaced the URDF by the TOML, rc 0."""
    _refused(capsys, ["init", "--urdf", str(own_arm / "arm.urdf"), "--tool-frame", "tool",
                      "-o", str(own_arm / "arm.urdf")], own_arm, "input URDF")


@pytest.mark.parametrize("link", ["symbolic", "hard"])
def test_an_output_that_links_to_an_input_is_refused(own_arm, capsys, link):
    (os.symlink if link == "symbolic" else os.link)(own_arm / "arm.urdf", own_arm / "page.html")
    err = _refused(capsys, ["animate", str(own_arm / "sc.toml"), "--out", str(own_arm / "page.html"), *QUICK],
                   own_arm, "input URDF")
    assert ("through a link" in err) == (link == "symbolic")


def test_meshes_controller_files_and_user_code_are_inputs(own_arm, capsys):
    _refused(capsys, ["animate", str(own_arm / "sc.toml"), "--out", str(own_arm / "link1.stl"), *QUICK],
             own_arm, "input mesh")
    ctl = own_arm / "o.json"
    ctl.write_text(json.dumps({"controller": pinvsc.paper_vsc("sat").describe()}))
    _refused(capsys, ["animate", str(own_arm / "sc.toml"), "--controller", str(ctl), "--out", str(ctl), *QUICK],
             own_arm, "input controller file")
    (own_arm / "mine.py").write_text("X = 1\n")
    _refused(capsys, ["animate", str(own_arm / "sc.toml"), "--plugin", str(own_arm / "mine.py"),
                      "--out", str(own_arm / "mine.py"), *QUICK], own_arm, "input plugin")
    _refused(capsys, ["animate", str(own_arm / "sc.toml"), "--out", str(own_arm / "sc.toml"), *QUICK],
             own_arm, "input scenario")


def test_a_folder_commands_files_are_checked_too(own_arm, capsys):
    """simulate and robustness write named files in a folder: one of them an input is refused."""
    folder = own_arm / "run"
    folder.mkdir()
    ctl = folder / "metrics.json"  # a controller file where simulate writes its metrics
    ctl.write_text(json.dumps({"controller": pinvsc.paper_vsc("sat").describe()}))
    _refused(capsys, ["simulate", str(own_arm / "sc.toml"), "--controller", str(ctl), "--out", str(folder), *QUICK],
             folder, "input controller file")
    (folder / "robustness.json").write_text(ctl.read_text())
    _refused(capsys, ["robustness", str(own_arm / "sc.toml"), "-n", "1", "--controller",
                      str(folder / "robustness.json"), "--out", str(folder), *QUICK], folder, "input controller file")


def test_optimize_refuses_every_file_it_writes_and_the_csv_is_an_input(tmp_path, capsys):
    """``optimize --out X.json`` writes X.json, X.toml and X.interrupted.json: none may be an input, here the
    scenario's pose CSV (named X.interrupted.json by a slip)."""
    pts = [[0.2, 0.0, 0.0 + 0.02 * i] for i in range(3)]
    rows = "x,y,z,qw,qx,qy,qz\n" + "".join(f"{x},{y},{z},1,0,0,0\n" for x, y, z in pts)
    (tmp_path / "x.interrupted.json").write_text(rows)
    (tmp_path / "sc.toml").write_text('[arm]\nurdf = "paper_arm"\ntool_frame = "tool"\n[path]\nkind = "poses"\n'
                                      'file = "x.interrupted.json"\norientation = "free"\nduration = 1.0\n'
                                      'q0 = [1.23, -2.46, -0.34]\n')
    _refused(capsys, ["optimize", str(tmp_path / "sc.toml"), "--maxiter", "2", "--out", str(tmp_path / "x.json")],
             tmp_path, "input path file")


def test_paper_refuses_a_urdf_where_it_writes(tmp_path, capsys):
    (tmp_path / "report.md").write_text(pinvsc.paper_arm_urdf().read_text())
    _refused(capsys, ["paper", "--quick", "--urdf", str(tmp_path / "report.md"), "--out", str(tmp_path)],
             tmp_path, "input URDF")


# ------------------------------------------------------------------ bounded inputs
def _small_error(capsys, argv, *said):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err) < 2000, len(err)
    for text in said:
        assert text in err, err
    return err


def test_a_deeply_nested_toml_is_a_clean_error_naming_the_file(tmp_path, capsys):
    """The probe: a deeply nested TOML ended in a 194 kB RecursionError traceback, rc 1."""
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    _small_error(capsys, ["info", str(deep)], "deep.toml", "nests tables or lists deeper than 32 levels")
    less = tmp_path / "less.toml"  # parsed, then refused by its depth, naming where
    less.write_text('[arm]\nurdf = "paper_arm"\ntool_frame = "tool"\nlocked_joints = ' + "[" * 40 + "]" * 40 + "\n")
    _small_error(capsys, ["info", str(less)], "less.toml: [arm] locked_joints[0]", "deeper than 32 levels")
    _small_error(capsys, ["info", "--set", "path.q0=" + "[" * 100_000 + "]" * 100_000], "--set path.q0")


def test_a_deeply_nested_json_is_a_clean_error_naming_the_file(tmp_path, capsys):
    deep = tmp_path / "c.json"
    deep.write_text('{"controller": ' + "[" * 100_000 + "]" * 100_000 + "}")
    _small_error(capsys, ["simulate", "--controller", str(deep), *QUICK, "--out", str(tmp_path / "o")],
                 f"--controller {str(deep)!r}", "deeper than 32 levels")
    with pytest.raises(ValueError, match="deeper than 32 levels"):
        read_json(deep)  # what --resume reads results.json with: a damaged file, not a crash


def test_a_huge_string_is_named_by_its_key_not_echoed(tmp_path, capsys):
    """The probe: a 10 MB tool frame was echoed whole (10 MB of stderr), never naming [arm] tool_frame."""
    text = bundled_scenario().read_text().replace('tool_frame = "tool"', f'tool_frame = "{"f" * 10**7}"')
    (tmp_path / "big.toml").write_text(text)
    _small_error(capsys, ["info", str(tmp_path / "big.toml")],
                 "big.toml: [arm] tool_frame is a text of 10000000 characters; at most 4096")
    _small_error(capsys, ["init", "--urdf", str(pinvsc.paper_arm_urdf()), "--tool-frame", "f" * 10**7,
                          "-o", str(tmp_path / "x.toml")], "--tool-frame is a text of 10000000 characters")
    _small_error(capsys, ["info", "--tool-frame", "no_such_frame"], "[arm] tool_frame", "frames that exist")
    with pytest.raises(pinvsc.errors.FrameNotFound) as info:
        pinvsc.Robot.from_urdf(pinvsc.paper_arm_urdf(), tool_frame="f" * 10**7)
    assert len(str(info.value)) < 1000 and "(10000000 characters)" in str(info.value)


def test_a_payload_offset_beyond_the_arms_reach_is_refused(tmp_path, arm):
    """The probe: an offset of 1e9 m was accepted (M(q) ~ 1e18, g(q) ~ 7.8e6 N m)."""
    assert 0.5 < arm.reach < 1.5  # the paper arm: 0.9 m of links and frames
    with pytest.raises(ParameterError, match=r"beyond the arm's reach of 0\.9 m") as info:
        arm.perturbed(payload_kg=1.0, payload_offset=[1e9, 0.0, 0.0])
    assert info.value.name == "payload_offset"
    text = bundled_scenario().read_text().replace(
        'tool_frame = "tool"', 'tool_frame = "tool"\npayload = { frame = "tool", mass = 1.0, offset = [1e9, 0.0, 0.0] }')
    (tmp_path / "p.toml").write_text(text)
    with pytest.raises(ScenarioError, match=r"p.toml: \[arm\] payload.offset = \[1000000000.0, 0.0, 0.0\].*reach "
                                            r"of 0\.9 m") as info:
        pinvsc.load_scenario(tmp_path / "p.toml").build_arm()
    assert info.value.key == "payload.offset"
    near = arm.perturbed(payload_kg=1.0, payload_offset=[0.0, 0.0, 0.05])  # a tool's length: accepted
    q = np.array(pinvsc.paths.reference.PAPER_Q0)
    assert not np.allclose(near.gravity(q), arm.gravity(q))


# ------------------------------------------------------------------ the IK follows the path
@pytest.fixture(scope="module")
def ur5():
    return pinvsc.load_scenario(ROOT / "examples/arms/ur5/ur5.toml").build_arm()


def _off_circle(arm, ref, circle) -> float:
    s = np.linspace(0.0, 1.0, 16 * len(ref.s_knots))
    x = arm.tool_position(ref._spline()(s))
    return float(np.abs(np.linalg.norm(x - circle.center, axis=1) - circle.radius).max())


def test_a_100_turn_circle_stays_on_its_circle(ur5):
    """The probe: turns = 100 left its 40 mm circle by up to 10.4 mm (two IK knots a turn), no warning."""
    from pinvsc.paths import Circle
    from pinvsc.paths.ik import position_tolerance

    p0 = ur5.tool_position(UR5_Q0)
    many = Circle(p0 - [0.04, 0.0, 0.0], 0.04, [0.0, 0.0, 1.0], turns=100)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ParameterWarning)
        ref = pinvsc.path_reference(ur5, many, 200.0, q0=UR5_Q0, check=False)
    assert len(ref.s_knots) > 16 * 100  # at least one knot each 22.5 degrees of turning
    assert _off_circle(ur5, ref, many) < position_tolerance(many.length)  # 2.5 um on a 25 m path
    one = Circle(p0 - [0.04, 0.0, 0.0], 0.04, [0.0, 0.0, 1.0], turns=1)
    ref1 = pinvsc.path_reference(ur5, one, 2.0, q0=UR5_Q0)
    np.testing.assert_array_equal(ref1.s_knots, np.linspace(0.0, 1.0, 201))  # a path that needs no more: as before


def test_too_many_turns_are_refused_and_an_unmet_path_is_a_warning(ur5, monkeypatch):
    from pinvsc.paths import Circle, knots

    p0 = ur5.tool_position(UR5_Q0)
    circle = Circle(p0 - [0.04, 0.0, 0.0], 0.04, [0.0, 0.0, 1.0], turns=10.3)  # 164.8 knots of turning
    monkeypatch.setattr(knots, "MAX_KNOTS", 100)
    with pytest.raises(ParameterError, match=r"circle path turns through 64\.7\d* rad: it needs 166 IK knots, more "
                                             r"than 100"):
        pinvsc.path_reference(ur5, circle, 20.0, q0=UR5_Q0, check=False)
    monkeypatch.setattr(knots, "MAX_KNOTS", 100_000)
    monkeypatch.setattr(knots, "REFINE_ROUNDS", 0)
    with pytest.warns(ParameterWarning, match=r"leaves the circle by up to .* m between its 201 IK knots"):
        pinvsc.path_reference(ur5, circle, 20.0, q0=UR5_Q0, check=False)


def test_a_long_pose_path_shows_the_iks_progress(ur5, tmp_path, monkeypatch, capsys):
    """The probe: a 533 k-row pose CSV ran for 14 minutes with no progress shown. Here 300 rows, the
    threshold lowered: a log (stderr not a terminal) gets one line when the IK starts."""
    from pinvsc.paths import knots
    from pinvsc.paths.poses import Poses

    monkeypatch.setattr(knots, "PROGRESS_KNOTS", 200)
    p0, R = ur5.tool_position(UR5_Q0), ur5.tool_pose(UR5_Q0).rotation
    from scipy.spatial.transform import Rotation

    w, x, y, z = np.roll(Rotation.from_matrix(R).as_quat(), 1)
    rows = "x,y,z,qw,qx,qy,qz\n" + "".join(f"{p0[0] + 0.05 * i / 299},{p0[1]},{p0[2]},{w},{x},{y},{z}\n"
                                            for i in range(300))
    (tmp_path / "poses.csv").write_text(rows)
    path = Poses.from_csv(tmp_path / "poses.csv")
    ref = pinvsc.path_reference(ur5, path, 2.0, q0=UR5_Q0)
    assert len(ref.s_knots) >= 300
    err = capsys.readouterr().err
    assert "IK knots along the poses: started (" in err and "\r" not in err


def test_a_descriptions_meshes_and_their_gltf_buffers_are_inputs():
    """The Drake iiwa's visual meshes are glTF files that read .bin buffers: both are inputs."""
    from pinvsc.scenario.spec import mesh_files

    data = ROOT / "tests" / "data" / "drake_iiwa"
    urdf = data / "drake_models" / "iiwa_description" / "urdf" / "iiwa14_no_collision.urdf"
    meshes = {p.name for p in mesh_files(urdf, [str(data)])}
    assert {"link_0.gltf", "link_0.bin", "link_3.gltf", "link_3.bin"} <= meshes
    assert mesh_files(data / "missing.urdf") == []  # a file that does not read: the arm's errors, later
