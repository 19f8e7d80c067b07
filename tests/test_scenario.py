"""Scenario files: the bundled paper scenario is the paper's set-up, every
key is checked where the file enters, overrides reach the right field, and
`init` writes a scenario that runs as written."""

from __future__ import annotations

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import ParameterError, PinvscError, ScenarioError
from pinvsc.scenario.files import load_scenario
from pinvsc.scenario.schema import bundled_scenario

PAPER_TEXT = bundled_scenario().read_text()


def _write(tmp_path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_paper_scenario_is_the_papers_setup(arm, ref):
    sc = load_scenario(bundled_scenario())
    a, r, ctl, settings = sc.build()
    assert a.drives == arm.drives and a.sim_settings == arm.sim_settings == settings
    np.testing.assert_allclose(r.q_knots, ref.q_knots, atol=1e-12)
    np.testing.assert_allclose(r.rotation, ref.rotation, atol=1e-12)
    assert r.duration == ref.duration
    assert ctl == sc.controller == pinvsc.paper_vsc("sat")
    assert sc.simulation == {} and sc.sensor is None
    kw = sc.optimize.kwargs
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
        load_scenario(path).build()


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
    arm, ref, ctl, settings = sc.build()
    assert ctl.lam == 20.0 and ref.duration == 3.0
    assert arm.drives[1].gear_ratio == 100.0 and arm.drives[0].gear_ratio != 100.0
    assert sc.simulation == {"sample_period": 5e-4}
    assert settings == arm.sim_settings.replace(sample_period=5e-4)


def test_bare_urdf_without_drives_says_how_to_get_them(tmp_path):
    text = PAPER_TEXT.replace('urdf = "paper_arm"', 'urdf = "ur5"').replace('tool_frame = "tool"', 'tool_frame = "tool0"')
    sc = load_scenario(_write(tmp_path, text))
    with pytest.raises(ScenarioError, match=r"'shoulder_pan_joint' has no drive value.*\[drives\].*"
                                            r"`pinvsc init --urdf FILE --tool-frame NAME --drives auto"):
        sc.build_arm()


def test_init_writes_a_scenario_that_runs(tmp_path):
    out = tmp_path / "sub" / "paper.toml"
    (tmp_path / "sub" / "urdf").mkdir(parents=True)
    urdf = tmp_path / "sub" / "urdf" / "arm.urdf"
    urdf.write_text(pinvsc.paper_arm_urdf().read_text())
    lines = []
    pinvsc.init_scenario(str(urdf), "tool", out, log=lines.append)
    assert "wrote" in lines[-1]
    sc = load_scenario(out)
    res = pinvsc.simulate(*sc.build(), sensor=sc.sensor)
    m = res.metrics()
    assert not m["diverged"] and m["ew_max_mm"] < 10 and m["chattering_max_hz"] < 50
    # a URDF inside the scenario's folder is written relative to it: the pair moves together
    assert sc.section("arm")["urdf"] == "urdf/arm.urdf"
    # no half-written trial file is left beside it
    assert sorted(p.name for p in out.parent.iterdir()) == ["paper.toml", "urdf"]


def test_auto_drives_follow_the_documented_rule():
    from pinvsc.model.autodrive import auto_drive

    d = auto_drive(effort=150.0, velocity=3.15)
    assert d.gear_ratio == 190.0  # 600 rad/s / 3.15 rad/s, rounded
    assert d.back_emf_constant == d.torque_constant
    assert d.back_emf_constant * d.gear_ratio * 3.15 == pytest.approx(0.7 * 48.0, rel=1e-3)
    stall = d.gear_ratio * d.torque_constant * d.voltage_limit / d.resistance
    assert stall == pytest.approx(150.0, rel=1e-3)
    assert d.inductance / d.resistance == pytest.approx(1e-3, rel=1e-2)
    assert d.resistance * d.rotor_inertia / (d.torque_constant * d.back_emf_constant) == pytest.approx(5e-3, rel=1e-2)
    assert auto_drive(effort=20.0, velocity=0.2).gear_ratio == 300.0  # kept within [5, 300]


# ------------------------------------------------------------ [arm] payload
def _with_payload(tmp_path, payload: str):
    return _write(tmp_path, PAPER_TEXT.replace('tool_frame = "tool"', f'tool_frame = "tool"\npayload = {payload}', 1))


def _point_mass_terms(arm, q, frame: str, mass: float, offset):
    """m J_p^T J_p and -m J_p^T g of a point mass at ``offset`` in ``frame``, J_p its point Jacobian."""
    import pinocchio as pin

    model, data = arm.model, arm.model.createData()
    fid = model.getFrameId(frame)
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, model.nv)
    r = data.oMf[fid].rotation @ np.asarray(offset, dtype=float)
    Jp = J[:3] - pin.skew(r) @ J[3:]
    return mass * Jp.T @ Jp, -mass * Jp.T @ model.gravity.linear


