"""The real arms of examples/arms (public descriptions: UR5, Kinova Gen3, SO-101, SO-100) load as
committed, their scenarios carry the hold and the demand that `pinvsc init` writes, and their
tuned gains, as examples/arms/README.md reports them, settle without chattering in a 1 s hold."""

from __future__ import annotations

from pathlib import Path

import pytest

import pinvsc
from pinvsc.sim import acceptance
from pinvsc.scenario.files import load_scenario

ARMS = Path(__file__).resolve().parents[1] / "examples" / "arms"
SCENARIOS = sorted(ARMS.glob("*/*.toml"))
# The gains `pinvsc optimize NAME.toml` returned with the default constraints (examples/arms/README.md)
TUNED = {"ur5": (36.896560267754225, 22.388525495842302), "so101": (57.75298003327373, 2.924585531373996), "so100": (44.08870613574982, 12.0)}


def test_the_four_arms_are_there():
    assert {p.stem for p in SCENARIOS} == {"ur5", "gen3_6dof", "so101", "so100"}


@pytest.fixture(scope="module", params=SCENARIOS, ids=lambda p: p.stem)
def setup(request):
    sc = load_scenario(request.param)
    return (request.param.stem, sc, *sc.build())


def test_scenario_loads_with_its_hold_and_demand(setup):
    name, sc, arm, ref, ctl, settings = setup
    assert sc.path.hold == ref.hold >= 1.0
    assert sc.optimize.demand_mm > 0 and "maxiter" not in sc.optimize.kwargs
    assert sc.path.orientation == ("free" if arm.nv < 6 else "hold")
    m = pinvsc.simulate(arm, ref, ctl, settings, sensor=sc.sensor, record="metrics").metrics()
    assert not m["diverged"] and m["current_ratio_max"] < 1


@pytest.mark.parametrize("name", sorted(TUNED))
def test_tuned_gains_settle_in_a_one_second_hold(name):
    sc = load_scenario(ARMS / name / f"{name}.toml")
    arm, ref, ctl, settings = sc.build()
    lam, gamma = TUNED[name]
    m = pinvsc.simulate(arm, ref.with_hold(1.0), ctl.replace(lam=lam, gamma=gamma), settings, sensor=sc.sensor,
                        record="metrics").metrics()
    assert m["chattering_hold_hz"] <= acceptance.CHATTERING_HZ
    assert m["ew_max_mm"] <= 1.5 * m["ew_path_max_mm"] and m["current_ratio_max"] <= 1 and not m["diverged"]
