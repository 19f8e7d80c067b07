"""Fuzz test: bad xacro input never crashes the loaders; every failure is a PinvscError.

Mutations of the committed OpenManipulator-X xacro (tests/data/open_manipulator_x):
the file cut short (malformed XML), a macro call renamed (unknown macro), an include
pointing nowhere, an undeclared ``$(arg)``, a bad ``${}`` expression, a macro that calls
itself (unbounded recursion), a ``$(find)`` of an unknown package, ``<xacro:fatal>``-like
errors. Each case runs in this process (the expansion is pure Python, ~50 ms), derandomized.
"""

from __future__ import annotations

import itertools
import shutil
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinvsc
from pinvsc.errors import PinvscError

DATA = Path(__file__).parent / "data" / "open_manipulator_x"
PKG = "open_manipulator_description"
TOP = Path(PKG) / "urdf" / "open_manipulator_x" / "open_manipulator_x.urdf.xacro"
ARM = TOP.parent / "open_manipulator_x_arm.urdf.xacro"
N_CASES = 60
RECURSIVE = ('<xacro:macro name="again" params="n"><link name="r${n}"/><xacro:again n="${n+1}"/>'
             '</xacro:macro><xacro:again n="0"/>')
INSERTS = ['<xacro:no_such_macro prefix=""/>', '<xacro:include filename="$(find ghost_pkg)/x.xacro"/>',
           '<xacro:include filename="no/such/file.xacro"/>', '<link name="$(arg undeclared)"/>',
           '<link name="${1/0}"/>', '<link name="${undefined_name}"/>', '<xacro:property name="p"/>',
           '<link name="${\'a\' + 1}"/>', RECURSIVE, '<xacro:if value="maybe"><link name="x"/></xacro:if>',
           '<xacro:macro name="open_manipulator_x" params="prefix"><link name="dup"/></xacro:macro>',
           '<joint name="j" type="revolute"><limit lower="${-pi}" upper="${pi}"/></joint>', "<!-- ",
           "]]>", "&undefined;", "<xacro:arg/>", '<xacro:element xacro:name="${3}"/>']
REPLACE = [("xacro:open_manipulator_x ", "xacro:open_manipulator_y "), ("${-pi}", "${-pie}"),
           ("$(arg prefix)", "$(arg prefixx)"), ("${prefix}", "${prefix"), ("params=\"prefix=''\"", 'params="="'),
           ("$(find open_manipulator_description)", "$(find)"), ("0.001 0.001 0.001", "${0.001"),
           ('filename="', 'filename="$(find ghost)/'), ("</xacro:macro>", ""), ("<xacro:arg", "<xacro:argh")]


@st.composite
def mutations(draw):
    edits = []
    for _ in range(draw(st.integers(1, 2))):
        kind = draw(st.sampled_from(["insert", "replace", "cut"]))
        which = draw(st.sampled_from(["top", "arm"]))
        if kind == "insert":
            edits.append((kind, which, draw(st.sampled_from(INSERTS)), draw(st.floats(0.0, 1.0))))
        elif kind == "replace":
            edits.append((kind, which, draw(st.sampled_from(REPLACE)), None))
        else:
            edits.append((kind, which, None, draw(st.floats(0.0, 1.0))))
    return edits, draw(st.sampled_from([{}, {"prefix": "l_"}, {"ros2_control_type": "nothing"}, {"x": "<"}]))


def _apply(tree: Path, edits) -> None:
    for kind, which, what, where in edits:
        path = tree / (TOP if which == "top" else ARM)
        text = path.read_text()
        if kind == "replace":
            text = text.replace(*what)
        elif kind == "cut":
            text = text[:int(where * len(text))]
        elif "<robot" not in text or "</robot>" not in text:  # cut before: the insert goes at the end
            text += what
        else:  # after the first tag that ends at or past the chosen offset, inside <robot>
            start = text.index(">", text.index("<robot")) + 1
            at = max(start, text.find(">", int(where * len(text))) + 1)
            at = at if at < text.rindex("</robot>") else start
            text = text[:at] + what + text[at:]
        path.write_text(text)


def _load(top: Path, args) -> None:
    prefix = args.get("prefix", "")
    pinvsc.Robot.from_urdf(top, tool_frame=f"{prefix}end_effector_link", drives="auto",
                           locked_joints=[f"{prefix}gripper_left_joint", f"{prefix}gripper_right_joint"],
                           xacro_args=args)


def test_unmutated_copy_loads(tmp_path):
    shutil.copytree(DATA, tmp_path / "t")
    _load(tmp_path / "t" / TOP, {})


def test_mutated_xacro_raises_only_pinvsc_errors(tmp_path):
    outcomes, counter = [], itertools.count()

    @settings(max_examples=N_CASES, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(case=mutations())
    def run(case):
        edits, args = case
        tree = tmp_path / f"case{next(counter)}"
        shutil.copytree(DATA, tree)
        _apply(tree, edits)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                _load(tree / TOP, args)
            outcomes.append(0)
        except PinvscError as exc:
            assert str(exc), "an empty message"
            outcomes.append(1)
        except BaseException as exc:  # noqa: BLE001 - the subject of the test
            pytest.fail(f"{edits} {args}: {type(exc).__name__}: {exc}")

    run()
    assert len(outcomes) >= N_CASES
    assert outcomes.count(1) > N_CASES // 3
