"""Error control of the multirate integrator: the study's runs and a 7-axis arm.

For each run, e_wmax, E and ITAE with the default multirate step (the
rigid-body model every m plant steps, ``pinvsc.sim.multirate``), against the
reference method (m = 1) and, for scale, against the reference method with
the plant step halved. Runs that chatter (sign, and the saturation optima
whose loops limit-cycle) are sensitive to any change of integrator, so
they are also compared by their statistics: mean and spread of e_wmax and
E over seven neighbouring gains (lambda x 0.97 ... 1.03). Asserts nothing.

    python benchmarks/bench_multirate.py [--results docs/paper-reproduction/results.json] [--quick]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import pinvsc
from pinvsc.sim.multirate import default_every

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("ew_max_mm", "energy_J", "ITAE")
NEIGHBOURS = 1.0 + 0.01 * np.arange(-3, 4)


def paper_cases(results: Path, quick: bool):
    from bench_convergence import study_cases  # same folder: the script's own path is on sys.path

    if quick:
        return study_cases(Path("/nonexistent"))
    return study_cases(results, ("T3-IAE", "T3-ITAE", "T4-IAE", "T4-ITAE", "STA-ITAE", "PD-ITAE"))


def panda_case():
    sys.path.insert(0, str(ROOT / "examples"))
    from panda_line import panda_setup  # the Panda of examples/panda_line.py, shared with the tests

    arm, ref, ctl = panda_setup()
    return arm, ref, ctl, {"sample_period": 1e-3, "substeps": 4}


def _run(arm, ref, ctl, kw, **extra):
    t0 = time.perf_counter()
    res = pinvsc.simulate(arm, ref, ctl, arm.sim_settings.replace(**kw, **extra), record="metrics", check_limits=False)
    return res, time.perf_counter() - t0


def compare(label, arm, ref, ctl, kw) -> bool:
    """One row per method; returns whether the run chatters (then its statistics are worth a look)."""
    sub = kw.get("substeps", arm.sim_settings.substeps)
    fast, t_fast = _run(arm, ref, ctl, kw)
    exact, t_exact = _run(arm, ref, ctl, kw, dynamics_every=1)
    half, _ = _run(arm, ref, ctl, {**kw, "substeps": 2 * sub}, dynamics_every=1)
    base = exact.metrics()
    m_default = fast.settings["dynamics_every"]
    for name, res, wall in ((f"m = {m_default}", fast, t_fast), ("m = 1", exact, t_exact), ("m = 1, h / 2", half, None)):
        m = res.metrics()
        d = "  ".join(f"{100 * (m[k] / base[k] - 1):+8.4f}%" for k in KEYS)
        w = f"{wall:6.2f}" if wall is not None else "     -"
        print(f"{label:<22} {name:<13} {m['ew_max_mm']:>10.5f} {m['energy_J']:>9.3f} {m['ITAE']:>11.4e}  {d}  {w}")
    return base["chattering_max_hz"] > 5.0


def statistics(label, arm, ref, ctl, kw) -> None:
    sub = kw.get("substeps", arm.sim_settings.substeps)
    lam = np.asarray(ctl.lam, dtype=float)
    batch = ctl.replace(lam=(NEIGHBOURS[:, None] * lam.reshape(1, -1)))
    for name, extra in (("default m", {}), ("m = 1", {"dynamics_every": 1}),
                        ("m = 1, h / 2", {"dynamics_every": 1, "substeps": 2 * sub})):
        m = pinvsc.simulate(arm, ref, batch, arm.sim_settings.replace(**{**kw, **extra}), record="metrics",
                            check_limits=False).metrics_arrays()
        e, E = np.asarray(m["ew_max_mm"]), np.asarray(m["energy_J"])
        print(f"{label:<22} {name:<13} e_wmax {e.mean():.5f} +- {e.std():.5f} mm   E {E.mean():.3f} +- {E.std():.3f} J")


def main() -> None:
    from bench_convergence import paper_setup

    args, arm, ref = paper_setup(__doc__, ("--quick", "the non-optimal runs and the Panda only"))
    st = arm.sim_settings
    print(f"paper arm: T_s {st.sample_period * 1e3:g} ms, plant step {st.plant_step * 1e3:g} ms, "
          f"default m = {default_every(st.plant_step, ref.sample(np.linspace(0, ref.duration, 2000))['qd'])}")
    print(f"{'run':<22} {'method':<13} {'e_wmax[mm]':>10} {'E [J]':>9} {'ITAE':>11}  "
          f"{'d e_wmax':>9}  {'d E':>9}  {'d ITAE':>9}  wall[s]   (d: against m = 1)")
    chattering = []
    for label, ctl in paper_cases(args.results, args.quick):
        if compare(label, arm, ref, ctl, {}) and hasattr(ctl, "lam"):
            chattering.append((label, arm, ref, ctl, {}))
    arm7, ref7, ctl7, kw7 = panda_case()
    for sw in ("sat", "sign"):
        c = ctl7.replace(switch=sw)
        if compare(f"Panda 7-axis {sw}", arm7, ref7, c, kw7):
            chattering.append((f"Panda 7-axis {sw}", arm7, ref7, c, kw7))
    print("\nchattering runs over seven neighbouring lambda (x 0.97 ... 1.03):")
    for case in chattering:
        statistics(*case)


if __name__ == "__main__":
    main()
