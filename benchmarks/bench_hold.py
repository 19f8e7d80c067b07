"""What the hold phase costs: simulation time against simulated time.

The paper arm's saturation VSC on its 4.44 s line, K = 1 and K = 64 runs,
with holds of 0, 1.11 s (25 %) and 4.44 s (100 %) after the path; prints
the median wall and CPU time of each and its ratio to the run without a
hold, beside the ratio of simulated times. Prints figures; asserts nothing.
Run it before and after a change in the same sitting to compare. Usage:

    python benchmarks/bench_hold.py [--repeats 5] [--sizes 1 64]
"""

from __future__ import annotations

import argparse

import numpy as np

import pinvsc

from bench_simulate import timed  # noqa: E402  (benchmarks/ is the script's folder)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64])
    args = parser.parse_args()
    arm = pinvsc.load_paper_arm()
    base = pinvsc.paper_reference(arm)
    holds = (0.0, 0.25 * base.duration, base.duration)
    pinvsc.simulate(arm, base, pinvsc.paper_vsc(), record="metrics")  # compile / load the kernels
    print(f"{'K':>4} {'hold [s]':>9} {'wall [s]':>9} {'CPU [s]':>8} {'wall ratio':>10} {'sim. time ratio':>15}")
    for K in args.sizes:
        ctl = pinvsc.VSC(lam=np.linspace(10.0, 40.0, K)[:, None], gamma=3.837, switch="sat")
        first = None
        for hold in holds:
            ref = base.with_hold(hold) if hasattr(base, "with_hold") else base
            wall, cpu, _ = timed(args.repeats, lambda: pinvsc.simulate(arm, ref, ctl, record="metrics"))
            first = wall if first is None else first
            print(f"{K:>4} {hold:>9.2f} {wall:>9.3f} {cpu:>8.3f} {wall / first:>10.2f} "
                  f"{(base.duration + hold) / base.duration:>15.2f}")


if __name__ == "__main__":
    main()
