"""Tests of pinvsc.model.robot: the paper arm's dynamics against the paper's
closed form (13)-(15), Pinocchio identities, batching, kinematics, and
loading public arms (Panda, UR5) with explicit drive specs."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import pinvsc
from pinvsc import DCMotor, Robot
from pinvsc.errors import DriveError

SETTINGS = settings(max_examples=50, deadline=None)

G0 = 9.81


def _robots_dir() -> Path:
    import example_robot_data as erd

    return Path(erd.getModelPath("panda_description/urdf/panda.urdf"))


PANDA_URDF = _robots_dir() / "panda_description" / "urdf" / "panda.urdf"
UR5_URDF = _robots_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]

MOTOR = DCMotor(
    gear_ratio=100.0,
    rotor_inertia=1.0e-5,
    resistance=1.0,
    inductance=1.0e-4,
    torque_constant=0.05,
    back_emf_constant=0.05,
    voltage_limit=48.0,
)


def vec(n: int, lo: float, hi: float):
    return arrays(np.float64, (n,), elements=st.floats(lo, hi, allow_nan=False, allow_infinity=False))


def batch(n: int, lo: float, hi: float, k_max: int = 6):
    return st.integers(1, k_max).flatmap(
        lambda k: arrays(np.float64, (k, n), elements=st.floats(lo, hi, allow_nan=False))
    )


def rel_err(x, y) -> float:
    x, y = np.asarray(x), np.asarray(y)
    return float(np.linalg.norm(x - y) / max(1.0, np.linalg.norm(y)))


# --------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def arm() -> Robot:
    return pinvsc.load_paper_arm()


@pytest.fixture(scope="module")
def paper_params(arm) -> dict:
    """a_i, m_i read from the URDF file; J_m, N_r from the drives."""
    root = ET.parse(pinvsc.paper_arm_urdf()).getroot()

    def mass(link: str) -> float:
        (el,) = [l for l in root.findall("link") if l.get("name") == link]
        return float(el.find("inertial/mass").get("value"))

    def origin_x(joint: str) -> float:
        (el,) = [j for j in root.findall("joint") if j.get("name") == joint]
        return float(el.find("origin").get("xyz").split()[0])

    return dict(
        m1=mass("link1"),
        m2=mass("link2"),
        m3=mass("wrist_mass"),
        a1=origin_x("joint2"),
        a2=origin_x("joint3"),
        Jm=[d.rotor_inertia for d in arm.drives],
        Nr=[d.gear_ratio for d in arm.drives],
    )


@pytest.fixture(scope="module")
def panda() -> Robot:
    return Robot.from_urdf(PANDA_URDF, tool_frame="panda_hand", drives=MOTOR, locked_joints=PANDA_FINGERS)


@pytest.fixture(scope="module")
def ur5() -> Robot:
    return Robot.from_urdf(UR5_URDF, tool_frame="tool0", drives=MOTOR)


# ------------------------------------------------- paper eqs. (13)-(15)
def paper_torques(p: dict, q, qd, qdd, g0: float = G0) -> np.ndarray:
    """The paper's closed-form eqs. (13)-(15), without friction b_i."""
    m1, m2, m3, a1, a2 = p["m1"], p["m2"], p["m3"], p["a1"], p["a2"]
    Jm1, Jm2, Jm3 = p["Jm"]
    N1, N2, N3 = p["Nr"]
    q1, q2, _ = q
    q1d, q2d, _ = qd
    q1dd, q2dd, q3dd = qdd
    c2, s2 = np.cos(q2), np.sin(q2)
    c1, c12 = np.cos(q1), np.cos(q1 + q2)

    tau1 = (
        ((m1 / 3 + m2 + m3) * a1**2 + (m2 / 3 + m3) * a2**2 + (m2 + 2 * m3) * a1 * a2 * c2 + Jm1 * N1**2)
        * q1dd
        + ((m2 / 3 + m3) * a2**2 + (m2 / 2 + m3) * a1 * a2 * c2) * q2dd
        - (m2 + 2 * m3) * a1 * a2 * s2 * (q1d * q2d + q2d**2 / 2)
        + g0 * ((m1 / 2 + m2 + m3) * a1 * c1 + (m2 / 2 + m3) * a2 * c12)
    )
    tau2 = (
        ((m2 / 3 + m3) * a2**2 + (m2 / 2 + m3) * a1 * a2 * c2) * q1dd
        + ((m2 / 3 + m3) * a2**2 + Jm2 * N2**2) * q2dd
        + (m2 / 2 + m3) * a1 * a2 * s2 * q1d**2
        + g0 * (m2 / 2 + m3) * a2 * c12
    )
    tau3 = Jm3 * N3**2 * q3dd
    return np.array([tau1, tau2, tau3])


