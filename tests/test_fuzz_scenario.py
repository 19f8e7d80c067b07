"""Property-based fuzzing of scenario files (issue 21): one value of a shipped scenario
changed at a time, over every section and key of the schema (``SECTIONS``, the
controller's and the sensor's fields, a per-joint drive table), to values of any
TOML type. Joins the URDF fuzz (tests/test_fuzz_urdf.py) and the argument fuzz
(tests/test_fuzz_args.py).

The oracle: the scenario is read, built (``load_scenario(...).build()``, the arm,
the reference's IK and timing) and checked as ``simulate`` checks a run before it
starts (``check_run``), and then either

- a ``PinvscError`` was raised (a refusal naming the file, section and key), or
- it was accepted and the value is inside the range the documentation gives it
  (``RANGES`` below, each from the docstring, module or doc that states it), or the
  acceptance came with a ``ParameterWarning`` (valid, but to read with care: the
  VSC's gamma = 0).

Any other exception fails the test (a stray exception), and so does a value
outside its documented range accepted without a word (silent acceptance). Nothing
is simulated: building is what reads and checks every value.
"""

from __future__ import annotations

import math
import tomllib
import warnings
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinvsc.errors import ParameterWarning, PinvscError
from pinvsc.model.drives import DRIVE_RULES
from pinvsc.scenario.files import load_scenario
from pinvsc.scenario.schema import DRIVE_FIELDS, PATH_COMMON, PATH_KINDS, SECTIONS, bundled_scenario
from pinvsc.sim.loop import check_run
from pinvsc.tuning.arguments import MAX_ITER, MAX_POPSIZE
from pinvsc.sim.settings import DELAY_MAX, SAMPLE_PERIOD_MAX, SUBSTEPS_MAX

ROOT = Path(__file__).resolve().parents[1]
# the paper's scenario (a VSC on the bundled arm, a line) and another arm's (the SO-100 of
# examples/arms: per-joint drive tables, a locked joint, an offset line, a free orientation)
# and the UR5's circle (examples/arms/ur5: another path kind, orientation held on a 6-axis arm)
BASES = {"paper": (bundled_scenario(), "joint2", "line"),
         "so100": (ROOT / "examples/arms/so100/so100.toml", "elbow_flex", "line"),
         "ur5 circle": (ROOT / "examples/arms/ur5/circle.toml", "elbow_joint", "circle")}

FUZZ = settings(max_examples=300, derandomize=True, deadline=timedelta(seconds=10), database=None,
                suppress_health_check=[HealthCheck.too_slow])


