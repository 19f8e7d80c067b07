"""Issue 21, item 2: one set of physical rules for drives and friction, the same verdict everywhere.

The rules are docs/urdf-drive-format.md, "Physical rules of drives and friction"
(``pinvsc.model.drives.DRIVE_RULES``, ``FRICTION_RULES``, ``EMF_TOLERANCE``). Each
value is tried in a URDF, in a scenario (``--set drives.joints.NAME.FIELD=...``,
the overrides ``load_scenario`` takes) and through the API, and must be refused
(a ``pinvsc.errors`` exception naming the element or key and the range) or
accepted alike.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinvsc
from pinvsc import DCMotor, Friction
from pinvsc.errors import DriveError, JointLimitError, ModelError, PinvscError, ScenarioError
from pinvsc.model.drives import DRIVE_RULES, FRICTION_RULES
from pinvsc.model.robot import load_robot
from pinvsc.scenario.build import build_arm
from pinvsc.scenario.files import load_scenario
from pinvsc.scenario.schema import bundled_scenario

PAPER = pinvsc.paper_arm_urdf().read_text()
GOOD = dict(gear_ratio=990.0, rotor_inertia=1.1e-6, resistance=1.25, inductance=4.3e-3,
            torque_constant=0.00226, back_emf_constant=0.00226, voltage_limit=24.0)  # the bundled motor 1
KT = GOOD["torque_constant"]
T1 = PAPER.index('<transmission name="transmission1">')
J1 = PAPER.index('<joint name="joint1"')


def _urdf(tmp_path, old: str, new: str, start: int = 0):
    """The paper arm with the first ``old`` after ``start`` replaced by ``new``."""
    i = PAPER.index(old, start)
    path = tmp_path / "arm.urdf"
    path.write_text(PAPER[:i] + new + PAPER[i + len(old):])
    return path


def _urdf_drive(tmp_path, values: dict):
    """The paper arm with joint 1's drive fields set to ``values``."""
    text = PAPER
    for field, value in values.items():
        if field in ("gear_ratio", "rotor_inertia"):
            pattern = rf'(<drake:{field} value=")[^"]*(")'
        else:
            pattern = rf'({field}=")[^"]*(")'
        head, tail = text[:T1], text[T1:]
        text = head + re.sub(pattern, rf"\g<1>{value!r}\g<2>", tail, count=1)
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return path


def _verdict(fn) -> str | None:
    """None when ``fn()`` is accepted, the message of the PinvscError when refused (anything else fails)."""
    try:
        fn()
    except PinvscError as exc:
        return str(exc)
    return None


def _scenario(overrides: dict):
    sc = load_scenario(bundled_scenario(), overrides)
    return build_arm(sc.arm, sc.source)


def _drive_cases():
    cases = []
    for field, (lo, hi, _) in DRIVE_RULES.items():
        below = lo / 2 if lo > 0 else -1e-9
        for value, ok in ((lo, True), (hi, True), (below, False), (hi * 2, False), (1e-300, lo == 0),
                          (1e300, False)):
            if field == "rotor_inertia" and value == hi:
                continue  # N^2 J_m <= 1e12 refuses 300^2 x 1e6 (tested on its own)
            cases.append((field, value, ok))
    return cases


@pytest.mark.parametrize("field, value, ok", _drive_cases())
def test_a_drive_value_gets_the_same_verdict_in_urdf_scenario_and_api(tmp_path, field, value, ok):
    values = {field: value}
    if field in ("torque_constant", "back_emf_constant"):  # both: K_e = K_t is a rule of its own
        values = {"torque_constant": value, "back_emf_constant": value}
    api = _verdict(lambda: DCMotor(**{**GOOD, **values}))
    given = _verdict(lambda: load_robot(pinvsc.paper_arm_urdf(), drives={"joint1": values}))
    urdf = _verdict(lambda: load_robot(_urdf_drive(tmp_path, values)))
    scenario = _verdict(lambda: _scenario({f"drives.joints.joint1.{k}": v for k, v in values.items()}))
    verdicts = {"api": api, "drives=": given, "urdf": urdf, "scenario": scenario}
    if ok:
        assert all(v is None for v in verdicts.values()), verdicts
        return
    lo, hi, unit = DRIVE_RULES[field]
    for where, message in verdicts.items():
        assert message is not None, (where, "silently accepted")
        named = any(f"{k}={value!r}" in message for k in values)  # K_t and K_e have the same range
        assert named and f"[{lo:g}, {hi:g}]" in message, (where, message)
    assert "transmission 'transmission1'" in urdf
    assert "[drives.joints.joint1]" in scenario and "joint1" in given


