"""Gain optimisation: the paper's C3 on a quick setting, reproducibility,
batched evaluation, executors, and bad input."""

from dataclasses import replace

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import ChoiceError, OptimizationError, ParameterError
from pinvsc.tuning.parallel import optimize_many
from pinvsc.tuning.search import Objective, Stage, optimize
from pinvsc.sim.results import CRITERIA
from pinvsc.tuning.layouts import MixedLayout


def short(arm, horizon):
    """The arm's own simulation settings over a shorter horizon."""
    return replace(arm.sim_settings, horizon=horizon)


@pytest.mark.parametrize("switch", ["sat", "sign"])
def test_tool_space_shared_meets_demand_all_criteria(arm, ref, switch):
    """C3 on a quick setting: every criterion's optimum meets e_wmax <= 0.5 mm, and improves on
    the paper's start gains by a margin (their costs computed here by a run of their own)."""
    start = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(switch), record="metrics").metrics()
    for criterion in CRITERIA:
        opt = optimize(arm, ref, pinvsc.VSC(switch=switch), criterion=criterion, space="tool", layout="shared",
                       options={"maxiter": 8, "basin_check": 0})
        assert opt.metrics["ew_max_mm"] <= 0.5, (criterion, opt.metrics["ew_max_mm"])
        # the search starts at the paper's gains (its first cost is theirs, unpenalised) ...
        assert opt.history[0][1] == pytest.approx(start[criterion], rel=1e-9), criterion
        # ... and 8 evaluations cut the cost by at least 20 % (they cut it by 43 to 88 %)
        assert opt.fun <= 0.8 * start[criterion], (criterion, opt.fun, start[criterion])
        assert opt.x_names == ["lam", "gamma"] and opt.nfev >= 8


def test_same_seed_same_optimum(arm, ref):
    kw = dict(criterion="ITAE", layout="shared", method="differential-evolution", settings=short(arm, 0.5))
    a = optimize(arm, ref, options={"popsize": 3, "maxiter": 2, "seed": 7}, **kw)
    b = optimize(arm, ref, options={"popsize": 3, "maxiter": 2, "seed": 7}, **kw)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun and a.nfev == b.nfev
    c = optimize(arm, ref, options={"popsize": 3, "maxiter": 2, "seed": 8}, **kw)
    assert not np.array_equal(a.x, c.x)


_BASE = {"lam": np.full(3, 13.74), "gamma": np.full(3, 3.837)}


def test_batched_costs_equal_one_by_one(arm, ref):
    stage = Stage((0, 1, 2), True, "tool", (0, 1, 2))
    obj = Objective(arm, ref, stage, "ISE", pinvsc.paper_vsc("sat"), _BASE, {}, short(arm, 0.5))
    X = np.array([[13.74, 3.837], [20.0, 4.0], [40.0, 5.5], [8.0, 2.0]])
    batched = obj(X)
    single = np.array([obj(x[None])[0] for x in X])
    np.testing.assert_array_equal(batched, single)


def test_joint_per_loop_and_mixed_layouts(arm, ref):
    kw = dict(settings=short(arm, 0.5), options={"maxiter": 5, "basin_check": 0})
    jpl = optimize(arm, ref, criterion="IAE", layout="joint-per-loop", **kw)
    assert len(jpl.stages) == 3 and jpl.space == "joint" and len(jpl.x) == 6
    for i, st in enumerate(jpl.stages):
        assert st.loops == [i + 1] and st.space == "joint"
        np.testing.assert_allclose(jpl.x[2 * i:2 * i + 2], st.x)
    mixed = optimize(arm, ref, criterion="ITAE", layout=MixedLayout(joint_gains={2: tuple(jpl.x[4:6])}), **kw)
    # the tool loops: a shared search first (warm start), then per loop from its optimum
    assert len(mixed.stages) == 2 and [st.loops for st in mixed.stages] == [[1, 2], [1, 2]]
    assert mixed.stages[0].x_names == ["lam", "gamma"] and mixed.stages[1].x_names[0] == "lam_1"
    np.testing.assert_allclose(mixed.x[4:6], jpl.x[4:6])
    cold = optimize(arm, ref, criterion="ITAE", layout=MixedLayout(joint_gains={2: tuple(jpl.x[4:6])}),
                    settings=short(arm, 0.5), options={"maxiter": 5, "basin_check": 0, "warm_start": False})
    assert len(cold.stages) == 1 and cold.stages[0].loops == [1, 2]
    assert mixed.layout == cold.layout == "mixed"
    with pytest.raises(ParameterError, match="joint_gains loop=7"):
        optimize(arm, ref, layout=MixedLayout(joint_gains={7: (1.0, 2.0)}))


