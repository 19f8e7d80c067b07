"""Every third-party module pinvsc imports is declared in pyproject.toml, directly, with the version range
the code needs (docs/dependencies.md).

The imports are read with ``ast`` from every ``pinvsc/**/*.py``, at a module's top and inside functions.
An import name is mapped to its distribution by the installed distributions' own file lists (what
``importlib.metadata`` knows, cmeel's ``cmeel.prefix/.../site-packages`` included: ``pinocchio`` is
``pin``), with :data:`KNOWN` for a name not installed here. A distribution only an extra declares must be
imported lazily (inside a function), so that a plain ``pip install pinvsc`` imports.
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from collections import defaultdict
from functools import lru_cache
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
KNOWN = {"pinocchio": "pin", "example_robot_data": "example-robot-data-loaders", "yaml": "pyyaml",
         "collada": "pycollada", "umsgpack": "u-msgpack-python", "distributed": "distributed"}
# What the code needs of a distribution, beyond existing: (distribution, lowest version, why, the code that
# needs it: a regular expression that must match some pinvsc source, so that a need the code dropped is seen)
NEEDS = [
    ("numpy", "2.0", "np.trapezoid (added in NumPy 2.0)", r"np\.trapezoid\("),
    ("numba", "0.60", "NumPy 2 support (numba 0.60), which np.trapezoid's NumPy needs", r"from numba import|import numba"),
    ("scipy", "1.13", "NumPy 2 support (SciPy 1.13); differential_evolution(vectorized=) since 1.9",
     r"vectorized=True"),
    ("pin", "3.0", "Frame.parentFrame (Pinocchio 3)", r"\.parentFrame\b"),
    ("u-msgpack-python", "2.4.1", "umsgpack.Ext, as meshcat 0.3 requires it", r"umsgpack\.Ext\("),
    ("trimesh", "4.0", "trimesh.load(..., force='scene')", r'force="scene"'),
]


def _imports() -> dict[str, dict[str, bool]]:
    """``top-level module -> {file: imported lazily (in a function) only}`` of every absolute import."""
    out: dict[str, dict[str, bool]] = defaultdict(dict)
    for path in sorted((ROOT / "pinvsc").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        top_level = {id(n) for n in tree.body} | {id(n) for s in tree.body if isinstance(s, (ast.If, ast.Try))
                                                    for n in ast.walk(s)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top in sys.stdlib_module_names or top in ("pinvsc", "__future__"):
                    continue
                rel = str(path.relative_to(ROOT))
                out[top][rel] = out[top].get(rel, True) and id(node) not in top_level
    return out


@lru_cache
def _providers() -> dict[str, set[str]]:
    """``import name -> distributions`` from every installed distribution's file list."""
    found: dict[str, set[str]] = defaultdict(set)
    for name, dists in metadata.packages_distributions().items():
        found[name].update(canonicalize_name(d) for d in dists)
    for dist in metadata.distributions():
        for f in dist.files or []:
            m = re.search(r"site-packages/([A-Za-z_][A-Za-z0-9_]*)(?:/__init__\.py|\.py)$", str(f))
            if m:
                found[m.group(1)].add(canonicalize_name(dist.metadata["Name"]))
    return found


def _declared() -> dict[str, tuple[Requirement, str]]:
    """``distribution -> (requirement, where)``: ``"dependencies"`` or the extra's name."""
    out = {}
    for where, reqs in [("dependencies", PYPROJECT["dependencies"]), *PYPROJECT["optional-dependencies"].items()]:
        for text in reqs:
            req = Requirement(text)
            out.setdefault(canonicalize_name(req.name), (req, where))
    return out


def _distribution(module: str) -> str:
    known = KNOWN.get(module)
    provided = _providers().get(module, set())
    if known is not None:
        assert not provided or canonicalize_name(known) in provided, (module, known, provided)
        return canonicalize_name(known)
    assert len(provided) == 1, f"{module}: no single installed distribution provides it ({provided}); add it to KNOWN"
    return next(iter(provided))


IMPORTS = _imports()


def test_the_walk_sees_imports_at_the_top_and_in_functions():
    assert {"numpy", "pinocchio", "numba", "scipy", "meshcat", "distributed"} <= set(IMPORTS)
    assert IMPORTS["distributed"]["pinvsc/tuning/parallel.py"] is True  # inside a function only
    assert IMPORTS["numpy"]["pinvsc/sim/integrals.py"] is False  # at the module's top


@pytest.mark.parametrize("module", sorted(IMPORTS))
def test_each_import_is_declared_directly(module):
    dist = _distribution(module)
    declared = _declared()
    assert dist in declared, (f"pinvsc imports {module!r} ({', '.join(IMPORTS[module])}) but pyproject.toml does "
                              f"not declare {dist!r}")
    req, where = declared[dist]
    if where != "dependencies":  # an extra's: never needed by `import pinvsc` or a plain install's commands
        eager = [f for f, lazy in IMPORTS[module].items() if not lazy]
        assert not eager, f"{module!r} comes only with the [{where}] extra but {eager} import it at the top"
    assert req.specifier, f"{dist!r} is declared without a version range"
    installed = metadata.version(dist)
    assert req.specifier.contains(installed, prereleases=True), (dist, str(req.specifier), installed)


@pytest.mark.parametrize("dist, lowest, why, used", NEEDS, ids=[n[0] for n in NEEDS])
def test_the_declared_range_is_what_the_code_needs(dist, lowest, why, used):
    source = "\n".join(p.read_text(encoding="utf-8") for p in (ROOT / "pinvsc").rglob("*.py"))
    assert re.search(used, source), f"the code no longer uses what needed {dist} {lowest} ({why}): drop the need"
    req, _ = _declared()[canonicalize_name(dist)]
    floors = [Version(s.version) for s in req.specifier if s.operator in (">=", "==", "~=", ">")]
    assert floors and min(floors) >= Version(lowest), f"{dist}: the code needs >= {lowest} ({why}); declared {req}"
