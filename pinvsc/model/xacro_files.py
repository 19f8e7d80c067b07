"""xacro descriptions, expanded in memory, and where ROS packages are found.

A file is xacro when its name ends in ``.xacro`` (``arm.urdf.xacro`` too)
or its root element declares the xacro namespace. :func:`expand` runs the
PyPI ``xacro`` package on it with ``name:=value`` arguments; ``$(find PKG)``,
which xacro answers through ROS's package index, is answered here instead
with the folder ``DIR/PKG`` of the first package folder DIR that has it
(the given ``package_dirs``, then each parent folder of the file, as
``package://`` meshes are found by :func:`pinvsc.model.packages.resolve_mesh`).

A package that is not found is not an error by itself (a ``$(find)`` in a
Gazebo plugin's text is harmless): it is replaced by a marker, and named,
with the folder that should have been given, when the expansion fails or a
mesh under it is missing. Every failure is a :class:`~pinvsc.errors.RobotFileError`
with xacro's own message and how to expand the file by hand.
"""

from __future__ import annotations

import contextlib
import io
import re
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path

from pinvsc.errors import PackageNotFound, RobotFileError

XACRO_NAMESPACES = ("http://www.ros.org/wiki/xacro", "http://ros.org/wiki/xacro")
NOT_FOUND = "PINVSC-PACKAGE-NOT-FOUND:"  # what $(find PKG) gives for a package not found
_ROOT_TAG = re.compile(rb"<(?![?!])[^>]*>", re.S)
_LOCK = threading.Lock()  # xacro keeps its state in module globals
_CACHE: dict[tuple, tuple[list[tuple[str, float]], bytes]] = {}
_LAST: dict[str, tuple[list[str], dict[str, str]]] = {}  # path -> the options it was last expanded with


def is_xacro(path: str | Path) -> bool:
    """Whether ``path`` is a xacro file: a ``.xacro`` name, or a root element with the xacro namespace."""
    path = Path(path)
    if path.name.endswith(".xacro"):
        return True
    try:
        with path.open("rb") as fh:
            head = fh.read(65536)
    except OSError:
        return False
    root = _ROOT_TAG.search(head)
    return root is not None and any(ns.encode() in root.group(0) for ns in XACRO_NAMESPACES)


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
    given = "".join(f" {k}:={v}" for k, v in args.items())
    out = path.parent / (path.name.removesuffix(".xacro").removesuffix(".urdf") + ".urdf")
    return (f"expand it by hand with `xacro {path}{given} > {out}` "
            "(pip install xacro; that command resolves $(find PKG) only in a sourced ROS workspace) "
            "and load the .urdf")


def _run_xacro(path: Path, dirs: list[str], args: dict[str, str], missing: list[str]):
    """xacro's document of ``path`` and the files it read; ``missing`` gets the packages not found."""
    import xacro
    from xacro import substitution_args as subst

    def find(pkg):
        found = find_package(str(pkg), dirs)
        if found is None:
            missing.append(str(pkg))
            return NOT_FOUND + str(pkg)
        return str(found.resolve())

    saved = subst._eval_find, subst._eval_dict.get("find")
    subst._eval_find, subst._eval_dict["find"] = find, find
    xacro.all_includes = []
    try:
        doc = xacro.process_file(str(path), mappings=dict(args))
        return doc.toxml().encode("utf-8"), [str(path)] + [str(f) for f in xacro.all_includes]
    finally:
        subst._eval_find, subst._eval_dict["find"] = saved
        xacro.substitution_args_context["arg"] = {}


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
    try:
        import xacro  # noqa: F401
    except ImportError as exc:
        raise RobotFileError(f"{str(path)!r} is a xacro file and the xacro package is not installed: "
                             f"pip install xacro, or {_hand_expansion(path, args)}") from exc
    missing: list[str] = []
    said = io.StringIO()
    try:
        with contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
            text, files = _run_xacro(path, dirs, args, missing)
    except RecursionError as exc:
        raise RobotFileError(f"xacro file {str(path)!r} could not be expanded: macros or includes nest "
                             f"too deep (a macro that calls itself?); {_hand_expansion(path, args)}") from exc
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - xacro raises many kinds; all are the file's fault
        raise _failure(path, given, dirs, args, missing, exc, said.getvalue()) from exc
    return text, files


def _failure(path, given, dirs, args, missing, exc, said) -> RobotFileError:
    message = " ".join(str(exc).split()) or type(exc).__name__
    notes = [line.strip() for line in said.splitlines() if line.strip()][:6]
    detail = f"{type(exc).__name__}: {message}" + (f" ({'; '.join(notes)})" if notes else "")
    if missing:
        pkg = missing[0]
        err = package_error(pkg, given, dirs, f"xacro file {str(path)!r}: $(find {pkg})")
        return PackageNotFound(f"{err}; xacro said: {detail}")
    return RobotFileError(f"xacro file {str(path)!r} could not be expanded: {detail}; "
                          f"{_hand_expansion(path, args)}")
