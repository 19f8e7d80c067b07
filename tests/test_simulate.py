"""Closed-loop simulation: batching, convergence, energy, the paper's figures."""

import numpy as np
import pinocchio as pin
import pytest

import pinvsc
from pinvsc.errors import ChoiceError, ParameterError


def test_paper_nonoptimal_sat_tracks_and_sign_costs_more(paper_runs):
    sat, sign = paper_runs["sat"].metrics(), paper_runs["sign"].metrics()
    assert not sat["diverged"] and not sign["diverged"]
    assert sat["ew_max_mm"] < 0.5
    # no chattering with the boundary layer; sign switches on the scale of the sampler
    assert sat["chattering_hz"] < 5
    assert sign["chattering_hz"] > 0.1 / paper_runs["sign"].settings["sample_period"]
    assert sign["energy_J"] > 1.5 * sat["energy_J"]


def test_batched_equals_single_runs(arm, ref):
    lam = np.array([[10.0], [13.74], [25.0]])
    gamma = np.array([[3.0], [3.837], [5.0]])
    for switch in ("sat", "sign"):
        batch = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=lam, gamma=gamma, switch=switch),
                                settings=arm.sim_settings.replace(horizon=1.0))
        mb = batch.metrics_arrays()
        for k in range(3):
            single = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=lam[k, 0], gamma=gamma[k, 0], switch=switch),
                                     settings=arm.sim_settings.replace(horizon=1.0))
            for name in ("q", "current", "voltage", "e"):
                np.testing.assert_allclose(batch.traces[name][k], single.traces[name][0], rtol=0, atol=1e-12)
            ms = single.metrics()
            for key in ("ew_max_mm", "energy_J", "IAE", "ITSE"):
                assert abs(mb[key][k] - ms[key]) <= 1e-12 * max(1.0, abs(ms[key]))
        # and select(k) is the same run
        np.testing.assert_array_equal(batch.select(1).traces["q"][0], batch.traces["q"][1])


def test_per_joint_gains_broadcast(arm, ref):
    a = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=[13.74] * 3, gamma=3.837), settings=arm.sim_settings.replace(horizon=0.3))
    b = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=13.74, gamma=[3.837] * 3), settings=arm.sim_settings.replace(horizon=0.3))
    np.testing.assert_array_equal(a.traces["q"], b.traces["q"])


@pytest.mark.parametrize("switch", ["sat", "sign"])
def test_step_convergence_nonoptimal(arm, ref, switch):
    """Halving the plant step (controller period kept) changes e_wmax and E by < 1 %."""
    sub = arm.sim_settings.substeps
    coarse = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(switch), record="metrics").metrics()
    fine = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(switch), record="metrics",
                           settings=arm.sim_settings.replace(substeps=2 * sub)).metrics()
    for key in ("ew_max_mm", "energy_J"):
        assert abs(fine[key] - coarse[key]) < 0.01 * abs(fine[key]), key


def _mechanical_energy(arm, q, v):
    data = arm.model.createData()
    ke = 0.5 * v @ arm.mass_matrix(q) @ v
    pe = pin.computePotentialEnergy(arm.model, data, q)
    return ke + pe


@pytest.mark.parametrize("switch", ["sat", "sign"])
def test_energy_bookkeeping(arm, ref, switch):
    """int U I dt = d(KE + PE + L I^2 / 2) + int R I^2 dt + int b(v) v dt."""
    assert np.allclose(arm.drive_arrays.torque_constant, arm.drive_arrays.back_emf_constant)
    res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(switch))
    L = arm.drive_arrays.inductance
    i0, i1 = res.initial_state, res.final_state
    d_mech = (_mechanical_energy(arm, i1["q"][0], i1["qd"][0])
              - _mechanical_energy(arm, i0["q"][0], i0["qd"][0]))
    d_mag = 0.5 * np.sum(L * (i1["current"][0] ** 2 - i0["current"][0] ** 2))
    supplied = res.signed_energy_per_motor.sum()
    dissipated = res.resistive_loss.sum() + res.friction_loss.sum()
    balance = supplied - (d_mech + d_mag + dissipated)
    scale = res.resistive_loss.sum() + abs(d_mech)
    # Heun + ETD2 + trapezoidal quadrature: second order; stated tolerance 0.5 %
    assert abs(balance) < 5e-3 * scale, (balance, scale)
    # eq. (12) counts only the motoring part
    assert res.energy_J[0] >= supplied - 1e-12
    assert np.all(res.energy_per_motor >= res.signed_energy_per_motor - 1e-12)


