"""The cost of the metrics an optimiser computes at every evaluation: ``SimResult.metrics_arrays``.

On the paper arm (3 joints) and the UR5 scenario (6 joints), for a batch of
K runs simulated once (``record="metrics"``, as the objective does), times

- ``metrics_arrays()`` with the reference's cache warm (the expansions of
  the forward kinematics about the reference built), the optimiser's case:
  the traces' cached errors are cleared before each call;
- the first call on a fresh reference (the expansions built too);
- of the warm call, the orientation error e_r alone (``SimResult.er``,
  where the tree has it; "-" before it);
- ``simulate`` of the same batch, for scale.

On a shared machine the figures of separate processes move by tens of per
cent; the e_r column is measured in the same process as the warm call.

Prints medians (wall time; CPU time of this process beside it); asserts
nothing. Usage:

    python benchmarks/bench_metrics.py [--repeats 7] [--sizes 1 16 64]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import pinvsc

ROOT = Path(__file__).resolve().parents[1]
CACHED = ("tool", "ew", "er", "ep", "far_runs")  # cached_property values of SimResult (those it has)


def timed(repeats: int, fn) -> tuple[float, float]:
    walls, cpus = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus)


def clear(res) -> None:
    for name in CACHED:
        res.__dict__.pop(name, None)
    res._cache.clear()


def cases():
    arm = pinvsc.load_paper_arm()
    yield "paper arm", arm, pinvsc.paper_reference(arm), pinvsc.VSC(switch="sat"), None
    arm, ref, ctl, settings = pinvsc.load_scenario(ROOT / "examples/arms/ur5/ur5.toml").build()
    yield "UR5", arm, ref, ctl, settings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 64])
    args = ap.parse_args()
    print(f"{'arm':>10} {'K':>4} {'T':>6}  {'metrics warm [ms]':>18} {'(cpu)':>8}  {'of which e_r [ms]':>17}  "
          f"{'first call [ms]':>16}  {'simulate [ms]':>14}")
    for name, arm, ref, ctl, settings in cases():
        for K in args.sizes:
            rng = np.random.default_rng(0)
            batch = ctl.replace(lam=ctl.lam * rng.uniform(0.7, 1.3, (K, 1)), gamma=ctl.gamma * rng.uniform(0.7, 1.3, (K, 1)))
            pinvsc.simulate(arm, ref, batch, settings, record="metrics", check_limits=False)  # compile, fill caches
            sim_wall, _ = timed(max(1, args.repeats // 3), lambda: pinvsc.simulate(
                arm, ref, batch, settings, record="metrics", check_limits=False))
            res = pinvsc.simulate(arm, ref, batch, settings, record="metrics", check_limits=False)
            res.metrics_arrays()  # the expansions built in ref.cache

            def warm():
                clear(res)
                res.metrics_arrays()

            def first():
                clear(res)
                res.reference.cache.clear()
                res.metrics_arrays()

            def orientation():
                clear(res)
                res.er

            wall, cpu = timed(args.repeats, warm)
            er = f"{timed(args.repeats, orientation)[0] * 1e3:.2f}" if hasattr(type(res), "er") else "-"
            cold, _ = timed(max(1, args.repeats // 3), first)
            print(f"{name:>10} {K:>4} {res.t.size:>6}  {wall * 1e3:>18.2f} {cpu * 1e3:>8.2f}  {er:>17}  "
                  f"{cold * 1e3:>16.1f}  {sim_wall * 1e3:>14.1f}")
            res.reference.cache.clear()


if __name__ == "__main__":
    main()
