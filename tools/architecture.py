"""Measure the package's shape: import cycles, private cross-module names, sizes.

Run ``python tools/architecture.py`` for a report; ``tests/test_architecture.py``
asserts the same figures.  Imports are followed both at a module's top and
inside functions (only ``if TYPE_CHECKING:`` blocks are skipped: they never
run).  The command line's lazy imports of command modules from the parser
module are the one allowed exception (a fast ``--help``), listed in
``LAZY_ALLOWED``.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "pinvsc"
PACKAGE = "pinvsc"
#: (importer, imported) edges allowed although they close a cycle: none.
LAZY_ALLOWED: set[tuple[str, str]] = set()


@dataclass
class Module:
    name: str
    path: Path
    is_package: bool
    lines: int
    imports: dict[str, list[tuple[int, bool]]] = field(default_factory=dict)  # target -> [(line, in_function)]
    private_uses: list[tuple[int, str, str]] = field(default_factory=list)  # (line, module, name)
    functions: list[tuple[str, int, int]] = field(default_factory=list)  # (qualname, line, code lines)
    signatures: dict[str, int] = field(default_factory=dict)  # function name -> parameter count


def module_name(path: Path) -> tuple[str, bool]:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _code_lines(node: ast.AST, source_lines: list[str]) -> int:
    """Lines of a function that hold code: docstring, comments and blank lines excluded."""
    body = node.body
    doc = set()
    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant) \
            and isinstance(body[0].value.value, str):
        doc = set(range(body[0].lineno, body[0].end_lineno + 1))
    start = min([node.lineno] + [d.lineno for d in getattr(node, "decorator_list", [])])
    count = 0
    for i in range(start, node.end_lineno + 1):
        if i in doc:
            continue
        text = source_lines[i - 1].strip()
        if text and not text.startswith("#"):
            count += 1
    return count


def scan() -> dict[str, Module]:
    modules: dict[str, Module] = {}
    for path in sorted(ROOT.rglob("*.py")):
        name, is_pkg = module_name(path)
        source = path.read_text()
        modules[name] = Module(name, path, is_pkg, source.count("\n") + (not source.endswith("\n")))
    for mod in modules.values():
        source = mod.path.read_text()
        tree = ast.parse(source)
        lines = source.splitlines()
        base = mod.name if mod.is_package else mod.name.rpartition(".")[0]

        def resolve(level: int, target: str | None) -> str:
            if level == 0:
                return target or ""
            parts = base.split(".")
            if level > 1:
                parts = parts[: len(parts) - (level - 1)]
            return ".".join(parts + ([target] if target else []))

        def add(target: str, line: int, in_fn: bool):
            # the deepest known module that the dotted target names
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != mod.name:
                mod.imports.setdefault(target, []).append((line, in_fn))

        def visit(node, in_fn: bool, qual: str):
            for child in ast.iter_child_nodes(node):
                if isinstance(child, ast.If) and _is_type_checking(child):
                    for sub in child.orelse:
                        visit_one(sub, in_fn, qual)
                    continue
                visit_one(child, in_fn, qual)

        def visit_one(child, in_fn, qual):
            if isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name.startswith(PACKAGE):
                        add(alias.name, child.lineno, in_fn)
            elif isinstance(child, ast.ImportFrom):
                target = resolve(child.level, child.module)
                if target.startswith(PACKAGE):
                    for alias in child.names:
                        full = f"{target}.{alias.name}"
                        if full in modules:
                            add(full, child.lineno, in_fn)
                        else:
                            add(target, child.lineno, in_fn)
                            if alias.name.startswith("_") and not alias.name.startswith("__"):
                                mod.private_uses.append((child.lineno, target, alias.name))
                visit(child, in_fn, qual)
            elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                q = f"{qual}.{child.name}" if qual else child.name
                mod.functions.append((q, child.lineno, _code_lines(child, lines)))
                if not qual:
                    a = child.args
                    mod.signatures[child.name] = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + \
                        bool(a.vararg) + bool(a.kwarg)
                visit(child, True, q)
            elif isinstance(child, ast.ClassDef):
                visit(child, in_fn, f"{qual}.{child.name}" if qual else child.name)
            else:
                visit(child, in_fn, qual)

        visit(tree, False, "")
    return modules


def _is_ancestor_package(importer: str, target: str, modules) -> bool:
    """A module importing its own package's __init__ (``from . import x``) is not an edge."""
    return modules[target].is_package and importer.startswith(target + ".")


def graph(modules: dict[str, Module]) -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {m: set() for m in modules}
    for mod in modules.values():
        for target in mod.imports:
            if (mod.name, target) in LAZY_ALLOWED or _is_ancestor_package(mod.name, target, modules):
                continue
            edges[mod.name].add(target)
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]
    sys.setrecursionlimit(10000)

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            strong(v)
    return out


def private_imports(modules: dict[str, Module]) -> list[str]:
    return [f"{m.name}:{line} uses {target}.{name}" for m in modules.values()
            for line, target, name in m.private_uses]


def long_functions(modules, limit=60) -> list[str]:
    return [f"{m.name}.{q} ({n} code lines, line {line})" for m in modules.values()
            for q, line, n in m.functions if n > limit]


def long_modules(modules, limit=400) -> list[str]:
    return [f"{m.name} ({m.lines} lines)" for m in modules.values() if m.lines > limit]


def shadowing_modules(modules) -> list[str]:
    """Modules that define a top-level function or class of their own (last) name."""
    out = []
    for m in modules.values():
        last = m.name.rpartition(".")[2]
        tree = ast.parse(m.path.read_text())
        names = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
        if last in names:
            out.append(m.name)
    return out


def main() -> int:
    modules = scan()
    edges = graph(modules)
    report = {
        "modules": len(modules),
        "lines": sum(m.lines for m in modules.values()),
        "cycles": cycles(edges),
        "private cross-module imports": private_imports(modules),
        "functions over 60 code lines": long_functions(modules),
        "modules over 400 lines": long_modules(modules),
        "modules named like their function": shadowing_modules(modules),
    }
    for key, value in report.items():
        if isinstance(value, list):
            print(f"{key}: {len(value)}")
            for item in value:
                print(f"  {item}")
        else:
            print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
