"""Each hint the verdict and `pinvsc optimize` print is true of the case that prints it (issue 32 item 7).

A test per hint builds the case on the paper arm (a 1.5 s line and a 1 s hold: runs of 10 ms once
compiled), checks the hint is printed, and then does what the hint says and checks its claim: the
figure it promises falls, below the constraint where it says so. Where the figures say a hint would
not help (a saturated drive: no law or model can add voltage), the test checks it is not printed, and
that it would indeed not help.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from scipy.optimize import OptimizeResult

import pinvsc
from pinvsc.control import PD, VSC, SuperTwisting
from pinvsc.model.loading import paper_arm_urdf
from pinvsc.sim.acceptance import CHATTERING_HZ, verdict
from pinvsc.tuning.evidence import optimum_warnings
from pinvsc.tuning.hints import (FEEDFORWARD, INTEGRAL_LAW, holding_effort_ratio, infeasible_message, limit_advice,
                                 limit_help, steady_error_note, what_would_help)

ARM = pinvsc.load_paper_arm()
REF = pinvsc.paper_reference(ARM, duration=1.5, hold=1.0)
SAT = pinvsc.paper_vsc("sat")  # lam 13.74, gamma 3.837, k_sigma 0.01, delta 0.05


def run(ctl, arm=ARM, ref=REF, **settings):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a LimitWarning is what some cases are about
        return pinvsc.simulate(arm, ref, ctl, arm.sim_settings.replace(**settings), record="metrics").metrics()


def hints(m, constraints, ctl, feedforward="none"):
    return what_would_help(verdict(m, constraints)["missed"], m, ctl, feedforward)


def arm_with(**changes):
    """The paper arm with other drives (``voltage_limit``) or joint1's URDF effort limit (``effort1``)."""
    if "voltage_limit" in changes:
        return pinvsc.load_paper_arm(drives={j: {"voltage_limit": changes["voltage_limit"]} for j in ARM.joint_names})
    text = re.sub(r'(<joint name="joint1".*?<limit[^>]*effort=")[^"]*', lambda m: m.group(1) + str(changes["effort1"]),
                  paper_arm_urdf().read_text(), count=1, flags=re.S)
    path = changes["tmp"] / "arm.urdf"
    path.write_text(text)
    return pinvsc.Robot.from_urdf(path, tool_frame="tool")


# ------------------------------------------------------------------ tracking
def test_a_larger_demand_is_met_at_the_figure_named():
    m = run(SAT)  # e_wmax 1.40 mm against the paper's 0.5 mm
    (said,) = [h for h in hints(m, {"ew_max_mm": 0.5}, SAT) if h.startswith("a larger demand")]
    demand = float(re.search(r"if ([0-9.]+) mm", said).group(1))
    assert demand >= m["ew_max_mm"]  # rounded up, not to the nearest: 1.4012 is 1.41, not 1.4
    assert verdict(m, {"ew_max_mm": demand})["meets_all"]


def test_model_feedforward_brings_the_error_down():
    m = run(SAT)
    assert FEEDFORWARD in hints(m, {"ew_max_mm": 0.5}, SAT)
    assert run(SAT, feedforward="model")["ew_max_mm"] < 0.5  # 1.40 -> 0.005 mm
    assert FEEDFORWARD not in hints(m, {"ew_max_mm": 0.5}, SAT, feedforward="model")  # not where it is on


def test_integral_action_removes_the_error_at_rest():
    m = run(SAT)  # at rest 0.074 mm from the target
    assert INTEGRAL_LAW in hints(m, {"ew_max_mm": 0.05}, SAT)
    assert run(SAT.replace(lam_i=100.0))["ew_end_mm"] < 0.05  # 0.074 -> 0.0003 mm
    assert INTEGRAL_LAW not in hints(m, {"ew_max_mm": 0.5}, SAT)  # at rest within the demand: nothing to remove


def test_a_slower_path_follows_closer():
    m = run(SAT)
    assert any(h.startswith("a slower path") for h in hints(m, {"ew_max_mm": 0.5}, SAT))
    slow = run(SAT, ref=pinvsc.paper_reference(ARM, duration=3.0, hold=1.0))
    assert slow["ew_path_max_mm"] < 0.5  # 1.40 -> 0.11 mm


