"""Issue 21, item 1: outputs never land on special files, write-time errors end cleanly, nothing computed is lost.

- an output that is a device, a FIFO or on a kernel file system is refused before any work and stays untouched;
- an OSError while writing (disk full, no permission, read-only, I/O) is an OutputError naming the file, with no
  partial file, and ``optimize --out`` saves its result elsewhere (or prints it);
- a closed pipe on stdout and an ASCII-only stdout end quietly;
- Ctrl-C during ``optimize`` saves the best gains evaluated so far, marked interrupted, and exits 130;
  they go to ``X.interrupted.json`` beside ``X.json``, so that a finished result (``X.json`` and ``X.toml``,
  a pair that agrees) outlives an interrupted run (issue 31).
"""

from __future__ import annotations

import errno
import json
import os
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

import pinvsc.io as pio
from pinvsc.cli.parser import main
from pinvsc.errors import OutputError

ROOT = Path(__file__).parents[1]
FAST = ["--horizon", "0.3"]  # a short run: these tests are about the files, not the arm
ERRNOS = [errno.ENOSPC, errno.EACCES, errno.EPERM, errno.EROFS, errno.EIO]


def _node(st) -> tuple:
    return (st.st_mode, st.st_rdev, st.st_ino)


def _special(tmp_path: Path, kind: str) -> Path:
    path = tmp_path / f"special_{kind}"
    if kind == "fifo":
        os.mkfifo(path)
    else:  # a copy of /dev/null's node (1, 3): what `--out /dev/null` would clobber
        if os.geteuid() != 0:
            pytest.skip("making a character device needs root")
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    return path


def _no_work(monkeypatch):
    """Building the scenario (the first work a command does) fails the test: refusals come before it."""
    def fail(*args, **kwargs):
        raise AssertionError("the command started working before refusing its output")

    monkeypatch.setattr("pinvsc.cli.commands.scenario_from_args", fail)
    monkeypatch.setattr("pinvsc.cli.setup.scenario_from_args", fail)


def _no_simulation(monkeypatch):
    def fail(*args, **kwargs):
        raise AssertionError("the command simulated before refusing its output")

    monkeypatch.setattr("pinvsc.sim.loop.simulate", fail)


@pytest.mark.parametrize("kind, said", [("fifo", "is a FIFO (named pipe)"), ("chr", "is a character device")])
@pytest.mark.parametrize("command", [["optimize", "--maxiter", "1"], ["animate"], ["simulate"], ["landscape"],
                                     ["robustness"], ["pareto"], ["paper", "--quick"],
                                     ["init", "--urdf", "ur5", "--tool-frame", "tool0"]])
def test_a_special_output_is_refused_before_the_work_and_untouched(tmp_path, monkeypatch, capsys, kind, said,
                                                                   command):
    path = _special(tmp_path, kind)
    before = _node(path.stat())
    _no_work(monkeypatch)
    flag = "-o" if command[0] == "init" else "--out"
    assert main([*command, flag, str(path)]) == 2
    err = capsys.readouterr().err
    assert f"pinvsc: error: {flag} {str(path)!r} {said}" in err and "never writes onto or replaces" in err
    assert _node(path.stat()) == before and sorted(tmp_path.iterdir()) == [path]


def test_the_dev_null_wish_is_told_what_to_do_instead(tmp_path, monkeypatch, capsys):
    _no_work(monkeypatch)
    assert main(["optimize", "--out", str(_special(tmp_path, "chr"))]) == 2
    err = capsys.readouterr().err
    assert "leave the option out where it is optional (optimize --out" in err and "--quiet" in err


@pytest.mark.parametrize("kind", ["fifo", "chr"])
@pytest.mark.parametrize("command, name", [(["simulate", "--switch", "sat"], "metrics.json"),
                                           (["simulate"], "figures_sign.png"), (["simulate"], "sign_vs_sat.png"),
                                           (["landscape", "--lam", "10", "--gamma", "3"], "landscape_sat.json"),
                                           (["robustness"], "robustness.png"), (["pareto"], "pareto.json"),
                                           (["paper", "--quick"], "results.json")])
