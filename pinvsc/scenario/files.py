"""Reading a scenario file: TOML parsed, command-line overrides applied, every section and value checked."""

from __future__ import annotations

import tomllib
from pathlib import Path

from pinvsc.errors import ScenarioError
from pinvsc.scenario.build import build_controller, optimize_kwargs, path_hold, path_orientation, payload_spec, sim_kwargs
from pinvsc.scenario.schema import Scenario, check_structure


def load_scenario(path: str | Path, overrides: dict | None = None) -> Scenario:
    """Read and check a scenario file; ``overrides`` maps ``"section.key"`` to a value."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"scenario file {str(path)!r} does not exist or is not a file")
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file {str(path)!r} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"scenario file {str(path)!r} is not UTF-8 text: {exc}") from None
    for dotted, value in (overrides or {}).items():
        if value is None:
            continue
        *parents, key = dotted.split(".")
        node = data
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ScenarioError(f"override {dotted}: {part!r} is a value in {path.name}, not a section")
        node[key] = value
    scenario = Scenario(path.resolve(), data)
    check_structure(scenario)
    for check in (build_controller, sim_kwargs, optimize_kwargs, path_hold, path_orientation, payload_spec):  # every value, before any work
        check(scenario)
    return scenario
