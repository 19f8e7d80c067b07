"""Where `pinvsc init` starts the arm (pinvsc.scenario.posture): over the base, away from the limits and
singularities, or at the description's own SRDF posture; the scenario's q0 comment says which."""

from __future__ import annotations

import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import ScenarioError
from pinvsc.model.loading import example_robot
from pinvsc.scenario import posture
from pinvsc.scenario.posture import (BASE_CLEARANCE, LIMIT_MARGIN, base_height, joints_height, reach, rule_posture,
                                     srdf_beside, start_posture)

DRAKE = Path(__file__).parent / "data" / "drake_iiwa" / "drake_models" / "iiwa_description" / "urdf"
ARMS = {"ur5": (str(example_robot("ur5")[0]), "tool0"),
        "iiwa14": (str(DRAKE / "iiwa14_no_collision.urdf"), "iiwa_link_ee")}


def _arm(name):
    urdf, tool = ARMS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return pinvsc.Robot.from_urdf(urdf, tool_frame=tool, drives="auto")


@pytest.mark.parametrize("name", list(ARMS))
def test_the_rule_starts_the_tool_over_the_base(name):
    arm = _arm(name)
    p = rule_posture(arm, "hold")
    assert p.height == pytest.approx(base_height(arm, p.q)) and p.height >= BASE_CLEARANCE * reach(arm)
    assert joints_height(arm, p.q) >= -posture.JOINT_SLACK
    lo, hi = posture.sampling_box(arm)
    assert np.all(p.q >= lo + LIMIT_MARGIN * (hi - lo) - 1e-4) and np.all(p.q <= hi - LIMIT_MARGIN * (hi - lo) + 1e-4)
    sv = np.linalg.svd(arm.tool_jacobian(p.q), compute_uv=False)
    assert sv[-1] > 1e-3 * sv[0]  # away from singularities
    assert "above the base plane" in p.rule and p.source == "init's rule"


def test_without_the_base_condition_the_ur5_starts_below_its_base(monkeypatch):
    # the condition binds: the most dexterous candidate alone puts the UR5's tool under its base
    arm = _arm("ur5")
    monkeypatch.setattr(posture, "BASE_CLEARANCE", -np.inf)
    monkeypatch.setattr(posture, "JOINT_SLACK", np.inf)
    assert rule_posture(arm, "hold").height < 0


def test_the_base_plane_is_the_first_joints_parent_link():
    arm = _arm("ur5")
    # the UR5's shoulder_pan_joint hangs from base_link at the world origin, gravity along -z
    np.testing.assert_allclose(posture.base_point(arm), 0.0, atol=1e-12)
    q = arm.neutral()
    assert base_height(arm, q) == pytest.approx(arm.tool_position(q)[2])


_PLANAR = """<robot name="scara"><link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    </inertial></link>
  <link name="b"><inertial><origin xyz="0.15 0 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
  <joint name="t" type="fixed"><parent link="b"/><child link="tool"/><origin xyz="0.3 0 0"/></joint></robot>"""


def test_an_arm_that_cannot_rise_above_its_base_drops_the_condition_and_says_so(tmp_path):
    urdf = tmp_path / "scara.urdf"
    urdf.write_text(_PLANAR)
    arm = pinvsc.Robot.from_urdf(urdf, tool_frame="tool", drives="auto")
    p = rule_posture(arm, "free")
    assert p.height == pytest.approx(0.0, abs=1e-12)
    assert "that condition dropped" in p.rule


# ------------------------------------------------------------------- SRDF
def _srdf(path: Path, states: dict[str, dict[str, float]]) -> Path:
    body = "".join(f'<group_state name="{n}" group="arm">'
                   + "".join(f'<joint name="{j}" value="{v}"/>' for j, v in js.items()) + "</group_state>"
                   for n, js in states.items())
    path.write_text(f'<?xml version="1.0"?><robot name="x">{body}</robot>')
    return path


def test_an_srdf_home_posture_is_used_first(tmp_path):
    arm = _arm("ur5")
    q = [0.3, -1.2, 1.4, -1.8, -1.5, 0.2]
    srdf = _srdf(tmp_path / "ur5.srdf", {"zero": dict.fromkeys(arm.joint_names, 0.0),
                                         "home": dict(zip(arm.joint_names, q))})
    said = []
    p = start_posture(arm, "hold", srdf=srdf, log=said.append)
    np.testing.assert_allclose(p.q, q)
    assert p.source == "SRDF 'home' (ur5.srdf)" and said == []
    assert p.height == pytest.approx(base_height(arm, q))


