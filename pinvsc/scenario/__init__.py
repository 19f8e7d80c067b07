"""Scenario files: one TOML names the arm, drives, path, digital controller, sensor, controller and search.

:mod:`.schema` names the sections and keys and holds the typed sections,
:mod:`.files` and :mod:`.sections` read and check a file into a
:class:`~pinvsc.Scenario` (:mod:`.spec`), :mod:`.build` turns its arm and
path into the API's objects, :mod:`.write` writes a tuned result back as a
scenario, and :mod:`.starter` is ``pinvsc init``.
"""

from pinvsc.scenario.files import load_scenario
from pinvsc.scenario.schema import bundled_scenario
from pinvsc.scenario.spec import Scenario

__all__ = ["Scenario", "bundled_scenario", "load_scenario"]
