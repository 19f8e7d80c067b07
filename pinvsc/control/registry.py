"""The registry of controller classes, and rebuilding a controller from its description.

Every subclass of :class:`~pinvsc.control.Controller` registers itself
when its class statement runs (``Controller.__init_subclass__``) under
``"module:QualName"`` and, unless a class defined earlier holds it, its bare
class name; the built-ins also under their scenario names (``vsc``, ``pd``,
``super-twisting``). :meth:`Controller.describe` writes ``type`` (the class
name), ``class`` (``"module:QualName"``) and, for a class defined outside
pinvsc, ``source`` (the absolute path of its module's file), so that
:func:`from_description` rebuilds it in a fresh process: a registered class
is used as is; else its module is imported by name, else its ``source``
file is loaded (:func:`importlib.util.spec_from_file_location`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path

from pinvsc.errors import ParameterError

_CLASSES: dict[str, type] = {}  # "module:QualName" -> class (the last definition)
_NAMES: dict[str, type] = {}  # bare class names and scenario names -> class (the first definition)
_ALIASES: list[str] = []  # the scenario names (vsc, pd, super-twisting), in registration order
DESCRIPTION_KEYS = ("type", "class", "source")  # a description's entries that are not fields


def class_path(cls) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def register(cls, *names: str) -> type:
    """Register a controller class under ``module:QualName``, its class name and ``names``."""
    key = class_path(cls)
    _CLASSES[key] = cls
    _ALIASES.extend(n for n in names if n not in _ALIASES)
    for name in (cls.__name__, *names):
        held = _NAMES.get(name)
        if held is None or class_path(held) == key:  # a redefinition (a rerun cell) replaces the old one
            _NAMES[name] = cls
    return cls


def is_registered(cls) -> bool:
    """Whether ``cls`` is a controller class: every subclass of Controller registers itself when defined."""
    return isinstance(cls, type) and _CLASSES.get(class_path(cls)) is cls


def known_types() -> list[str]:
    """The names :func:`lookup` knows: the scenario names, then the class names."""
    return _ALIASES + sorted(n for n in _NAMES if n not in _ALIASES)


# Module paths before the subpackage layout (results.json files written then name them).
LEGACY_MODULES = {"pinvsc.controllers.": "pinvsc.control."}


def current_path(name: str) -> str:
    """``name`` with a module path of before the layout replaced by today's."""
    for old, new in LEGACY_MODULES.items():
        if name.startswith(old):
            return new + name[len(old):]
    return name


def lookup(name: str):
    """The class registered as ``name`` (a scenario or class name, or ``module:QualName``), or None."""
    name = current_path(name)
    return _CLASSES.get(name) or _NAMES.get(name)


def source_file(cls) -> str | None:
    """The absolute path of a user class's module file (None for pinvsc's own and for file-less modules)."""
    if cls.__module__.split(".")[0] == "pinvsc":
        return None
    path = getattr(sys.modules.get(cls.__module__), "__file__", None)
    return str(Path(path).resolve()) if path else None


def _attribute(module, qualname: str):
    obj = module
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            return None
    return obj


def load_module_file(path: Path, module_name: str | None = None):
    """Import a Python file as a module (its ``if __name__ == "__main__"`` part not run)."""
    from pinvsc.errors import PinvscError

    path = Path(path).resolve()
    if not path.is_file():
        raise ParameterError(f"controller source file {str(path)!r} does not exist; known types: "
                             f"{', '.join(known_types())}")
    if not module_name or module_name == "__main__" or module_name in sys.modules:
        digest = hashlib.sha1(str(path).encode()).hexdigest()[:8]
        module_name = f"pinvsc_user_{path.stem}_{digest}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:
        raise ParameterError(f"controller source file {str(path)!r} is not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module  # dataclasses look their module up while the class is built
    try:
        spec.loader.exec_module(module)
    except PinvscError:
        sys.modules.pop(module_name, None)
        raise
    except Exception as exc:
        sys.modules.pop(module_name, None)
        raise ParameterError(f"controller source file {str(path)!r} failed to import: "
                             f"{type(exc).__name__}: {exc}") from None
    return module


def _import_by_name(module_name: str):
    if module_name == "__main__":
        return None
    try:
        return importlib.import_module(module_name)
    except Exception:  # not importable here: the source file is the next resort
        return None


def class_from_file(path: Path, qualname: str, module_name: str | None = None):
    """The controller class ``qualname`` defined in the Python file ``path``."""
    cls = _attribute(load_module_file(path, module_name), qualname)
    if not is_registered(cls):
        raise ParameterError(f"controller source file {str(path)!r} defines no Controller class {qualname!r}; "
                             f"known types: {', '.join(known_types())}")
    return cls


def resolve_class(d: dict):
    """The class a description names: registered, importable by module name, or loaded from ``source``."""
    path, source = d.get("class"), d.get("source")
    path = current_path(path) if isinstance(path, str) else path
    cls = lookup(path) if isinstance(path, str) else None
    if cls is not None and isinstance(source, str) and source_file(cls) != source and Path(source).is_file():
        cls = None  # another class of that name (another script's __main__:PID): the described file's
    if cls is None and isinstance(path, str) and ":" in path:
        module_name, _, qualname = path.rpartition(":")
        module = _import_by_name(module_name)
        found = _attribute(module, qualname) if module is not None else None
        if is_registered(found):
            return found
        if isinstance(source, str):
            return class_from_file(Path(source), qualname, module_name)
    if cls is None and path is None:
        cls = lookup(d.get("type")) if isinstance(d.get("type"), str) else None
    if cls is None:
        what = path if path is not None else d.get("type")
        hint = "" if isinstance(source, str) else " (and no source file to load it from)"
        raise ParameterError(f"controller description of class {what!r} is unknown{hint}; "
                             f"known types: {', '.join(known_types())}")
    return cls
