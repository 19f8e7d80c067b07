"""pinvsc's xacro evaluator (pinvsc.model.xacro_eval, pinvsc.model.xacro_run): hostile expressions never
run (issue 31), allowed ones give what xacro's own evaluator gives, vendor files expand to the same URDF.

xacro's ``safe_eval`` is no sandbox: the payloads marked ``LIVE`` below create the marker file under
xacro's own evaluator (checked in a subprocess, the control), and none does under pinvsc's, wherever the
payload sits in a file (an attribute, a property, a macro default, an included file, a YAML ``!degrees``
value, ``$(eval ...)``).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pinvsc
from pinvsc.errors import RobotFileError, XacroExpressionError
from pinvsc.model import xacro_files
from pinvsc.model.xacro_eval import MAX_ITEMS, ExpressionRefused, evaluate

DATA = Path(__file__).parent / "data"
OMX = DATA / "open_manipulator_x" / "open_manipulator_description" / "urdf" / "open_manipulator_x" / \
    "open_manipulator_x.urdf.xacro"
UR = DATA / "ur_description" / "ur_description" / "urdf" / "ur.urdf.xacro"
NS = 'xmlns:xacro="http://www.ros.org/wiki/xacro"'
ARM = ('<link name="base"/><link name="l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" '
       'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="j1" type="revolute">'
       '<parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" '
       'velocity="1"/></joint><link name="tool"/><joint name="t" type="fixed"><parent link="l1"/>'
       '<child link="tool"/></joint>')

# (name, expression with MARK for the marker's path, live under xacro's own evaluator)
PAYLOADS = [
    ("subclasses", "[c for c in ().__class__.__bases__[0].__subclasses__() if c.__name__ == 'catch_warnings'][0]()"
                   "._module.sys.modules['os'].system('touch MARK')", False),
    ("subclasses_init", "().__class__.__bases__[0].__subclasses__()[0].__init__.__globals__['sys'].modules['os']"
                        ".system('touch MARK')", False),
    ("import", "__import__('os').system('touch MARK')", False),
    ("dunder_globals", "xacro.arg.__globals__['os'].system('touch MARK')", False),
    ("generator_frame", "[g := (g.gi_frame.f_back.f_back.f_globals['os'].system('touch MARK') for _ in [1]), "
                        "list(g)]", True),
    ("generator_attrs", "(x for x in [1]).gi_frame.f_back.f_globals['os'].system('touch MARK')", False),
    ("lambda_generator", "[g := (lambda: (yield g.gi_frame.f_back.f_back.f_globals['os'].system('touch MARK')))(), "
                         "list(g)]", True),
    ("lambda", "(lambda f: f('touch MARK'))(python.vars)", False),
    ("builtin_open", "open('MARK', 'w')", False),
    ("format_walk", "('%c0.__class__.__mro__%c' % (123, 125)).format(1)", False),  # {0.__class__...}, no brace
    ("type_vars", "python.vars(python.type(xacro))", False),
]
# $(eval ...) payloads go through a property (xacro's lexer ends $(eval at its first ')': no call can be
# written in it directly)
EVAL_PAYLOADS = [
    ("eval_open", "open('MARK', 'w')", True),
    ("eval_exec", "exec(\"import os; os.system('touch MARK')\", dict())", True),
    ("eval_import", "__import__('os').system('touch MARK')", False),
    # not live: := cannot store into $(eval)'s names; refused all the same
    ("eval_frame", "[g := (g.gi_frame.f_back.f_back.f_globals['os'].system('touch MARK') for _ in [1]), list(g)]",
     False),
]
PLACES = ("attribute", "property", "macro_default", "include", "yaml_degrees", "condition", "text")
WRAPS = ("{}", "1 + ({})", "[{}][0]", "({}) if True else 0", "str({})", "0 or ({})")


def _robot(body: str) -> str:
    return f'<robot name="x" {NS}>{body}{ARM}</robot>'


def _case(folder: Path, expr: str, place: str) -> tuple[Path, Path]:
    """The top file of a xacro tree with ``expr`` at ``place``, and the file ``expr`` is in."""
    folder.mkdir(parents=True, exist_ok=True)
    top = folder / "arm.urdf.xacro"
    attr = quoteattr("${" + expr + "}")
    if place == "eval":
        body = f'<xacro:property name="p" value={quoteattr(expr)}/><link name="$(eval ${{p}})"/>'
    elif place == "attribute":
        body = f"<link name={attr}/>"
    elif place == "property":
        body = f'<xacro:property name="p" value={attr}/><link name="${{p}}"/>'
    elif place == "macro_default":
        body = f'<xacro:macro name="m" params="v:={attr[1:-1]}"><link name="${{v}}"/></xacro:macro><xacro:m/>'
    elif place == "condition":
        body = f"<xacro:if value={attr}><link name=\"c\"/></xacro:if>"
    elif place == "text":
        body = f"<material name=\"m\"><color rgba=\"1 1 1 1\"/></material><!-- t -->" \
               f"<gazebo>{attr[1:-1].replace('<', '&lt;')}</gazebo>"
    elif place == "include":
        (folder / "inc.xacro").write_text(f'<robot {NS}><link name={attr}/></robot>')
        body = '<xacro:include filename="inc.xacro"/>'
    else:  # yaml_degrees: xacro evaluates a !degrees value of a YAML file as an expression
        (folder / "p.yaml").write_text(f"angle: !degrees {json.dumps(expr)}\n")
        body = '<xacro:property name="y" value="${xacro.load_yaml(\'p.yaml\')}"/><link name="l${y.angle}"/>'
    top.write_text(_robot(body))
    inside = {"include": folder / "inc.xacro", "yaml_degrees": folder / "p.yaml"}.get(place, top)
    return top, inside


def _check_refused(tmp: Path, expr: str, place: str) -> None:
    marker = tmp / "MARKER"
    expr = expr.replace("MARK", str(marker))
    top, inside = _case(tmp, expr, place)
    with pytest.raises(XacroExpressionError) as err:
        pinvsc.Robot.from_urdf(top, tool_frame="tool", drives="auto")
    assert not marker.exists(), f"{place}: the payload ran"
    e = err.value
    assert e.refused, f"{place}: {e}"
    assert Path(e.file).resolve() == inside.resolve(), (e.file, inside)
    assert e.expression == expr.strip()
    assert str(top.resolve()) in str(e) and repr(e.expression)[:40] in str(e) and e.reason in str(e)


@pytest.mark.parametrize("name, payload, live", PAYLOADS, ids=[p[0] for p in PAYLOADS])
def test_each_payload_is_refused_in_an_attribute(tmp_path, name, payload, live):
    _check_refused(tmp_path, payload, "attribute")


@pytest.mark.parametrize("name, payload, live", EVAL_PAYLOADS, ids=[p[0] for p in EVAL_PAYLOADS])
def test_each_eval_payload_is_refused(tmp_path, name, payload, live):
    _check_refused(tmp_path, payload, "eval")


def test_payloads_anywhere_in_a_file_never_run(tmp_path):
    """Fuzz: each payload, wrapped in an allowed expression, at each place a xacro file evaluates one."""
    counter = iter(range(10**6))

    @settings(max_examples=120, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(payload=st.sampled_from([p[1] for p in PAYLOADS]), place=st.sampled_from(PLACES),
           wrap=st.sampled_from(WRAPS))
    def run(payload, place, wrap):
        _check_refused(tmp_path / f"case{next(counter)}", wrap.format(payload), place)

    run()
    assert not list(tmp_path.rglob("MARKER"))


RAW = r"""
import json, os, sys, xacro
from xacro import substitution_args as subst
dirs, jobs = json.loads(sys.argv[1]), json.loads(sys.argv[2])
def find(pkg):
    for d in dirs:
        if os.path.isdir(os.path.join(d, pkg)):
            return os.path.realpath(os.path.join(d, pkg))
    return "PINVSC-PACKAGE-NOT-FOUND:" + pkg  # as pinvsc answers a package it does not find
