"""An independent engine: MuJoCo's mass matrix and bias forces of the paper arm
(built from the URDF's numbers as MJCF, rotor inertia as joint armature) equal
Pinocchio's, so the dynamics do not rest on one library alone."""

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import pinvsc

mujoco = pytest.importorskip("mujoco")

TINY_MASS, TINY_INERTIA = 1e-9, 1e-12  # MuJoCo needs mass on a moving body


def _paper_mjcf(arm) -> str:
    root = ET.parse(pinvsc.paper_arm_urdf()).getroot()

    def link(name):
        inertial = root.find(f"link[@name='{name}']/inertial")
        return float(inertial.find("mass").get("value")), float(inertial.find("inertia").get("iyy"))

    def offset(joint):
        return float(root.find(f"joint[@name='{joint}']/origin").get("xyz").split()[0])

    (m1, i1), (m2, i2), (m3, _) = link("link1"), link("link2"), link("wrist_mass")
    a1, a2 = offset("joint2"), offset("joint3")
    arm_j = [d.armature for d in arm.drives]
    t = TINY_INERTIA
    return f"""
<mujoco>
  <option gravity="0 0 -9.81" integrator="Euler"/>
  <worldbody>
    <body name="link1">
      <joint name="joint1" type="hinge" axis="0 -1 0" armature="{arm_j[0]!r}"/>
      <inertial pos="{a1 / 2!r} 0 0" mass="{m1!r}" diaginertia="{t} {i1!r} {i1!r}"/>
      <body name="link2" pos="{a1!r} 0 0">
        <joint name="joint2" type="hinge" axis="0 -1 0" armature="{arm_j[1]!r}"/>
        <inertial pos="{a2 / 2!r} 0 0" mass="{m2!r}" diaginertia="{t} {i2!r} {i2!r}"/>
        <body name="wrist" pos="{a2!r} 0 0">
          <inertial pos="0 0 0" mass="{m3!r}" diaginertia="{t} {t} {t}"/>
        </body>
        <body name="link3" pos="{a2!r} 0 0">
          <joint name="joint3" type="hinge" axis="0 -1 0" armature="{arm_j[2]!r}"/>
          <inertial pos="0 0 0" mass="{TINY_MASS}" diaginertia="{t} {t} {t}"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"""


@pytest.fixture(scope="module")
def engines():
    arm = pinvsc.load_paper_arm()
    model = mujoco.MjModel.from_xml_string(_paper_mjcf(arm))
    return arm, model, mujoco.MjData(model)


vec = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0))


@settings(max_examples=60, deadline=None)
@given(q=vec, v=vec)
def test_mass_matrix_and_bias_match_mujoco(engines, q, v):
    arm, model, data = engines
    data.qpos[:] = q
    data.qvel[:] = v
    mujoco.mj_forward(model, data)
    M_mj = np.zeros((3, 3))
    if hasattr(data, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(model, M_mj, data.qM)
    else:  # MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(model, data, M_mj)
    M_pin = arm.mass_matrix(q)
    np.testing.assert_allclose(M_pin, M_mj, rtol=1e-7, atol=1e-8)
    bias_pin = pin.nonLinearEffects(arm.model, arm.model.createData(), q, v)
    np.testing.assert_allclose(bias_pin, data.qfrc_bias, rtol=1e-7, atol=1e-7)
