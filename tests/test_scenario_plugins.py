"""A user's plug-ins (a path, a law, a sensor in the user's own .py file beside the scenario), named in the
scenario, run through the command line (``pinvsc simulate``, ``pinvsc optimize``) with no change to pinvsc,
once the user opts into that file (``--plugin``, ``plugins=``): without it, nothing of it runs.

The CLI's written metrics are compared with the same run made from Python with the user's classes
themselves (bit for bit), and with the run of the built-in line and PD (which must differ): a scenario
that silently fell back to a built-in path, law or sensor fails here.
"""

from __future__ import annotations

import json
import sys
import tomllib

import numpy as np
import pytest

import pinvsc
from pinvsc.cli import main
from pinvsc.errors import ScenarioError
from pinvsc.scenario.files import load_scenario

USER_FILE = '''
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from pinvsc.control import Controller, SensorModel
from pinvsc.paths import Path


@dataclass(frozen=True)
class Hook(Path):
    """A quarter circle in the arm's x-z plane about center, from straight below it to its side [m, rad]."""

    center: tuple = (0.25, 0.0, 0.1)
    radius: float = 0.05
    sweep: float = 1.5707963267948966

    def angle(self, s):
        return -np.pi / 2 + np.asarray(s, dtype=float) * self.sweep

    def position(self, s):
        a = self.angle(s)
        return np.asarray(self.center) + self.radius * np.stack([np.cos(a), 0 * a, np.sin(a)], axis=-1)

    def tangent(self, s):
        a = self.angle(s)
        return self.radius * self.sweep * np.stack([-np.sin(a), 0 * a, np.cos(a)], axis=-1)

    @property
    def length(self):
        return abs(self.sweep) * self.radius


@njit
def half_pd(e, ed, G, S, O, k, j, dt):
    u = 0.5 * (G[0, k, j] * e + G[1, k, j] * ed)
    O[0, k, j] = u
    return u


@dataclass(frozen=True)
class HalfPD(Controller):
    """U = (K_p e + K_d ed) / 2 [V]."""

    kp: object = 21.0
    kd: object = 1.8
    params: ClassVar[tuple] = ("kp", "kd")
    traces: ClassVar[tuple] = ("u_half",)
    bounds: ClassVar[dict] = {"kp": (1.0, 200.0), "kd": (0.0, 10.0)}

    @property
    def law(self):
        return half_pd


@njit
def lagged_rate(X, N, S, noise, period, Mt, Z, first, k):
    """The angle exact; the rate of the sample before, times S[0] (the first sample: the rate now)."""
    for j in range(X.shape[2]):
        rate = N[j] * X[1, k, j]
        Mt[0, k, j] = N[j] * X[0, k, j]
        Mt[1, k, j] = S[0] * (rate if first else Z[0, k, j])
        Z[0, k, j] = rate


@dataclass(frozen=True)
class LaggedRate(SensorModel):
    """The motor rate one sample late, scaled by gain."""

    gain: float = 1.0
    n_states = 1

    @property
    def law(self):
        return lagged_rate

    def parameters(self, period):
        return np.array([float(self.gain)])
'''

SCENARIO = '''
[arm]
urdf = "paper_arm"
tool_frame = "tool"

[path]
kind = "user_plugins.py:Hook"
center = [0.25, 0.0, 0.1]
radius = 0.06
duration = 0.6
q0 = [1.23, -2.46, -0.34]
hold = 0.1

[controller]
type = "user_plugins.py:HalfPD"
kp = 21.0
kd = 1.8

[sensor]
type = "user_plugins.py:LaggedRate"
gain = 0.9

[optimize]
criterion = "ITAE"
maxiter = 3
default_constraints = false
'''


@pytest.fixture
def user_scenario(tmp_path):
    (tmp_path / "user_plugins.py").write_text(USER_FILE)
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    return path


