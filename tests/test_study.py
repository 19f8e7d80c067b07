"""The paper study in quick mode: a complete report whose verdicts are computed."""

import copy
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from pinvsc.cli.parser import main
from pinvsc.io import read_json
from pinvsc.paper.bands import band_targets
from pinvsc.paper.claims import check_claims
from pinvsc.paper.lock import LOCK_NAME
from pinvsc.paper.stored import baseline_problem, section_problem, task_problem

pytestmark = pytest.mark.slow  # the module's runs take seconds each: `pytest -m "not slow"` skips them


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
    better.pop("bands")  # judged on the single numbers then (tests/test_bands.py: on the bands' medians)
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


# --- resume does not trust results.json (issue 21, item 3) ---------------------------------------



def _kind(results: dict, tid: str) -> dict:
    """What the study expects of task ``tid`` (as pinvsc.paper.study builds it from its task)."""
    t = results["tasks"][tid]
    gains = None
    if tid.startswith(("T5", "T6")):
        gains = {2: tuple(results["tasks"]["T1" if tid.startswith("T5") else "T2"]["x"][4:6])}
    return {"layout": t["layout"], "criterion": t["criterion"], "tune": t["tune"], "loops": 3, "joint_gains": gains,
            "controller": {k: t["settings"]["controller0"].get(k) for k in ("type", "class", "switch")
                           if k in t["settings"]["controller0"]}}


NAN = float("nan")
# (task, damage, words the reason must contain): each a way results.json can be wrong
DAMAGE = [
    ("T4-IAE", lambda t: t.update(x=t["x"][:1]), "x has 1 value, 2 expected"),
    ("T4-IAE", lambda t: t.update(x=t["x"] + [1.0]), "x has 3 values"),
    ("T4-IAE", lambda t: t.update(x=["a", 1.0]), "x holds 'a'"),
    ("T4-IAE", lambda t: t.update(x="abc"), "x is str"),
    ("T4-IAE", lambda t: t.update(x=[NAN, 1.0]), "x holds nan"),
    ("T4-IAE", lambda t: t.update(x=[float("inf"), 1.0]), "x holds inf"),
    ("T4-IAE", lambda t: t.update(x=[True, 1.0]), "x holds True"),
    ("T4-IAE", lambda t: t.pop("x"), "x is missing"),
    ("T4-IAE", lambda t: t.update(fun="abc"), "fun is 'abc'"),
    ("T4-IAE", lambda t: t.update(fun=NAN), "fun is nan"),
    ("T4-IAE", lambda t: t.pop("metrics"), "metrics is missing"),
    ("T4-IAE", lambda t: t["metrics"].pop("ew_max_mm"), "metrics lacks ew_max_mm"),
    ("T4-IAE", lambda t: t["metrics"].update(energy_J="18.9"), "metrics['energy_J'] is '18.9'"),
    ("T4-IAE", lambda t: t["metrics"].update(ITAE=NAN), "metrics['ITAE'] is nan"),
    ("T4-IAE", lambda t: t.update(nfev=-1), "nfev is -1"),
    ("T4-IAE", lambda t: t.update(nfev="19"), "nfev is '19'"),
    ("T4-IAE", lambda t: t.update(x_names=["lam"]), "x_names"),
    ("T4-IAE", lambda t: t.update(criterion="ISE"), "criterion is 'ISE', this task's is 'IAE'"),
    ("T4-IAE", lambda t: t.update(wall_time_s="fast"), "wall_time_s"),
    ("T4-IAE", lambda t: t.update(on_bounds=3), "on_bounds"),
    ("T4-IAE", lambda t: t.update(history="x"), "history"),
    ("T4-IAE", lambda t: t.update(basin={"better_elsewhere": "no"}), "basin"),
    ("T4-IAE", lambda t: t.pop("controller"), "controller is missing"),
    ("T4-IAE", lambda t: t["controller"].update({"class": "os:system"}), "controller['class'] is 'os:system'"),
    ("T4-IAE", lambda t: t["controller"].update(switch="sign"), "controller['switch'] is 'sign', this task's is 'sat'"),
    ("T4-IAE", lambda t: t["controller"].update(k_sigma="abc"), "controller does not rebuild"),
    ("T4-IAE", lambda t: t.update(x=[v * 2 for v in t["x"]]), "disagrees with x"),
    ("T4-IAE", lambda t: t.update(stages=None), "stages"),
    ("T1", lambda t: t.update(stages=t["stages"][:2]), "stages has 2 searches, 3 expected"),
    ("T1", lambda t: t["stages"][1].update(fun="abc"), "stages[1].fun is 'abc'"),
    ("T1", lambda t: t.update(x=t["x"][:4]), "x has 4 values, 6 expected"),
    ("T5-IAE", lambda t: (t["x"].__setitem__(4, 99.0), t["controller"]["lam"].__setitem__(2, 99.0)),
     "loop 3's gains"),
]


