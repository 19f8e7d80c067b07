"""The paper's claims C1-C7, each a verdict computed from our numbers.

Each ``_cN`` reads the study's stored results (``results.json``'s
``baseline`` and ``tasks``) and returns ``(holds, evidence)``, or None when
the tables it needs are missing. The words the paper leaves vague get an
explicit threshold, printed with the evidence (docs/study.md).

A run with a stored band (``results["bands"]``, :mod:`pinvsc.paper.bands`:
sign and chattering runs, ill-conditioned) is judged on its band's medians of
e_wmax and E, and its evidence prints the run's own number with the band;
without stored bands (older results) the claims read the single numbers.
"""

from __future__ import annotations

import numpy as np

from pinvsc.paper.bands import band_text
from pinvsc.sim.acceptance import CHATTERING_HZ, DEMAND_MM

CLAIMS = {
    "C1": f"With the non-optimal gains, saturation meets e_wmax < {DEMAND_MM:g} mm without chattering, and sign "
          "draws far more energy (paper: 51.2 J against 19.0 J).",
    "C2": f"Joint-space optimisation (Tables 1-2) does not meet the {DEMAND_MM:g} mm demand and raises the energy; "
          "saturation helps only a little there.",
    "C3": "Tool-space optimisation with shared gains (Tables 3-4) meets the demand for every criterion, "
          "and the four criteria give very similar results.",
    "C4": "Against the non-optimal gains, tool-space optimisation cuts e_wmax more than 5 times, while E "
          "grows less than 3 times (sign) or stays about equal (saturation).",
    "C5": "In tool space, saturation instead of sign cuts e_wmax about 3 times and E about 7 times.",
    "C6": "Per-loop (mixed) optimisation (Tables 5-6) takes much longer, does not improve tool-tip "
          "tracking, and about doubles the energy with saturation.",
    "C7": "Saturation plus tool-space optimisation gives the best tracking and the lowest energy, "
          "whichever criterion is used.",
}


class Banded(float):
    """A metric of a banded run as the claims judge it: its value is the band's median; formatted, it
    prints the run's own number and the band (``0.1302 (band 0.125 [0.118-0.134])``)."""

    def __new__(cls, median: float, own: float, q: dict):
        obj = super().__new__(cls, median)
        obj.own, obj.q = own, q
        return obj

    def __format__(self, spec: str) -> str:
        return f"{format(self.own, spec)} (band {band_text(self.q)})"


def _use_band(run: dict, band) -> dict:
    """``run`` with its e_wmax and E as :class:`Banded` medians when ``band`` holds them (a shallow copy)."""
    if not isinstance(band, dict) or not isinstance(run, dict) or not isinstance(run.get("metrics"), dict):
        return run
    m = dict(run["metrics"])
    for key in ("ew_max_mm", "energy_J"):
        q = band.get(key)
        if isinstance(q, dict) and key in m:
            m[key] = Banded(q["median"], m[key], q)
    return {**run, "metrics": m}


def judged(results: dict) -> dict:
    """The results as the claims read them: every run with a stored band carries its medians."""
    bands = results.get("bands") or {}
    if not isinstance(bands, dict) or not bands:
        return results
    tasks = {}
    for tid, t in results["tasks"].items():
        t = _use_band(t, bands.get(tid))
        if isinstance(t, dict) and isinstance(t.get("stages"), list):
            t = {**t, "stages": [_use_band(st, bands.get(f"{tid}/{i + 1}")) for i, st in enumerate(t["stages"])]}
        tasks[tid] = t
    baseline = {sw: _use_band(run, bands.get(f"baseline/{sw}")) for sw, run in results["baseline"].items()}
    return {**results, "baseline": baseline, "tasks": tasks}


def _ew(t):
    return t["metrics"]["ew_max_mm"]


def _e(t):
    return t["metrics"]["energy_J"]


def _c1(b, T, t3, t4, t5, t6, crit):
    sat, sign = b["sat"]["metrics"], b["sign"]["metrics"]
    ratio = sign["energy_J"] / sat["energy_J"]
    return (sat["ew_max_mm"] < DEMAND_MM and sat["chattering_hz"] < CHATTERING_HZ and ratio > 1.5,
            f"sat e_wmax {sat['ew_max_mm']:.4f} mm, chattering {sat['chattering_hz']:.1f} reversals/s; "
            f"E_sign/E_sat = {sign['energy_J']:.2f}/{sat['energy_J']:.2f} J = {ratio:.2f} (paper 2.69; "
            "'far more' taken as > 1.5)")


