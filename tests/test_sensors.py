"""The measurement model: perfect by default, encoder quantisation, rate estimates, seeded noise."""

import math

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import ChoiceError, ParameterError
from kernel_steps import measure


def test_perfect_sensor_reproduces_the_default_bit_for_bit(arm, ref):
    kw = dict(settings=arm.sim_settings.replace(horizon=0.5), record="metrics")
    default = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sign"), **kw)
    explicit = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sign"),
                               sensor=pinvsc.Sensor(counts_per_rev=None, velocity="exact", noise_std=0.0), **kw)
    for name in ("q", "e", "voltage"):
        np.testing.assert_array_equal(default.traces[name], explicit.traces[name])
    np.testing.assert_array_equal(default.energy_per_motor, explicit.energy_per_motor)
    assert explicit.sensor.perfect and explicit.settings["sensor"]["velocity"] == "exact"


class _ThroughTheSensor(pinvsc.Sensor):
    """A perfect sensor that still goes through the measurement kernel."""

    @property
    def perfect(self):
        return False


def test_measurement_kernel_with_infinite_resolution_and_no_noise_is_exact(arm, ref):
    kw = dict(settings=arm.sim_settings.replace(horizon=0.5), record="metrics")
    default = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sign"), **kw)
    measured = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sign"), sensor=_ThroughTheSensor(), **kw)
    for name in ("q", "e", "voltage"):
        np.testing.assert_array_equal(default.traces[name], measured.traces[name])


def test_quantisation_to_the_encoder_resolution():
    """The measured angle is the nearest multiple of 2 pi / counts_per_rev (motor rad)."""
    sensor = pinvsc.Sensor(counts_per_rev=4096)
    assert sensor.resolution == pytest.approx(2 * math.pi / 4096)
    X = np.zeros((3, 1, 2))
    X[0, 0] = [0.0123, -0.4567]  # joint angles [rad]
    N = np.array([300.0, 100.0])
    Mt, Z = np.zeros((2, 1, 2)), np.zeros((2, 1, 2))
    measure(X, N, sensor.mode(), sensor.resolution, 1.0, np.zeros((1, 2)), 1e-3, Mt, Z, True)
    exact = N * X[0, 0]
    q = sensor.resolution
    np.testing.assert_allclose(Mt[0, 0], np.round(exact / q) * q, rtol=0, atol=1e-12)
    assert np.all(np.abs(Mt[0, 0] - exact) <= q / 2 + 1e-12)


def test_quantisation_shows_in_the_run(arm, ref):
    coarse = pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"), sensor=pinvsc.Sensor(counts_per_rev=64), record="full",
                             settings=arm.sim_settings.replace(horizon=0.5))
    e = coarse.traces["e"][0]
    theta_r = coarse.ref["theta"]
    measured = theta_r - e  # what the controller saw
    q = 2 * math.pi / 64
    np.testing.assert_allclose(measured / q, np.round(measured / q), atol=1e-6)


def test_difference_and_filtered_rates():
    """Backward difference over one period; the filter is a first-order low-pass of it."""
    X = np.zeros((3, 1, 1))
    N = np.array([2.0])
    Mt, Z = np.zeros((2, 1, 1)), np.zeros((2, 1, 1))
    noise = np.zeros((1, 1))
    dt = 1e-3
    measure(X, N, 1, 0.0, 1.0, noise, dt, Mt, Z, True)
    assert Mt[1, 0, 0] == 0.0  # the first sample starts the difference at rest
    X[0] = 0.01
    X[1] = 123.0  # the true rate is not used
    measure(X, N, 1, 0.0, 1.0, noise, dt, Mt, Z, False)
    assert Mt[1, 0, 0] == pytest.approx(2.0 * 0.01 / dt)
    sensor = pinvsc.Sensor(velocity="filtered", cutoff_hz=50.0)
    alpha = sensor.filter_gain(dt)
    assert alpha == pytest.approx(1 - math.exp(-2 * math.pi * 50 * dt))
    Mt, Z = np.zeros((2, 1, 1)), np.zeros((2, 1, 1))
    X[0] = 0.0
    measure(X, N, 2, 0.0, alpha, noise, dt, Mt, Z, True)
    X[0] = 0.01
    measure(X, N, 2, 0.0, alpha, noise, dt, Mt, Z, False)
    assert Mt[1, 0, 0] == pytest.approx(alpha * 2.0 * 0.01 / dt)


def test_seeded_noise_batch_equals_single_runs(arm, ref):
    lam = np.array([[13.74], [20.0], [30.0]])
    sensor = pinvsc.Sensor(noise_std=2e-3, seed=11)
    kw = dict(settings=arm.sim_settings.replace(horizon=0.3), record="full")
    batch = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=lam, switch="sat"), sensor=sensor, **kw)
    again = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=lam, switch="sat"), sensor=sensor, **kw)
    np.testing.assert_array_equal(batch.traces["q"], again.traces["q"])
    for k in range(3):
        single = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=lam[k, 0], switch="sat"),
                                 sensor=pinvsc.Sensor(noise_std=2e-3, seed=11 + k), **kw)
        for name in ("q", "e", "voltage"):
            np.testing.assert_allclose(batch.traces[name][k], single.traces[name][0], rtol=1e-12, atol=1e-15)
    quiet = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=lam, switch="sat"), **kw)
    assert not np.allclose(quiet.traces["voltage"], batch.traces["voltage"])
    per_run = pinvsc.Sensor(noise_std=2e-3, seed=[11, 12, 13])
    other = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=lam, switch="sat"), sensor=per_run, **kw)
    np.testing.assert_array_equal(other.traces["q"], batch.traces["q"])


@pytest.mark.parametrize("kwargs, err, word", [
    ({"velocity": "kalman"}, ChoiceError, "'filtered'"),
    ({"velocity": "filtered"}, ParameterError, "cutoff_hz"),
    ({"velocity": "filtered", "cutoff_hz": -5.0}, ParameterError, "cutoff_hz"),
    ({"cutoff_hz": 50.0}, ParameterError, "cutoff_hz"),
    ({"counts_per_rev": 0}, ParameterError, "counts_per_rev"),
    ({"counts_per_rev": 10.5}, ParameterError, "counts_per_rev"),
    ({"noise_std": float("nan")}, ParameterError, "noise_std"),
    ({"noise_std": -1.0}, ParameterError, "noise_std"),
])
def test_bad_sensor(kwargs, err, word):
    with pytest.raises(err) as info:
        pinvsc.Sensor(**kwargs)
    assert word in str(info.value)


def test_bad_seed_and_sensor_type(arm, ref):
    with pytest.raises(ParameterError, match="seed"):
        pinvsc.simulate(arm, ref, pinvsc.VSC(lam=np.ones((2, 1))), sensor=pinvsc.Sensor(noise_std=1e-3, seed=[1, 2, 3]),
                        settings=arm.sim_settings.replace(horizon=0.05))
    with pytest.raises(ParameterError, match="sensor"):
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), sensor="encoder", settings=arm.sim_settings.replace(horizon=0.05))
