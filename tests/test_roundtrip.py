"""The round trip of a tuned controller: ``optimize --out`` (JSON and tuned TOML), then
``--controller FILE`` or ``simulate tuned.toml`` give the optimiser's own metrics bit for bit;
user-defined controller classes reload from their description in a fresh process; a wrong
file is an error naming it, before anything is written."""

from __future__ import annotations

import json
from dataclasses import replace
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pinvsc
from pinvsc.cli.parser import main
from pinvsc.cli.analyses import controller_from_file
from pinvsc.control import from_description
from pinvsc.errors import ParameterError, ScenarioError
from pinvsc.io import read_json

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["--horizon", "1.0"]
# examples/custom_controller.py as a user's script whose main part prints the PID's description
_EXAMPLE = (ROOT / "examples" / "custom_controller.py").read_text()
_MAIN = ('if __name__ == "__main__":  # the class above loads without running this '
         '(pinvsc.control.from_description)\n    main()')
assert _MAIN in _EXAMPLE
PID_SOURCE = _EXAMPLE.replace(_MAIN, 'if __name__ == "__main__":\n    import json\n\n'
                              '    print(json.dumps(PID(kp=np.array([1.5, 0.1 + 0.2, 1 / 3]), ki=2.0 ** -30).describe()))')


def _same(a, b) -> bool:
    """Equal bit for bit (NaN equal to NaN), numbers, lists and flags alike."""
    if isinstance(a, (bool, str)) or a is None:
        return a == b
    return np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float), equal_nan=True)


def _assert_same_metrics(got: dict, want: dict) -> None:
    assert set(got) == set(want)
    differ = [k for k in want if not _same(got[k], want[k])]
    assert not differ, {k: (got[k], want[k]) for k in differ}


def _python(code: str, cwd) -> str:
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "PYTHONWARNINGS": "ignore"}
    out = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_api_json_round_trip_is_bit_for_bit(arm, ref):
    opt = pinvsc.optimize(arm, ref, settings=replace(arm.sim_settings, horizon=1.0),
                          options={"maxiter": 8, "basin_check": 0, "progress": False})
    desc = json.loads(json.dumps(opt.to_json()))["controller"]
    assert desc["class"] == "pinvsc.control.vsc:VSC" and "source" not in desc
    ctl = from_description(desc)
    assert ctl.describe() == opt.controller.describe()
    _assert_same_metrics(pinvsc.simulate(arm, ref, ctl, settings=arm.sim_settings.replace(horizon=1.0)).metrics(), opt.metrics)


def test_cli_optimize_out_then_controller_and_tuned_toml(tmp_path, capsys):
    assert main(["optimize", "--maxiter", "6", *QUICK, "--quiet", "--set", "optimize.basin_check=0",
                 "--out", str(tmp_path / "o.json")]) == 0
    result = read_json(tmp_path / "o.json")
    tuned = (tmp_path / "o.toml").read_text()
    assert 'urdf = "paper_arm"' in tuned and 'switch = "sat"' in tuned
    assert not list(tmp_path.glob(".*tmp"))  # atomic writes leave no temporary file
    assert main(["simulate", "--controller", str(tmp_path / "o.json"), *QUICK, "--out", str(tmp_path / "a")]) == 0
    assert main(["simulate", str(tmp_path / "o.toml"), "--out", str(tmp_path / "b")]) == 0
    for run in ("a", "b"):
        summary = read_json(tmp_path / run / "metrics.json")
        assert list(summary) == ["sat"]  # the file's switch only, not both
        assert summary["sat"]["controller"] == result["controller"]
        _assert_same_metrics(summary["sat"]["metrics"], result["metrics"])
    _, from_toml = controller_from_file(str(tmp_path / "o.toml"))
    assert from_toml.describe() == result["controller"]
    assert main(["animate", "--controller", str(tmp_path / "o.json"), *QUICK, "--fps", "5",
                 "--out", str(tmp_path / "o.html")]) == 0
    assert "&lambda; = " in (tmp_path / "o.html").read_text()  # the legend shows the gains, not the class
    assert main(["landscape", "--controller", str(tmp_path / "o.toml"), "--lam", "10,20", "--gamma", "3,4", *QUICK,
                 "--out", str(tmp_path / "land")]) == 0
    land = read_json(tmp_path / "land" / "landscape_sat.json")
    assert land["marks"] == {"o": [result["controller"]["lam"][0], result["controller"]["gamma"][0]]}


def test_optimize_out_folder_and_relative_urdf(tmp_path, capsys, monkeypatch):
    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "arm.urdf").write_text(pinvsc.paper_arm_urdf().read_text())
    text = pinvsc.scenario.bundled_scenario().read_text().replace('urdf = "paper_arm"', 'urdf = "arms/arm.urdf"')
    (tmp_path / "sc.toml").write_text(text)
    monkeypatch.chdir(tmp_path)
    assert main(["optimize", "sc.toml", "--maxiter", "3", "--horizon", "0.3", "--quiet",
                 "--set", "optimize.basin_check=0", "--out", "res"]) == 0
    assert (tmp_path / "res" / "optimum.json").is_file()
    sc = pinvsc.scenario.load_scenario(tmp_path / "res" / "tuned.toml")
    assert sc.data["arm"]["urdf"] == str(tmp_path / "arms" / "arm.urdf")
    assert sc.data["simulation"] == {"horizon": 0.3}
    assert sc.arm.urdf == (tmp_path / "arms" / "arm.urdf").resolve()
    assert sc.controller.describe() == read_json(tmp_path / "res" / "optimum.json")["controller"]