def test_every_sound_stored_task_passes_the_check(quick_study):
    results = read_json(quick_study / "results.json")
    assert {tid: task_problem(t, _kind(results, tid)) for tid, t in results["tasks"].items()} == \
        {tid: None for tid in results["tasks"]}
    assert baseline_problem(results["baseline"]) is None
    assert {k: section_problem(k, results[k]) for k in ("landscapes", "robustness", "pareto", "bands")} == \
        dict.fromkeys(("landscapes", "robustness", "pareto", "bands"))
    # a band for every sign run and every chattering one, of the quick mode's size
    assert set(results["bands"]) == set(band_targets(results)) and "baseline/sign" in results["bands"]
    assert {b["n"] for b in results["bands"].values()} == {results["config"]["band_samples"]}


@pytest.mark.parametrize("tid, damage, words", DAMAGE, ids=[f"{d[0]}:{d[2]}" for d in DAMAGE])
def test_a_damaged_stored_task_is_found_and_named(quick_study, tid, damage, words):
    results = read_json(quick_study / "results.json")
    kind = _kind(results, tid)
    damage(results["tasks"][tid])
    problem = task_problem(results["tasks"][tid], kind)
    assert problem is not None and words in problem, problem


def test_a_task_that_is_no_dictionary_and_damaged_sections_are_found(quick_study):
    results = read_json(quick_study / "results.json")
    assert "not a dictionary" in task_problem([1, 2], _kind(results, "T4-IAE"))
    results["baseline"]["sat"]["metrics"]["energy_J"] = "a lot"
    assert "sat.metrics['energy_J']" in baseline_problem(results["baseline"])
    assert "cannot read it" in section_problem("pareto", {**results["pareto"], "points": "x"})
    assert "cannot read it" in section_problem("robustness", {"0": {"summary": 3}})
    assert section_problem("landscapes", {"T3": results["landscapes"]["T3"]}) is not None


def _numbers(results: dict) -> dict:
    """The study's results without what depends on the clock (wall times, start date, versions)."""
    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items()
                    if k not in ("wall_time_s", "wall_time_before_s", "started", "versions", "wall_time",
                                 "timings")}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return "nan" if isinstance(v, float) and math.isnan(v) else v
    return strip(results)


def test_resume_recomputes_damaged_tasks_and_renders_none_of_it(quick_study, tmp_path, capsys):
    """One resume over a file damaged in many ways (cheap tasks: the sensitivity table's 4-run searches):
    each damaged part is named and recomputed, and the numbers are those of the undamaged run."""
    good = read_json(quick_study / "results.json")
    bad = copy.deepcopy(good)
    T = bad["tasks"]
    T["S-T4-T_s / 2"]["x"] = ["a", 1.0]
    T["S-T3-T_s / 2"]["fun"] = "abc"
    del T["S-T4-T_s x 2"]["metrics"]
    T["S-T3-T_s x 2"]["x"] = T["S-T3-T_s x 2"]["x"][:1]
    T["S-T4-tau_e / 2"]["metrics"]["ew_max_mm"] = NAN
    T["not-a-task"] = {"x": [1.0]}
    bad["baseline"]["sign"]["metrics"]["energy_J"] = "abc"
    bad["pareto"]["points"] = "abc"
    (tmp_path / "results.json").write_text(json.dumps(bad))
    (tmp_path / LOCK_NAME).write_text("999999999\n")  # left by a run that was killed
    assert main(["paper", "--quick", "--out", str(tmp_path), "--resume"]) == 0
    out = capsys.readouterr().out
    for tid, why in (("S-T4-T_s / 2", "x holds 'a'"), ("S-T3-T_s / 2", "fun is 'abc'"),
                     ("S-T4-T_s x 2", "metrics is missing"), ("S-T3-T_s x 2", "x has 1 value, 2 expected"),
                     ("S-T4-tau_e / 2", "metrics['ew_max_mm'] is nan")):
        assert f"warning: results.json: task {tid!r} is damaged ({why}" in out, tid
    assert "task 'not-a-task' is not one of this study's; dropped" in out
    assert "the baseline is damaged (sign.metrics['energy_J'] is 'abc'" in out
    assert "pareto is damaged" in out and "taking over the lock of pid 999999999" in out
    assert "phase 1: 5 optimisations" in out and "phase 2" not in out
    again = read_json(tmp_path / "results.json")
    assert _numbers(again) == _numbers(good)
    assert "abc" not in (tmp_path / "report.md").read_text()
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_second_run_into_a_busy_folder_is_refused_and_changes_nothing(quick_study, tmp_path, capsys):
    shutil.copy(quick_study / "results.json", tmp_path / "results.json")
    before = (tmp_path / "results.json").read_bytes()
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / LOCK_NAME).write_text(f"{other.pid}\n")
        for extra in (["--resume"], ["--force"], []):
            assert main(["paper", "--quick", "--out", str(tmp_path), *extra]) == 2
            err = capsys.readouterr().err
            assert f"{str(tmp_path)!r} is in use by another 'pinvsc paper' run (pid {other.pid}" in err, err
        assert (tmp_path / "results.json").read_bytes() == before
        assert (tmp_path / LOCK_NAME).read_text() == f"{other.pid}\n"
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted([LOCK_NAME, "results.json"])
    finally:
        other.kill()
        other.wait()