def test_a_payload_changes_mass_matrix_and_gravity_by_a_point_mass(tmp_path, arm):
    offset = [0.02, 0.01, -0.03]
    sc = load_scenario(_with_payload(tmp_path, f'{{ frame = "tool", mass = 0.7, offset = {offset} }}'))
    loaded = sc.build_arm()
    q = np.array([1.23, -2.46, -0.34])
    dM, dg = _point_mass_terms(arm, q, "tool", 0.7, offset)
    np.testing.assert_allclose(loaded.mass_matrix(q) - arm.mass_matrix(q), dM, atol=1e-12)
    np.testing.assert_allclose(loaded.gravity(q) - arm.gravity(q), dg, atol=1e-12)
    assert np.abs(dg).max() > 0.05  # the check is not vacuous
    assert loaded.drives == arm.drives and loaded.perturbation["payload_offset"] == offset
    # the payload travels with the arm to worker processes, under a robustness draw too
    import pickle

    twice = loaded.perturbed(payload_kg=0.2, payload_frame="wrist_mass")
    back = pickle.loads(pickle.dumps(twice))
    np.testing.assert_allclose(back.mass_matrix(q), twice.mass_matrix(q), atol=1e-12)
    # mass 0 is no payload; offset defaults to the frame's origin
    plain = load_scenario(_with_payload(tmp_path, '{ frame = "tool", mass = 0 }')).build_arm()
    np.testing.assert_allclose(plain.mass_matrix(q), arm.mass_matrix(q), atol=0)
    at_origin = load_scenario(_with_payload(tmp_path, '{ frame = "tool", mass = 0.7 }')).build_arm()
    np.testing.assert_allclose(at_origin.gravity(q) - arm.gravity(q),
                               _point_mass_terms(arm, q, "tool", 0.7, [0, 0, 0])[1], atol=1e-12)


@pytest.mark.parametrize("payload, match", [
    ('{ frame = "tool", mass = 1.0, where = 1 }', r"\[arm\] payload.where: unknown key; valid: frame, mass, offset"),
    ('{ mass = 1.0 }', r"\[arm\] payload.frame is required"),
    ('{ frame = "tool" }', r"\[arm\] payload.mass is required.*0 <= mass <= 10000"),
    ('{ frame = "tool", mass = -0.5 }',
     r"\[arm\] payload.mass = -0.5 must be a finite mass \[kg\], 0 <= mass <= 10000"),
    ('{ frame = "tool", mass = nan }', r"\[arm\] payload.mass = nan must be a finite mass"),
    ('{ frame = "tool", mass = 2e5 }', r"\[arm\] payload.mass = 200000.0 must be .* <= 10000"),
    ('{ frame = "tool", mass = "1 kg" }', r"\[arm\] payload.mass = '1 kg' must be a finite mass"),
    ('{ frame = "tool", mass = 1.0, offset = [0, 0] }', r"\[arm\] payload.offset = \[0, 0\] must be 3 finite numbers"),
    ('{ frame = "tool", mass = 1.0, offset = [0, 0, inf] }', r"\[arm\] payload.offset = inf must be a finite number"),
    ('{ frame = 3, mass = 1.0 }', r"\[arm\] payload.frame = 3 must be a frame name"),
    ('1.5', r"\[arm\] payload must be a table"),
])
def test_a_bad_payload_key_is_named_with_its_range(tmp_path, payload, match):
    with pytest.raises(ScenarioError, match=match):
        load_scenario(_with_payload(tmp_path, payload))


def test_a_payload_frame_not_in_the_model_names_the_nearest(tmp_path):
    sc = load_scenario(_with_payload(tmp_path, '{ frame = "wrist_mas", mass = 1.0 }'))
    with pytest.raises(ScenarioError,
                       match=r"\[arm\] payload.frame = 'wrist_mas': no such frame .*nearest: wrist_mass"):
        sc.build_arm()
    sc = load_scenario(_with_payload(tmp_path, '{ frame = "gripper_xyz_42", mass = 1.0 }'))
    with pytest.raises(ScenarioError, match=r"no such frame in the model; frames: universe, base_link"):
        sc.build_arm()