def test_energy_positive_part_excludes_regeneration(arm, ref):
    res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sign"), settings=arm.sim_settings.replace(horizon=1.0))
    # sign control regenerates half the time: the positive part is well above the net
    assert res.energy_J[0] > 1.2 * res.signed_energy_per_motor.sum()


def test_pd_baseline_runs(arm, ref):
    res = pinvsc.simulate(arm, ref, pinvsc.PD(kp=10.5, kd=0.9))
    m = res.metrics()
    assert not m["diverged"] and np.isfinite(m["ew_max_mm"])


def test_divergence_is_flagged_not_raised(falling):
    # joint 1 limited to [1.0, 2.5] rad; with zero gains the arm falls out of it
    tight, ref, ctl = falling
    res = pinvsc.simulate(tight, ref, ctl, settings=tight.sim_settings.replace(horizon=2.0, initial="reference"))
    m = res.metrics_arrays()
    assert not m["diverged"][0]
    assert m["diverged"][1] and np.isinf(m["ITAE"][1]) and np.isinf(m["energy_J"][1])
    assert 0 < res.diverged_at[1] < 2.0 and np.isnan(res.diverged_at[0])
    assert np.all(np.isfinite(res.traces["q"]))


def test_initial_equilibrium_holds_still(arm, ref):
    """At rest at A with the equilibrium initial state the arm does not move at all; started with the
    reference's zero error (the holding current, or none) the sat law must first grow its error: it sags."""
    from pinvsc.paths import JointTrajectory

    q0 = ref.sample(np.zeros(1))["q"][0]
    still = pinvsc.path_reference(arm, JointTrajectory(np.array([0.0, 0.2]), np.stack([q0, q0])), hold=0.0)

    def drift(initial):
        res = pinvsc.simulate(arm, still, pinvsc.paper_vsc("sat"),
                              settings=arm.sim_settings.replace(horizon=0.2, initial=initial))
        q = res.traces["q"][0]
        return np.abs(q - q[0]).max()

    assert drift("equilibrium") < 1e-12  # 0.0 measured
    assert drift("holding") > 1e-5 and drift("reference") > 1e-5  # 1.6e-4 rad


def test_settings_recorded(arm, paper_runs):
    """A run on the paper arm uses (and stores) the arm's own digital controller."""
    s = paper_runs["sat"].settings
    own = arm.sim_settings
    assert (s["sample_period"], s["substeps"], s["delay"]) == (own.sample_period, own.substeps, own.delay)
    assert s["horizon"] == pytest.approx(4.44)
    assert s["record_period"] == pytest.approx(own.sample_period * round(1e-3 / own.sample_period))


def test_settings_object_and_overrides(arm, ref):
    st = pinvsc.SimSettings(sample_period=2e-4, substeps=2, delay=1, horizon=0.2)
    a = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), st)
    assert (a.settings["sample_period"], a.settings["substeps"], a.settings["delay"]) == (2e-4, 2, 1)
    b = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), st.replace(delay=0))
    assert b.settings["delay"] == 0 and b.settings["sample_period"] == 2e-4
    assert not np.array_equal(a.traces["voltage"], b.traces["voltage"])
    with pytest.raises(ParameterError, match="settings"):
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), settings={"sample_period": 1e-3})