def _real(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _in(lo=None, hi=None, lo_open=False, integer=False):
    """A predicate: a finite number (whole if ``integer``) in the range."""
    def ok(x):
        if not _real(x) or (integer and not float(x).is_integer()):
            return False
        return ((lo is None or (x > lo if lo_open else x >= lo)) and (hi is None or x <= hi))
    return ok


def _vector(size, each=_real):
    return lambda x: isinstance(x, list) and (size is None or len(x) == size) and all(each(v) for v in x)


def _gain(lo_open):
    """A VSC gain: a number, or one per joint (docs/extending.md), finite, > 0 or >= 0."""
    one = _in(0.0, lo_open=lo_open)
    return lambda x: one(x) or (isinstance(x, list) and len(x) > 0 and all(one(v) for v in x))


ANY = None  # accepted values need no range check (a structure the build checks as a whole)
# The documented range of each key, where a value accepted outside it is a silent acceptance.
RANGES = {
    # [simulation]: SimSettings (pinvsc/sim/settings.py), dynamics_every at most 10x the default rule's
    # pick (20 on the paper arm, 8 on the SO-100 at its plant step; docs/simulation.md)
    ("simulation", "sample_period"): _in(0.0, SAMPLE_PERIOD_MAX, lo_open=True),
    ("simulation", "substeps"): _in(1, SUBSTEPS_MAX, integer=True),
    ("simulation", "delay"): _in(0, DELAY_MAX, integer=True),
    ("simulation", "horizon"): _in(0.0, lo_open=True),
    ("simulation", "dynamics_every"): _in(1, 10 * 100, integer=True),
    ("simulation", "pose_length"): _in(0.0, lo_open=True),
    ("simulation", "feedforward"): lambda x: x in ("none", "gravity", "model"),
    ("simulation", "chattering_band"): _in(0.0, 0.5),
    # [path] (pinvsc/scenario/schema.py PathSpec, docs/bring-your-own-arm.md)
    ("path", "duration"): lambda x: x == "shortest" or _in(0.0, lo_open=True)(x),
    ("path", "profile"): lambda x: x in ("trapezoid", "quintic"),
    ("path", "blend"): _in(0.0, 0.5, lo_open=True),
    ("path", "hold"): _in(0.0, 1e6),
    ("path", "orientation"): lambda x: x in ("hold", "free", "follow"),
    ("path", "kind"): lambda x: x in PATH_KINDS,
    ("path", "q0"): ANY,  # its length and limits are checked against the arm
    ("path", "start"): _vector(3), ("path", "end"): _vector(3), ("path", "offset"): _vector(3),
    ("path", "tool_rpy"): _vector(3),
    # the other kinds' keys (pinvsc/paths: Waypoints, Circle, the CSV paths)
    ("path", "points"): lambda x: isinstance(x, list) and len(x) >= 2 and all(_vector(3)(p) for p in x),
    ("path", "blend_radius"): _in(0.0), ("path", "center"): _vector(3),
    ("path", "radius"): _in(0.0, lo_open=True), ("path", "normal"): _vector(3),
    # turns: Circle's own range, |turns| <= 1000 and not 0 (< 0 runs clockwise, docs/paths.md)
    ("path", "turns"): lambda x: _in(-1000.0, 1000.0)(x) and x != 0, ("path", "start_angle"): _real,
    ("path", "file"): ANY,
    # [controller] (pinvsc/control/vsc.py: lam >= 0; k_sigma, delta > 0; gamma > 0, 0 only with a warning)
    ("controller", "type"): lambda x: x == "vsc",  # another law refuses the VSC's gains
    ("controller", "switch"): lambda x: x in ("sat", "sign"),
    ("controller", "lam"): _gain(False), ("controller", "gamma"): _gain(True),
    ("controller", "k_sigma"): _gain(True), ("controller", "delta"): _gain(True),
    ("controller", "lam_i"): _gain(False),
    # [sensor] (pinvsc/control/sensors.py Sensor)
    ("sensor", "type"): lambda x: x == "encoder",
    ("sensor", "counts_per_rev"): _in(1, integer=True),
    ("sensor", "velocity"): lambda x: x in ("exact", "difference", "filtered"),
    ("sensor", "cutoff_hz"): _in(0.0, lo_open=True),
    ("sensor", "noise_std"): _in(0.0),
    ("sensor", "seed"): _in(0, integer=True),
    # [optimize] (pinvsc/scenario/sections.py optimize_spec)
    ("optimize", "criterion"): lambda x: x in ("IAE", "ISE", "ITAE", "ITSE"),
    ("optimize", "space"): lambda x: x in ("tool", "joint", "pose"),
    ("optimize", "layout"): lambda x: x in ("shared", "per-loop", "joint-per-loop", "mixed"),
    ("optimize", "method"): lambda x: x in ("nelder-mead", "differential-evolution"),
    ("optimize", "maxiter"): _in(1, MAX_ITER, integer=True), ("optimize", "popsize"): _in(1, MAX_POPSIZE, integer=True),
    ("optimize", "seed"): _in(0, integer=True), ("optimize", "basin_check"): _in(0, MAX_ITER, integer=True),
    ("optimize", "start_scan"): _in(0, MAX_ITER, integer=True),
    ("optimize", "demand_mm"): _in(0.0, lo_open=True),
    ("optimize", "default_constraints"): lambda x: isinstance(x, bool),
    ("optimize", "bounds"): ANY, ("optimize", "constraints"): ANY, ("optimize", "tune"): ANY,
    # [arm]: names and files the build resolves (a wrong one is an error naming it)
    ("arm", "urdf"): ANY, ("arm", "tool_frame"): ANY, ("arm", "package_dirs"): ANY,
    ("arm", "locked_joints"): ANY, ("arm", "payload"): ANY, ("arm", "xacro_args"): ANY,
    ("arm", "xacro"): lambda x: isinstance(x, bool),
}
# [drives] and [drives.joints.NAME]: the drives' physical rules (docs/urdf-drive-format.md, "Physical
# rules of drives and friction"; pinvsc.model.drives.DRIVE_RULES); one value alone is judged by its range
# (K_e against K_t is judged on the built arm, which refuses a mismatch)
for _field in DRIVE_FIELDS:
    _lo, _hi, _unit = DRIVE_RULES[_field]
    RANGES[("drives", _field)] = _in(_lo, _hi)
    RANGES[("drives.joints.J", _field)] = RANGES[("drives", _field)]

# every key of the schema, the controller's and sensor's fields, the per-joint drive table
KEYS = sorted({(s, k) for s, keys in SECTIONS.items() if keys for k in keys if k != "joints"}
              | {("controller", k) for k in ("type", "switch", "lam", "gamma", "k_sigma", "delta")}
              | {("sensor", k) for k in ("type", "counts_per_rev", "velocity", "cutoff_hz", "noise_std", "seed")}
              | {("drives.joints.J", k) for k in DRIVE_FIELDS})

WORDS = ["", "shortest", "sat", "sign", "line", "circle", "free", "hold", "encoder", "vsc", "pd", "ITAE",
         "tool", "joint", "nelder-mead", "filtered", "paper_arm", "joint1", "tool", "abc", "é ü", "a/b.urdf"]
NUMBERS = st.one_of(
    st.sampled_from([0, 0.0, -0.0, 1, -1, 2, 0.5, 0.05, 1e-300, -1e-300, 1e300, -1e300, 1e6, 10**6, 2**63,
                     math.nan, math.inf, -math.inf, 3.837, 13.74, 8e-4, 100, 201, 1000]),
    st.integers(-10**6, 10**7),
    st.floats(allow_nan=True, allow_infinity=True),
)
SCALARS = st.one_of(NUMBERS, st.booleans(), st.sampled_from(WORDS), st.text(max_size=6))
VALUES = st.one_of(
    SCALARS,
    st.lists(NUMBERS, max_size=6),
    st.lists(st.sampled_from(WORDS), max_size=3),
    st.lists(st.lists(NUMBERS, max_size=3), max_size=3),
    st.dictionaries(st.sampled_from(["lam", "gamma", "joint1", "frame", "mass", "x", "ew_max_mm"]),
                    st.one_of(NUMBERS, st.sampled_from(WORDS), st.lists(NUMBERS, max_size=3)), max_size=3),
)


def _outcome(path: Path, overrides: dict):
    """``"refused"``, ``"warned"`` or ``"accepted"``; any other exception propagates (the test fails)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            sc = load_scenario(path, overrides)
            arm, ref, ctl, sim = sc.build()
            check_run(arm, ref, ctl, sim, sensor=sc.sensor)
        except PinvscError:
            return "refused"
    return "warned" if any(issubclass(w.category, ParameterWarning) for w in caught) else "accepted"


def _documented(section: str, key: str, value, kind: str) -> bool:
    if section == "path" and key not in set(PATH_KINDS[kind]) | set(PATH_COMMON):
        return False  # another kind's key must be refused
    check = RANGES[(section, key)]
    return check is ANY or check(value)


def test_every_key_has_a_documented_range():
    """A new key in the schema needs its range here (or ANY, with the reason)."""
    missing = [k for k in KEYS if k not in RANGES]
    assert not missing, f"keys without a documented range in RANGES: {missing}"


FACTORS = (0.5, 2.0, 1e-3, 1e3, 1e-300, 1e300, -1.0, 0.0)


# a valid value of the keys a base may not set, to draw near
EXAMPLES = {"simulation.sample_period": 8e-4, "simulation.substeps": 8, "simulation.delay": 1,
            "simulation.horizon": 1.0, "simulation.dynamics_every": 20, "simulation.pose_length": 0.1,
            "simulation.chattering_band": 0.01,
            "sensor.counts_per_rev": 4096, "sensor.cutoff_hz": 200.0, "sensor.noise_std": 1e-4, "sensor.seed": 1,
            "optimize.maxiter": 50, "optimize.popsize": 10, "optimize.basin_check": 16, "optimize.demand_mm": 0.5,
            "path.blend": 0.25, "path.hold": 1.0, "path.duration": 2.0}


def _current(path: Path, dotted: str):
    """The base's own value at ``dotted`` (else its example in EXAMPLES, else None)."""
    node = tomllib.loads(path.read_text(encoding="utf-8"))
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return EXAMPLES.get(dotted)
        node = node[part]
    return node


def _near(value):
    """Values near the base's own: scaled, negated, zeroed, an element changed or dropped, another type."""
    if _real(value):
        return st.one_of(st.sampled_from([value * f for f in FACTORS] + [int(value), float(value)]), VALUES)
    if isinstance(value, list) and value and all(_real(v) for v in value):
        return st.one_of(
            st.tuples(st.integers(0, len(value) - 1), st.sampled_from(FACTORS + (math.nan,))).map(
                lambda p: [v * p[1] if i == p[0] else v for i, v in enumerate(value)]),
            st.just(value[:-1]), st.just(value + [0.0]), VALUES)
    return VALUES


@FUZZ
@given(base=st.sampled_from(sorted(BASES)), key=st.sampled_from(KEYS), data=st.data())
def test_one_value_changed(base, key, data):
    path, joint, kind = BASES[base]
    section, name = key
    dotted = f"drives.joints.{joint}.{name}" if section == "drives.joints.J" else f"{section}.{name}"
    value = data.draw(_near(_current(path, dotted)), label="value")
    outcome = _outcome(path, {dotted: value})
    if outcome == "accepted":
        assert _documented(section, name, value, kind), (
            f"{base} scenario: [{section}] {name} = {value!r} is outside its documented range, "
            "accepted silently")


@pytest.mark.parametrize("base", sorted(BASES))
def test_the_shipped_scenarios_pass_unchanged(base):
    """The oracle's other side: the bases themselves are accepted (the fuzz is not vacuous)."""
    assert _outcome(BASES[base][0], {}) == "accepted"
