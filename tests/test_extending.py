"""docs/extending.md: every worked example (a Python block whose first line is "# Worked example: <axis>") runs.

Each block runs as the body of a module of its own (registered in
``sys.modules``, as a user's file would be), and asserts what it shows.
"""

import json
import re
import sys
import types
from pathlib import Path

import pytest

DOC = Path(__file__).parents[1] / "docs" / "extending.md"
AXES = ("controller", "sensor", "path", "perturbation", "criterion")


def examples() -> dict:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    out = {}
    for block in blocks:
        first = block.splitlines()[0]
        m = re.fullmatch(r"# Worked example: (?:an? )?(\w+)", first.strip())
        if m:
            assert m.group(1) not in out, f"two worked examples of {m.group(1)!r}"
            out[m.group(1)] = block
    return out


def test_one_worked_example_per_axis():
    assert sorted(examples()) == sorted(AXES)


@pytest.fixture
def registries():
    """The registries as they were: an example's classes do not outlive its test (a PID of the docs
    would hold the bare name "PID" another test's class expects)."""
    from pinvsc.analyses.perturbation import PERTURBATIONS
    from pinvsc.control import CONTROLLERS, SENSORS
    from pinvsc.paths import PATHS

    regs = (CONTROLLERS, SENSORS, PATHS, PERTURBATIONS)
    saved = [(dict(r.classes), dict(r.names), list(r.aliases)) for r in regs]
    yield
    for r, (classes, names, aliases) in zip(regs, saved):
        r.classes.clear(), r.classes.update(classes)
        r.names.clear(), r.names.update(names)
        r.aliases[:] = aliases


@pytest.mark.parametrize("axis", AXES)
def test_worked_example_runs(axis, registries):
    code = examples()[axis]
    name = f"extending_example_{axis}"
    module = types.ModuleType(name)
    sys.modules[name] = module  # dataclasses look their module up while the class is built
    try:
        exec(compile(code, f"{DOC.name}: worked example ({axis})", "exec"), module.__dict__)
    finally:
        sys.modules.pop(name, None)


# the files the scenario example names, and the worked example each holds
SCENARIO_FILES = {"pid.py": "controller", "averaged_difference.py": "sensor", "arc.py": "path"}


def scenario_example() -> str:
    blocks = re.findall(r"```toml\n(# Worked example: a scenario\n.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) == 1, "one scenario worked example"
    return blocks[0]


def test_worked_examples_run_from_a_scenario_file(tmp_path, registries):
    """The controller, sensor and path examples, saved as the user's files beside the scenario example,
    run through ``pinvsc simulate``: the metrics written are the Python run's of those very classes."""
    import numpy as np
    import tomllib

    import pinvsc
    from pinvsc.cli import main

    text = scenario_example()
    for name, axis in SCENARIO_FILES.items():
        assert f'"{name}:' in text, name
        (tmp_path / name).write_text(examples()[axis])
    (tmp_path / "scenario.toml").write_text(text)
    argv = ["simulate", str(tmp_path / "scenario.toml"), "--horizon", "0.4", "--out", str(tmp_path / "run")]
    assert main(argv) == 2 and not (tmp_path / "run").exists()  # the scenario's word alone loads nothing
    assert not any(getattr(m, "__file__", None) == str((tmp_path / "pid.py").resolve()) for m in list(sys.modules.values()))
    assert main(argv + ["--plugin", str(tmp_path)]) in (0, 3)  # the folder opted in: its .py files may load
    (label, written), = json.loads((tmp_path / "run" / "metrics.json").read_text()).items()
    assert written["controller"]["type"] == "PID" and written["settings"]["sensor"]["type"] == "AveragedDifference"

    loaded = {name: next(m for m in list(sys.modules.values())
                         if getattr(m, "__file__", None) == str((tmp_path / name).resolve())) for name in SCENARIO_FILES}
    data = tomllib.loads(text)
    arm = pinvsc.load_paper_arm()
    arc = loaded["arc.py"].Arc(radius=data["path"]["radius"])
    ref = pinvsc.path_reference(arm, arc, data["path"]["duration"], q0=np.array(data["path"]["q0"]), hold=0.0)
    gains = {k: data["controller"][k] for k in ("kp", "ki", "kd")}
    ours = pinvsc.simulate(arm, ref, loaded["pid.py"].PID(**gains), arm.sim_settings.replace(horizon=0.4),
                           sensor=loaded["averaged_difference.py"].AveragedDifference(), record="metrics").metrics()
    for key in ("ew_max_mm", "energy_J", "ITAE"):
        assert written["metrics"][key] == pinvsc_approx(ours[key]), key
    line = pinvsc.path_reference(arm, pinvsc.paths.Line(arc.position(0.0), arc.position(1.0)), 4.44,
                                 q0=np.array(data["path"]["q0"]), hold=0.0)
    straight = pinvsc.simulate(arm, line, loaded["pid.py"].PID(**gains), arm.sim_settings.replace(horizon=0.4),
                               sensor=loaded["averaged_difference.py"].AveragedDifference(), record="metrics")
    assert written["metrics"]["energy_J"] != pinvsc_approx(straight.metrics()["energy_J"])  # the arc's run


def pinvsc_approx(value):
    return pytest.approx(value, rel=1e-9)


def test_a_failing_assertion_fails():
    """The harness runs the assertions (an example that asserts something false does not pass)."""
    module = types.ModuleType("extending_example_false")
    with pytest.raises(AssertionError):
        exec(compile("assert 1 == 2", "false", "exec"), module.__dict__)
