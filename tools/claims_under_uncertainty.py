#!/usr/bin/env python
"""The claims C1-C7 (and C3*-C7*) judged on the paper's own numbers and on several full studies.

Each study is a ``results.json`` of ``pinvsc paper`` (e.g. one per calibration of the paper arm, made with
``pinvsc paper --urdf FILE``). A verdict is judged as the report judges it (sign and chattering runs on
their band medians); a verdict that changes when every band is read at its 10 % or 90 % quantile instead is
marked "flips". docs/study.md, "What the paper's own numbers support", is this table.

Run:  .venv/bin/python tools/claims_under_uncertainty.py NAME=path/results.json [NAME=path ...]
"""

from __future__ import annotations

import copy
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pinvsc.io import read_json
from pinvsc.paper.claims import check_claims
from pinvsc.paper.own import claims_on_paper

STARRED = ("C3*", "C4*", "C5*", "C6*", "C7*")


def verdicts(results: dict) -> dict:
    out = {c["id"]: c["holds"] for c in check_claims(results)}
    if all(f"T4c-{c}" in results["tasks"] for c in results["config"]["criteria"]):
        out.update({c["id"]: c["holds"] for c in check_claims(results, sat_table="T4c", suffix="*")
                    if c["id"] in STARRED})
    return out


def at_quantile(results: dict, q: str) -> dict:
    """``results`` with every band's median of e_wmax and E replaced by its quantile ``q`` (p10, p90)."""
    r = copy.deepcopy(results)
    for band in r.get("bands", {}).values():
        for metric in ("ew_max_mm", "energy_J"):
            if metric in band:
                band[metric]["median"] = band[metric][q]
    return r


def headroom(results: dict, gamma: float = 3.837) -> float:
    """gamma_need / gamma: the peak |U| of the non-optimal saturation run over the non-optimal gamma."""
    return results["baseline"]["sat"]["metrics"]["peak_voltage_V"] / gamma


def main(argv: list[str]) -> int:
    if not argv or any("=" not in a for a in argv):
        print(__doc__.split("\n\n")[-1].strip(), file=sys.stderr)
        return 2
    studies = dict(a.split("=", 1) for a in argv)
    own = {c["id"]: c["verdict"] for c in claims_on_paper()}
    cells: dict[str, list[str]] = {}
    for name, path in studies.items():
        r = read_json(Path(path))
        mid, lo, hi = verdicts(r), verdicts(at_quantile(r, "p10")), verdicts(at_quantile(r, "p90"))
        bounds = [k for k, t in r["tasks"].items() if t.get("on_bounds")]
        print(f"{name}: gamma_need/gamma {headroom(r):.3f}, optima on a bound: {bounds or 'none'}")
        for cid, holds in mid.items():
            text = "holds" if holds else "fails"
            if not holds == lo[cid] == hi[cid]:
                text += f" (flips: {'holds' if lo[cid] else 'fails'} at p10, {'holds' if hi[cid] else 'fails'} at p90)"
            cells.setdefault(cid, []).append(text)
    print("\n| claim | paper's own numbers | " + " | ".join(studies) + " |")
    print("|---|---|" + "---|" * len(studies))
    for cid, row in cells.items():
        print(f"| {cid} | {own.get(cid.rstrip('*'), '-')} | " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
