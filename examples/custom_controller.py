"""A controller pinvsc does not ship, in one class: a PD whose rate goes through a filter.

The law is a numba function of one loop (see docs/controllers.md); the class
names its parameters, its state and its traces. pinvsc then simulates it,
batches it and tunes it by parameter name like its own controllers.

    python examples/custom_controller.py
"""

from dataclasses import dataclass
from typing import ClassVar

from numba import njit

import pinvsc
from pinvsc.controllers import Controller


@njit
def filtered_pd_law(e, ed, G, S, O, k, j, dt):
    """U = K_p e + K_d w, with w the rate through a first-order filter of time constant tau."""
    a = dt / (G[2, k, j] + dt)
    S[0, k, j] += a * (ed - S[0, k, j])
    O[0, k, j] = S[0, k, j]
    return G[0, k, j] * e + G[1, k, j] * S[0, k, j]


@dataclass(frozen=True)
class FilteredPD(Controller):
    """PD on the motor-shaft error with a filtered rate.

    Args:
        kp: K_p [V/rad]; kd: K_d [V s/rad]; tau: filter time constant [s].
    """

    kp: object = 10.0
    kd: object = 0.8
    tau: object = 2e-3

    params: ClassVar[tuple] = ("kp", "kd", "tau")
    positive: ClassVar[tuple] = ("tau",)
    n_states: ClassVar[int] = 1
    traces: ClassVar[tuple] = ("rate_filtered",)
    bounds: ClassVar[dict] = {"kp": (1.0, 200.0), "kd": (0.05, 5.0)}

    @property
    def law(self):
        return filtered_pd_law


arm = pinvsc.load_paper_arm()
ref = pinvsc.paper_reference(arm)
res = pinvsc.simulate(arm, ref, FilteredPD())  # untuned: the filter's lag makes these gains chatter
m = res.metrics()
print(f"FilteredPD(kp=10, kd=0.8): e_wmax {m['ew_max_mm']:.4f} mm, E {m['energy_J']:.2f} J, "
      f"chattering {m['chattering_max_hz']:.0f} reversals/s")
opt = pinvsc.optimize(arm, ref, controller=FilteredPD(), tune=("kp", "kd"), criterion="ITAE", maxiter=30)
m = opt.metrics
print(f"tuned: kp = {opt.x[0]:.3f} V/rad, kd = {opt.x[1]:.3f} V s/rad, e_wmax {m['ew_max_mm']:.4f} mm, "
      f"E {m['energy_J']:.2f} J; on a bound: {opt.on_bounds or 'no'}; {opt.nfev} runs in {opt.wall_time:.1f} s")
