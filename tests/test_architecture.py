"""The package's shape (docs/architecture.md), measured by tools/architecture.py."""

import importlib.util
import inspect
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("architecture", Path(__file__).parents[1] / "tools" / "architecture.py")
arch = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("architecture", arch)  # its dataclasses look their module up
_spec.loader.exec_module(arch)

# Stage order (docs/architecture.md): a module may import its own stage or one below.
RANK = {"errors": 0, "io": 0, "checks": 0, "plugins": 0, "optin": 0, "progress": 0, "model": 1, "paths": 2, "control": 3, "controllers": 3, "sim": 4,
        "viz": 5, "animate": 5, "tuning": 6, "analyses": 7, "scenario": 8, "paper": 9, "cli": 10}
# The upward imports docs/architecture.md names: the arm's digital controller, read from its URDF,
# and SimResult.plot() calling viz.plotting (which imports no result module).
UPWARD_ALLOWED = {("pinvsc.model.loading", "pinvsc.sim.settings"), ("pinvsc.model.robot", "pinvsc.sim.settings"),
                  ("pinvsc.model.urdf", "pinvsc.sim.settings"), ("pinvsc.sim.results", "pinvsc.viz.plotting")}


@pytest.fixture(scope="module")
def modules():
    return arch.scan()


def _rank(name: str) -> int:
    parts = name.split(".")
    return RANK[parts[1]] if len(parts) > 1 else -1


def test_scan_sees_function_level_imports(modules):
    # the scanner's own check: plotting's path panel imports paper_arm_urdf inside a function
    assert any(in_fn for in_fn in (f for _, f in modules["pinvsc.viz.plotting"].imports["pinvsc.model.loading"]))


def test_no_import_cycles(modules):
    assert arch.cycles(arch.graph(modules)) == []


def test_imports_go_down_the_pipeline(modules):
    edges = arch.graph(modules)
    upward = sorted((m, t) for m, ts in edges.items() for t in ts
                    if _rank(m) >= 0 and _rank(t) > _rank(m) and (m, t) not in UPWARD_ALLOWED)
    assert upward == []


def test_no_private_names_across_modules(modules):
    assert arch.private_imports(modules) == []


def test_sizes(modules):
    assert arch.long_functions(modules, 60) == []
    assert arch.long_modules(modules, 400) == []


def test_no_module_named_like_its_function(modules):
    assert arch.shadowing_modules(modules) == []


def test_every_stage_is_ranked(modules):
    stages = {name.split(".")[1] for name in modules if name.count(".") >= 1}
    assert stages <= set(RANK)


def test_optimize_signature():
    import pinvsc

    assert len(inspect.signature(pinvsc.optimize).parameters) <= 16


def test_public_names_resolve():
    import pinvsc

    import importlib

    assert len(set(pinvsc.__all__)) == len(pinvsc.__all__)
    for name, module in pinvsc._EXPORTS.items():  # each public name is its module's own object
        value = getattr(pinvsc, name)
        assert value is getattr(importlib.import_module(f"pinvsc.{module}"), name), name
        if callable(value):  # defined in pinvsc (not a re-export of a dependency's object)
            assert value.__module__.startswith("pinvsc."), (name, value.__module__)
    with pytest.raises(AttributeError, match="no attribute 'simulatee'"):
        pinvsc.simulatee  # noqa: B018 (a typo is an AttributeError naming it)
    import pinvsc.sim.loop

    assert callable(pinvsc.simulate) and not inspect.ismodule(pinvsc.simulate)
    from pinvsc.animate import export_html
    from pinvsc.controllers import Controller

    assert export_html is pinvsc.export_html and Controller is pinvsc.Controller
