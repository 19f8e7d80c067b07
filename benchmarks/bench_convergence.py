"""Convergence of the paper scenario in the plant step, at the arm's own digital controller.

For saturation and sign, at the paper's non-optimal gains and at every
tool-space shared-gain optimum of a study's results.json (Tables 3-4), runs
the arm with its own controller period and delay and the plant step h, h/2
and h/4, and prints e_wmax, E and their change against the finest step;
then, for scale, the non-optimal runs over other controller periods.
Asserts nothing.

    python benchmarks/bench_convergence.py [--results docs/paper-reproduction/results.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pinvsc

ROOT = Path(__file__).resolve().parents[1]


def study_cases(results: Path, tids=None):
    """The non-optimal runs, then the optima of a study's results.json (``tids``, default every Table 3-4 one)."""
    from pinvsc.control import from_description

    cases = [(f"non-optimal {sw}", pinvsc.paper_vsc(sw)) for sw in ("sat", "sign")]
    if results.is_file():
        tasks = json.loads(results.read_text())["tasks"]
        wanted = tids if tids is not None else [t for t in sorted(tasks) if t.split("-")[0] in ("T3", "T4")]
        for tid in wanted:
            if tid in tasks:
                ctl = from_description(tasks[tid]["controller"])
                switch = getattr(ctl, "switch", None)
                cases.append((f"{tid} optimum" + (f" {switch}" if switch and tids is None else ""), ctl))
    return cases


def paper_setup(doc: str, *switches: tuple[str, str]):
    """The command line (``--results`` and the ``switches``, flag and help), the paper arm and its line."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--results", type=Path, default=ROOT / "docs" / "paper-reproduction" / "results.json")
    for flag, text in switches:
        ap.add_argument(flag, action="store_true", help=text)
    arm = pinvsc.load_paper_arm()
    return ap.parse_args(), arm, pinvsc.paper_reference(arm)


def main() -> None:
    args, arm, ref = paper_setup(__doc__)
    st = arm.sim_settings
    print(f"paper arm's digital controller: T_s = {st.sample_period * 1e3:g} ms, delay {st.delay} samples, "
          f"plant step h = {st.plant_step * 1e3:g} ms")
    print(f"{'run':<24} {'h [ms]':>7} {'e_wmax [mm]':>12} {'E [J]':>9} {'chatter [1/s]':>13} "
          f"{'d e_wmax vs h/4':>15} {'d E vs h/4':>11}")
    for label, ctl in study_cases(args.results):
        rows = []
        for f in (1, 2, 4):
            res = pinvsc.simulate(arm, ref, ctl, st.replace(substeps=st.substeps * f), record="metrics")
            rows.append((st.plant_step / f, res.metrics()))
        ref_m = rows[-1][1]
        for h, m in rows:
            dew = 100 * (m["ew_max_mm"] / ref_m["ew_max_mm"] - 1)
            de = 100 * (m["energy_J"] / ref_m["energy_J"] - 1)
            print(f"{label:<24} {h * 1e3:>7.4g} {m['ew_max_mm']:>12.5f} {m['energy_J']:>9.3f} "
                  f"{m['chattering_max_hz']:>13.1f} {dew:>14.2f}% {de:>10.2f}%")
    print("\nnon-optimal gains over controller periods (plant step kept at "
          f"{st.plant_step * 1e3:g} ms, delay {st.delay}):")
    print(f"{'switch':<6} {'T_s [ms]':>8} {'e_wmax [mm]':>12} {'E [J]':>9} {'chatter [1/s]':>13}")
    for sw in ("sat", "sign"):
        for ts in (1e-4, 2.5e-4, 5e-4, 1e-3, 2e-3):
            sub = max(1, int(round(ts / st.plant_step)))
            m = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(sw), record="metrics",
                                settings=arm.sim_settings.replace(sample_period=ts, substeps=sub)).metrics()
            print(f"{sw:<6} {ts * 1e3:>8g} {m['ew_max_mm']:>12.5f} {m['energy_J']:>9.3f} "
                  f"{m['chattering_max_hz']:>13.1f}")


if __name__ == "__main__":
    main()