# ------------------------------------------------- read once, built once, info = simulate
def test_load_scenario_is_typed_and_build_reads_the_urdf_once(monkeypatch):
    import pinvsc.model.loading as loading

    sc = pinvsc.load_scenario(bundled_scenario())
    assert isinstance(sc, pinvsc.Scenario) and sc.source == bundled_scenario().resolve()
    assert sc.arm.tool_frame == "tool" and sc.path.duration == 4.44 and sc.optimize.demand_mm == 0.5
    with pytest.raises(AttributeError):
        sc.path.duration = 1.0  # frozen: checked once, never changed behind the check
    calls = []
    real = loading.build_model
    monkeypatch.setattr(loading, "build_model", lambda *a, **k: calls.append(a) or real(*a, **k))
    arm, ref, ctl, settings = sc.build()
    assert len(calls) == 1
    assert settings == arm.sim_settings and ctl == pinvsc.paper_vsc("sat") and ref.duration == 4.44


def test_drives_default_and_per_joint_tables_merge(tmp_path, arm):
    text = PAPER_TEXT.replace("[arm]", "[drives]\nvoltage_limit = 30.0\n[drives.joints.joint2]\ngear_ratio = 100.0\n"
                              "[arm]", 1)
    built = load_scenario(_write(tmp_path, text)).build_arm()
    assert [d.voltage_limit for d in built.drives] == [30.0] * 3
    assert built.drives[1].gear_ratio == 100.0 and built.drives[0].gear_ratio == arm.drives[0].gear_ratio
    assert built.drive_sources["joint1"]["voltage_limit"] == "scenario"


def test_a_sensor_section_is_the_runs_sensor(tmp_path):
    path = _write(tmp_path, PAPER_TEXT + '\n[sensor]\ncounts_per_rev = 4096\nvelocity = "filtered"\ncutoff_hz = 200.0\n')
    sc = load_scenario(path)
    assert sc.sensor == pinvsc.Sensor(counts_per_rev=4096, velocity="filtered", cutoff_hz=200.0)
    arm, ref, ctl, settings = sc.build()
    res = pinvsc.simulate(arm, ref, ctl, settings.replace(horizon=0.05), sensor=sc.sensor, record="metrics")
    assert res.sensor == sc.sensor
    with pytest.raises(ScenarioError, match=r"\[sensor\].*velocity"):
        load_scenario(path, {"sensor.velocity": "guess"})
    with pytest.raises(ScenarioError, match=r"\[sensor\] count: unknown key; valid: counts_per_rev"):
        load_scenario(path, {"sensor.count": 3})


SENSOR_FILE = """
from dataclasses import dataclass

import numpy as np
from numba import njit

from pinvsc.control import SensorModel


@njit
def scaled_rate(X, N, S, noise, period, Mt, Z, first, k):
    for j in range(X.shape[2]):
        Mt[0, k, j] = N[j] * X[0, k, j]
        Mt[1, k, j] = S[0] * N[j] * X[1, k, j]


@dataclass(frozen=True)
class ScaledRate(SensorModel):
    gain: float = 1.0

    @property
    def law(self):
        return scaled_rate

    def parameters(self, period):
        return np.array([float(self.gain)])
"""


def test_a_sensor_section_names_its_type(tmp_path, arm, ref):
    (tmp_path / "my_sensor.py").write_text(SENSOR_FILE)
    encoder = load_scenario(_write(tmp_path, PAPER_TEXT + '\n[sensor]\ntype = "encoder"\ncounts_per_rev = 1024\n'))
    assert encoder.sensor == pinvsc.Sensor(counts_per_rev=1024)
    path = _write(tmp_path, PAPER_TEXT + '\n[sensor]\ntype = "my_sensor.py:ScaledRate"\ngain = 0.5\n', "u.toml")
    mine = [str(tmp_path / "my_sensor.py")]  # opted in, as --plugin does
    sc = load_scenario(path, plugins=mine)
    assert type(sc.sensor).__name__ == "ScaledRate" and sc.sensor.gain == 0.5
    a, r, ctl, settings = sc.build()
    kw = dict(settings=settings.replace(horizon=0.05), record="metrics")
    halved = pinvsc.simulate(a, r, ctl, sensor=sc.sensor, **kw)
    exact = pinvsc.simulate(a, r, ctl, sensor=type(sc.sensor)(gain=1.0), **kw)  # the law run, exact
    perfect = pinvsc.simulate(a, r, ctl, **kw)
    assert halved.sensor is sc.sensor and not np.array_equal(halved.traces["e"], perfect.traces["e"])
    np.testing.assert_array_equal(exact.traces["e"], perfect.traces["e"])
    with pytest.raises(ScenarioError, match=r"\[sensor\] gains: unknown key; valid: gain, type"):
        load_scenario(path, {"sensor.gains": 2.0}, plugins=mine)
    with pytest.raises(ScenarioError, match=r"\[sensor\] type = 'sonar'.*encoder"):
        load_scenario(path, {"sensor.type": "sonar"}, plugins=mine)
    with pytest.raises(ScenarioError, match=r"\[sensor\] type = 'my_sensor.py:Nothing'.*defines no SensorModel"):
        load_scenario(path, {"sensor.type": "my_sensor.py:Nothing"}, plugins=mine)


