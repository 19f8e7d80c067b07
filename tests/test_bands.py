"""Sign results as bands (pinvsc.paper.bands): neighbouring gain sets, which runs get one, claims and report.

Nothing here pins a number of the paper arm (its URDF is being recalibrated): the tests assert structure
and relations that hold on any arm.
"""

import copy
import json
from dataclasses import asdict

import numpy as np
import pytest

import pinvsc
from pinvsc.paper.bands import (
    band,
    band_targets,
    band_text,
    bands_problem,
    neighbour_gains,
    run_of,
    stored_band,
)
from pinvsc.paper.claims import check_claims
from pinvsc.paper.config import StudyConfig
from pinvsc.paper.report import write_report
from pinvsc.paper.stored import section_problem

CRIT = ["IAE", "ISE", "ITAE", "ITSE"]
PER_LOOP = {"type": "VSC", "class": "pinvsc.control.vsc:VSC", "lam": [80.0, 60.0, 25.0],
            "gamma": [5.0, 3.0, 0.7], "k_sigma": 0.01, "delta": 0.05, "switch": "sign"}


# ------------------------------------------------------------------ neighbouring gain sets
def test_neighbour_sets_are_deterministic_and_within_rel_per_loop():
    names = ["lam_1", "gamma_1", "lam_2", "gamma_2", "lam_3", "gamma_3"]
    a = neighbour_gains(PER_LOOP, names, 3, 15, 0.01, seed=0)
    b = neighbour_gains(PER_LOOP, names, 3, 15, 0.01, seed=0)
    assert set(a) == {"lam", "gamma"}
    for key in a:
        assert a[key].shape == (15, 3)
        np.testing.assert_array_equal(a[key], b[key])  # seeded: the same sets every time
        ratio = a[key] / np.asarray(PER_LOOP[key])
        assert np.all(np.abs(ratio - 1) <= 0.01)
        # per-loop scaling: each loop its own factor
        assert not np.allclose(ratio[:, 0], ratio[:, 1])
    assert not np.array_equal(neighbour_gains(PER_LOOP, names, 3, 15, 0.01, seed=1)["lam"], a["lam"])


def test_shared_gains_scale_every_loop_alike_and_a_stage_only_its_loop():
    shared = {**PER_LOOP, "lam": 50.0, "gamma": 3.0}
    g = neighbour_gains(shared, ["lam", "gamma"], 3, 7, 0.02, seed=3)
    for key, base in (("lam", 50.0), ("gamma", 3.0)):
        ratio = g[key] / base
        assert np.allclose(ratio, ratio[:, :1]) and np.all(np.abs(ratio - 1) <= 0.02)
    stage = neighbour_gains(PER_LOOP, ["lam_2", "gamma_2"], 3, 7, 0.01, seed=0)
    for key in ("lam", "gamma"):  # loops 1 and 3 keep their gains
        np.testing.assert_array_equal(stage[key][:, [0, 2]], np.tile(np.asarray(PER_LOOP[key])[[0, 2]], (7, 1)))
        assert np.all(stage[key][:, 1] != PER_LOOP[key][1])


# ------------------------------------------------------------------ bands of runs
@pytest.fixture(scope="module")
def short(arm):
    """The paper line, simulated over its first second only (cheap runs)."""
    return arm.sim_settings.replace(horizon=1.0)


def test_the_band_of_a_smooth_saturation_run_is_narrow_and_brackets_it(arm, ref, short):
    ctl = pinvsc.paper_vsc("sat")
    own = pinvsc.simulate(arm, ref, ctl, short, record="metrics").metrics()
    assert own["chattering_max_hz"] <= pinvsc.sim.acceptance.CHATTERING_HZ  # smooth: the premise
    b = band(arm, ref, ctl.describe(), ["lam", "gamma"], short, n_sets=9, rel=0.01, seed=0,
             criterion="ITAE", space="tool")
    assert b["n"] == 9 and b["rel"] == 0.01 and b["diverged"] == 0
    for key in ("ew_max_mm", "energy_J", "ITAE", "criterion"):
        q = b[key]
        assert q["p10"] <= q["median"] <= q["p90"]
        assert q["p90"] - q["p10"] <= 0.05 * abs(q["median"]), key  # gains within 1 %: a narrow band
        width = q["p90"] - q["p10"]
        assert q["p10"] - width <= own[key if key != "criterion" else "ITAE"] <= q["p90"] + width, key
    assert b["criterion"] == b["ITAE"]  # the task's criterion in tool space is the ITAE itself


