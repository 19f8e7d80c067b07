"""Feasibility first (issue 28 item 4): an infeasible best point is never a success, a scan finds a
feasible start, voltage gains scale with each drive's U_max, and the hints are true of the case."""

from dataclasses import replace

import numpy as np
import pytest

import pinvsc
from pinvsc.control import PD, VSC, SuperTwisting
from pinvsc.control.base import voltage_share
from pinvsc.sim.loop import simulate
from pinvsc.tuning.hints import infeasible_message, limit_advice, steady_error_note, what_would_help
from pinvsc.tuning.objective import STATUS_INFEASIBLE
from pinvsc.tuning.search import optimize

QUICK = {"maxiter": 4, "basin_check": 0, "progress": False}


def short(arm, horizon=0.4):
    return replace(arm.sim_settings, horizon=horizon)


# ------------------------------------------------------------------ the controller describes its search
def test_each_law_describes_its_search():
    assert VSC.search_space() == {"tune": ("lam", "gamma"), "bounds": VSC.bounds, "voltages": ("gamma",)}
    assert SuperTwisting.tuned_by_default() == ("lam", "alpha", "beta")
    assert SuperTwisting.voltages == ("alpha", "beta") and SuperTwisting.integral_action
    assert PD.tuned_by_default() == ("kp", "kd") and PD.voltages == ()
    assert VSC(switch="sign").switches_by_design() and not VSC().switches_by_design()
    assert not SuperTwisting().switches_by_design()


def test_a_user_law_in_one_class_is_tuned_by_its_own_description(arm, ref):
    from dataclasses import dataclass
    from typing import ClassVar

    @dataclass(frozen=True)
    class StiffPD(PD):
        default_tune: ClassVar[tuple] = ("kp",)
        bounds: ClassVar[dict] = {"kp": (1.0, 100.0)}

    opt = optimize(arm, ref, StiffPD(kp=10.0), default_constraints=False, options=QUICK, settings=short(arm))
    assert opt.x_names == ["kp"] and 1.0 <= opt.x[0] <= 100.0


# ------------------------------------------------------------------------------ infeasible status
def test_an_unreachable_demand_is_infeasible_never_success(arm, ref):
    opt = optimize(arm, ref, constraints={"ew_max_mm": 1e-4}, default_constraints=False, options=QUICK,
                   settings=short(arm))
    assert opt.metrics["ew_max_mm"] > 1e-4  # the case: it does miss
    assert opt.status == STATUS_INFEASIBLE and not opt.success
    assert "INFEASIBLE" in opt.message and "ew_max_mm" in opt.message and "What would help" in opt.message
    assert "a larger demand" in opt.message
    assert opt.to_json()["status"] == 4 and opt.checks["verdict_meets_all"] is False
    scan = opt.start_scan[0]
    assert scan["start_feasible"] is False and scan["start_missed"] == ["ew_max_mm"] and scan["n_points"] == 32
    assert scan["n_feasible"] == 0 and scan["picked"] is None
    assert "none of the 32 points scanned" in opt.message


def test_a_feasible_optimum_is_a_success_with_status_0(arm, ref):
    opt = optimize(arm, ref, default_constraints=False, options=QUICK, settings=short(arm))
    assert opt.status in (0, 1) and opt.checks["verdict_meets_all"]
    assert opt.start_scan[0]["start_feasible"] is True and opt.start_scan[0]["n_points"] == 0


def test_the_scan_picks_a_feasible_start_when_the_start_is_not(arm, ref):
    """The start (gamma 12 V) breaks a peak-voltage limit of 6 V; the scan starts from a point that keeps it."""
    kw = dict(constraints={"peak_voltage_V": 6.0}, default_constraints=False, settings=short(arm))
    start = simulate(arm, ref, VSC(gamma=12.0), settings=short(arm), record="metrics").metrics()
    assert start["peak_voltage_V"] > 6.0  # the start is infeasible
    opt = optimize(arm, ref, VSC(gamma=12.0), options={**QUICK, "seed": 0}, **kw)
    scan = opt.start_scan[0]
    assert scan["start_feasible"] is False and scan["n_feasible"] > 0 and scan["picked"] is not None
    picked = dict(zip(("lam", "gamma"), scan["picked"]))
    run = simulate(arm, ref, VSC(**picked), settings=short(arm), record="metrics").metrics()
    assert run["peak_voltage_V"] <= 6.0  # the picked start is feasible, checked by a run of its own
    off = optimize(arm, ref, VSC(gamma=12.0), options={**QUICK, "seed": 0, "start_scan": 0}, **kw)
    assert off.start_scan[0]["picked"] is None and off.start_scan[0]["n_points"] == 0


