"""The model's feedforward (pinvsc.sim.feedforward) and the VSC's integral action, on a one-joint arm
whose dynamics are written here by hand."""

import numpy as np
import pytest

import pinvsc
from pinvsc.paths import JointTrajectory
from pinvsc.sim.feedforward import voltage_table

MASS, LENGTH, G = 2.0, 0.3, 9.81  # [kg], [m] a point-like bob at the end of a massless link
DRIVE = pinvsc.DCMotor(gear_ratio=50.0, rotor_inertia=2e-5, resistance=1.2, inductance=2e-3,
                       torque_constant=0.05, back_emf_constant=0.05, voltage_limit=24.0)
VISCOUS = 0.3  # [N m s/rad] the joint's damping
PENDULUM = f"""<robot name="pendulum">
  <link name="base"/>
  <link name="bob">
    <inertial><origin xyz="{LENGTH} 0 0"/><mass value="{MASS}"/>
      <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="swing" type="revolute">
    <parent link="base"/><child link="bob"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="3" effort="30"/>
    <dynamics damping="{VISCOUS}" friction="0"/>
  </joint>
  <joint name="to_tip" type="fixed"><parent link="bob"/><child link="tip"/><origin xyz="{LENGTH} 0 0"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    path = tmp_path_factory.mktemp("pendulum") / "pendulum.urdf"
    path.write_text(PENDULUM)
    arm = pinvsc.Robot.from_urdf(path, tool_frame="tip", drives=DRIVE,
                                 sim_settings=pinvsc.SimSettings(sample_period=1e-3, substeps=4))
    times = np.linspace(0.0, 1.0, 11)
    q = (0.2 + 0.6 * np.sin(np.pi * times) ** 2)[:, None]  # a swing out and back [rad]
    ref = pinvsc.path_reference(arm, JointTrajectory(times, q), hold=1.0)
    return arm, ref


def _hand_torque(q, qd, qdd):
    """tau = (m l^2 + I_c + N^2 J_m) qdd + g(q) + b qd: rotating about +y takes the bob to (l cos q, 0,
    -l sin q), so V = -m g l sin q and g(q) = dV/dq = -m g l cos q."""
    inertia = MASS * LENGTH**2 + 1e-6 + DRIVE.gear_ratio**2 * DRIVE.rotor_inertia
    return inertia * qdd - MASS * G * LENGTH * np.cos(q) + VISCOUS * qd


def test_feedforward_voltage_is_the_hand_computed_inverse(pendulum):
    """U_k = R (I_k + I_k+1)/2 + L (I_k+1 - I_k)/T + K_e N (qd_k + qd_k+1)/2, I = tau / (N K_t)."""
    arm, ref = pendulum
    assert arm.friction_arrays.viscous[0] == pytest.approx(VISCOUS)
    period = 1e-3
    samples = ref.sample(np.arange(2001) * period)
    q, qd, qdd = (samples[k][:, 0] for k in ("q", "qd", "qdd"))
    current = _hand_torque(q, qd, qdd) / (DRIVE.gear_ratio * DRIVE.torque_constant)
    emf = DRIVE.back_emf_constant * DRIVE.gear_ratio * qd
    hand = np.empty_like(q)
    hand[:-1] = (DRIVE.resistance * (current[:-1] + current[1:]) / 2
                 + DRIVE.inductance * np.diff(current) / period + (emf[:-1] + emf[1:]) / 2)
    hand[-1] = DRIVE.resistance * current[-1] + emf[-1]
    table = voltage_table(arm, samples, period, "model")
    np.testing.assert_allclose(table[:, 0], hand, rtol=1e-9, atol=1e-9)
    assert np.ptp(hand) > 1.0  # the motion asks volts, not a rounding error
    gravity = voltage_table(arm, samples, period, "gravity")[:, 0]
    np.testing.assert_allclose(gravity, DRIVE.resistance * -MASS * G * LENGTH * np.cos(q)
                               / (DRIVE.gear_ratio * DRIVE.torque_constant), rtol=1e-9)
    assert voltage_table(arm, samples, period, "none").shape == (1, 1)


def _run(arm, ref, ctl, mode, **kw):
    return pinvsc.simulate(arm, ref, ctl, arm.sim_settings.replace(feedforward=mode), record="metrics",
                           **kw).metrics()


def test_feedforward_makes_a_soft_law_track(pendulum):
    """A soft PD alone lags the swing by millimetres; with the model's feedforward the law only corrects
    what the discretisation leaves, and the hold ends at the target."""
    arm, ref = pendulum
    soft = pinvsc.PD(kp=2.0, kd=0.05)
    alone, fed = _run(arm, ref, soft, "none"), _run(arm, ref, soft, "model")
    assert alone["ew_max_mm"] > 5.0
    assert fed["ew_max_mm"] < 0.02 * alone["ew_max_mm"]
    assert fed["ew_end_mm"] < 1e-3 < alone["ew_end_mm"]  # the law alone needs an error to hold the bob
    grav = _run(arm, ref, soft, "gravity")
    assert fed["ew_max_mm"] < grav["ew_max_mm"] < alone["ew_max_mm"] and grav["ew_end_mm"] < 1e-3


def test_a_perturbed_plant_keeps_the_nominal_feedforward(pendulum):
    """model= is the arm the table comes from: a heavier plant under the nominal table misses what the
    same plant under its own (exact) table does not."""
    arm, ref = pendulum
    heavy = arm.perturbed(payload_kg=0.5)
    soft = pinvsc.PD(kp=2.0, kd=0.05)
    own, nominal = _run(heavy, ref, soft, "model"), _run(heavy, ref, soft, "model", model=arm)
    assert nominal["ew_end_mm"] > 10 * max(own["ew_end_mm"], 1e-6)
    with pytest.raises(pinvsc.errors.ParameterError, match="model must be"):
        _run(heavy, ref, soft, "model", model="arm")


def test_integral_action_removes_the_steady_error_under_a_constant_load(pendulum):
    """Under the boundary layer the sat law needs an error to hold the bob; lam_i > 0 holds it at e = 0."""
    arm, ref = pendulum
    ctl = pinvsc.VSC(lam=30.0, gamma=6.0, k_sigma=0.01, delta=0.05, switch="sat")
    settings = arm.sim_settings.replace(horizon=ref.horizon + 2.0)
    plain = pinvsc.simulate(arm, ref, ctl, settings, record="metrics").metrics()
    integral = pinvsc.simulate(arm, ref, ctl.replace(lam_i=200.0), settings, record="metrics").metrics()
    assert plain["ew_end_mm"] > 0.05
    assert integral["ew_end_mm"] < 1e-3 * plain["ew_end_mm"]
    assert integral["chattering_hold_hz"] == 0.0


def test_feedforward_is_checked_where_it_enters():
    with pytest.raises(pinvsc.errors.ChoiceError, match="feedforward"):
        pinvsc.SimSettings(feedforward="inverse")
    with pytest.raises(pinvsc.errors.ParameterError, match="chattering_band"):
        pinvsc.SimSettings(chattering_band=-0.1)
