"""Simulation speed on the paper scenario: single run, batched throughput, and
the floor set by the bare Pinocchio dynamics calls the simulation makes.

Prints figures; asserts nothing. Usage:

    python benchmarks/bench_simulate.py [--sample-period T] [--substeps S] [--repeats 3]

(default: the paper arm's own digital controller, arm.sim_settings)
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import pinocchio as pin

import pinvsc


def floor_time(arm, K: int, steps: int, threads: int) -> float:
    """Wall time of the ABA calls alone: 2 per plant step, same batch and threads."""
    pool = pin.ModelPool(arm.model, threads)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (K, arm.nv))
    v = rng.uniform(-1, 1, (K, arm.nv))
    tau = rng.uniform(-1, 1, (K, arm.nv))
    a = np.zeros((K, arm.nv))
    qT, vT, tT, aT = q.T, v.T, tau.T, a.T
    t0 = time.perf_counter()
    for _ in range(2 * steps):
        pin.abaInParallel(threads, pool, qT, vT, tT, aT)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sample-period", type=float, default=None, help="default: the arm's")
    parser.add_argument("--substeps", type=int, default=None, help="default: the arm's")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sizes", type=int, nargs="*", default=[16, 64, 256])
    args = parser.parse_args()

    arm = pinvsc.load_paper_arm()
    ref = pinvsc.paper_reference(arm)
    st = arm.sim_settings
    ts = args.sample_period or st.sample_period
    sub = args.substeps or st.substeps
    steps = int(round(ref.duration / ts)) * sub
    pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), horizon=0.01)  # compile the kernels
    print(f"paper scenario: {ref.duration} s, sample period {ts * 1e3:g} ms, {sub} substeps, {steps} plant steps, "
          f"{os.cpu_count()} cores, pinocchio {pin.__version__}")

    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"), sample_period=ts, substeps=sub, record="metrics")
        times.append(time.perf_counter() - t0)
    single = statistics.median(times)
    fl = floor_time(arm, 1, steps, 1)
    print(f"single run (K=1, 1 thread, incl. metrics setup): median {single:.3f} s; "
          f"ABA floor {fl:.3f} s; ratio {single / fl:.2f}x")
    t0 = time.perf_counter()
    res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"), sample_period=ts, substeps=sub, record="metrics")
    res.metrics()
    print(f"single run + metrics(): {time.perf_counter() - t0:.3f} s")

    print(f"{'K':>5} {'threads':>7} {'wall [s]':>9} {'runs/s':>8} {'floor [s]':>9} {'ratio':>6}")
    for K in args.sizes:
        threads = os.cpu_count() or 1
        ctl = pinvsc.VSC(lam=np.linspace(10.0, 40.0, K)[:, None], gamma=3.837, switch="sat")
        walls = []
        for _ in range(max(1, args.repeats - 1)):
            t0 = time.perf_counter()
            pinvsc.simulate(arm, ref, ctl, sample_period=ts, substeps=sub, threads=threads, record="metrics")
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        fl = floor_time(arm, K, steps, threads)
        print(f"{K:>5} {threads:>7} {wall:>9.2f} {K / wall:>8.1f} {fl:>9.2f} {wall / fl:>6.2f}")


if __name__ == "__main__":
    main()