def _plugin(scenario):
    """The user's file beside ``scenario``: what ``--plugin`` and ``plugins=`` opt into."""
    return str(scenario.parent / "user_plugins.py")


def _user_module(folder):
    """The module the scenario loaded the user's file as (the same classes the CLI ran)."""
    want = str((folder / "user_plugins.py").resolve())
    return next(m for m in list(sys.modules.values()) if getattr(m, "__file__", None) == want)


def test_user_path_law_and_sensor_run_from_the_cli(user_scenario, capsys):
    out = user_scenario.parent / "run"
    code = main(["simulate", str(user_scenario), "--out", str(out), "--plugin", _plugin(user_scenario)])
    assert code in (0, 3)  # ran (3: a verdict missed; the run is what is checked here)
    (label, written), = json.loads((out / "metrics.json").read_text()).items()
    assert label == "halfpd" and written["controller"]["type"] == "HalfPD"
    assert written["controller"]["kp"] == 21.0 and written["settings"]["sensor"]["type"] == "LaggedRate"

    user = _user_module(user_scenario.parent)
    arm = pinvsc.load_paper_arm()
    hook = user.Hook(center=(0.25, 0.0, 0.1), radius=0.06)
    ref = pinvsc.path_reference(arm, hook, 0.6, q0=np.array([1.23, -2.46, -0.34]), hold=0.1,
                                rotation=None)
    assert np.allclose(ref.sample(np.array([0.6]))["x"][0], hook.position(1.0))  # the hook's end, not a line's
    sensor = user.LaggedRate(gain=0.9)
    ours = pinvsc.simulate(arm, ref, user.HalfPD(kp=21.0, kd=1.8), sensor=sensor, record="metrics").metrics()
    for key in ("ew_max_mm", "energy_J", "ITAE", "peak_voltage_V"):
        assert written["metrics"][key] == pytest.approx(ours[key], rel=1e-9), key
    # the law halves: the run is the built-in PD's of half the gains with the same sensor, and not of the
    # given gains; the sensor is the user's: without it the PD runs otherwise
    half = pinvsc.simulate(arm, ref, pinvsc.PD(kp=10.5, kd=0.9), sensor=sensor, record="metrics").metrics()
    assert written["metrics"]["ew_max_mm"] == pytest.approx(half["ew_max_mm"], rel=1e-9)
    full = pinvsc.simulate(arm, ref, pinvsc.PD(kp=21.0, kd=1.8), sensor=sensor, record="metrics").metrics()
    assert written["metrics"]["ew_max_mm"] != pytest.approx(full["ew_max_mm"], rel=1e-6)
    perfect = pinvsc.simulate(arm, ref, pinvsc.PD(kp=10.5, kd=0.9), record="metrics").metrics()
    assert written["metrics"]["ew_max_mm"] != pytest.approx(perfect["ew_max_mm"], rel=1e-6)
    # the path: the line of the same ends gives another run
    line = pinvsc.path_reference(arm, pinvsc.paths.Line(hook.position(0.0), hook.position(1.0)), 0.6,
                                 q0=np.array([1.23, -2.46, -0.34]), hold=0.1)
    straight = pinvsc.simulate(arm, line, user.HalfPD(kp=21.0, kd=1.8), sensor=sensor,
                               record="metrics").metrics()
    assert written["metrics"]["energy_J"] != pytest.approx(straight["energy_J"], rel=1e-6)


def test_user_plugins_optimize_from_the_cli_and_write_back(user_scenario, tmp_path):
    out = tmp_path / "tuned" / "optimum.json"
    out.parent.mkdir()
    assert main(["optimize", str(user_scenario), "--out", str(out), "--plugin", _plugin(user_scenario)]) in (0, 3)
    result = json.loads(out.read_text())
    assert result["controller"]["type"] == "HalfPD" and result["nfev"] > 1
    tuned = tomllib.loads(out.with_suffix(".toml").read_text())
    # written back absolute, so that the tuned scenario runs from its own folder
    for section, key in (("path", "kind"), ("controller", "type"), ("sensor", "type")):
        assert tuned[section][key].startswith(str(user_scenario.parent.resolve())), (section, key)
    back = load_scenario(out.with_suffix(".toml"), plugins=[_plugin(user_scenario)])
    assert type(back.path.shape).__name__ == "Hook" and back.path.shape.radius == 0.06
    assert type(back.controller).__name__ == "HalfPD" and type(back.sensor).__name__ == "LaggedRate"


