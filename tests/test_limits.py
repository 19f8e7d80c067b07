"""The checks a real arm needs: peak torque against the URDF effort limit,
peak current against U_max/R, and a start posture the drives can hold.
Each fails on a crafted arm and passes on the paper arm."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import HoldingError, LimitWarning
from pinvsc.model.limits import limit_violations, stall_torque


def _with_drives(arm, **changes):
    drives = {n: dataclasses.replace(m, **changes) for n, m in zip(arm.joint_names, arm.drives)}
    return pinvsc.load_paper_arm(drives=drives)


def test_paper_arm_stays_inside_its_limits(paper_runs):
    for sw, res in paper_runs.items():
        m = res.metrics()
        assert 0 < m["effort_ratio_max"] < 1 and 0 < m["current_ratio_max"] < 1, sw
        assert limit_violations(res.arm, m) == []
    # the simulation itself warns about nothing on the paper arm
    arm = paper_runs["sat"].arm
    with warnings.catch_warnings():
        warnings.simplefilter("error", LimitWarning)
        pinvsc.simulate(arm, paper_runs["sat"].reference, pinvsc.paper_vsc("sign"))


def test_peak_torque_is_the_drive_torque_of_the_peak_current(paper_runs):
    res = paper_runs["sign"]
    D = res.arm.drive_arrays
    current = np.abs(res.traces["current"][0]).max(axis=0)
    m = res.metrics()
    # the accumulator sees every plant step, the trace every record: never less
    assert np.all(np.array(m["peak_current_A"]) >= current - 1e-12)
    np.testing.assert_allclose(m["peak_torque_Nm"], D.gear_ratio * D.torque_constant * np.array(m["peak_current_A"]))


def test_effort_limit_exceeded_is_reported_and_warned(tmp_path, ref):
    # the paper arm with joint3's effort limit cut from 10 to 0.5 N m
    text = pinvsc.paper_arm_urdf().read_text()
    assert text.count('effort="10.0"') == 1
    urdf = tmp_path / "weak_wrist.urdf"
    urdf.write_text(text.replace('effort="10.0"', 'effort="0.5"'))
    arm = pinvsc.Robot.from_urdf(urdf, tool_frame="tool")
    with pytest.warns(LimitWarning, match="joint 'joint3': peak torque .* exceeds its URDF effort limit 0.5"):
        res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sign"))
    assert res.metrics()["effort_ratio_max"] > 1
    # the optimiser can keep inside it: the constraint is a metric like any other
    assert "effort_ratio_max" in pinvsc.optimize.__globals__["CONSTRAINABLE"]


def test_current_above_stall_current_is_reported(arm, ref):
    # drives of 2 V cannot carry the arm along the line: it sags, back-driving
    # the motors, and the current exceeds U_max / R (over the whole line the arm
    # falls more than 1 rad behind and the run counts as diverged; 2 s is before that)
    weak = _with_drives(arm, voltage_limit=2.0)
    with pytest.warns(LimitWarning, match=r"peak current .* exceeds U_max/R"):
        res = pinvsc.simulate(weak, ref, pinvsc.VSC(30.0, 2.0, 0.01, 0.05, "sign"),
                              settings=weak.sim_settings.replace(horizon=2.0))
    assert not res.diverged[0]
    m = res.metrics()
    assert m["current_ratio_max"] > 1
    assert any("peak current" in t for t in limit_violations(weak, m))


def test_start_posture_the_drives_cannot_hold_is_an_error(arm, ref):
    weak = _with_drives(arm, voltage_limit=0.1)
    g = np.abs(weak.gravity(ref.q_knots[0]))
    assert g[0] > stall_torque(weak)[0]  # joint1 needs more than its stall torque
    with pytest.raises(HoldingError, match=r"joint 'joint1' needs 3\.\d+ N m to hold the start posture"):
        pinvsc.simulate(weak, ref, pinvsc.paper_vsc("sat"))
    # the paper arm's drives hold it with room to spare
    assert np.all(np.abs(arm.gravity(ref.q_knots[0])) < 0.2 * stall_torque(arm))


def test_optimum_outside_the_limits_is_named(tmp_path, ref):
    text = pinvsc.paper_arm_urdf().read_text().replace('effort="10.0"', 'effort="0.5"')
    urdf = tmp_path / "weak_wrist.urdf"
    urdf.write_text(text)
    arm = pinvsc.Robot.from_urdf(urdf, tool_frame="tool")
    opt = pinvsc.optimize(arm, ref, pinvsc.VSC(switch="sign"), settings=dataclasses.replace(arm.sim_settings, horizon=0.5),
                          # no scan for a feasible start: it would start inside the limits (what this test
                          # needs is an optimum outside them, from the start outside them)
                          options={"maxiter": 3, "basin_check": 0, "start_scan": 0, "progress": False})
    assert opt.limits and "joint3" in opt.limits[0]
    assert "at the optimum joint 'joint3'" in opt.message
    assert opt.to_json()["limits"] == opt.limits
