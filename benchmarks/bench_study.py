"""The paper study's time by section, this checkout against an earlier commit, in one sitting.

Runs ``pinvsc paper --out TMP`` (or ``--quick``) with this checkout and with a
git worktree of ``--base`` (default ``HEAD~1``), alternately ``--repeats``
times, each in a fresh process, and prints per section (phase 1, phase 2,
landscapes, robustness, Pareto, bands, feedforward, figures): the median
seconds, the runs and runs/s of the optimisation phases, and the ratio
base/this measured in the same run. Sections come from ``results.json``'s
``timings`` (this commit on) or, for an older commit, from its log lines.
The kernels' compile is not counted in any section (numba's cache is warmed
first). Prints figures; asserts nothing. Usage:

    python benchmarks/bench_study.py [--base REV] [--quick] [--repeats 1]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# older commits' log lines: (section, pattern of its seconds)
LOG_SECTIONS = (("phase 1", r"phase 1 done in ([\d.]+) s"), ("phase 2", r"phase 2 done in ([\d.]+) s"),
                ("landscapes", r"landscape T\d \(\w+\): \d+ runs in ([\d.]+) s"),
                ("robustness", r"robustness, payload .*\(([\d.]+) s\)"),
                ("pareto", r"Pareto front: .*\(([\d.]+) s\)"), ("bands", r"bands: .* in ([\d.]+) s"))


def study_once(tree: Path, quick: bool) -> dict:
    """One study run with the package of ``tree``: ``{section: (seconds, runs)}`` and the total."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(tree)}
        cmd = [sys.executable, "-m", "pinvsc.cli", "paper", "--out", tmp, *(["--quick"] if quick else [])]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True, cwd=tree)
        total = time.perf_counter() - t0
        results = json.loads((Path(tmp) / "results.json").read_text())
    out = {name: (t["seconds"], t.get("runs")) for name, t in (results.get("timings") or {}).items()}
    if not out:  # an older commit: its log lines (each section summed over its lines)
        for name, pattern in LOG_SECTIONS:
            found = [float(x) for x in re.findall(pattern, proc.stdout + proc.stderr)]
            if found:
                out[name] = (sum(found), None)
    out["whole command"] = (total, None)
    return out


def worktree(rev: str) -> Path:
    path = Path(tempfile.mkdtemp(prefix="pinvsc-bench-base-"))
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(path), rev], check=True)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="HEAD~1", help="the commit to compare with (default HEAD~1)")
    parser.add_argument("--quick", action="store_true", help="pinvsc paper --quick (a smoke-sized study)")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    base = worktree(args.base)
    try:
        study_once(ROOT, True)  # numba's cache warm for both (the kernels' compile is no section's)
        study_once(base, True)
        runs = {"this": [], "base": []}
        for _ in range(args.repeats):
            runs["this"].append(study_once(ROOT, args.quick))
            runs["base"].append(study_once(base, args.quick))
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False)
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    print(f"pinvsc paper{' --quick' if args.quick else ''}: this checkout ({head}, uncommitted changes "
          f"included) against {args.base}; medians of {args.repeats}; {os.cpu_count()} cores")
    print(f"{'section':<16} {'this [s]':>9} {'runs':>6} {'runs/s':>7} {'base [s]':>9} {'base/this':>9}")
    names = list(dict.fromkeys(n for r in runs["this"] + runs["base"] for n in r))
    for name in names:
        this = [r[name][0] for r in runs["this"] if name in r]
        other = [r[name][0] for r in runs["base"] if name in r]
        n_runs = next((r[name][1] for r in runs["this"] if name in r and r[name][1]), None)
        t = statistics.median(this) if this else float("nan")
        b = statistics.median(other) if other else float("nan")
        rate = f"{n_runs / t:7.0f}" if n_runs and this else f"{'':>7}"
        print(f"{name:<16} {t:>9.1f} {n_runs or '':>6} {rate} {b:>9.1f} {b / t:>8.2f}x")


if __name__ == "__main__":
    main()