@pytest.mark.parametrize("delay", [1, 3])
def test_delay_applies_the_voltage_computed_delay_samples_earlier(arm, ref, delay):
    """With a delay of d samples, U applied at sample k is the law's output at sample k - d."""
    ts = arm.sim_settings.sample_period
    res = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"),
                          settings=arm.sim_settings.replace(delay=delay, record_period=ts, horizon=0.2))
    computed = np.clip(res.traces["u1"] + res.traces["u2"], -24.0, 24.0)[0]
    applied = res.traces["voltage"][0]
    np.testing.assert_array_equal(applied[delay:], computed[:-delay])
    # before the first computed voltage arrives, the holding voltage R I0 is applied
    R = arm.drive_arrays.resistance
    np.testing.assert_allclose(applied[0], R * res.initial_state["current"][0])
    # and the lag shows in the run: the arm moves differently
    undelayed = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"),
                                settings=arm.sim_settings.replace(record_period=ts, horizon=0.2))
    assert not np.allclose(undelayed.traces["q"], res.traces["q"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("kwargs, err", [
    ({"sample_period": 0.0}, ParameterError),
    ({"sample_period": -1e-3}, ParameterError),
    ({"substeps": 0}, ParameterError),
    ({"delay": -1}, ParameterError),
    ({"delay": 1.5}, ParameterError),
    ({"record_period": 1.5e-4}, ParameterError),
    ({"initial": "hover"}, ChoiceError),
    ({"record": "some"}, ChoiceError),
    ({"horizon": -1.0}, ParameterError),
])
def test_bad_settings(arm, ref, kwargs, err):
    with pytest.raises(err) as info:
        if "record" in kwargs:
            pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), **kwargs)
        else:
            pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), arm.sim_settings.replace(**kwargs))
    assert next(iter(kwargs)) in str(info.value)


def test_not_a_controller(arm, ref):
    with pytest.raises(ParameterError, match="controller"):
        pinvsc.simulate(arm, ref, {"lam": 1})


def test_panda_follows_a_10cm_line():
    import example_robot_data as erd
    from pathlib import Path

    urdf = Path(erd.getModelPath("panda_description/urdf/panda.urdf")) / "panda_description/urdf/panda.urdf"
    if not urdf.exists():  # layout differs between releases
        urdf = next(Path(erd.getModelPath("panda_description/urdf/panda.urdf")).rglob("panda.urdf"))
    motor = pinvsc.DCMotor(gear_ratio=160, rotor_inertia=5e-5, resistance=0.3, inductance=3e-4,
                           torque_constant=0.07, back_emf_constant=0.07, voltage_limit=48)
    panda = pinvsc.Robot.from_urdf(urdf, tool_frame="panda_hand", drives=motor,
                                   locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8])
    start = panda.tool_position(q0)
    ref = pinvsc.line_reference(panda, start, start + np.array([0.0, 0.1, 0.0]), 2.0, q0=q0)
    res = pinvsc.simulate(panda, ref, pinvsc.VSC(lam=20.0, gamma=6.0, k_sigma=0.01, delta=0.05))
    m = res.metrics()
    assert not m["diverged"]
    assert m["ew_max_mm"] < 2.0
    assert m["energy_J"] > 0 and np.isfinite(m["ITAE"])
    assert len(m["IAE_joint"]) == 7


def test_paper_arm_meets_its_calibration_targets(paper_runs):
    """docs/paper-arm.md: the non-optimal run, the only calibration target (NOTES.md)."""
    from pinvsc.paper import data as P

    sat, sign = paper_runs["sat"].metrics(), paper_runs["sign"].metrics()
    assert sat["ew_max_mm"] < P.EW_MAX_DEMAND_MM and sat["chattering_max_hz"] < 5
    assert abs(sat["energy_J"] / P.NONOPTIMAL["sat"]["energy_J"] - 1) <= 0.05
    assert abs(sign["energy_J"] / P.NONOPTIMAL["sign"]["energy_J"] - 1) <= 0.10
