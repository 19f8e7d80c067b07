"""Registries of plug-in classes: name <-> class, ``module:QualName`` paths, classes loaded from files.

Every axis a user extends has one :class:`Registry`: controllers
(:mod:`pinvsc.control.registry`), sensors (:mod:`pinvsc.control.sensor_base`),
path shapes (:mod:`pinvsc.paths.protocol`) and perturbations
(:mod:`pinvsc.analyses.perturbation`). A class registers itself when its
class statement runs (the base's ``__init_subclass__``) under
``"module:QualName"`` and, unless a class defined earlier holds it, its bare
class name; a built-in also under its scenario name (``vsc``, ``encoder``,
``line``, ``payload`` ...). A description written by the class's
``describe()`` names ``type`` (the class name), ``class``
(``"module:QualName"``) and, for a class defined outside pinvsc, ``source``
(the absolute path of its module's file), so that :meth:`Registry.resolve`
rebuilds it in a fresh process: a registered class is used as is; else its
module is imported by name, else its ``source`` file is loaded
(:func:`importlib.util.spec_from_file_location`).

The scenario and command-line layers read a registry with
:meth:`Registry.lookup` (a name to a class, or None), :meth:`Registry.get`
(the same, or a :class:`~pinvsc.errors.ChoiceError` naming the known
types), :meth:`Registry.known_types` and :meth:`Registry.scenario_names`
(the scenario names, a live view). Every class loaded from a user's Python
file, from a scenario (``"file.py:ClassName"``) or a description's
``source``, goes through one function, :meth:`Registry.load_module_file`.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Mapping
from pathlib import Path

from pinvsc.errors import ChoiceError, ParameterError, PinvscError

DESCRIPTION_KEYS = ("type", "class", "source")  # a description's entries that are not fields


# Module paths before the subpackage layout (results.json files written then name them).
LEGACY_MODULES = {"pinvsc.controllers.": "pinvsc.control."}


def current_path(name: str) -> str:
    """``name`` with a module path of before the layout replaced by today's."""
    for old, new in LEGACY_MODULES.items():
        if name.startswith(old):
            return new + name[len(old):]
    return name


def class_path(cls) -> str:
    """``"module:QualName"`` of a class."""
    return f"{cls.__module__}:{cls.__qualname__}"


def source_file(cls) -> str | None:
    """The absolute path of a user class's module file (None for pinvsc's own and for file-less modules)."""
    if cls.__module__.split(".")[0] == "pinvsc":
        return None
    path = getattr(sys.modules.get(cls.__module__), "__file__", None)
    return str(Path(path).resolve()) if path else None


def attribute(module, qualname: str):
    """``module.<qualname>`` (dotted), or None."""
    obj = module
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            return None
    return obj


def describe_class(cls) -> dict:
    """The entries of a description that name its class: ``type``, ``class`` and, outside pinvsc, ``source``."""
    out = {"type": cls.__name__, "class": class_path(cls)}
    if source_file(cls) is not None:
        out["source"] = source_file(cls)
    return out


def describe_instance(obj, tuples_as_lists: bool = False) -> dict:
    """A dataclass plug-in's description (every kind's one format: controllers, sensors, paths,
    perturbations): :func:`describe_class` and every field, arrays as lists (and tuples, with
    ``tuples_as_lists``: a kind whose loader turns lists back into its tuples)."""
    from dataclasses import fields

    import numpy as np

    out = describe_class(type(obj))
    for f in fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = v.tolist() if isinstance(v, np.ndarray) else (
            list(v) if tuples_as_lists and isinstance(v, tuple) else v)
    return out


def import_by_name(module_name: str):
    """The module of that name, or None when it does not import here (``__main__`` never does)."""
    if module_name == "__main__":
        return None
    try:
        return importlib.import_module(module_name)
    except Exception:  # not importable here: the source file is the next resort
        return None


class ScenarioNames(Mapping):
    """A live view of a registry's scenario names: ``name -> value(class)``, in registration order.

    ``value`` maps each class (default: the class itself); a class registered
    later (a user's plug-in) shows at once.
    """

    def __init__(self, registry, value=None):
        self.registry, self.value = registry, value

    def __getitem__(self, name):
        if name not in self.registry.aliases:
            raise KeyError(name)
        cls = self.registry.names[name]
        return cls if self.value is None else self.value(cls)

    def __iter__(self):
        return iter(list(self.registry.aliases))

    def __len__(self) -> int:
        return len(self.registry.aliases)

    def __repr__(self) -> str:
        return f"ScenarioNames({dict(self)!r})"


