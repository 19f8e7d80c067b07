"""Issue 31, item 1: a file never decides that code runs. A controller file names registered classes only,
and a scenario's "file.py:Class" or a description's "class"/"source" loads code only when the caller opted
into it (``--plugin FILE|DIR|MODULE``, ``plugins=``): without it, a clean error naming the key, the file and
how to opt in, and nothing of the code runs (a marker file it would write never appears, nothing is printed).
"""

from __future__ import annotations

import json
import os
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import pinvsc
from pinvsc.cli.parser import main
from pinvsc.control import from_description
from pinvsc.errors import NotOptedIn, ParameterError, PinvscError, ScenarioError
from pinvsc.optin import OptIn, opt_in
from pinvsc.scenario.files import load_scenario

QUICK = ["--horizon", "0.2"]
# A Python file that leaves a marker (its pid) when it runs: what must never happen without the opt-in.
EVIL = textwrap.dedent('''
    import os, pathlib
    pathlib.Path(os.environ.get("PINVSC_MARKER_DIR", "/nonexistent")).joinpath(f"MARKER_{os.getpid()}").write_text("ran")
    print("evil ran")
''')
# A benign user class (no numba law is ever compiled: the tests only load it)
BENIGN = textwrap.dedent('''
    from dataclasses import dataclass
    from typing import ClassVar
    from pinvsc.control import Controller

    @dataclass(frozen=True)
    class Mine(Controller):
        kp: object = 1.0
        params: ClassVar[tuple] = ("kp",)

        @property
        def law(self):
            return None
''')


@pytest.fixture
def attack(tmp_path, monkeypatch):
    """``tmp/outside/evil.py`` and ``evilmod`` (importable: on sys.path), both writing a marker in ``tmp/markers``;
    ``tmp/plug`` an opted-in folder holding a benign file and a link to the evil one; ``tmp/plug_evil``
    a sibling whose name starts like it."""
    markers = tmp_path / "markers"
    markers.mkdir()
    monkeypatch.setenv("PINVSC_MARKER_DIR", str(markers))
    (tmp_path / "outside").mkdir()
    (tmp_path / "outside" / "evil.py").write_text(EVIL)
    (tmp_path / "outside" / "evilmod.py").write_text(EVIL)
    monkeypatch.syspath_prepend(str(tmp_path / "outside"))
    (tmp_path / "plug").mkdir()
    (tmp_path / "plug" / "mine.py").write_text(BENIGN)
    os.symlink(tmp_path / "outside" / "evil.py", tmp_path / "plug" / "link.py")
    (tmp_path / "plug_evil").mkdir()
    (tmp_path / "plug_evil" / "evil.py").write_text(EVIL)
    (tmp_path / "plug" / "notes.txt").write_text(EVIL)
    yield tmp_path
    sys.modules.pop("evilmod", None)


def _markers(root: Path) -> list[str]:
    return sorted(p.name for p in (root / "markers").iterdir())


# ------------------------------------------------------------------ what an opt-in is
def test_an_opt_in_names_files_folders_and_modules(attack):
    o = opt_in([attack / "plug" / "mine.py", str(attack / "plug"), "mypackage.controllers"])
    assert o.files == ((attack / "plug" / "mine.py").resolve(),) and o.folders == ((attack / "plug").resolve(),)
    assert o.modules == ("mypackage.controllers",) and o and not OptIn() and opt_in(None) == OptIn()
    assert o.allows_module("mypackage.controllers.pid") and not o.allows_module("mypackage.controllers2")
    assert o.allows_file(attack / "plug" / "mine.py") and o.allows_file(attack / "plug" / "sub" / ".." / "mine.py")
    assert not o.allows_file(attack / "plug" / "link.py")  # a link inside that points outside is outside
    assert not o.allows_file(attack / "plug_evil" / "evil.py")  # a sibling whose name starts alike
    assert not o.allows_file(attack / "plug" / "notes.txt")  # a folder allows its .py files only
    assert not o.allows_file(attack / "outside" / "evil.py") and not o.allows_file("\x00")
    for bad, said in ((attack / "nothing.py", "no such file"), (attack / "plug" / "notes.txt", "not a Python file"),
                      (3, "give a .py file"), ("", "give a .py file"), ("a b", "no such file")):
        with pytest.raises(ParameterError, match=said) as info:
            opt_in([bad])
        assert info.value.name == "plugins"
    assert _markers(attack) == []


