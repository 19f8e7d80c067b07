"""The hold phase, its metrics, and the default constraints of a tuning (pinvsc.sim.acceptance).

Each default constraint rejects a gain set built to break it; the path's
share of a run is the same with or without a hold; the search's budget
scales with the gains and a budget stop is reported; per-loop tuning starts
from the shared optimum and cannot end worse.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pinvsc
from pinvsc.sim import acceptance
from pinvsc.errors import ParameterError, ScenarioError
from pinvsc.tuning.objective import STATUS_BUDGET, Objective, Stage, default_budget

QUICK4 = {"maxiter": 4, "basin_check": 0, "progress": False}
from pinvsc.paths.reference import PAPER_Q0, PAPER_START, default_hold


@pytest.fixture(scope="module")
def short(arm):
    """The paper arm's first 10 cm of the line in 1 s, with a 1 s hold."""
    rot = pinvsc.paper_reference(arm).rotation
    return pinvsc.line_reference(arm, PAPER_START, (0.2, 0.0, 0.1), 1.0, q0=np.array(PAPER_Q0), rotation=rot,
                                 hold=1.0)


def test_hold_rule_and_the_papers_horizon(arm, short):
    assert default_hold(1.0) == 1.0 and default_hold(8.0) == 2.0
    line = pinvsc.line_reference(arm, PAPER_START, (0.2, 0.0, 0.1), 3.0, q0=np.array(PAPER_Q0),
                                 rotation=short.rotation)
    assert line.hold == 1.0 and line.horizon == 4.0
    assert pinvsc.paper_reference(arm).hold == 0.0  # the paper's [0, T_s]
    res = pinvsc.simulate(arm, short, pinvsc.paper_vsc(), record="metrics")
    assert res.t[-1] == pytest.approx(2.0) and res.metrics()["hold_s"] == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, "1", 1e7])
def test_bad_hold_is_refused(arm, short, bad):
    with pytest.raises(ParameterError, match="hold"):
        pinvsc.line_reference(arm, PAPER_START, (0.2, 0.0, 0.1), 1.0, q0=np.array(PAPER_Q0), hold=bad)
    with pytest.raises(ParameterError, match="hold"):
        short.with_hold(bad)


@pytest.mark.parametrize("every", [None, 1])
def test_the_path_part_does_not_depend_on_the_hold(arm, short, every):
    ctl = pinvsc.paper_vsc()
    with_hold = pinvsc.simulate(arm, short, ctl, settings=arm.sim_settings.replace(dynamics_every=every)).metrics()
    alone = pinvsc.simulate(arm, short.with_hold(0.0), ctl, settings=arm.sim_settings.replace(dynamics_every=every)).metrics()
    assert with_hold["energy_path_J"] == alone["energy_J"]  # bit for bit
    assert with_hold["ew_path_max_mm"] == alone["ew_max_mm"]
    assert with_hold["chattering_path_hz"] == alone["chattering_max_hz"]
    assert with_hold["energy_hold_J"] > 0.5  # holding the arm against gravity costs copper loss
    assert with_hold["energy_J"] == pytest.approx(with_hold["energy_path_J"] + with_hold["energy_hold_J"])
    assert alone["energy_hold_J"] == 0.0 and alone["hold_s"] == 0.0


def _weak_drives(arm):
    drives = {n: dataclasses.replace(m, voltage_limit=2.0) for n, m in zip(arm.joint_names, arm.drives)}
    return pinvsc.load_paper_arm(drives=drives)


# (what it breaks, the arm, the controller, the default constraint that must reject it)
BROKEN = {
    "off the demand": (None, pinvsc.PD(kp=0.05, kd=0.0005), "ew_max_mm"),
    "chattering": (None, pinvsc.VSC(13.74, 3.837, 0.01, 1e-4, "sat"), "chattering_max_hz"),
    "limit-cycling in the hold": (None, pinvsc.VSC(100.0, 12.0, 0.05, 0.01, "sat"), "chattering_hold_hz"),
    "unsettled": (None, pinvsc.VSC(1.0, 0.3, 0.01, 0.05, "sat"), "hold_motion_mm"),
    "over current": ("weak", pinvsc.VSC(30.0, 2.0, 0.01, 0.05, "sign"), "current_ratio_max"),
    "over effort": (None, pinvsc.VSC(100.0, 12.0, 0.05, 0.01, "sat"), "effort_ratio_max"),
}


