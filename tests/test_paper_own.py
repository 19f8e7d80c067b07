"""The claims judged on the paper's own numbers (pinvsc.paper.own): what its tables support by themselves."""

from __future__ import annotations

import copy

from pinvsc.paper import data as P
from pinvsc.paper import own
from pinvsc.paper.report import _claims_table


def _verdicts():
    return {c["id"]: c["verdict"] for c in own.claims_on_paper()}


def test_the_paper_numbers_verdicts():
    v = _verdicts()
    assert set(v) == {f"C{i}" for i in range(1, 8)}
    # C4: from the implied 0.0965 mm to Table 4's 0.027 mm is 3.6x, not "more than 5 times"
    assert v["C4"] == "does not hold"
    assert v["C1"] == v["C3"] == v["C5"] == "holds"
    assert v["C6"] == "undecided"  # no run counts in the paper's tables
    c4 = next(c for c in own.claims_on_paper() if c["id"] == "C4")
    assert "3.6x" in c4["evidence"]


def test_a_changed_table_changes_the_verdict(monkeypatch):
    t4 = copy.deepcopy(P.TABLE4)
    for c in t4:
        t4[c]["energy_J"] *= 3  # saturation would then draw as much as sign: C5's energy ratio fails
    monkeypatch.setattr(P, "TABLE4", t4)
    assert _verdicts()["C5"] == "does not hold"


def test_the_claims_table_shows_both_verdicts():
    ours = [{"id": "C4", "claim": "x", "holds": True, "evidence": "e"},
            {"id": "C4*", "claim": "x", "holds": False, "evidence": "e"}]
    text = _claims_table(ours)
    assert "on the paper's own numbers" in text
    rows = text.splitlines()[2:]
    assert "| holds | does not hold |" in rows[0] and "| **does not hold** | does not hold |" in rows[1]


def test_the_uncertainty_tool_tabulates_the_committed_studies():
    """tools/claims_under_uncertainty.py over the committed study and its variants (docs/study.md's table)."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    repro = root / "docs" / "paper-reproduction"
    args = [f"cal3={repro / 'results.json'}"] + [f"{v}={repro / 'variants' / v / 'results.json'}"
                                                for v in ("cal2", "headroom")]
    run = subprocess.run([sys.executable, str(root / "tools" / "claims_under_uncertainty.py"), *args],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in run.stdout.splitlines() if line.startswith("| C")}
    assert rows["C1"] == ["holds", "holds", "holds", "holds"]
    assert rows["C4"][0] == "does not hold" and len(rows) == 12
    assert "gamma_need/gamma" in run.stdout
