import numpy as np
import pytest

import pinvsc
from pinvsc.errors import ChoiceError, ParameterError, TrajectoryError
from pinvsc.paths.reference import PAPER_Q0, time_scaling


@pytest.mark.parametrize("profile", ["trapezoid", "quintic"])
def test_time_scaling_consistent(profile):
    tau = np.linspace(0, 1, 20001)
    s, sd, sdd = time_scaling(tau, profile)
    assert s[0] == 0 and s[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(np.gradient(s, tau)[1:-1], sd[1:-1], atol=2e-3)
    assert np.all(np.diff(s) >= 0)


def test_paper_reference_on_the_line(arm, ref):
    r = ref.sample(np.linspace(0, ref.duration, 3001))
    np.testing.assert_allclose(r["x"][:, 0], 0.2)
    np.testing.assert_allclose(r["x"][[0, -1], 2], [0.0, 0.4], atol=1e-12)
    # IK is exact: FK of q_r is the line
    np.testing.assert_allclose(arm.tool_position(r["q"]), r["x"], atol=1e-9)
    # tool orientation constant (tool pointing down)
    np.testing.assert_allclose(r["q"].sum(axis=1), -np.pi / 2, atol=1e-9)
    # motor references
    np.testing.assert_allclose(r["theta"], r["q"] * arm.gear_ratios)
    # qd_r is the derivative of q_r, and J qd_r = xd
    t = r["t"]
    np.testing.assert_allclose(np.gradient(r["q"], t, axis=0)[2:-2], r["qd"][2:-2], atol=2e-3)
    J = np.stack([arm.tool_jacobian(q)[:3] for q in r["q"]])
    np.testing.assert_allclose(np.einsum("tij,tj->ti", J, r["qd"]), r["xd"], atol=1e-6)
    assert ref.duration == 4.44


def test_held_after_duration(ref):
    r = ref.sample(np.array([ref.duration, ref.duration + 1.0]))
    np.testing.assert_allclose(r["q"][0], r["q"][1])
    assert np.all(r["qd"][1] == 0)


def test_shortest_duration_is_tight(arm):
    T = pinvsc.shortest_duration(arm, (0.2, 0, 0), (0.2, 0, 0.4), q0=PAPER_Q0)
    pinvsc.line_reference(arm, (0.2, 0, 0), (0.2, 0, 0.4), T * 1.01, q0=PAPER_Q0)
    with pytest.raises(TrajectoryError, match="velocity limit") as info:
        pinvsc.line_reference(arm, (0.2, 0, 0), (0.2, 0, 0.4), T * 0.9, q0=PAPER_Q0)
    assert "joint" in str(info.value) and "t =" in str(info.value)


def test_acceleration_limit_names_joint(arm):
    with pytest.raises(TrajectoryError, match="acceleration limit"):
        pinvsc.line_reference(arm, (0.2, 0, 0), (0.2, 0, 0.4), 4.44, q0=PAPER_Q0,
                              acceleration_limits=0.01)


@pytest.mark.parametrize("duration", [0.0, -1.0, np.inf, "soon"])
def test_bad_duration(arm, duration):
    with pytest.raises(ParameterError, match="duration"):
        pinvsc.line_reference(arm, (0.2, 0, 0), (0.2, 0, 0.4), duration)


def test_unreachable_line(arm):
    with pytest.raises(TrajectoryError) as info:
        pinvsc.line_reference(arm, (0.2, 0, 0), (0.2, 0, 0.9), 4.44, q0=PAPER_Q0)
    msg = str(info.value)
    assert "workspace" in msg and "point" in msg


def test_unreachable_start(arm):
    with pytest.raises(TrajectoryError, match="start point"):
        pinvsc.line_reference(arm, (1.0, 0, 0), (0.2, 0, 0.4), 4.44, q0=PAPER_Q0)


def test_singularity_detected(arm):
    # a line through the fully stretched arm (q2 = 0): reach 0.6 m along x
    with pytest.raises(TrajectoryError, match="singularity|workspace") as info:
        pinvsc.line_reference(arm, (0.3, 0, 0.3), (0.6, 0, 0.0), 4.44, q0=PAPER_Q0, check=False)
    assert "point" in str(info.value)


def test_bad_profile(arm):
    with pytest.raises(ChoiceError, match="quintic"):
        pinvsc.line_reference(arm, (0.2, 0, 0), (0.2, 0, 0.4), 4.44, profile="cubic")


def test_zero_length_line(arm):
    with pytest.raises(ParameterError, match="zero length"):
        pinvsc.line_reference(arm, (0.2, 0, 0), (0.2, 0, 0), 4.44)