@pytest.mark.parametrize("case", list(BROKEN))
def test_every_default_constraint_rejects_a_gain_set_built_to_break_it(arm, short, tmp_path, case):
    kind, ctl, metric = BROKEN[case]
    plant = arm if kind is None else _weak_drives(arm)
    ref = short if plant is arm else pinvsc.line_reference(plant, PAPER_START, (0.2, 0.0, 0.1), 1.0,
                                                           q0=np.array(PAPER_Q0), rotation=short.rotation, hold=1.0)
    cons = acceptance.default_constraints(switch=getattr(ctl, "switch", None), hold=ref.hold)
    m = pinvsc.simulate(plant, ref, ctl, record="metrics", check_limits=False).metrics()
    verdict = acceptance.verdict(m, cons)
    assert not verdict["meets_all"]
    assert metric in [x["metric"] for x in verdict["missed"]], verdict["text"]
    assert acceptance.LABELS[metric] in verdict["text"]
    # the search's cost is penalised by it: the default constraints raise the cost of this gain set
    names = [nm for nm in ctl.params][:2]
    stage = Stage(tuple(range(plant.nv)), True, "tool", tuple(range(plant.nv)), tuple(names))
    base = {nm: ctl.gains(plant.nv)[ctl.params.index(nm), 0].copy() for nm in names}
    x = np.array([[base[nm][0] for nm in names]])
    free = Objective(plant, ref, stage, "ITAE", ctl, base, {}).cost(x)[0][0]
    only = Objective(plant, ref, stage, "ITAE", ctl, base, {metric: cons[metric]}).cost(x)[0][0]
    assert only > free


def test_the_papers_gains_meet_the_defaults(arm, short):
    m = pinvsc.simulate(arm, short, pinvsc.paper_vsc(), record="metrics").metrics()
    assert acceptance.verdict(m, acceptance.default_constraints(hold=short.hold))["meets_all"]
    assert m["settle_time_s"] == 0.0 and m["hold_motion_mm"] < 0.01


def test_sign_law_reports_chattering_instead_of_constraining_it():
    assert "chattering_max_hz" not in acceptance.default_constraints(switch="sign")
    assert "chattering_max_hz" in acceptance.default_constraints(switch="sat")
    assert "hold_motion_mm" not in acceptance.default_constraints(hold=0.0)


def test_budget_scales_with_the_gains_and_a_budget_stop_is_reported(arm, short):
    assert default_budget("nelder-mead", 2) == 400 and default_budget("nelder-mead", 6) == 1200
    opt = pinvsc.optimize(arm, short, options=QUICK4)
    assert opt.status == STATUS_BUDGET and not opt.success
    assert "evaluation budget" in opt.message and opt.checks["search"] == "stopped on its evaluation budget"
    assert opt.to_json()["status"] == STATUS_BUDGET and opt.to_json()["checks"]["verdict_text"]


def test_default_constraints_are_kept_and_can_be_switched_off(arm, short):
    opt = pinvsc.optimize(arm, short, options=QUICK4,
                          constraints={"chattering_max_hz": None, "settle_time_s": 0.5})
    assert "chattering_max_hz" not in opt.constraints and opt.constraints["settle_time_s"] == 0.5
    assert opt.constraints["ew_max_mm"] == acceptance.DEMAND_MM and "current_ratio_max" in opt.constraints
    bare = pinvsc.optimize(arm, short, options=QUICK4, default_constraints=False)
    assert bare.constraints == {}
    demand = pinvsc.optimize(arm, short, options=QUICK4, constraints={"ew_max_mm": 0.3})
    assert demand.constraints["ew_max_mm"] == 0.3 and demand.constraints["hold_motion_mm"] == pytest.approx(0.06)


@pytest.mark.parametrize("bad", [{"no_such_metric": 1.0}, {"ew_max_mm": 0.0}, {"ew_max_mm": -1.0},
                                 {"chattering_max_hz": math.nan}])