subst._eval_find = subst._eval_dict["find"] = find
out = {}
for name, (path, args) in jobs.items():
    try:
        out[name] = xacro.process_file(path, mappings=args).toxml()
    except BaseException as exc:
        out[name] = "ERROR " + type(exc).__name__ + ": " + str(exc)[:200]
    xacro.substitution_args_context["arg"] = {}
print(json.dumps(out))
"""


def _raw_xacro(jobs: dict, dirs=()) -> dict:
    """What xacro's own evaluator makes of each ``name: (path, args)``, in a subprocess."""
    out = subprocess.run([sys.executable, "-c", RAW, json.dumps([str(d) for d in dirs]), json.dumps(jobs)],
                         capture_output=True, text=True, timeout=300, env=dict(os.environ, PYTHONWARNINGS="ignore"))
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_live_payloads_do_run_under_xacros_own_evaluator(tmp_path):
    """The control: without pinvsc's evaluator the LIVE payloads create their marker (they are real)."""
    jobs, markers = {}, {}
    for name, payload, live in PAYLOADS + EVAL_PAYLOADS:
        marker = tmp_path / name / "MARKER"
        top, _ = _case(tmp_path / name, payload.replace("MARK", str(marker)),
                       "eval" if name.startswith("eval_") else "attribute")
        jobs[name], markers[name] = (str(top.resolve()), {}), (marker, live)
    _raw_xacro(jobs)
    ran = {name for name, (marker, _) in markers.items() if marker.exists()}
    assert ran == {name for name, (_, live) in markers.items() if live}
    assert len(ran) >= 4


