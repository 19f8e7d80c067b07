"""docs/extending.md: every worked example (a Python block whose first line is "# Worked example: <axis>") runs.

Each block runs as the body of a module of its own (registered in
``sys.modules``, as a user's file would be), and asserts what it shows.
"""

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


def test_a_failing_assertion_fails():
    """The harness runs the assertions (an example that asserts something false does not pass)."""
    module = types.ModuleType("extending_example_false")
    with pytest.raises(AssertionError):
        exec(compile("assert 1 == 2", "false", "exec"), module.__dict__)