def test_bad_constraints_are_refused(arm, short, bad):
    with pytest.raises(ParameterError):
        pinvsc.optimize(arm, short, options={"maxiter": 2, "basin_check": 0, "progress": False}, constraints=bad)


def test_per_loop_starts_from_the_shared_optimum_and_cannot_end_worse(arm, short):
    kw = dict(options={"maxiter": 30, "basin_check": 0, "progress": False},
              settings=dataclasses.replace(arm.sim_settings, horizon=1.5))
    shared = pinvsc.optimize(arm, short, **kw)
    per_loop = pinvsc.optimize(arm, short, layout="per-loop", **kw)
    assert [st.x_names for st in per_loop.stages][0] == ["lam", "gamma"]  # the shared search first
    np.testing.assert_array_equal(per_loop.stages[0].x, shared.x)
    assert per_loop.fun <= shared.fun
    assert per_loop.checks["verdict_meets_all"] or not shared.checks["verdict_meets_all"]


def test_gamma_at_the_supply_is_named_as_the_supply(arm, short):
    umax = float(arm.drive_arrays.voltage_limit.min())
    opt = pinvsc.optimize(arm, short, x0=[13.74, umax], options={"maxiter": 2, "basin_check": 0, "progress": False},
                          bounds={"gamma": (0.2, umax)}, default_constraints=False)
    if opt.x[1] >= umax * (1 - 1e-3):
        assert "supply voltage" in opt.message and "gamma" not in opt.on_bounds
    from pinvsc.tuning.objective import bounds_message

    text = bounds_message([13.74, umax], ["lam", "gamma"], [(1.0, 200.0), (0.2, umax)], umax)
    assert "supply voltage U_max" in text and "Widen" not in text


def test_scenario_keys_hold_demand_and_constraints(tmp_path):
    from pinvsc.scenario.files import load_scenario
    from pinvsc.scenario.schema import bundled_scenario

    text = bundled_scenario().read_text()
    text = text.replace("hold = 0.0 ", "hold = 0.25 ").replace("demand_mm = 0.5 ", "demand_mm = 0.4 ")
    text += "\n"
    path = tmp_path / "s.toml"
    path.write_text(text.replace('seed = 0', 'seed = 0\nconstraints = { chattering_max_hz = false }\n'
                                               'default_constraints = true'))
    sc = load_scenario(path)
    assert sc.path.hold == 0.25 and sc.build()[1].hold == 0.25
    kw = sc.optimize.kwargs
    assert kw["constraints"] == {"chattering_max_hz": None, "ew_max_mm": 0.4} and kw["default_constraints"]
    for key, value, match in (("path.hold", -1.0, r"\[path\] hold"), ("path.hold", "x", r"\[path\] hold"),
                              ("optimize.demand_mm", 0.0, "demand_mm"),
                              ("optimize.constraints", {"bogus": 1.0}, "bogus"),
                              ("optimize.default_constraints", 1, "default_constraints")):
        with pytest.raises(ScenarioError, match=match):
            load_scenario(path, {key: value})


def test_cli_prints_the_verdict_and_warns_on_the_budget(tmp_path, capsys):
    from pinvsc.cli.parser import main

    out = tmp_path / "o.json"
    code = main(["optimize", "--maxiter", "3", "--quiet", "--set", "optimize.basin_check=0",
                 "--horizon", "1.0", "--out", str(out)])
    text = capsys.readouterr()
    assert code == 0
    assert "verdict:" in text.out and "e_wmax: path" in text.out and "chattering (worst motor)" in text.out
    assert "evaluation budget" in text.err
    import json

    data = json.loads(out.read_text())
    assert data["status"] == STATUS_BUDGET and "verdict_text" in data["checks"]


def test_cli_refuses_a_bad_constraint_and_writes_nothing(tmp_path, capsys):
    from pinvsc.cli.parser import main

    out = tmp_path / "o.json"
    assert main(["optimize", "--constraint", "bogus=1", "--out", str(out)]) != 0
    assert "bogus" in capsys.readouterr().err and not out.exists()
    assert main(["optimize", "--set", "path.hold=-1", "--out", str(out)]) != 0
    assert "[path] hold" in capsys.readouterr().err and not out.exists()
