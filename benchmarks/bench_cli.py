"""How fast the command line answers: `pinvsc --help`, a parse error, and `pinvsc info`.

Prints medians of --repeats runs of each (fresh interpreter every time, as a
shell user starts it); asserts nothing. The target for `--help` is 0.5 s.

    python benchmarks/bench_cli.py --repeats 5
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

CASES = {
    "pinvsc --help": ["--help"],
    "pinvsc simulate --help": ["simulate", "--help"],
    "pinvsc simulate --switch nope (parse error)": ["simulate", "--switch", "nope"],
    "pinvsc info (loads the paper arm)": ["info"],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    for name, argv in CASES.items():
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "pinvsc.cli", *argv], capture_output=True)
            times.append(time.perf_counter() - t0)
        print(f"{name:<46} median {statistics.median(times):.3f} s  (min {min(times):.3f}, {args.repeats} runs)")


if __name__ == "__main__":
    main()
