"""Scenario files: the bundled paper scenario is the paper's set-up, every
key is checked where the file enters, overrides reach the right field, and
`init` writes a scenario that runs as written."""

from __future__ import annotations

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import PinvscError, ScenarioError
from pinvsc.scenario import bundled_scenario, load_scenario
from pinvsc.scenario_build import build_arm, build_controller, build_reference, optimize_kwargs, sim_kwargs

PAPER_TEXT = bundled_scenario().read_text()


def _write(tmp_path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_paper_scenario_is_the_papers_setup(arm, ref):
    sc = load_scenario(bundled_scenario())
    a = build_arm(sc)
    r = build_reference(sc, a)
    assert a.drives == arm.drives and a.sim_settings == arm.sim_settings
    np.testing.assert_allclose(r.q_knots, ref.q_knots, atol=1e-12)
    np.testing.assert_allclose(r.rotation, ref.rotation, atol=1e-12)
    assert r.duration == ref.duration
    assert build_controller(sc) == pinvsc.paper_vsc("sat")
    assert sim_kwargs(sc) == {}
    kw = optimize_kwargs(sc)
    assert kw["criterion"] == "ITAE" and kw["bounds"] == {"lam": (1.0, 200.0), "gamma": (0.2, 12.0)}


@pytest.mark.parametrize("edit, match", [
    (("[path]", "[paths]"), r"unknown section \[paths\]; valid: \[arm\]"),
    (('duration = 4.44', 'duraton = 4.44'), r"\[path\] duraton: unknown key; valid: start, end"),
    (('duration = 4.44', 'duration = -1.0'), r"\[path\] duration = -1.0 must be a finite number > 0"),
    (('duration = 4.44', 'duration = "soon"'), r"\[path\] duration = 'soon' must be a finite number"),
    (('profile = "trapezoid"', 'profile = "cubic"'), r"\[path\] profile = 'cubic'; valid: trapezoid, quintic"),
    (('q0 = [1.23, -2.46, -0.34]', 'q0 = [1.23, -2.46]'), r"\[path\] q0 has 2 values; give 3"),
    (('switch = "sat"', 'switch = "tanh"'), r"\[controller\] switch = 'tanh'; valid: sat, sign"),
    (('lam = 13.74', 'lamda = 13.74'), r"\[controller\] lamda: not a parameter of VSC; valid: lam, gamma"),
    (('type = "vsc"', 'type = "lqr"'), r"\[controller\] type = 'lqr'; valid: vsc, pd, super-twisting"),
    (('criterion = "ITAE"', 'criterion = "MSE"'), r"\[optimize\] criterion = 'MSE'; valid: IAE, ISE, ITAE, ITSE"),
    (('urdf = "paper_arm"', 'urdf = "no_such_robot"'), r"\[arm\] urdf = 'no_such_robot': no such file .* robots: "),
    (('urdf = "paper_arm"', 'urdf = "missing.urdf"'), r"\[arm\] urdf = 'missing.urdf': no such file"),
    (('tool_frame = "tool"', 'tool_frame = "flange"'), r"flange"),
    (("[simulation]", "[simulation]\nsubsteps = 2.5"), r"\[simulation\] substeps = 2.5 must be a whole number"),
    (("[arm]", "[drives.joints.joint9]\ngear_ratio = 3.0\n[arm]"), r"\[drives.joints\] joint9: no such driven joint"),
    (("[arm]", "[drives]\ngear_ratio = 3.0\nohm = 1\n[arm]"), r"\[drives\] ohm: unknown key; valid: gear_ratio"),
])
def test_a_bad_field_is_an_error_naming_it(tmp_path, edit, match):
    old, new = edit
    assert old in PAPER_TEXT
    path = _write(tmp_path, PAPER_TEXT.replace(old, new, 1))
    with pytest.raises(PinvscError, match=match):
        sc = load_scenario(path)
        build_reference(sc, build_arm(sc))
        build_controller(sc)
        optimize_kwargs(sc)


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="is not valid TOML"):
        load_scenario(_write(tmp_path, "[arm\nurdf = 1"))
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match=r"\[arm\] urdf is required"):
        load_scenario(_write(tmp_path, "[arm]\ntool_frame = 'tool'\n"))


def test_overrides_reach_nested_fields(tmp_path):
    sc = load_scenario(bundled_scenario(), {"controller.lam": 20.0, "path.duration": 3.0,
                                            "drives.joints.joint2.gear_ratio": 100.0,
                                            "simulation.sample_period": 5e-4})
    arm = build_arm(sc)
    assert build_controller(sc).lam == 20.0 and build_reference(sc, arm).duration == 3.0
    assert arm.drives[1].gear_ratio == 100.0 and arm.drives[0].gear_ratio != 100.0
    assert sim_kwargs(sc) == {"sample_period": 5e-4}


def test_bare_urdf_without_drives_says_how_to_get_them(tmp_path):
    text = PAPER_TEXT.replace('urdf = "paper_arm"', 'urdf = "ur5"').replace('tool_frame = "tool"', 'tool_frame = "tool0"')
    sc = load_scenario(_write(tmp_path, text))
    with pytest.raises(ScenarioError, match=r"no drive: .* `pinvsc init --urdf FILE --tool-frame NAME --drives auto"):
        build_arm(sc)


def test_init_writes_a_scenario_that_runs(tmp_path):
    out = tmp_path / "sub" / "paper.toml"
    (tmp_path / "sub" / "urdf").mkdir(parents=True)
    urdf = tmp_path / "sub" / "urdf" / "arm.urdf"
    urdf.write_text(pinvsc.paper_arm_urdf().read_text())
    lines = []
    pinvsc.init_scenario(str(urdf), "tool", out, log=lines.append)
    assert "wrote" in lines[-1]
    sc = load_scenario(out)
    arm = build_arm(sc)
    ref = build_reference(sc, arm)
    res = pinvsc.simulate(arm, ref, build_controller(sc), **sim_kwargs(sc))
    m = res.metrics()
    assert not m["diverged"] and m["ew_max_mm"] < 10 and m["chattering_max_hz"] < 50
    # a URDF inside the scenario's folder is written relative to it: the pair moves together
    assert sc.section("arm")["urdf"] == "urdf/arm.urdf"
    # no half-written trial file is left beside it
    assert sorted(p.name for p in out.parent.iterdir()) == ["paper.toml", "urdf"]


def test_auto_drives_follow_the_documented_rule():
    from pinvsc.autodrive import auto_drive

    d = auto_drive(effort=150.0, velocity=3.15)
    assert d.gear_ratio == 190.0  # 600 rad/s / 3.15 rad/s, rounded
    assert d.back_emf_constant == d.torque_constant
    assert d.back_emf_constant * d.gear_ratio * 3.15 == pytest.approx(0.7 * 48.0, rel=1e-3)
    stall = d.gear_ratio * d.torque_constant * d.voltage_limit / d.resistance
    assert stall == pytest.approx(150.0, rel=1e-3)
    assert d.inductance / d.resistance == pytest.approx(1e-3, rel=1e-2)
    assert d.resistance * d.rotor_inertia / (d.torque_constant * d.back_emf_constant) == pytest.approx(5e-3, rel=1e-2)
    assert auto_drive(effort=20.0, velocity=0.2).gear_ratio == 300.0  # kept within [5, 300]