def test_paper_parameters_read_from_urdf(paper_params, arm):
    # sanity: the parsed values are the documented ones and gravity is g0 along -z
    assert paper_params["a1"] == pytest.approx(0.30)
    assert paper_params["a2"] == pytest.approx(0.30)
    assert min(paper_params["m1"], paper_params["m2"], paper_params["m3"]) > 0
    # links 1 and 2 are uniform rods: CoM at a/2, inertia m a^2 / 12 about the CoM
    import xml.etree.ElementTree as ET

    root = ET.parse(pinvsc.paper_arm_urdf()).getroot()
    for link, a in (("link1", paper_params["a1"]), ("link2", paper_params["a2"])):
        inertial = root.find(f"link[@name='{link}']/inertial")
        m = float(inertial.find("mass").get("value"))
        assert float(inertial.find("origin").get("xyz").split()[0]) == pytest.approx(a / 2)
        assert float(inertial.find("inertia").get("iyy")) == pytest.approx(m * a**2 / 12, rel=1e-3)
    np.testing.assert_allclose(arm.model.gravity.linear, [0.0, 0.0, -G0])
    np.testing.assert_allclose(arm.model.gravity.angular, 0.0)


def test_paper_closed_form_at_rest(arm, paper_params):
    q = np.zeros(3)
    np.testing.assert_allclose(arm.rnea(q, q, q), paper_torques(paper_params, q, q, q), rtol=1e-12, atol=1e-12)


@SETTINGS
@given(q=vec(3, -np.pi, np.pi), v=vec(3, -3, 3), a=vec(3, -10, 10))
def test_rnea_matches_paper_closed_form(arm, paper_params, q, v, a):
    tau = arm.rnea(q, v, a)
    expected = paper_torques(paper_params, q, v, a)
    assert rel_err(tau, expected) < 1e-9, (tau, expected)


@SETTINGS
@given(q=vec(3, -np.pi, np.pi))
def test_mass_matrix_matches_paper_closed_form(arm, paper_params, q):
    zero = np.zeros(3)
    g = paper_torques(paper_params, q, zero, zero)
    M_ref = np.column_stack([paper_torques(paper_params, q, zero, e) - g for e in np.eye(3)])
    assert rel_err(arm.mass_matrix(q), M_ref) < 1e-9
    assert rel_err(arm.gravity(q), g) < 1e-9


# ------------------------------------------------------ model identities
def test_armature_is_reflected_rotor_inertia(arm):
    expected = np.array([d.gear_ratio**2 * d.rotor_inertia for d in arm.drives])
    np.testing.assert_allclose(arm.model.armature, expected, rtol=1e-15)
    # and N^2 J_m read straight from the file's <transmission> elements
    import xml.etree.ElementTree as ET

    root = ET.parse(pinvsc.paper_arm_urdf()).getroot()
    drake = "{http://drake.mit.edu}"
    from_file = [float(t.find(f"actuator/{drake}gear_ratio").get("value")) ** 2
                 * float(t.find(f"actuator/{drake}rotor_inertia").get("value")) for t in root.findall("transmission")]
    np.testing.assert_allclose(arm.model.armature, from_file, rtol=1e-12)
    # friction is applied by pinvsc, never by Pinocchio
    np.testing.assert_array_equal(arm.model.damping, 0.0)
    np.testing.assert_array_equal(arm.model.friction, 0.0)


@SETTINGS
@given(q=vec(3, -np.pi, np.pi), v=vec(3, -3, 3), a=vec(3, -10, 10))
def test_aba_inverts_rnea(arm, q, v, a):
    tau = arm.rnea(q, v, a)
    assert rel_err(arm.aba(q, v, tau), a) < 1e-9


@SETTINGS
@given(q=vec(3, -np.pi, np.pi))
def test_mass_matrix_symmetric_positive_definite(arm, q):
    M = arm.mass_matrix(q)
    assert M.shape == (3, 3)
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    np.linalg.cholesky(M)
    # the diagonal contains the armature
    assert np.all(np.diag(M) >= arm.model.armature)


