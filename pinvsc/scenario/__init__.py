"""Scenario files: one TOML names the arm, drives, path, digital controller, controller and search.

:mod:`.schema` reads and checks a file into a :class:`~pinvsc.Scenario`,
:mod:`.build` turns it into the API's objects, :mod:`.write` writes a tuned
result back as a scenario, and :mod:`.starter` is ``pinvsc init``.
"""

from pinvsc.scenario.files import load_scenario
from pinvsc.scenario.schema import Scenario, bundled_scenario

__all__ = ["Scenario", "bundled_scenario", "load_scenario"]