def test_a_saturated_drive_is_told_to_get_stronger_not_a_law_or_a_model():
    weak = arm_with(voltage_limit=6.0)
    fast = pinvsc.paper_reference(weak, duration=1.2, hold=1.0)
    ctl = SAT.replace(gamma=6.0)
    m = run(ctl, weak, fast)
    said = hints(m, {"ew_max_mm": 0.5}, ctl)
    (drive,) = [h for h in said if h.startswith("a stronger drive")]
    assert f"for {m['voltage_saturation_s']:.3g} s" in drive and m["voltage_saturation_s"] > 0.1
    assert FEEDFORWARD not in said and INTEGRAL_LAW not in said
    # and indeed: the model and integral action change nothing, a 24 V drive does
    for other in (run(ctl, weak, fast, feedforward="model"), run(ctl.replace(lam_i=100.0), weak, fast)):
        assert other["ew_max_mm"] > 0.9 * m["ew_max_mm"]
    strong = arm_with(voltage_limit=24.0)
    assert run(ctl, strong, pinvsc.paper_reference(strong, duration=1.2, hold=1.0))["ew_max_mm"] < 0.05 * m["ew_max_mm"]


# ---------------------------------------------------------------- chattering
CHATTER = {"chattering_max_hz": CHATTERING_HZ}


def test_the_sign_law_is_told_to_go_continuous():
    sign = pinvsc.paper_vsc("sign")
    m = run(sign)
    assert "continuous law" in hints(m, CHATTER, sign)[0]
    assert run(SAT)["chattering_max_hz"] <= CHATTERING_HZ  # 200 -> 2 reversals/s


def test_a_boundary_layer_loop_is_told_a_smaller_k_sigma_or_a_wider_layer():
    hot = SAT.replace(k_sigma=0.1)
    m = run(hot)
    assert "a smaller k_sigma or a wider boundary layer" in hints(m, CHATTER, hot)[0]
    assert run(SAT)["chattering_max_hz"] <= CHATTERING_HZ  # k_sigma back to 0.01: 311 -> 2 /s
    assert run(hot.replace(delta=0.5))["chattering_max_hz"] < 0.9 * m["chattering_max_hz"]  # a wider layer helps


def test_a_pd_is_told_smaller_gains():
    hot = PD(kp=50.0, kd=2.0)
    m = run(hot)
    assert "smaller gains (kp, kd" in hints(m, CHATTER, hot)[0]
    assert run(PD(kp=20.0, kd=1.0))["chattering_max_hz"] < 0.1 * m["chattering_max_hz"]  # 222 -> 10 /s


# ------------------------------------------------------------ at rest, the hold
def test_a_stiffer_boundary_layer_holds_closer():
    m = run(SAT)  # settled 0.074 mm off target
    note = steady_error_note(SAT, m, 0.05)
    assert "a stiffer boundary layer (larger k_sigma or smaller delta)" in note
    assert f"stays {m['ew_end_mm']:.3g} mm" in note
    for stiffer in (SAT.replace(k_sigma=0.02), SAT.replace(delta=0.025)):
        assert run(stiffer)["ew_end_mm"] < 0.6 * m["ew_end_mm"]  # 0.074 -> 0.037 mm


def test_a_limit_cycle_at_rest_is_told_a_smaller_k_sigma():
    cycling = SAT.replace(delta=0.01)  # reverses 334 /s in the hold, settled 0.054 mm off
    m = run(cycling)
    note = steady_error_note(cycling, m, 0.045)
    assert f"reverses {m['chattering_hold_hz']:.3g} /s" in note and "a smaller k_sigma" in note
    assert "larger k_sigma" not in note
    assert run(cycling.replace(k_sigma=0.005))["chattering_hold_hz"] < 0.3 * m["chattering_hold_hz"]


def test_a_clamped_integral_term_is_told_a_larger_z_max():
    ref = pinvsc.paper_reference(ARM, duration=1.5, hold=8.0)
    clamped = SuperTwisting(z_max=1.0)
    m = run(clamped, ref=ref)  # settles 0.28 mm off: the integral term stops at 1 V
    note = steady_error_note(clamped, m, 0.2)
    assert "a larger z_max if the integral term is clamped" in note and 'type = "super-twisting"' not in note
    assert run(SuperTwisting(z_max=24.0), ref=ref)["ew_end_mm"] < 0.01 * m["ew_end_mm"]
    assert run(SuperTwisting(z_max=1.0, beta=200.0), ref=ref)["ew_end_mm"] > 0.9 * m["ew_end_mm"]  # beta would not


def test_a_limit_cycle_that_keeps_the_tool_moving_is_told_a_smaller_k_sigma():
    hot = SAT.replace(k_sigma=0.1)
    m = run(hot)  # 0.038 mm of motion over the hold's last half
    (said,) = [h for h in hints(m, {"hold_motion_mm": 0.01}, hot) if h.startswith("the tool still moves")]
    assert f"moves {m['hold_motion_mm']:.3g} mm" in said and "a smaller k_sigma (a limit cycle)" in said
    assert run(SAT)["hold_motion_mm"] < 0.01


