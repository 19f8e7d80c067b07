"""The registry of controller classes, and rebuilding a controller from its description.

Every subclass of :class:`~pinvsc.control.Controller` registers itself
when its class statement runs (``Controller.__init_subclass__``) under
``"module:QualName"`` and, unless a class defined earlier holds it, its bare
class name; the built-ins also under their scenario names (``vsc``, ``pd``,
``super-twisting``). :meth:`Controller.describe` writes ``type`` (the class
name), ``class`` (``"module:QualName"``) and, for a class defined outside
pinvsc, ``source`` (the absolute path of its module's file), so that
:func:`from_description` rebuilds it in a fresh process: a registered class
is used as is; else, only from the code the caller opted into
(``plugins=``, ``--plugin``: :mod:`pinvsc.optin`), its module is imported
by name or its ``source`` file loaded
(:func:`importlib.util.spec_from_file_location`).

The machinery is the generic :class:`pinvsc.plugins.Registry`; this module
is its controller instance, ``CONTROLLERS``, and the functions below.
"""

from __future__ import annotations

from pinvsc.plugins import DESCRIPTION_KEYS, Registry, class_path, source_file  # noqa: F401 (re-exported)

CONTROLLERS = Registry("controller", "Controller")
_CLASSES = CONTROLLERS.classes  # "module:QualName" -> class (the last definition)
_NAMES = CONTROLLERS.names  # bare class names and scenario names -> class (the first definition)

register = CONTROLLERS.register
is_registered = CONTROLLERS.is_registered
known_types = CONTROLLERS.known_types
lookup = CONTROLLERS.lookup
load_module_file = CONTROLLERS.load_module_file
class_from_file = CONTROLLERS.class_from_file
resolve_class = CONTROLLERS.resolve