def test_k_e_far_below_k_t_is_refused_everywhere(tmp_path):
    """K_e = 1e-300 with K_t = 0.00226 made energy from nothing; so does any K_e / K_t beyond 10 %."""
    for k_e in (1e-300, 1e-9, 0.5 * KT, 2 * KT):
        with pytest.raises(DriveError, match="back_emf_constant"):
            DCMotor(**{**GOOD, "back_emf_constant": k_e})
        with pytest.raises(DriveError, match=r"transmission 'transmission1'.*back_emf_constant"):
            load_robot(_urdf_drive(tmp_path, {"back_emf_constant": k_e}))
        with pytest.raises(ScenarioError, match=r"\[drives.joints.joint2\].*back_emf_constant"):
            _scenario({"drives.joints.joint2.back_emf_constant": k_e})
        with pytest.raises(DriveError, match=r"joint 'joint2'.*back_emf_constant"):
            load_robot(pinvsc.paper_arm_urdf(), drives={"joint2": {"back_emf_constant": k_e}})


def test_k_e_within_ten_percent_of_k_t_is_accepted(tmp_path):
    for k_e in (KT * 1.09, KT / 1.09):
        assert DCMotor(**{**GOOD, "back_emf_constant": k_e}).back_emf_constant == k_e
        arm = _scenario({"drives.joints.joint2.back_emf_constant": k_e})
        assert arm.drives[1].back_emf_constant == k_e


def test_the_ratio_error_says_where_each_value_came_from():
    """K_t from the file, K_e from the scenario: the message names the key and both sources."""
    with pytest.raises(ScenarioError) as info:
        _scenario({"drives.joints.joint2.back_emf_constant": 0.02})
    message = str(info.value)
    assert "paper_arm.toml: [drives.joints.joint2] (back_emf_constant)" in message
    assert "torque_constant from pinvsc:motor" in message and "back_emf_constant from scenario" in message
    assert f"differ by a factor {0.02 / KT:.4g}" in message


