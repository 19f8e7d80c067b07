"""Scenario files: an arm, a tool path, a controller and how to tune it, in one TOML file.

A scenario is what the command line runs (``pinvsc simulate SCENARIO``,
``optimize``, ``landscape``, ``animate``); ``pinvsc init`` writes one for any
URDF, and the paper's study is the bundled ``scenarios/paper_arm.toml``. The
format is in docs/bring-your-own-arm.md. Here are the sections and keys and
the typed sections a file is read into, once (:class:`ArmSpec`,
:class:`PathSpec`, :class:`OptimizeSpec`; the controller, the
:class:`~pinvsc.SimSettings` fields and the :class:`~pinvsc.Sensor` are the
API's own objects), held by :class:`pinvsc.Scenario`
(:mod:`pinvsc.scenario.spec`). Every key and value is checked where the file
is read (:mod:`pinvsc.scenario.files`), so a typo is an error naming the
section, the key and the valid choices, never a stray exception later.

Sections and keys (all optional except ``[arm] urdf``, ``[arm] tool_frame``
and a path end)::

    [arm]        urdf (a URDF or xacro file), package_dirs, tool_frame, locked_joints,
                 xacro_args = { name = "value" } (a xacro file's name:=value),
                 xacro = true (expand a file not named .xacro as xacro),
                 payload = { frame, mass [kg], offset [m] in the frame }
    [drives]     the DCMotor fields for every joint, and
    [drives.joints.NAME]  per-joint overrides of any of them
    [path]       kind (a PATHS kind: line | waypoints | circle | poses | joints, or one
                 a plug-in registers, or "file.py:ClassName", a user Path class, the file
                 relative to the scenario; default line), the kind's keys (its
                 Path.scenario_keys(): line start, end | offset, tool_rpy;
                 waypoints points, blend_radius, tool_rpy; circle center, radius,
                 normal, start_angle, turns, tool_rpy; poses and joints file, a
                 CSV relative to the scenario), and for every kind duration (s or
                 "shortest"; none for a timed file), profile, blend, q0, hold (s
                 after the path; default max(1 s, 25 % of the duration)),
                 orientation (hold | free | follow)
    [controller] type (a CONTROLLERS name: vsc | pd | super-twisting, or "file.py:ClassName", a user
                 class, the file relative to the scenario), and the
                 controller's parameters (lam, gamma, ...)
    [simulation] sample_period, substeps, delay, horizon, dynamics_every, pose_length,
                 feedforward (none | gravity | model), chattering_band (share of U_max)
    [sensor]     type (encoder | a registered sensor | "file.py:ClassName", a user
                 SensorModel, the file relative to the scenario; default encoder)
                 and its fields: for the encoder counts_per_rev, velocity (exact |
                 difference | filtered), cutoff_hz, noise_std, seed (default the
                 perfect sensor)
    [optimize]   criterion, space, layout, method, maxiter, seed, bounds,
                 constraints (metric = limit, or false to switch a default
                 off), demand_mm, default_constraints, tune, basin_check, start_scan, popsize
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from pinvsc.errors import PinvscError, ScenarioError, shown
from pinvsc.optin import OptIn

DRIVE_FIELDS = ("gear_ratio", "rotor_inertia", "resistance", "inductance", "torque_constant",
                "back_emf_constant", "voltage_limit")
# The sections and their keys; "path", "controller" and "sensor" take the keys of the class they name, read
# from its registry (pinvsc.plugins.Registry): a [path] kind's Path.scenario_keys(), a law's parameters, a
# sensor's fields (SECTIONS, PATH_KINDS and CONTROLLER_TYPES below are computed views of them).
SECTION_KEYS = {
    "arm": ("urdf", "package_dirs", "tool_frame", "locked_joints", "payload", "xacro_args", "xacro"),
    "drives": DRIVE_FIELDS + ("joints",),
    "path": None,  # kind + the kind's keys (Path.scenario_keys) + PATH_COMMON, checked by path_section
    "controller": None,  # type + the chosen controller's parameters, checked against it
    "simulation": ("sample_period", "substeps", "delay", "horizon", "dynamics_every", "pose_length",
                   "feedforward", "chattering_band"),
    "sensor": None,  # type + the chosen sensor's fields, checked against it
    "optimize": ("criterion", "space", "layout", "method", "maxiter", "seed", "bounds", "constraints",
                 "tune", "basin_check", "start_scan", "popsize", "demand_mm", "default_constraints"),
}
PATH_COMMON = ("kind", "duration", "profile", "blend", "q0", "hold", "orientation")  # the keys of every kind
USER_CLASS = "path/to/file.py:ClassName"  # a user's class, the file relative to the scenario
PAYLOAD_KEYS = ("frame", "mass", "offset")  # [arm] payload = { frame = "...", mass = KG, offset = [x, y, z] }
PAYLOAD_MAX_KG = 1e4  # a payload heavier than this is a typo (grams for kilograms), not a load
PAPER_ARM = "paper_arm"  # [arm] urdf = "paper_arm": the bundled arm


def path_kinds():
    """``[path] kind`` -> the keys of that kind (:meth:`pinvsc.paths.Path.scenario_keys`), a live view of
    ``PATHS``' scenario names (a kind registered later shows at once)."""
    from pinvsc.paths.protocol import PATHS

    return PATHS.scenario_names(lambda cls: cls.scenario_keys())


