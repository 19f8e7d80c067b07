"""Animate the paper arm under the paper's sliding-mode gains, in a browser.

Simulates the three-axis paper arm following the paper's tool path A -> B
with the paper's (non-optimal) VSC gains and the saturation switch, then
writes ``paper_arm_sat.html`` in the current folder: a static Meshcat page
that any browser opens from disk, offline. The actual tool-tip path is drawn
with its deviation from the reference magnified 100 times (the real error is
below a millimetre).

Run:  python examples/animate_paper_arm.py     # PINVSC_QUICK=1: a short smoke run (the tests)
"""

import os
from pathlib import Path

import pinvsc

QUICK = os.environ.get("PINVSC_QUICK") == "1"  # the first 0.3 s only

try:
    from pinvsc import export_html
except ImportError:  # until pinvsc/__init__.py re-exports it
    from pinvsc.viz.animate import export_html

arm = pinvsc.load_paper_arm()
ref = pinvsc.paper_reference(arm)
res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"),
                      settings=arm.sim_settings.replace(horizon=0.3 if QUICK else None))

m = res.metrics()
print(f"sat: e_wmax = {m['ew_max_mm']:.4f} mm, E = {m['energy_J']:.3f} J, "
      f"simulated {res.t[-1]:.2f} s in {res.wall_time:.2f} s")

out = export_html(res, Path("paper_arm_sat.html"), fps=30, speed=1.0, magnify=100)
print(f"wrote {out.resolve()}")
print(f"open it with a browser, e.g.  xdg-open {out}  (or file://{out.resolve()})")
