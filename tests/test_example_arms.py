"""The real arms of examples/arms (public descriptions: UR5, Kinova Gen3, SO-101, SO-100) load as
committed, their scenarios carry the hold and the demand that `pinvsc init` writes, and their
tuned gains, as examples/arms/README.md reports them, settle without chattering in a 1 s hold."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pinvsc
from pinvsc.sim import acceptance
from pinvsc.scenario.files import load_scenario

ARMS = Path(__file__).resolve().parents[1] / "examples" / "arms"
SCENARIOS = sorted(p for p in ARMS.glob("*/*.toml") if p.stem == p.parent.name)  # NAME/NAME.toml, init's
# the 6-DOF arms' path examples (examples/arms/write_path_examples.py): a circle, a square, poses
PATH_EXAMPLES = sorted(p for p in ARMS.glob("*/*.toml") if p.stem != p.parent.name)
# The gains `pinvsc optimize NAME.toml` returned with the default constraints (examples/arms/README.md)
TUNED = {"ur5": (408.57921297167195, 48.0), "so101": (57.75298003327373, 2.924585531373996), "so100": (44.08870613574982, 12.0)}


def test_the_four_arms_are_there():
    assert {p.stem for p in SCENARIOS} == {"ur5", "gen3_6dof", "so101", "so100"}
    assert [f"{p.parent.name}/{p.stem}" for p in PATH_EXAMPLES] == [
        f"{arm}/{kind}" for arm in ("gen3_6dof", "ur5") for kind in ("circle", "poses", "square")]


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


def _tool_positions(arm, ref, n: int = 200):
    q = ref.sample(np.linspace(0.0, ref.duration, n))["q"]
    return np.array([arm.tool_position(qi) for qi in q])


@pytest.mark.parametrize("path", PATH_EXAMPLES, ids=lambda p: f"{p.parent.name}-{p.stem}")
def test_path_examples_lie_on_their_geometry_and_run(path):
    """The acceptance paths on two 6-DOF arms: a 4 cm circle in 2 s (held), a blended 4-waypoint square,
    10 poses turning 20 deg about the tool's z axis (followed); each on its geometry at 200 instants."""
    sc = load_scenario(path)
    arm, ref, ctl, settings = sc.build()
    assert arm.nv == 6 and ref.hold == 1.0
    x = _tool_positions(arm, ref)
    shape = sc.path.shape
    if path.stem == "circle":
        e1, e2, n = shape.plane
        assert shape.radius == 0.04 and ref.duration == 2.0 and ref.orientation == "hold"
        assert np.abs(np.linalg.norm(x - shape.center, axis=1) - 0.04).max() < 1e-6
        assert np.abs((x - shape.center) @ n).max() < 1e-6
    elif path.stem == "square":
        pts = shape.points
        assert len(pts) == 5 and np.array_equal(pts[0], pts[-1]) and shape.blend_radius > 0
        normal = np.cross(pts[1] - pts[0], pts[3] - pts[0])
        assert np.abs((x - pts[0]) @ (normal / np.linalg.norm(normal))).max() < 1e-6
        assert ref.orientation == "hold"
    else:
        assert len(shape.positions) == 10 and ref.orientation == "follow"
        r = ref.sample(np.array([0.0, ref.duration]))
        turn = r["R"][0].T @ r["R"][1]  # in the tool frame: a turn about its z axis
        assert np.degrees(np.arctan2(turn[1, 0], turn[0, 0])) == pytest.approx(20.0, abs=1e-6)
        assert np.abs(turn[2] - [0, 0, 1]).max() < 1e-8  # the CSV has 9 decimals
        rot = np.array([arm.tool_pose(q).rotation for q in ref.sample(np.linspace(0, ref.duration, 50))["q"]])
        assert np.abs(rot - ref.sample(np.linspace(0, ref.duration, 50))["R"]).max() < 1e-6
    m = pinvsc.simulate(arm, ref, ctl, settings.replace(horizon=0.2), sensor=sc.sensor,
                        record="metrics").metrics()
    assert not m["diverged"]