# values that simulate refuses: info refuses each with the same error class
BAD_VALUES = [
    ("path.profile", '"wobbly"'), ("path.duration", "-1.0"), ("path.blend", "0"), ("path.q0", "[1.0, 2.0]"),
    ("path.offset", "[0.0, 0.0, 0.1]"), ("path.hold", "-2.0"), ("path.orientation", '"loose"'),
    ("simulation.delay", "-1"), ("simulation.sample_period", "2.0"), ("simulation.substeps", "0"),
    ("simulation.horizon", "1e-5"), ("simulation.dynamics_every", "2.5"),
    ("sensor.velocity", '"guess"'), ("sensor.noise_std", "-1.0"), ("sensor.counts_per_rev", "0"),
    ("controller.lam", '"fast"'), ("controller.switch", '"tanh"'), ("optimize.method", '"newton"'),
    ("arm.payload", '{ frame = "nowhere", mass = 1.0 }'), ("drives.joints.joint9.gear_ratio", "3.0"),
    ("arm.locked_joints", "3"), ("arm.tool_frame", '"flange"'),
    # issue 21: beyond 10x the default rule (refused before the run, by check_run), a negative search seed
    ("simulation.dynamics_every", "1000000"), ("optimize.seed", "-1"), ("optimize.popsize", "1000000000"),
    ("drives.voltage_limit", "0.01"),  # the drives cannot hold the start posture: a HoldingError in both
]


@pytest.mark.parametrize("key, value", BAD_VALUES, ids=[k for k, _ in BAD_VALUES])
def test_info_refuses_what_simulate_refuses(tmp_path, key, value):
    from pinvsc.cli.commands import cmd_info, cmd_simulate
    from pinvsc.cli.parser import build_parser

    def error(*argv):
        args = build_parser().parse_args([*argv, str(bundled_scenario()), "--set", f"{key}={value}"])
        with pytest.raises(PinvscError) as info:
            (cmd_info if argv[0] == "info" else cmd_simulate)(args)
        return type(info.value)

    assert error("info") is error("simulate", "--out", str(tmp_path / "out"))


def test_a_byte_order_mark_is_read_past(tmp_path):
    """Windows editors start UTF-8 files with a BOM: the scenario is the same one, not 'invalid TOML'."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + PAPER_TEXT.encode("utf-8"))
    assert load_scenario(path).controller == load_scenario(bundled_scenario()).controller


@pytest.mark.parametrize("locked, error, match", [
    ({"joint1": "abc"}, ScenarioError, r"\[arm\] locked_joints.joint1 = 'abc' must be a finite number"),
    (["joint1", "joint2", "joint3"], PinvscError, "locks every joint of the arm"),
    ({"joint1": 0.1, "joint2": 0.2, "joint3": 0.3}, PinvscError, "locks every joint of the arm"),
])
def test_locked_joints_are_checked(tmp_path, locked, error, match):
    text = "\n".join(line for line in PAPER_TEXT.splitlines() if not line.startswith(("q0", "tool_rpy")))
    path = _write(tmp_path, text)
    with pytest.raises(error, match=match):
        load_scenario(path, {"arm.locked_joints": locked}).build()


def test_locked_joint_positions_are_checked_by_the_api():
    with pytest.raises(ParameterError, match=r"locked_joints\['joint1'\]='abc'.*finite number"):
        pinvsc.load_paper_arm(locked_joints={"joint1": "abc"})
    with pytest.raises(ParameterError, match="locks every joint"):
        pinvsc.load_paper_arm(locked_joints=["joint1", "joint2", "joint3"])