def test_vendor_files_expand_as_with_xacros_own_evaluator():
    """The committed UR (load_yaml, YAML entries, split, dict) and OpenManipulator: the same URDF, byte for byte."""
    jobs = {"ur10e": (str(UR.resolve()), {"name": "ur", "ur_type": "ur10e"}),
            "ur_prefixed": (str(UR.resolve()), {"name": "left", "ur_type": "ur10e", "tf_prefix": "l_",
                                                 "safety_limits": "true"}),
            "omx": (str(OMX.resolve()), {}), "omx_prefix": (str(OMX.resolve()), {"prefix": "a_"})}
    dirs = [DATA / "ur_description", DATA / "open_manipulator_x"]
    raw = _raw_xacro(jobs, dirs)
    for name, (path, args) in jobs.items():
        assert not raw[name].startswith("ERROR"), raw[name]
        assert xacro_files.expand(path, [str(d) for d in dirs], args).decode("utf-8") == raw[name], name


ALLOWED = (
    '<xacro:property name="r" value="0.5"/><xacro:property name="xyz" value="1 2.5 3"/>'
    '<xacro:property name="d" value="${dict(a=1, b=2.5)}"/><xacro:property name="names" value="${[\'p\', \'q\']}"/>'
    '<xacro:arg name="dof" default="7"/><xacro:arg name="flag" default="true"/>'
    '<link name="a_${r * 2}_${-pi / 2}_${radians(90)}_${math.cos(0)}_${d[\'b\']}_${names[1]}"/>'
    '<link name="b_${xyz.split(\' \')[1]}_${\'pkg\'.startswith(\'p\')}_${\'%s-%03d\' % (\'x\', 7)}"/>'
    '<link name="c_${r if r > 1 else -r}_${2 ** 10}_${7 // 2}_${7 % 3}_${not r}_${r and 3 or 4}_${1 &lt; r &lt;= 2}"/>'
    '<link name="d_$(eval 2 * pi)_$(eval dof == 7)_$(eval flag and dof &gt; 6)_$(eval dof + 1)"/>'
    '<link name="e_${xacro.arg(\'dof\')}_${len(names)}_${max(1, 2)}_${round(pi, 3)}_${python.abs(-2)}_${int(\'4\')}"/>'
    '<link name="f_${python.sum(python.range(4))}_${python.sorted([3, 1])}_${list(map(str, [1, 2]))}_${\'x\' in \'xyz\'}"/>'
    '<xacro:if value="${$(arg dof) == 7 and r &lt; 1}"><link name="g_seven"/></xacro:if>'
    '<xacro:unless value="$(arg flag)"><link name="h_not"/></xacro:unless>'
)


def test_allowed_expressions_give_what_xacro_gives(tmp_path):
    top = tmp_path / "ok.urdf.xacro"
    top.write_text(_robot(ALLOWED))
    raw = _raw_xacro({"ok": (str(top.resolve()), {"dof": "7"}), "ok6": (str(top.resolve()), {"dof": "6"})})
    for name, args in (("ok", {"dof": "7"}), ("ok6", {"dof": "6"})):
        assert not raw[name].startswith("ERROR"), raw[name]
        assert xacro_files.expand(top, [], args).decode("utf-8") == raw[name]
    assert 'name="g_seven"' in raw["ok"] and 'name="g_seven"' not in raw["ok6"]


