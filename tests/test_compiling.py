"""The first run says once that it compiles the simulation kernels (pinvsc.sim.compiling); a cached one says
nothing. "Not cached" is read from numba's own cache index: an empty NUMBA_CACHE_DIR has no entry."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pinvsc.sim import compiling, stepping

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, cache: Path, timeout: float = 600):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, env=env)


def test_an_empty_numba_cache_is_not_cached_and_this_one_is(tmp_path):
    proc = _python("from pinvsc.sim import compiling, stepping; "
                   "print(compiling.kernels_cached(), len(stepping.run_serial.signatures))", tmp_path)
    assert proc.stdout.split() == ["False", "0"], proc.stderr  # told without compiling
    compiling.compiled_run()  # here: compiled or loaded
    assert compiling.kernels_cached() is True


def test_the_note_is_said_once_before_a_compile(tmp_path):
    # stepping.compiled_run stubbed: the note's logic without the compile itself
    code = ("import sys; from pinvsc.sim import compiling, stepping; calls = []\n"
            "stepping.compiled_run = lambda kind='serial': (calls.append(1), print('compiling now', file=sys.stderr))\n"
            "compiling.compiled_run(); compiling.compiled_run(); print(len(calls))")
    proc = _python(code, tmp_path)
    lines = proc.stderr.splitlines()
    assert proc.stdout.strip() == "2" and lines.count(compiling.NOTE.format(s=compiling.COMPILE_S)) == 1, lines
    assert lines.index(compiling.NOTE.format(s=compiling.COMPILE_S)) < lines.index("compiling now")  # said first


def test_when_the_cache_cannot_be_read_a_slow_call_is_said(monkeypatch, capsys):
    monkeypatch.setattr(compiling, "kernels_cached", lambda kind="serial": None)
    monkeypatch.setattr(compiling, "SAY_AFTER_S", 0.5)
    monkeypatch.setattr(compiling, "_said", False)
    monkeypatch.setattr(stepping, "compiled_run", lambda kind="serial": "fast")
    assert compiling.compiled_run() == "fast"
    time.sleep(0.7)  # the timer would have fired by now, had it not been cancelled
    assert "compiling the simulation kernels" not in capsys.readouterr().err
    monkeypatch.setattr(stepping, "compiled_run", lambda kind="serial": time.sleep(1.2) or "slow")
    assert compiling.compiled_run() == "slow"
    assert capsys.readouterr().err.count("compiling the simulation kernels (first run only") == 1


@pytest.mark.slow
def test_the_first_simulate_says_it_the_second_does_not(tmp_path):
    # the real thing: an empty NUMBA_CACHE_DIR, a short paper-arm run, then the same again
    args = [sys.executable, "-m", "pinvsc.cli", "simulate", "--horizon", "0.05", "--out", str(tmp_path / "sim")]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))
    first = subprocess.run(args, capture_output=True, text=True, timeout=900, env=env)
    second = subprocess.run(args, capture_output=True, text=True, timeout=900, env=env)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert first.stderr.count("pinvsc: compiling the simulation kernels (first run only") == 1, first.stderr
    assert "compiling" not in second.stderr, second.stderr


@pytest.mark.slow
def test_a_second_process_compiles_nothing(tmp_path):
    """Every kernel a simulate and a lock-step optimisation use comes from numba's cache the second time:
    no closure or uncached function defeats it (numba's "numba:compile" events fire only for a compile)."""
    code = ("import sys\nfrom numba.core import event as ev\n"
            "rec = ev.RecordingListener(); ev.register('numba:compile', rec)\n"
            "from pinvsc.cli.parser import main\n"
            f"main(['simulate', '--horizon', '0.3', '--out', {str(tmp_path / 'sim')!r}])\n"
            f"main(['optimize', '--horizon', '0.3', '--maxiter', '3', '--quiet', '--out', {str(tmp_path / 'o.json')!r}])\n"
            "print(sorted({str(e.data.get('dispatcher'))[:80] for _, e in rec.buffer if e.is_start}))\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900, env=env)
    second = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900, env=env)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert second.stdout.strip().splitlines()[-1] == "[]", second.stdout
