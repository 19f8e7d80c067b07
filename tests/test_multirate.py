"""Multirate integration (rigid-body terms every m plant steps) against the reference method."""

import numpy as np
import pytest

import pinvsc
from pinvsc.sim import multirate
from pinvsc.errors import ParameterError

KEYS = ("ew_max_mm", "energy_J", "ITAE")


def _rel(a, b):
    return abs(a - b) / abs(b)


@pytest.mark.parametrize("every", [None, 20, 100])
def test_paper_arm_saturation_equals_the_reference_method(arm, ref, every):
    """e_wmax, E and ITAE within 0.1 % of m = 1 on the whole line, at the non-optimal gains."""
    ctl = pinvsc.paper_vsc("sat")
    exact = pinvsc.simulate(arm, ref, ctl, record="metrics", settings=arm.sim_settings.replace(dynamics_every=1)).metrics()
    fast = pinvsc.simulate(arm, ref, ctl, record="metrics", settings=arm.sim_settings.replace(dynamics_every=every))
    m = fast.metrics()
    for key in KEYS:
        assert _rel(m[key], exact[key]) < 1e-3, (key, m[key], exact[key])
    assert fast.settings["dynamics_every"] == (every or multirate.default_every(arm.sim_settings.plant_step,
                                                                              ref.sample(fast.t)["qd"]))


def test_paper_arm_optimal_gains_equal_the_reference_method(arm, ref):
    """Table 4's ITAE optimum (the paper's gains): a stiff loop, same criteria within 0.1 %."""
    from pinvsc.paper import data as paper_data

    g = paper_data.TABLE4["ITAE"]
    ctl = pinvsc.VSC(lam=g["lam"], gamma=g["gamma"], switch="sat")
    exact = pinvsc.simulate(arm, ref, ctl, record="metrics", settings=arm.sim_settings.replace(dynamics_every=1)).metrics()
    fast = pinvsc.simulate(arm, ref, ctl, record="metrics").metrics()
    for key in KEYS:
        assert _rel(fast[key], exact[key]) < 1e-3, key


def test_panda_saturation_equals_the_reference_method(panda):
    """A 7-axis arm with coupled inertia: e_wmax, E and ITAE within 0.1 % of m = 1."""
    arm7, ref7, ctl = panda
    st, kw = arm7.sim_settings.replace(sample_period=1e-3, substeps=4), dict(record="metrics")
    exact = pinvsc.simulate(arm7, ref7, ctl, st.replace(dynamics_every=1), **kw).metrics()
    for every in (None, 50):
        m = pinvsc.simulate(arm7, ref7, ctl, st.replace(dynamics_every=every), **kw).metrics()
        for key in KEYS:
            assert _rel(m[key], exact[key]) < 1e-3, (every, key, m[key], exact[key])


def test_sign_runs_agree_in_their_statistics(arm, ref):
    """Chattering runs are compared over neighbouring gains: mean e_wmax and E within a spread."""
    lam = 13.74 * (1.0 + 0.01 * np.arange(-3, 4))[:, None]
    ctl = pinvsc.VSC(lam=lam, gamma=3.837, switch="sign")
    st = arm.sim_settings.replace(horizon=2.0)
    a = pinvsc.simulate(arm, ref, ctl, st.replace(dynamics_every=1), record="metrics").metrics_arrays()
    b = pinvsc.simulate(arm, ref, ctl, st, record="metrics").metrics_arrays()
    for key in ("ew_max_mm", "energy_J"):
        spread = max(np.std(a[key]), 1e-3 * np.mean(a[key]))
        assert abs(np.mean(a[key]) - np.mean(b[key])) < 2 * spread, (key, a[key], b[key])


@pytest.mark.parametrize("threads", [1, 2])
def test_batch_equals_single_runs_bit_for_bit(arm, ref, threads):
    """Every run of a batch is the run alone, to the last bit, with one thread or several."""
    lam = np.array([[10.0], [13.74], [25.0]])
    gamma = np.array([[3.0], [3.837], [5.0]])
    for switch in ("sat", "sign"):
        batch = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=lam, gamma=gamma, switch=switch),
                                settings=arm.sim_settings.replace(horizon=0.5, threads=threads))
        for k in range(3):
            single = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=lam[k, 0], gamma=gamma[k, 0], switch=switch),
                                     settings=arm.sim_settings.replace(horizon=0.5))
            for name in batch.traces:
                np.testing.assert_array_equal(batch.traces[name][k], single.traces[name][0], err_msg=name)
            assert batch.energy_J[k] == single.energy_J[0]


def test_law_traces_filtered_sensor_and_delay_follow_the_reference_method(arm, ref):
    """The super-twisting law's traces, a filtered rate and a one-sample delay: same run as m = 1."""
    sensor = pinvsc.Sensor(velocity="filtered", cutoff_hz=200.0)
    ctl = pinvsc.SuperTwisting()
    st, kw = arm.sim_settings.replace(horizon=1.0, delay=1), dict(sensor=sensor, check_limits=False)
    a = pinvsc.simulate(arm, ref, ctl, st.replace(dynamics_every=1), **kw)
    b = pinvsc.simulate(arm, ref, ctl, st, **kw)
    assert set(a.traces) == set(b.traces) and set(ctl.traces) <= set(b.traces)
    assert np.abs(a.traces["q"] - b.traces["q"]).max() < 1e-7
    for key in KEYS:
        assert _rel(b.metrics()[key], a.metrics()[key]) < 1e-3, key


