"""Issue 10: bad arguments at the API boundary raise a PinvscError naming the culprit;
diverged runs score inf in every metric; optimize stays in its bounds and says when nothing converged."""

import warnings
from dataclasses import replace

import numpy as np
import pytest

import pinvsc
from pinvsc import checks
from pinvsc.errors import ChoiceError, OptimizationError, ParameterError, PinvscError, ResourceError
from pinvsc.paths.reference import PAPER_END, PAPER_Q0, PAPER_START


def line(arm, **kw):
    start, end = kw.pop("start", PAPER_START), kw.pop("end", PAPER_END)
    return pinvsc.line_reference(arm, start, end, kw.pop("duration", 4.44), q0=np.array(PAPER_Q0), **kw)


def raises(err, words, fn, *args, **kwargs):
    with pytest.raises(err) as info:
        fn(*args, **kwargs)
    for w in words:
        assert w in str(info.value), (w, str(info.value))
    return info.value


# ----------------------------------------------------------------- line_reference
@pytest.mark.parametrize("kw, words", [
    ({"start": (np.nan, 0.0, 0.0)}, ["start", "finite"]),
    ({"end": (0.2, 0.0, np.nan)}, ["end", "finite"]),
    ({"start": "abc"}, ["start", "(3,)"]),
    ({"end": "0.2, 0, 0.4"}, ["end", "(3,)"]),
    ({"start": (0.2, 0.0)}, ["start", "shape (2,)", "(3,)"]),
    ({"rotation": np.eye(2)}, ["rotation", "(3, 3)"]),
    ({"rotation": 2.0 * np.eye(3)}, ["rotation", "not a rotation", "det"]),
    ({"rotation": np.diag([1.0, 1.0, -1.0])}, ["rotation", "det R = -1"]),
    ({"rotation": np.full((3, 3), np.nan)}, ["rotation", "finite"]),
    ({"n_knots": 1}, ["n_knots", ">= 2"]),
    ({"n_knots": 0}, ["n_knots", ">= 2"]),
    ({"n_knots": 20.5}, ["n_knots", "whole number"]),
    ({"n_knots": "201"}, ["n_knots"]),
    ({"duration": "4.44"}, ["duration", "> 0"]),
    ({"duration": np.inf}, ["duration", "finite"]),
    ({"blend": 0.9}, ["blend", "<= 0.5"]),
    ({"check": "yes"}, ["check", "True or False"]),
])
def test_bad_line_reference(arm, kw, words):
    raises(ParameterError, words, line, arm, **kw)


def test_line_reference_rejects_unknown_profile_type(arm):
    raises(ChoiceError, ["profile", "'trapezoid'", "'quintic'"], line, arm, profile=["quintic"])


def test_a_slightly_perturbed_rotation_is_accepted(arm):
    R = pinvsc.paper_reference(arm).rotation
    ref = line(arm, rotation=R + 1e-9, n_knots=21)
    assert np.allclose(ref.rotation, R)


# ------------------------------------------------------------------- simulate
@pytest.mark.parametrize("kw, err, words", [
    ({"sample_period": "8e-4"}, ParameterError, ["sample_period='8e-4'", "> 0"]),
    ({"substeps": float("nan")}, ParameterError, ["substeps=nan", "whole number"]),
    ({"substeps": 1.5}, ParameterError, ["substeps=1.5", "whole number"]),
    ({"substeps": True}, ParameterError, ["substeps=True"]),
    ({"threads": "2"}, ParameterError, ["threads='2'", ">= 1"]),
    ({"threads": 0}, ParameterError, ["threads=0"]),
    ({"delay": "1"}, ParameterError, ["delay='1'"]),
    ({"horizon": float("nan")}, ParameterError, ["horizon=nan"]),
    ({"record_period": -1e-3}, ParameterError, ["record_period"]),
    ({"initial": 3}, ChoiceError, ["initial=3", "'equilibrium'"]),
    ({"horizn": 1.0}, ParameterError, ["'horizn'", "fields", "horizon"]),
])
def test_bad_simulation_settings(arm, kw, err, words):
    raises(err, words, arm.sim_settings.replace, **kw)


