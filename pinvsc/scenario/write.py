"""Writing scenario files: the tuned scenario ``optimize --out`` puts beside its JSON.

:func:`tuned_scenario` is the scenario a run used (command-line overrides
applied) with its ``[controller]`` replaced by a controller's description,
and its relative paths (``[arm] urdf``, ``package_dirs``, ``[path] file``)
made absolute so that the file works from any folder; :func:`write_scenario` writes it atomically (:func:`pinvsc.io.write_text`)
with :func:`toml_text`, a small TOML writer for the values a scenario holds
(text, numbers, booleans, lists, tables). Floats are written with ``repr``,
so they read back bit for bit; the text is read back before it is written,
and must equal the data.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from pathlib import Path

from pinvsc.errors import ScenarioError

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
HEADER = "# Written by `pinvsc optimize --out`: the scenario it ran, [controller] the tuned one.\n"


def _key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def _value(v, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON's escapes are TOML's basic-string escapes
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x, where) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x, where)}" for k, x in v.items()) + " }"
    raise ScenarioError(f"{where}: cannot write a {type(v).__name__} value to TOML")


def _table(lines: list[str], name: str, table: dict) -> None:
    lines += ["", f"[{name}]"]
    subtables = {k: v for k, v in table.items() if isinstance(v, dict) and v and name != "optimize"}
    for key, value in table.items():
        if key not in subtables:
            lines.append(f"{_key(key)} = {_value(value, f'[{name}] {key}')}")
    for key, value in subtables.items():
        _table(lines, f"{name}.{_key(key)}", value)


def toml_text(data: dict, header: str = HEADER) -> str:
    """``data`` (sections of values) as TOML text that :mod:`tomllib` reads back equal."""
    lines = [header.rstrip("\n")] if header else []
    for name, table in data.items():
        if not isinstance(table, dict):
            raise ScenarioError(f"scenario section {name!r} is not a table")
        _table(lines, _key(name), table)
    text = "\n".join(lines).lstrip("\n") + "\n"
    if tomllib.loads(text) != data:  # never write a file that reads back otherwise
        raise ScenarioError("the scenario does not read back equal from its TOML text (a value TOML cannot hold)")
    return text


def _absolute(folder: Path, name: str) -> str:
    return str((folder / name).expanduser().resolve())


def scenario_controller(desc: dict) -> dict:
    """A controller description as a scenario's ``[controller]`` section (type + every field)."""
    from pinvsc.control import CONTROLLERS
    from pinvsc.control.registry import DESCRIPTION_KEYS, lookup

    cls = lookup(desc.get("class") or desc.get("type"))
    names = {c: n for n, c in CONTROLLERS.scenario_names().items()}
    if cls in names:
        kind = names[cls]
    elif desc.get("source"):
        kind = f"{desc['source']}:{desc['class'].rpartition(':')[2]}"
    else:
        kind = desc["class"]  # an importable module:QualName
    return {"type": kind, **{k: v for k, v in desc.items() if k not in DESCRIPTION_KEYS}}


def tuned_scenario(sc, controller) -> dict:
    """The data of scenario ``sc`` with ``[controller]`` = ``controller`` and absolute paths."""
    from pinvsc.scenario.schema import PAPER_ARM

    data = copy.deepcopy(sc.data)
    folder = sc.source.parent
    arm = data.get("arm", {})
    urdf = arm.get("urdf")
    if isinstance(urdf, str) and urdf != PAPER_ARM and (folder / urdf).expanduser().is_file():
        arm["urdf"] = _absolute(folder, urdf)  # else an example-robot-data name: as is
    if isinstance(arm.get("package_dirs"), list):
        arm["package_dirs"] = [_absolute(folder, d) for d in arm["package_dirs"]]
    path = data.get("path", {})
    if isinstance(path.get("file"), str):  # [path] file: a CSV of poses or joint rows
        path["file"] = _absolute(folder, path["file"])
    for section, key in (("path", "kind"), ("sensor", "type")):  # a user's class "file.py:ClassName"
        table = data.get(section, {})
        module, _, qualname = str(table.get(key, "")).rpartition(":")
        if module.endswith(".py"):
            table[key] = f"{_absolute(folder, module)}:{qualname}"
    data["controller"] = scenario_controller(controller.describe())
    return data


def write_scenario(path, data: dict) -> Path:
    """Write scenario ``data`` to ``path`` atomically (a temporary file, then a rename)."""
    from pinvsc.io import write_text

    return write_text(path, toml_text(data))
