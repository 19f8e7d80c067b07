"""Any URDF arm: the Franka Panda (from example-robot-data) with DC drives
given in Python (a stronger motor on the four 87 N m joints than on the
12 N m wrist), fingers locked, following a 10 cm tool line.

    python examples/panda_line.py     # PINVSC_QUICK=1: a short smoke run (the tests)

(``panda_setup()`` is also the 7-axis arm of the tests and of
benchmarks/bench_multirate.py.)
"""

import os
from pathlib import Path

import example_robot_data as erd
import numpy as np

import pinvsc

Q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8])
LINE = np.array([0.0, 0.1, 0.0])  # [m], from the tool's position at Q0
QUICK = os.environ.get("PINVSC_QUICK") == "1"  # the first 0.3 s only


def panda_setup():
    """The arm, its 10 cm line and the saturation VSC: ``(arm, reference, controller)``."""
    urdf = next(Path(erd.getModelPath("panda_description/urdf/panda.urdf")).rglob("panda.urdf"))
    # stall torque N K_t U_max / R equal to each joint's URDF effort limit (87 and 12 N m)
    big = pinvsc.DCMotor(gear_ratio=160, rotor_inertia=5.7e-6, resistance=2.2, inductance=2.2e-3,
                         torque_constant=0.05, back_emf_constant=0.05, voltage_limit=24)
    small = pinvsc.DCMotor(gear_ratio=100, rotor_inertia=1.25e-6, resistance=10.0, inductance=0.01,
                           torque_constant=0.05, back_emf_constant=0.05, voltage_limit=24)
    drives = {f"panda_joint{i}": big if i <= 4 else small for i in range(1, 8)}
    panda = pinvsc.Robot.from_urdf(urdf, tool_frame="panda_hand", drives=drives,
                                   locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    start = panda.tool_position(Q0)
    ref = pinvsc.line_reference(panda, start, start + LINE, duration=2.0, q0=Q0)
    # K_sigma per joint (volts per motor radian differ between a shoulder and a wrist)
    ctl = pinvsc.VSC(lam=20.0, gamma=12.0, k_sigma=[0.0018, 0.0036, 0.0024, 0.002, 0.001, 0.0014, 0.0004],
                     delta=0.05)
    return panda, ref, ctl


if __name__ == "__main__":
    panda, ref, ctl = panda_setup()
    print(panda.summary())
    start = panda.tool_position(Q0)
    print(f"shortest duration the joint limits allow: "
          f"{pinvsc.shortest_duration(panda, start, start + LINE, q0=Q0):.3f} s")
    settings = panda.sim_settings.replace(sample_period=1e-3, substeps=4, horizon=0.3 if QUICK else None)
    res = pinvsc.simulate(panda, ref, ctl, settings)
    m = res.metrics()
    print(f"Panda: e_wmax = {m['ew_max_mm']:.4f} mm, E = {m['energy_J']:.2f} J, "
          f"peak U = {m['peak_voltage_V']:.2f} V, peak torque/effort = {m['effort_ratio_max']:.2f}, "
          f"IAE per joint = {np.round(m['IAE_joint'], 5)}")