def test_a_sign_run_gets_an_ordered_band(arm, ref, short):
    b = band(arm, ref, pinvsc.paper_vsc("sign").describe(), ["lam", "gamma"], short, n_sets=4, seed=0)
    assert b["n"] == 4 and "criterion" not in b
    for key in ("ew_max_mm", "energy_J", "ITAE", "chattering_max_hz"):
        assert b[key]["p10"] <= b[key]["median"] <= b[key]["p90"]
    assert bands_problem({"baseline/sign": b}) is None
    assert json.loads(json.dumps(b)) == b  # stored in results.json as it is


def test_bands_sharing_a_batch_are_the_bands_alone(arm, ref, short):
    """study_bands simulates every band that can share a batch as one call (pinvsc.sim.batches): each
    band's numbers are those of the band alone, to the last bit, and a sign band and a saturation band
    (other laws) are two batches."""
    from pinvsc.paper.bands import study_bands
    from pinvsc.sim import batches

    sat, sign = pinvsc.paper_vsc("sat").describe(), pinvsc.paper_vsc("sign").describe()
    results = {"baseline": {"sign": {"controller": sign, "metrics": {"chattering_max_hz": 300.0}},
                            "sat": {"controller": sat, "metrics": {"chattering_max_hz": 200.0}}},
               "tasks": {f"T3-{c}": {"controller": {**sign, "lam": lam}, "x_names": ["lam", "gamma"],
                                     "criterion": c, "space": "tool", "metrics": {}}
                         for c, lam in (("ITAE", 20.0), ("IAE", 30.0))}}
    calls = []
    real = batches.simulate_group
    batches_seen = lambda group: calls.append(len(group)) or real(group)  # noqa: E731
    try:
        batches.simulate_group = batches_seen
        together = study_bands(results, {}, (arm, ref, short), n_sets=3, rel=0.01, seed=2, log=lambda *_: None)
    finally:
        batches.simulate_group = real
    assert sorted(together) == ["T3-IAE", "T3-ITAE", "baseline/sat", "baseline/sign"]
    assert sorted(calls) == [1, 3]  # the sat band alone, the three sign bands as one batch
    for key, (ctl, crit) in {"baseline/sign": (sign, None), "baseline/sat": (sat, None),
                             "T3-ITAE": (results["tasks"]["T3-ITAE"]["controller"], "ITAE"),
                             "T3-IAE": (results["tasks"]["T3-IAE"]["controller"], "IAE")}.items():
        alone = band(arm, ref, ctl, ["lam", "gamma"], short, n_sets=3, rel=0.01, seed=2, criterion=crit)
        strip = lambda b: {k: v for k, v in b.items() if k != "wall_time_s"}  # noqa: E731
        assert strip(together[key]) == strip(alone), key
    from concurrent.futures import ThreadPoolExecutor  # through an executor (a cluster's): band by band

    with ThreadPoolExecutor(2) as ex:
        spread = study_bands(results, {}, (arm, ref, short), n_sets=3, rel=0.01, seed=2, log=lambda *_: None,
                             executor=ex)
    assert {k: strip(b) for k, b in spread.items()} == {k: strip(b) for k, b in together.items()}


# ------------------------------------------------------------------ which runs get a band (fake results)
def _metrics(ew, e, hz):
    return {"ew_max_mm": ew, "energy_J": e, "chattering_hz": hz, "chattering_max_hz": hz}


