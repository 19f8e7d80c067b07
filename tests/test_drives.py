"""Tests of pinvsc.model.drives: DCMotor validation and the friction model."""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import pinvsc
from pinvsc.model.drives import DCMotor, DriveArrays, Friction, FrictionArrays, friction_torque
from pinvsc.errors import DriveError, PinvscError

SETTINGS = settings(max_examples=50, deadline=None)

GOOD = dict(
    gear_ratio=300.0,
    rotor_inertia=3.0e-6,
    resistance=1.0,
    inductance=2.0e-4,
    torque_constant=0.012,
    back_emf_constant=0.012,
    voltage_limit=24.0,
)


@pytest.fixture(scope="module")
def arm():
    return pinvsc.load_paper_arm()


def reference_friction(v, bv, fc, fs, vs, veps):
    """The documented formula, written independently of the library."""
    return bv * v + (fc + (fs - fc) * np.exp(-((v / vs) ** 2))) * np.tanh(v / veps)


# --------------------------------------------------------------- DCMotor
def test_dcmotor_valid_and_armature():
    m = DCMotor(**GOOD)
    assert m.armature == pytest.approx(300.0**2 * 3.0e-6)
    assert DCMotor.from_dict(GOOD) == m
    assert asdict(m) == GOOD


def test_dcmotor_inductance_zero_allowed():
    assert DCMotor(**{**GOOD, "inductance": 0.0}).inductance == 0.0


def test_dcmotor_coerces_numbers():
    m = DCMotor(**{**GOOD, "gear_ratio": 100, "resistance": "2.5"})
    assert isinstance(m.gear_ratio, float) and m.gear_ratio == 100.0
    assert m.resistance == 2.5


@pytest.mark.parametrize(
    "field",
    ["gear_ratio", "rotor_inertia", "resistance", "torque_constant", "back_emf_constant", "voltage_limit"],
)
@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, math.nan])
def test_dcmotor_rejects_non_positive(field, value):
    with pytest.raises(DriveError, match=field):
        DCMotor(**{**GOOD, field: value})


@pytest.mark.parametrize("value", [-1e-9, math.inf, math.nan])
def test_dcmotor_rejects_bad_inductance(value):
    with pytest.raises(DriveError, match="inductance"):
        DCMotor(**{**GOOD, "inductance": value})


def test_dcmotor_rejects_non_number():
    with pytest.raises(DriveError, match="resistance"):
        DCMotor(**{**GOOD, "resistance": "one ohm"})
    with pytest.raises(DriveError, match="gear_ratio"):
        DCMotor(**{**GOOD, "gear_ratio": None})


def test_dcmotor_from_dict_unknown_and_missing_keys():
    spec = {**GOOD, "gear": 3.0}
    del spec["resistance"]
    with pytest.raises(DriveError) as info:
        DCMotor.from_dict(spec, where="my spec")
    msg = str(info.value)
    assert "my spec" in msg and "'gear'" in msg and "'resistance'" in msg
    assert issubclass(DriveError, PinvscError)


@SETTINGS
@given(
    n=st.floats(1e-3, 1e4),
    jm=st.floats(1e-9, 1e-2),
)
def test_dcmotor_armature_property(n, jm):
    m = DCMotor(**{**GOOD, "gear_ratio": n, "rotor_inertia": jm})
    assert m.armature == pytest.approx(n * n * jm, rel=1e-14)


def test_drive_arrays_stack():
    a, b = DCMotor(**GOOD), DCMotor(**{**GOOD, "gear_ratio": 100.0})
    arr = DriveArrays.stack([a, b])
    np.testing.assert_array_equal(arr.gear_ratio, [300.0, 100.0])
    np.testing.assert_array_equal(arr.resistance, [1.0, 1.0])


