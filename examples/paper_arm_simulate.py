"""The paper arm with the paper's non-optimal gains: sign against saturation.

Runs both controllers on the paper's line (A -> B in 4.44 s), prints the
indices the paper reports, and saves Figures 3-5 as PNG.

    python examples/paper_arm_simulate.py     # PINVSC_QUICK=1: a short smoke run (the tests)
"""

import os

import pinvsc

QUICK = os.environ.get("PINVSC_QUICK") == "1"  # the first 0.3 s only

arm = pinvsc.load_paper_arm()
print(arm.summary())

ref = pinvsc.paper_reference(arm)  # tool-tip line, IK to joint and motor references
for switch in ("sat", "sign"):
    ctl = pinvsc.VSC(lam=13.74, gamma=3.837, k_sigma=0.01, delta=0.05, switch=switch)
    settings = arm.sim_settings.replace(horizon=0.3 if QUICK else None)  # the arm's own: its URDF's controller
    res = pinvsc.simulate(arm, ref, ctl, settings)
    m = res.metrics()
    print(f"{switch}: e_wmax = {m['ew_max_mm']:.4f} mm, E = {m['energy_J']:.2f} J, "
          f"ITAE = {m['ITAE']:.3e} m s^2, chattering = {m['chattering_hz']:.0f} reversals/s")
    fig = res.plot()
    fig.savefig(f"paper_arm_{switch}.png", dpi=110)
    print(f"  figures: paper_arm_{switch}.png")
