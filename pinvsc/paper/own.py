"""The claims C1-C7 judged on the paper's own numbers (Tables 1-6 and the non-optimal run), with the same
thresholds as ours: what the paper's tables support by themselves (docs/study.md).

The paper prints no all-loops run for Tables 1-2 (its columns tune one loop each), so its columns 1-2
stand in for it (the worst e_wmax and the highest E of the two); it prints no run counts, so the part of
C6 that rests on them ("takes much longer") cannot be decided from its tables.
"""

from __future__ import annotations

from pinvsc.paper import data as P
from pinvsc.paper.claims import check_claims, mixed_against_shared
from pinvsc.sim.integrals import PAPER_CRITERIA


def _run(ew: float, energy: float) -> dict:
    return {"metrics": {"ew_max_mm": ew, "energy_J": energy, "chattering_hz": 0.0, "chattering_max_hz": 0.0},
            "nfev": 1}


def paper_results() -> dict:
    """The paper's numbers in the shape of a study's results (``check_claims`` reads them)."""
    nonopt = P.NONOPTIMAL
    tasks = {}
    for tid, table in (("T1", P.TABLE1), ("T2", P.TABLE2)):
        stages = [_run(ew, e) for ew, e in zip(table["ew_max_mm"], table["energy_J"])]
        tasks[tid] = {**_run(max(table["ew_max_mm"][:2]), max(table["energy_J"][:2])), "stages": stages}
    for tid, table in (("T3", P.TABLE3), ("T4", P.TABLE4), ("T5", P.TABLE5), ("T6", P.TABLE6)):
        for c in PAPER_CRITERIA:
            tasks[f"{tid}-{c}"] = _run(table[c]["ew_max_mm"], table[c]["energy_J"])
    return {"config": {"criteria": list(PAPER_CRITERIA)},
            "baseline": {sw: _run(nonopt[sw]["ew_max_mm"], nonopt[sw]["energy_J"]) for sw in ("sat", "sign")},
            "tasks": tasks}


def _c6_on_paper(results: dict) -> tuple[str, str]:
    T, crit = results["tasks"], PAPER_CRITERIA
    best, no_better, ratio, doubles = mixed_against_shared(*([T[f"{t}-{c}"] for c in crit] for t in ("T3", "T4", "T5", "T6")))
    evidence = (f"no run counts or times in the tables ('much longer' cannot be decided); best e_wmax mixed vs "
                f"shared: sign {best['t5']:.4f} vs {best['t3']:.4f} mm, sat {best['t6']:.4f} vs {best['t4']:.4f} mm; "
                f"E mixed/shared with sat {ratio:.2f}")
    return ("undecided" if no_better and doubles else "does not hold"), evidence


def claims_on_paper() -> list[dict]:
    """Each claim with its verdict on the paper's own numbers: ``"holds"``, ``"does not hold"`` or
    ``"undecided"`` (C6's run counts), and the evidence."""
    out, results = [], paper_results()
    for c in check_claims(results):
        verdict, evidence = ("holds" if c["holds"] else "does not hold"), c["evidence"]
        if c["id"] == "C6":
            verdict, evidence = _c6_on_paper(results)
        out.append({"id": c["id"], "verdict": verdict, "evidence": evidence})
    return out
