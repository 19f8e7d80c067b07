"""The command line checks its outputs before it works, never overwrites
finished work on its own, and stops its workers on SIGTERM keeping what is
finished."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict

import pytest

from pinvsc.cli.parser import main
from pinvsc.paper.config import StudyConfig

pytestmark = pytest.mark.slow  # the module's runs take seconds each: `pytest -m "not slow"` skips them


def _quick_config() -> dict:
    return json.loads(json.dumps(asdict(StudyConfig.make(True))))


@pytest.mark.parametrize("content, match", [
    ("", "is damaged: not valid JSON"),
    ('{"config": {"quick": true}, "tasks": {"T1-IAE": {"x": [1, ', "is damaged: not valid JSON"),
    ("[1, 2, 3]", "not a pinvsc study's results"),
    ('{"config": 3, "tasks": []}', "not a pinvsc study's results"),
    (b"\xff\xfe\x00garbage", "is damaged"),
])
def test_resume_on_a_damaged_file_is_an_error_and_touches_nothing(tmp_path, capsys, content, match):
    path = tmp_path / "results.json"
    raw = content.encode() if isinstance(content, str) else content
    path.write_bytes(raw)
    for extra in (["--resume"], []):
        assert main(["paper", "--quick", "--out", str(tmp_path), *extra]) == 2
        err = capsys.readouterr().err
        assert match in err and "--force" in err
    assert path.read_bytes() == raw and sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]


def test_resume_with_other_settings_is_an_error_and_touches_nothing(tmp_path, capsys):
    full = json.loads(json.dumps(asdict(StudyConfig.make(False))))
    text = json.dumps({"config": full, "tasks": {"T1-IAE": {"x": [1.0]}, "T1-ISE": {"x": [2.0]}}, "baseline": {}})
    path = tmp_path / "results.json"
    path.write_text(text)
    assert main(["paper", "--quick", "--out", str(tmp_path), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "made with other settings (differing:" in err and "quick" in err and "--force" in err
    # without --resume the finished tasks are not overwritten either
    assert main(["paper", "--quick", "--out", str(tmp_path)]) == 2
    assert "holds 2 finished optimisations" in capsys.readouterr().err
    assert path.read_text() == text


@pytest.mark.parametrize("command", [["simulate"], ["landscape", "--lam", "10", "--gamma", "3"], ["paper", "--quick"]])
def test_an_output_folder_that_is_a_file_is_refused_at_once(tmp_path, capsys, command):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    for out in (blocker, blocker / "sub"):
        t0 = time.perf_counter()
        assert main([*command, "--out", str(out)]) == 2
        assert time.perf_counter() - t0 < 5  # before any simulation
        assert "is a file" in capsys.readouterr().err
    assert blocker.read_text() == "a file"


@pytest.mark.parametrize("command", [["optimize", "--maxiter", "1"], ["animate"]])
def test_an_output_file_that_cannot_be_written_is_refused_before_the_work(tmp_path, capsys, command):
    (tmp_path / "folder").mkdir()
    blocker = tmp_path / "blocker"
    blocker.write_text("a file")
    folder = tmp_path / "folder"
    if command[0] == "optimize":  # --out DIR is a folder for optimize: X.json's tuned X.toml is the folder
        (tmp_path / "folder.toml").mkdir()
        folder = tmp_path / "folder.json"
    for out, match in ((folder, "is a folder"), (blocker / "x.json", "is a file")):
        t0 = time.perf_counter()
        assert main([*command, "--out", str(out)]) == 2
        assert time.perf_counter() - t0 < 5  # the search has not run
        assert match in capsys.readouterr().err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_a_folder_without_permission_is_refused(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert main(["simulate", "--out", str(locked / "sim")]) == 2
    assert "no permission" in capsys.readouterr().err


def test_info_with_a_wrong_tool_frame_is_an_error(capsys):
    assert main(["info", "--tool-frame", "nope"]) == 2
    assert "frame 'nope' does not exist" in capsys.readouterr().err


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is dead
        return f.read().split(")")[-1].split()[0] != "Z"


@pytest.mark.parametrize("sig, code, said", [(signal.SIGTERM, 143, "terminated (SIGTERM)"),
                                             (signal.SIGINT, 130, "interrupted")])
def test_a_stop_signal_stops_the_workers_and_keeps_finished_work(tmp_path, sig, code, said):
    out = tmp_path / "study"
    proc = subprocess.Popen([sys.executable, "-m", "pinvsc.cli", "paper", "--quick", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    tasks = 0
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.5)
        try:
            tasks = len(json.loads((out / "results.json").read_text())["tasks"])
        except (OSError, ValueError, KeyError):
            continue
        if tasks >= 1:
            break
    assert tasks >= 1 and proc.poll() is None, "the study should still be running with a task done"
    workers = _children(proc.pid)
    assert workers, "the study runs its optimisations in worker processes"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert f"{said}; workers stopped" in err and "Traceback" not in err
    time.sleep(1)
    assert [w for w in workers if _alive(w)] == []
    kept = json.loads((out / "results.json").read_text())
    assert kept["interrupted"] is True and len(kept["tasks"]) >= tasks
    assert kept["config"] == _quick_config()
