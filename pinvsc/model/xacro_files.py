"""xacro descriptions, expanded in memory, and where ROS packages are found.

A xacro file is code: its ``${...}`` and ``$(eval ...)`` are Python
expressions, which the PyPI ``xacro`` package evaluates with ``eval``.
pinvsc expands a file only when it is xacro by name (``.xacro``,
``arm.urdf.xacro``) or when asked (``xacro=True``; scenario ``[arm] xacro =
true``; ``init --xacro``): a ``.urdf`` whose root merely declares the xacro
namespace is read as the URDF it says it is. :func:`expand` runs xacro with
``name:=value`` arguments and pinvsc's own evaluator
(:mod:`pinvsc.model.xacro_eval`: arithmetic, comparisons, names,
substitutions, a few functions; an expression that would reach anything
else is a :class:`~pinvsc.errors.XacroExpressionError` and never runs),
through :func:`pinvsc.model.xacro_run.run_xacro`. ``$(find PKG)``, which
xacro answers through ROS's package index, is answered here instead with
the folder ``DIR/PKG`` of the first package folder DIR that has it (the
given ``package_dirs``, then each parent folder of the file, as
``package://`` meshes are found by :func:`pinvsc.model.packages.resolve_mesh`).

A package that is not found is not an error by itself (a ``$(find)`` in a
Gazebo plugin's text is harmless): it is replaced by a marker, and named,
with the folder that should have been given, when the expansion fails or a
mesh under it is missing. A substitution argument without a value is a
:class:`~pinvsc.errors.XacroArgumentMissing` naming it, the file's declared
arguments and their defaults (:mod:`pinvsc.model.xacro_args`). Every failure is a
:class:`~pinvsc.errors.RobotFileError` with xacro's own message.
"""

from __future__ import annotations

import contextlib
import io
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path

from pinvsc.errors import PackageNotFound, RobotFileError, XacroExpressionError
from pinvsc.model.xacro_run import NOT_FOUND, Trace, run_xacro

XACRO_SUFFIX = ".xacro"
_LOCK = threading.Lock()  # xacro keeps its state in module globals
_CACHE: dict[tuple, tuple[list[tuple[str, float]], bytes]] = {}
_LAST: dict[str, tuple[list[str], dict[str, str]]] = {}  # path -> the options it was last expanded with


def is_xacro(path: str | Path, xacro: bool | None = None) -> bool:
    """Whether ``path`` is expanded as xacro: ``xacro`` if given, else whether its name ends in ``.xacro``.

    The file's content is not looked at: a file is code to run only when its
    name (or the caller) says so.
    """
    if xacro is not None:
        return bool(xacro)
    return Path(path).name.endswith(XACRO_SUFFIX)


def search_dirs(path: str | Path, package_dirs: Sequence[str]) -> list[str]:
    """Where ``package://`` and ``$(find)`` look: ``package_dirs``, then the file's parent folders."""
    return [str(d) for d in package_dirs] + [str(p) for p in Path(path).resolve().parents]


def find_package(name: str, dirs: Sequence[str]) -> Path | None:
    """``DIR/name`` for the first DIR in ``dirs`` that has it as a folder."""
    if not name or "/" in name or name in (".", ".."):
        return None
    for d in dirs:
        if (Path(d) / name).is_dir():
            return Path(d) / name
    return None


def package_hint(name: str, dirs: Sequence[str]) -> str | None:
    """The folder to give instead, when a given one is one level off: inside the package, or above its parent."""
    for d in dirs:
        d = Path(d).resolve()
        for up in (d, *d.parents):
            if up.name == name:
                return str(up.parent)
        try:
            below = sorted(p.parent for p in d.glob(f"*/{name}") if p.is_dir())
        except (OSError, ValueError):
            below = []
        if below:
            return str(below[0])
    return None


