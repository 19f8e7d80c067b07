"""Property-based fuzz test (issue 10): a mutated paper-arm URDF raises nothing but PinvscError.

The paper arm's transmissions carry Drake's ``drake:gear_ratio`` /
``drake:rotor_inertia`` and pinvsc's ``pinvsc:motor``: the mutations delete,
duplicate and corrupt them (a Drake-only transmission when pinvsc:motor goes),
turn a transmission into a ROS one (``mechanicalReduction``, no drive data),
and half the cases load with ``drives="auto"`` (the rule fills in what is missing).

Each case runs in a forked child (pinvsc imported, and its kernels compiled,
once in this process), which loads the mutated file and, if it loads, builds
the paper reference and simulates 0.02 s. The child reports through its exit
code and a pipe: 0 ok, 1 a PinvscError, 2 another exception while loading,
3 another exception after loading (reference or simulation). Anything but 0
or 1, a signal death or a case slower than ``CASE_TIMEOUT`` fails the test.
"""

from __future__ import annotations

import copy
import multiprocessing
import traceback
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinvsc
from pinvsc.errors import PinvscError
from pinvsc.model.urdf import DRAKE_NS, PINVSC_NS

pytestmark = pytest.mark.slow  # the module's runs take seconds each: `pytest -m "not slow"` skips them

N_CASES = 300
CASE_TIMEOUT = 20.0  # s
HORIZON = 0.02  # s
ET.register_namespace("drake", DRAKE_NS)
ET.register_namespace("pinvsc", PINVSC_NS)
BASE = ET.parse(pinvsc.paper_arm_urdf()).getroot()
ELEMENTS = list(BASE.iter())
ATTRIBUTES = [(i, a) for i, el in enumerate(ELEMENTS) for a in el.attrib]
NUMERIC = [(i, a) for i, a in ATTRIBUTES if a not in ("name", "link", "joint", "type", "filename")]
NAMES = sorted({el.get("name") for el in ELEMENTS if el.get("name")} | {"ghost", ""})
REFERENCES = [(i, a) for i, a in ATTRIBUTES if a in ("name", "link", "joint")]
JOINTS = [i for i, el in enumerate(ELEMENTS) if el.tag == "joint" and el.get("type")]
ACTUATORS = [i for i, el in enumerate(ELEMENTS) if el.tag == "actuator"]
BAD_NUMBERS = ["nan", "inf", "-inf", "NaN", "1e300", "-1e300", "1e-300", "0", "-0", "-1", "-0.5",
               "1e6", "text", "", " ", "1_0", "0x10", "1 2", "1 2 3 4"]
ENCODINGS = ["utf-8", "UTF-8", "ascii", "UTF-16", "utf-16-le", "UTF-32", "latin-1", "klingon", ""]


def _numeric_value(original: str):
    parts = original.split()
    scaled = st.sampled_from([1e6, -1.0, 1e-9, -1e6]).map(
        lambda k: " ".join(repr(float(p) * k) for p in parts))
    component = st.tuples(st.integers(0, max(len(parts) - 1, 0)), st.sampled_from(BAD_NUMBERS)).map(
        lambda c: " ".join(c[1] if k == c[0] else p for k, p in enumerate(parts)))
    return st.one_of(st.sampled_from(BAD_NUMBERS), scaled, component)


@st.composite
def _edit(draw):
    kind = draw(st.sampled_from(["number", "number", "number", "del_attr", "del_elem", "dup_elem",
                                 "joint_type", "rename", "mimic", "ros"]))
    if kind == "ros":  # a ROS transmission: its actuator's drive data replaced by a mechanicalReduction
        return kind, draw(st.sampled_from(ACTUATORS)), None, draw(st.sampled_from(["100", "1"] + BAD_NUMBERS))
    if kind == "number":
        i, attr = draw(st.sampled_from(NUMERIC))
        return kind, i, attr, draw(_numeric_value(ELEMENTS[i].get(attr)))
    if kind == "del_attr":
        return (kind, *draw(st.sampled_from(ATTRIBUTES)), None)
    if kind in ("del_elem", "dup_elem"):
        return kind, draw(st.integers(1, len(ELEMENTS) - 1)), None, None
    if kind == "joint_type":
        types = ["revolute", "continuous", "prismatic", "fixed", "floating", "planar", "weird", ""]
        return kind, draw(st.sampled_from(JOINTS)), "type", draw(st.sampled_from(types))
    if kind == "rename":
        return (kind, *draw(st.sampled_from(REFERENCES)), draw(st.sampled_from(NAMES)))
    masters = [ELEMENTS[j].get("name") for j in JOINTS] + ["ghost"]
    return kind, draw(st.sampled_from(JOINTS)), "joint", draw(st.sampled_from(masters))


@st.composite
def mutations(draw):
    """``(edits, encoding declaration or None, whether the bytes use that encoding, drives="auto")``."""
    edits = draw(st.lists(_edit(), min_size=1, max_size=3))
    encoding = draw(st.sampled_from(ENCODINGS)) if draw(st.integers(0, 4)) == 0 else None  # 1 in 5
    return edits, encoding, draw(st.booleans()), draw(st.booleans())