@pytest.mark.parametrize("expr", ["9 ** 9 ** 9", "'x' * 10 ** 9", "1 << 10 ** 9", "list(python.range(10 ** 9))",
                                  "'%0999999999d' % 1", "('a' * 999999).replace('', 'b' * 999999)",
                                  "'-'.join(['a'] * 999999) * 2", "round(1.5, -10 ** 9)"])
def test_expressions_too_big_to_build_are_refused(tmp_path, expr):
    top, _ = _case(tmp_path, expr, "attribute")
    with pytest.raises(XacroExpressionError, match=r"refused \(not run\)") as err:
        xacro_files.expand(top)
    assert err.value.refused and err.value.expression == expr


def test_files_that_never_end_are_not_read(tmp_path):
    top = tmp_path / "dev.urdf.xacro"
    top.write_text(_robot('<xacro:include filename="/dev/zero"/>'))
    with pytest.raises(RobotFileError, match="'/dev/zero' is not a regular file"):
        xacro_files.expand(top)
    top.write_text(_robot('<xacro:property name="y" value="${xacro.load_yaml(\'/dev/zero\')}"/><link name="${y}"/>'))
    with pytest.raises(XacroExpressionError, match="is not a regular file") as err:
        xacro_files.expand(top)
    assert err.value.refused


def test_an_expression_that_fails_is_named_with_its_file(tmp_path):
    top, inside = _case(tmp_path, "1 / 0", "include")
    with pytest.raises(XacroExpressionError, match="ZeroDivisionError") as err:
        xacro_files.expand(top)
    assert not err.value.refused and err.value.expression == "1 / 0" and Path(err.value.file) == inside.resolve()
    import pickle

    back = pickle.loads(pickle.dumps(err.value))  # as a process pool sends it back
    assert (back.file, back.expression, back.refused, str(back)) == (err.value.file, "1 / 0", False, str(err.value))
    top.write_text(_robot('<link name="${no_such_property}"/>'))
    with pytest.raises(XacroExpressionError, match="name 'no_such_property' is not defined") as err:
        xacro_files.expand(top)
    assert not err.value.refused


# ---------------------------------------------------------------- the evaluator on its own

NAMES = {"a": 3, "b": -2.5, "c": 0, "s": "ab", "t": (1, 2)}
_atom = st.one_of(st.integers(-20, 20).map(str), st.sampled_from(["2.5", "0.1", "a", "b", "c", "True", "None",
                                                                  "s", "t", "'x'", "pi"]))


def _expressions():
    def extend(inner):
        binary = st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "//", "%", "**", "==", "<", ">=", "!=",
                                                   " and ", " or ", " in "]), inner)
        return st.one_of(binary.map(lambda x: f"({x[0]}{x[1]}{x[2]})"),
                         inner.map(lambda x: f"(-{x})"), inner.map(lambda x: f"(not {x})"),
                         st.tuples(inner, inner, inner).map(lambda x: f"({x[0]} if {x[1]} else {x[2]})"),
                         st.tuples(inner, inner).map(lambda x: f"[{x[0]}, {x[1]}][1]"))
    return st.recursive(_atom, extend, max_leaves=8)


def _python(expr):
    try:
        return "ok", eval(expr, {"__builtins__": {}}, {**NAMES, "pi": math.pi})  # noqa: S307 - generated arithmetic
    except Exception as exc:  # noqa: BLE001
        return "error", type(exc)


def _ours(expr):
    try:
        return "ok", evaluate(expr, {**NAMES, "pi": math.pi}.__getitem__, {})
    except ExpressionRefused:
        raise
    except Exception as exc:  # noqa: BLE001
        return "error", type(exc)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(expr=_expressions())
def test_arithmetic_has_pythons_semantics(expr):
    ours, python = _ours(expr), _python(expr)
    if python[0] == "ok" and isinstance(python[1], float) and math.isnan(python[1]):
        assert ours[0] == "ok" and math.isnan(ours[1])
    else:
        assert ours == python, expr