def test_a_user_path_key_is_checked_by_its_class(user_scenario):
    with pytest.raises(ScenarioError, match=r"s.toml: \[path\] points: not a key of kind = 'user_plugins.py:Hook'; "
                                            r"kind = 'user_plugins.py:Hook' takes .*center, radius, sweep, tool_rpy$"):
        load_scenario(user_scenario, {"path.points": [[0.0, 0.0, 0.0]]}, plugins=[_plugin(user_scenario)])
    with pytest.raises(ScenarioError, match=r"s.toml: \[path\] bulge: unknown key; valid: start, end, .*sweep"):
        load_scenario(user_scenario, {"path.bulge": 1.0}, plugins=[_plugin(user_scenario)])
    with pytest.raises(ScenarioError, match=r"\[path\] kind = 'user_plugins.py:Nothing': .*defines no Path class"):
        load_scenario(user_scenario, {"path.kind": "user_plugins.py:Nothing"}, plugins=[_plugin(user_scenario)])
    with pytest.raises(ScenarioError, match=r"\[path\] center has 2 values; give 3"):
        load_scenario(user_scenario, {"path.center": [0.2, 0.1]}, plugins=[_plugin(user_scenario)])


def test_a_kind_registered_from_python_is_a_scenario_choice(user_scenario, tmp_path):
    """A path class with a ``kind`` and a law registered under a name, both from Python: their names are
    valid in a scenario (the choices are the registries' own, read when the file is)."""
    from pinvsc.control import CONTROLLERS
    from pinvsc.paths import PATHS
    from pinvsc.scenario.schema import CONTROLLER_TYPES, PATH_KINDS

    user = load_scenario(user_scenario, plugins=[_plugin(user_scenario)])  # loads the user's file
    hook, law = type(user.path.shape), type(user.controller)
    saved = [(dict(r.classes), dict(r.names), list(r.aliases)) for r in (PATHS, CONTROLLERS)]
    try:
        PATHS.register(hook, "hook")
        CONTROLLERS.register(law, "half-pd")
        assert PATH_KINDS["hook"] == ("center", "radius", "sweep", "tool_rpy")  # a live view
        from pinvsc.scenario import schema

        assert "half-pd" in schema.CONTROLLER_TYPES and "half-pd" not in CONTROLLER_TYPES  # computed at access
        sc = load_scenario(user_scenario, {"path.kind": "hook", "controller.type": "half-pd"},
                           plugins=[_plugin(user_scenario)])
        assert type(sc.path.shape) is hook and type(sc.controller) is law
    finally:
        for r, (classes, names, aliases) in zip((PATHS, CONTROLLERS), saved):
            r.classes.clear(), r.classes.update(classes)
            r.names.clear(), r.names.update(names)
            r.aliases[:] = aliases
    with pytest.raises(ScenarioError, match=r"\[path\] kind = 'hook'; valid: line, .*path/to/file.py:ClassName"):
        load_scenario(user_scenario, {"path.kind": "hook"}, plugins=[_plugin(user_scenario)])


def test_a_path_class_refusal_keeps_its_cause(user_scenario):
    from pinvsc.errors import ParameterError

    with pytest.raises(ScenarioError, match=r"\[path\] radius") as info:
        load_scenario(user_scenario, {"path.kind": "circle", "path.radius": -1.0, "path.center": [0.2, 0.0, 0.1]},
                      plugins=[_plugin(user_scenario)])
    assert isinstance(info.value.__cause__, ParameterError)
