"""One run of the PyPI ``xacro`` package, with pinvsc's evaluator and package lookup in place of its own.

xacro keeps its state in module globals, and so do the places this module
changes for the length of one run (under :data:`pinvsc.model.xacro_files`'
lock): ``xacro.safe_eval`` (``${...}``, and YAML's ``!degrees`` values) and
``substitution_args._eval`` (``$(eval ...)``) are :func:`pinvsc.model.xacro_eval.evaluate`;
``$(find PKG)`` is answered from the package folders; ``xacro.parse`` and
``load_yaml`` read only regular files of at most :data:`MAX_FILE_BYTES`
(``/dev/zero`` would never end); ``handle_macro_call``, which xacro calls on
every element, counts them: a run stops past :data:`MAX_ELEMENTS` elements or
:data:`MAX_SECONDS`. What each expression did goes to a
:class:`Trace`, so that an error names the file and the expression even
where xacro's own message does not.
"""

from __future__ import annotations

import builtins
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from pinvsc.model.xacro_eval import (BUILTINS, XACRO_FUNCTIONS, ExpressionRefused, allowed_functions, evaluate,
                                     math_names)

MAX_FILE_BYTES = 64 * 2**20  # the largest file a xacro run reads (include, YAML)
MAX_ELEMENTS = 20_000  # elements one run may expand (the vendor arms: 200-900): macros that double stop here
MAX_SECONDS = 120.0  # the longest one run may take (the vendor arms: < 0.3 s), a net under the limits above
NOT_FOUND = "PINVSC-PACKAGE-NOT-FOUND:"  # what $(find PKG) gives for a package not found
EVAL_BUILTINS = ("str", "int", "float", "bool", "abs", "min", "max", "round", "len")  # $(eval)'s few builtins
EVAL_FUNCTIONS = ("arg", "dirname", "env", "optenv", "find")  # $(eval)'s own
# what this module replaces or reads in xacro (2.x): without one of them, no expansion at all
XACRO_NEEDS = ("safe_eval", "parse", "process_file", "handle_macro_call", "_global_symbols", "NameSpace", "YamlDictWrapper",
               "filestack", "abs_filename_spec", "XacroException", "root_dir", "all_includes",
               "substitution_args_context")
SUBST_NEEDS = ("_eval", "_eval_find", "_eval_dict", "convert_value", "_eval_arg", "_eval_dirname", "resolve_args")


@dataclass
class Trace:
    """What one run met: packages not found, expressions refused, expressions that failed.

    Attributes:
        missing: the names of the packages ``$(find)`` did not find.
        refused: ``(file, expression, reason)`` of each expression not evaluated.
        failed: ``(file, expression, exception)`` of each evaluation that raised.
    """

    missing: list[str] = field(default_factory=list)
    refused: list[tuple[str | None, str, str]] = field(default_factory=list)
    failed: list[tuple[str | None, str, BaseException]] = field(default_factory=list)
    stopped: str | None = None  # why the run was stopped (too many elements, too long), else None
    elements: int = 0
    deadline: float = field(default_factory=lambda: time.monotonic() + MAX_SECONDS)

    def spend(self, xacro) -> None:
        """One element or expression more: stop the run past MAX_ELEMENTS or its deadline."""
        self.elements += 1
        if self.elements > MAX_ELEMENTS:
            self.stopped = (f"it expands to more than {MAX_ELEMENTS} elements (macros that call each other "
                            "more than once a level?)")
        elif time.monotonic() > self.deadline:
            self.stopped = f"its expansion took more than {MAX_SECONDS:g} s"
        if self.stopped:
            raise xacro.XacroException(f"stopped: {self.stopped}")


def run_xacro(path: Path, find, args: dict[str, str], trace: Trace) -> tuple[bytes, list[str]]:
    """xacro's document of ``path`` (UTF-8) and the files it read; ``find(pkg)`` answers ``$(find pkg)``."""
    import xacro
    from xacro import substitution_args as subst

    _check_version(xacro, subst)
    saved = (xacro.safe_eval, xacro.parse, subst._eval, subst._eval_find, subst._eval_dict.get("find"),
             xacro.handle_macro_call)
    functions = allowed_functions(xacro._global_symbols, {"": BUILTINS + math_names() + XACRO_FUNCTIONS,
                                                          "python": BUILTINS, "math": math_names(),
                                                          "xacro": XACRO_FUNCTIONS})
    for name in ("load_yaml",):  # the namespaced one and the deprecated top-level one
        for f in (xacro._global_symbols["xacro"][name], xacro._global_symbols.get(name)):
            if f is not None:
                functions[id(f)] = _regular_files_only(f, xacro)
    namespaces = (xacro.NameSpace, xacro.YamlDictWrapper)
    xacro.safe_eval = _symbols_hook(xacro, functions, namespaces, trace)
    xacro.parse = _parse_hook(xacro, saved[1])
    subst._eval = _eval_hook(xacro, subst, trace)
    subst._eval_find = subst._eval_dict["find"] = find
    xacro.handle_macro_call = _counted(xacro, saved[5], trace)
    xacro.all_includes = []
    try:
        doc = xacro.process_file(str(path), mappings=dict(args))
        return doc.toxml().encode("utf-8"), [str(path)] + [str(f) for f in xacro.all_includes]
    finally:
        (xacro.safe_eval, xacro.parse, subst._eval, subst._eval_find, subst._eval_dict["find"],
         xacro.handle_macro_call) = saved
        xacro.substitution_args_context["arg"] = {}


