"""The multirate default on random saturation gain sets of the paper arm, and dynamics_every beyond the rule.

For ``N`` random gain sets (lambda, gamma, K_sigma, delta log-uniform in
``pinvsc.VSC.bounds``, shared by the three loops, seed 0), e_wmax, E and
ITAE with the default m against the reference method (m = 1), and the
reference method against itself at half the plant step. A run is
"chattering" when its worst motor reverses more than 5 times a second
(``chattering_max_hz``, the demand's threshold); for those, the spread
(max - min over mean) of each metric over seven neighbouring lambda
(x 0.97 ... 1.03) with the reference method. Then the non-optimal sat run
at m far beyond the default rule's pick. Asserts nothing.

    python benchmarks/bench_multirate_random.py [-n 10]
"""

from __future__ import annotations

import argparse

import numpy as np

import pinvsc
from pinvsc.sim.multirate import default_every

KEYS = ("ew_max_mm", "energy_J", "ITAE")
NEIGHBOURS = 1.0 + 0.01 * np.arange(-3, 4)


def gains(n: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    b = pinvsc.VSC.bounds
    return {k: np.exp(rng.uniform(np.log(b[k][0]), np.log(b[k][1]), n)) for k in ("lam", "gamma", "k_sigma", "delta")}


def batch(arm, ref, g: dict, **settings) -> dict:
    ctl = pinvsc.VSC(**{k: v[:, None] for k, v in g.items()}, switch="sat")
    res = pinvsc.simulate(arm, ref, ctl, arm.sim_settings.replace(**settings), record="metrics", check_limits=False)
    return {k: np.asarray(v, dtype=float) for k, v in res.metrics_arrays().items() if k in KEYS + ("chattering_max_hz",)}


def pct(a, b):
    return 100.0 * (a / b - 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=10)
    args = ap.parse_args()
    arm = pinvsc.load_paper_arm()
    ref = pinvsc.paper_reference(arm)
    st = arm.sim_settings
    m0 = default_every(st.plant_step, ref.sample(np.linspace(0, ref.duration, 2000))["qd"])
    print(f"paper arm: T_s {st.sample_period * 1e3:g} ms, plant step {st.plant_step * 1e3:g} ms, default m = {m0}")
    g = gains(args.n)
    fast, exact = batch(arm, ref, g), batch(arm, ref, g, dynamics_every=1)
    half = batch(arm, ref, g, dynamics_every=1, substeps=2 * st.substeps)
    print(f"{'#':>2} {'lam':>7} {'gamma':>6} {'K_s':>7} {'delta':>6} {'chat/s':>7}  "
          "d(m) e_wmax / E / ITAE [%]     d(h/2) e_wmax / E / ITAE [%]   spread e_wmax / E / ITAE [%]")
    rows = {"smooth": [], "chattering": [], "diverged": []}
    for i in range(args.n):
        if not all(np.isfinite(exact[k][i]) for k in KEYS + ("chattering_max_hz",)):
            print(f"{i:>2} {g['lam'][i]:7.2f} {g['gamma'][i]:6.3f} {g['k_sigma'][i]:7.4f} {g['delta'][i]:6.3f} "
                  "diverged (with both methods)" if not np.isfinite(fast["ITAE"][i]) else "diverged (m = 1 only)")
            rows["diverged"].append(None)
            continue
        d_fast = [pct(fast[k][i], exact[k][i]) for k in KEYS]
        d_half = [pct(half[k][i], exact[k][i]) for k in KEYS]
        chat = exact["chattering_max_hz"][i] > 5.0
        spread = ""
        if chat:
            gi = {k: np.full(NEIGHBOURS.size, v[i]) for k, v in g.items()}
            gi["lam"] = gi["lam"] * NEIGHBOURS
            nb = batch(arm, ref, gi, dynamics_every=1)
            sp = [100.0 * np.ptp(nb[k]) / np.mean(nb[k]) for k in KEYS]
            spread = " / ".join(f"{s:5.2f}" for s in sp)
        rows["chattering" if chat else "smooth"].append((d_fast, d_half, sp if chat else None))
        print(f"{i:>2} {g['lam'][i]:7.2f} {g['gamma'][i]:6.3f} {g['k_sigma'][i]:7.4f} {g['delta'][i]:6.3f} "
              f"{exact['chattering_max_hz'][i]:7.1f}  " + " / ".join(f"{d:+6.3f}" for d in d_fast) + "   "
              + " / ".join(f"{d:+6.3f}" for d in d_half) + "   " + spread)
    print(f"diverged: {len(rows.pop('diverged'))} runs")
    for kind, r in rows.items():
        if r:
            a = np.abs(np.array([x[:2] for x in r]))  # (runs, 2, 3)
            print(f"{kind}: {len(r)} runs; worst |d(m)| e_wmax {a[:, 0, 0].max():.3f} %, E {a[:, 0, 1].max():.3f} %, "
                  f"ITAE {a[:, 0, 2].max():.3f} %; worst |d(h/2)| {a[:, 1, 0].max():.3f} %, "
                  f"{a[:, 1, 1].max():.3f} %, {a[:, 1, 2].max():.3f} %")
            if kind == "chattering":
                s = np.array([x[2] for x in r])
                print(f"chattering: spread over neighbouring lambda, smallest / largest: e_wmax {s[:, 0].min():.2f} / "
                      f"{s[:, 0].max():.2f} %, E {s[:, 1].min():.2f} / {s[:, 1].max():.2f} %, "
                      f"ITAE {s[:, 2].min():.2f} / {s[:, 2].max():.2f} %")
    print("\nnon-optimal sat at dynamics_every beyond the rule (d against m = 1):")
    g1 = {k: np.array([v]) for k, v in (("lam", 13.74), ("gamma", 3.837), ("k_sigma", 0.01), ("delta", 0.05))}
    base = batch(arm, ref, g1, dynamics_every=1)
    for m in (m0, 5 * m0, 10 * m0, 20 * m0, 50 * m0, 100 * m0, 1000 * m0, 1_000_000):
        r = batch(arm, ref, g1, dynamics_every=m)
        print(f"m = {m:>8} ({m / m0:>7g} x default): " + "  ".join(f"{k} {r[k][0]:.5g} ({pct(r[k][0], base[k][0]):+.2f} %)"
                                                            for k in KEYS))


if __name__ == "__main__":
    main()
