import numpy as np
import pytest

import pinvsc


@pytest.fixture(scope="session")
def arm():
    return pinvsc.load_paper_arm()


@pytest.fixture(scope="session")
def ref(arm):
    return pinvsc.paper_reference(arm)


@pytest.fixture(scope="session")
def paper_runs(arm, ref):
    """The paper's non-optimal gains, saturation and sign (full records)."""
    return {sw: pinvsc.simulate(arm, ref, pinvsc.paper_vsc(sw)) for sw in ("sat", "sign")}


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture(scope="session")
def panda():
    """The Franka Panda of examples/panda_line.py (drives sized to its effort limits), its 10 cm line
    and its saturation VSC: ``(arm, reference, controller)``."""
    from pathlib import Path

    import example_robot_data as erd

    urdf = next(Path(erd.getModelPath("panda_description/urdf/panda.urdf")).rglob("panda.urdf"))
    big = pinvsc.DCMotor(gear_ratio=160, rotor_inertia=5.7e-6, resistance=2.2, inductance=2.2e-3,
                         torque_constant=0.05, back_emf_constant=0.05, voltage_limit=24)
    small = pinvsc.DCMotor(gear_ratio=100, rotor_inertia=1.25e-6, resistance=10.0, inductance=0.01,
                           torque_constant=0.05, back_emf_constant=0.05, voltage_limit=24)
    drives = {f"panda_joint{i}": big if i <= 4 else small for i in range(1, 8)}
    arm7 = pinvsc.Robot.from_urdf(urdf, tool_frame="panda_hand", drives=drives,
                                  locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8])
    start = arm7.tool_position(q0)
    ref7 = pinvsc.line_reference(arm7, start, start + np.array([0.0, 0.1, 0.0]), duration=2.0, q0=q0)
    ctl = pinvsc.VSC(lam=20.0, gamma=12.0, k_sigma=[0.0018, 0.0036, 0.0024, 0.002, 0.001, 0.0014, 0.0004],
                     delta=0.05)
    return arm7, ref7, ctl