def test_chattering_limit_keeps_saturation_smooth(arm, ref):
    kw = dict(criterion="ITAE", layout="shared", options={"maxiter": 30, "basin_check": 0}, settings=short(arm, 1.0))
    free = optimize(arm, ref, default_constraints=False, **kw)
    smooth = optimize(arm, ref, constraints={"chattering_max_hz": 5.0}, default_constraints=False, **kw)
    # unconstrained, the gains run to where the sampled tool-roll loop chatters
    assert free.metrics["chattering_max_hz"] > 100
    assert smooth.metrics["chattering_max_hz"] <= 5.0
    assert smooth.metrics["energy_J"] < free.metrics["energy_J"]
    with pytest.raises(ParameterError, match="chattering_max_hz"):
        optimize(arm, ref, constraints={"chattering_max_hz": 0.0}, **kw)


def test_ew_max_limit_penalises(arm, ref):
    stage = Stage((0, 1, 2), True, "tool", (0, 1, 2))
    free = Objective(arm, ref, stage, "IAE", pinvsc.paper_vsc("sat"), _BASE, {}, short(arm, 0.5))
    tight = Objective(arm, ref, stage, "IAE", pinvsc.paper_vsc("sat"), _BASE, {"ew_max_mm": 1e-3}, short(arm, 0.5))
    x = np.array([[13.74, 3.837]])
    assert tight(x)[0] > free(x)[0]


@pytest.mark.slow
def test_two_optimisations_through_dask():
    distributed = pytest.importorskip("dask.distributed")
    arm = pinvsc.load_paper_arm()
    ref = pinvsc.paper_reference(arm)
    tasks = [dict(arm=arm, ref=ref, criterion=c, layout="shared", options={"maxiter": 4},
                  settings=short(arm, 0.3)) for c in ("IAE", "ITSE")]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        results = optimize_many(tasks, executor=client.get_executor(), progress=False)
    assert [r.criterion for r in results] == ["IAE", "ITSE"]
    local = optimize(**{**tasks[0], "options": {"maxiter": 4, "progress": False}})
    np.testing.assert_array_equal(results[0].x, local.x)


@pytest.mark.slow
def test_default_process_pool():
    arm = pinvsc.load_paper_arm()
    ref = pinvsc.paper_reference(arm)
    tasks = [dict(arm=arm, ref=ref, controller=pinvsc.VSC(switch=sw), criterion="IAE", options={"maxiter": 3},
                  settings=short(arm, 0.2)) for sw in ("sat", "sign")]
    results = optimize_many(tasks, max_workers=2, progress=False)
    assert [r.switch for r in results] == ["sat", "sign"]


@pytest.mark.parametrize("kwargs, err, words", [
    ({"criterion": "MSE"}, ChoiceError, ["'IAE'", "'ITSE'"]),
    ({"space": "task"}, ChoiceError, ["'tool'", "'joint'"]),
    ({"layout": "diagonal"}, ChoiceError, ["'shared'", "'mixed'"]),
    ({"method": "bfgs"}, ChoiceError, ["'nelder-mead'", "'differential-evolution'"]),
    ({"bounds": {"lam": (20.0, 50.0)}}, OptimizationError, ["lam=13.74", "bounds"]),
    ({"bounds": {"kappa": (1, 2)}}, OptimizationError, ["kappa", "'lam'"]),
    ({"layout": "joint-per-loop", "space": "tool"}, ParameterError, ["joint-per-loop", "space"]),
    ({"constraints": {"ew_max_mm": -1.0}}, ParameterError, ["ew_max_mm"]),
    ({"layout": ("mixed",)}, ChoiceError, ["'shared'", "MixedLayout"]),
    ({"settings": {"horizon": 0.3}}, ParameterError, ["settings", "SimSettings"]),
    ({"sensor": "noisy"}, ParameterError, ["sensor", "Sensor"]),
])
def test_bad_input(arm, ref, kwargs, err, words):
    with pytest.raises(err) as info:
        optimize(arm, ref, **kwargs)
    for w in words:
        assert w in str(info.value)


