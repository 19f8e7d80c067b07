"""The "before" numbers of a tuned gain set: the path, then 1 s of hold at its end.

    python examples/arms/check_hold.py SCENARIO.toml OPT.json [--hold 1.0]

OPT.json is what ``pinvsc optimize SCENARIO.toml --out OPT.json`` wrote; its
``controller`` is rebuilt with ``pinvsc.control.from_description``. The
arm, reference and ``[simulation]`` settings are the scenario's. The run goes
on to ``horizon = ref.duration + hold``: the reference holds its end point
past its duration. Printed:

- e_wmax over the path (t <= duration) and over the whole run [mm];
- voltage sign reversals per second of the worst motor during the hold only
  (t > duration), from ``res.traces['voltage']``. The recorded voltage is
  sampled (about every 1 ms), so this undercounts chattering faster than the
  recording; the whole-run ``chattering_max_hz`` metric is printed beside it;
- the largest |U| during the hold [V];
- energy (eq. 12) over the path (a run with ``horizon = ref.duration``) and
  over the whole run (``res.energy_J``) [J];
- ``current_ratio_max`` over the whole run, and whether the run diverged.
"""

import argparse
import json

import numpy as np

from pinvsc import simulate
from pinvsc.control import from_description
from pinvsc import load_scenario


def reversals_per_s(u, t, t_from):
    """Sign changes per second of each motor's ``u`` ``(T, n)`` over ``t > t_from``."""
    sel = t > t_from
    span = t[sel][-1] - t[sel][0]
    out = []
    for j in range(u.shape[1]):
        s = np.sign(u[sel, j])
        s = s[s != 0]
        out.append(np.count_nonzero(s[1:] != s[:-1]) / span if span > 0 else 0.0)
    return np.array(out)


def check(scenario, opt_json, hold=1.0):
    sc = load_scenario(scenario)
    arm, ref, _, settings = sc.build()
    with open(opt_json) as f:
        ctl = from_description(json.load(f)["controller"])
    T = ref.duration
    full = simulate(arm, ref, ctl, settings.replace(horizon=T + hold), sensor=sc.sensor)
    path = simulate(arm, ref, ctl, settings.replace(horizon=T), sensor=sc.sensor)
    t = full.t
    ew = full.ew[0]
    u = full.traces["voltage"][0]
    rev = reversals_per_s(u, t, T)
    m = full.metrics(0)
    worst = int(np.argmax(rev))
    row = {
        "ew_path_mm": 1e3 * float(ew[t <= T].max()),
        "ew_run_mm": 1e3 * float(ew.max()),
        "ew_hold_end_mm": 1e3 * float(ew[-1]),
        "hold_reversals_hz": float(rev[worst]),
        "hold_worst_joint": arm.joint_names[worst],
        "hold_peak_U_V": float(np.abs(u[t > T]).max()),
        "hold_peak_U_joint": arm.joint_names[int(np.abs(u[t > T]).max(axis=0).argmax())],
        "chattering_max_hz": float(m["chattering_max_hz"]),
        "energy_path_J": float(path.energy_J[0]),
        "energy_run_J": float(full.energy_J[0]),
        "current_ratio_max": float(m["current_ratio_max"]),
        "diverged": bool(full.diverged[0]),
        "duration_s": float(T),
        "record_dt_s": float(np.median(np.diff(t))),
        "gains": {k: v for k, v in json.load(open(opt_json))["controller"].items() if k in ("lam", "gamma")},
    }
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("opt_json")
    parser.add_argument("--hold", type=float, default=1.0, help="seconds of hold past the path's end")
    args = parser.parse_args()
    row = check(args.scenario, args.opt_json, args.hold)
    g = row.pop("gains")
    print(f"{args.scenario}: lam = {np.round(g['lam'][0], 2)}, gamma = {np.round(g['gamma'][0], 3)} V "
          f"(tuned, {args.opt_json}); path {row['duration_s']:g} s + hold {args.hold:g} s")
    print(f"  e_wmax path {row['ew_path_mm']:.4f} mm | whole run {row['ew_run_mm']:.4f} mm "
          f"| at the end {row['ew_hold_end_mm']:.4f} mm")
    print(f"  hold: voltage reversals {row['hold_reversals_hz']:.0f} /s (worst motor {row['hold_worst_joint']}, "
          f"recorded every {1e3 * row['record_dt_s']:.2g} ms), peak |U| {row['hold_peak_U_V']:.2f} V "
          f"({row['hold_peak_U_joint']}); "
          f"whole-run chattering_max_hz {row['chattering_max_hz']:.0f}")
    print(f"  energy path {row['energy_path_J']:.3f} J | whole run {row['energy_run_J']:.3f} J; "
          f"current_ratio_max {row['current_ratio_max']:.3f}; diverged {row['diverged']}")
    print("  json: " + json.dumps(row))


if __name__ == "__main__":
    main()