@pytest.mark.parametrize("kw, err, words", [
    ({"record": None}, ChoiceError, ["record", "'metrics'"]),
    ({"check_limits": "no"}, ParameterError, ["check_limits"]),
    ({"settings": {"horizon": 1.0}}, ParameterError, ["settings", "SimSettings", "dict"]),
    ({"foo": 1}, ParameterError, ["'foo'", "settings", "sensor", "record"]),
    ({"horizon": 2.0}, ParameterError, ["'horizon'", "settings=", "replace(horizon="]),
    ({"sample_period": 1e-3, "delay": 1}, ParameterError, ["'delay', 'sample_period'", "settings="]),
])
def test_bad_simulate_arguments(arm, ref, kw, err, words):
    raises(err, words, pinvsc.simulate, arm, ref, pinvsc.paper_vsc(), **kw)


def test_huge_horizon_is_refused_with_the_memory_it_would_take(arm, ref):
    e = raises(ResourceError, ["GiB", "record='metrics'", "record_period", "horizon"],
               pinvsc.simulate, arm, ref, pinvsc.paper_vsc(), arm.sim_settings.replace(horizon=1e7))
    assert isinstance(e, ParameterError)
    need = float(str(e).split("would need ")[1].split(" GiB")[0])
    assert need > checks.MEMORY_LIMIT / 2**30


def test_memory_estimate_counts_the_batch(arm, ref):
    # 0.2 s is small for one run; a batch of a million runs is not (and fails before allocating)
    ctl = pinvsc.VSC(lam=np.full((1_000_000, 1), 13.74))
    raises(ResourceError, ["1000000 runs", "GiB"], pinvsc.simulate, arm, ref, ctl,
           arm.sim_settings.replace(horizon=0.2))


@pytest.mark.parametrize("which", ["arm", "ref"])
def test_simulate_needs_an_arm_and_a_reference(arm, ref, which):
    args = {"arm": arm, "ref": ref, which: None}
    raises(ParameterError, [which, "NoneType"], pinvsc.simulate, args["arm"], args["ref"], pinvsc.paper_vsc())


@pytest.mark.parametrize("kw, word", [
    ({"sample_period": None}, "sample_period"),
    ({"sample_period": np.inf}, "sample_period"),
    ({"substeps": 2.5}, "substeps"),
    ({"divergence_margin": -0.1}, "divergence_margin"),
    ({"horizon": "1"}, "horizon"),
    ({"initial": "hover"}, "initial"),
])
def test_bad_sim_settings(kw, word):
    raises(ParameterError, [word], pinvsc.SimSettings, **kw)


def test_whole_float_settings_still_accepted(arm, ref):
    a = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), record="metrics",
                        settings=arm.sim_settings.replace(substeps=8.0, horizon=0.05))
    b = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), record="metrics",
                        settings=arm.sim_settings.replace(substeps=8, horizon=0.05))
    np.testing.assert_array_equal(a.traces["q"], b.traces["q"])
    assert a.sim_settings.substeps == 8 and isinstance(a.sim_settings.substeps, int)


# --------------------------------------------------------------- controllers, sensor
@pytest.mark.parametrize("cls, kw, word", [
    (pinvsc.VSC, {"k_sigma": 0.0}, "k_sigma"),
    (pinvsc.SuperTwisting, {"k_sigma": 0.0}, "k_sigma"),
    (pinvsc.VSC, {"lam": "fast"}, "lam"),
    (pinvsc.VSC, {"gamma": None}, "gamma"),
    (pinvsc.VSC, {"gamma": True}, "gamma"),
    (pinvsc.VSC, {"lam": []}, "lam"),
    (pinvsc.PD, {"kp": np.nan}, "kp"),
    (pinvsc.PD, {"kd": -1.0}, "kd"),
    (pinvsc.SuperTwisting, {"z_max": 0.0}, "z_max"),
])
def test_bad_gains(cls, kw, word):
    raises(ParameterError, [word], cls, **kw)


def test_vsc_switch_of_wrong_type():
    raises(ChoiceError, ["switch", "'sat'"], pinvsc.VSC, switch=["sat"])


@pytest.mark.parametrize("seed", [-1, "7", 1.5, [1, -2], True])
def test_bad_sensor_seed_at_construction(seed):
    raises(ParameterError, ["seed"], pinvsc.Sensor, noise_std=1e-3, seed=seed)


