"""From a bare URDF to tuned gains and an animation: the UR5 of example-robot-data.

The URDF has no motors, so the drives are derived from each joint's effort
and velocity limits (``drives="auto"``, the rule in docs/bring-your-own-arm.md);
the start posture and the 8 cm tool line are chosen as ``pinvsc init`` does.
Then: simulate the starting gains, tune lambda and gamma inside the drives'
limits, and write the tuned run as a static HTML animation.

    python examples/ur5_line.py          # PINVSC_QUICK=1 for a short smoke run
"""

import os

import pinvsc
from pinvsc.model.autodrive import drive_table
from pinvsc.scenario.starter import choose_posture, default_line, starting_vsc
from pinvsc.model.loading import example_robot

QUICK = os.environ.get("PINVSC_QUICK") == "1"

urdf, package_dirs = example_robot("ur5")
ur5 = pinvsc.Robot.from_urdf(urdf, tool_frame="tool0", drives="auto", package_dirs=package_dirs)
print(drive_table(dict(zip(ur5.joint_names, ur5.drives))))

q0 = choose_posture(ur5)                      # inside the limits, far from singularities
direction, ref = default_line(ur5, q0, length=0.08)
print(f"q0 = {q0.tolist()}, line along {direction} in {ref.duration} s")

# The digital controller `pinvsc init` writes: 1 kHz, one sample of computation delay, and the arm's
# own model as feedforward (RNEA + each drive's R, L, K_e along the line; the law corrects the rest)
settings = pinvsc.SimSettings(sample_period=1e-3, substeps=4, delay=1, feedforward="model",
                              horizon=0.3 if QUICK else None)
# lambda 20, gamma U_max/2, K_sigma per joint (a quarter of each sampled loop's stability bound) and
# integral action lam_i = 100: the start `pinvsc init` writes
ctl = starting_vsc(ur5, q0, settings.sample_period, settings.delay)
print(f"start: {ctl.describe()}")
m = pinvsc.simulate(ur5, ref, ctl, settings).metrics()
print(f"start gains: e_wmax = {m['ew_max_mm']:.3f} mm, E = {m['energy_J']:.1f} J, "
      f"peak torque/effort = {m['effort_ratio_max']:.2f}")

opt = pinvsc.optimize(ur5, ref, controller=ctl, criterion="ITAE", bounds={"lam": (1, 200), "gamma": (0.2, 48)},
                      constraints={"effort_ratio_max": 1.0, "current_ratio_max": 1.0},
                      options={"maxiter": 3 if QUICK else 60, "basin_check": 0 if QUICK else None, "progress": False},
                      settings=settings)
print(f"tuned: lam = {opt.x[0]:.2f}, gamma = {opt.x[1]:.2f} V, e_wmax = {opt.metrics['ew_max_mm']:.3f} mm, "
      f"{opt.nfev} runs; {opt.message}")

res = pinvsc.simulate(ur5, ref, opt.controller, settings)
print(f"wrote {pinvsc.export_html(res, 'ur5_line.html', fps=15 if QUICK else 30, magnify=20)}")