@SETTINGS
@given(data=st.data())
def test_batched_rnea_aba_equal_row_by_row(arm, data):
    q = data.draw(batch(3, -np.pi, np.pi))
    k = q.shape[0]
    v = data.draw(arrays(np.float64, (k, 3), elements=st.floats(-3, 3)))
    a = data.draw(arrays(np.float64, (k, 3), elements=st.floats(-10, 10)))
    tau = arm.rnea(q, v, a)
    assert tau.shape == (k, 3)
    rows = np.array([arm.rnea(q[i], v[i], a[i]) for i in range(k)])
    np.testing.assert_array_equal(tau, rows)
    acc = arm.aba(q, v, tau)
    assert acc.shape == (k, 3)
    np.testing.assert_array_equal(acc, np.array([arm.aba(q[i], v[i], tau[i]) for i in range(k)]))
    g = arm.gravity(q)
    assert g.shape == (k, 3)
    np.testing.assert_array_equal(g, np.array([arm.gravity(q[i]) for i in range(k)]))


# ------------------------------------------------------------ kinematics
def test_tool_position_at_zero(arm, paper_params):
    p = arm.tool_position(np.zeros(3))
    np.testing.assert_allclose(p, [paper_params["a1"] + paper_params["a2"], 0.0, 0.0], atol=1e-15)


@SETTINGS
@given(q=vec(3, -np.pi, np.pi), q3=st.floats(-2 * np.pi, 2 * np.pi))
def test_tool_position_planar_formula(arm, paper_params, q, q3):
    a1, a2 = paper_params["a1"], paper_params["a2"]
    q1, q2 = q[0], q[1]
    expected = [a1 * np.cos(q1) + a2 * np.cos(q1 + q2), 0.0, a1 * np.sin(q1) + a2 * np.sin(q1 + q2)]
    p = arm.tool_position(q)
    np.testing.assert_allclose(p, expected, atol=1e-12)
    # joint 3 turns the tool, not the tip
    np.testing.assert_allclose(arm.tool_position(np.array([q1, q2, q3])), p, atol=1e-12)


def test_tool_position_batched(arm):
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, size=(2, 4, 3))
    p = arm.tool_position(q)
    assert p.shape == (2, 4, 3)
    np.testing.assert_allclose(p[1, 2], arm.tool_position(q[1, 2]))


# ------------------------------------------------------- public arms
def test_panda_loads_with_drive_spec(panda):
    assert panda.nv == 7
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert set(panda.locked_joints) == set(PANDA_FINGERS)
    np.testing.assert_allclose(panda.model.armature, np.full(7, MOTOR.armature))
    assert panda.drives == [MOTOR] * 7
    assert panda.tool_frame == "panda_hand"
    assert panda.tool_position(panda.neutral()).shape == (3,)


def test_ur5_loads_with_drive_spec(ur5):
    assert ur5.nv == 6
    np.testing.assert_allclose(ur5.model.armature, np.full(6, MOTOR.armature))
    assert ur5.drives == [MOTOR] * 6
    assert ur5.tool_frame == "tool0"