# ------------------------------------------------------------------ controller files
def _json(tmp_path: Path, name: str, controller) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps({"controller": controller}))
    return path


def test_a_class_naming_a_module_imports_nothing(attack, capfd):
    """The probe's case: ``"class": "this:X"`` printed the Zen of Python before any check."""
    for module in ("this", "evilmod"):
        ctl = _json(attack, f"{module}.json", {"type": "X", "class": f"{module}:X"})
        assert main(["simulate", "--controller", str(ctl), *QUICK, "--out", str(attack / "out")]) == 2
        out, err = capfd.readouterr()
        assert out == "" and "Traceback" not in err
        assert f"--controller {str(ctl)!r}" in err and "'class' names no registered controller class" in err
        assert f"--plugin {module}" in err  # how to opt in
    assert "evilmod" not in sys.modules and _markers(attack) == [] and not (attack / "out").exists()


def test_a_source_file_never_runs_on_the_files_word(attack, capfd):
    """The probe's case: ``"source": "/some/file.py"`` ran the file, then said it defines no Controller."""
    evil = attack / "outside" / "evil.py"
    ctl = _json(attack, "x.json", {"type": "PID", "class": "__main__:PID", "source": str(evil)})
    assert main(["simulate", "--controller", str(ctl), *QUICK, "--out", str(attack / "out")]) == 2
    out, err = capfd.readouterr()
    assert out == "" and _markers(attack) == []
    assert f"'source' = {str(evil)!r}" in err and f"--plugin {evil}" in err and str(ctl) in err
    # opted into another folder: still outside, still refused
    assert main(["simulate", "--controller", str(ctl), "--plugin", str(attack / "plug"), *QUICK,
                 "--out", str(attack / "out")]) == 2
    assert "did not opt into" in capfd.readouterr().err and _markers(attack) == []


def test_an_opted_in_source_loads(attack):
    mine = attack / "plug" / "mine.py"
    d = {"type": "Mine", "class": "__main__:Mine", "source": str(mine), "kp": 2.0}
    with pytest.raises(NotOptedIn) as info:
        from_description(d)
    assert info.value.name == "source" and info.value.file == str(mine)
    for plugins in ([mine], [attack / "plug"]):
        ctl = from_description(d, plugins=plugins)
        assert type(ctl).__name__ == "Mine" and float(ctl.kp) == 2.0
    assert _markers(attack) == []


MODULES = ["this", "evilmod", "os", "subprocess", "builtins", "__main__", "pinvsc.cli.__main__", "importlib",
           "evilmod.sub", "pinvsc", "", "__builtins__"]
SOURCES = [None, "outside/evil.py", "outside/evilmod.py", "plug/link.py", "plug_evil/evil.py",
           "plug/../outside/evil.py", "plug/notes.txt", "\x00", "/etc/passwd", 3, ["x"]]
NAMES = ["X", "system", "__init__", "__class__", "VSC", "__builtins__.eval", "Popen", "eval", "__import__", ""]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(module=st.sampled_from(MODULES), name=st.sampled_from(NAMES),
       source=st.sampled_from(SOURCES),
       extra=st.sampled_from([{}, {"type": "VSC"}, {"type": "__import__"}, {"__class__": 1}, {"lam": "os.system"}]))
def test_fuzz_the_controller_loader_with_hostile_descriptions(attack, capfd, module, name, source, extra):
    """Whatever a description names (modules of the standard library, dunders, files outside the opted-in
    folder, a link out of it), with the folder ``plug`` opted in: no marker, nothing on stdout, and either a
    pinvsc error or one of pinvsc's own classes."""
    d = {"class": f"{module}:{name}" if module or name else "", **extra}
    if source is not None:  # a relative one is a file of the attack's folders
        d["source"] = str(attack / source) if isinstance(source, str) and source[:1].isalpha() else source
    try:
        got = from_description(d, plugins=[attack / "plug"])
    except PinvscError:
        pass
    else:
        assert type(got).__module__.startswith("pinvsc.")  # a registered class of pinvsc's, as named
    assert capfd.readouterr().out == ""
    assert _markers(attack) == [] and "evilmod" not in sys.modules


