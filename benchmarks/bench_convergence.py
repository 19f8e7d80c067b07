"""Convergence of the paper scenario in the sample period and the plant step.

Prints e_wmax, E and chattering for saturation and sign with the paper's
non-optimal gains over sample periods and substeps; asserts nothing.

    python benchmarks/bench_convergence.py
"""

from __future__ import annotations

import pinvsc


def main() -> None:
    arm = pinvsc.load_paper_arm()
    ref = pinvsc.paper_reference(arm)
    print(f"{'switch':<6} {'T_s [ms]':>8} {'substeps':>8} {'e_wmax [mm]':>12} {'E [J]':>9} "
          f"{'chatter [1/s]':>13} {'wall [s]':>8}")
    for switch in ("sat", "sign"):
        for ts, sub in ((1e-3, 1), (5e-4, 1), (2e-4, 1), (1e-4, 1), (1e-4, 2), (1e-4, 4), (5e-5, 1)):
            res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(switch), sample_period=ts, substeps=sub,
                                  record="metrics")
            m = res.metrics()
            print(f"{switch:<6} {ts * 1e3:>8g} {sub:>8d} {m['ew_max_mm']:>12.5f} {m['energy_J']:>9.3f} "
                  f"{m['chattering_hz']:>13.1f} {res.wall_time:>8.2f}")


if __name__ == "__main__":
    main()
