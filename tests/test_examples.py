"""Every example runs as a user runs it (quick settings: PINVSC_QUICK=1) and exits 0."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # the module's runs take seconds each: `pytest -m "not slow"` skips them

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py"))


def _run(args, cwd):
    env = dict(os.environ, PINVSC_QUICK="1", MPLBACKEND="Agg")
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_the_examples_are_the_documented_ones():
    assert {"ur5_line.py", "panda_line.py", "paper_arm_simulate.py", "paper_arm_optimize.py",
            "animate_paper_arm.py", "custom_controller.py"} <= set(SCRIPTS)
    assert (EXAMPLES / "custom_scenario.toml").is_file()


@pytest.mark.parametrize("script", SCRIPTS)
def test_example_script_runs(script, tmp_path):
    out = _run([str(EXAMPLES / script)], tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip()


def test_custom_scenario_runs_from_the_command_line(tmp_path):
    scenario = str(EXAMPLES / "custom_scenario.toml")
    sim = _run(["-m", "pinvsc.cli", "simulate", scenario, "--horizon", "0.3", "--out", "sim"], tmp_path)
    assert (tmp_path / "sim" / "metrics.json").is_file() and "warning" not in sim.stderr
    meets = all(r["verdict"]["meets_all"] for r in json.loads((tmp_path / "sim" / "metrics.json").read_text()).values())
    assert sim.returncode == (0 if meets else 3), sim.stderr  # 3: the verdict misses (0.3 s cuts the hold short)
    opt = _run(["-m", "pinvsc.cli", "optimize", scenario, "--horizon", "0.3", "--maxiter", "2", "--quiet",
                "--set", "optimize.basin_check=0", "--out", "opt.json"], tmp_path)
    assert (tmp_path / "opt.json").is_file()
    meets = json.loads((tmp_path / "opt.json").read_text())["checks"]["verdict_meets_all"]
    assert opt.returncode == (0 if meets else 3), opt.stderr