# --------------------------------------------------------------- Friction
def test_friction_defaults_and_validation():
    f = Friction(viscous=0.1, coulomb=0.2)
    assert f.static == 0.2
    for kwargs, field in [
        (dict(viscous=-0.1), "viscous"),
        (dict(coulomb=-0.1), "coulomb"),
        (dict(coulomb=0.3, static=0.2), "static"),
        (dict(stribeck_velocity=0.0), "stribeck_velocity"),
        (dict(regularization_velocity=-1.0), "regularization_velocity"),
        (dict(viscous=math.nan), "viscous"),
    ]:
        with pytest.raises(DriveError, match=field):
            Friction(**kwargs)


friction_params = st.builds(
    lambda bv, fc, extra, vs, veps: Friction(bv, fc, fc + extra, vs, veps),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(1e-3, 0.5),
    st.floats(1e-4, 1e-2),
)


def _one(fr: Friction) -> FrictionArrays:
    return FrictionArrays.stack([fr])


@SETTINGS
@given(fr=friction_params, v=st.floats(-10, 10))
def test_friction_matches_documented_formula(fr, v):
    got = friction_torque(_one(fr), np.array([v]))[0]
    ref = reference_friction(
        v, fr.viscous, fr.coulomb, fr.static, fr.stribeck_velocity, fr.regularization_velocity
    )
    assert got == pytest.approx(ref, rel=1e-12, abs=1e-15)


@SETTINGS
@given(fr=friction_params, v=st.floats(-10, 10))
def test_friction_zero_at_rest_and_odd(fr, v):
    arr = _one(fr)
    assert friction_torque(arr, np.array([0.0]))[0] == 0.0
    pos = friction_torque(arr, np.array([v]))[0]
    neg = friction_torque(arr, np.array([-v]))[0]
    assert pos == -neg
    # opposes motion: same sign as v
    assert pos * v >= 0


@SETTINGS
@given(fr=friction_params, speed=st.floats(1.0, 100.0), sign=st.sampled_from([-1.0, 1.0]))
def test_friction_sliding_limit(fr, speed, sign):
    # for |v| >> v_s (and >> v_eps) friction is viscous + Coulomb
    v = sign * max(speed, 20 * fr.stribeck_velocity)
    got = friction_torque(_one(fr), np.array([v]))[0]
    assert got == pytest.approx(fr.viscous * v + fr.coulomb * np.sign(v), rel=1e-9, abs=1e-12)


def test_friction_breakaway_near_static():
    fr = Friction(viscous=0.0, coulomb=0.2, static=0.3, stribeck_velocity=0.05, regularization_velocity=1e-4)
    # well past v_eps, well below v_s, friction is close to the static value
    got = friction_torque(_one(fr), np.array([2e-3]))[0]
    assert got == pytest.approx(0.3, rel=2e-3)


@SETTINGS
@given(
    v=st.integers(1, 8).flatmap(
        lambda k: arrays(np.float64, (k, 3), elements=st.floats(-5, 5, allow_nan=False))
    )
)
def test_arm_friction_vectorised(arm, v):
    out = arm.friction(v)
    assert out.shape == v.shape
    ref = np.empty_like(v)
    for j, fr in enumerate(arm.frictions):
        ref[:, j] = reference_friction(
            v[:, j], fr.viscous, fr.coulomb, fr.static, fr.stribeck_velocity, fr.regularization_velocity
        )
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-15)
    # row by row equals the batch
    np.testing.assert_array_equal(np.array([arm.friction(row) for row in v]), out)


def test_arm_friction_from_urdf(arm):
    # values of paper_arm.urdf's <dynamics> and <pinvsc:friction>
    assert [f.viscous for f in arm.frictions] == [0.05, 0.05, 0.01]
    assert [f.coulomb for f in arm.frictions] == [0.2, 0.15, 0.05]
    assert [f.static for f in arm.frictions] == [0.3, 0.2, 0.08]
    assert [f.stribeck_velocity for f in arm.frictions] == [0.05] * 3
    assert [f.regularization_velocity for f in arm.frictions] == [0.001] * 3
