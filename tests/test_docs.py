"""The Python examples in README.md and docs/*.md are valid code against today's API.

Each ```python block must parse, and every call of a public name
(``pinvsc.NAME(...)``, or ``NAME(...)`` after ``from pinvsc[.x] import NAME``)
must bind to that function's (or class's) signature: a keyword a function no
longer takes, or a name that no longer exists, fails here. Running the whole
README tour takes minutes (searches, Monte Carlo); docs/extending.md's
examples are run in full by tests/test_extending.py.
"""

import ast
import importlib
import inspect
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"```python\n(.*?)```", re.S)


def _blocks():
    for doc in DOCS:
        for i, m in enumerate(BLOCK.finditer(doc.read_text(encoding="utf-8"))):
            yield pytest.param(doc, m.group(1), id=f"{doc.name}#{i}")


def _imported(tree) -> dict:
    """Names bound by ``from pinvsc... import`` in a block, resolved to objects."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("pinvsc"):
            module = importlib.import_module(node.module)
            for alias in node.names:
                assert hasattr(module, alias.name), f"{node.module} has no {alias.name}"
                out[alias.asname or alias.name] = getattr(module, alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("pinvsc"):
                    importlib.import_module(alias.name)
    return out


def _target(func, names):
    import pinvsc

    if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name) and func.value.id == "pinvsc":
        assert hasattr(pinvsc, func.attr), f"pinvsc has no {func.attr}"
        return getattr(pinvsc, func.attr)
    if isinstance(func, ast.Name) and func.id in names:
        return names[func.id]
    return None


@pytest.mark.parametrize("doc,code", list(_blocks()))
def test_doc_example_calls_bind(doc, code):
    tree = ast.parse(code, filename=str(doc))
    names = _imported(tree)
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        obj = _target(node.func, names)
        if obj is None or not callable(obj) or any(isinstance(a, ast.Starred) for a in node.args) \
                or any(k.arg is None for k in node.keywords):
            continue
        try:
            sig = inspect.signature(obj)
        except (TypeError, ValueError):
            continue
        args = [None] * len(node.args)
        kwargs = {k.arg: None for k in node.keywords}
        try:
            sig.bind(*args, **kwargs)
        except TypeError as exc:
            pytest.fail(f"{doc.name}, line {node.lineno} of its block: {ast.unparse(node.func)}(...): {exc}")


def test_there_are_examples():
    assert len(list(_blocks())) >= 5