# ------------------------------------------------------------------------- voltage gains per U_max
def test_a_shared_voltage_gain_is_shared_by_each_drive_s_u_max(ref):
    arm = pinvsc.load_paper_arm(drives={"joint2": {"voltage_limit": 12.0}})
    u = arm.drive_arrays.voltage_limit
    assert u.tolist() == [24.0, 12.0, 24.0]
    opt = optimize(arm, ref, default_constraints=False, bounds={"gamma": (0.2, 24.0)}, options=QUICK,
                   settings=short(arm))
    gamma = np.asarray(opt.controller.gamma, dtype=float)
    x_gamma = opt.x[opt.x_names.index("gamma")]
    np.testing.assert_allclose(gamma, x_gamma * np.array([1.0, 0.5, 1.0]), rtol=0, atol=1e-15)
    assert np.unique(np.asarray(opt.controller.lam)).size == 1  # lam is no voltage: one value


def test_a_shared_gain_is_the_value_itself_where_the_drives_agree(arm, ref):
    assert np.all(voltage_share(arm.drive_arrays.voltage_limit) == 1.0)
    opt = optimize(arm, ref, default_constraints=False, options=QUICK, settings=short(arm))
    assert np.all(np.asarray(opt.controller.gamma) == opt.x[1])


def test_the_landscape_applies_the_same_shares(ref):
    arm = pinvsc.load_paper_arm(drives={"joint2": {"voltage_limit": 12.0}})
    land = pinvsc.landscape(arm, ref, x_values=[20.0, 40.0], y_values=[4.0, 8.0], settings=short(arm, 0.2))
    one = simulate(arm, ref, VSC(lam=20.0, gamma=np.array([8.0, 4.0, 8.0])), settings=short(arm, 0.2),
                   record="metrics").metrics()
    assert land.metrics["ITAE"][0, 1] == pytest.approx(one["ITAE"], rel=1e-12)


# ------------------------------------------------------------------------------ hints true of the case
SETTLED = {"ew_max_mm": 2.0, "ew_end_mm": 1.8, "hold_motion_mm": 1e-6, "chattering_hold_hz": 0.0,
           "ew_path_max_mm": 0.5, "voltage_saturation_s": 0.0}


def test_a_limit_cycle_is_never_told_to_raise_k_sigma():
    cycling = {**SETTLED, "chattering_hold_hz": 213.0}
    note = steady_error_note(VSC(), cycling, 1.0)
    assert "larger k_sigma" not in note and "smaller k_sigma" in note
    assert "larger k_sigma" in steady_error_note(VSC(), SETTLED, 1.0)


def test_a_law_with_integral_action_is_not_told_to_take_one():
    note = steady_error_note(SuperTwisting(), SETTLED, 1.0)
    assert 'type = "super-twisting"' not in note and "integral term" in note
    assert 'type = "super-twisting"' in steady_error_note(VSC(), SETTLED, 1.0)
    assert steady_error_note(VSC(), {**SETTLED, "ew_end_mm": 0.5}, 1.0) is None  # at rest within the demand


def test_tracking_hints_follow_the_figures():
    missed = [{"metric": "ew_max_mm", "value": 2.0, "limit": 1.0, "over": 1.0}]
    calm = what_would_help(missed, SETTLED, VSC())
    assert not any("stronger drive" in h for h in calm)  # the voltage never saturated
    assert not any("slower path" in h for h in calm)  # the path itself met the demand
    hot = what_would_help(missed, {**SETTLED, "voltage_saturation_s": 0.3, "ew_path_max_mm": 2.0}, VSC())
    assert any("stronger drive" in h for h in hot) and any("slower path" in h for h in hot)
    on_path = what_would_help(missed, {**SETTLED, "ew_end_mm": 0.1, "ew_path_max_mm": 2.0}, VSC())
    assert not any("integral action" in h for h in on_path)  # no steady error to remove


def test_chattering_hints_name_the_law_s_own_remedy():
    missed = [{"metric": "chattering_max_hz", "value": 80.0, "limit": 5.0, "over": 15.0}]
    assert "continuous law" in what_would_help(missed, SETTLED, VSC(switch="sign"))[0]
    assert "wider boundary layer" in what_would_help(missed, SETTLED, VSC())[0]
    st = what_would_help(missed, SETTLED, SuperTwisting())[0]
    assert "alpha, beta" in st and "boundary layer" not in st


def test_the_drive_limit_hint_knows_whether_limits_were_kept():
    # --within-limits only where the default constraints were off; a default switched off is named
    assert "--within-limits" in limit_advice({"ew_max_mm": 1.0}, default_constraints=False)
    off = limit_advice({"ew_max_mm": 1.0, "effort_ratio_max": 1.0}, "joint 'j': peak current 9 A exceeds ...")
    assert "--within-limits" not in off and "--constraint current_ratio_max=off" in off
    kept = limit_advice({"current_ratio_max": 1.0, "effort_ratio_max": 1.0}, "peak torque")
    assert "--within-limits" not in kept and "kept this limit" in kept and "slower path" in kept


def test_a_met_verdict_has_no_infeasible_message():
    assert infeasible_message(SETTLED | {"diverged": False}, {"ew_max_mm": 5.0}, VSC()) is None
    text = infeasible_message(SETTLED | {"diverged": False}, {"ew_max_mm": 1.0}, VSC())
    assert text.startswith("INFEASIBLE") and "+100%" in text
