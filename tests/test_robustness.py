"""Robustness Monte Carlo: seeded and reproducible, the same as running the
perturbed plants one by one, and on the paper arm a heavier payload leaves
fewer plants inside the 0.5 mm demand for every controller."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import ParameterError
from pinvsc.analyses.monte_carlo import Perturbations, draw, plant, robustness

MODEL_ERROR = dict(link_mass=0.2, friction=0.2, motor=0.2)


@pytest.fixture(scope="module")
def controllers():
    return {"pd": pinvsc.PD(), "sign": pinvsc.paper_vsc("sign"), "sat": pinvsc.paper_vsc("sat"),
            "sta": pinvsc.SuperTwisting(lam=40.0)}


def test_seeded_draws_and_runs_are_bit_for_bit(arm, ref, controllers):
    p = Perturbations(payload=(0.0, 1.0), payload_frame="wrist_mass", counts_per_rev=(None, 4096),
                      noise_std=(0.0, 1e-4), sample_period=(0.8, 1.2), **MODEL_ERROR)
    two = {"sat": controllers["sat"], "pd": controllers["pd"]}
    a = robustness(arm, ref, two, p, n=3, seed=7, settings=arm.sim_settings.replace(horizon=0.3))
    b = robustness(arm, ref, two, p, n=3, seed=7, settings=arm.sim_settings.replace(horizon=0.3))
    assert a.samples == b.samples
    for name in two:
        for key, values in a.metrics[name].items():
            np.testing.assert_array_equal(values, b.metrics[name][key])
    c = robustness(arm, ref, two, p, n=3, seed=8, settings=arm.sim_settings.replace(horizon=0.3))
    assert c.samples != a.samples


def test_the_monte_carlo_equals_the_perturbed_arms_run_one_by_one(arm, ref, controllers):
    p = Perturbations(payload=(0.0, 1.0), payload_frame="wrist_mass", **MODEL_ERROR)
    res = robustness(arm, ref, {"sign": controllers["sign"]}, p, n=3, seed=3, settings=arm.sim_settings.replace(horizon=0.5))
    for i, sample in enumerate(draw(arm, p, 3, 3)):
        one = pinvsc.simulate(plant(arm, sample, "wrist_mass"), ref, controllers["sign"], record="metrics",
                              settings=arm.sim_settings.replace(horizon=0.5)).metrics()
        assert res.metrics["sign"]["ew_max_mm"][i] == one["ew_max_mm"]
        assert res.metrics["sign"]["energy_J"][i] == one["energy_J"]
    # the perturbation is what was drawn: the wrist body gained the payload
    arm1 = plant(arm, draw(arm, p, 1, 3)[0], "wrist_mass")
    assert arm1.perturbation["payload_kg"] > 0
    assert arm1.model.inertias[2].mass != arm.model.inertias[2].mass


def test_a_perturbed_arm_pickles_with_its_perturbation(arm):
    sample = draw(arm, Perturbations(payload=1.0, payload_frame="wrist_mass", **MODEL_ERROR), 1, 0)[0]
    a = plant(arm, sample, "wrist_mass")
    b = pickle.loads(pickle.dumps(a))
    assert b.perturbation == a.perturbation and b.drives == a.drives and b.frictions == a.frictions
    for j in range(1, arm.model.njoints):
        assert b.model.inertias[j].mass == pytest.approx(a.model.inertias[j].mass, abs=0)


def test_a_heavier_payload_leaves_fewer_plants_inside_the_demand(arm, ref, controllers):
    shares = {}
    for payload in (0.0, 1.0):
        p = Perturbations(payload=payload, payload_frame="wrist_mass", **MODEL_ERROR)
        res = robustness(arm, ref, controllers, p, n=4, seed=11)
        shares[payload] = {name: res.share_meeting(name) for name in controllers}
        assert res.summary["sat"]["worst"]["ew_max_mm"] == max(res.metrics["sat"]["ew_max_mm"])
    for name in controllers:
        assert shares[1.0][name] <= shares[0.0][name], (name, shares)
    # with the paper's gains the nominal-mass plants all meet 0.5 mm, and doubling m_3 breaks the VSCs
    assert all(s == 1.0 for s in shares[0.0].values()), shares
    assert shares[1.0]["sat"] < 1.0 and shares[1.0]["sign"] < 1.0, shares


@pytest.mark.parametrize("kwargs, match", [
    (dict(link_mass=1.5), "link_mass=1.5 must be a relative half-width"),
    (dict(payload=(1.0, 0.5)), "payload=.*lo <= hi"),
    (dict(payload=-0.1), "payload=-0.1"),
    (dict(counts_per_rev=()), "counts_per_rev"),
    (dict(payload_mass=0.0), "payload_mass=0.0"),
])
def test_bad_perturbations_are_named(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Perturbations(**kwargs)


def test_a_payload_at_a_massless_link_needs_its_mass(arm, ref, controllers):
    with pytest.raises(ParameterError, match="link 'tool' has no mass of its own.*payload_mass"):
        robustness(arm, ref, {"sat": controllers["sat"]}, Perturbations(payload=0.5), n=1)
    res = robustness(arm, ref, {"sat": controllers["sat"]}, Perturbations(payload=0.5, payload_mass=0.3), n=1,
                     settings=arm.sim_settings.replace(horizon=0.2))
    assert res.samples[0]["payload_kg"] == pytest.approx(0.15)


def test_cli_robustness_with_a_tuned_controller(tmp_path, capsys):
    from pinvsc.cli.parser import main

    assert main(["optimize", "--maxiter", "2", "--horizon", "0.3", "--quiet", "--set", "optimize.basin_check=0",
                 "--out", str(tmp_path / "tuned.json")]) == 0
    assert main(["robustness", "--payload", "0", "1", "--payload-frame", "wrist_mass", "--link-mass", "0.2",
                 "--motor", "0.1", "-n", "2", "--horizon", "0.3", "--controller", str(tmp_path / "tuned.json"),
                 "--quiet", "--out", str(tmp_path / "rob")]) == 0
    out = capsys.readouterr().out
    assert "tuned: " in out and "of 2 plants within 0.5 mm" in out
    data = json.loads((tmp_path / "rob" / "robustness.json").read_text())
    assert set(data["metrics"]) == {"sat", "sign", "tuned"} and len(data["samples"]) == 2
    assert (tmp_path / "rob" / "robustness.png").stat().st_size > 10_000
    assert main(["robustness", "--payload", "1", "2", "3"]) == 2
    assert "--payload takes a value or LO HI" in capsys.readouterr().err


@pytest.fixture
def feather_tool(tmp_path):
    """The paper arm whose tool link weighs 1e-9 kg in the URDF (as SO-101's does)."""
    inertial = ('<link name="tool"><inertial><origin xyz="0 0 0"/><mass value="1e-9"/>'
                '<inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial></link>')
    text = pinvsc.paper_arm_urdf().read_text()
    assert '<link name="tool"/>' in text
    path = tmp_path / "feather.urdf"
    path.write_text(text.replace('<link name="tool"/>', inertial, 1))
    return pinvsc.Robot.from_urdf(path)


def test_a_payload_factor_of_a_link_lighter_than_a_gram_is_refused(feather_tool, ref, controllers):
    with pytest.raises(ParameterError, match=r"factor of link 'tool'.s URDF mass, 1e-09 kg .*payload_kg"):
        robustness(feather_tool, ref, {"sat": controllers["sat"]}, Perturbations(payload=(0.0, 0.2)), n=1)
    # no payload at all stays fine there, and a reference mass given explicitly is used
    assert draw(feather_tool, Perturbations(), 1, 0)[0]["payload_kg"] == 0.0
    assert draw(feather_tool, Perturbations(payload=0.5, payload_mass=0.4), 1, 0)[0]["payload_kg"] == 0.2


def test_the_payload_in_kilograms(feather_tool, arm, ref, controllers):
    p = Perturbations(payload_kg=(0.1, 0.3), link_mass=0.1)
    samples = draw(feather_tool, p, 4, 5)
    kg = [s["payload_kg"] for s in samples]
    assert all(0.1 <= m <= 0.3 for m in kg) and len(set(kg)) == 4 and samples[0]["payload"] is None
    # the same draws, one for one, as the factor form with a 1 kg reference mass
    factor = draw(feather_tool, Perturbations(payload=(0.1, 0.3), payload_mass=1.0, link_mass=0.1), 4, 5)
    assert kg == [s["payload_kg"] for s in factor]
    heavy = plant(feather_tool, samples[0])
    total = lambda a: sum(a.model.inertias[j].mass for j in range(1, a.model.njoints))  # noqa: E731
    body = sum(s * feather_tool.model.inertias[j + 1].mass for j, s in enumerate(samples[0]["body_scale"]))
    assert total(heavy) == pytest.approx(body + kg[0], rel=1e-12)
    fixed = draw(arm, Perturbations(payload_kg=0.25, payload_frame="wrist_mass"), 2, 0)
    assert [s["payload_kg"] for s in fixed] == [0.25, 0.25]
    res = robustness(arm, ref, {"sat": controllers["sat"]}, Perturbations(payload_kg=0.25), n=1,
                     settings=arm.sim_settings.replace(horizon=0.2))
    assert res.perturbations["payload_kg"] == 0.25


@pytest.mark.parametrize("kwargs, match", [
    (dict(payload_kg=-1.0), r"payload_kg=-1.0: give a value or a pair"),
    (dict(payload_kg=(0.5, 0.1)), r"payload_kg=\(0.5, 0.1\).*lo <= hi"),
    (dict(payload_kg=0.5, payload=1.0), r"in kilograms .* or as a factor .* not both"),
    (dict(payload_kg=0.5, payload_mass=2.0), r"not both"),
])
def test_bad_payload_kg_is_named(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Perturbations(**kwargs)


def test_cli_robustness_payload_kg(tmp_path, capsys):
    from pinvsc.cli.parser import main

    out = tmp_path / "rob"
    assert main(["robustness", "--switch", "sat", "--payload-kg", "0.1", "0.2", "-n", "1", "--horizon", "0.2",
                 "--quiet", "--out", str(out)]) == 0
    data = json.loads((out / "robustness.json").read_text())
    assert 0.1 <= data["samples"][0]["payload_kg"] <= 0.2 and data["perturbations"]["payload_kg"] == [0.1, 0.2]
    assert main(["robustness", "--payload-kg", "1", "2", "3", "--out", str(out)]) == 2
    assert "--payload-kg takes a value or LO HI" in capsys.readouterr().err
    assert main(["robustness", "--payload", "0.5", "--out", str(out)]) == 2
    assert "link 'tool' has no mass of its own" in capsys.readouterr().err


def test_seed_and_plant_count_are_checked_before_drawing(arm, ref):
    """A negative seed was numpy's ValueError; 1e8 plants grew to gigabytes: refused up front."""
    from pinvsc.errors import ResourceError

    ctl = {"sat": pinvsc.paper_vsc()}
    with pytest.raises(ParameterError, match=r"seed=-1 is not valid"):
        robustness(arm, ref, ctl, n=2, seed=-1)
    with pytest.raises(ParameterError, match=r"n=0 is not valid"):
        robustness(arm, ref, ctl, n=0)
    with pytest.raises(ResourceError, match=r"n=100000000 plants x 1 controllers would need .* GiB"):
        robustness(arm, ref, ctl, n=100_000_000)
