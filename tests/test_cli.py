"""The command line on arms other than the paper's: `pinvsc init --drives
auto`, then simulate, optimize and animate a UR5 (in real subprocesses, the
way a shell user runs them) and a Kinova with continuous joints."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from pinvsc.cli import parser as cli
from pinvsc.cli.parser import main

# quick settings: a 0.3 s horizon, 3 Nelder-Mead iterations, no basin scan
QUICK_OPT = ["--maxiter", "3", "--horizon", "0.3", "--quiet", "--set", "optimize.basin_check=0"]


def _run(*args, cwd):
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run([sys.executable, "-m", "pinvsc.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600, env=env)


def test_help_imports_nothing_heavy():
    # `pinvsc --help` stays fast because parsing imports no numerical library
    # (its time is printed by benchmarks/bench_cli.py, not asserted here)
    code = ("import sys; from pinvsc.cli import build_parser; build_parser().format_help(); "
            "print(sorted(m for m in ('pinocchio', 'numba', 'scipy', 'numpy', 'matplotlib', 'meshcat') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_parser_choices_match_the_library():
    from pinvsc.control.vsc import SWITCHES
    from pinvsc.tuning.search import LAYOUTS, METHODS, SPACES

    assert (cli.SPACES, cli.LAYOUTS, cli.METHODS) == (SPACES, LAYOUTS, METHODS)
    assert set(cli.SWITCHES) == set(SWITCHES)


@pytest.mark.slow
def test_ur5_from_init_to_animation(tmp_path):
    init = _run("init", "--urdf", "ur5", "--tool-frame", "tool0", "--drives", "auto", "-o", "ur5.toml", cwd=tmp_path)
    assert init.returncode == 0, init.stderr
    assert "shoulder_pan_joint" in init.stdout and "effort" in init.stdout  # it prints the drives it chose
    sim = _run("simulate", "ur5.toml", "--out", "sim", cwd=tmp_path)
    metrics = json.loads((tmp_path / "sim" / "metrics.json").read_text())
    # exit 3 exactly when the verdict misses (the files are written either way)
    assert sim.returncode == (0 if metrics["sat"]["verdict"]["meets_all"] else 3), sim.stderr
    assert set(metrics) == {"sat"} and not metrics["sat"]["metrics"]["diverged"]
    assert (tmp_path / "sim" / "figures_sat.png").stat().st_size > 10_000
    opt = _run("optimize", "ur5.toml", *QUICK_OPT, "--out", "opt.json", cwd=tmp_path)
    result = json.loads((tmp_path / "opt.json").read_text())
    assert opt.returncode == (0 if result["checks"]["verdict_meets_all"] else 3), opt.stderr
    assert result["x_names"] == ["lam", "gamma"] and result["nfev"] > 3
    anim = _run("animate", "ur5.toml", "--out", "ur5.html", "--fps", "10", cwd=tmp_path)
    assert anim.returncode == 0, anim.stderr
    assert (tmp_path / "ur5.html").stat().st_size > 100_000  # the meshes are inlined


@pytest.mark.slow
def test_kinova_with_continuous_joints(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["init", "--urdf", "kinova", "--tool-frame", "j2s6s200_end_effector", "--drives", "auto",
                 "-o", "kinova.toml"]) == 0
    rc = main(["simulate", "kinova.toml", "--horizon", "0.5", "--out", "sim"])
    run = json.loads((tmp_path / "sim" / "metrics.json").read_text())["sat"]
    assert rc == (0 if run["verdict"]["meets_all"] else 3)  # 3: the verdict misses (files written)
    m = run["metrics"]
    assert not m["diverged"] and len(m["IAE_joint"]) == 6  # the continuous joints are driven
    rc = main(["optimize", "kinova.toml", *QUICK_OPT, "--out", "opt.json"])
    assert rc == (0 if json.loads((tmp_path / "opt.json").read_text())["checks"]["verdict_meets_all"] else 3)
    assert main(["animate", "kinova.toml", "--horizon", "0.5", "--out", "kinova.html", "--fps", "10"]) == 0
    assert (tmp_path / "kinova.html").is_file()


def test_flags_override_the_scenario(tmp_path, capsys):
    assert main(["simulate", "--switch", "sign", "--lam", "20", "--horizon", "0.2", "--set",
                 "controller.gamma=5.0", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "metrics.json").read_text())
    ctl = summary["sign"]["controller"]
    assert set(summary) == {"sign"}
    assert np.all(np.array(ctl["lam"]) == 20.0) and np.all(np.array(ctl["gamma"]) == 5.0)


def test_bare_urdf_is_a_clear_error(tmp_path, capsys):
    assert main(["simulate", "--urdf", "ur5", "--tool-frame", "tool0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "has no drive" in err and "--drives auto" in err and "Traceback" not in err


@pytest.mark.parametrize("argv, match", [
    (["simulate", "--set", "nodot=1"], "give SECTION.KEY=VALUE"),
    (["simulate", "--set", "path.speed=1"], "[path] speed: unknown key"),
    (["optimize", "--criterion", "MSE", "--maxiter", "1"], "criterion"),
    (["init", "--urdf", "ur5", "--tool-frame", "tool0"], "has no drive data"),
    (["landscape", "--criterion", "MSE"], "--criterion='MSE' is not valid"),  # before the grid runs
    (["paper", "--workers", "0"], "--workers=0 is not valid"),
    (["animate", "--magnify", "1e300"], "--magnify=1e+300 is not valid"),
    (["robustness", "--seed", "-1", "-n", "2"], "seed=-1 is not valid"),
    (["robustness", "-n", "100000000"], "would need"),
    (["simulate", "--set", "simulation.dynamics_every=1000000"], "give at most 200"),
    (["info", "--set", "simulation.dynamics_every=1000000"], "give at most 200"),
])
def test_cli_errors_name_the_culprit(tmp_path, capsys, monkeypatch, argv, match):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert match in capsys.readouterr().err


def test_animation_magnification_follows_the_error(ref):
    from types import SimpleNamespace

    from pinvsc.viz.plotting import auto_magnify

    assert auto_magnify(ref, 0.3186) == 100.0  # 0.4 m line, 0.32 mm: drawn at 32 mm
    line = SimpleNamespace(start=np.zeros(3), end=np.array([0.0, 0.08, 0.0]))
    assert auto_magnify(line, 2.988) == 2.0
    assert auto_magnify(line, 1e-9) == 1000.0 and auto_magnify(line, 50.0) == 1.0
    assert auto_magnify(line, float("inf")) == 1.0  # a diverged run is drawn true


def test_a_log_gets_one_line_per_phase_not_a_progress_bar(tmp_path):
    """With stderr redirected to a file, optimize writes a plain line when its search starts and no
    carriage-return updates (a terminal gets the tqdm bar)."""
    import subprocess
    import sys

    log = tmp_path / "err.txt"
    with open(log, "w") as err:
        proc = subprocess.run([sys.executable, "-m", "pinvsc.cli", "optimize", "--switch", "sat", "--maxiter", "8",
                               "--out", str(tmp_path / "o.json")], stderr=err, stdout=subprocess.DEVNULL,
                              timeout=600)
    text = log.read_text()
    assert proc.returncode in (0, 3), text
    assert "\r" not in text
    assert "stage 1/1: started (8 at most)" in text
