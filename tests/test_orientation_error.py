"""The tool orientation error e_r, its metrics and criteria, the pose error and ``space="pose"``.

e_r is checked against the exact forward kinematics (Pinocchio's frame
placement at every recorded instant), never against the expansion itself.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pinvsc
from pinvsc.errors import ChoiceError, ParameterError, ScenarioError
from pinvsc.sim.integrals import SPACES, criterion, metric_key, space_cost
from pinvsc.sim.kinematics import (contraction, exact_poses, expanded_error, residuals, rotation_angle,
                                    rotation_expansion)
from pinvsc.sim.results import TAYLOR_LIMIT

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("IAE", "ISE", "ITAE", "ITSE")
NEW_KEYS = ("er_max_deg", "er_rms_deg", "er_path_max_deg", "er_end_deg", "pose_length_m")


def exact_er(arm, q, R_ref):
    """e_r by the exact FK: the angle of R_ref^T R(q) at every instant."""
    _, R = exact_poses(arm, q)
    return rotation_angle(np.einsum("tji,tjk->tik", np.broadcast_to(R_ref, R.shape), R))


@pytest.fixture(scope="module")
def ur5():
    """The UR5 of examples/arms/ur5 (6 joints, orientation held), its line, its controller and settings,
    with a short hold; the law alone (no feedforward, no integral action), so that the tool strays
    far enough from the reference for the expansion to be checked."""
    arm, ref, ctl, settings = pinvsc.load_scenario(ROOT / "examples/arms/ur5/ur5.toml").build()
    ctl = ctl.replace(lam_i=0.0, gamma=24.0, k_sigma=np.array([0.00267, 0.00276, 0.00089, 0.00129, 0.00135, 0.000227]))
    return arm, ref.with_hold(0.2), ctl, settings.replace(feedforward="none")  # init's start of 2026-12-22


@pytest.fixture(scope="module")
def ur5_run(ur5):
    arm, ref, ctl, settings = ur5
    return pinvsc.simulate(arm, ref, ctl, settings)


# ------------------------------------------------------------------ e_r itself
def test_paper_arm_error_is_the_tool_angle_error(paper_runs):
    """The planar arm turns its tool about one axis: e_r = |q1 + q2 + q3 - (-pi/2)| exactly (the
    rotation about a fixed axis has a constant Jacobian, so the expansion has no remainder)."""
    from pinvsc.paths.reference import PAPER_TOOL_ANGLE

    for res in paper_runs.values():
        q = res.traces["q"][0]
        want = np.abs(q.sum(axis=1) - PAPER_TOOL_ANGLE)
        assert want.max() > 1e-4  # the runs do turn the tool: the check can fail
        np.testing.assert_allclose(res.er[0], want, rtol=0, atol=1e-12)


def test_ur5_run_matches_exact_fk(ur5_run):
    """A UR5 run (6 joints, a spatial wrist): the expansion's remainder is third order in the joint
    deviation; measured ~0.2 |dq|^3 rad on this arm, the tolerance |dq|^3 is five times that."""
    res = ur5_run
    q = res.traces["q"][0]
    dq = np.abs(q - res.ref["q"]).max()
    assert 1e-4 < dq < TAYLOR_LIMIT  # the expansion is what is checked, not the exact fallback
    want = exact_er(res.arm, q, res.reference.rotation)
    assert want.max() > 1e-3
    np.testing.assert_allclose(res.er[0], want, rtol=0, atol=dq**3)


@pytest.mark.parametrize("size", [1e-4, 1e-3, 3e-3, TAYLOR_LIMIT])
def test_expansion_remainder_is_third_order(ur5, size):
    """Random joint deviations of a given size about the UR5's reference: |e_r - exact| <= |dq|^3
    (measured: 1.5e-13, 2.8e-10, 4.0e-9 and 1.9e-7 rad, against e_r up to 1.5e-2 rad)."""
    arm, ref, _, _ = ur5
    q_ref = ref.sample(np.linspace(0.0, ref.duration, 40))["q"]
    R, J, H = rotation_expansion(arm, q_ref)
    R_ref = np.broadcast_to(ref.rotation, R.shape)
    residual = residuals(R_ref, R)
    dq = np.random.default_rng(1).normal(size=(3,) + q_ref.shape)
    dq *= size / np.abs(dq).max(axis=(1, 2), keepdims=True)
    got = expanded_error(residual, contraction(J, H), dq)
    want = np.array([exact_er(arm, q_ref + d, ref.rotation) for d in dq])
    assert want.max() > size  # the deviations turn the tool
    np.testing.assert_allclose(got, want, rtol=0, atol=size**3)


def test_far_runs_use_exact_fk(arm, ref):
    """A run that strays past TAYLOR_LIMIT gets the exact FK, for e_r as for the tool position."""
    res = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=0.0, gamma=0.0),
                          settings=arm.sim_settings.replace(horizon=1.0, initial="reference"))
    assert list(res.far_runs) == [0]
    np.testing.assert_array_equal(res.er[0], exact_er(arm, res.traces["q"][0], ref.rotation))
    assert res.er[0].max() > 0.05


def test_perfect_tracking_scores_the_references_own_residual(ur5_run):
    """q = q_ref: e_r is the reference's own residual (the spline between IK knots), under the IK's
    rotation tolerance; and the expansion at dq = 0 is that residual."""
    res = ur5_run
    perfect = replace(res, traces={**res.traces, "q": res.ref["q"][None].copy()}, _cache={})
    want = exact_er(res.arm, res.ref["q"], res.reference.rotation)
    assert perfect.er.shape == (1, res.t.size)
    assert perfect.er.max() < 1e-6
    np.testing.assert_allclose(perfect.er[0], want, rtol=0, atol=1e-12)
    assert perfect.metrics()["er_max_deg"] < np.degrees(1e-6)


def test_free_orientation_is_scored_against_the_reference_joints(ur5):
    """orientation="free": the reference rotation is the FK at q_ref(t); perfect tracking scores 0."""
    arm, ref, ctl, settings = ur5
    free = pinvsc.line_reference(arm, ref.start, ref.end, ref.duration, q0=ref.q_knots[0], orientation="free",
                                 hold=0.2)
    res = pinvsc.simulate(arm, free, ctl, settings)
    _, R_ref = exact_poses(arm, res.ref["q"])
    _, R = exact_poses(arm, res.traces["q"][0])
    want = rotation_angle(np.einsum("tji,tjk->tik", R_ref, R))
    dq = np.abs(res.traces["q"][0] - res.ref["q"]).max()
    assert want.max() > 1e-4
    np.testing.assert_allclose(res.er[0], want, rtol=0, atol=dq**3)
    perfect = replace(res, traces={**res.traces, "q": res.ref["q"][None].copy()}, _cache={})
    np.testing.assert_array_equal(perfect.er, 0.0)


def test_a_reference_rotation_trace_is_used(ur5_run):
    """``ref["R"]`` (a path's R(s(t)), orientation "follow") replaces the constant rotation: a reference
    turned by a known angle about the tool axis scores that angle under perfect tracking."""
    res = ur5_run
    T = res.t.size
    angle = np.linspace(0.0, np.radians(20.0), T)
    turn = np.array([pin.exp3(np.array([0.0, 0.0, a])) for a in angle])
    R_ref = np.einsum("ij,tjk->tik", res.reference.rotation, turn)
    perfect = replace(res, ref={**res.ref, "R": R_ref}, traces={**res.traces, "q": res.ref["q"][None].copy()},
                      _cache={})
    np.testing.assert_allclose(perfect.er[0], angle, rtol=0, atol=2e-6)
    assert perfect.metrics()["er_end_deg"] == pytest.approx(20.0, abs=1e-4)


def test_a_large_reference_residual_is_composed_exactly(ur5_run):
    """A reference rotation the joints do not follow (20 degrees about a skew axis by the end) with the run's
    own deviations: e_r against the exact FK to |dq|^3, as for a held orientation (measured 5.2e-9 rad;
    the sum phi0 + Omega alone, without the composition, is off by 2.6e-7 rad, more than |dq|^3 = 5.6e-8)."""
    res = ur5_run
    angle = np.linspace(0.0, np.radians(20.0), res.t.size)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    R_ref = np.einsum("ij,tjk->tik", res.reference.rotation, np.array([pin.exp3(a * axis) for a in angle]))
    turned = replace(res, ref={**res.ref, "R": R_ref}, _cache={})
    q = res.traces["q"][0]
    dq = np.abs(q - res.ref["q"]).max()
    want = exact_er(res.arm, q, R_ref)
    np.testing.assert_allclose(turned.er[0], want, rtol=0, atol=dq**3)
    residual_alone = exact_er(res.arm, res.ref["q"], R_ref)
    assert np.abs(want - residual_alone).max() > 1e-3  # the run's deviations do count against the turned reference


# ------------------------------------------------------------------ metrics
def test_metrics_keys_units_and_pose_error(ur5_run):
    res = ur5_run
    m = res.metrics()
    for key in NEW_KEYS + tuple(f"{c}_rot" for c in NAMES) + tuple(metric_key(c, "pose") for c in NAMES):
        assert key in m and np.isfinite(m[key]), key
    t, er, ew = res.t, res.er[0], res.ew[0]
    assert m["er_max_deg"] == pytest.approx(np.degrees(er.max()), rel=1e-12)
    assert m["er_end_deg"] == pytest.approx(np.degrees(er[-1]), rel=1e-12)
    assert m["er_path_max_deg"] <= m["er_max_deg"]
    assert m["pose_length_m"] == 0.1
    for c in NAMES:
        assert m[f"{c}_rot"] == pytest.approx(float(criterion(er, t, c)), rel=1e-12)
        ep = np.sqrt(ew**2 + (0.1 * er) ** 2)
        assert m[f"{c}_pose"] == pytest.approx(float(criterion(ep, t, c)), rel=1e-12)
        assert m[f"{c}_pose"] > m[c]  # the orientation adds to the position error


def test_pose_length_is_a_setting(ur5):
    arm, ref, ctl, settings = ur5
    short = settings.replace(horizon=0.3)
    m1 = pinvsc.simulate(arm, ref, ctl, short, record="metrics").metrics()
    m2 = pinvsc.simulate(arm, ref, ctl, short.replace(pose_length=0.5), record="metrics").metrics()
    assert m2["pose_length_m"] == 0.5
    assert m2["ITAE"] == m1["ITAE"] and m2["er_max_deg"] == m1["er_max_deg"]
    assert m2["ITAE_pose"] > m1["ITAE_pose"]


@pytest.mark.parametrize("bad", [0.0, -0.1, float("nan"), float("inf"), "0.1", True])
def test_bad_pose_length_refused(bad):
    with pytest.raises(ParameterError, match="pose_length"):
        pinvsc.SimSettings(pose_length=bad)


def test_diverged_runs_score_inf(falling):
    tight, ref, ctl = falling
    res = pinvsc.simulate(tight, ref, ctl, record="metrics")
    m = res.metrics_arrays()
    assert m["diverged"].tolist() == [False, True]
    for key in ("er_max_deg", "er_rms_deg", "er_path_max_deg", "er_end_deg", "ITAE_rot", "ITAE_pose"):
        assert np.isfinite(m[key][0]) and m[key][1] == np.inf, key
    assert m["pose_length_m"].tolist() == [0.1, 0.1]


# ------------------------------------------------------------------ spaces
def test_metric_key_and_space_cost():
    assert SPACES == ("tool", "joint", "pose")
    assert [metric_key("ITAE", s) for s in SPACES] == ["ITAE", "ITAE_joint", "ITAE_pose"]
    m = {"ITAE": np.array([1.0, 2.0]), "ITAE_joint": np.array([[1.0, 2.0, 4.0], [0.5, 0.5, 0.5]]),
         "ITAE_pose": np.array([3.0, 4.0])}
    np.testing.assert_array_equal(space_cost(m, "ITAE", "joint"), [7.0, 1.5])
    np.testing.assert_array_equal(space_cost(m, "ITAE", "joint", (0, 2)), [5.0, 1.0])
    np.testing.assert_array_equal(space_cost(m, "ITAE", "pose"), [3.0, 4.0])
    with pytest.raises(ChoiceError, match="pose"):
        metric_key("ITAE", "rotation")


def test_optimize_in_pose_space(arm, ref):
    """A short pose-space search on the paper arm: its cost is the metrics' ITAE_pose."""
    opt = pinvsc.optimize(arm, ref, pinvsc.VSC(switch="sat"), criterion="ITAE", space="pose",
                          options={"maxiter": 12, "basin_check": 0, "progress": False}, default_constraints=False)
    assert opt.space == "pose" and opt.stages[-1].space == "pose"
    assert opt.fun == opt.metrics["ITAE_pose"]
    assert opt.metrics["ITAE_pose"] > opt.metrics["ITAE"]
    assert "er_max_deg" in opt.checks


def test_pose_space_where_tool_space_applies(arm):
    from pinvsc.tuning.layouts import MixedLayout, plan

    assert [s.space for s in plan("mixed", MixedLayout(), "pose", 3, ("lam", "gamma"))] == ["joint", "pose"]
    assert [s.space for s in plan("per-loop", None, "pose", 3, ("lam", "gamma"), warm=True)] == ["pose", "pose"]
    with pytest.raises(ParameterError, match="'tool' or 'pose'"):
        plan("mixed", MixedLayout(), "joint", 3, ("lam", "gamma"))
    with pytest.raises(ParameterError, match="space='pose' does not apply"):
        plan("joint-per-loop", None, "pose", 3, ("lam", "gamma"))
    ref = pinvsc.paper_reference(arm)
    with pytest.raises(ChoiceError, match="'tool', 'joint', 'pose'"):
        pinvsc.optimize(arm, ref, space="orientation")


def test_landscape_keeps_every_space(arm, ref):
    land = pinvsc.landscape(arm, ref, x_values=[10.0, 20.0], y_values=[3.0, 6.0],
                            settings=arm.sim_settings.replace(horizon=0.5))
    for key in ("ITAE", "ITAE_joint", "ITAE_pose", "ITAE_rot", "er_max_deg"):
        assert land.metrics[key].shape == (2, 2) and np.all(np.isfinite(land.metrics[key])), key
    ctl = pinvsc.VSC(switch="sat", lam=20.0, gamma=6.0)
    m = pinvsc.simulate(arm, ref, ctl, arm.sim_settings.replace(horizon=0.5), record="metrics").metrics()
    assert land.metrics["ITAE_joint"][1, 1] == pytest.approx(sum(m["ITAE_joint"]), rel=1e-12)
    assert land.metrics["ITAE_pose"][1, 1] == pytest.approx(m["ITAE_pose"], rel=1e-12)
    assert land.argmin("ITAE_pose") in [(x, y) for x in (10.0, 20.0) for y in (3.0, 6.0)]


def test_robustness_keeps_the_orientation(arm, ref):
    rob = pinvsc.robustness(arm, ref, {"sat": pinvsc.paper_vsc("sat")}, pinvsc.Perturbations(friction=0.2), n=2,
                            progress=False, settings=arm.sim_settings.replace(horizon=0.5))
    for key in ("er_max_deg", "ITAE_pose"):
        values = rob.metrics["sat"][key]
        assert values.shape == (2,) and np.all(np.isfinite(values)) and np.all(values > 0), key
    assert len(rob.summary["sat"]["er_max_deg_p5_p50_p95"]) == 3


def test_optimize_prints_the_orientation_error():
    from pinvsc.tuning.evidence import format_block

    lines = format_block({"er_path_max_deg": 0.0123, "er_max_deg": 0.0456, "er_end_deg": 0.001, "hold_s": 1.0,
                          "search": "converged", "verdict_text": "meets"})
    assert any("e_rmax" in line and "0.0456 deg" in line and "0.0123 deg" in line for line in lines)


def test_scenario_and_command_line_take_pose(tmp_path):
    from pinvsc.cli.parser import build_parser

    text = (ROOT / "pinvsc/scenarios/paper_arm.toml").read_text()
    for space, ok in (("pose", True), ("orientation", False)):
        path = tmp_path / f"{space}.toml"
        assert 'space = "tool"' in text
        path.write_text(text.replace('space = "tool"', f'space = "{space}"', 1))
        if ok:
            assert pinvsc.load_scenario(path).optimize.kwargs["space"] == "pose"
        else:
            with pytest.raises(ScenarioError, match="pose"):
                pinvsc.load_scenario(path)
    parser = build_parser()
    assert parser.parse_args(["optimize", "--space", "pose"]).space == "pose"
    assert parser.parse_args(["landscape", "--space", "pose"]).space == "pose"


def test_the_pose_length_is_a_scenario_key(tmp_path):
    from pinvsc.errors import ScenarioError
    from pinvsc.scenario.files import load_scenario
    from pinvsc.scenario.schema import bundled_scenario

    text = bundled_scenario().read_text()
    good, bad = tmp_path / "good.toml", tmp_path / "bad.toml"
    good.write_text(text.replace("[simulation]", "[simulation]\npose_length = 0.2", 1))
    bad.write_text(text.replace("[simulation]", "[simulation]\npose_length = -0.1", 1))
    arm, ref, ctl, settings = load_scenario(good).build()
    assert settings.pose_length == 0.2
    with pytest.raises(ScenarioError, match=r"\[simulation\] pose_length"):
        load_scenario(bad)
