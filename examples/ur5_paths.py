"""Any tool path on the UR5: a circle, a blended square and poses that turn the tool, scored against each path.

The arm, its drives and start posture come from examples/arms/ur5/ur5.toml.
Each path is built with ``pinvsc.path_reference``. The same starting gains
are simulated on each, and every path prints its position error e_w and its
orientation error e_r. Then one path is tuned with ``space="pose"``, where
e_w and e_r count together (docs/paths.md, docs/simulation.md).

    python examples/ur5_paths.py          # PINVSC_QUICK=1 for a short smoke run
"""

import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

import pinvsc
from pinvsc.paths import Circle, Poses, Waypoints

QUICK = os.environ.get("PINVSC_QUICK") == "1"
HERE = Path(__file__).resolve().parent

scenario = pinvsc.load_scenario(HERE / "arms/ur5/ur5.toml")
arm, _, ctl, settings = scenario.build()
q0 = np.array(scenario.path.q0)
p0 = arm.tool_position(q0)
R0 = Rotation.from_matrix(arm.tool_pose(q0).rotation)

turns = [R0 * Rotation.from_rotvec([0.0, 0.0, np.radians(20.0) * i / 9]) for i in range(10)]
paths = {
    "circle, 4 cm, held": (Circle(p0 - [0.04, 0.0, 0.0], 0.04, normal=[0, 0, 1]), 2.0),
    "square, 4 cm, blended": (Waypoints([p0, p0 + [0.04, 0, 0], p0 + [0.04, 0.04, 0], p0 + [0, 0.04, 0], p0],
                                        blend_radius=0.005), 2.0),
    "10 poses, 20 deg about z": (Poses([p0 + [0.0, 0.05 * i / 9, 0.0] for i in range(10)],
                                       [np.roll(r.as_quat(), 1) for r in turns]), 2.0),
}
if QUICK:
    settings = settings.replace(horizon=0.3)
refs = {}
for name, (path, duration) in paths.items():
    ref = refs[name] = pinvsc.path_reference(arm, path, duration, q0=q0)
    m = pinvsc.simulate(arm, ref, ctl, settings).metrics()
    print(f"{name:<26} T = {ref.duration:.3g} s, {ref.orientation:<6}  e_wmax {m['ew_max_mm']:.3f} mm  "
          f"e_rmax {m['er_max_deg']:.4f} deg  E {m['energy_J']:.1f} J")

ref = refs["10 poses, 20 deg about z"]
opt = pinvsc.optimize(arm, ref, controller=ctl, criterion="ITAE", space="pose",
                      bounds={"lam": (1, 200), "gamma": (0.2, 48)}, settings=settings,
                      options={"maxiter": 3 if QUICK else 60, "basin_check": 0 if QUICK else None, "progress": False})
print(f"tuned on the poses (ITAE of the pose error): lam = {opt.x[0]:.2f}, gamma = {opt.x[1]:.2f} V, "
      f"e_wmax {opt.metrics['ew_max_mm']:.3f} mm, e_rmax {opt.metrics['er_max_deg']:.4f} deg; {opt.message}")
