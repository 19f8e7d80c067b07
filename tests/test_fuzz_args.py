"""Property-based fuzzing of the API's arguments (issue 10): a bad value in any one
argument of line_reference, simulate, SimSettings, optimize, VSC, PD, SuperTwisting
or Sensor raises a PinvscError (or the call succeeds), never anything else, and
each case finishes within its deadline."""

import warnings
from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinvsc
from pinvsc.errors import PinvscError
from pinvsc.reference import PAPER_END, PAPER_Q0, PAPER_START

SPECIAL = [np.nan, np.inf, -np.inf, -1.0, 0.0, -1e300, 1e300, 1e12, 2**70, "", "text", "1.0", None, True, False,
           [], [1.0], [1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [[1.0, 2.0]], (np.nan, 0.0, 0.0), {}, {"lam": 1.0},
           np.eye(2), np.full((3, 3), np.inf), b"x", 1j, object()]
# bad values: special ones, negative or huge numbers, text, lists of any length
BAD = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(max_value=0.0),
    st.floats(min_value=1e12),
    st.integers(max_value=-1),
    st.text(max_size=4),
    st.lists(st.floats(), max_size=5),
)
FUZZ = settings(max_examples=300, derandomize=True, deadline=timedelta(seconds=8), database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
TINY = dict(horizon=0.02, record="metrics")


def only_pinvsc_errors(fn, *args, **kwargs):
    """Call; a PinvscError is a valid answer to bad input, any other exception fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return fn(*args, **kwargs)
        except PinvscError:
            return None


class Setup(tuple):
    def __repr__(self):  # hypothesis prints the arguments of a failing case: keep it short
        return "(paper arm, paper reference)"


@pytest.fixture(scope="module")
def warm(arm, ref):
    """Compile the kernels once, outside the per-case deadline."""
    only_pinvsc_errors(pinvsc.simulate, arm, ref, pinvsc.paper_vsc(), **TINY)
    for ctl in (pinvsc.PD(), pinvsc.SuperTwisting()):
        only_pinvsc_errors(pinvsc.simulate, arm, ref, ctl, **TINY)
    only_pinvsc_errors(pinvsc.simulate, arm, ref, pinvsc.paper_vsc(), sensor=pinvsc.Sensor(
        counts_per_rev=4096, velocity="filtered", cutoff_hz=100.0, noise_std=1e-4, seed=0), **TINY)
    return Setup((arm, ref))


LINE_ARGS = ("start", "end", "duration", "profile", "blend", "q0", "rotation", "n_knots",
             "acceleration_limits", "check", "hold")


@FUZZ
@given(name=st.sampled_from(LINE_ARGS), value=BAD)
def test_line_reference(warm, name, value):
    arm, _ = warm
    kw = dict(start=PAPER_START, end=PAPER_END, duration=4.44, q0=np.array(PAPER_Q0), n_knots=11)
    kw[name] = value
    only_pinvsc_errors(pinvsc.line_reference, arm, **kw)


SIM_ARGS = ("arm", "ref", "controller", "settings", "sample_period", "substeps", "delay", "record_period",
            "horizon", "initial", "threads", "dynamics_every", "record", "sensor", "check_limits", "unknown_keyword")


@FUZZ
@given(name=st.sampled_from(SIM_ARGS), value=BAD)
def test_simulate(warm, name, value):
    arm, ref = warm
    kw = dict(arm=arm, ref=ref, controller=pinvsc.paper_vsc(), **TINY)
    kw[name] = value
    only_pinvsc_errors(pinvsc.simulate, **kw)


@FUZZ
@given(name=st.sampled_from(pinvsc.SETTINGS_FIELDS if hasattr(pinvsc, "SETTINGS_FIELDS") else
                            tuple(pinvsc.SimSettings.__dataclass_fields__)), value=BAD)
def test_sim_settings(warm, name, value):
    arm, ref = warm
    st_ = only_pinvsc_errors(pinvsc.SimSettings, **{"sample_period": 8e-4, "substeps": 8, name: value})
    if st_ is not None:
        extra = {} if name == "horizon" else {"horizon": 0.02}
        only_pinvsc_errors(pinvsc.simulate, arm, ref, pinvsc.paper_vsc(), st_, record="metrics", **extra)


OPT_ARGS = ("criterion", "space", "switch", "layout", "method", "bounds", "x0", "seed", "ew_max_limit",
            "chattering_limit", "k_sigma", "delta", "lam0", "gamma0", "maxiter", "popsize", "xatol", "fatol",
            "tool_loops", "joint_loops", "joint_gains", "progress", "callback", "basin_check", "controller",
            "tune", "constraints", "default_constraints", "warm_start", "horizon", "threads", "sensor",
            "options", "not_an_argument")


@FUZZ
@given(name=st.sampled_from(OPT_ARGS), value=BAD)
def test_optimize(warm, name, value):
    arm, ref = warm
    kw = dict(maxiter=2, popsize=2, basin_check=0, progress=False, horizon=0.02)
    kw[name] = value
    only_pinvsc_errors(pinvsc.optimize, arm, ref, **kw)


@FUZZ
@given(cls=st.sampled_from([pinvsc.VSC, pinvsc.PD, pinvsc.SuperTwisting]), data=st.data())
def test_controllers(warm, cls, data):
    arm, ref = warm
    names = list(cls.params) + (["switch"] if cls is pinvsc.VSC else [])
    name = data.draw(st.sampled_from(names), label="argument")
    value = data.draw(BAD, label="value")
    ctl = only_pinvsc_errors(cls, **{name: value})
    if ctl is not None:
        only_pinvsc_errors(pinvsc.simulate, arm, ref, ctl, **TINY)


@FUZZ
@given(name=st.sampled_from(("counts_per_rev", "velocity", "cutoff_hz", "noise_std", "seed")), value=BAD)
def test_sensor(warm, name, value):
    arm, ref = warm
    base = {"velocity": "filtered", "cutoff_hz": 100.0} if name == "cutoff_hz" else {}
    sensor = only_pinvsc_errors(pinvsc.Sensor, **{**base, name: value})
    if sensor is not None:
        only_pinvsc_errors(pinvsc.simulate, arm, ref, pinvsc.paper_vsc(), sensor=sensor, **TINY)
