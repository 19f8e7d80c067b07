"""The first run's compile: this checkout against an earlier commit, in one sitting.

For each tree (this checkout, and a git worktree of ``--base``, default ``HEAD~1``),
alternately ``--repeats`` times, each with an empty ``NUMBA_CACHE_DIR`` in a fresh
process: the wall time of the first ``pinvsc simulate --horizon 0.05`` of the paper
arm (what a new user's first command pays), of the first ``pinvsc optimize`` of
examples/arms/ur5/ur5.toml after it (same cache: what the second command adds), and
of the same simulate once cached. Prints medians and the ratio base/this; asserts
nothing. Usage:

    python benchmarks/bench_compile.py [--base REV] [--repeats 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(tree: Path, cache: str, *args: str) -> float:
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": cache}
    with tempfile.TemporaryDirectory() as out:
        target = Path(out) / ("tuned.json" if args[0] == "optimize" else "sim")
        cmd = [sys.executable, "-m", "pinvsc.cli", *args, "--out", str(target)]
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, capture_output=True, text=True, check=True, cwd=tree)
        return time.perf_counter() - t0


def first_runs(tree: Path) -> dict:
    """The three timings of one tree from an empty numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        simulate = ("simulate", "--horizon", "0.05")
        first = timed(tree, cache, *simulate)
        optimize = timed(tree, cache, "optimize", str(tree / "examples/arms/ur5/ur5.toml"))
        cached = timed(tree, cache, *simulate)
    return {"first simulate": first, "then optimize": optimize, "simulate, cached": cached}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="HEAD~1", help="the commit to compare with (default HEAD~1)")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    base = Path(tempfile.mkdtemp(prefix="pinvsc-bench-base-"))
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(base), args.base], check=True)
    runs = {"this": [], "base": []}
    try:
        for _ in range(args.repeats):
            runs["this"].append(first_runs(ROOT))
            runs["base"].append(first_runs(base))
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False)
    print(f"first run from an empty NUMBA_CACHE_DIR: this checkout against {args.base}; medians of "
          f"{args.repeats}; {os.cpu_count()} cores")
    print(f"{'command':<20} {'this [s]':>9} {'base [s]':>9} {'base/this':>9}")
    for name in runs["this"][0]:
        t = statistics.median(r[name] for r in runs["this"])
        b = statistics.median(r[name] for r in runs["base"])
        print(f"{name:<20} {t:>9.1f} {b:>9.1f} {b / t:>8.2f}x")


if __name__ == "__main__":
    main()