def test_a_special_file_inside_the_output_folder_is_refused_before_any_run(tmp_path, monkeypatch, capsys, kind,
                                                                           command, name):
    special = _special(tmp_path, kind)
    folder = tmp_path / "out"
    folder.mkdir()
    path = folder / name
    special.rename(path)
    before = _node(path.stat())
    _no_simulation(monkeypatch)
    monkeypatch.setattr("pinvsc.paper.study.run_study", lambda *a, **k: pytest.fail("the study ran"))
    assert main([*command, "--out", str(folder)]) == 2
    assert f"--out {str(path)!r} is " in capsys.readouterr().err
    assert _node(path.stat()) == before and [p.name for p in folder.iterdir()] == [name]


@pytest.mark.parametrize("command, out, fs", [(["simulate"], "/sys/kernel/pinvsc-test-out", "sysfs"),
                                              (["optimize"], "/proc/self/pinvsc-test.json", "proc"),
                                              (["animate"], "/sys/pinvsc-test.html", "sysfs")])
def test_an_output_on_a_kernel_file_system_is_refused(monkeypatch, capsys, command, out, fs):
    if not Path(out).parent.is_dir() or not os.path.exists("/proc/self/mounts"):
        pytest.skip(f"no {fs} mounted here")
    _no_work(monkeypatch)
    assert main([*command, "--out", out]) == 2
    assert f"--out {out!r} lies on {fs}" in capsys.readouterr().err
    assert not os.path.exists(out)


def test_the_api_never_replaces_a_fifo_nor_a_file_made_special_during_the_work(tmp_path, monkeypatch):
    fifo = _special(tmp_path, "fifo")
    before = _node(fifo.stat())
    with pytest.raises(OutputError, match="is a FIFO"):
        pio.write_json(fifo, {"a": 1})
    # a FIFO made at the path while the result was computed: the last look before the rename sees it
    late = tmp_path / "late.json"
    real_chmod = os.chmod

    def chmod_then_fifo(path, mode, *a, **k):
        real_chmod(path, mode, *a, **k)
        if not late.exists():
            os.mkfifo(late)

    monkeypatch.setattr(pio.os, "chmod", chmod_then_fifo)
    with pytest.raises(OutputError, match="is a FIFO"):
        pio.write_text(late, "x")
    assert stat.S_ISFIFO(late.stat().st_mode) and _node(fifo.stat()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["late.json", fifo.name]


def test_a_symbolic_link_is_kept_and_its_target_written(tmp_path):
    target = pio.write_text(tmp_path / "target.txt", "old")
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    pio.write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"


def _failing_write(monkeypatch, code: int):
    """The file's write raises ``code`` after half the text reached the disk (a disk filling up)."""
    real = os.fdopen

    class Half:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, text):
            self.f.write(text[: len(text) // 2])
            self.f.flush()
            raise OSError(code, os.strerror(code))

    monkeypatch.setattr(pio.os, "fdopen", lambda fd, *a, **k: Half(real(fd, *a, **k)))


def _failing_rename(monkeypatch, code: int, only=None):
    real = os.replace

    def replace(src, dst):
        if only is None or Path(dst) in only:
            raise OSError(code, os.strerror(code))
        return real(src, dst)

    monkeypatch.setattr(pio.os, "replace", replace)


@pytest.mark.parametrize("code", ERRNOS)
@pytest.mark.parametrize("where", ["write", "rename"])
def test_a_write_time_error_is_an_output_error_and_keeps_the_old_file(tmp_path, monkeypatch, code, where):
    old = pio.write_text(tmp_path / "r.json", "previous result\n")
    (_failing_write if where == "write" else _failing_rename)(monkeypatch, code)
    with pytest.raises(OutputError) as info:
        pio.write_json(old, {"x": np.arange(1000)})
    assert str(old) in str(info.value) and errno.errorcode[code] in str(info.value)
    assert old.read_bytes() == b"previous result\n" and [p.name for p in tmp_path.iterdir()] == ["r.json"]


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS])
def test_a_figure_that_cannot_be_saved_leaves_no_partial_file(tmp_path, monkeypatch, code):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _failing_rename(monkeypatch, code)
    with pytest.raises(OutputError, match=errno.errorcode[code]):
        pio.save_figure(plt.figure(), tmp_path / "f.png")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("code", ERRNOS)