def test_quantising_encoder_runs_agree_as_closely_as_a_halved_plant_step(arm, ref):
    """Counts switch discretely, so a run is as sensitive as a sign run: E within 0.5 %, e_wmax 5 %.

    (Halving the plant step of the reference method moves this run's ITAE by
    12 % and its e_wmax by 1 %, docs/simulation.md.)
    """
    sensor = pinvsc.Sensor(counts_per_rev=4096, velocity="filtered", cutoff_hz=200.0)
    st = arm.sim_settings.replace(horizon=1.0, delay=1)
    kw = dict(sensor=sensor, check_limits=False, record="metrics")
    a = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"), st.replace(dynamics_every=1), **kw).metrics()
    b = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"), st, **kw).metrics()
    assert _rel(b["energy_J"], a["energy_J"]) < 5e-3
    assert _rel(b["ew_max_mm"], a["ew_max_mm"]) < 5e-2


def test_divergence_is_flagged_at_the_same_sample(falling):
    tight, ref, ctl = falling
    a = pinvsc.simulate(tight, ref, ctl,
                        settings=tight.sim_settings.replace(horizon=2.0, initial="reference", dynamics_every=1))
    b = pinvsc.simulate(tight, ref, ctl, settings=tight.sim_settings.replace(horizon=2.0, initial="reference"))
    np.testing.assert_array_equal(a.diverged, b.diverged)
    assert b.diverged_at[1] == pytest.approx(a.diverged_at[1], abs=2 * tight.sim_settings.sample_period)


def test_default_rule():
    assert multirate.default_every(1e-4) == 20  # 2 ms
    assert multirate.default_every(1e-4, np.array([0.0, -5.0])) == 10  # 5 mrad at 5 rad/s
    assert multirate.default_every(1e-6) == multirate.MAX_EVERY
    assert multirate.default_every(0.01) == 1


@pytest.mark.parametrize("bad", [0, -3, 2.5, "ten", float("nan"), True])
def test_dynamics_every_is_checked(arm, ref, bad):
    with pytest.raises(ParameterError, match="dynamics_every"):
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), settings=arm.sim_settings.replace(horizon=0.01, dynamics_every=bad))


def test_a_law_of_another_shape_is_a_clear_error(arm, ref):
    """A user's law that returns an int cannot be the kernel's first-class function: said in pinvsc's words."""
    from dataclasses import dataclass
    from typing import ClassVar

    from numba import njit

    @njit
    def law_int(e, ed, G, S, O, k, j, dt):
        return 0

    @dataclass(frozen=True)
    class IntLaw(pinvsc.control.Controller):
        kp: object = 1.0
        params: ClassVar = ("kp",)

        @property
        def law(self):
            return law_int

    # both methods run in the same compiled loop: the same error (the reference method's own Python
    # loop, before 2026-12-16, cast the int and ran it)
    for every in (None, 1):
        with pytest.raises(ParameterError, match="law_int.*does not compile as law"):
            pinvsc.simulate(arm, ref, IntLaw(), check_limits=False,
                            settings=arm.sim_settings.replace(horizon=0.01, dynamics_every=every))


def test_dynamics_every_far_beyond_the_rule_is_refused(arm, ref):
    """1e6 gave e_wmax 5x the m = 1 run (benchmarks/bench_multirate_random.py): beyond 10x the rule's
    pick (20 on the paper arm) it is refused, naming the value and the largest accepted."""
    st = arm.sim_settings.replace(horizon=0.01)
    for bad in (201, 1_000_000):
        with pytest.raises(ParameterError, match=rf"dynamics_every={bad} .*give at most 200"):
            pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), settings=st.replace(dynamics_every=bad))
    res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), settings=st.replace(dynamics_every=200), record="metrics")
    assert res.settings["dynamics_every"] == 200


def test_few_recorded_instants_warn(arm, ref):
    """An explicit record_period leaving fewer than 100 instants on the horizon: the criteria are a
    quadrature over them (the paper's ITAE from 2 instants is 16 % off); warned, naming the field."""
    from pinvsc.errors import ParameterWarning

    T = arm.sim_settings.sample_period
    st = arm.sim_settings.replace(horizon=100 * T)  # 100 samples
    with pytest.warns(ParameterWarning, match=r"record_period=0.04 s leaves 4 recorded instants"):
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), settings=st.replace(record_period=0.04), record="metrics")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", ParameterWarning)
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), settings=st.replace(record_period=T), record="metrics")


def test_openmp_threads_sleep_when_idle_unless_the_user_chose():
    """pinvsc sets OMP_WAIT_POLICY=PASSIVE before libgomp loads (a spinning thread made a 2-thread batch
    8x slower on a busy machine, docs/simulation.md); a policy the user set is kept."""
    import os
    import subprocess
    import sys

    code = "import os, pinvsc, pinocchio; print(os.environ['OMP_WAIT_POLICY'])"
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "PASSIVE", out.stderr
    out = subprocess.run([sys.executable, "-c", code], env={**env, "OMP_WAIT_POLICY": "ACTIVE"},
                         capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "ACTIVE", out.stderr