# ------------------------------------------------------------------- optimize
FAST = {"options.maxiter": 2, "options.basin_check": 0, "options.progress": False}


def _optimize_kwargs(arm, kw: dict) -> dict:
    """``options.KEY`` into ``options``, ``mixed.FIELD`` into a MixedLayout, the rest as given."""
    out = {"settings": replace(arm.sim_settings, horizon=0.05), "options": {}}
    mixed = {}
    for key, value in kw.items():
        group, _, name = key.rpartition(".")
        if group == "options":
            out["options"][name] = value
        elif group == "mixed":
            mixed[name] = value
        else:
            out[key] = value
    if mixed:
        out["layout"] = pinvsc.MixedLayout(**mixed)
    return out


@pytest.mark.parametrize("kw, err, words", [
    ({"bounds": {"lam": (1.0,)}}, OptimizationError, ["bounds['lam']", "pair"]),
    ({"bounds": {"lam": None}}, OptimizationError, ["'lam'", "bounds"]),
    ({"bounds": {"lam": "ab"}}, OptimizationError, ["bounds['lam']", "pair"]),
    ({"bounds": {"lam": ("1", "200")}}, OptimizationError, ["bounds['lam'] lo='1'"]),
    ({"bounds": {"lam": (np.nan, 200.0)}}, OptimizationError, ["bounds['lam'] lo=nan"]),
    ({"bounds": "lam"}, OptimizationError, ["bounds='lam'", "dict"]),
    ({"bounds": {"lam": (1.0, 1e300)}}, OptimizationError, ["bounds['lam'] hi=1e+300", "1e+12"]),
    ({"bounds": {"lam": (1e-9, 1e5)}}, OptimizationError, ["bounds['lam']", "ratio"]),
    ({"x0": "abc"}, OptimizationError, ["x0='abc'"]),
    ({"x0": [13.74, np.nan]}, OptimizationError, ["x0", "finite"]),
    ({"options.seed": -1, "method": "differential-evolution"}, ParameterError, ["options['seed']=-1", ">= 0"]),
    ({"options.seed": "0"}, ParameterError, ["options['seed']='0'"]),
    ({"mixed.joint_loops": [1.5]}, ParameterError, ["joint_loops entry=1.5", "loop index"]),
    ({"mixed.tool_loops": 0}, ParameterError, ["tool_loops=0"]),
    ({"foo": 1}, ParameterError, ["'foo'", "settings", "sensor", "options"]),
    ({"threads": "2"}, ParameterError, ["threads=", "settings="]),
    ({"settings": "fast"}, ParameterError, ["settings", "SimSettings"]),
    ({"options.maxiter": 0}, ParameterError, ["options['maxiter']=0"]),
    ({"options.popsize": 2.5}, ParameterError, ["options['popsize']=2.5"]),
    ({"options.xatol": -1.0}, ParameterError, ["options['xatol']=-1.0"]),
    ({"options.callback": 3}, ParameterError, ["options['callback']=3"]),
    ({"tune": 5}, ParameterError, ["tune=5"]),
    ({"k_sigma": 0.0}, ParameterError, ["k_sigma=", "controller=VSC(k_sigma="]),
    ({"mixed.joint_gains": {"x": (1.0, 2.0)}}, ParameterError, ["joint_gains loop='x'"]),
])
def test_bad_optimize_arguments(arm, ref, kw, err, words):
    raises(err, words, pinvsc.optimize, arm, ref, **_optimize_kwargs(arm, {**FAST, **kw}))


def test_landscape_checks_its_simulate_keywords(arm, ref):
    from pinvsc.analyses.gain_map import landscape

    raises(ParameterError, ["landscape", "'horizn'", "settings"], landscape, arm, ref, horizn=0.1)
    raises(ParameterError, ["landscape", "'horizon'", "settings="], landscape, arm, ref, horizon=0.1)
    raises(ParameterError, ["chunk=0.5"], landscape, arm, ref, chunk=0.5, settings=arm.sim_settings.replace(horizon=0.01))


