"""The criteria registry: a criterion added by name reaches metrics and optimize; the study keeps the paper's four."""

import dataclasses
import importlib
import os
import sys

import numpy as np
import pytest

import pinvsc
from pinvsc.sim.integrals import PAPER_CRITERIA, criteria, criterion, register_criterion, unregister_criterion
from pinvsc.errors import ChoiceError, ParameterError
from pinvsc.tuning.parallel import optimize_many


def short(arm, horizon):
    """The arm's own simulation settings over a shorter horizon."""
    return dataclasses.replace(arm.sim_settings, horizon=horizon)


def test_paper_criteria_by_their_equations():
    t = np.linspace(0.0, 2.0, 2001)
    e = np.full_like(t, -0.5)
    assert criterion(e, t, "IAE") == pytest.approx(1.0)
    assert criterion(e, t, "ISE") == pytest.approx(0.5)
    assert criterion(e, t, "ITAE") == pytest.approx(0.5 * 2.0**2 / 2)
    assert criterion(e, t, "ITSE") == pytest.approx(0.25 * 2.0**2 / 2)
    with pytest.raises(ChoiceError, match="'ITAE'"):
        criterion(e, t, "MSE")


@pytest.fixture
def peak_criterion():
    register_criterion("PEAK", lambda err, t: np.max(np.abs(err), axis=-1))
    yield "PEAK"
    unregister_criterion("PEAK")


def test_a_registered_criterion_reaches_metrics_and_optimize(arm, ref, peak_criterion):
    assert "PEAK" in criteria()
    res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"), record="metrics",
                          settings=arm.sim_settings.replace(horizon=0.3))
    m = res.metrics()
    assert m["PEAK"] == pytest.approx(m["ew_max_mm"] * 1e-3, rel=1e-12)
    opt = pinvsc.optimize(arm, ref, criterion="PEAK", settings=short(arm, 0.3),
                          options={"maxiter": 3, "basin_check": 0, "progress": False})
    assert opt.criterion == "PEAK" and np.isfinite(opt.fun)
    # the study pins the paper's four whatever is registered
    from pinvsc.paper.config import StudyConfig

    assert tuple(StudyConfig().criteria) == PAPER_CRITERIA


def test_registry_refuses_bad_names(peak_criterion):
    with pytest.raises(ParameterError, match="already registered"):
        register_criterion("ITAE", lambda e, t: e)
    with pytest.raises(ParameterError, match="identifier"):
        register_criterion("2nd", lambda e, t: e)
    with pytest.raises(ParameterError, match="paper"):
        unregister_criterion("IAE")


def test_constraints_argument(arm, ref):
    kw = dict(settings=short(arm, 0.3), options={"maxiter": 3, "basin_check": 0})
    opt = pinvsc.optimize(arm, ref, default_constraints=False, constraints={"ew_max_mm": 0.5, "chattering_max_hz": 5},
                          **kw)
    assert opt.settings["constraints"] == {"ew_max_mm": 0.5, "chattering_max_hz": 5}
    kept = pinvsc.optimize(arm, ref, constraints={"ew_max_mm": 0.4}, **kw)
    assert kept.settings["constraints"]["ew_max_mm"] == 0.4 and "current_ratio_max" in kept.settings["constraints"]
    with pytest.raises(ParameterError, match="'ew_max_mm'"):
        pinvsc.optimize(arm, ref, constraints={"tracking": 1.0}, **kw)
    with pytest.raises(ParameterError, match="chattering_max_hz"):
        pinvsc.optimize(arm, ref, constraints={"chattering_max_hz": -1.0}, **kw)


# A criterion in a module of its own, as a user writes one: workers import it by name.
_PEAK_MODULE = """
import numpy as np


def peak(err, t):
    return np.max(np.abs(err), axis=-1)
"""


@pytest.fixture
def module_criterion(tmp_path, monkeypatch):
    name = "pinvsc_test_module_criterion"
    (tmp_path / f"{name}.py").write_text(_PEAK_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")])))
    register_criterion("PEAKM", importlib.import_module(name).peak)
    yield "PEAKM"
    unregister_criterion("PEAKM")
    sys.modules.pop(name, None)


@pytest.mark.slow
def test_a_registered_criterion_reaches_the_pool_workers(arm, ref, module_criterion):
    """Spawned workers see only the paper's four unless the task brings the parent's criteria."""
    tasks = [dict(arm=arm, ref=ref, criterion="PEAKM", controller=pinvsc.VSC(switch=sw), settings=short(arm, 0.2),
                  options={"maxiter": 3, "basin_check": 0}) for sw in ("sat", "sign")]
    pooled = optimize_many(tasks, max_workers=2, progress=False)
    for task, r in zip(tasks, pooled):
        serial = pinvsc.optimize(**{**task, "options": {**task["options"], "progress": False}})
        np.testing.assert_array_equal(r.x, serial.x)
        assert r.criterion == "PEAKM" and r.fun == serial.fun and r.nfev == serial.nfev
        assert r.metrics["PEAKM"] == serial.metrics["PEAKM"]


def test_a_lambda_criterion_is_refused_before_any_work(arm, ref, peak_criterion):
    import concurrent.futures as cf

    task = dict(arm=arm, ref=ref, criterion="IAE", options={"maxiter": 2}, settings=short(arm, 0.2))
    with cf.ThreadPoolExecutor(1) as ex:
        for kw in (dict(max_workers=2), dict(executor=ex)):
            with pytest.raises(ParameterError, match="'PEAK'.*module-level function in an importable module"):
                optimize_many([task], progress=False, **kw)


def test_portable_criteria_and_install():
    from pinvsc.sim.integrals import install_criteria, portable_criteria

    def nested(err, t):
        return np.sum(err, axis=-1)

    assert portable_criteria() == ()
    register_criterion("NESTED", nested)
    try:
        with pytest.raises(ParameterError, match="'NESTED'"):
            portable_criteria()
    finally:
        unregister_criterion("NESTED")
    # a worker installs what it is sent, replacing a stale function of the same name; the paper's stay
    install_criteria([("NESTED", nested), ("IAE", nested)])
    try:
        assert criteria()[-1] == "NESTED" and criterion(np.ones(3), np.arange(3.0), "IAE") == 2.0
        install_criteria([("NESTED", lambda err, t: np.max(err, axis=-1))])
        assert criterion(np.arange(3.0), np.arange(3.0), "NESTED") == 2.0
    finally:
        unregister_criterion("NESTED")