def _c2(b, T, t3, t4, t5, t6, crit):
    if "T1" not in T or "T2" not in T:
        return None
    parts, ok = [], True
    for tid, sw in (("T1", "sign"), ("T2", "sat")):
        cols = [s["metrics"]["ew_max_mm"] for s in T[tid]["stages"]]
        comb = T[tid]["metrics"]
        ok &= (comb["ew_max_mm"] > DEMAND_MM and max(cols[:2]) > DEMAND_MM
               and comb["energy_J"] > b[sw]["metrics"]["energy_J"])
        parts.append(f"{sw}: all loops tuned e_wmax {comb['ew_max_mm']:.4f} mm, loop columns "
                     f"{', '.join(f'{c:.4f}' for c in cols)} mm; E {comb['energy_J']:.2f} J vs "
                     f"non-optimal {b[sw]['metrics']['energy_J']:.2f} J")
    helps = _ew(T["T2"]) < _ew(T["T1"])
    parts.append(f"saturation {'lowers' if helps else 'does not lower'} e_wmax against sign here")
    return ok, "; ".join(parts)


def _c3(b, T, t3, t4, t5, t6, crit):
    ews = {"sign": [_ew(t) for t in t3], "sat": [_ew(t) for t in t4]}
    es = {"sign": [_e(t) for t in t3], "sat": [_e(t) for t in t4]}
    meets = all(v <= DEMAND_MM for vs in ews.values() for v in vs)
    spread = {sw: (max(ews[sw]) / min(ews[sw]), max(es[sw]) / min(es[sw])) for sw in ews}
    similar = all(a <= 1.5 and e <= 1.5 for a, e in spread.values())
    return (meets and similar,
            "; ".join(f"{sw}: e_wmax {', '.join(f'{v:.4f}' for v in ews[sw])} mm (max/min {spread[sw][0]:.2f}), "
                      f"E {', '.join(f'{v:.2f}' for v in es[sw])} J (max/min {spread[sw][1]:.2f})" for sw in ews)
            + "; 'very similar' taken as max/min <= 1.5")


def _c4(b, T, t3, t4, t5, t6, crit):
    tables = {"sign": t3, "sat": t4}
    cut = {sw: [b[sw]["metrics"]["ew_max_mm"] / _ew(t) for t in tt] for sw, tt in tables.items()}
    grow = {sw: [_e(t) / b[sw]["metrics"]["energy_J"] for t in tt] for sw, tt in tables.items()}
    ok = min(cut["sign"] + cut["sat"]) > 5 and max(grow["sign"]) < 3 and all(0.8 <= g <= 1.25 for g in grow["sat"])
    return ok, ("; ".join(f"{sw}: e_wmax cut {', '.join(f'{v:.1f}x' for v in cut[sw])}, E ratio "
                          f"{', '.join(f'{v:.2f}' for v in grow[sw])}" for sw in cut)
                + "; 'about equal' taken as 0.8-1.25")


def _c5(b, T, t3, t4, t5, t6, crit):
    r_ew = [_ew(a) / _ew(s) for a, s in zip(t3, t4)]
    r_e = [_e(a) / _e(s) for a, s in zip(t3, t4)]
    ok = 2.0 <= np.mean(r_ew) <= 4.5 and 4.7 <= np.mean(r_e) <= 10.5
    return ok, (f"e_wmax sign/sat {', '.join(f'{v:.2f}' for v in r_ew)} (mean {np.mean(r_ew):.2f}); "
                f"E sign/sat {', '.join(f'{v:.2f}' for v in r_e)} (mean {np.mean(r_e):.2f}); "
                "'about' taken as within a factor 1.5 of the paper's 3 and 7")


def mixed_against_shared(t3, t4, t5, t6):
    """C6's parts that need no run counts: the best e_wmax of each table, whether mixed tuning does not
    improve it (by more than 10 %), the mean mixed/shared energy ratio with saturation, whether it doubles."""
    best = {name: min(_ew(x) for x in tt) for name, tt in (("t3", t3), ("t4", t4), ("t5", t5), ("t6", t6))}
    no_better = best["t5"] >= 0.9 * best["t3"] and best["t6"] >= 0.9 * best["t4"]
    e_ratio = float(np.mean([_e(m) / _e(s) for m, s in zip(t6, t4)]))
    return best, no_better, e_ratio, 1.5 <= e_ratio <= 3.0


