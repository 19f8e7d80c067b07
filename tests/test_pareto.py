"""The e_wmax-E Pareto front: monotone, containing or dominating every
criterion's optimum and the non-optimal gains, built from real runs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import pinvsc
from pinvsc.sim.integrals import criteria
from pinvsc.errors import ParameterError
from pinvsc.analyses.tradeoff import non_dominated, pareto

QUICK = dict(budgets=3, grid=5, maxiter=8)


@pytest.fixture(scope="module")
def front_and_optima(arm):
    ref = pinvsc.paper_reference(arm)
    settings = replace(arm.sim_settings, horizon=1.5)
    optima = {c: pinvsc.optimize(arm, ref, criterion=c, settings=settings,
                                 options={"maxiter": 8, "basin_check": 0, "progress": False}).controller
              for c in ("IAE", "ISE", "ITAE", "ITSE")}
    marks = {"non-optimal": pinvsc.paper_vsc("sat"), **{f"{c} optimum": ctl for c, ctl in optima.items()}}
    return pareto(arm, ref, switch="sat", marks=marks, settings=settings, **QUICK), ref


def test_the_front_is_monotone(front_and_optima):
    front, _ = front_and_optima
    fp = front.front_points()
    assert len(fp) >= 2
    e = [p["energy_J"] for p in fp]
    w = [p["ew_max_mm"] for p in fp]
    assert e == sorted(e)  # by increasing energy ...
    assert all(b < a for a, b in zip(w, w[1:]))  # ... the error strictly falls: less energy never less error
    assert any(p["source"].startswith("E <=") for p in fp) or any(p["source"] == "min e_wmax" for p in fp)


def test_the_front_contains_or_dominates_every_marked_optimum(front_and_optima):
    front, _ = front_and_optima
    assert set(front.marks) == {"non-optimal"} | {f"{c} optimum" for c in ("IAE", "ISE", "ITAE", "ITSE")}
    for name, point in front.marks.items():
        assert front.dominates_or_contains(point), name
    # and the non-optimal gains are beaten, not on the front
    non_opt = front.marks["non-optimal"]
    assert any(p["ew_max_mm"] < non_opt["ew_max_mm"] and p["energy_J"] <= non_opt["energy_J"] * 1.2
               for p in front.front_points())


def test_front_points_are_real_runs(front_and_optima, arm):
    front, ref = front_and_optima
    p = front.front_points()[0]
    m = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat").replace(**p["x"]), record="metrics",
                        settings=arm.sim_settings.replace(horizon=1.5)).metrics()
    assert m["ew_max_mm"] == pytest.approx(p["ew_max_mm"], rel=1e-9)
    assert m["energy_J"] == pytest.approx(p["energy_J"], rel=1e-9)
    assert "EWMAX" not in criteria()  # the sweep's criterion was removed after it


def test_non_dominated_filter():
    pts = [{"energy_J": e, "ew_max_mm": w} for e, w in
           [(1, 5), (2, 3), (2, 4), (3, 3), (4, 1), (0.5, np.inf), (5, 1)]]
    assert non_dominated(pts) == [0, 1, 4]


def test_bad_pareto_arguments(arm, ref):
    with pytest.raises(ParameterError, match="budgets=0"):
        pareto(arm, ref, budgets=0)
    with pytest.raises(ParameterError, match=r"bounds\['lam'\] = \(0.0, 10.0\)"):
        pareto(arm, ref, bounds={"lam": (0.0, 10.0)})
    with pytest.raises(ParameterError, match="settings="):
        pareto(arm, ref, horizon=1.0)


def test_cli_pareto(tmp_path, capsys):
    import json

    from pinvsc.cli.parser import main

    assert main(["pareto", "--budgets", "2", "--grid", "4", "--maxiter", "4", "--horizon", "0.5", "--quiet",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "non-optimal (paper): E = " in out and ("dominated by the front" in out or "on the front" in out)
    data = json.loads((tmp_path / "pareto.json").read_text())
    assert data["front"] and (tmp_path / "pareto.png").stat().st_size > 10_000


def test_the_budget_searches_in_lock_step_give_the_front_of_one_by_one(arm, monkeypatch):
    """The budgets' searches run in lock-step (one batch per iteration); one after the other they give the
    same points, to the last bit."""
    from pinvsc.tuning import lockstep

    class OneByOne:
        def run(self, jobs, on_result=None):
            return [job() for job in jobs]

    ref, settings = pinvsc.paper_reference(arm), replace(arm.sim_settings, horizon=1.5)
    together = pareto(arm, ref, switch="sat", settings=settings, **QUICK)
    monkeypatch.setattr(lockstep, "LockStep", OneByOne)
    alone = pareto(arm, ref, switch="sat", settings=settings, **QUICK)
    searched = lambda f: [p for p in f.points if p["source"].startswith("E <=")]  # noqa: E731
    assert len(searched(alone)) >= 2
    assert searched(alone) == searched(together)