def test_optimize_out_never_overwrites_the_input_scenario(tmp_path, capsys):
    scenario = tmp_path / "sc.toml"
    scenario.write_text(pinvsc.scenario.bundled_scenario().read_text())
    before = scenario.read_text()
    assert main(["optimize", str(scenario), "--maxiter", "2", "--out", str(tmp_path / "sc.json")]) == 2
    assert "input scenario" in capsys.readouterr().err
    assert scenario.read_text() == before and not (tmp_path / "sc.json").exists()


def test_user_controller_round_trips_in_a_fresh_process(tmp_path):
    (tmp_path / "mypid.py").write_text(PID_SOURCE)
    out = subprocess.run([sys.executable, str(tmp_path / "mypid.py")], capture_output=True, text=True,
                         timeout=300, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    desc = json.loads(out.stdout)
    assert desc["type"] == "PID" and desc["class"] == "__main__:PID"
    assert desc["source"] == str((tmp_path / "mypid.py").resolve())
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()  # not the script's folder: only the source path finds it
    refused = ("import json; from pinvsc.control import from_description; from pinvsc.errors import NotOptedIn\n"
               f"try:\n    from_description(json.loads({json.dumps(out.stdout)}))\n"
               "except NotOptedIn as exc:\n    print(exc.name, exc.file)")
    assert _python(refused, elsewhere).split() == ["source", desc["source"]]  # not without the opt-in
    code = ("import json, sys; from pinvsc.control import from_description; "
            f"c = from_description(json.loads({json.dumps(out.stdout)}), plugins=[{desc['source']!r}]); "
            "print(json.dumps([type(c).__name__, c.describe()]))")
    name, back = json.loads(_python(code, elsewhere))
    assert name == "PID" and back["source"] == desc["source"]
    assert {k: v for k, v in back.items() if k != "class"} == {k: v for k, v in desc.items() if k != "class"}
    assert back["kp"] == [1.5, 0.1 + 0.2, 1 / 3] and back["ki"] == 2.0 ** -30  # floats exactly
    code = ("import json; from pinvsc.control import from_description; "
            f"print(from_description(json.loads({json.dumps(json.dumps(back))}), plugins={str(tmp_path)!r}).describe() "
            f"== json.loads({json.dumps(json.dumps(back))}))")  # the folder opted in
    assert _python(code, elsewhere).strip() == "True"  # the rebuilt one's description loads again


def test_scenario_type_names_a_user_class_file(tmp_path):
    from pinvsc.scenario.files import load_scenario
    from pinvsc.scenario.write import toml_text, tuned_scenario

    (tmp_path / "ctl").mkdir()
    (tmp_path / "ctl" / "mypid.py").write_text(PID_SOURCE)
    body = '[arm]\nurdf = "paper_arm"\ntool_frame = "tool"\n[path]\nend = [0.2, 0.0, 0.4]\n'
    (tmp_path / "sc.toml").write_text(body + '[controller]\ntype = "ctl/mypid.py:PID"\nkp = [1.0, 2.0, 3.0]\n')
    ctl_folder = [str(tmp_path / "ctl")]  # the opt-in: any .py file in that folder
    ctl = load_scenario(tmp_path / "sc.toml", plugins=ctl_folder).controller
    assert type(ctl).__name__ == "PID" and ctl.kp.tolist() == [1.0, 2.0, 3.0] and float(ctl.ki) == 20.0
    tuned = tmp_path / "out" / "tuned.toml"
    tuned.parent.mkdir()
    tuned.write_text(toml_text(tuned_scenario(load_scenario(tmp_path / "sc.toml", plugins=ctl_folder), ctl)))
    assert load_scenario(tuned, plugins=ctl_folder).controller.describe() == ctl.describe()
    (tmp_path / "bad.toml").write_text(body + '[controller]\ntype = "ctl/mypid.py:PID"\nkq = 1.0\n')
    with pytest.raises(ScenarioError, match=r"kq.*not a parameter of PID.*kp, ki, kd"):
        load_scenario(tmp_path / "bad.toml", plugins=ctl_folder)
    (tmp_path / "gone.toml").write_text(body + '[controller]\ntype = "ctl/nofile.py:PID"\n')
    with pytest.raises(ScenarioError, match=r"nofile\.py.*known types: vsc, pd, super-twisting"):
        load_scenario(tmp_path / "gone.toml", plugins=ctl_folder)
    (tmp_path / "typo.toml").write_text(body + '[controller]\ntype = "vcs"\n')
    with pytest.raises(ScenarioError, match=r"'vcs'.*vsc, pd, super-twisting, path/to/file\.py:ClassName"):
        load_scenario(tmp_path / "typo.toml")


def test_unknown_or_unloadable_classes_are_parameter_errors(tmp_path):
    assert type(from_description({"type": "VSC", "lam": 20.0, "switch": "sign"})).__name__ == "VSC"  # old files
    with pytest.raises(ParameterError, match=r"'Nope'.*known types: vsc, pd, super-twisting.*VSC"):
        from_description({"type": "Nope", "lam": 1.0})
    with pytest.raises(ParameterError, match=r"'nomodule_xyz:Nope'.*known types"):
        from_description({"type": "Nope", "class": "nomodule_xyz:Nope"})
    missing = tmp_path / "missing.py"
    with pytest.raises(ParameterError, match=rf"{missing}.*does not exist; known types"):
        from_description({"type": "PID", "class": "__main__:PID", "source": str(missing)}, plugins=str(tmp_path))
    (tmp_path / "empty.py").write_text("X = 1\n")
    with pytest.raises(ParameterError, match=r"empty\.py.*no Controller class 'PID'.*known types"):
        from_description({"type": "PID", "class": "__main__:PID", "source": str(tmp_path / "empty.py")},
                         plugins=str(tmp_path))


def _bad_files(tmp_path) -> dict:
    files = {"notes.txt": "tuned gains: lam 20\n", "other.json": json.dumps({"x": [1.0]}),
             "six.json": json.dumps({"controller": {"type": "VSC", "lam": [20.0] * 6, "switch": "sat"}}),
             "alien.json": json.dumps({"controller": {"type": "Alien", "class": "alien_mod:Alien"}})}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    return {"notes.txt": "neither a scenario TOML", "other.json": "without a 'controller' entry",
            "six.json": "lam has 6 per-joint values but the arm has 3 joints", "alien.json": "alien_mod:Alien"}


@pytest.mark.parametrize("command", [["simulate", "--out", "OUT"], ["animate", "--out", "OUT.html"],
                                     ["landscape", "--lam", "10,20", "--gamma", "3,4", "--out", "OUT"]])
def test_wrong_controller_files_name_the_culprit_and_write_nothing(tmp_path, capsys, command):
    for name, match in _bad_files(tmp_path).items():
        out = tmp_path / f"out_{Path(name).stem}"
        argv = [a.replace("OUT", str(out)) for a in command] + ["--controller", str(tmp_path / name), *QUICK]
        assert main(argv) == 2, name
        err = capsys.readouterr().err
        assert f"--controller {str(tmp_path / name)!r}" in err and match in err, err
        assert not list(tmp_path.glob("out_*")), f"{name}: something was written"


def test_errors_are_scenario_errors_and_robustness_checks_the_arm_too(tmp_path, arm, capsys):
    for name in _bad_files(tmp_path):
        with pytest.raises(ScenarioError, match=name):
            controller_from_file(str(tmp_path / name), arm)
    assert main(["robustness", "-n", "1", "--controller", str(tmp_path / "six.json"), "--out",
                 str(tmp_path / "rob")]) == 2
    assert "6 per-joint values" in capsys.readouterr().err and not (tmp_path / "rob").exists()
    assert main(["pareto", "--controller", str(tmp_path / "notes.txt"), "--out", str(tmp_path / "par")]) == 2
    assert "notes.txt" in capsys.readouterr().err and not (tmp_path / "par").exists()
    assert main(["simulate", "--controller", str(tmp_path / "six.json"), "--lam", "20", "--out",
                 str(tmp_path / "sim")]) == 2
    assert "both set the controller" in capsys.readouterr().err


def test_a_registered_namesake_does_not_hide_the_described_file(tmp_path):
    from pinvsc.control import Controller, registry

    (tmp_path / "mypid.py").write_text(PID_SOURCE)
    namesake = type("PID", (Controller,), {"__module__": "__main__", "__qualname__": "PID", "law": None})
    try:  # this process's __main__ has a PID of its own; the description names another file's
        ctl = from_description({"type": "PID", "class": "__main__:PID", "source": str(tmp_path / "mypid.py"),
                                "kp": 3.0}, plugins=[tmp_path / "mypid.py"])
        assert type(ctl) is not namesake and float(ctl.kp) == 3.0
        assert ctl.describe()["source"] == str((tmp_path / "mypid.py").resolve())
    finally:
        registry._CLASSES.pop("__main__:PID", None)
        if registry._NAMES.get("PID") is namesake:
            del registry._NAMES["PID"]


def test_descriptions_written_before_the_layout_load_as_todays_classes():
    # results.json files of before the subpackage layout name pinvsc.controllers.*; they rebuild
    # today's classes (not a second copy of the module imported under the old name)
    from pinvsc.control import PD, VSC, from_description

    old = {"type": "VSC", "class": "pinvsc.controllers.vsc:VSC", "lam": 13.74, "gamma": 3.837,
           "k_sigma": 0.01, "delta": 0.05, "switch": "sat"}
    assert type(from_description(old)) is VSC
    assert type(from_description({"type": "PD", "class": "pinvsc.controllers.pd:PD", "kp": 1.0, "kd": 0.1})) is PD