def _c6(b, T, t3, t4, t5, t6, crit):
    if not (all(t5) and all(t6)):
        return None
    # "takes longer" in runs simulated, not seconds: a wall-clock verdict would change with machine load or a
    # resume (every run simulates the same line on the same arm; the tables still list the search times)
    cost = (sum(t["nfev"] for t in t5 + t6), sum(t["nfev"] for t in t3 + t4))
    longer = cost[0] > 1.5 * cost[1]
    best, no_better, e_ratio, doubles = mixed_against_shared(t3, t4, t5, t6)
    return (longer and no_better and doubles,
            f"runs simulated mixed/shared {cost[0]}/{cost[1]} = {cost[0] / cost[1]:.2f} "
            f"({'longer' if longer else 'not 1.5x longer'}; 'much longer' taken as > 1.5x the runs, which unlike "
            f"seconds do not depend on the machine's load); best e_wmax mixed vs shared: sign "
            f"{best['t5']:.4f} vs {best['t3']:.4f} mm, sat {best['t6']:.4f} vs {best['t4']:.4f} mm "
            f"({'no improvement' if no_better else 'mixed improves'}); E mixed/shared with sat {e_ratio:.2f} "
            "('about doubles' taken as 1.5-3)")


def _c7(b, T, t3, t4, t5, t6, crit):
    if not (all(t5) and all(t6)):
        return None
    others = [("non-optimal sign", b["sign"]["metrics"]), ("non-optimal sat", b["sat"]["metrics"])]
    others += [("Table 1", T["T1"]["metrics"]), ("Table 2", T["T2"]["metrics"])] if "T1" in T and "T2" in T else []
    for label, tt in (("Table 3", t3), ("Table 5", t5), ("Table 6", t6)):
        others += [(f"{label} {c}", t["metrics"]) for c, t in zip(crit, tt)]
    best_ew = min(others, key=lambda o: o[1]["ew_max_mm"])
    best_e = min(others, key=lambda o: o[1]["energy_J"])
    worst_ew, worst_e = max(_ew(t) for t in t4), max(_e(t) for t in t4)
    ok = worst_ew <= best_ew[1]["ew_max_mm"] and worst_e <= best_e[1]["energy_J"] * 1.02
    return ok, (f"Table 4 worst e_wmax {worst_ew:.4f} mm vs best elsewhere {best_ew[1]['ew_max_mm']:.4f} mm "
                f"({best_ew[0]}); Table 4 highest E {worst_e:.2f} J vs lowest elsewhere "
                f"{best_e[1]['energy_J']:.2f} J ({best_e[0]}); energy ties within 2 % count as lowest")


CHECKS = {"C1": _c1, "C2": _c2, "C3": _c3, "C4": _c4, "C5": _c5, "C6": _c6, "C7": _c7}
NEEDS_T34 = ("C3", "C4", "C5", "C6", "C7")


def check_claims(results: dict, sat_table: str = "T4", suffix: str = "") -> list[dict]:
    """Each claim C1-C7 with a verdict computed from our numbers and its evidence.

    ``sat_table`` names the tasks that stand for Table 4 (``"T4c"``: the
    no-chattering variant); ``suffix`` marks the claim ids of such a variant.
    Claims whose tables are missing are left out. Runs with a stored band are
    judged on its medians (:func:`judged`).
    """
    results = judged(results)
    b, T = results["baseline"], results["tasks"]
    crit = list(results["config"]["criteria"])
    t3, t4 = [T.get(f"T3-{c}") for c in crit], [T.get(f"{sat_table}-{c}") for c in crit]
    t5, t6 = [T.get(f"T5-{c}") for c in crit], [T.get(f"T6-{c}") for c in crit]
    have_t34 = all(t3) and all(t4)
    out = []
    for cid, check in CHECKS.items():
        if cid in NEEDS_T34 and not have_t34:
            continue
        verdict = check(b, T, t3, t4, t5, t6, crit)
        if verdict is not None:
            out.append({"id": cid + suffix, "claim": CLAIMS[cid], "holds": bool(verdict[0]), "evidence": verdict[1]})
    return out
