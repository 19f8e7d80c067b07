"""One scheduler of batches (pinvsc.sim.batches): requests with one batch key are one simulate call, and
every request gets the runs it would get alone, whether the batches run one after the other or side by
side on threads."""

from __future__ import annotations

import numpy as np
import pytest

import pinvsc
from pinvsc.sim import batches
from pinvsc.sim.batches import Request, simulate_batches


@pytest.fixture(scope="module")
def requests(arm):
    ref = pinvsc.paper_reference(arm)
    short = arm.sim_settings.replace(horizon=0.6)
    slower = short.replace(sample_period=2 * short.sample_period)
    sat = lambda lam: pinvsc.VSC(lam=np.atleast_2d(lam).T, gamma=3.837, switch="sat")  # noqa: E731
    return [Request(arm, ref, sat([20.0, 30.0]), short), Request(arm, ref, pinvsc.paper_vsc("sign"), short),
            Request(arm, ref, sat([40.0]), short), Request(arm, ref, sat([25.0]), slower),
            Request(arm, ref, pinvsc.paper_vsc("sign").replace(lam=15.0), short)]


def _numbers(res):
    m = res.metrics_arrays()
    return {k: np.asarray(m[k]).tolist() for k in ("ew_max_mm", "energy_J", "ITAE", "chattering_max_hz")}


def test_requests_of_one_key_share_a_call_and_get_their_own_runs(requests, monkeypatch):
    calls = []
    real = batches.simulate_group
    monkeypatch.setattr(batches, "simulate_group", lambda group: calls.append(len(group)) or real(group))
    out = simulate_batches(requests)
    assert sorted(calls) == [1, 2, 2]  # sat x2 (one period), sign x2, the other period's sat alone
    assert [r.K for r in out] == [2, 1, 1, 1, 1]
    for req, res in zip(requests, out):
        alone = pinvsc.simulate(req.arm, req.ref, req.controller, req.settings, record="metrics")
        assert _numbers(res) == _numbers(alone)  # to the last bit


def test_batches_side_by_side_on_threads_give_the_same_runs(requests):
    one_by_one = simulate_batches(requests)
    side_by_side = simulate_batches(requests, workers=2)
    assert [_numbers(r) for r in side_by_side] == [_numbers(r) for r in one_by_one]
