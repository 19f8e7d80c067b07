"""Reading a scenario file: TOML parsed, command-line overrides applied, every section parsed and checked once.

:func:`load_scenario` returns the typed :class:`~pinvsc.Scenario`; the
``*_spec`` functions read one section each (``[arm]`` here, ``[path]`` in
:mod:`.path_section`, its ``kind`` looked up in ``pinvsc.paths.PATHS``,
the others in :mod:`.sections`), and every value is checked where it is read. What needs
the arm (joint names and counts, frames, IK) is checked when the scenario is
built (:mod:`pinvsc.scenario.build`).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pinvsc import checks
from pinvsc.errors import PinvscError, ScenarioError
from pinvsc.optin import opt_in
from pinvsc.scenario.path_section import path_spec
from pinvsc.scenario.schema import (DRIVE_FIELDS, PAPER_ARM, PAYLOAD_KEYS, PAYLOAD_MAX_KG, ArmSpec, PayloadSpec,
                                     ScenarioFile, check_structure, number, vector)
from pinvsc.scenario.sections import controller_spec, optimize_spec, sensor_spec, simulation_spec
from pinvsc.scenario.spec import Scenario


def read_file(path: str | Path, overrides: dict | None = None, plugins=None) -> ScenarioFile:
    """The TOML tables of a scenario file with ``overrides`` (``"section.key" -> value``) applied, unchecked
    but bounded (:func:`bounded`); ``plugins``: the user code the caller opted into (:func:`pinvsc.optin.opt_in`)."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"scenario file {str(path)!r} does not exist or is not a file")
    try:
        # utf-8-sig: a byte-order mark (Windows editors write one) is read past, not refused
        data = tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file {str(path)!r} is not valid TOML: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"scenario file {str(path)!r} is not UTF-8 text: {exc}") from exc
    except RecursionError:
        raise ScenarioError(f"scenario file {str(path)!r} nests tables or lists deeper than "
                            f"{checks.MAX_NESTING} levels (far deeper: the TOML reader gave up)", file=str(path)) from None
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
    return bounded(ScenarioFile(path.resolve(), data, opt_in(plugins)))


def bounded(sc: ScenarioFile) -> ScenarioFile:
    """``sc``, if its tables nest at most :data:`pinvsc.checks.MAX_NESTING` deep and its texts (and keys) are
    at most :data:`pinvsc.checks.MAX_TEXT` characters; else a ScenarioError naming the section and key,
    the value not echoed (a 10 MB frame name is named by its key and size)."""
    fault = checks.tree_fault(sc.data)
    if fault is None:
        return sc
    keys, what = fault
    section = checks.key_path(keys[:1]) if keys else None
    key = checks.key_path(keys[1:]) or None
    place = sc.where(section, key) if section else f"{sc.source.name}: its top level"
    raise ScenarioError(f"{place} {what}", file=str(sc.source), section=section, key=key)


def load_scenario(path: str | Path, overrides: dict | None = None, plugins=None) -> Scenario:
    """Read a scenario file into a checked, typed :class:`~pinvsc.Scenario`.

    ``overrides`` maps ``"section.key"`` to a value (the command line's
    flags and ``--set``). ``plugins``: the user code the scenario may load
    (:func:`pinvsc.optin.opt_in`: ``.py`` files, folders of them, module
    names; the command line's ``--plugin``): a ``"file.py:Class"`` value
    loads that file only when it is opted in, never on the file's own word
    (docs/extending.md). ``load_scenario(path).build()`` gives
    ``(arm, reference, controller, settings)``.

    Raises:
        ScenarioError: the file is missing, not TOML, nests too deep, or a
            section, key or value is not valid (the message names the section
            and key, and the valid choices); a user's class not opted in
            (its cause a :class:`~pinvsc.errors.NotOptedIn`).
    """
    allowed = opt_in(plugins)
    allowed.load()
    sc = read_file(path, overrides, allowed)
    check_structure(sc)
    controller = controller_spec(sc)
    return Scenario(source=sc.source, arm=arm_spec(sc), path=path_spec(sc), controller=controller,
                    simulation=simulation_spec(sc), sensor=sensor_spec(sc), optimize=optimize_spec(sc, controller),
                    data=sc.data, plugins=allowed)


def resolve_urdf(name: str, folder: Path, dirs: list[str], where: str) -> tuple[Path, list[str]]:
    """A URDF given as a path (relative to ``folder``), ``"paper_arm"`` or an example-robot-data name.

    Returns the file and the package folders (``dirs`` plus the robot's own).
    """
    from pinvsc.model.loading import example_robot, paper_arm_urdf

    if name == PAPER_ARM:
        return paper_arm_urdf(), dirs
    path = (Path(folder) / name).expanduser()
    if path.is_file() or name.endswith((".urdf", ".xacro")) or "/" in name:
        if not path.is_file():
            raise ScenarioError(f"{where} = {name!r}: no such file {str(path)!r}")
        return path.resolve(), dirs
    try:
        urdf, pkg = example_robot(name)
    except PinvscError as exc:
        raise ScenarioError(f"{where} = {name!r}: no such file in {str(folder)!r}; {exc}") from exc
    return urdf, dirs + pkg


