"""The plug-in registries: one Registry class for controllers, sensors, paths and perturbations; the
encoder, the line and the Monte Carlo's built-ins are their first implementations, with today's numbers."""

import textwrap
from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit

import pinvsc
from pinvsc.analyses.monte_carlo import Perturbations
from pinvsc.analyses.perturbation import PERTURBATIONS, Perturbation
from pinvsc.control import CONTROLLERS, SENSORS, Sensor, SensorModel, sensor_from_description
from kernel_steps import measure
from pinvsc.errors import ChoiceError, ParameterError
from pinvsc.paths import PATHS, Line, Path
from pinvsc.paths.protocol import path_from_description
from pinvsc.plugins import Registry


def test_the_built_ins_are_registered_under_their_scenario_names():
    assert CONTROLLERS.get("vsc") is pinvsc.VSC and SENSORS.get("encoder") is Sensor
    assert PATHS.get("line") is Line
    assert {"payload", "link_mass", "friction", "motor", "counts_per_rev", "noise_std",
            "sample_period"} <= set(PERTURBATIONS.known_types())
    assert SENSORS.known_types()[0] == "encoder" and PATHS.known_types()[0] == "line"


def test_an_unknown_name_is_a_choice_error_naming_the_argument_and_the_known_types():
    with pytest.raises(ChoiceError, match=r"\[sensor\] type='sonar'.*'encoder'") as info:
        SENSORS.get("sonar", "[sensor] type")
    assert info.value.parameter == "[sensor] type" and "encoder" in info.value.valid
    with pytest.raises(ChoiceError, match=r"\[path\] kind=3.*'line'"):
        PATHS.get(3, "[path] kind")
    assert PATHS.lookup("spiral") is None


def test_a_registry_of_its_own():
    reg = Registry("widget", "Widget")

    class Widget:
        pass

    reg.register(Widget, "w")
    assert reg.get("w") is Widget and reg.lookup(f"{Widget.__module__}:{Widget.__qualname__}") is Widget
    assert reg.known_types() == ["w", "Widget"]
    with pytest.raises(ParameterError, match="widget description of class 'nowhere:Gadget' is unknown"):
        reg.resolve({"class": "nowhere:Gadget"})


def test_classes_load_from_a_users_file_on_every_axis(tmp_path):
    src = tmp_path / "mine.py"
    src.write_text(textwrap.dedent('''
        from dataclasses import dataclass
        import numpy as np
        from numba import njit
        from pinvsc.analyses.perturbation import Perturbation
        from pinvsc.control import SensorModel
        from pinvsc.paths import Path

        @njit
        def exact(X, N, S, noise, period, Mt, Z, first, k):
            for j in range(X.shape[2]):
                Mt[0, k, j] = N[j] * X[0, k, j] + S[0]
                Mt[1, k, j] = N[j] * X[1, k, j]

        @dataclass(frozen=True)
        class Offset(SensorModel):
            offset: float = 0.0
            kind = "offset"

            @property
            def law(self):
                return exact

            def parameters(self, period):
                return np.array([self.offset])

        @dataclass(frozen=True)
        class Stay(Path):
            point: tuple = (0.2, 0.0, 0.0)

            def position(self, s):
                s = np.asarray(s, float)
                return np.broadcast_to(np.asarray(self.point), s.shape + (3,))

            def tangent(self, s):
                return 0 * self.position(s)

            @property
            def length(self):
                return 0.0

        @dataclass(frozen=True)
        class Nothing(Perturbation):
            def draw(self, rng, arm):
                return {"nothing": float(rng.uniform())}

            def apply(self, sample, trial):
                pass
    '''))
    Offset = SENSORS.class_from_file(src, "Offset")
    sensor = Offset(offset=0.5)
    d = sensor.describe()
    assert d["type"] == "Offset" and d["source"] == str(src.resolve()) and d["offset"] == 0.5
    assert sensor_from_description(d) == sensor
    X = np.zeros((3, 1, 2))
    X[0], X[1] = 0.1, 2.0
    Mt = np.zeros((2, 1, 2))
    sensor.measure(X, np.array([10.0, 20.0]), np.zeros((1, 2)), 1e-3, Mt, sensor.initial_state(1, 2), True)
    np.testing.assert_allclose(Mt, [[[1.5, 2.5]], [[20.0, 40.0]]])
    Stay = PATHS.class_from_file(src, "Stay")
    assert path_from_description(Stay().describe()) == Stay()
    Nothing = PERTURBATIONS.class_from_file(src, "Nothing")
    assert PERTURBATIONS.from_description(Nothing().describe()) == Nothing()
    with pytest.raises(ParameterError, match=r"defines no Path class 'Offset'; known types: line"):
        PATHS.class_from_file(src, "Offset")
    with pytest.raises(ParameterError, match="sensor source file .* does not exist; known types: encoder"):
        SENSORS.class_from_file(tmp_path / "missing.py", "Offset")