def path_keys(kinds=None) -> tuple[str, ...]:
    """Every ``[path]`` key of the registered kinds (and ``kinds``, classes), then the keys every kind takes."""
    out = [k for keys in path_kinds().values() for k in keys] + [k for c in kinds or () for k in c.scenario_keys()]
    return tuple(dict.fromkeys(out + list(PATH_COMMON)))


def __getattr__(name: str):
    """``SECTIONS``, ``PATH_KINDS`` and ``CONTROLLER_TYPES``: views computed from the registries."""
    if name == "SECTIONS":
        return {**SECTION_KEYS, "path": path_keys()}
    if name == "PATH_KINDS":
        return path_kinds()
    if name == "CONTROLLER_TYPES":
        from pinvsc.control import CONTROLLERS

        return tuple(CONTROLLERS.scenario_names())
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def plugin_class(sc: ScenarioFile, registry, section: str, key: str, value):
    """The class ``[section] key = value`` names in ``registry`` (a :class:`pinvsc.plugins.Registry`).

    ``value``: a scenario name of the registry (``vsc``, ``encoder``, ``circle``, or one a plug-in
    registered), ``"module:ClassName"`` (a registered class, or one of an opted-in module), or
    ``"file.py:ClassName"``: the user's Python file, relative to the scenario's folder, loaded here
    when the caller opted into it (``--plugin``, ``plugins=``: ``sc.plugins``, :mod:`pinvsc.optin`),
    else a :class:`~pinvsc.errors.NotOptedIn` (as the cause of the ScenarioError). This is the one
    place a scenario loads user code (through :meth:`~pinvsc.plugins.Registry.class_from_file`).
    """
    if isinstance(value, str) and ":" not in value and registry.lookup(value) is not None:
        return registry.lookup(value)  # a scenario name or a class name
    if not isinstance(value, str) or ":" not in value:
        choice(sc, section, key, value, list(registry.scenario_names()) + [USER_CLASS])  # raises, naming the choices
    module, _, qualname = value.rpartition(":")
    try:
        if module.endswith(".py"):
            return registry.class_from_file(opted_in_file(sc, section, key, module), qualname)
        return registry.resolve({"class": value}, sc.plugins)
    except PinvscError as exc:
        raise ScenarioError(f"{sc.where(section, key)} = {shown(value)}: {exc}",
                            file=str(sc.source), section=section, key=key) from exc


def opted_in_file(sc: ScenarioFile, section: str, key: str, name: str) -> Path:
    """The Python file ``[section] key`` names (relative to the scenario), if the caller opted into it."""
    from pinvsc.errors import NotOptedIn
    from pinvsc.optin import how_to_opt_in

    file = (sc.source.parent / name).expanduser()
    if not sc.plugins.allows_file(file):
        shown_file = str(Path(os.path.realpath(file)))
        raise NotOptedIn(f"the Python file {shown_file!r} is not opted in; pinvsc runs no code a scenario names "
                         f"by itself: {how_to_opt_in(shown_file)}", name=f"[{section}] {key}", value=name,
                         file=shown_file)
    return file


def bundled_scenario(name: str = "paper_arm") -> Path:
    """Path of a scenario shipped with pinvsc (``scenarios/NAME.toml``)."""
    return Path(str(resources.files("pinvsc").joinpath("scenarios", f"{name}.toml")))