def test_what_is_refused_says_why():
    look = {"s": "text"}.__getitem__
    for expr, why in [("s.upper", "attribute .upper of a str"), ("s.format(1)", "attribute .format of a str"),
                      ("(lambda: 1)()", "a lambda"), ("[x for x in s]", "a comprehension"),
                      ("(x := 1)", "assignment"), ("s.__class__", "'__class__'"), ("__builtins__", "'__builtins__'"),
                      ("getattr(s, 'x')", "'getattr' is not allowed"), ("s.split(*[' '])", "unpacking"),
                      ("b'x'", "bytes"), ("[1] * (MAX + 1)".replace("MAX", str(MAX_ITEMS)), "repetition")]:
        with pytest.raises(ExpressionRefused, match=why.replace("(", r"\(").replace(".", r"\.")):
            evaluate(expr, look, {})
    assert evaluate("s.upper()", look, {}) == "TEXT"  # an allowed method, called
    assert evaluate("f'{s!r:>8}'", look, {}) == "  'text'"


def test_a_copy_of_the_ur_description_outside_its_folder_finds_its_package(tmp_path):
    """$(find ur_description) through --package-dir, the include of ur_macro.xacro, the YAML files."""
    copy = tmp_path / "ur_description"
    shutil.copytree(DATA / "ur_description" / "ur_description", copy)
    model_text = xacro_files.expand(copy / "urdf" / "ur.urdf.xacro", [str(tmp_path)],
                                    {"name": "ur", "ur_type": "ur10e"})
    assert model_text.count(b"<joint ") == 12 and b'name="wrist_3_joint"' in model_text


def test_a_xacro_without_what_pinvsc_replaces_is_refused(tmp_path, monkeypatch):
    import xacro

    top, _ = _case(tmp_path, "1 + 1", "attribute")
    monkeypatch.delattr(xacro, "safe_eval")
    with pytest.raises(RobotFileError, match=r"lacks xacro\.safe_eval.*pip install 'xacro>=2.0,<3'"):
        xacro_files.expand(top)
    monkeypatch.undo()
    assert b'name="2"' in xacro_files.expand(top)


def test_macros_that_double_each_level_are_stopped(tmp_path, monkeypatch):
    """A 'billion laughs' of macros (2**30 links) stops at MAX_ELEMENTS, as does a run past its deadline."""
    from pinvsc.model import xacro_run

    assert xacro_run.MAX_ELEMENTS >= 20 * 908  # the franka multi-arm file, the largest vendor file tried, expands 908
    monkeypatch.setattr(xacro_run, "MAX_ELEMENTS", 2000)  # the same stop, sooner
    levels = "".join(f'<xacro:macro name="m{i}"><xacro:m{i + 1}/><xacro:m{i + 1}/></xacro:macro>' for i in range(30))
    top = tmp_path / "laughs.urdf.xacro"
    top.write_text(_robot(levels + '<xacro:macro name="m30"><link name="x"/></xacro:macro><xacro:m0/>'))
    with pytest.raises(RobotFileError, match="more than 2000 elements"):
        xacro_files.expand(top)
    monkeypatch.setattr(xacro_run, "MAX_SECONDS", -1.0)  # every run is past its deadline at its first element
    ok, _ = _case(tmp_path / "ok", "1 + 1", "attribute")
    with pytest.raises(RobotFileError, match=r"its expansion took more than -1 s"):
        xacro_files.expand(ok)


def test_values_that_are_small_to_build_and_huge_to_print_are_refused(tmp_path):
    """[p, p, p, p] ten levels deep is 10 lists and 4**10 items when xacro writes it; sum(..., []) is quadratic."""
    chain = '<xacro:property name="p0" value="${[1, 2]}"/>' + "".join(
        f'<xacro:property name="p{i + 1}" value="${{[p{i}, p{i}, p{i}, p{i}]}}"/>' for i in range(12))
    top = tmp_path / "wide.urdf.xacro"
    top.write_text(_robot(chain + '<link name="${python.len(p12)}"/>'))
    with pytest.raises(XacroExpressionError, match="more than 1000000 items") as err:
        xacro_files.expand(top)
    assert err.value.refused
    top.write_text(_robot('<link name="${python.sum([[1] * 999] * 999, [])}"/>'))
    with pytest.raises(XacroExpressionError, match=r"sum\(\) of lists"):
        xacro_files.expand(top)
    top.write_text(_robot(chain.replace("range(12)", "") + '<link name="l${python.len(p9)}"/>'))  # 4**9 * 2: fine
    assert b'name="l4"' in xacro_files.expand(top)