def _encoder_by_hand(theta, N, period, resolution, velocity, alpha):
    """The encoder's rule written out: quantised angle, then exact / backward-difference / low-passed rate."""
    th = N * theta[:, 0] if resolution == 0 else np.floor(N * theta[:, 0] / resolution + 0.5) * resolution
    if velocity == "exact":
        return th, N * theta[:, 1]
    raw = np.concatenate([[0.0], np.diff(th) / period])  # the first sample starts the difference: zero rate
    if velocity == "difference":
        return th, raw
    out = np.zeros_like(raw)
    for i in range(1, len(raw)):
        out[i] = out[i - 1] + alpha * (raw[i] - out[i - 1])
    return th, out


def test_the_encoders_law_is_its_rule_by_hand():
    """The encoder the loop calls (``Sensor.law``) against its rule written in numpy, sample by sample."""
    rng = np.random.default_rng(1)
    N, period = 300.0, 1e-3
    for sensor in (Sensor(counts_per_rev=1024, velocity="filtered", cutoff_hz=40.0),
                   Sensor(counts_per_rev=4096, velocity="difference"), Sensor(velocity="exact")):
        theta = np.cumsum(rng.standard_normal((50, 2)) * 1e-3, axis=0)  # (samples, angle / rate) [rad, rad/s]
        Mt, Z = np.zeros((2, 1, 1)), sensor.initial_state(1, 1)
        got = []
        for i, (q, v) in enumerate(theta):
            X = np.array([q, v, 0.0]).reshape(3, 1, 1)
            sensor.measure(X, np.array([N]), np.zeros((1, 1)), period, Mt, Z, i == 0)
            got.append((Mt[0, 0, 0], Mt[1, 0, 0]))
        th, om = _encoder_by_hand(theta, N, period, sensor.resolution, sensor.velocity, sensor.filter_gain(period))
        np.testing.assert_allclose(np.array(got)[:, 0], th, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(got)[:, 1], om, rtol=1e-9, atol=1e-9)
        assert np.ptp(om) > 0  # the rate moves: the comparison can fail
        assert sensor_from_description(sensor.describe()) == sensor  # the encoder's description: fields alone
    assert isinstance(Sensor(), SensorModel)


def test_line_reference_is_path_reference_of_a_line(arm):
    a = pinvsc.line_reference(arm, (0.2, 0, 0), (0.25, 0, 0.3), 2.0, q0=(1.23, -2.46, -0.34))
    b = pinvsc.path_reference(arm, Line((0.2, 0, 0), (0.25, 0, 0.3)), 2.0, q0=(1.23, -2.46, -0.34))
    t = np.linspace(0.0, 3.0, 301)
    for key, value in a.sample(t).items():
        np.testing.assert_array_equal(value, b.sample(t)[key])
    assert isinstance(a.path, Line) and a.path.length == pytest.approx(np.hypot(0.05, 0.3))
    assert path_from_description(a.path.describe()) == a.path != Line((0.2, 0, 0), (0.2, 0, 0.4))
    with pytest.raises(ParameterError, match="path must be a pinvsc.paths.Path"):
        pinvsc.path_reference(arm, ((0.2, 0, 0), (0.2, 0, 0.4)), 2.0)
    with pytest.raises(ParameterError, match="zero length"):
        Line((0.2, 0, 0), (0.2, 0, 0))
    assert isinstance(Line((0, 0, 0), (1, 0, 0)), Path)