def test_mixed_needs_two_loops(tmp_path):
    """A one-joint arm cannot have tool loops and joint loops."""
    arm1 = pinvsc.Robot.from_urdf(pinvsc.paper_arm_urdf(), locked_joints={"joint2": -2.0, "joint3": 0.0})
    assert arm1.nv == 1
    # a 1-joint arm cannot hold the tool orientation along a line, and the layout
    # is checked before any simulation: any reference serves here
    ref = pinvsc.paper_reference(pinvsc.load_paper_arm())
    with pytest.raises(OptimizationError) as info:
        optimize(arm1, ref, layout="mixed")
    assert "at least 2 loops" in str(info.value) and "'shared'" in str(info.value)


def test_optimum_on_a_bound_is_never_silent(arm, ref):
    """A box too small for the arm: the optimum sits on the bound, and the result says so."""
    opt = optimize(arm, ref, criterion="ITAE", layout="shared", settings=short(arm, 0.5),
                   bounds={"lam": (10.0, 14.0), "gamma": (3.5, 4.0)}, options={"maxiter": 20, "basin_check": 0})
    assert "lam" in opt.on_bounds
    assert "search bound" in opt.message and "Widen bounds" in opt.message
    assert opt.stages[0].on_bounds == opt.on_bounds
    inside = optimize(arm, ref, criterion="ITAE", layout="shared", settings=short(arm, 0.5),
                      options={"maxiter": 3, "basin_check": 0})
    assert inside.on_bounds == [] and "search bound" not in inside.message


def test_gains_on_bounds_helper():
    from pinvsc.tuning.search import gains_on_bounds

    b = [(1.0, 200.0), (0.2, 12.0)]
    assert gains_on_bounds([200.0, 5.0], ["lam", "gamma"], b) == ["lam"]
    assert gains_on_bounds([50.0, 0.2], ["lam", "gamma"], b) == ["gamma"]
    assert gains_on_bounds([50.0, 5.0], ["lam", "gamma"], b) == []


def test_basin_check_reports_a_better_point_elsewhere(arm, ref):
    """Stopped at the start (two evaluations), the local search has not found the grid's best."""
    opt = optimize(arm, ref, criterion="ITAE", layout="shared", settings=short(arm, 0.3),
                   options={"maxiter": 2, "basin_check": 16, "seed": 0})
    b = opt.basin
    assert b is not None and b["n_points"] == 16 and len(b["grid_best_x"]) == 2
    # seed 0: the scan's best (ITAE ~1.1e-6) beats the two-evaluation search's (~2.1e-6), and says so
    assert b["better_elsewhere"] and b["grid_best_fun"] < b["fun"]
    assert "coarse scan" in opt.message and f"{b['grid_best_fun']:.4g}" in opt.message
    # the scan rescored the search's own best point: the history's last best-so-far
    assert b["fun"] == pytest.approx(opt.history[-1][1], rel=1e-9)
    # the scan's costs are not mixed into the search's own history: none of its entries reaches the
    # scan's best, and all were recorded before the scan's 16 + 1 (and 9 line) runs were counted
    assert min(h[1] for h in opt.history) > b["grid_best_fun"]
    assert opt.history[-1][0] <= opt.nfev - (16 + 1)
    assert [h[1] for h in opt.history] == sorted((h[1] for h in opt.history), reverse=True)  # best so far
    assert optimize(arm, ref, settings=short(arm, 0.3), options={"maxiter": 2, "basin_check": 0}).basin is None