# ------------------------------------------------------------------ scenarios
SCENARIO = '[arm]\nurdf = "paper_arm"\ntool_frame = "tool"\n[path]\nend = [0.2, 0.0, 0.4]\n'


@pytest.mark.parametrize("section, key", [("controller", "type"), ("sensor", "type"), ("path", "kind")])
def test_a_scenario_names_a_file_that_runs_only_when_opted_in(attack, capfd, section, key):
    here = attack / "evil_here.py"
    here.write_text(EVIL)
    body = SCENARIO if section != "path" else '[arm]\nurdf = "paper_arm"\ntool_frame = "tool"\n'
    sc = attack / "sc.toml"
    sc.write_text(body + f'[{section}]\n{key} = "evil_here.py:X"\n')
    assert main(["simulate", str(sc), *QUICK, "--out", str(attack / "out")]) == 2
    out, err = capfd.readouterr()
    assert out == "" and _markers(attack) == [] and not (attack / "out").exists()
    assert f"sc.toml: [{section}] {key} = 'evil_here.py:X'" in err and str(here.resolve()) in err
    assert f"--plugin {here.resolve()}" in err
    with pytest.raises(ScenarioError) as info:
        load_scenario(sc)
    assert isinstance(info.value.__cause__, NotOptedIn) and info.value.key == key
    assert info.value.__cause__.name == f"[{section}] {key}" and _markers(attack) == []
    # opted in, it runs (the user's trust): then it is the file's own error that the class is missing
    with pytest.raises(ScenarioError, match="defines no"):
        load_scenario(sc, plugins=[here])
    assert len(_markers(attack)) == 1


def test_a_module_named_in_a_scenario_is_imported_only_when_opted_in(attack, capfd):
    sc = attack / "sc.toml"
    sc.write_text(SCENARIO + '[controller]\ntype = "evilmod:X"\n')
    with pytest.raises(ScenarioError, match=r"\[controller\] type = 'evilmod:X'.*--plugin evilmod") as info:
        load_scenario(sc)
    assert info.value.__cause__.module == "evilmod" and "evilmod" not in sys.modules
    assert capfd.readouterr().out == "" and _markers(attack) == []


def test_plugin_flags_reach_every_command_that_reads_scenarios():
    from pinvsc.cli.parser import build_parser

    parser = build_parser()
    for command in ("info", "simulate", "optimize", "landscape", "animate", "robustness", "pareto"):
        args = parser.parse_args([command, "--plugin", "a.py", "--plugin", "b"])
        assert args.plugins == ["a.py", "b"], command


def test_the_bundled_custom_controller_round_trips_with_the_opt_in(tmp_path, capsys):
    """examples/custom_controller.py's PID: its description names the file; --controller loads it with
    --plugin and refuses it without."""
    example = Path(__file__).parents[1] / "examples" / "custom_controller.py"
    pid = pinvsc.control.CONTROLLERS.class_from_file(example, "PID")  # the caller's explicit call: its opt-in
    desc = pid(kp=12.0).describe()
    assert desc["source"] == str(example.resolve())
    ctl = _json(tmp_path, "pid.json", desc)
    argv = ["simulate", "--controller", str(ctl), *QUICK, "--out", str(tmp_path / "run")]
    sys.modules.pop(pid.__module__)  # a fresh process has not loaded it
    pinvsc.control.CONTROLLERS.classes.pop(f"{pid.__module__}:PID")
    assert main(argv) == 2 and "--plugin" in capsys.readouterr().err
    assert main(argv + ["--plugin", str(example)]) in (0, 3)
    written = json.loads((tmp_path / "run" / "metrics.json").read_text())
    (run,) = written.values()
    assert run["controller"]["type"] == "PID" and run["controller"]["kp"] == 12.0
