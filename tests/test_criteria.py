"""The criteria registry: a criterion added by name reaches metrics and optimize; the study keeps the paper's four."""

import numpy as np
import pytest

import pinvsc
from pinvsc.criteria import PAPER_CRITERIA, criteria, criterion, register_criterion, unregister_criterion
from pinvsc.errors import ChoiceError, ParameterError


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
    res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"), horizon=0.3, record="metrics")
    m = res.metrics()
    assert m["PEAK"] == pytest.approx(m["ew_max_mm"] * 1e-3, rel=1e-12)
    opt = pinvsc.optimize(arm, ref, criterion="PEAK", maxiter=3, horizon=0.3, basin_check=0, progress=False)
    assert opt.criterion == "PEAK" and np.isfinite(opt.fun)
    # the study pins the paper's four whatever is registered
    from pinvsc.study import StudyConfig

    assert tuple(StudyConfig().criteria) == PAPER_CRITERIA


def test_registry_refuses_bad_names(peak_criterion):
    with pytest.raises(ParameterError, match="already registered"):
        register_criterion("ITAE", lambda e, t: e)
    with pytest.raises(ParameterError, match="identifier"):
        register_criterion("2nd", lambda e, t: e)
    with pytest.raises(ParameterError, match="paper"):
        unregister_criterion("IAE")


def test_constraints_argument(arm, ref):
    opt = pinvsc.optimize(arm, ref, maxiter=3, horizon=0.3, basin_check=0, default_constraints=False,
                          constraints={"ew_max_mm": 0.5, "chattering_max_hz": 5})
    assert opt.settings["constraints"] == {"ew_max_mm": 0.5, "chattering_max_hz": 5}
    kept = pinvsc.optimize(arm, ref, maxiter=3, horizon=0.3, basin_check=0, constraints={"ew_max_mm": 0.4})
    assert kept.settings["constraints"]["ew_max_mm"] == 0.4 and "current_ratio_max" in kept.settings["constraints"]
    with pytest.raises(ParameterError, match="'ew_max_mm'"):
        pinvsc.optimize(arm, ref, maxiter=3, horizon=0.3, constraints={"tracking": 1.0})
    with pytest.raises(ParameterError, match="chattering_limit"):
        pinvsc.optimize(arm, ref, maxiter=3, horizon=0.3, chattering_limit=-1.0)