def test_differential_evolution_stays_inside_wide_bounds(arm, ref):
    b = {"lam": (1.0, 1e6), "gamma": (0.2, 12.0)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = pinvsc.optimize(arm, ref, method="differential-evolution", bounds=b,
                            options={"maxiter": 1, "popsize": 2, "seed": 0, "progress": False},
                            settings=replace(arm.sim_settings, horizon=0.05))
    for v, name in zip(r.x, r.x_names):
        assert b[name][0] <= v <= b[name][1]


# --------------------------------------------------------------- diverged runs
def test_every_metric_of_a_falling_arm_is_inf(arm, ref):
    """No control at all (PD with zero gains): the arm falls; every metric reads inf."""
    res = pinvsc.simulate(arm, ref, pinvsc.PD(kp=0.0, kd=0.0), record="metrics",
                          settings=arm.sim_settings.replace(horizon=2.0))
    assert res.diverged[0] and 0 < res.diverged_at[0] <= 2.0
    m = res.metrics()
    for key, val in m.items():
        if key not in ("diverged", "pose_length_m"):  # the flag itself, and a setting (the pose length scale)
            assert np.all(np.isinf(val)) and np.all(np.asarray(val) > 0), key
    assert m["diverged"] is True


def test_every_metric_of_a_nan_run_is_inf(arm, ref):
    """Gains whose product overflows make the state NaN: flagged, and inf (never NaN or 0) everywhere."""
    ctl = pinvsc.VSC(lam=np.array([[13.74], [1e300]]), k_sigma=np.array([[0.01], [1e300]]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = pinvsc.simulate(arm, ref, ctl, record="metrics", settings=arm.sim_settings.replace(horizon=0.05))
    m = res.metrics_arrays()
    assert not m["diverged"][0] and m["diverged"][1]
    for key, val in m.items():
        if key not in ("diverged", "pose_length_m"):
            assert np.all(np.isfinite(val[0])), key
            assert np.all(np.isposinf(val[1])), key


def test_lost_tracking_is_divergence(arm, ref):
    """Runs that fall more than LOST_TRACKING from the path are flagged where they cross it."""
    from pinvsc.sim.loop import LOST_TRACKING

    res = pinvsc.simulate(arm, ref, pinvsc.PD(kp=0.0, kd=0.0),
                          settings=arm.sim_settings.replace(horizon=2.0, record_period=arm.sim_settings.sample_period))
    err = np.abs(res.traces["q"][0] - res.ref["q"]).max(axis=1)
    k = int(np.argmax(err > LOST_TRACKING))
    assert err[k] > LOST_TRACKING and np.all(err[:k] <= LOST_TRACKING)
    assert res.diverged_at[0] == res.t[k]


def test_optimize_says_failure_when_every_point_diverges(arm, ref):
    r = pinvsc.optimize(arm, ref, controller=pinvsc.PD(kp=1e-4, kd=0.0), tune=("kp",),
                        bounds={"kp": (0.0, 1e-3)}, settings=replace(arm.sim_settings, horizon=1.0),
                        options={"maxiter": 3, "basin_check": 0, "progress": False})
    assert r.success is False or r.success == np.False_
    assert "diverged" in r.message
    assert all(not s.success for s in r.stages)
    assert 0.0 <= r.x[0] <= 1e-3


def test_the_resource_class_derives_from_the_pinvsc_base():
    assert issubclass(ResourceError, ParameterError) and issubclass(ParameterError, PinvscError)


def test_analyses_take_settings_not_its_fields(arm, ref):
    from pinvsc.analyses.monte_carlo import robustness
    from pinvsc.analyses.tradeoff import pareto

    ctl = {"sat": pinvsc.paper_vsc("sat")}
    raises(ParameterError, ["robustness", "'horizon'", "settings=arm.sim_settings.replace(horizon="],
           robustness, arm, ref, ctl, horizon=0.1)
    raises(ParameterError, ["pareto", "'sample_period'", "settings="], pareto, arm, ref, sample_period=1e-3)
    raises(ParameterError, ["pareto", "'foo'", "valid keywords: settings, sensor"], pareto, arm, ref, foo=1)
    raises(ParameterError, ["optimize", "'horizon'", "settings=arm.sim_settings.replace(horizon="],
           pinvsc.optimize, arm, ref, horizon=0.1)
