"""The substitution arguments a xacro file declares, read before it is expanded.

``<xacro:arg name="N" default="D"/>`` gives ``$(arg N)`` its default when
the user gives none (``--xacro-arg N:=VALUE``); xacro reads it only when it
reaches it, so an argument used before (in the ``<robot>`` element's own
attributes, as ur_description's ``name="$(arg name)"``) or declared nowhere
fails with xacro's bare ``Undefined substitution argument``.
:func:`declared_arguments` reads the declarations of the file and of the
files it includes whose names can be worked out without expanding
(``$(find PKG)``, ``$(arg N)``, ``$(dirname)``, a relative path); an include
whose name needs ``${...}`` is skipped. :func:`missing_argument` is the
error that names the argument, the file's other arguments with their
defaults, and a command that expands the file with it given.
"""

from __future__ import annotations

import re
import shlex
import xml.dom.minidom
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from pinvsc.errors import XacroArgumentMissing

ARG_USE = re.compile(r"\$\(\s*arg\s+([^\s()]+)\s*\)")
FIND_USE = re.compile(r"\$\(\s*find\s+([^\s()]+)\s*\)")
DIRNAME_USE = re.compile(r"\$\(\s*dirname\s*\)")
MAX_FILES = 200  # include files read at most (a file that includes itself stops here)
MAX_LISTED = 24  # arguments an error lists before "and N more"


def declared_arguments(path: str | Path, find: Callable[[str], Path | None],
                       given: Mapping[str, str]) -> dict[str, str]:
    """``name -> default`` of every ``<xacro:arg>`` of ``path`` and its readable includes, in document order.

    ``find(PKG)`` is the folder of package PKG, or None
    (:func:`pinvsc.model.xacro_files.find_package` over the package
    folders); ``given`` the user's arguments, used to work out include
    names. The first declaration of a name wins, as in xacro.
    """
    found: dict[str, str] = {}
    seen: set[Path] = set()

    def visit(file: Path) -> None:
        if file in seen or len(seen) >= MAX_FILES:
            return
        seen.add(file)
        root = _document(file)
        if root is None:
            return
        for el in _elements(root):
            if el.tagName == "xacro:arg" and el.getAttribute("name"):
                found.setdefault(el.getAttribute("name"), el.getAttribute("default"))
            elif el.tagName == "xacro:include":
                target = _include_target(el.getAttribute("filename"), file, {**found, **given}, find)
                if target is not None:
                    visit(target)

    visit(Path(path).resolve())
    return found


def root_arguments(path: str | Path) -> list[str]:
    """The arguments used in the root element's attributes: xacro reads these before any ``<xacro:arg>``."""
    root = _document(Path(path))
    if root is None:
        return []
    names: list[str] = []
    for value in root.attributes.values():
        names += [n for n in ARG_USE.findall(value.value) if n not in names]
    return names


def _document(file: Path):
    try:
        if not file.is_file() or file.stat().st_size > 64 * 2**20:
            return None
        return xml.dom.minidom.parse(str(file)).documentElement
    except Exception:  # noqa: BLE001 - unreadable or not XML: xacro's own run says why
        return None


def _elements(node):
    """The elements under ``node`` in document order (xacro's reading order)."""
    for child in node.childNodes:
        if child.nodeType == child.ELEMENT_NODE:
            yield child
            yield from _elements(child)


def _include_target(spec: str, file: Path, args: Mapping[str, str], find_package) -> Path | None:
    spec = DIRNAME_USE.sub(str(file.parent), spec)
    spec = ARG_USE.sub(lambda m: args.get(m.group(1), m.group(0)), spec)

    def find(m):
        pkg = find_package(m.group(1))
        return m.group(0) if pkg is None else str(pkg.resolve())

    spec = FIND_USE.sub(find, spec)
    if not spec or "$" in spec:
        return None
    target = Path(spec) if Path(spec).is_absolute() else file.parent / spec
    return target.resolve() if target.is_file() else None


def urdf_name(path: Path) -> str:
    """The name of the URDF a xacro file expands to: ``arm.urdf.xacro`` -> ``arm.urdf``, never its own name."""
    name = path.name.removesuffix(".xacro")
    out = name if name.endswith(".urdf") else name + ".urdf"
    return out.removesuffix(".urdf") + ".expanded.urdf" if out == path.name else out


def expansion_command(path: Path, args: Mapping[str, str], package_dirs: Sequence[str], forced: bool) -> str:
    """``pinvsc expand`` of ``path`` with ``args`` and ``package_dirs``, as a shell command."""
    out = urdf_name(path)
    words = ["pinvsc", "expand", str(path)] + (["--xacro"] if forced else [])
    for k, v in args.items():
        words += ["--xacro-arg", f"{k}:={v}"]
    for d in package_dirs:
        words += ["--package-dir", str(d)]
    return " ".join(shlex.quote(w) for w in words + ["-o", out])


def _listed(items: list[str]) -> str:
    return ", ".join(items[:MAX_LISTED]) + (f" and {len(items) - MAX_LISTED} more" if len(items) > MAX_LISTED else "")


def arguments_note(declared: Mapping[str, str], given: Mapping[str, str]) -> str:
    """``"; its xacro arguments: name='ur' (given), ur_type='ur5x' (default)"``, or "" when it has none."""
    items = [f"{k}={v!r} (given)" for k, v in given.items()]
    items += [f"{k}={v!r} (default)" for k, v in declared.items() if k not in given]
    return f"; its xacro arguments: {_listed(items)} (--xacro-arg NAME:=VALUE)" if items else ""


def missing_argument(path: Path, name: str, given: Mapping[str, str], declared: Mapping[str, str],
                     package_dirs: Sequence[str], forced: bool, on_root: bool) -> XacroArgumentMissing:
    """The error for ``$(arg name)`` without a value, naming the argument, the others and how to pass it."""
    if on_root:
        why = ("it is used in the attributes of the file's root element, which xacro reads before any "
               "<xacro:arg> default" + (f" (its default {declared[name]!r} does not apply there)"
                                        if name in declared else ""))
    elif name in declared:
        why = "it is used before the <xacro:arg> that gives its default is read"
    else:
        why = "no <xacro:arg> declares it (in the file or the includes that could be read)"
    others = _listed([f"{k} ({v!r})" for k, v in declared.items()])
    command = expansion_command(path, {**given, name: "VALUE"}, package_dirs, forced)
    message = (f"xacro file {str(path)!r} needs the argument {name!r}, which has no value: {why}. Give it: "
               f"--xacro-arg {name}:=VALUE (scenario: [arm] xacro_args = {{ {name} = \"VALUE\" }}; "
               f"Python: xacro_args={{{name!r}: 'VALUE'}}). The file's arguments (default): "
               f"{others or 'none declared'}. To see the URDF pinvsc makes with it: {command}")
    return XacroArgumentMissing(message, str(path), name, declared, command)
