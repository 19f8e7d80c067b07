"""The paper study in quick mode: a complete report whose verdicts are computed."""

import copy
import json

import pytest

from pinvsc.cli.parser import main
from pinvsc.io import read_json
from pinvsc.paper.claims import check_claims


@pytest.fixture(scope="module")
def quick_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["paper", "--quick", "--out", str(out)]) == 0
    return out


def test_quick_report_is_complete(quick_study):
    report = (quick_study / "report.md").read_text()
    for heading in ("## Claims", "## Non-optimal gains", "## Table 1", "## Table 2", "## Table 3",
                    "## Table 4", "## Table 5", "## Table 6", "## Figures", "## Versions"):
        assert heading in report, heading
    for cid in ("C1", "C2", "C3", "C4", "C5", "C6", "C7", "C4*", "C7*"):
        assert f"**{cid}**" in report
    assert "no-chattering constraint" in report
    for section in ("## Where the tool-space optimum sits", "how the tool-space optima move",
                    "super-twisting against sign and saturation", "## Robustness (beyond the paper)",
                    "## Error against energy (beyond the paper)"):
        assert section in report, section
    assert "×)" in report  # the ours/paper ratios
    for png in ("landscape_T3_sign.png", "landscape_T4_sat.png", "robustness.png", "pareto_sat.png"):
        assert (quick_study / png).stat().st_size > 10_000
    assert "Quick mode" in report
    for png in ("baseline_sign_vs_sat.png", "convergence.png", "fig3-5_nonoptimal_sat.png"):
        assert (quick_study / png).stat().st_size > 10_000
    assert not list(quick_study.glob(".*.tmp")), "temporary files left behind"


def test_results_json_holds_everything(quick_study):
    results = read_json(quick_study / "results.json")
    # Tables 1-6, Table 4 without chattering, the sensitivity (5 variants x sign, sat), super-twisting, PD
    assert len(results["tasks"]) == 2 + 8 + 4 + 8 + 10 + 1 + 1
    assert set(results["landscapes"]) == {"T3", "T4"}
    # robustness: the four controllers at their optima, per payload level, on the same drawn plants
    rob = results["robustness"]
    assert set(rob) == {"0", "1"}
    assert set(rob["1"]["summary"]) == {"PD", "sign", "sat", "super-twisting"}
    assert rob["0"]["samples"][0]["payload_kg"] == 0.0 and rob["1"]["samples"][0]["payload_kg"] == 0.62
    front = results["pareto"]
    assert front["front"] and {"non-optimal", "ITAE optimum"} <= set(front["marks"])
    assert results["tasks"]["STA-ITAE"]["controller"]["type"] == "SuperTwisting"
    for t in results["tasks"].values():  # every optimum says whether it sits on a bound
        assert isinstance(t["on_bounds"], list)
    assert results["config"]["quick"] is True and results["config"]["seed"] == 0
    assert results["versions"]["pin"] and results["versions"]["numpy"]
    assert {c["id"] for c in results["claims"]} == {f"C{i}" for i in range(1, 8)}
    assert all(isinstance(c["holds"], bool) for c in results["claims"])
    t = results["tasks"]["T4-ITAE"]
    assert t["metrics"]["ew_max_mm"] > 0 and len(t["x"]) == 2 and t["history"]
    # the C3 part of the study: every tool-space optimum meets the demand
    for table in ("T3", "T4"):
        for c in ("IAE", "ISE", "ITAE", "ITSE"):
            assert results["tasks"][f"{table}-{c}"]["metrics"]["ew_max_mm"] <= 0.5


def test_verdicts_are_computed_from_the_numbers(quick_study):
    results = read_json(quick_study / "results.json")
    base = {c["id"]: c["holds"] for c in check_claims(results)}
    assert base == {c["id"]: c["holds"] for c in results["claims"]}
    worse = copy.deepcopy(results)
    worse["baseline"]["sat"]["metrics"]["ew_max_mm"] = 0.9  # sat no longer meets 0.5 mm
    assert {c["id"]: c["holds"] for c in check_claims(worse)}["C1"] is False
    better = copy.deepcopy(results)
    for c in ("IAE", "ISE", "ITAE", "ITSE"):
        better["tasks"][f"T3-{c}"]["metrics"]["ew_max_mm"] = 9.0
    assert {c["id"]: c["holds"] for c in check_claims(better)}["C3"] is False


def test_resume_skips_done_work(quick_study, capsys):
    before = json.loads((quick_study / "results.json").read_text())
    assert main(["paper", "--quick", "--out", str(quick_study), "--resume"]) == 0
    out = capsys.readouterr().out
    assert "resuming: 34 optimisations" in out
    assert "phase 1" not in out
    after = json.loads((quick_study / "results.json").read_text())
    assert after["tasks"] == before["tasks"]