def test_simulate_with_a_write_error_exits_cleanly_with_no_partial_file(tmp_path, monkeypatch, capsys, code):
    _failing_write(monkeypatch, code)
    out = tmp_path / "sim"
    assert main(["simulate", "--switch", "sat", *FAST, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"pinvsc: error: writing {str(out / 'metrics.json')!r} failed" in err and errno.errorcode[code] in err
    assert sorted(p.name for p in out.iterdir()) == ["figures_sat.png"]  # written before, whole; no .tmp left


def _optimize(out: Path) -> list[str]:
    return ["optimize", "--maxiter", "2", "--quiet", *FAST, "--out", str(out)]


def _check_saved(result: dict) -> None:
    assert set(result["x_names"]) == {"lam", "gamma"} and result["controller"]["type"] == "VSC"
    assert result["nfev"] >= 3 and "metrics" in result


def test_optimize_out_with_a_write_error_saves_the_result_in_the_temporary_folder(tmp_path, monkeypatch, capsys):
    rescue = tmp_path / "tmp"
    rescue.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(rescue))
    out = tmp_path / "res" / "x.json"
    _failing_rename(monkeypatch, errno.ENOSPC, only={out})
    assert main(_optimize(out)) == 2
    err = capsys.readouterr().err
    assert f"writing {str(out)!r} failed: No space left on device (ENOSPC)" in err and "Traceback" not in err
    saved = {p.suffix: p for p in rescue.iterdir()}
    assert sorted(saved) == [".json", ".toml"] and all(str(p) in err for p in saved.values())
    _check_saved(json.loads(saved[".json"].read_text()))
    assert "[controller]" in saved[".toml"].read_text()
    assert sorted(p.name for p in out.parent.iterdir()) == []


def test_optimize_out_prints_the_result_in_full_when_no_file_can_be_written(tmp_path, monkeypatch, capsys):
    out = tmp_path / "x.json"
    _failing_rename(monkeypatch, errno.EIO, only={out, out.with_suffix(".toml")})
    real = tempfile.mkstemp

    def mkstemp(*args, **kwargs):  # the temporary folder is full too
        if kwargs.get("dir") is None:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(*args, **kwargs)

    monkeypatch.setattr(pio.tempfile, "mkstemp", mkstemp)
    assert main(_optimize(out)) == 2
    captured = capsys.readouterr()
    assert "x.json printed above in full" in captured.err and "x.toml printed above in full" in captured.err
    text = captured.out
    start = text.index("\n{\n") + 1
    result, end = json.JSONDecoder().raw_decode(text[start:])
    _check_saved(result)
    assert "[controller]" in text[start + end:]
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def full_tmpfs(tmp_path):
    """A 16 kB tmpfs, filled (root and a working mount only)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    mnt = tmp_path / "full"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("mount -t tmpfs does not work here")
    try:
        with open(mnt / "fill", "wb") as f:
            try:
                f.write(b"\0" * 65536)
            except OSError:
                pass
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_optimize_onto_a_full_disk_exits_cleanly_and_keeps_the_result(full_tmpfs, tmp_path, monkeypatch, capsys):
    rescue = tmp_path / "tmp"
    rescue.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(rescue))
    fill = (full_tmpfs / "fill").read_bytes()
    assert main(_optimize(full_tmpfs / "x.json")) == 2
    err = capsys.readouterr().err
    assert "No space left on device (ENOSPC)" in err and "the computed result is not lost" in err
    _check_saved(json.loads(next(rescue.glob("*.json")).read_text()))
    assert [p.name for p in full_tmpfs.iterdir()] == ["fill"] and (full_tmpfs / "fill").read_bytes() == fill


def test_simulate_onto_a_full_disk_exits_cleanly(full_tmpfs, capsys):
    assert main(["simulate", "--switch", "sat", *FAST, "--out", str(full_tmpfs / "sim")]) == 2
    err = capsys.readouterr().err
    assert "pinvsc: error: writing" in err and "ENOSPC" in err
    left = [p for p in (full_tmpfs / "sim").iterdir() if p.name.startswith(".")]
    assert left == []  # no temporary file stays behind


def _cli(*args, env=None, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.Popen([sys.executable, "-m", "pinvsc.cli", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, **kwargs)


def test_a_reader_that_leaves_at_once_ends_the_command_quietly():
    proc = _cli("info")  # buffered output, written at the end onto a pipe nobody reads
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) in (0, 141), err
    assert "Traceback" not in err and "Exception ignored" not in err and "BrokenPipe" not in err


def test_simulate_into_head_dash_1_exits_quietly(tmp_path):
    proc = _cli("simulate", *FAST, "--out", str(tmp_path / "sim"), env={"PYTHONUNBUFFERED": "1"})
    first = proc.stdout.readline().decode()  # what `head -1` reads, then it leaves
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert first.lstrip().startswith("sat:")
    assert proc.wait(timeout=120) in (0, 141), err
    assert "Traceback" not in err and "Exception ignored" not in err


def test_an_ascii_stdout_prints_a_non_ascii_path(tmp_path):
    out = tmp_path / "résultats"
    proc = _cli("simulate", "--switch", "sat", *FAST, "--out", str(out), env={"PYTHONIOENCODING": "ascii"})
    stdout, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()
    assert b"r\\xe9sultats" in stdout and (out / "metrics.json").is_file()


class _Interrupt:
    """Objective.__call__ that raises KeyboardInterrupt on its ``at``-th call, recording what it scored."""

    def __init__(self, monkeypatch, at: int):
        from pinvsc.tuning.objective import Objective

        real, self.calls, self.scored = Objective.__call__, 0, []

        def call(obj, X):
            self.calls += 1
            if self.calls == at:
                raise KeyboardInterrupt
            out = real(obj, X)
            self.scored += list(zip(np.atleast_2d(X).tolist(), out.tolist()))
            return out

        monkeypatch.setattr(Objective, "__call__", call)

    def best(self):
        return min(self.scored, key=lambda p: p[1])[0]


def _check_interrupted(result: dict, hook: _Interrupt, err: str) -> None:
    assert result["interrupted"] is True and result["x_names"] == ["lam", "gamma"]
    assert result["x"] == pytest.approx(hook.best(), rel=1e-12)
    assert result["nfev"] == len(hook.scored) + 1  # and the start's run
    assert result["controller"]["lam"] == pytest.approx([hook.best()[0]] * 3, rel=1e-12)
    lines = [line for line in err.splitlines() if line.startswith("pinvsc: optimize interrupted")]
    assert len(lines) == 1 and f"after {result['nfev']} runs" in lines[0] and "Traceback" not in err


def test_ctrl_c_in_optimize_saves_the_best_so_far_beside_out(tmp_path, monkeypatch, capsys):
    hook = _Interrupt(monkeypatch, at=6)
    out = tmp_path / "x.json"
    assert main(["optimize", "--maxiter", "50", "--quiet", *FAST, "--out", str(out)]) == 130
    saved = tmp_path / "x.interrupted.json"
    result = json.loads(saved.read_text())
    err = capsys.readouterr().err
    _check_interrupted(result, hook, err)
    assert f"saved to {saved}" in err
    assert not out.exists() and not out.with_suffix(".toml").exists()  # no result, no tuned scenario: unfinished
    from pinvsc.cli.setup import controller_from_file

    assert controller_from_file(str(saved))[1].lam == pytest.approx([hook.best()[0]] * 3)


def test_a_finished_result_outlives_an_interrupted_run(tmp_path, monkeypatch, capsys):
    """optimize --out fin.json finishes; a second run to the same name is stopped: fin.json (metrics,
    checks) and fin.toml stay as they were, and agree; the best-so-far goes to fin.interrupted.json."""
    import tomllib

    out = tmp_path / "fin.json"
    argv = ["optimize", "--maxiter", "4", "--quiet", *FAST, "--set", "optimize.basin_check=0", "--out", str(out)]
    assert main(argv) in (0, 3)
    capsys.readouterr()
    finished, tuned = out.read_bytes(), out.with_suffix(".toml").read_bytes()
    assert "metrics" in json.loads(finished) and "interrupted" not in json.loads(finished)
    hook = _Interrupt(monkeypatch, at=3)
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert out.read_bytes() == finished and out.with_suffix(".toml").read_bytes() == tuned  # untouched
    best = json.loads((tmp_path / "fin.interrupted.json").read_text())
    assert best["interrupted"] is True and best["x"] == pytest.approx(hook.best(), rel=1e-12)
    assert "kept as they were" in err and str(out) in err
    # the pair agrees: the tuned scenario's controller is the finished result's
    pair = tomllib.loads(tuned.decode())["controller"]
    assert pair["lam"] == pytest.approx(json.loads(finished)["controller"]["lam"], rel=1e-12)


def test_ctrl_c_in_optimize_without_out_prints_the_best_so_far(monkeypatch, capsys):
    hook = _Interrupt(monkeypatch, at=4)
    assert main(["optimize", "--maxiter", "50", "--quiet", *FAST]) == 130
    captured = capsys.readouterr()
    _check_interrupted(json.loads(captured.out), hook, captured.err)


@pytest.mark.parametrize("sig, code, said", [(signal.SIGINT, 130, "Ctrl-C"), (signal.SIGTERM, 143, "SIGTERM")])
def test_a_stop_signal_during_optimize_saves_the_best_so_far(tmp_path, sig, code, said):
    out = tmp_path / "x.json"
    proc = _cli("optimize", "--maxiter", "5000", *FAST, "--out", str(out))  # the log's line says when it runs
    seen, deadline = b"", time.monotonic() + 240
    while b"stage 1/1: started" not in seen and time.monotonic() < deadline:
        chunk = proc.stderr.read1(4096)
        if not chunk:
            break
        seen += chunk
    assert b"stage 1/1: started" in seen, seen.decode(errors="replace")
    time.sleep(0.5)  # well into the search
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    err = err.decode()
    assert proc.returncode == code, err
    result = json.loads((tmp_path / "x.interrupted.json").read_text())
    assert result["interrupted"] is True and result["nfev"] >= 2 and "Traceback" not in err and not out.exists()
    assert f"pinvsc: optimize interrupted ({said}) after {result['nfev']} runs" in err


_EXEC_INTERRUPT = """
import sys
from pinvsc.tuning.objective import Objective
real, calls = Objective.__call__, []

def call(obj, X):
    calls.append(1)
    if len(calls) == 4:  # as when Ctrl-C lands in a lazy import's dataclass, made by exec of a string
        exec("raise KeyboardInterrupt")
    return real(obj, X)

Objective.__call__ = call
from pinvsc.cli.parser import main
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_inside_an_exec_of_a_string_still_ends_with_130(tmp_path):
    """CPython marks an interrupt escaping exec("...") as unhandled and, unless the mark is cleared,
    ends the process by SIGINT (-2) after the CLI saved its result and returned 130. Run with ``-m``,
    as ``python -m pinvsc.cli``: the path where CPython checks the mark at exit."""
    out = tmp_path / "x.json"
    (tmp_path / "exec_interrupt_driver.py").write_text(_EXEC_INTERRUPT)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(tmp_path)])}
    proc = subprocess.run([sys.executable, "-m", "exec_interrupt_driver", "optimize", "--maxiter", "50",
                           "--quiet", *FAST, "--out", str(out)], env=env, capture_output=True, timeout=240)
    err = proc.stderr.decode()
    assert proc.returncode == 130, err
    assert json.loads((tmp_path / "x.interrupted.json").read_text())["interrupted"] is True and "Traceback" not in err