def test_a_tool_still_on_its_way_is_told_a_longer_hold():
    slow = PD(kp=1.0, kd=0.5)
    m = run(slow)
    (said,) = [h for h in hints(m, {"hold_motion_mm": 0.03}, slow) if h.startswith("the tool still moves")]
    assert "or a longer hold" in said and "k_sigma" not in said
    assert run(slow, ref=pinvsc.paper_reference(ARM, duration=1.5, hold=3.0))["hold_motion_mm"] < 0.03


def test_a_diverged_run_is_told_gains_that_keep_the_arm_stable():
    m = {**run(SAT), "diverged": True}
    assert hints(m, {"ew_max_mm": 0.5}, SAT)[0].startswith("gains that keep the arm stable")
    assert not any(h.startswith("gains that keep") for h in hints(run(SAT), {"ew_max_mm": 0.5}, SAT))


# ------------------------------------------------------------ the drive limits
def test_a_limit_broken_by_chattering_is_told_to_stop_the_chattering():
    hot = PD(kp=50.0, kd=20.0)
    m = run(hot)  # reverses 313 /s, peak torque 1.24 x the effort limit
    assert m["effort_ratio_max"] > 1
    assert hints(m, {"effort_ratio_max": 1.0}, hot)[-1].startswith("stop the chattering first")
    assert run(PD(kp=20.0, kd=1.0))["effort_ratio_max"] < 1  # calm gains: 0.36


def test_a_limit_gravity_breaks_is_not_told_a_slower_path(tmp_path):
    arm = arm_with(effort1=3.0, tmp=tmp_path)  # joint1 holds 3.4 N m against gravity, rated 3 N m
    m = {**run(SAT, arm), "holding_effort_ratio": holding_effort_ratio(arm, REF)}
    ends = REF.sample(np.array([0.0, REF.duration]))["q"]
    assert m["holding_effort_ratio"] == pytest.approx(max(np.max(np.abs(arm.gravity(q)) / arm.effort_limits)
                                                          for q in ends), rel=1e-9)
    assert m["holding_effort_ratio"] > 1
    said = limit_help(m, "effort_ratio_max")
    assert said.startswith("another start or end posture") and "no gains or slower path" in said
    assert run(SAT, arm, pinvsc.paper_reference(arm, duration=6.0, hold=1.0))["effort_ratio_max"] > 1  # indeed


def test_a_limit_the_motion_breaks_is_told_a_slower_path(tmp_path):
    arm = arm_with(effort1=8.0, tmp=tmp_path)  # holding needs 0.43 x the rating, the 1.5 s line 1.3 x
    m = {**run(SAT, arm), "holding_effort_ratio": holding_effort_ratio(arm, REF)}
    assert m["effort_ratio_max"] > 1 and m["holding_effort_ratio"] < 1
    assert limit_help(m, "effort_ratio_max").startswith("a slower path")
    assert run(SAT, arm, pinvsc.paper_reference(arm, duration=3.0, hold=1.0))["effort_ratio_max"] < 1


def test_a_current_limit_the_motion_breaks_is_told_a_slower_path():
    weak = arm_with(voltage_limit=3.0)  # the law brakes at U_max against a fast motor's back-EMF
    ctl = SAT.replace(gamma=1.5)
    m = run(ctl, weak, pinvsc.paper_reference(weak, duration=1.2, hold=1.0))
    assert m["current_ratio_max"] > 1 and m["chattering_max_hz"] <= CHATTERING_HZ
    assert "current" in limit_help(m, "current_ratio_max") and limit_help(m, "current_ratio_max").startswith("a slower")
    assert run(ctl, weak, pinvsc.paper_reference(weak, duration=2.4, hold=1.0))["current_ratio_max"] < 1


def test_keep_the_limits_hint_says_what_keeps_them():
    from pinvsc.cli.commands import _optimize_args
    from pinvsc.cli.parser import build_parser
    from pinvsc.cli.setup import scenario_from_args
    from pinvsc.tuning.search import search_constraints

    def constraints(*flags):
        args = build_parser().parse_args(["optimize", *flags])
        kw = _optimize_args(args, scenario_from_args(args))
        return search_constraints(SAT, REF, kw.get("constraints"), kw.get("default_constraints", True))

    text = "joint 'joint1': peak current 9 A exceeds U_max/R = 8 A (1.1x)"
    # the defaults off: --within-limits puts them back
    dropped = constraints("--no-default-constraints")
    assert "add --within-limits" in limit_advice(dropped, text, default_constraints=False)
    assert {"current_ratio_max", "effort_ratio_max"} <= set(constraints("--no-default-constraints", "--within-limits"))
    # one default switched off: --within-limits would not put it back (the =off comes after), dropping the =off does
    off = constraints("--constraint", "current_ratio_max=off")
    said = limit_advice(off, text)
    assert "--within-limits" not in said and "drop --constraint current_ratio_max=off" in said
    assert "current_ratio_max" not in constraints("--constraint", "current_ratio_max=off", "--within-limits")
    assert "current_ratio_max" in constraints()
    # kept (the default): not told to keep it
    kept = limit_advice(constraints(), text, metrics={"chattering_max_hz": 0.0})
    assert kept.startswith("the search kept this limit") and "--within-limits" not in kept


