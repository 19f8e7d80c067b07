"""Searches in lock-step (pinvsc.tuning.lockstep): the same optimum as alone, errors and Ctrl-C handled."""

from functools import partial

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import ParameterError
from pinvsc.sim.batches import batch_key, merged
from pinvsc.tuning.lockstep import LockStep
from pinvsc.tuning.search import SearchInterrupted, optimize


@pytest.fixture(scope="module")
def paper():
    arm = pinvsc.load_paper_arm()
    return arm, pinvsc.paper_reference(arm)


def _task(arm, ref, criterion, switch="sat", maxiter=60, **extra):
    return {"arm": arm, "ref": ref, "criterion": criterion, "controller": pinvsc.VSC(switch=switch),
            "layout": "shared", "space": "tool", "default_constraints": False,
            "settings": arm.sim_settings.replace(threads=1, horizon=0.6),
            "options": {"maxiter": maxiter, "basin_check": 0, "warm_start": False, "progress": False}} | extra


def test_searches_in_lock_step_reach_the_same_optima_as_alone(paper):
    arm, ref = paper
    tasks = [_task(arm, ref, c) for c in ("IAE", "ITAE")] + [_task(arm, ref, "ISE", "sign"),
                                                            _task(arm, ref, "ITAE", layout="joint-per-loop", space="joint")]
    alone = [optimize(**t) for t in tasks]
    seen = []
    lock = LockStep()
    together = lock.run([partial(optimize, **t) for t in tasks], on_result=lambda i, r: seen.append(i))
    for a, b in zip(alone, together):
        np.testing.assert_allclose(b["x"], a["x"], rtol=1e-12)
        assert b["nfev"] == a["nfev"] and b["fun"] == pytest.approx(a["fun"], rel=1e-12)
        assert b.metrics["ew_max_mm"] == pytest.approx(a.metrics["ew_max_mm"], rel=1e-12)
    assert sorted(seen) == [0, 1, 2, 3]
    # the sat searches shared their batches: fewer simulate calls than runs
    assert lock.batches < 0.7 * lock.runs


def test_a_batch_joins_only_runs_of_one_law_arm_and_settings(paper):
    arm, ref = paper
    sat, sign = pinvsc.VSC(switch="sat"), pinvsc.VSC(switch="sign")
    st = arm.sim_settings
    assert batch_key(arm, ref, sat, st, None) == batch_key(arm, ref, pinvsc.VSC(lam=99.0), st, None)
    assert batch_key(arm, ref, sat, st, None) != batch_key(arm, ref, sign, st, None)
    assert batch_key(arm, ref, sat, st, None) != batch_key(arm, ref, sat, st.replace(delay=2), None)
    assert batch_key(arm, ref, sat, st, None) != batch_key(arm, ref, pinvsc.PD(), st, None)
    both, sizes = merged([pinvsc.VSC(lam=[[1.0, 2.0, 3.0]] * 2), pinvsc.VSC(lam=7.0)], arm.nv)
    assert sizes == [2, 1]
    np.testing.assert_array_equal(both.gains(arm.nv)[0, :, 0], [1.0, 1.0, 7.0])


def test_an_error_in_one_search_stops_the_others_and_is_raised(paper):
    arm, ref = paper
    good = _task(arm, ref, "IAE", maxiter=400)

    def bad():
        optimize(**_task(arm, ref, "IAE", maxiter=3))
        raise ParameterError("a bad search")

    with pytest.raises(ParameterError, match="a bad search"):
        LockStep().run([partial(optimize, **good), bad])


def test_ctrl_c_while_serving_stops_every_search(paper, monkeypatch):
    arm, ref = paper
    lock = LockStep()
    real, calls = lock._serve, []

    def serve(batch):
        calls.append(len(batch))
        if len(calls) == 5:
            raise KeyboardInterrupt
        real(batch)

    monkeypatch.setattr(lock, "_serve", serve)
    with pytest.raises(KeyboardInterrupt):
        lock.run([partial(optimize, **_task(arm, ref, c, maxiter=400)) for c in ("IAE", "ISE")])
    with pytest.raises(KeyboardInterrupt):  # a stopped lock-step takes no more requests
        lock.request(arm, ref, pinvsc.VSC(), arm.sim_settings, None)
    assert issubclass(SearchInterrupted, KeyboardInterrupt)