def _check_version(xacro, subst) -> None:
    """Refuse a xacro whose internals differ from those replaced here: its own eval would run."""
    from importlib import metadata

    lacking = [f"xacro.{n}" for n in XACRO_NEEDS if not hasattr(xacro, n)]
    lacking += [f"xacro.substitution_args.{n}" for n in SUBST_NEEDS if not hasattr(subst, n)]
    if lacking:
        from pinvsc.errors import RobotFileError

        try:
            version = metadata.version("xacro")
        except metadata.PackageNotFoundError:
            version = "unknown"
        raise RobotFileError(f"the installed xacro ({version}) lacks {', '.join(lacking)}, which pinvsc replaces "
                             "to evaluate xacro expressions without running code; install the xacro pinvsc "
                             "was tested with: pip install 'xacro>=2.0,<3'")


def _where(xacro) -> str | None:
    stack = getattr(xacro, "filestack", None) or [None]
    return None if stack[-1] is None else str(stack[-1])


def _counted(xacro, handle_macro_call, trace: Trace):
    """``xacro.handle_macro_call``, which xacro calls on every element it expands, with the run's budget."""

    def counted(node, macros, symbols):
        trace.spend(xacro)
        return handle_macro_call(node, macros, symbols)

    return counted


def _traced(xacro, trace: Trace, expr: str, evaluate_it):
    trace.spend(xacro)
    where = _where(xacro)
    try:
        return evaluate_it()
    except ExpressionRefused as exc:
        trace.refused.append((where, expr.strip(), exc.reason))
        raise
    except Exception as exc:
        trace.failed.append((where, expr.strip(), exc))
        raise


def _symbols_hook(xacro, functions, namespaces, trace: Trace):
    """``xacro.safe_eval(expr, globals, locals)``: a ``${...}`` over xacro's symbol table."""

    def safe_eval(expr, globals, locals=None):
        def lookup(name):
            if locals is not None:
                try:
                    return locals[name]
                except KeyError:
                    pass
            return globals[name]

        return _traced(xacro, trace, expr, lambda: evaluate(expr, lookup, functions, namespaces))

    return safe_eval


def _eval_hook(xacro, subst, trace: Trace):
    """``substitution_args._eval(s, context)``: a ``$(eval ...)`` over the substitution arguments."""

    def eval_(s, context):
        args = context.setdefault("arg", {})
        named = {k: v for k, v in subst._eval_dict.items() if not k.startswith("_")}
        named["arg"] = lambda name: subst.convert_value(subst._eval_arg(name, args=args), "auto")
        named["dirname"] = lambda: subst._eval_dirname(context["filename"])
        plain = {k: getattr(builtins, k) for k in EVAL_BUILTINS}
        functions = {id(f): f for k, f in {**plain, **named}.items()
                     if callable(f) and k in EVAL_FUNCTIONS + EVAL_BUILTINS + math_names()}

        def lookup(name):
            if name in named:
                return named[name]
            if name in args:
                return subst.convert_value(args[name], "auto")
            return plain[name]

        return str(_traced(xacro, trace, s, lambda: evaluate(s, lookup, functions, methods=False)))

    return eval_


def _check_regular(path: str, what: str) -> None:
    try:
        st = os.stat(path)
    except OSError:
        return  # xacro says the file is missing, in its own words
    import stat

    if not stat.S_ISREG(st.st_mode):
        raise ExpressionRefused(f"{what} {path!r} is not a regular file (a device, a pipe or a folder)")
    if st.st_size > MAX_FILE_BYTES:
        raise ExpressionRefused(f"{what} {path!r} has {st.st_size} bytes, more than {MAX_FILE_BYTES}")


def _parse_hook(xacro, parse):
    def parse_(inp, filename=None):
        if inp is None and filename is not None:
            try:
                _check_regular(os.path.join(xacro.root_dir, filename), "the file")
            except ExpressionRefused as exc:
                raise xacro.XacroException(exc.reason) from None
        return parse(inp, filename)

    return parse_


def _regular_files_only(load_yaml, xacro):
    def checked(filename):
        if isinstance(filename, str):
            _check_regular(os.path.join(xacro.root_dir, xacro.abs_filename_spec(filename)), "load_yaml:")
        return load_yaml(filename)

    return checked