def test_a_pool_worker_ends_when_its_parent_is_killed(tmp_path):
    """The worker set-up of optimize_many's pool, in a parent that is then SIGKILLed."""
    script = tmp_path / "parent.py"
    script.write_text(
        "import concurrent.futures as cf, multiprocessing as mp, os, time\n"
        "from pinvsc.tuning.parallel import _worker_init\n"
        "if __name__ == '__main__':\n"
        "    ex = cf.ProcessPoolExecutor(1, mp_context=mp.get_context('spawn'), initializer=_worker_init,\n"
        "                                initargs=(os.getpid(),))\n"
        "    print(ex.submit(os.getpid).result(), flush=True)\n"
        "    ex.submit(time.sleep, 120)\n"
        "    time.sleep(120)\n")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    worker = int(proc.stdout.readline())
    assert _running(worker)
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 10
    while _running(worker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _running(worker), "the worker outlived its killed parent"


def _running(pid: int) -> bool:
    """A live process (not a zombie)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _group(pgid: int) -> list[int]:
    """The live processes of process group ``pgid``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[-1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                found.append(int(entry))
    return found


def test_sigkill_of_the_study_leaves_no_process_and_resume_gives_the_same_numbers(quick_study, tmp_path, capsys):
    """SIGKILL of `pinvsc paper --quick` mid-phase (started from a file with some tasks left to do, to keep
    the test short): no process of its group is left after 10 s, and --resume ends with identical numbers."""
    good = read_json(quick_study / "results.json")
    part = {k: v for k, v in good.items() if k in ("config", "versions", "baseline", "started")}
    left = ("T4-ITAE", "T4-ITSE", "STA-ITAE", "PD-ITAE", "T3-ITAE", "T3-ITSE")
    part["tasks"] = {k: v for k, v in good["tasks"].items() if k not in left}
    (tmp_path / "results.json").write_text(json.dumps(part))
    proc = subprocess.Popen([sys.executable, "-m", "pinvsc.cli", "paper", "--quick", "--out", str(tmp_path),
                             "--resume", "--workers", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        try:
            if len(json.loads((tmp_path / "results.json").read_text())["tasks"]) > len(part["tasks"]):
                break
        except (OSError, ValueError, KeyError):
            continue
    assert proc.poll() is None, "the study should still be running with a task done"
    assert len(_group(proc.pid)) > 1, "its workers run in processes of its group"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 10
    while _group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _group(proc.pid) == [], "processes of the killed study are left after 10 s"
    assert (tmp_path / LOCK_NAME).exists()  # a killed run cannot remove its lock: the resume takes it over
    assert main(["paper", "--quick", "--out", str(tmp_path), "--resume"]) == 0
    assert "taking over the lock of pid" in capsys.readouterr().out
    assert _numbers(read_json(tmp_path / "results.json")) == _numbers(good)
