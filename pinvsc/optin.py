"""The user code a caller opted into: the only Python files and modules pinvsc loads on a file's word.

A scenario's ``"file.py:Class"`` (``[controller] type``, ``[sensor] type``,
``[path] kind``) and a description's ``class`` and ``source`` (an
``optimize --out`` JSON's ``controller``, a result file's) name Python code.
A file pinvsc reads never decides by itself that code runs: an ``optimize``
result handed over by someone else is data, not a program. Code is loaded
only when the caller named it, on the command line (``--plugin PATH``,
repeatable) or in Python (``plugins=[PATH, ...]``):

* a ``.py`` file: that file (and it is loaded at once, so that its classes
  are known by name too);
* a folder: any ``.py`` file inside it (loaded when a file names it);
* a dotted module name (``mypackage.controllers``): that module and its
  submodules (imported at once).

Paths are compared after resolving symbolic links, so a link inside an
opted-in folder that points outside it is outside. Without an opt-in, a
file may still name the classes already registered (pinvsc's own, and
those of modules the caller imported): naming is not running.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from pinvsc.errors import ParameterError, PinvscError, shown

MODULE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
HOW = "opt in with --plugin {what} on the command line (plugins=[{what!r}] in Python) if you trust it"


def how_to_opt_in(what) -> str:
    """The sentence every refusal ends with: how to opt ``what`` (a path or a module name) in."""
    return HOW.format(what=str(what))


@dataclass(frozen=True)
class OptIn:
    """What the caller opted into (:func:`opt_in` makes it from a ``plugins=`` argument).

    Attributes:
        files: Python files, resolved; folders: folders whose ``.py`` files are allowed, resolved;
        modules: dotted module names (and their submodules).
    """

    files: tuple[Path, ...] = ()
    folders: tuple[Path, ...] = ()
    modules: tuple[str, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.files or self.folders or self.modules)

    def allows_file(self, path) -> bool:
        """Is ``path`` (resolved, links followed) an opted-in file or a ``.py`` file in an opted-in folder?"""
        try:
            p = Path(os.path.realpath(path))
        except (OSError, ValueError):
            return False
        return p in self.files or (p.suffix == ".py" and any(p.is_relative_to(f) for f in self.folders))

    def allows_module(self, name) -> bool:
        """Is ``name`` an opted-in module or a submodule of one?"""
        return isinstance(name, str) and any(name == m or name.startswith(m + ".") for m in self.modules)

    @property
    def paths(self) -> tuple[Path, ...]:
        """The opted-in files and folders."""
        return self.files + self.folders

    def load(self) -> None:
        """Load the opted-in files and import the opted-in modules (their classes register themselves)."""
        for path in self.files:
            load_file(path, f"--plugin file {str(path)!r}")
        for name in self.modules:
            import_module(name, f"--plugin module {name!r}")


def opt_in(plugins=None) -> OptIn:
    """The :class:`OptIn` of a ``plugins=`` argument (``--plugin`` flags).

    ``plugins``: None (nothing), an :class:`OptIn`, or a path or module name, or a list of them: an
    existing ``.py`` file, an existing folder, or a dotted module name.

    Raises:
        ParameterError: an entry is none of these (named, with what it takes).
    """
    if plugins is None:
        return OptIn()
    if isinstance(plugins, OptIn):
        return plugins
    entries = [plugins] if isinstance(plugins, (str, os.PathLike)) else plugins
    try:
        entries = list(entries)
    except TypeError:
        raise ParameterError(f"plugins={shown(plugins)}: give a .py file, a folder or a module name, or a "
                             "list of them", name="plugins", value=plugins) from None
    files, folders, modules = [], [], []
    for entry in entries:
        kind, value = _entry(entry)
        {"file": files, "folder": folders, "module": modules}[kind].append(value)
    return OptIn(tuple(dict.fromkeys(files)), tuple(dict.fromkeys(folders)), tuple(dict.fromkeys(modules)))


def _entry(entry) -> tuple[str, object]:
    """``("file" | "folder" | "module", value)`` of one ``plugins=`` entry."""
    if not isinstance(entry, (str, os.PathLike)) or not str(entry):
        raise ParameterError(f"plugins entry {shown(entry)}: give a .py file, a folder or a module name",
                             name="plugins", value=entry)
    text = os.fspath(entry)
    path = Path(text).expanduser()
    if path.is_dir():
        return "folder", Path(os.path.realpath(path))
    if path.is_file():
        if path.suffix != ".py":
            raise ParameterError(f"--plugin {shown(text)} is not a Python file (.py); give a .py file, a folder "
                                 "of them or a module name", name="plugins", value=text)
        return "file", Path(os.path.realpath(path))
    if isinstance(entry, str) and MODULE_NAME.fullmatch(text) and not text.endswith(".py"):
        return "module", text
    raise ParameterError(f"--plugin {shown(text)}: no such file or folder (give a .py file, a folder of them, "
                         "or a dotted module name)", name="plugins", value=text)


def import_module(module_name: str, what: str):
    """Import an opted-in module (:mod:`pinvsc.optin`); a failure is a :class:`ParameterError` naming ``what``."""
    try:
        return importlib.import_module(module_name)
    except PinvscError:
        raise
    except Exception as exc:  # a user's module: any failure of its import is the user's to read
        raise ParameterError(f"{what} failed to import: {type(exc).__name__}: {exc}", name="plugins",
                             value=module_name) from exc


def load_file(path, what: str, module_name: str | None = None):
    """Import a Python file as a module (its ``if __name__ == "__main__"`` part not run), once a process.

    The module's name is ``pinvsc_user_<stem>_<digest of the path>`` (or the caller's ``module_name``
    when it is free and not ``__main__``), so that a file loaded again (by a description that names it,
    after ``--plugin`` loaded it) is the same module; a name a description gives is never used (it could
    shadow a module not yet imported). The caller decides that the file may run
    (:mod:`pinvsc.optin`); this only loads it.
    """
    path = Path(path).resolve()
    if not path.is_file():
        raise ParameterError(f"{what} does not exist", name="source", value=str(path))
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:8]
    own = f"pinvsc_user_{path.stem}_{digest}"
    if own in sys.modules:
        return sys.modules[own]
    if not module_name or module_name == "__main__" or module_name in sys.modules:
        module_name = own
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:
        raise ParameterError(f"{what} is not a Python module", name="source", value=str(path))
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module  # dataclasses look their module up while the class is built
    try:
        spec.loader.exec_module(module)
    except PinvscError:
        sys.modules.pop(module_name, None)
        raise
    except Exception as exc:
        sys.modules.pop(module_name, None)
        raise ParameterError(f"{what} failed to import: {type(exc).__name__}: {exc}", name="source",
                             value=str(path)) from exc
    if module_name != own:
        sys.modules[own] = module  # found again by its path
    return module
