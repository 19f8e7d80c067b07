"""Any URDF arm: the Franka Panda (from example-robot-data) with DC drives
given in Python, fingers locked, following a 10 cm tool line.

    python examples/panda_line.py
"""

from pathlib import Path

import example_robot_data as erd
import numpy as np

import pinvsc

urdf = next(Path(erd.getModelPath("panda_description/urdf/panda.urdf")).rglob("panda.urdf"))
motor = pinvsc.DCMotor(gear_ratio=160, rotor_inertia=5e-5, resistance=0.3, inductance=3e-4,
                       torque_constant=0.07, back_emf_constant=0.07, voltage_limit=48)
panda = pinvsc.Robot.from_urdf(urdf, tool_frame="panda_hand", drives=motor,
                               locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
print(panda.summary())

q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8])
start = panda.tool_position(q0)
ref = pinvsc.line_reference(panda, start, start + np.array([0.0, 0.1, 0.0]), duration=2.0, q0=q0)
print(f"shortest duration the joint limits allow: "
      f"{pinvsc.shortest_duration(panda, start, start + np.array([0.0, 0.1, 0.0]), q0=q0):.3f} s")

res = pinvsc.simulate(panda, ref, pinvsc.VSC(lam=20.0, gamma=6.0, k_sigma=0.01, delta=0.05))
m = res.metrics()
print(f"Panda: e_wmax = {m['ew_max_mm']:.4f} mm, E = {m['energy_J']:.2f} J, "
      f"peak U = {m['peak_voltage_V']:.2f} V, IAE per joint = {np.round(m['IAE_joint'], 5)}")