def test_an_unusable_srdf_posture_gives_way_to_the_rule_and_says_why(tmp_path):
    arm = _arm("ur5")
    stretched = dict.fromkeys(arm.joint_names, 0.0)  # the UR5 at zero: arm straight out, elbow singular
    partial = dict(list(stretched.items())[:3])
    srdf = _srdf(tmp_path / "ur5.srdf", {"home": stretched, "ready": partial})
    said = []
    p = start_posture(arm, "hold", srdf=srdf, log=said.append)
    assert p.source == "init's rule" and len(said) == 2
    assert "'home'" in said[0] and "singular" in said[0]
    assert "'ready'" in said[1] and "does not give joints" in said[1] and "wrist_3_joint" in said[1]
    with pytest.raises(ScenarioError, match=r"--srdf '.*nope\.srdf': no such file"):
        start_posture(arm, "hold", srdf=tmp_path / "nope.srdf")


def test_an_srdf_beside_the_urdf_is_found(tmp_path):
    pkg = tmp_path / "arm_description"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "srdf").mkdir()
    urdf = pkg / "urdf" / "arm.urdf.xacro"
    assert srdf_beside(urdf) is None
    other = _srdf(pkg / "srdf" / "other.srdf", {})
    assert srdf_beside(urdf) == other  # the only one there
    _srdf(pkg / "srdf" / "third.srdf", {})
    assert srdf_beside(urdf) is None  # two: neither is "the" one
    own = _srdf(pkg / "srdf" / "arm.srdf", {})
    assert srdf_beside(urdf) == own  # the URDF's name


def test_init_writes_the_panda_srdf_posture_and_says_so(tmp_path):
    # example-robot-data's Panda has srdf/panda.srdf beside urdf/panda.urdf, with a "default" state
    out = tmp_path / "panda.toml"
    said = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        pinvsc.init_scenario("panda", "panda_hand", out, drives="auto", log=said.append)
    text = out.read_text()
    q0 = tomllib.loads(text)["path"]["q0"]
    np.testing.assert_allclose(q0, [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398], atol=1e-4)
    line = next(ln for ln in text.splitlines() if ln.startswith("q0 = "))
    assert "the SRDF group state 'default' (panda.srdf" in line and "above the base plane" in line
    assert any("SRDF 'default' (panda.srdf)" in s for s in said)


def test_init_writes_the_rule_in_the_q0_comment(tmp_path):
    out = tmp_path / "iiwa.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        pinvsc.init_scenario(ARMS["iiwa14"][0], "iiwa_link_ee", out, drives="auto", log=lambda s: None)
    line = next(ln for ln in out.read_text().splitlines() if ln.startswith("q0 = "))
    assert "init's rule" in line and "every joint above the base plane" in line
    arm = _arm("iiwa14")
    assert base_height(arm, tomllib.loads(out.read_text())["path"]["q0"]) >= BASE_CLEARANCE * reach(arm)


def test_init_srdf_flag(tmp_path, capsys):
    from pinvsc.cli.parser import main

    arm = _arm("ur5")
    q = [0.3, -1.2, 1.4, -1.8, -1.5, 0.2]
    srdf = _srdf(tmp_path / "mine.srdf", {"ready": dict(zip(arm.joint_names, q))})
    out = tmp_path / "ur5.toml"
    assert main(["init", "--urdf", "ur5", "--tool-frame", "tool0", "--drives", "auto", "--srdf", str(srdf),
                 "-o", str(out)]) == 0
    np.testing.assert_allclose(tomllib.loads(out.read_text())["path"]["q0"], q)
    assert "SRDF 'ready' (mine.srdf)" in capsys.readouterr().out
    assert main(["init", "--urdf", "ur5", "--tool-frame", "tool0", "--drives", "auto", "--srdf",
                 str(tmp_path / "none.srdf"), "-o", str(tmp_path / "b.toml")]) == 2
    assert "no such file" in capsys.readouterr().err and not (tmp_path / "b.toml").exists()
