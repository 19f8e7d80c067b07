"""Tune the paper arm's VSC in tool space: one (lambda, gamma) for all loops.

A simplex search from the paper's non-optimal gains (as MATLAB's fminsearch),
then a global differential evolution whose every generation is ONE batched
simulation of the whole population, constrained to the 0.5 mm demand and to
no chattering (no motor's voltage reversing sign more than 5 times a second).

    python examples/paper_arm_optimize.py     # PINVSC_QUICK=1: a short smoke run (the tests)
"""

import os

import pinvsc

QUICK = os.environ.get("PINVSC_QUICK") == "1"
arm = pinvsc.load_paper_arm()
ref = pinvsc.paper_reference(arm)
short = dict(settings=arm.sim_settings.replace(horizon=0.5), basin_check=0) if QUICK else {}

local = pinvsc.optimize(arm, ref, criterion="ITAE", space="tool", switch="sat", layout="shared",
                        method="nelder-mead", maxiter=3 if QUICK else 60, **short)
print(f"Nelder-Mead ({local.metrics['chattering_max_hz']:.0f} reversals/s): lam = {local.x[0]:.3f}, gamma = {local.x[1]:.3f} V, ITAE = {local.fun:.4e}, "
      f"e_wmax = {local.metrics['ew_max_mm']:.4f} mm, E = {local.metrics['energy_J']:.2f} J, "
      f"{local.nfev} runs in {local.wall_time:.1f} s")

glob = pinvsc.optimize(arm, ref, criterion="ITAE", space="tool", switch="sat", layout="shared",
                       method="differential-evolution", popsize=4 if QUICK else 8, maxiter=1 if QUICK else 8, seed=1, **short,
                       ew_max_limit=0.5, chattering_limit=5)
print(f"DE (no chattering: {glob.metrics['chattering_max_hz']:.1f} reversals/s): lam = {glob.x[0]:.3f}, gamma = {glob.x[1]:.3f} V, ITAE = {glob.fun:.4e}, "
      f"e_wmax = {glob.metrics['ew_max_mm']:.4f} mm, E = {glob.metrics['energy_J']:.2f} J, "
      f"{glob.nfev} runs in {glob.wall_time:.1f} s")