def _task(ew, e, hz, switch="sat", x_names=("lam", "gamma")):
    return {"x": [50.0, 3.0], "x_names": list(x_names), "fun": 1e-4, "nfev": 10, "wall_time_s": 1.0,
            "on_bounds": [], "basin": None, "criterion": "ITAE", "space": "tool",
            "controller": {**PER_LOOP, "lam": 50.0, "gamma": 3.0, "switch": switch}, "metrics": _metrics(ew, e, hz)}


def _fake_results() -> dict:
    """Tables 3-4 and the baseline, saturation smooth except T4-IAE, every sign run meeting the demand."""
    tasks = {f"T3-{c}": _task(0.1, 40.0, 300.0, "sign") for c in CRIT}
    tasks.update({f"T4-{c}": _task(0.05, 20.0, 0.0) for c in CRIT})
    tasks["T4-IAE"]["metrics"]["chattering_max_hz"] = 200.0
    tasks["STA-ITAE"] = _task(0.01, 20.0, 0.0)
    tasks["PD-ITAE"] = _task(0.02, 20.0, 30.0)
    tasks["T4c-ITAE"] = _task(0.06, 19.0, 4.0)

    def stage(hz):
        return {**_task(0.3, 50.0, hz, "sign", ("lam_1", "gamma_1")), "space": "joint"}

    tasks["T1"] = {**_task(0.1, 90.0, 300.0, "sign", [f"{g}_{i}" for i in (1, 2, 3) for g in ("lam", "gamma")]),
                   "stages": [stage(300.0)] * 3, "space": "joint", "criterion": "IAE", "controller": PER_LOOP}
    tasks["T2"] = {**tasks["T1"], "stages": [stage(0.0), stage(100.0), stage(0.0)]}
    tasks["T2"]["metrics"] = _metrics(0.06, 60.0, 0.0)
    settings = {"sample_period": 8e-4, "delay": 0, "substeps": 8, "horizon": 4.44}
    return {"config": {"criteria": CRIT}, "versions": {"cpus": 2}, "wall_time_s": 1.0,
            "baseline": {"sign": {"metrics": {**_metrics(0.3, 50.0, 300.0), "ITAE": 1e-3, "peak_voltage_V": 5.0},
                                  "controller": pinvsc.paper_vsc("sign").describe(), "settings": settings},
                         "sat": {"metrics": {**_metrics(0.3, 19.0, 0.0), "ITAE": 1e-3, "peak_voltage_V": 5.0},
                                 "controller": pinvsc.paper_vsc("sat").describe(), "settings": settings}},
            "tasks": tasks}


def test_which_runs_get_a_band():
    targets = band_targets(_fake_results())
    assert set(targets) == ({"baseline/sign", "T1", "T1/1", "T1/2", "T1/3", "T2/2", "T4-IAE", "PD-ITAE"}
                            | {f"T3-{c}" for c in CRIT})
    assert targets["T1/2"] == {"task": "T1", "stage": 1} and targets["T3-ITAE"] == {"task": "T3-ITAE", "stage": None}
    results = _fake_results()
    assert run_of(results, "T2/2") is results["tasks"]["T2"]["stages"][1]
    assert run_of(results, "baseline/sign") is results["baseline"]["sign"]
    assert run_of(results, "T4-ISE") is None  # smooth: no band


def _band(median, spread=0.01, **other) -> dict:
    q = {"p10": median * (1 - spread), "median": median, "p90": median * (1 + spread)}
    return {"n": 15, "rel": 0.01, "seed": 0, "diverged": 0, "ew_max_mm": q, "energy_J": dict(q), **other}