def test_a_scenario_file_is_left_as_it_was(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(bundled_scenario().read_text() + "\n[drives.joints.joint2]\nback_emf_constant = 1e-300\n")
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    with pytest.raises(ScenarioError, match="back_emf_constant"):
        load_scenario(path).build()
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before


def test_the_monte_carlo_model_error_keeps_its_independent_k_t_and_k_e():
    """``robustness --motor`` draws K_t and K_e apart on purpose: allowed there, every other rule kept."""
    base = DCMotor(**GOOD)
    drawn = DCMotor.with_model_error(base, torque_constant=KT * 1.2, back_emf_constant=KT * 0.8)
    assert (drawn.torque_constant, drawn.back_emf_constant) == (KT * 1.2, KT * 0.8)
    assert drawn.resistance == base.resistance and drawn.armature == base.armature
    with pytest.raises(DriveError, match="resistance"):
        DCMotor.with_model_error(base, resistance=1e-300)
    with pytest.raises(DriveError, match="back_emf_constant"):
        replace(base, back_emf_constant=KT * 0.8 / 1.2)


def test_the_robustness_motor_error_still_runs():
    from pinvsc.analyses.perturbation import MotorConstants

    arm = pinvsc.load_paper_arm()

    class Trial:  # what MotorConstants.apply reads and writes
        def __init__(self):
            self.arm, self.plant = arm, {}

    trial = Trial()
    MotorConstants(0.2).apply({"motor_scale": [[1.2, 0.8, 1.0]] * 3}, trial)
    assert [d.back_emf_constant / d.torque_constant for d in trial.plant["drives"]] == pytest.approx([2 / 3] * 3)


# --------------------------------------------------------------- friction
@pytest.mark.parametrize("bad", ["1e300", "1e7"])
def test_static_friction_has_the_bound_of_dynamics_friction(tmp_path, bad):
    """``<pinvsc:friction static="1e300">`` used to pass while ``<dynamics friction="1e300">`` was refused."""
    with pytest.raises(DriveError) as static:
        load_robot(_urdf(tmp_path, 'static="0.3"', f'static="{bad}"'))
    with pytest.raises(ModelError) as dynamics:
        load_robot(_urdf(tmp_path, 'friction="0.2"', f'friction="{bad}"'))
    assert "joint 'joint1' <pinvsc:friction> static" in str(static.value)
    assert "[0, 1e+06]" in str(static.value) and "[0, 1e+06]" in str(dynamics.value)
    with pytest.raises(DriveError, match=r"static=1e\+300.*\[0, 1e\+06\]"):
        Friction(coulomb=0.1, static=1e300)


@pytest.mark.parametrize("field, ok", [(f, ok) for f in FRICTION_RULES for ok in (True, False)])
def test_a_friction_value_gets_the_same_verdict_in_urdf_and_api(tmp_path, field, ok):
    lo, hi, unit = FRICTION_RULES[field]
    value = hi if ok else hi * 10
    api = _verdict(lambda: Friction(**{field: value}))
    given = _verdict(lambda: load_robot(pinvsc.paper_arm_urdf(), friction={"joint1": Friction(**{field: value})}))
    if field in ("viscous", "coulomb"):
        attr = {"viscous": "damping", "coulomb": "friction"}[field]
        old = {"viscous": 'damping="0.05"', "coulomb": 'friction="0.2"'}[field]
        text = PAPER.replace('static="0.3" ', "", 1)  # static defaults to coulomb
        path = tmp_path / "arm.urdf"
        path.write_text(text.replace(old, f'{attr}="{value!r}"', 1))
    else:
        old = {"static": 'static="0.3"', "stribeck_velocity": 'stribeck_velocity="0.05"',
               "regularization_velocity": 'regularization_velocity="0.001"'}[field]
        path = _urdf(tmp_path, old, f'{field}="{value!r}"', J1)
    urdf = _verdict(lambda: load_robot(path))
    verdicts = {"api": api, "friction=": given, "urdf": urdf}
    if ok:
        assert all(v is None for v in verdicts.values()), verdicts
    else:
        for where, message in verdicts.items():
            assert message is not None and f"[{lo:g}, {hi:g}]" in message, (where, message)


def test_a_huge_regularization_velocity_is_refused_it_would_switch_friction_off(tmp_path):
    with pytest.raises(DriveError, match=r"regularization_velocity=1e\+300.*\[1e-06, 0.1\] rad/s"):
        Friction(coulomb=0.2, regularization_velocity=1e300)
    with pytest.raises(DriveError, match="joint 'joint1' <pinvsc:friction> regularization_velocity"):
        load_robot(_urdf(tmp_path, 'regularization_velocity="0.001"', 'regularization_velocity="1e300"'))


# --------------------------------------------------------------- limits, names, attributes, inertia
@pytest.mark.parametrize("attr, value", [("effort", "1e-300"), ("effort", "1e-4"), ("velocity", "1e-300")])
def test_a_driven_joints_tiny_limit_is_refused(tmp_path, attr, value):
    old = {"effort": 'effort="40.0"', "velocity": 'velocity="2.0"'}[attr]
    with pytest.raises(JointLimitError, match=rf"joint 'joint1': <limit {attr}=.*must be >="):
        load_robot(_urdf(tmp_path, old, f'{attr}="{value}"', J1))


def test_an_empty_joint_name_is_refused(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(PAPER.replace('"joint3"', '""'))
    with pytest.raises(ModelError, match="a <joint> has name='': every joint needs a non-empty name"):
        load_robot(path)


@pytest.mark.parametrize("old, new, fragments", [
    ("<pinvsc:motor resistance=", '<pinvsc:motor resistence="1.0" resistance=',
     ["<pinvsc:motor>: unknown attributes ['resistence']", "valid: resistance, inductance"]),
    ("<pinvsc:friction static=", '<pinvsc:friction statik="1" static=',
     ["joint 'joint1' <pinvsc:friction>: unknown attributes ['statik']", "valid: static, stribeck_velocity"]),
    ('<drake:gear_ratio value="990"/>', '<drake:gear_ratio value="990" unit="rad"/>',
     ["<drake:gear_ratio>: unknown attributes ['unit']; valid: value"]),
    ('<drake:gear_ratio value="990"/>', '<drake:gear_ratio value="990"/><drake:gear_ratio value="30"/>',
     ["has 2 <drake:gear_ratio> elements; give one"]),
    ("<pinvsc:friction static=", '<pinvsc:friction/><pinvsc:friction static=',
     ["joint 'joint1' has 2 <pinvsc:friction> elements"]),
    ('<dynamics damping="0.05" friction="0.2"/>', '<dynamics damping="0.05" friction="0.2"/><pinvsc:motor/>',
     ["<pinvsc:motor> in <joint>: <pinvsc:motor> belongs in a <actuator>"]),
    ('<dynamics damping="0.05" friction="0.2"/>', '<dynamics damping="0.05" friction="0.2"/><pinvsc:frictoin/>',
     ["<pinvsc:frictoin> in <joint>: unknown pinvsc element", "<pinvsc:friction> in <joint>"]),
])
def test_unknown_or_misplaced_drive_attributes_and_elements_are_refused(tmp_path, old, new, fragments):
    with pytest.raises(DriveError) as info:
        load_robot(_urdf(tmp_path, old, new))
    for fragment in fragments:
        assert fragment in str(info.value), (fragment, str(info.value))


def test_a_round_off_inertia_on_a_massless_frame_is_zero(tmp_path):
    """``ixy = 1e-300`` with mass 0 was refused; it is round-off, not an inertia."""
    massless = '<mass value="0.62"/>'
    zero = '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'
    i = PAPER.index(massless)
    j = PAPER.index(zero, i)
    path = tmp_path / "arm.urdf"
    path.write_text(PAPER[:i] + '<mass value="0"/>' + PAPER[i + len(massless):j]
                    + zero.replace('ixy="0"', 'ixy="1e-300"') + PAPER[j + len(zero):])
    assert load_robot(path).nv == 3
    path.write_text(PAPER[:j] + zero.replace('ixy="0"', 'ixy="1e-300"') + PAPER[j + len(zero):])
    assert load_robot(path).nv == 3  # and on a body with mass
    path.write_text(PAPER[:i] + '<mass value="0"/>' + PAPER[i + len(massless):j]
                    + zero.replace('ixy="0"', 'ixy="1e-3"') + PAPER[j + len(zero):])
    with pytest.raises(ModelError, match="needs mass > 0"):
        load_robot(path)  # a real inertia on a massless frame is still refused


def test_zero_inductance_is_allowed_in_urdf_scenario_and_api(tmp_path):
    assert DCMotor(**{**GOOD, "inductance": 0.0}).inductance == 0.0
    assert load_robot(_urdf_drive(tmp_path, {"inductance": 0.0})).drives[0].inductance == 0.0
    assert _scenario({"drives.joints.joint1.inductance": 0.0}).drives[0].inductance == 0.0
    assert _scenario({"drives.inductance": 0.0}).drives[2].inductance == 0.0
    with pytest.raises(ScenarioError, match=r"\[drives\] inductance = -1.0.*\[0, 1e\+06\] H"):
        _scenario({"drives.inductance": -1.0})


# --------------------------------------------------------------- fuzz with a strict oracle
# joint 1's drive and friction values in the paper arm, and where each is written in the file
JOINT1 = dict(GOOD, viscous=0.05, coulomb=0.2, static=0.3, stribeck_velocity=0.05, regularization_velocity=0.001)
FRICTION_ATTR = {"viscous": "damping", "coulomb": "friction"}  # <dynamics> attributes
EDGES = sorted({v for lo, hi, _ in list(DRIVE_RULES.values()) + list(FRICTION_RULES.values())
                for v in (lo, hi, lo * (1 - 1e-9), hi * (1 + 1e-9), 1e-300, 1e300, -1.0, -0.0, 0.0, 5e-324)})


def _expected_ok(v: dict) -> bool:
    """The documented rules, written again here: each range, N^2 J_m <= 1e12, K_e within 10 % of K_t, F_s >= F_c."""
    rules = {**DRIVE_RULES, **FRICTION_RULES}
    if not all(rules[k][0] <= v[k] <= rules[k][1] for k in rules):
        return False
    k_t, k_e = v["torque_constant"], v["back_emf_constant"]
    return (v["gear_ratio"] ** 2 * v["rotor_inertia"] <= 1e12 and max(k_t, k_e) <= 1.1 * min(k_t, k_e)
            and v["static"] >= v["coulomb"])


def _urdf_with(values: dict) -> str:
    text = PAPER
    j1, t1 = text.index('<joint name="joint1"'), text.index('<transmission name="transmission1">')
    for k, value in values.items():
        if k in ("gear_ratio", "rotor_inertia"):
            pattern, start = rf'(<drake:{k} value=")[^"]*(")', t1
        elif k in DRIVE_RULES:
            pattern, start = rf'(\b{k}=")[^"]*(")', t1
        else:
            pattern, start = rf'(\b{FRICTION_ATTR.get(k, k)}=")[^"]*(")', j1
        text = text[:start] + re.sub(pattern, lambda m: f"{m.group(1)}{value!r}{m.group(2)}", text[start:], count=1)
    return text


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.dictionaries(st.sampled_from(sorted(JOINT1)),
                             st.one_of(st.sampled_from(EDGES), st.floats(-1e308, 1e308, allow_nan=False),
                                       st.floats(1e-13, 1e7)), min_size=1, max_size=2))
def test_fuzz_a_drive_or_friction_value_loads_exactly_when_the_rules_allow_it(tmp_path, edits):
    """URDF values of joint 1's drive and friction: never a stray exception, never a silent acceptance;
    the API (DCMotor, Friction) and a scenario's ``--set drives.joints.joint1.FIELD`` give the same verdict."""
    path = tmp_path / "fuzz.urdf"
    path.write_text(_urdf_with(edits))
    values = {**JOINT1, **edits}
    expected = _expected_ok(values)
    api = _verdict(lambda: (DCMotor(**{k: values[k] for k in DRIVE_RULES}),
                            Friction(**{k: values[k] for k in FRICTION_RULES})))
    assert (api is None) == expected, (edits, api)
    if set(edits) <= set(DRIVE_RULES):
        scenario = _verdict(lambda: _scenario({f"drives.joints.joint1.{k}": v for k, v in edits.items()}))
        assert (scenario is None) == expected, (edits, scenario)
    try:
        arm = load_robot(path)
    except PinvscError as exc:
        assert not expected, (edits, str(exc))
        assert any(k in str(exc) or FRICTION_ATTR.get(k, "-") in str(exc) for k in edits), (edits, str(exc))
        return
    assert expected, (edits, "silently accepted")
    assert arm.drives[0].torque_constant == {**JOINT1, **edits}["torque_constant"]


def test_icub_with_round_off_inertias_loads():
    """example-robot-data's iCub has 1.3 kg links with inertia values of 1e-35 and 1e-18 (round-off); refused before."""
    from pinvsc.model.loading import example_robot
    from pinvsc.model.urdf import read_xml
    from pinvsc.model.validation import check_urdf

    urdf, dirs = example_robot("icub")
    check_urdf(read_xml(urdf, dirs))  # raised "link 'head' ... not positive semi-definite"


def test_an_auto_drive_that_breaks_a_rule_names_the_joint(tmp_path):
    """A velocity limit of 1e6 rad/s sizes a rotor of 5e-14 kg m^2 by the auto rule: refused, naming the joint."""
    path = _urdf(tmp_path, 'velocity="3.0"', 'velocity="1e6"', PAPER.index('<joint name="joint3"'))
    with pytest.raises(DriveError, match=r"joint 'joint3': --drives auto from effort=10, velocity=1e\+06: "
                                         r"drive rotor_inertia=.*\[1e-12, 1e\+06\]"):
        load_robot(path, drives="auto")
    assert load_robot(pinvsc.paper_arm_urdf(), drives="auto").nv == 3


@pytest.mark.parametrize("setting, fragment", [
    ("drives.joints.joint2.back_emf_constant=1e-9", "[drives.joints.joint2] back_emf_constant = 1e-09"),
    ("drives.joints.joint2.back_emf_constant=0.02", "[drives.joints.joint2] (back_emf_constant): joint 'joint2'"),
    ("drives.joints.joint1.rotor_inertia=1e-300", "[drives.joints.joint1] rotor_inertia = 1e-300"),
])
def test_the_cli_set_refuses_an_impossible_drive_and_writes_nothing(tmp_path, monkeypatch, capsys, setting, fragment):
    from pinvsc.cli.parser import main

    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--horizon", "0.05", "--set", setting, "--out", "sim"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pinvsc: error: ") and fragment in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []
