"""The real arms of examples/arms (public descriptions: UR5, Kinova Gen3, SO-101, SO-100) load as
committed, their scenarios carry the hold and the demand that `pinvsc init` writes, and their
tuned gains, as examples/arms/README.md reports them, settle without chattering in a 1 s hold."""

from __future__ import annotations

from pathlib import Path

import pytest

import pinvsc
from pinvsc.sim import acceptance
from pinvsc.scenario.files import load_scenario
from pinvsc.scenario.build import build_arm, build_controller, build_reference, sim_kwargs

ARMS = Path(__file__).resolve().parents[1] / "examples" / "arms"
SCENARIOS = sorted(ARMS.glob("*/*.toml"))
# The gains `pinvsc optimize NAME.toml` returned with the default constraints (examples/arms/README.md)
TUNED = {"ur5": (36.896560267754225, 22.388525495842302), "so101": (57.75298003327373, 2.924585531373996), "so100": (44.08870613574982, 12.0)}


def test_the_four_arms_are_there():
    assert {p.stem for p in SCENARIOS} == {"ur5", "gen3_6dof", "so101", "so100"}


@pytest.fixture(scope="module", params=SCENARIOS, ids=lambda p: p.stem)
def setup(request):
    sc = load_scenario(request.param)
    arm = build_arm(sc)
    return request.param.stem, sc, arm, build_reference(sc, arm)


def test_scenario_loads_with_its_hold_and_demand(setup):
    name, sc, arm, ref = setup
    assert sc.section("path")["hold"] == ref.hold >= 1.0
    assert sc.section("optimize")["demand_mm"] > 0 and "maxiter" not in sc.section("optimize")
    assert sc.section("path")["orientation"] == ("free" if arm.nv < 6 else "hold")
    m = pinvsc.simulate(arm, ref, build_controller(sc), record="metrics", **sim_kwargs(sc)).metrics()
    assert not m["diverged"] and m["current_ratio_max"] < 1


@pytest.mark.parametrize("name", sorted(TUNED))
def test_tuned_gains_settle_in_a_one_second_hold(name):
    sc = load_scenario(ARMS / name / f"{name}.toml")
    arm = build_arm(sc)
    ref = build_reference(sc, arm).with_hold(1.0)
    lam, gamma = TUNED[name]
    m = pinvsc.simulate(arm, ref, build_controller(sc).replace(lam=lam, gamma=gamma), record="metrics",
                        **sim_kwargs(sc)).metrics()
    assert m["chattering_hold_hz"] <= acceptance.CHATTERING_HZ
    assert m["ew_max_mm"] <= 1.5 * m["ew_path_max_mm"] and m["current_ratio_max"] <= 1 and not m["diverged"]