def test_cli_warns_on_a_bound(capsys):
    from pinvsc.cli.parser import main

    assert main(["optimize", "--maxiter", "4", "--quiet", "--lam-bounds", "10", "14",
                 "--horizon", "0.3"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "search bound" in err


def random_search(cost, x0, bounds, options):
    """docs/extending.md's example: 20 points uniform over the box, scored in one batched run."""
    from scipy.optimize import OptimizeResult

    rng = np.random.default_rng(options.get("seed", 0))
    lo, hi = bounds[:, 0], bounds[:, 1]
    X = lo + rng.random((options.get("points", 20), len(x0))) * (hi - lo)
    f = cost(X)
    i = int(np.argmin(f))
    return OptimizeResult(x=X[i], nit=1, success=True, message=f"best of {len(X)} random points")


def test_a_search_of_your_own(arm, ref):
    kw = dict(criterion="ITAE", settings=short(arm, 0.3))
    opt = optimize(arm, ref, method=random_search, options={"seed": 1, "basin_check": 0, "progress": False}, **kw)
    lo, hi = np.array([pinvsc.VSC.bounds["lam"], pinvsc.VSC.bounds["gamma"]]).T
    assert np.all(opt.x >= lo) and np.all(opt.x <= hi)
    assert opt.nfev == 21 and opt.nit == 1 and opt.success and opt.status == 0  # the start's run + 20
    assert opt.method == f"{__name__}:random_search" and "20 random points" in opt.message
    # its fun is the objective's criterion at x
    stage = Stage((0, 1, 2), True, "tool", (0, 1, 2))
    obj = Objective(arm, ref, stage, "ITAE", pinvsc.paper_vsc("sat"), _BASE, {}, short(arm, 0.3))
    assert obj.raw(opt.x[None])[0][0] == opt.fun
    # the same seed, the same answer; options reach the search (without the keys optimize reads itself)
    seen = []
    again = optimize(arm, ref, method=lambda c, x, b, o: seen.append(o) or random_search(c, x, b, o),
                     options={"seed": 1, "progress": False}, **kw)
    np.testing.assert_array_equal(again.x, opt.x)
    assert seen == [{"seed": 1}]
    assert optimize(arm, ref, method=random_search, options={"points": 5}, **kw).nfev == 6
    assert opt.to_json()["method"] == opt.method


def test_a_search_of_your_own_is_checked(arm, ref):
    kw = dict(settings=short(arm, 0.1))

    def outside(cost, x0, bounds, options):
        return cost(bounds[:, 1] * 2)

    def no_message(cost, x0, bounds, options):
        return {"x": x0, "nit": 0, "success": True}

    def budget(cost, x0, bounds, options):
        cost(x0)
        return {"x": x0, "nit": 1, "success": False, "message": "out of points"}

    with pytest.raises(OptimizationError, match="outside the bounds"):
        optimize(arm, ref, method=outside, **kw)
    with pytest.raises(OptimizationError, match="without message"):
        optimize(arm, ref, method=no_message, **kw)
    r = optimize(arm, ref, method=budget, options={"maxiter": 1}, **kw)
    assert r.status == 1 and not r.success and "budget (maxiter = 1): out of points" in r.message
    with pytest.raises(ParameterError, match="callback"):
        optimize(arm, ref, method=budget, options={"callback": print}, **kw)


def test_options_carry_the_knobs(arm, ref):
    kw = dict(settings=short(arm, 0.3))
    b = optimize(arm, ref, options={"maxiter": 3, "xatol": 1e-2, "basin_check": 0, "progress": False}, **kw)
    assert b.settings["maxiter"] == 3 and b.nfev <= 4
    with pytest.raises(ParameterError, match=r"unknown key 'points'.*'xatol'"):
        optimize(arm, ref, options={"points": 3}, **kw)
    with pytest.raises(ParameterError, match="options"):
        optimize(arm, ref, options=[("maxiter", 3)], **kw)
    with pytest.raises(ParameterError, match="popsize"):
        optimize(arm, ref, options={"popsize": 0}, **kw)
    with pytest.raises(ParameterError, match="warm_start"):
        optimize(arm, ref, options={"warm_start": "no"}, **kw)


@pytest.mark.parametrize("kwargs, words", [
    ({"switch": "sign"}, ["controller=VSC(switch='sign')"]),
    ({"k_sigma": 0.02}, ["controller=VSC(k_sigma="]),
    ({"lam0": 20.0}, ["controller=VSC(lam=", "x0="]),
    ({"maxiter": 3}, ["options={'maxiter': ...}"]),
    ({"seed": 3}, ["options={'seed': ...}"]),
    ({"ew_max_limit": 0.5}, ["constraints={'ew_max_mm': ...}"]),
    ({"chattering_limit": 5.0}, ["constraints={'chattering_max_hz': ...}"]),
    ({"joint_gains": {2: (1, 2)}}, ["layout=pinvsc.MixedLayout(joint_gains="]),
    ({"sample_period": 1e-3}, ["settings=", "sample_period="]),
    ({"frobnicate": 1}, ["'frobnicate'", "options", "settings"]),
])
def test_moved_keywords_say_where_they_went(arm, ref, kwargs, words):
    with pytest.raises(ParameterError) as info:
        optimize(arm, ref, **kwargs)
    for w in words:
        assert w in str(info.value), (w, str(info.value))
