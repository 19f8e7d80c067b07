"""Property-based fuzzing of the API's arguments (issue 10): a bad value in any one
argument of line_reference, simulate, SimSettings, optimize, VSC, PD, SuperTwisting
or Sensor raises a PinvscError (or the call succeeds), never anything else, and
each case finishes within its deadline.

The oracle is two-sided: a value that no argument of these calls accepts (NaN, an
infinity, a negative number, a complex number, bytes, an arbitrary object, words
that name nothing, a list or array holding a NaN or an infinity) must be refused with a
PinvscError (success is a failure: it was accepted silently); the other bad values
(0, huge numbers, None, booleans, short text, lists) may pass, as some arguments take them,
but (issue 21) for SimSettings, the controllers and the Sensor only inside the range their
documentation gives (SETTINGS_RANGES, SENSOR_RANGES, the controllers' positive params),
or with a ParameterWarning: dynamics_every = 10^6 or VSC(gamma=0) accepted without a word fail."""

import math
import warnings
from dataclasses import replace
from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import pinvsc
from pinvsc.errors import ParameterWarning, PinvscError
from pinvsc.paths.reference import PAPER_END, PAPER_Q0, PAPER_START

# Values every fuzzed argument must refuse (no argument takes them: not a finite number >= 0, a
# choice, a flag, a list of finite numbers or names, None, an object of pinvsc's).
REFUSED_SPECIAL = [np.nan, np.inf, -np.inf, -1.0, -1e300, "text", (np.nan, 0.0, 0.0), np.full((3, 3), np.inf),
                   b"x", 1j, object()]
# Bad values some argument may take (a flag, None for a default, 0 for a delay, a huge limit, a short list).
MAY_PASS_SPECIAL = [0.0, 1e300, 1e12, 2**70, 1_000_000, 201, 1e-300, "", "1.0", None, True, False, [], [1.0], [1.0, 2.0],
                    [1.0, 2.0, 3.0, 4.0], [[1.0, 2.0]], {}, {"lam": 1.0}, np.eye(2)]
SPECIAL = REFUSED_SPECIAL + MAY_PASS_SPECIAL
NONFINITE = st.sampled_from([math.nan, math.inf, -math.inf])


@st.composite
def _with_a_nonfinite(draw):
    """A list of finite floats with a NaN or an infinity put in somewhere."""
    xs = draw(st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=4))
    xs.insert(draw(st.integers(0, len(xs))), draw(NONFINITE))
    return xs