def package_error(name: str, given: Sequence[str], searched: Sequence[str], what: str) -> PackageNotFound:
    """The error for package ``name`` not found, naming the folder to give when one is one level off."""
    hint = package_hint(name, given)
    if hint is not None:
        advice = f"give the folder that contains {name}/, i.e. {hint!r}"
    else:
        advice = (f"give the folder that contains {name}/ with package_dirs=[...] (scenario: package_dirs, "
                  "CLI: --package-dir)")
    return PackageNotFound(f"{what}: package {name!r} not found in the folders searched {list(searched)}: "
                           f"{advice}")


def _hand_expansion(path: Path, args: Mapping[str, str]) -> str:
    from pinvsc.model.xacro_args import urdf_name

    given = "".join(f" {k}:={v}" for k, v in args.items())
    out = path.parent / urdf_name(path)
    return (f"expand it by hand with `xacro {path}{given} > {out}` (ROS's xacro, in a sourced ROS workspace for "
            "$(find PKG); it runs the file's Python expressions, which pinvsc does not: only for a file you "
            "trust) and load the .urdf")


def _finder(dirs: list[str], trace: Trace):
    def find(pkg):
        found = find_package(str(pkg), dirs)
        if found is None:
            trace.missing.append(str(pkg))
            return NOT_FOUND + str(pkg)
        return str(found.resolve())

    return find


def _mtimes(files) -> list[tuple[str, float]]:
    out = []
    for f in files:
        try:
            out.append((f, Path(f).stat().st_mtime))
        except OSError:
            out.append((f, -1.0))
    return out


def xacro_arguments(args: Mapping[str, object] | None, where: str = "xacro_args") -> dict[str, str]:
    """``args`` checked: names (text, no ``:=``) to text values; numbers and booleans are written as text."""
    if args is None:
        return {}
    if not isinstance(args, Mapping):
        raise RobotFileError(f"{where} must be a mapping name -> value, got {type(args).__name__}")
    out = {}
    for k, v in args.items():
        if not isinstance(k, str) or not k or ":=" in k or not isinstance(v, (str, int, float, bool)):
            raise RobotFileError(f"{where}: {k!r} = {v!r}: names are text, values text or numbers")
        out[k] = ("true" if v else "false") if isinstance(v, bool) else str(v)
    return out


def expand(path: str | Path, package_dirs: Sequence[str] | None = None,
           args: Mapping[str, object] | None = None) -> bytes:
    """The URDF (UTF-8 bytes) that xacro makes of ``path`` with ``args`` (``name:=value``).

    ``package_dirs=None`` and ``args=None`` reuse the options the same file
    was last expanded with in this process (so that readers of
    ``arm.urdf_path`` see the arm that was loaded), else none.
    """
    path = Path(path).resolve()
    if package_dirs is None and args is None:
        package_dirs, args = _LAST.get(str(path), ([], {}))
    given = [str(d) for d in (package_dirs or [])]
    args = xacro_arguments(args)
    dirs = search_dirs(path, given)
    key = (str(path), tuple(dirs), tuple(sorted(args.items())))
    with _LOCK:
        cached = _CACHE.get(key)
        if cached is not None and _mtimes(f for f, _ in cached[0]) == cached[0]:
            _LAST[str(path)] = (given, args)
            return cached[1]
        text, files = _expand_now(path, given, dirs, args)
        _CACHE[key] = (_mtimes(files), text)
        _LAST[str(path)] = (given, args)
    return text


