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
from pinvsc.robustness import Perturbations, draw, plant, robustness

MODEL_ERROR = dict(link_mass=0.2, friction=0.2, motor=0.2)


@pytest.fixture(scope="module")
def controllers():
    return {"pd": pinvsc.PD(), "sign": pinvsc.paper_vsc("sign"), "sat": pinvsc.paper_vsc("sat"),
            "sta": pinvsc.SuperTwisting(lam=40.0)}


def test_seeded_draws_and_runs_are_bit_for_bit(arm, ref, controllers):
    p = Perturbations(payload=(0.0, 1.0), payload_frame="wrist_mass", counts_per_rev=(None, 4096),
                      noise_std=(0.0, 1e-4), sample_period=(0.8, 1.2), **MODEL_ERROR)
    two = {"sat": controllers["sat"], "pd": controllers["pd"]}
    a = robustness(arm, ref, two, p, n=3, seed=7, horizon=0.3)
    b = robustness(arm, ref, two, p, n=3, seed=7, horizon=0.3)
    assert a.samples == b.samples
    for name in two:
        for key, values in a.metrics[name].items():
            np.testing.assert_array_equal(values, b.metrics[name][key])
    c = robustness(arm, ref, two, p, n=3, seed=8, horizon=0.3)
    assert c.samples != a.samples


def test_the_monte_carlo_equals_the_perturbed_arms_run_one_by_one(arm, ref, controllers):
    p = Perturbations(payload=(0.0, 1.0), payload_frame="wrist_mass", **MODEL_ERROR)
    res = robustness(arm, ref, {"sign": controllers["sign"]}, p, n=3, seed=3, horizon=0.5)
    for i, sample in enumerate(draw(arm, p, 3, 3)):
        one = pinvsc.simulate(plant(arm, sample, "wrist_mass"), ref, controllers["sign"], horizon=0.5,
                              record="metrics").metrics()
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
                     horizon=0.2)
    assert res.samples[0]["payload_kg"] == pytest.approx(0.15)


def test_cli_robustness_with_a_tuned_controller(tmp_path, capsys):
    from pinvsc.cli import main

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