# ------------------------------------------------------------------ claims judged on the medians
def test_claims_use_the_band_median_when_one_is_stored():
    results = _fake_results()
    plain = {c["id"]: c for c in check_claims(results)}
    assert plain["C3"]["holds"] is True  # every tool-space optimum meets the demand, spreads 1
    results["bands"] = {"T3-IAE": _band(0.1)}
    results["bands"]["T3-IAE"]["energy_J"] = {"p10": 39.0, "median": 40.0, "p90": 41.0}
    kept = {c["id"]: c for c in check_claims(results)}
    assert kept["C3"]["holds"] is True and "0.1000 (band 0.1 [0.099-0.101])" in kept["C3"]["evidence"]
    # only the band changes: its median misses the demand, the run's own number does not
    results["bands"]["T3-IAE"]["ew_max_mm"] = {"p10": 0.55, "median": 0.6, "p90": 0.7}
    flipped = {c["id"]: c for c in check_claims(results)}
    assert flipped["C3"]["holds"] is False
    assert "0.1000 (band 0.6 [0.55-0.7])" in flipped["C3"]["evidence"]
    assert results["tasks"]["T3-IAE"]["metrics"]["ew_max_mm"] == 0.1  # the stored results untouched
    # the baseline's band: C1's energy ratio is judged on the sign run's median
    results = _fake_results()
    assert plain["C1"]["holds"] is True  # 50 J against 19 J: far more
    results["bands"] = {"baseline/sign": _band(0.3)}
    results["bands"]["baseline/sign"]["energy_J"] = {"p10": 20.0, "median": 21.0, "p90": 22.0}
    c1 = {c["id"]: c for c in check_claims(results)}["C1"]
    assert c1["holds"] is False and "50.00 (band 21 [20-22])" in c1["evidence"]


# ------------------------------------------------------------------ the report shows the bands
def test_the_report_shows_the_band_beside_the_number(tmp_path):
    results = _fake_results()
    results["bands"] = {"baseline/sign": _band(0.31), "T3-ITAE": _band(0.12), "T4-IAE": _band(0.052),
                        "T1/2": _band(0.29), "T1": _band(0.11)}
    write_report(tmp_path, results, StudyConfig.make(True))
    report = (tmp_path / "report.md").read_text()
    assert "over 15 neighbouring gain sets" in report and "1 ± 0.01" in report  # the head says what a band is
    for key in results["bands"]:
        text = band_text(stored_band(results, key, "ew_max_mm"))
        assert f"· band {text}" in report, key
    assert "· band 0.12 [0.1188-0.1212]" in report.split("## Table 3")[1].split("## Table 4")[0]
    assert "| 0.1 · band 0.11 [0.1089-0.1111] |" in report  # Table 1's all-loops column
    plain = _fake_results()
    write_report(tmp_path, plain, StudyConfig.make(True))
    assert "band" not in (tmp_path / "report.md").read_text()  # old results: the single numbers as before


# ------------------------------------------------------------------ resume: a damaged section is recomputed
def test_resume_rejects_a_damaged_bands_section(tmp_path):
    from pinvsc.paper.study import (  # the study's resume step (no optimisation runs)
        DERIVED,
        _start,
    )

    assert "bands" in DERIVED  # a recomputed optimum drops the bands with the other derived sections
    good = {"T3-ITAE": _band(0.1)}
    assert section_problem("bands", good) is None
    for damaged, words in ((3, "not a dictionary"), ({"T3-ITAE": {"n": 15, "rel": 0.01}}, "no finite quantiles"),
                           ({"T3-ITAE": {**_band(0.1), "n": "15"}}, "no sample count"),
                           ({"T3-ITAE": _band(0.1, ew_max_mm={"p10": 2.0, "median": 1.0, "p90": 3.0})},
                            "not ordered")):
        assert words in section_problem("bands", damaged)
    config = StudyConfig.make(True)
    for bands, kept in ((good, True), ({"T3-ITAE": {"n": 15}}, False)):
        stored = {"config": json.loads(json.dumps(asdict(config))), "tasks": {}, "baseline": {},
                  "bands": copy.deepcopy(bands)}
        (tmp_path / "results.json").write_text(json.dumps(stored))
        log = []
        results = _start(tmp_path, config, resume=True, force=False, log=log.append)
        assert ("bands" in results) is kept
        assert any("warning: results.json: bands is damaged" in line and "recomputing it" in line
                   for line in log) is not kept