def _apply(edits) -> ET.Element:
    root = copy.deepcopy(BASE)
    elements = list(root.iter())
    parents = {c: p for p in elements for c in p}
    for kind, i, attr, value in edits:
        el = elements[i]
        if kind == "del_attr":
            el.attrib.pop(attr, None)
        elif kind in ("del_elem", "dup_elem") and el in parents:
            parent = parents[el]
            if kind == "del_elem" and el in list(parent):
                parent.remove(el)
            elif kind == "dup_elem" and el in list(parent):
                parent.insert(list(parent).index(el) + 1, copy.deepcopy(el))
        elif kind == "mimic":
            ET.SubElement(el, "mimic", {attr: value})
        elif kind == "ros":
            for child in list(el):
                el.remove(child)
            ET.SubElement(el, "mechanicalReduction").text = value
        elif kind not in ("del_elem", "dup_elem"):
            el.set(attr, value)
    return root


def _write(case, path: Path) -> None:
    edits, encoding, encoded = case[:3]
    text = ET.tostring(_apply(edits), encoding="unicode")
    if encoding is None:
        path.write_text(text, encoding="utf-8")
        return
    text = f'<?xml version="1.0" encoding="{encoding}"?>\n' + text
    try:
        data = text.encode(encoding if encoded else "utf-8")
    except (LookupError, UnicodeError):
        data = text.encode("utf-8")
    path.write_bytes(data)


def _child(path: str, auto: bool, conn) -> None:
    warnings.simplefilter("ignore")
    code, stage, text = 0, "load", ""
    try:
        arm = pinvsc.Robot.from_urdf(path, tool_frame="tool", drives="auto" if auto else None)
        stage = "reference/simulate"
        ref = pinvsc.paper_reference(arm)
        pinvsc.simulate(arm, ref, pinvsc.paper_vsc("sat"), settings=arm.sim_settings.replace(horizon=HORIZON, threads=1))
    except PinvscError as exc:
        code, text = 1, f"{type(exc).__name__}: {exc}"
    except BaseException:  # noqa: BLE001 - the subject of the test
        code, text = (2 if stage == "load" else 3), traceback.format_exc()
    conn.send((code, stage, text))
    conn.close()


def _run_case(path: Path, auto: bool = False) -> tuple[int, str]:
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(str(path), auto, send), daemon=True)
    proc.start()
    send.close()
    report = receive.recv() if receive.poll(CASE_TIMEOUT) else None
    proc.join(1.0 if report is not None else 0.0)
    if proc.is_alive():
        proc.kill()
        proc.join()
        if report is None:
            pytest.fail(f"{path.name}: no answer within {CASE_TIMEOUT} s")
    if report is None:
        pytest.fail(f"{path.name}: the child died (exit code {proc.exitcode}) without a report")
    code, stage, text = report
    assert code in (0, 1), f"{path.read_text(errors='replace')}\n--- {stage} raised a non-PinvscError:\n{text}"
    return code, text


@pytest.fixture(scope="module")
def warm():
    """Build the reference and simulate once here, so forked children inherit compiled kernels."""
    arm = pinvsc.load_paper_arm()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pinvsc.simulate(arm, pinvsc.paper_reference(arm), pinvsc.paper_vsc("sat"),
                        settings=arm.sim_settings.replace(horizon=HORIZON, threads=1))


def test_unmutated_paper_arm_runs_in_a_child(tmp_path, warm):
    path = tmp_path / "paper.urdf"
    _write(([("del_attr", 0, "not-there", None)], None, False), path)
    assert _run_case(path) == (0, "")


def test_mutated_urdfs_raise_only_pinvsc_errors(tmp_path, warm):
    outcomes = []

    @settings(max_examples=N_CASES, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(case=mutations())
    def run(case):
        path = tmp_path / f"case{len(outcomes)}.urdf"
        _write(case, path)
        outcomes.append(_run_case(path, case[3])[0])

    run()
    assert len(outcomes) >= N_CASES
    assert outcomes.count(1) > N_CASES // 4  # many mutations are refused, cleanly
    assert outcomes.count(0) > N_CASES // 10  # and some load (auto drives fill in what a mutation took)


def test_ros_and_drake_only_transmissions_load_with_auto_drives(tmp_path, warm):
    """The paper arm with every transmission made ROS-style, and with every pinvsc:motor removed."""
    path = tmp_path / "ros.urdf"
    _write(([("ros", i, None, "100") for i in ACTUATORS], None, False), path)
    assert _run_case(path, auto=True) == (0, "")
    code, text = _run_case(path, auto=False)
    assert code == 1 and "drive" in text
    motors = [i for i, el in enumerate(ELEMENTS) if el.tag.endswith("motor")]
    path = tmp_path / "drake_only.urdf"
    _write(([("del_elem", i, None, None) for i in motors], None, False), path)
    assert _run_case(path, auto=True) == (0, "")