def _expand_now(path: Path, given: list[str], dirs: list[str], args: dict[str, str]):
    from pinvsc.model.xacro_args import declared_arguments, missing_argument, root_arguments

    try:
        import xacro  # noqa: F401
    except ImportError as exc:
        raise RobotFileError(f"{str(path)!r} is a xacro file and the xacro package is not installed: "
                             f"pip install xacro, or {_hand_expansion(path, args)}") from exc
    declared = declared_arguments(path, lambda pkg: find_package(pkg, dirs), args)
    for name in root_arguments(path):  # read before any <xacro:arg>: a default cannot help
        if name not in args:
            raise missing_argument(path, name, args, declared, given, not is_xacro(path), on_root=True)
    trace = Trace()
    said = io.StringIO()
    try:
        with contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
            text, files = run_xacro(path, _finder(dirs, trace), args, trace)
    except RecursionError as exc:
        raise RobotFileError(f"xacro file {str(path)!r} could not be expanded: macros or includes nest "
                             f"too deep (a macro that calls itself?); {_hand_expansion(path, args)}") from exc
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - xacro raises many kinds; all are the file's fault
        raise _failure(path, given, dirs, args, trace, exc, said.getvalue(), declared) from exc
    if trace.refused:  # refused where xacro went on without the value: nothing ran, and the URDF is not that file's
        raise _refusal(path, args, *trace.refused[0])
    return text, files


def _causes(exc: BaseException) -> list[BaseException]:
    """``exc`` and what it wraps (xacro's ``.exc``, ``__cause__``, ``__context__``), nearest first."""
    out, todo = [], [exc]
    while todo and len(out) < 100:
        e = todo.pop(0)
        if e is None or any(e is o for o in out):
            continue
        out.append(e)
        todo += [getattr(e, "exc", None), e.__cause__, e.__context__]
    return out


def _shown(expression: str) -> str:
    return repr(expression if len(expression) <= 300 else expression[:300] + "...")


def _refusal(path: Path, args, file, expression, reason) -> XacroExpressionError:
    where = "" if file is None or Path(file).resolve() == path else f" (in {file!r})"
    return XacroExpressionError(
        f"xacro file {str(path)!r}: the expression {_shown(expression)}{where} was refused (not run): "
        f"{reason}. A xacro file is code; pinvsc evaluates only literals, names, arithmetic, comparisons, "
        "substitutions and a few functions (docs/bring-your-own-arm.md, 'A xacro file is code'); if you "
        f"trust the file, {_hand_expansion(path, args)}", file if file is not None else str(path),
        expression, reason, True)


def _failure(path, given, dirs, args, trace: Trace, exc, said, declared) -> RobotFileError:
    from xacro.substitution_args import ArgException

    from pinvsc.model.xacro_args import arguments_note, missing_argument

    if trace.refused:
        return _refusal(path, args, *trace.refused[0])
    if trace.stopped:
        return RobotFileError(f"xacro file {str(path)!r} was not expanded: {trace.stopped}", file=str(path))
    causes = _causes(exc)
    arg = next((c for c in causes if isinstance(c, ArgException)), None)
    if arg is not None and arg.args:
        return missing_argument(path, str(arg.args[0]), args, declared, given, not is_xacro(path), on_root=False)
    message = " ".join(str(exc).split()) or type(exc).__name__
    notes = [line.strip() for line in said.splitlines() if line.strip()][:6]
    detail = f"{type(exc).__name__}: {message}" + (f" ({'; '.join(notes)})" if notes else "")
    if trace.missing:
        pkg = trace.missing[0]
        err = package_error(pkg, given, dirs, f"xacro file {str(path)!r}: $(find {pkg})")
        return PackageNotFound(f"{err}; xacro said: {detail}")
    failed = next(((f, e, x) for f, e, x in trace.failed if any(x is c for c in causes)), None)
    if failed is not None:
        file, expression, error = failed
        where = "" if file is None or Path(file).resolve() == path else f" in {file!r}"
        return XacroExpressionError(
            f"xacro file {str(path)!r} could not be expanded: the expression {_shown(expression)}{where} "
            f"failed: {type(error).__name__}: {' '.join(str(error).split())} (xacro said: {detail})"
            f"{arguments_note(declared, args)}",
            file if file is not None else str(path), expression, f"{type(error).__name__}: {error}", False)
    return RobotFileError(f"xacro file {str(path)!r} could not be expanded: {detail}"
                          f"{arguments_note(declared, args)}; {_hand_expansion(path, args)}")