@dataclass
class ScenarioFile:
    """A scenario file as read: its TOML tables, command-line overrides applied (not yet checked).

    Attributes:
        source: the file it came from (relative paths in it are relative to
            its folder).
        data: the sections as read, with command-line overrides applied.
        plugins: the user code the caller opted into (:class:`pinvsc.optin.OptIn`): the only Python
            files and modules its ``"file.py:Class"`` and ``"module:Class"`` values may load.
    """

    source: Path
    data: dict = field(default_factory=dict)
    plugins: OptIn = field(default_factory=OptIn)

    def section(self, name: str) -> dict:
        return dict(self.data.get(name, {}))

    def where(self, section: str, key: str | None = None) -> str:
        return where(self.source, section, key)


def where(source: Path, section: str, key: str | None = None) -> str:
    """``"FILE: [section] key"``, how every scenario error names its value."""
    return f"{Path(source).name}: [{section}]" + (f" {key}" if key else "")


@dataclass(frozen=True)
class PayloadSpec:
    """``[arm] payload``: a point mass [kg] at ``offset`` [m] in ``frame`` (checked against the model when built)."""

    frame: str
    mass: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ArmSpec:
    """``[arm]`` and ``[drives]``, checked: what :func:`pinvsc.scenario.build.build_arm` loads.

    Attributes:
        urdf: the URDF or xacro file (resolved: a path, ``paper_arm`` or an
            example-robot-data name); package_dirs: where ``package://`` is resolved.
        tool_frame, xacro_args: the tool frame and a xacro file's ``name:=value`` arguments.
        xacro: ``[arm] xacro``: expand the file as xacro (True) or read it as
            a URDF (False) whatever its name; None: by its name (``.xacro``).
        locked_joints: names, or ``{name: position}``; empty: none.
        drives: the ``[drives]`` fields every joint gets; joint_drives:
            ``[drives.joints.NAME]`` overrides (joint names checked when built).
        payload: ``[arm] payload`` (None: none, or mass 0).
    """

    urdf: Path
    tool_frame: str
    package_dirs: tuple[str, ...] = ()
    xacro_args: dict = field(default_factory=dict)
    xacro: bool | None = None
    locked_joints: tuple | dict = ()
    drives: dict = field(default_factory=dict)
    joint_drives: dict = field(default_factory=dict)
    payload: PayloadSpec | None = None


@dataclass(frozen=True)
class PathSpec:
    """``[path]``, checked: a tool path of one ``kind`` (sizes against the arm, IK and timing when built).

    ``path_type``: the :class:`~pinvsc.paths.Path` class ``kind`` names (in
    ``PATHS``, or a user's file). A two-point path (``kind`` ``"line"``,
    :meth:`~pinvsc.paths.Path.two_point`): ``end`` and ``offset``, exactly
    one is given; ``start`` None: the tool at ``q0`` (or the neutral
    posture); ``arguments`` its other fields; it is built with the arm. Any
    other kind: ``shape``, the path its keys make (checked by the path's
    class when the file is read; ``file`` the CSV of a class read from one,
    ``poses`` and ``joints``, resolved). ``duration`` a time [s], ``"shortest"``, or None
    for a timed file (its times; ``profile`` None then); ``hold`` None: the
    default rule; ``tool_rpy`` None: the start orientation.
    """

    start: tuple[float, ...] | None = None
    end: tuple[float, ...] | None = None
    offset: tuple[float, ...] | None = None
    duration: float | str | None = "shortest"
    profile: str | None = "trapezoid"
    blend: float = 0.25
    q0: tuple[float, ...] | None = None
    tool_rpy: tuple[float, float, float] | None = None
    hold: float | None = None
    orientation: str = "hold"
    kind: str = "line"
    shape: object = None  # the pinvsc.paths.Path of a kind that is not a two-point path
    file: Path | None = None
    path_type: type | None = None  # the Path class of kind (None: the Line)
    arguments: dict = field(default_factory=dict)  # a two-point path's other fields


@dataclass(frozen=True)
class OptimizeSpec:
    """``[optimize]``, checked: the keyword arguments of :func:`pinvsc.optimize` the file gives.

    ``kwargs`` holds only the keys the file sets (``constraints`` with
    ``demand_mm`` folded in as ``ew_max_mm``); ``demand_mm`` is the file's
    tracking demand [mm] (None: the default).
    """

    kwargs: dict = field(default_factory=dict)
    demand_mm: float | None = None

    @property
    def bounds(self) -> dict:
        return dict(self.kwargs.get("bounds", {}))