def test_ctrl_c_in_a_later_stage_keeps_the_finished_stages_optima(tmp_path, monkeypatch, capsys):
    """joint-per-loop, stopped in loop 2's search: loop 1 at its optimum, loop 2 at its best so far,
    loop 3 at the start values."""
    from pinvsc.tuning.objective import Objective

    real, scored = Objective.__call__, {}

    def call(obj, X):
        loop = obj.stage.loops[0]
        if loop == 1 and len(scored.get(1, [])) == 3:
            raise KeyboardInterrupt
        out = real(obj, X)
        scored.setdefault(loop, []).extend(zip(np.atleast_2d(X).tolist(), out.tolist()))
        return out

    monkeypatch.setattr(Objective, "__call__", call)
    out = tmp_path / "x.json"
    argv = ["optimize", "--layout", "joint-per-loop", "--space", "joint", "--maxiter", "8", "--quiet", *FAST]
    assert main([*argv, "--out", str(out)]) == 130
    capsys.readouterr()
    result = json.loads((tmp_path / "x.interrupted.json").read_text())
    best = {loop: min(points, key=lambda p: p[1])[0] for loop, points in scored.items()}
    assert result["stages_done"] == 1 and result["stages"] == 3
    assert result["x"] == pytest.approx([*best[0], *best[1], 13.74, 3.837], rel=1e-12)
    assert result["nfev"] > len(scored[0]) + len(scored[1])  # the stage's start runs and loop 1's basin scan