def test_a_users_perturbation_leaves_the_built_in_draws_alone(arm):
    from pinvsc.analyses.monte_carlo import draw

    class Coin(Perturbation):
        def draw(self, rng, arm):
            return {"coin": int(rng.integers(2))}

        def apply(self, sample, trial):
            trial.sensor["counts_per_rev"] = 64 if sample["coin"] else None

    base = Perturbations(link_mass=0.2, motor=0.1, noise_std=(0.0, 1e-4))
    plain = draw(arm, base, 6, 4)
    extra = draw(arm, Perturbations(link_mass=0.2, motor=0.1, noise_std=(0.0, 1e-4), extra=(Coin(),)), 6, 4)
    assert [{k: v for k, v in s.items() if k != "coin"} for s in extra] == plain
    assert {s["coin"] for s in extra} <= {0, 1}
    with pytest.raises(ParameterError, match="extra=.*tuple of Perturbation instances.*payload"):
        Perturbations(extra=(lambda rng, arm: {},))


# A sensor of the user's own, in the loop: its law, parameters, state and noise are the loop's.
@njit
def _lagged(X, N, S, noise, period, Mt, Z, first, k):
    """The angle N q + noise; the rate a three-sample-old true rate, times S[0] (a stale tachometer)."""
    for j in range(X.shape[2]):
        Mt[0, k, j] = N[j] * X[0, k, j] + noise[k, j]
        Mt[1, k, j] = S[0] * Z[2, k, j]
        Z[2, k, j], Z[1, k, j], Z[0, k, j] = Z[1, k, j], Z[0, k, j], N[j] * X[1, k, j]


@dataclass(frozen=True)
class _Lagged(SensorModel):
    gain: float = 1.0
    noise_std: float = 0.0
    shape: tuple = ()  # a wrong noise shape, to be refused

    n_states = 3

    @property
    def law(self):
        return _lagged

    def parameters(self, period):
        return np.array([self.gain])

    def noise(self, samples, K, n):
        if self.shape:
            return np.zeros(self.shape)
        return np.random.default_rng(0).standard_normal((samples, K, n)) * self.noise_std


@njit
def _returns(X, N, S, noise, period, Mt, Z, first, k):
    return 1.0


@dataclass(frozen=True)
class _Returns(SensorModel):
    @property
    def law(self):
        return _returns


def test_a_user_sensor_runs_in_the_loop(arm, ref):
    kw = dict(settings=arm.sim_settings.replace(horizon=0.1), record="metrics", check_limits=False)
    ctl = pinvsc.paper_vsc("sat")
    perfect = pinvsc.simulate(arm, ref, ctl, **kw)
    lagged = pinvsc.simulate(arm, ref, ctl, sensor=_Lagged(), **kw)
    noisy = pinvsc.simulate(arm, ref, ctl, sensor=_Lagged(noise_std=1e-3), **kw)
    exact_rate = pinvsc.simulate(arm, ref, ctl, sensor=_Lagged(gain=0.0), **kw)
    assert lagged.sensor == _Lagged() and lagged.settings["sensor"]["type"] == "_Lagged"
    for a, b in ((lagged, perfect), (noisy, lagged), (exact_rate, lagged)):
        assert not np.array_equal(a.traces["e"], b.traces["e"])
    # the same sensor, the same run (its state starts from initial_state at every run)
    again = pinvsc.simulate(arm, ref, ctl, sensor=_Lagged(), **kw)
    np.testing.assert_array_equal(again.traces["e"], lagged.traces["e"])
    for m in (lagged, noisy):
        assert not m.diverged.any() and m.metrics()["ew_max_mm"] < 2 * perfect.metrics()["ew_max_mm"] + 0.5


def test_the_loop_refuses_what_is_not_a_sensor_or_not_its_shape(arm, ref):
    kw = dict(settings=arm.sim_settings.replace(horizon=0.05), record="metrics")
    for call in (lambda s: pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), sensor=s, **kw),
                 lambda s: pinvsc.optimize(arm, ref, sensor=s, settings=kw["settings"])):
        with pytest.raises(ParameterError, match=r"sensor must be a pinvsc.control.SensorModel .*encoder.*got str"):
            call("encoder")
    with pytest.raises(ParameterError, match=r"_Lagged.noise\(.*must be of shape"):
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), sensor=_Lagged(shape=(1, 2, 2)), **kw)
    with pytest.raises(ParameterError, match=r"the sensor's law '_returns' does not compile as law\(X, N, S"):
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc(), sensor=_Returns(), **kw)