def check_structure(sc: ScenarioFile) -> None:
    """Known sections and keys, with the types each key takes."""
    for name, value in sc.data.items():
        if name not in SECTION_KEYS:
            raise ScenarioError(f"{sc.source.name}: unknown section [{name}]; valid: "
                                f"{', '.join(f'[{s}]' for s in SECTION_KEYS)}")
        if not isinstance(value, dict):
            raise ScenarioError(f"{sc.source.name}: {name} must be a section [{name}], not a value")
        keys = SECTION_KEYS[name]
        if keys is not None:
            for key in value:
                if key not in keys:
                    raise ScenarioError(f"{sc.where(name, key)}: unknown key; valid: {', '.join(keys)}",
                                        file=str(sc.source), section=name, key=key)
    arm = sc.section("arm")
    for key in ("urdf", "tool_frame"):
        if not isinstance(arm.get(key), str) or not arm.get(key):
            raise ScenarioError(f"{sc.where('arm', key)} is required: a text value",
                                file=str(sc.source), section='arm', key=key)
    drives = sc.section("drives")
    for key in DRIVE_FIELDS:
        if key in drives:
            drive_number(sc, "drives", key, drives[key])
    joints = drives.get("joints", {})
    if not isinstance(joints, dict):
        raise ScenarioError(f"{sc.where('drives', 'joints')}: give [drives.joints.NAME] tables",
                            file=str(sc.source), section='drives', key='joints')
    for jname, spec in joints.items():
        if not isinstance(spec, dict):
            raise ScenarioError(f"{sc.where('drives.joints', jname)}: give a table of drive fields",
                                file=str(sc.source), section='drives.joints', key=jname)
        for key, value in spec.items():
            if key not in DRIVE_FIELDS:
                raise ScenarioError(f"{sc.where(f'drives.joints.{jname}', key)}: unknown key; valid: "
                                    f"{', '.join(DRIVE_FIELDS)}",
                                    file=str(sc.source), section=f'drives.joints.{jname}', key=key)
            drive_number(sc, f"drives.joints.{jname}", key, value)


def drive_number(sc: ScenarioFile, section: str, key: str, value) -> float:
    """A drive field's value by the drives' own rules (:func:`pinvsc.model.drives.check_drive_field`)."""
    from pinvsc.errors import DriveError
    from pinvsc.model.drives import check_drive_field

    value = number(sc, section, key, value, positive=False)
    try:
        return check_drive_field(key, value)
    except DriveError as exc:
        raise ScenarioError(f"{sc.where(section, key)} = {shown(value)}: {exc}",
                            file=str(sc.source), section=section, key=key) from exc


def number(sc: ScenarioFile, section: str, key: str, value, positive: bool = True, integer: bool = False):
    """``value`` as a finite float (or int), else :class:`ScenarioError` naming the key."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and integer:
        ok = float(value).is_integer()
    if ok and positive:
        ok = value > 0
    if not ok:
        kind = "a whole number" if integer else "a finite number"
        raise ScenarioError(f"{sc.where(section, key)} = {shown(value)} must be {kind}"
                            + (" > 0" if positive else ""), file=str(sc.source), section=section, key=key)
    return int(value) if integer else float(value)


def vector(sc: ScenarioFile, section: str, key: str, value, size: int | None = None) -> list[float]:
    """A list of finite numbers (of length ``size``), else :class:`ScenarioError`."""
    if not isinstance(value, list):
        raise ScenarioError(f"{sc.where(section, key)} = {shown(value)} must be a list of numbers",
                            file=str(sc.source), section=section, key=key)
    out = [number(sc, section, key, v, positive=False) for v in value]
    if size is not None and len(out) != size:
        raise ScenarioError(f"{sc.where(section, key)} has {len(out)} values; give {size}",
                            file=str(sc.source), section=section, key=key)
    return out


def choice(sc: ScenarioFile, section: str, key: str, value, valid) -> str:
    if value not in valid:
        raise ScenarioError(f"{sc.where(section, key)} = {shown(value)}; valid: {', '.join(map(str, valid))}",
                            file=str(sc.source), section=section, key=key)
    return value