# --------------------------------------------------------- the search itself
def test_an_empty_scan_says_what_it_saw_and_no_more():
    opt = pinvsc.optimize(ARM, REF, SAT, constraints={"ew_max_mm": 1e-4}, options={"maxiter": 4, "basin_check": 0})
    (scan,) = [s for s in opt.start_scan if s]
    assert scan["n_feasible"] == 0 and scan["n_points"] > 0
    assert f"none of the {scan['n_points']} points scanned over the search box met the constraints" in opt.message
    assert "the box may hold no gains of this law that do" in opt.message
    assert "no gains of this law in the box do" not in opt.message  # 32 points prove nothing about the box


def _result(**fields):
    base = dict(status=0, on_bounds=[], basin=None, limits=[], constraints={}, metrics={}, method="nelder-mead",
                settings={"simulation": ARM.sim_settings})
    return OptimizeResult({**base, **fields})


def test_the_budget_warning_only_where_the_budget_stopped_it():
    loose = {"ew_max_mm": 5.0}  # met: the search ends on its budget or its tolerances, not infeasible
    short = pinvsc.optimize(ARM, REF, SAT, constraints=loose, options={"maxiter": 3, "basin_check": 0, "start_scan": 0})
    assert short.status == 1 and any("raise --maxiter" in w for w in optimum_warnings(short))
    longer = pinvsc.optimize(ARM, REF, SAT, constraints=loose,
                             options={"maxiter": 12, "basin_check": 0, "start_scan": 0})
    assert longer.nfev > short.nfev  # a larger budget lets it go on
    assert not any("raise --maxiter" in w for w in optimum_warnings(_result(status=0)))


def test_the_bound_warning_suggests_a_delay_only_where_the_run_has_none():
    no_delay = _result(on_bounds=["lam"], settings={"simulation": ARM.sim_settings.replace(delay=0)})
    with_delay = _result(on_bounds=["lam"], settings={"simulation": ARM.sim_settings.replace(delay=1)})
    (a,), (b,) = optimum_warnings(no_delay), optimum_warnings(with_delay)
    assert "no computation delay (--delay 1)" in a and "delay" not in b and "Widen the bounds" in b
    # the library's own message too
    opt = pinvsc.optimize(ARM, REF, SAT.replace(lam=1.5), bounds={"lam": (1.0, 2.0)}, constraints={"ew_max_mm": 50.0},
                          options={"maxiter": 60, "basin_check": 0, "start_scan": 0})
    assert "lam" in opt.on_bounds and "no computation delay" in opt.message  # the paper arm runs without one
    assert ARM.sim_settings.delay == 0


def test_the_basin_warning_suggests_differential_evolution_only_to_another_method():
    basin = {"better_elsewhere": True, "other_basin": True, "grid_best_x": [1.0, 2.0]}
    (nm,) = optimum_warnings(_result(basin=basin))
    (de,) = optimum_warnings(_result(basin=basin, method="differential-evolution"))
    assert "try --method differential-evolution" in nm
    assert "try --method" not in de and "raise --maxiter" in de


def test_the_evidence_notes_state_what_the_run_was():
    from pinvsc.tuning.evidence import checks_block
    from pinvsc.tuning.search import search_constraints

    sign = pinvsc.paper_vsc("sign")
    cons = search_constraints(sign, REF)
    assert "chattering_max_hz" not in cons  # the sign law's chattering is reported, not constrained ...
    block = checks_block(run(sign), cons, 0, [], sign, REF)
    assert any("reverses by design, so chattering is reported, not constrained" in n for n in block["notes"])
    assert "chattering_max_hz" in search_constraints(SAT, REF)  # ... and the sat law's is, without the note
    assert not any("by design" in n for n in checks_block(run(SAT), search_constraints(SAT, REF), 0, [], SAT,
                                                          REF)["notes"])
    no_hold = pinvsc.paper_reference(ARM, duration=1.5)
    assert no_hold.hold == 0
    assert any(n.startswith("no hold phase") for n in checks_block(run(SAT, ref=no_hold), {}, 0, [], SAT, no_hold)["notes"])
