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
rebuilds it in a fresh process: a registered class is used as is; else,
only when the caller opted into that code (:mod:`pinvsc.optin`: ``--plugin``,
``plugins=``), its module is imported by name, or its ``source`` file is
loaded (:func:`importlib.util.spec_from_file_location`). A file's own word
never loads code.

The scenario and command-line layers read a registry with
:meth:`Registry.lookup` (a name to a class, or None), :meth:`Registry.get`
(the same, or a :class:`~pinvsc.errors.ChoiceError` naming the known
types), :meth:`Registry.known_types` and :meth:`Registry.scenario_names`
(the scenario names, a live view). Every class loaded from a user's Python
file, from a scenario (``"file.py:ClassName"``), a description's ``source``
or ``--plugin``, goes through one function, :func:`load_file`.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path

from pinvsc.errors import ChoiceError, ParameterError, shown
from pinvsc.optin import import_module, load_file  # noqa: F401 (the one loader of user code, here since before)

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


def _is_file(text) -> bool:
    try:
        return isinstance(text, str) and Path(text).is_file()
    except (OSError, ValueError):
        return False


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
        """Import a Python file as a module (:func:`load_file`): the caller's explicit call is its opt-in."""
        path = Path(path).resolve()
        what = f"{self.kind} source file {str(path)!r}"
        if not path.is_file():
            raise ParameterError(f"{what} does not exist; {self._known()}", name="source", value=str(path))
        return load_file(path, what, module_name)

    def class_from_file(self, path: Path, qualname: str, module_name: str | None = None):
        """The class ``qualname`` of this axis defined in the Python file ``path``."""
        cls = attribute(self.load_module_file(path, module_name), qualname)
        if not self.is_registered(cls):
            raise ParameterError(f"{self.kind} source file {str(Path(path).resolve())!r} defines no {self.base} "
                                 f"class {shown(qualname)}; {self._known()}", name="class", value=qualname)
        return cls

    def resolve(self, d: dict, plugins=None):
        """The class a description names: a registered class (pinvsc's own, or one already loaded here),
        else one of the code the caller opted into (``plugins``, :func:`pinvsc.optin.opt_in`): the
        module ``class`` names, or the ``source`` file. A description never loads code by its own word:
        a module or file not opted in is a :class:`~pinvsc.errors.NotOptedIn` naming the key."""
        from pinvsc.optin import opt_in

        allowed = opt_in(plugins)
        path, source = d.get("class"), d.get("source")
        for key, value in (("class", path), ("source", source)):
            if value is not None and not isinstance(value, str):
                raise ParameterError(f"{self.kind} description: {key!r} = {shown(value)} must be text; "
                                     f"{self._known()}", name=key, value=value)
        path = current_path(path) if path is not None else None
        cls = self.lookup(path) if path else None
        if cls is not None and source is not None and source_file(cls) != source and _is_file(source):
            cls = None  # another class of that name (another script's __main__:PID): the described file's
        elif cls is not None:
            return cls
        if path is None:
            found = self.lookup(d.get("type")) if isinstance(d.get("type"), str) else None
            if found is None:
                raise ParameterError(f"{self.kind} description of class {shown(d.get('type'))} is unknown "
                                     f"(and no source file to load it from); {self._known()}", name="type")
            return found
        return self._opted_in_class(path, source, allowed)

    def _opted_in_class(self, path: str, source: str | None, allowed):
        """The class ``path`` (``"module:QualName"``) from the opted-in module, else the opted-in ``source``."""
        from pinvsc.errors import NotOptedIn
        from pinvsc.optin import how_to_opt_in

        module_name, _, qualname = path.rpartition(":")
        own = sys.modules.get(module_name) if module_name.split(".")[0] == "pinvsc" else None
        if self.is_registered(attribute(own, qualname) if own is not None else None):
            return attribute(own, qualname)  # pinvsc's own class by another of its paths: nothing is imported
        if module_name and allowed.allows_module(module_name):
            found = attribute(import_module(module_name, f"{self.kind} module {module_name!r}"), qualname)
            if self.is_registered(found):
                return found
        if source is not None and allowed.allows_file(source):  # under a module name of its own, not the file's
            return self.class_from_file(Path(source), qualname)
        if source is not None:
            raise NotOptedIn(f"{self.kind} description: 'source' = {shown(source)} (class {shown(path)}) is a "
                             "Python file this run did not opt into; pinvsc runs no code a file names by itself: "
                             f"{how_to_opt_in(source)}", name="source", value=source, file=source)
        if not module_name or module_name.split(".")[0] == "pinvsc" or module_name == "__main__":
            raise ParameterError(f"{self.kind} description of class {shown(path)} is unknown (and no source file "
                                 f"to load it from); {self._known()}", name="class", value=path)
        raise NotOptedIn(f"{self.kind} description of class {shown(path)} is unknown: 'class' names no registered "
                         f"{self.kind} class, and pinvsc imports no module a file names by itself (module "
                         f"{shown(module_name)} is not opted in): {how_to_opt_in(module_name)}; {self._known()}",
                         name="class", value=path, module=module_name)

    def from_description(self, d, convert=None, plugins=None):
        """The object a ``describe()`` dict describes: its class (:meth:`resolve`, the code ``plugins``
        opts into) called with its fields.

        ``convert(value)`` maps each field's value first (e.g. lists to arrays).
        """
        if not isinstance(d, dict):
            raise ParameterError(f"{self.kind} description of type {type(d).__name__!r} (not a table); "
                                 f"{self._known()}")
        cls = self.resolve(d, plugins)
        kwargs = {k: (convert(v) if convert else v) for k, v in d.items() if k not in DESCRIPTION_KEYS}
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise ParameterError(f"{self.kind} description {d!r} cannot be rebuilt: {exc}") from exc