MUST_REFUSE = st.one_of(
    st.sampled_from(REFUSED_SPECIAL),
    NONFINITE,
    st.floats(max_value=-1e-3, allow_infinity=False),
    st.integers(max_value=-1),
    st.sampled_from(["text", "nan", "inf", "-1", "word", "bad value"]),
    _with_a_nonfinite(),
)
MAY_PASS = st.one_of(
    st.sampled_from(MAY_PASS_SPECIAL),
    st.floats(min_value=-1e-3, max_value=0.0),
    st.floats(min_value=1e12, allow_infinity=False),
    st.text(max_size=4),
    st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=5),
)
# bad values, each drawn with whether it must be refused: ``(must_refuse, value)``
BAD = st.one_of(MUST_REFUSE.map(lambda v: (True, v)), MAY_PASS.map(lambda v: (False, v)))
FUZZ = settings(max_examples=300, derandomize=True, deadline=timedelta(seconds=8), database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
# the paper arm's own settings (its URDF's), a short horizon
TINY = dict(settings=pinvsc.SimSettings(sample_period=8e-4, substeps=8, horizon=0.02), record="metrics")
REFUSED = object()  # what only_pinvsc_errors returns for a refusal


WARNED = object()  # what warned_or_result returns for an acceptance with a ParameterWarning


def _call(fn, *args, **kwargs):
    """``(result or REFUSED, whether a ParameterWarning was given)``; a stray exception propagates."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = fn(*args, **kwargs)
        except PinvscError:
            out = REFUSED
    return out, any(issubclass(w.category, ParameterWarning) for w in caught)


def only_pinvsc_errors(fn, *args, **kwargs):
    """Call; a PinvscError is a valid answer to bad input (returns REFUSED), any other exception fails the test."""
    return _call(fn, *args, **kwargs)[0]


def warned_or_result(fn, *args, **kwargs):
    """:func:`only_pinvsc_errors`, but an acceptance that came with a ParameterWarning returns WARNED."""
    out, warned = _call(fn, *args, **kwargs)
    return WARNED if out is not REFUSED and warned else out


def _number_in(lo=None, hi=None, lo_open=False, integer=False, none=False):
    """A predicate: the value is a finite number (whole if ``integer``; None if ``none``) in the range."""
    def ok(x):
        if x is None:
            return none
        if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
            return False
        x = float(x)
        if not math.isfinite(x) or (integer and not x.is_integer()):
            return False
        return (lo is None or (x > lo if lo_open else x >= lo)) and (hi is None or x <= hi)
    return ok


def _gains_in(lo_open: bool):
    """A controller gain: a finite number > 0 (or >= 0), or an array of them, one per joint or per run."""
    def ok(x):
        try:
            a = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            return False
        if isinstance(x, (bool, np.bool_, str)) or a.size == 0 or a.ndim > 2 or not np.isfinite(a).all():
            return False
        return bool((a > 0).all() if lo_open else (a >= 0).all())
    return ok


# The documented range of each fuzzed field (SimSettings: pinvsc/sim/settings.py, dynamics_every at
# most 10x the default rule's 20 on the paper arm; the controllers' params: > 0 for those in `positive`,
# else >= 0, pinvsc/control/base.py; Sensor: pinvsc/control/sensors.py). A value accepted outside it,
# without a ParameterWarning, is a silent acceptance.
SETTINGS_RANGES = {
    "sample_period": _number_in(0.0, 1.0, lo_open=True), "substeps": _number_in(1, 10_000, integer=True),
    "record_period": _number_in(0.0, lo_open=True, none=True), "horizon": _number_in(0.0, lo_open=True, none=True),
    "initial": lambda x: isinstance(x, str) and x in ("equilibrium", "holding", "reference"),
    "threads": _number_in(1, 4096, integer=True, none=True), "divergence_margin": _number_in(0.0, lo_open=True),
    "delay": _number_in(0, 10_000, integer=True), "dynamics_every": _number_in(1, 200, integer=True, none=True),
    "pose_length": _number_in(0.0, lo_open=True),
}
SENSOR_RANGES = {
    "counts_per_rev": _number_in(1, integer=True, none=True),
    "velocity": lambda x: isinstance(x, str) and x in ("exact", "difference", "filtered"),
    "cutoff_hz": _number_in(0.0, lo_open=True), "noise_std": _number_in(0.0),
    "seed": lambda x: _number_in(0, integer=True, none=True)(x) or (
        isinstance(x, (list, tuple)) and len(x) > 0 and all(_number_in(0, integer=True)(v) for v in x)),
}


def documented(ranges: dict, name: str, outcome, value, what: str) -> None:
    """An accepted value (not REFUSED, not WARNED) is inside its documented range."""
    if outcome is not REFUSED and outcome is not WARNED and name in ranges:
        assert ranges[name](value), f"{what}: a value outside its documented range was accepted silently"


def oracle(must_refuse: bool, outcome, what: str) -> None:
    """A value that must be refused was refused (somewhere along the calls that took it)."""
    if must_refuse:
        assert outcome is REFUSED, f"{what}: a clearly invalid value was accepted silently"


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
    must, value = value
    kw = dict(start=PAPER_START, end=PAPER_END, duration=4.44, q0=np.array(PAPER_Q0), n_knots=11)
    kw[name] = value
    oracle(must, only_pinvsc_errors(pinvsc.line_reference, arm, **kw), f"line_reference({name}={value!r})")


# horizon, threads: SimSettings fields, no keywords of simulate (refused, naming settings=)
SIM_ARGS = ("arm", "ref", "controller", "settings", "record", "sensor", "check_limits", "horizon", "threads",
            "unknown_keyword")


@FUZZ
@given(name=st.sampled_from(SIM_ARGS), value=BAD)
def test_simulate(warm, name, value):
    arm, ref = warm
    must, value = value
    kw = dict(arm=arm, ref=ref, controller=pinvsc.paper_vsc(), **TINY)
    kw[name] = value
    oracle(must, only_pinvsc_errors(pinvsc.simulate, **kw), f"simulate({name}={value!r})")


@FUZZ
@given(name=st.sampled_from(pinvsc.SETTINGS_FIELDS if hasattr(pinvsc, "SETTINGS_FIELDS") else
                            tuple(pinvsc.SimSettings.__dataclass_fields__)), value=BAD)
@example(name="dynamics_every", value=(False, 1_000_000))  # 5x the true e_wmax, accepted before issue 21
@example(name="dynamics_every", value=(False, 201))
def test_sim_settings(warm, name, value):
    arm, ref = warm
    must, value = value
    out = st_ = only_pinvsc_errors(pinvsc.SimSettings, **{"sample_period": 8e-4, "substeps": 8, name: value})
    if st_ is not REFUSED:
        extra = {} if name == "horizon" else {"horizon": 0.02}
        out = warned_or_result(pinvsc.simulate, arm, ref, pinvsc.paper_vsc(), st_.replace(**extra), record="metrics")
    oracle(must, out, f"SimSettings({name}={value!r}) and simulate")
    documented(SETTINGS_RANGES, name, out, value, f"SimSettings({name}={value!r}) and simulate")


OPT_ARGS = ("criterion", "space", "layout", "method", "bounds", "x0", "controller", "tune", "constraints",
            "default_constraints", "settings", "sensor", "options", "options.maxiter", "options.popsize",
            "options.xatol", "options.fatol", "options.seed", "options.basin_check", "options.warm_start",
            "options.callback", "options.progress", "mixed.tool_loops", "mixed.joint_loops", "mixed.joint_gains",
            "switch", "maxiter", "not_an_argument")


@FUZZ
@given(name=st.sampled_from(OPT_ARGS), value=BAD)
def test_optimize(warm, name, value):
    """Every keyword of optimize, every key of its options and every field of MixedLayout (and
    keywords it no longer takes, always refused)."""
    arm, ref = warm
    must, value = value
    kw = dict(options={"maxiter": 2, "popsize": 2, "basin_check": 0, "progress": False},
              settings=replace(arm.sim_settings, horizon=0.02))
    group, _, key = name.rpartition(".")
    if group == "options":
        kw["options"][key] = value
    elif group == "mixed":
        kw["layout"] = pinvsc.MixedLayout(**{key: value})
    else:
        kw[name] = value
    oracle(must, only_pinvsc_errors(pinvsc.optimize, arm, ref, **kw), f"optimize({name}={value!r})")


@FUZZ
@given(cls=st.sampled_from([pinvsc.VSC, pinvsc.PD, pinvsc.SuperTwisting]), data=st.data())
def test_controllers(warm, cls, data):
    arm, ref = warm
    names = list(cls.params) + (["switch"] if cls is pinvsc.VSC else [])
    name = data.draw(st.sampled_from(names), label="argument")
    must, value = data.draw(BAD, label="value")
    out = ctl = warned_or_result(cls, **{name: value})
    if ctl is not REFUSED and ctl is not WARNED:
        out = warned_or_result(pinvsc.simulate, arm, ref, ctl, **TINY)
    oracle(must, out, f"{cls.__name__}({name}={value!r}) and simulate")
    # the VSC's gamma = 0 switches its sliding term off: accepted only with a ParameterWarning
    ranges = {p: _gains_in(p in cls.positive or (cls is pinvsc.VSC and p == "gamma")) for p in cls.params}
    ranges["switch"] = lambda x: isinstance(x, str) and x in ("sat", "sign")
    documented(ranges, name, out, value, f"{cls.__name__}({name}={value!r}) and simulate")


@FUZZ
@given(name=st.sampled_from(("counts_per_rev", "velocity", "cutoff_hz", "noise_std", "seed")), value=BAD)
def test_sensor(warm, name, value):
    arm, ref = warm
    must, value = value
    base = {"velocity": "filtered", "cutoff_hz": 100.0} if name == "cutoff_hz" else {}
    out = sensor = only_pinvsc_errors(pinvsc.Sensor, **{**base, name: value})
    if sensor is not REFUSED:
        out = warned_or_result(pinvsc.simulate, arm, ref, pinvsc.paper_vsc(), sensor=sensor, **TINY)
    oracle(must, out, f"Sensor({name}={value!r}) and simulate")
    documented(SENSOR_RANGES, name, out, value, f"Sensor({name}={value!r}) and simulate")


# edges of the documented ranges the draws rarely hit, with the same stricter oracle
EDGES = [(pinvsc.VSC, "gamma", 0.0), (pinvsc.VSC, "gamma", [3.8, 0.0, 3.8]), (pinvsc.SuperTwisting, "k_sigma", 0.0),
         (pinvsc.VSC, "delta", 1e-300), (pinvsc.PD, "kp", 0.0)]


@pytest.mark.parametrize("cls, name, value", EDGES, ids=[f"{c.__name__}-{n}-{v}" for c, n, v in EDGES])
def test_controller_edges(warm, cls, name, value):
    arm, ref = warm
    out = ctl = warned_or_result(cls, **{name: value})
    if ctl is not REFUSED and ctl is not WARNED:
        out = warned_or_result(pinvsc.simulate, arm, ref, ctl, **TINY)
    ranges = {p: _gains_in(p in cls.positive or (cls is pinvsc.VSC and p == "gamma")) for p in cls.params}
    documented(ranges, name, out, value, f"{cls.__name__}({name}={value!r}) and simulate")
