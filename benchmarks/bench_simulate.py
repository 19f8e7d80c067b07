"""Simulation speed on the paper scenario: the reference method, the multirate
one and the floor set by the bare Pinocchio calls of the reference method,
for K = 1, 64 and 256 runs in lock-step; the multirate runs with the model's
feedforward (``SimSettings.feedforward = "model"``) against none, in the same
run; then the wall time of ``pinvsc paper --quick``.

Prints figures (medians; ratios measured in the same run); asserts nothing.
Wall and CPU time are both printed: on a shared machine the CPU time of this
process is the steadier figure. Usage:

    python benchmarks/bench_simulate.py [--repeats 3] [--sizes 1 64 256] [--no-study]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import pinocchio as pin

import pinvsc
from pinvsc.sim.feedforward import voltage_table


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


def timed(repeats: int, fn) -> tuple[float, float, object]:
    """Median wall and CPU time of ``fn()`` over ``repeats`` calls, and its last result."""
    walls, cpus = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), out


def study_quick() -> float:
    """Wall time of ``pinvsc paper --quick`` in a fresh process (kernels from numba's cache)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "from pinvsc.cli import main; main()", "paper", "--quick", "--out", tmp],
                       check=True,
                       stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sizes", type=int, nargs="*", default=[1, 64, 256])
    parser.add_argument("--no-study", action="store_true", help="skip the pinvsc paper --quick timing")
    parser.add_argument("--no-feedforward", action="store_true", help="skip the feedforward timing")
    args = parser.parse_args()

    arm = pinvsc.load_paper_arm()
    ref = pinvsc.paper_reference(arm)
    st = arm.sim_settings
    steps = int(round(ref.duration / st.sample_period)) * st.substeps
    for m in (1, None):
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), st.replace(horizon=0.01, dynamics_every=m))  # compile the kernels
    default_m = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), st.replace(horizon=0.01)).settings["dynamics_every"]
    print(f"paper scenario: {ref.duration} s, sample period {st.sample_period * 1e3:g} ms, {st.substeps} substeps, "
          f"{steps} plant steps; multirate default m = {default_m}; {os.cpu_count()} cores, pinocchio {pin.__version__}")
    print(f"{'K':>5} {'threads':>7} {'reference [s]':>13} {'multirate [s]':>13} {'speed-up':>8} "
          f"{'ABA floor [s]':>13} {'floor/multirate':>15} {'ref CPU [s]':>11} {'multi CPU [s]':>13}")
    for K in args.sizes:
        threads = 1 if K < 32 else (os.cpu_count() or 1)
        ctl = pinvsc.VSC(lam=np.linspace(10.0, 40.0, K)[:, None], gamma=3.837, switch="sat")
        reps = args.repeats if K < 64 else max(1, args.repeats - 2)

        def run(m):
            return pinvsc.simulate(arm, ref, ctl, record="metrics",
                                   settings=arm.sim_settings.replace(threads=threads, dynamics_every=m))

        w_ref, c_ref, _ = timed(reps, lambda: run(1))
        w_mr, c_mr, _ = timed(reps, lambda: run(None))
        fl = floor_time(arm, K, steps, threads)
        print(f"{K:>5} {threads:>7} {w_ref:>13.3f} {w_mr:>13.3f} {w_ref / w_mr:>7.1f}x {fl:>13.3f} "
              f"{fl / w_mr:>14.1f}x {c_ref:>11.3f} {c_mr:>13.3f}")
    if not args.no_feedforward:
        feedforward_rows(arm, ref, args.sizes, args.repeats)
    if not args.no_study:
        print(f"pinvsc paper --quick: {study_quick():.1f} s wall")


def feedforward_rows(arm, ref, sizes, repeats) -> None:
    """Multirate runs with the model's feedforward against none (the table is built once per reference, as
    in an optimisation: the first call's build is timed apart)."""
    print(f"{'K':>5} {'none [s]':>9} {'model [s]':>9} {'model/none':>10}   (multirate; the table's first build "
          "timed apart)")
    for K in sizes:
        threads = 1 if K < 32 else (os.cpu_count() or 1)
        ctl = pinvsc.VSC(lam=np.linspace(10.0, 40.0, K)[:, None], gamma=3.837, switch="sat")
        reps = repeats if K < 64 else max(1, repeats - 2)
        samples = ref.sample(np.arange(int(round(ref.horizon / arm.sim_settings.sample_period)) + 1)
                             * arm.sim_settings.sample_period)
        build = time.perf_counter()  # what the first run on a reference adds: the table
        voltage_table(arm, samples, arm.sim_settings.sample_period, "model")
        build = time.perf_counter() - build

        def run(mode):
            return pinvsc.simulate(arm, ref, ctl, record="metrics",
                                   settings=arm.sim_settings.replace(threads=threads, feedforward=mode))

        w_none, _, _ = timed(reps, lambda: run("none"))
        w_model, _, _ = timed(reps, lambda: run("model"))
        print(f"{K:>5} {w_none:>9.3f} {w_model:>9.3f} {w_model / w_none:>9.3f}x   (first table build "
              f"{build * 1e3:.0f} ms)")


if __name__ == "__main__":
    main()