class Registry:
    """The classes of one plug-in axis (``kind``: "controller", "sensor", "path", "perturbation")."""

    def __init__(self, kind: str, base: str):
        self.kind, self.base = kind, base  # base: the base class's name, for messages
        self.classes: dict[str, type] = {}  # "module:QualName" -> class (the last definition)
        self.names: dict[str, type] = {}  # bare class names and scenario names -> class (the first definition)
        self.aliases: list[str] = []  # the scenario names, in registration order

    def register(self, cls, *names: str) -> type:
        """Register ``cls`` under ``module:QualName``, its class name and ``names``."""
        key = class_path(cls)
        self.classes[key] = cls
        self.aliases.extend(n for n in names if n not in self.aliases)
        for name in (cls.__name__, *names):
            held = self.names.get(name)
            if held is None or class_path(held) == key:  # a redefinition (a rerun cell) replaces the old one
                self.names[name] = cls
        return cls

    def is_registered(self, cls) -> bool:
        """Whether ``cls`` is a registered class of this axis."""
        return isinstance(cls, type) and self.classes.get(class_path(cls)) is cls

    def known_types(self) -> list[str]:
        """The names :meth:`lookup` knows: the scenario names, then the class names."""
        return self.aliases + sorted(n for n in self.names if n not in self.aliases)

    def scenario_names(self, value=None) -> ScenarioNames:
        """The scenario names and their classes (or ``value(class)``), a live :class:`ScenarioNames` view."""
        return ScenarioNames(self, value)

    def lookup(self, name: str):
        """The class registered as ``name`` (a scenario or class name, or ``module:QualName``), or None."""
        name = current_path(name)
        return self.classes.get(name) or self.names.get(name)

    def get(self, name, argument: str = "type"):
        """The class registered as ``name``; else a :class:`ChoiceError` naming ``argument`` and the known types."""
        cls = self.lookup(name) if isinstance(name, str) else None
        if cls is None:
            raise ChoiceError(argument, name, self.known_types())
        return cls

    def _known(self) -> str:
        return f"known types: {', '.join(self.known_types())}"

    def load_module_file(self, path: Path, module_name: str | None = None):
        """Import a Python file as a module (its ``if __name__ == "__main__"`` part not run)."""
        path = Path(path).resolve()
        what = f"{self.kind} source file {str(path)!r}"
        if not path.is_file():
            raise ParameterError(f"{what} does not exist; {self._known()}")
        if not module_name or module_name == "__main__" or module_name in sys.modules:
            digest = hashlib.sha1(str(path).encode()).hexdigest()[:8]
            module_name = f"pinvsc_user_{path.stem}_{digest}"
        if module_name in sys.modules:
            return sys.modules[module_name]
        spec = importlib.util.spec_from_file_location(module_name, path)
        if spec is None or spec.loader is None:
            raise ParameterError(f"{what} is not a Python module")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module  # dataclasses look their module up while the class is built
        try:
            spec.loader.exec_module(module)
        except PinvscError:
            sys.modules.pop(module_name, None)
            raise
        except Exception as exc:
            sys.modules.pop(module_name, None)
            raise ParameterError(f"{what} failed to import: {type(exc).__name__}: {exc}") from exc
        return module

    def class_from_file(self, path: Path, qualname: str, module_name: str | None = None):
        """The class ``qualname`` of this axis defined in the Python file ``path``."""
        cls = attribute(self.load_module_file(path, module_name), qualname)
        if not self.is_registered(cls):
            raise ParameterError(f"{self.kind} source file {str(Path(path).resolve())!r} defines no {self.base} "
                                 f"class {qualname!r}; {self._known()}")
        return cls

    def resolve(self, d: dict):
        """The class a description names: registered, importable by module name, or loaded from ``source``."""
        path, source = d.get("class"), d.get("source")
        path = current_path(path) if isinstance(path, str) else path
        cls = self.lookup(path) if isinstance(path, str) else None
        if cls is not None and isinstance(source, str) and source_file(cls) != source and Path(source).is_file():
            cls = None  # another class of that name (another script's __main__:PID): the described file's
        if cls is None and isinstance(path, str) and ":" in path:
            module_name, _, qualname = path.rpartition(":")
            module = import_by_name(module_name)
            found = attribute(module, qualname) if module is not None else None
            if self.is_registered(found):
                return found
            if isinstance(source, str):
                return self.class_from_file(Path(source), qualname, module_name)
        if cls is None and path is None:
            cls = self.lookup(d.get("type")) if isinstance(d.get("type"), str) else None
        if cls is None:
            what = path if path is not None else d.get("type")
            hint = "" if isinstance(source, str) else " (and no source file to load it from)"
            raise ParameterError(f"{self.kind} description of class {what!r} is unknown{hint}; {self._known()}")
        return cls

    def from_description(self, d, convert=None):
        """The object a ``describe()`` dict describes: its class (:meth:`resolve`) called with its fields.

        ``convert(value)`` maps each field's value first (e.g. lists to arrays).
        """
        if not isinstance(d, dict):
            raise ParameterError(f"{self.kind} description of type {type(d).__name__!r} (not a table); "
                                 f"{self._known()}")
        cls = self.resolve(d)
        kwargs = {k: (convert(v) if convert else v) for k, v in d.items() if k not in DESCRIPTION_KEYS}
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise ParameterError(f"{self.kind} description {d!r} cannot be rebuilt: {exc}") from exc