def xacro_args(sc: ScenarioFile) -> dict[str, str]:
    """``[arm] xacro_args``: a table ``name = "value"`` (a xacro file's ``name:=value``)."""
    from pinvsc.model.xacro_files import xacro_arguments

    args = sc.section("arm").get("xacro_args", {})
    where = sc.where("arm", "xacro_args")
    if not isinstance(args, dict):
        raise ScenarioError(f'{where} must be a table, e.g. xacro_args = {{ prefix = "left_" }}')
    try:
        return xacro_arguments(args, where)
    except PinvscError as exc:
        raise ScenarioError(str(exc)) from exc


def xacro_flag(sc: ScenarioFile) -> bool | None:
    """``[arm] xacro``: true (expand as xacro), false (read as a URDF), absent: by the file's name."""
    flag = sc.section("arm").get("xacro")
    if flag is not None and not isinstance(flag, bool):
        raise ScenarioError(f"{sc.where('arm', 'xacro')} = {flag!r} must be true or false (absent: a file "
                            "named .xacro is xacro)", file=str(sc.source), section="arm", key="xacro", value=flag)
    return flag


def urdf_location(sc: ScenarioFile) -> tuple[Path, list[str]]:
    """The URDF file and package folders the scenario's ``[arm]`` names."""
    arm = sc.section("arm")
    dirs = arm.get("package_dirs", [])
    if not isinstance(dirs, list) or not all(isinstance(d, str) for d in dirs):
        raise ScenarioError(f"{sc.where('arm', 'package_dirs')} must be a list of folder names",
                            file=str(sc.source), section='arm', key='package_dirs')
    dirs = [str((sc.source.parent / d).resolve()) for d in dirs]
    return resolve_urdf(arm["urdf"], sc.source.parent, dirs, sc.where("arm", "urdf"))


def locked_joints(sc: ScenarioFile) -> tuple | dict:
    """``[arm] locked_joints``: a list of joint names, or a table ``name = position``."""
    locked = sc.section("arm").get("locked_joints", [])
    where = sc.where("arm", "locked_joints")
    if isinstance(locked, list) and all(isinstance(n, str) for n in locked):
        return tuple(locked)
    if isinstance(locked, dict):
        return {name: number(sc, "arm", f"locked_joints.{name}", v, positive=False) for name, v in locked.items()}
    raise ScenarioError(f"{where} must be a list of joint names or a table name = position")


def payload_spec(sc: ScenarioFile) -> PayloadSpec | None:
    """``[arm] payload`` checked (None: no payload, or mass 0); the frame is checked against the model when built."""
    if "payload" not in sc.section("arm"):
        return None
    spec = sc.section("arm")["payload"]
    where = lambda key: f"{sc.where('arm', f'payload.{key}')}"  # noqa: E731
    if not isinstance(spec, dict):
        raise ScenarioError(f"{sc.where('arm', 'payload')} must be a table, e.g. payload = "
                            '{ frame = "tool", mass = 0.5, offset = [0, 0, 0.02] }',
                            file=str(sc.source), section='arm', key='payload')
    for key in spec:
        if key not in PAYLOAD_KEYS:
            raise ScenarioError(f"{where(key)}: unknown key; valid: {', '.join(PAYLOAD_KEYS)}")
    for key in ("frame", "mass"):
        if key not in spec:
            raise ScenarioError(f"{where(key)} is required: "
                                + ("the frame name the payload is fixed to" if key == "frame"
                                   else f"the payload mass [kg], 0 <= mass <= {PAYLOAD_MAX_KG:g}"))
    if not isinstance(spec["frame"], str) or not spec["frame"]:
        raise ScenarioError(f"{where('frame')} = {spec['frame']!r} must be a frame name (text)")
    mass = spec["mass"]
    ok = isinstance(mass, (int, float)) and not isinstance(mass, bool) and abs(mass) < float("inf")
    if not (ok and 0 <= mass <= PAYLOAD_MAX_KG):
        raise ScenarioError(f"{where('mass')} = {mass!r} must be a finite mass [kg], "
                            f"0 <= mass <= {PAYLOAD_MAX_KG:g} (0: no payload)")
    offset = spec.get("offset", [0.0, 0.0, 0.0])
    if not (isinstance(offset, list) and len(offset) == 3):
        raise ScenarioError(f"{where('offset')} = {offset!r} must be 3 finite numbers [x, y, z] [m] in the frame")
    offset = tuple(vector(sc, "arm", "payload.offset", offset, 3))
    return PayloadSpec(spec["frame"], float(mass), offset) if mass > 0 else None


def arm_spec(sc: ScenarioFile) -> ArmSpec:
    """``[arm]`` and ``[drives]`` (their numbers are checked by :func:`check_structure`)."""
    urdf, dirs = urdf_location(sc)
    drives = sc.section("drives")
    joints = drives.get("joints", {})
    return ArmSpec(urdf=urdf, tool_frame=sc.section("arm")["tool_frame"], package_dirs=tuple(dirs),
                   xacro_args=xacro_args(sc), xacro=xacro_flag(sc), locked_joints=locked_joints(sc),
                   drives={k: float(drives[k]) for k in DRIVE_FIELDS if k in drives},
                   joint_drives={j: {k: float(v) for k, v in t.items()} for j, t in joints.items()},
                   payload=payload_spec(sc))