@SETTINGS
@given(data=st.data())
def test_aba_inverts_rnea_public_arms(panda, ur5, data):
    for robot in (panda, ur5):
        n = robot.nv
        lo, hi = robot.lower_limits, robot.upper_limits
        u = data.draw(vec(n, 0.0, 1.0))
        q = lo + u * (hi - lo)
        v = data.draw(vec(n, -3, 3))
        a = data.draw(vec(n, -10, 10))
        tau = robot.rnea(q, v, a)
        assert rel_err(robot.aba(q, v, tau), a) < 1e-8
        M = robot.mass_matrix(q)
        np.testing.assert_allclose(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize(
    "path, kwargs",
    [
        (UR5_URDF, dict(tool_frame="tool0")),
        (PANDA_URDF, dict(tool_frame="panda_hand", locked_joints=PANDA_FINGERS)),
    ],
    ids=["ur5", "panda"],
)
def test_public_arm_without_drives_raises(path, kwargs):
    with pytest.raises(DriveError) as info:
        Robot.from_urdf(path, **kwargs)
    msg = str(info.value)
    assert "drives=" in msg
    first_joint = "shoulder_pan_joint" if path == UR5_URDF else "panda_joint1"
    assert first_joint in msg


# ------------------------------------------------------------ drive specs
def test_drive_spec_per_joint_dcmotor():
    names = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    motors = {n: DCMotor(**{**asdict(MOTOR), "gear_ratio": 50.0 + 10 * i}) for i, n in enumerate(names)}
    robot = Robot.from_urdf(UR5_URDF, tool_frame="tool0", drives=motors)
    assert robot.drives == [motors[n] for n in robot.joint_names]
    np.testing.assert_allclose(robot.model.armature, [motors[n].armature for n in robot.joint_names])
    np.testing.assert_allclose(robot.gear_ratios, [50, 60, 70, 80, 90, 100])


def test_drive_spec_per_joint_field_dicts():
    names = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
    spec = {n: {**asdict(MOTOR), "rotor_inertia": 1e-5 * (i + 1)} for i, n in enumerate(names)}
    robot = Robot.from_urdf(UR5_URDF, tool_frame="tool0", drives=spec)
    assert robot.drives == [DCMotor(**spec[n]) for n in robot.joint_names]
    np.testing.assert_allclose(robot.model.armature, [100.0**2 * 1e-5 * (i + 1) for i in range(6)])


def test_drive_spec_single_field_dict_for_all_joints():
    robot = Robot.from_urdf(UR5_URDF, tool_frame="tool0", drives=asdict(MOTOR))
    assert robot.drives == [MOTOR] * 6


def test_drive_spec_partial_override_keeps_file_drives(arm):
    new = DCMotor(**{**asdict(arm.drives[1]), "gear_ratio": 200.0})
    robot = pinvsc.load_paper_arm(drives={"joint2": new})
    assert robot.drives == [arm.drives[0], new, arm.drives[2]]
    np.testing.assert_allclose(robot.model.armature, [arm.drives[0].armature, 200.0**2 * new.rotor_inertia,
                                                      arm.drives[2].armature])


def test_locked_joint_at_given_position():
    robot = Robot.from_urdf(
        PANDA_URDF, tool_frame="panda_hand", drives=MOTOR,
        locked_joints={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.03},
    )
    assert robot.nv == 7
    assert robot.locked_joints == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.03}


def test_the_bundled_arm_pickles_by_name_not_by_this_machines_path():
    import pickle

    arm = pinvsc.load_paper_arm()
    blob = pickle.dumps(arm)
    assert b"pinvsc:paper_arm.urdf" in blob and str(pinvsc.paper_arm_urdf()).encode() not in blob
    back = pickle.loads(blob)
    assert back.drives == arm.drives and back.sim_settings == arm.sim_settings
    np.testing.assert_array_equal(back.model.armature, arm.model.armature)


def test_helpers_from_several_threads_equal_single_thread(arm):
    """Robot's helpers called from 6 threads at once (1200 calls, interleaved, a tiny GIL switch interval)
    give the single-thread results: each thread computes in its own pin.Data."""
    import sys
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(11)
    Q = rng.uniform(-np.pi, np.pi, (40, arm.nv))
    V = rng.uniform(-3, 3, (40, arm.nv))
    A = rng.uniform(-10, 10, (40, arm.nv))

    def work(k):
        q, v, a = Q[k], V[k], A[k]
        return {"rnea": arm.rnea(q, v, a), "aba": arm.aba(q, v, a), "gravity": arm.gravity(q),
                "mass_matrix": arm.mass_matrix(q), "tool_pose": arm.tool_pose(q).homogeneous,
                "tool_position": arm.tool_position(q), "tool_jacobian": arm.tool_jacobian(q),
                "tool_position_batch": arm.tool_position(Q[k:k + 5]), "gravity_batch": arm.gravity(Q[k:k + 5])}

    jobs = [k % len(Q) for k in range(30 * len(Q))]
    single = {k: work(k) for k in range(len(Q))}
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as possible: a shared Data would be overwritten mid-call
    try:
        with ThreadPoolExecutor(max_workers=6) as pool:
            threaded = list(pool.map(work, jobs))
    finally:
        sys.setswitchinterval(interval)
    for k, got in zip(jobs, threaded):
        for name, value in got.items():
            np.testing.assert_array_equal(value, single[k][name], err_msg=f"{name} of row {k}")
    # and each thread had its own Data (the calling thread's is not another's)
    with ThreadPoolExecutor(max_workers=2) as pool:
        assert pool.submit(lambda: arm.data).result() is not arm.data
