"""A controller pinvsc does not ship, in one class: a PID on the motor shaft.

The law is a numba function of one loop (see docs/extending.md); the class
names its parameters, its state (the integral) and its traces. pinvsc then
simulates it, batches it and tunes it by parameter name like its own
controllers.

    python examples/custom_controller.py
    pinvsc simulate --controller pid_tuned.json --plugin examples/custom_controller.py
                                    # the tuned PID, reloaded from this file (opted in: a JSON alone runs no code)
"""

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import os

import numpy as np
from numba import njit

import pinvsc
import pinvsc.io
from pinvsc.control import Controller


@njit
def pid_law(e, ed, G, S, O, k, j, dt):
    """U = K_p e + K_i int e dt + K_d ed (the integral in S, clamped to +-U_i,max / K_i)."""
    kp, ki, kd = G[0, k, j], G[1, k, j], G[2, k, j]
    S[0, k, j] += e * dt
    if ki > 0.0:
        limit = 24.0 / ki  # anti-windup: the integral term alone never exceeds 24 V
        S[0, k, j] = min(max(S[0, k, j], -limit), limit)
    O[0, k, j] = ki * S[0, k, j]
    return kp * e + ki * S[0, k, j] + kd * ed


@dataclass(frozen=True)
class PID(Controller):
    """PID on the motor-shaft error [V/rad, V/(rad s), V s/rad]."""

    kp: object = 10.5
    ki: object = 20.0
    kd: object = 0.9

    params: ClassVar[tuple] = ("kp", "ki", "kd")
    n_states: ClassVar[int] = 1
    traces: ClassVar[tuple] = ("u_integral",)
    bounds: ClassVar[dict] = {"kp": (1.0, 200.0), "ki": (0.0, 2000.0), "kd": (0.05, 5.0)}

    @property
    def law(self):
        return pid_law

    def initial_law_state(self, u_hold, G):
        """At rest the integral holds the arm: zero error."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(G[1] > 0, u_hold / G[1], 0.0)[None]

    def holding_error(self, u_hold, G):
        return np.where(G[1] > 0, 0.0, u_hold / np.where(G[0] > 0, G[0], 1.0))


def main():
    arm = pinvsc.load_paper_arm()
    ref = pinvsc.paper_reference(arm)
    m = pinvsc.simulate(arm, ref, PID()).metrics()
    print(f"PID(kp=10.5, ki=20, kd=0.9): e_wmax {m['ew_max_mm']:.4f} mm, E {m['energy_J']:.2f} J, "
          f"chattering {m['chattering_max_hz']:.0f} reversals/s")
    quick = os.environ.get("PINVSC_QUICK") == "1"  # a short smoke run (the tests)
    opt = pinvsc.optimize(arm, ref, controller=PID(), tune=("kp", "ki"), criterion="ITAE",
                          options={"maxiter": 3, "basin_check": 0} if quick else {"maxiter": 30},
                          settings=dataclasses.replace(arm.sim_settings, horizon=0.5) if quick else None)
    m = opt.metrics
    print(f"tuned: kp = {opt.x[0]:.3f} V/rad, ki = {opt.x[1]:.3f} V/(rad s), e_wmax {m['ew_max_mm']:.4f} mm, "
          f"E {m['energy_J']:.2f} J; on a bound: {opt.on_bounds or 'no'}; {opt.nfev} runs in {opt.wall_time:.1f} s")
    # the description names this file ("source"): any process rebuilds the tuned PID from the JSON
    pinvsc.io.write_json("pid_tuned.json", opt.to_json())
    print(f"wrote pid_tuned.json; run it again: pinvsc simulate --controller pid_tuned.json --plugin {__file__}"
          + (" --horizon 0.5" if quick else ""))


if __name__ == "__main__":  # the class above loads without running this (pinvsc.control.from_description)
    main()
