"""From a checked :class:`~pinvsc.scenario.Scenario` to the API's objects.

:func:`build_arm`, :func:`build_reference`, :func:`build_controller`,
:func:`sim_kwargs` and :func:`optimize_kwargs` turn the file's sections into
the arguments of :func:`pinvsc.simulate` and :func:`pinvsc.optimize`; each
value is checked against the arm (joint names, number of joints) and errors
name the section and key at fault.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pinvsc.errors import DriveError, PinvscError, ScenarioError
from pinvsc.scenario.schema import CONTROLLER_TYPES, DRIVE_FIELDS, PAPER_ARM, PAYLOAD_KEYS, PAYLOAD_MAX_KG, Scenario, choice, number, vector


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
        raise ScenarioError(f"{where} = {name!r}: no such file in {str(folder)!r}; {exc}") from None
    return urdf, dirs + pkg


def xacro_args(sc: Scenario) -> dict[str, str]:
    """``[arm] xacro_args``: a table ``name = "value"`` (a xacro file's ``name:=value``)."""
    from pinvsc.model.xacro_files import xacro_arguments

    args = sc.section("arm").get("xacro_args", {})
    where = sc.where("arm", "xacro_args")
    if not isinstance(args, dict):
        raise ScenarioError(f'{where} must be a table, e.g. xacro_args = {{ prefix = "left_" }}')
    try:
        return xacro_arguments(args, where)
    except PinvscError as exc:
        raise ScenarioError(str(exc)) from None


def urdf_location(sc: Scenario) -> tuple[Path, list[str]]:
    """The URDF file and package folders the scenario's ``[arm]`` names."""
    arm = sc.section("arm")
    dirs = arm.get("package_dirs", [])
    if not isinstance(dirs, list) or not all(isinstance(d, str) for d in dirs):
        raise ScenarioError(f"{sc.where('arm', 'package_dirs')} must be a list of folder names")
    dirs = [str((sc.source.parent / d).resolve()) for d in dirs]
    return resolve_urdf(arm["urdf"], sc.source.parent, dirs, sc.where("arm", "urdf"))


def drive_spec(sc: Scenario) -> dict | None:
    """``{"default": {field: value}, "joints": {joint: {field: value}}}`` of ``[drives]`` (None: none).

    Any subset of the fields may be given: what the scenario leaves out comes
    from the URDF's ``<transmission>`` data (the scenario wins where both give
    a field); a field neither gives is an error naming the joint.
    """
    drives = sc.section("drives")
    default = {k: drives[k] for k in DRIVE_FIELDS if k in drives}
    joints = drives.get("joints", {})
    if not default and not joints:
        return None
    return {"default": default, "joints": joints}


def payload_spec(sc: Scenario) -> dict | None:
    """``[arm] payload`` checked: ``{"frame", "mass" [kg], "offset" [m]}``, or None (no payload or mass 0).

    The frame is checked against the model in :func:`build_arm`.
    """
    if "payload" not in sc.section("arm"):
        return None
    spec = sc.section("arm")["payload"]
    where = lambda key: f"{sc.where('arm', f'payload.{key}')}"  # noqa: E731
    if not isinstance(spec, dict):
        raise ScenarioError(f"{sc.where('arm', 'payload')} must be a table, e.g. payload = "
                            '{ frame = "tool", mass = 0.5, offset = [0, 0, 0.02] }')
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
    ok = isinstance(mass, (int, float)) and not isinstance(mass, bool) and np.isfinite(mass)
    if not (ok and 0 <= mass <= PAYLOAD_MAX_KG):
        raise ScenarioError(f"{where('mass')} = {mass!r} must be a finite mass [kg], "
                            f"0 <= mass <= {PAYLOAD_MAX_KG:g} (0: no payload)")
    offset = spec.get("offset", [0.0, 0.0, 0.0])
    if not (isinstance(offset, list) and len(offset) == 3):
        raise ScenarioError(f"{where('offset')} = {offset!r} must be 3 finite numbers [x, y, z] [m] in the frame")
    offset = vector(sc, "arm", "payload.offset", offset, 3)
    return {"frame": spec["frame"], "mass": float(mass), "offset": offset} if mass > 0 else None


def add_payload(sc: Scenario, arm):
    """``arm`` with the ``[arm] payload`` point mass (itself when there is none)."""
    import difflib

    spec = payload_spec(sc)
    if spec is None:
        return arm
    frames = [f.name for f in arm.model.frames]
    if spec["frame"] not in frames:
        near = difflib.get_close_matches(spec["frame"], frames, n=5, cutoff=0.5)
        raise ScenarioError(f"{sc.where('arm', 'payload.frame')} = {spec['frame']!r}: no such frame in the model; "
                            + (f"nearest: {', '.join(near)}" if near else f"frames: {', '.join(frames)}"))
    return arm.perturbed(payload_kg=spec["mass"], payload_frame=spec["frame"], payload_offset=spec["offset"])


def build_arm(sc: Scenario):
    """The :class:`~pinvsc.Robot` of ``[arm]`` and ``[drives]``, with ``[arm] payload`` added."""
    from pinvsc.model.loading import build_model
    from pinvsc.model.robot import load_robot

    urdf, dirs = urdf_location(sc)
    xargs = xacro_args(sc)
    arm = sc.section("arm")
    locked = arm.get("locked_joints", [])
    if not isinstance(locked, (list, dict)):
        raise ScenarioError(f"{sc.where('arm', 'locked_joints')} must be a list of joint names or a table "
                            "name = position")
    locked_names = locked if isinstance(locked, list) else list(locked)
    names = [n for n in list(build_model(urdf, dirs, xargs)[0].names)[1:] if n not in locked_names]
    spec = drive_spec(sc) or {"default": {}, "joints": {}}
    for jname, table in spec["joints"].items():
        if jname not in names:
            raise ScenarioError(f"{sc.where('drives.joints', jname)}: no such driven joint; joints: "
                                f"{', '.join(names)}")
        unknown = sorted(set(table) - set(DRIVE_FIELDS)) if isinstance(table, dict) else ["(not a table)"]
        if unknown:
            raise ScenarioError(f"{sc.where('drives.joints', jname)}: unknown keys {unknown}; valid: "
                                f"{', '.join(DRIVE_FIELDS)}")
    drives = {n: {**spec["default"], **spec["joints"].get(n, {})} for n in names}
    drives = {n: d for n, d in drives.items() if d}
    try:
        robot = load_robot(urdf, tool_frame=arm["tool_frame"], drives=drives or None,
                           locked_joints=locked or None, package_dirs=dirs, sim_settings=None,
                           drive_label="scenario", xacro_args=xargs)
    except DriveError as exc:
        if "has no drive value" not in str(exc):
            raise
        raise ScenarioError(f"{sc.source.name}: {exc}; a scenario with auto drives: `pinvsc init --urdf FILE "
                            "--tool-frame NAME --drives auto`") from None
    return add_payload(sc, robot)


def start_posture(sc: Scenario, arm) -> np.ndarray | None:
    path = sc.section("path")
    if "q0" not in path:
        return None
    return np.array(vector(sc, "path", "q0", path["q0"], arm.nv))


def build_reference(sc: Scenario, arm):
    """The tool line of ``[path]`` (IK from ``q0``, orientation held or free), timed by ``duration``."""
    import pinocchio as pin

    from pinvsc.paths.reference import PROFILES, line_reference, shortest_duration

    path = sc.section("path")
    q0 = start_posture(sc, arm)
    start = (np.array(vector(sc, "path", "start", path["start"], 3)) if "start" in path
             else arm.tool_position(arm.neutral() if q0 is None else q0))
    if ("end" in path) == ("offset" in path):
        raise ScenarioError(f"{sc.where('path')}: give exactly one of end = [x, y, z] or offset = [dx, dy, dz] [m]")
    end = (np.array(vector(sc, "path", "end", path["end"], 3)) if "end" in path
           else start + np.array(vector(sc, "path", "offset", path["offset"], 3)))
    profile = choice(sc, "path", "profile", path.get("profile", "trapezoid"), PROFILES)
    blend = number(sc, "path", "blend", path.get("blend", 0.25))
    rotation = None
    orientation = path_orientation(sc)
    if "tool_rpy" in path:
        rotation = pin.rpy.rpyToMatrix(*vector(sc, "path", "tool_rpy", path["tool_rpy"], 3))
    duration = path.get("duration", "shortest")
    kw = dict(profile=profile, blend=blend, q0=q0, rotation=rotation, orientation=orientation)
    if duration == "shortest":
        duration = shortest_duration(arm, start, end, **kw)
    else:
        duration = number(sc, "path", "duration", duration)
    return line_reference(arm, start, end, duration, hold=path_hold(sc), **kw)


def path_orientation(sc: Scenario) -> str:
    """``[path] orientation``: ``"hold"`` (default) or ``"free"`` (:data:`pinvsc.paths.reference.ORIENTATIONS`)."""
    from pinvsc.paths.reference import ORIENTATIONS

    path = sc.section("path")
    value = path.get("orientation", "hold")
    if not isinstance(value, str) or value not in ORIENTATIONS:
        raise ScenarioError(f"{sc.where('path', 'orientation')} = {value!r}; valid: {', '.join(ORIENTATIONS)} "
                            "(hold: the tool orientation kept constant; free: the tool position alone)")
    if value == "free" and "tool_rpy" in path:
        raise ScenarioError(f"{sc.where('path', 'tool_rpy')}: a tool orientation with orientation = \"free\" "
                            "(which does not hold one); remove tool_rpy or set orientation = \"hold\"")
    return value


def path_hold(sc: Scenario) -> float | None:
    """``[path] hold`` [s] in [0, 1e6] (None: the default rule, :func:`pinvsc.paths.reference.default_hold`)."""
    from pinvsc.paths.reference import MAX_HOLD

    path = sc.section("path")
    if "hold" not in path:
        return None
    hold = number(sc, "path", "hold", path["hold"], positive=False)
    if not 0.0 <= hold <= MAX_HOLD:
        raise ScenarioError(f"{sc.where('path', 'hold')} = {path['hold']!r} must be a finite number of seconds "
                            f"in [0, {MAX_HOLD:g}] (0: no hold)")
    return hold


def controller_class(sc: Scenario, kind):
    """The class ``[controller] type`` names: a built-in name, ``"file.py:ClassName"`` (relative to the
    scenario's folder) or ``"module:ClassName"`` (an importable module)."""
    from pinvsc.control import SCENARIO_NAMES
    from pinvsc.control.registry import class_from_file, resolve_class

    valid = CONTROLLER_TYPES + ("path/to/file.py:ClassName",)
    if not isinstance(kind, str) or (kind not in SCENARIO_NAMES and ":" not in kind):
        choice(sc, "controller", "type", kind, valid)  # raises, listing the valid types
    if kind in SCENARIO_NAMES:
        return SCENARIO_NAMES[kind]
    module, _, qualname = kind.rpartition(":")
    try:
        if module.endswith(".py"):
            return class_from_file((sc.source.parent / module).expanduser(), qualname)
        return resolve_class({"class": kind})
    except PinvscError as exc:
        raise ScenarioError(f"{sc.where('controller', 'type')} = {kind!r}: {exc}") from None


def _controller_value(sc: Scenario, cls, key: str, value):
    from pinvsc.control import VSC

    if key == "switch" and issubclass(cls, VSC):
        return choice(sc, "controller", key, value, ("sat", "sign"))
    if key not in cls.params:  # another field of a user class: as written, the class checks it
        return value
    if isinstance(value, list):
        return np.array(vector(sc, "controller", key, value))
    return number(sc, "controller", key, value, positive=False)


def build_controller(sc: Scenario):
    """The controller of ``[controller]`` (``type`` and its parameters)."""
    from dataclasses import fields, is_dataclass

    spec = sc.section("controller")
    cls = controller_class(sc, spec.pop("type", "vsc"))
    extra = [f.name for f in fields(cls) if f.name not in cls.params] if is_dataclass(cls) else []
    valid = list(cls.params) + extra
    kwargs = {}
    for key, value in spec.items():
        if key not in valid:
            raise ScenarioError(f"{sc.where('controller', key)}: not a parameter of {cls.__name__}; "
                                f"valid: {', '.join(valid)}")
        kwargs[key] = _controller_value(sc, cls, key, value)
    try:
        return cls(**kwargs)
    except PinvscError as exc:
        raise ScenarioError(f"{sc.where('controller')}: {exc}") from None
    except TypeError as exc:
        raise ScenarioError(f"{sc.where('controller')}: {cls.__name__} cannot be built: {exc}") from None


def sim_kwargs(sc: Scenario) -> dict:
    """``[simulation]`` as keyword arguments of :func:`pinvsc.simulate` (unset keys: the arm's own)."""
    spec = sc.section("simulation")
    out = {}
    for key, integer, positive in (("sample_period", False, True), ("substeps", True, True),
                                   ("delay", True, False), ("horizon", False, True),
                                   ("dynamics_every", True, True)):
        if key in spec:
            out[key] = number(sc, "simulation", key, spec[key], positive=positive, integer=integer)
    return out


def optimize_kwargs(sc: Scenario) -> dict:
    """``[optimize]`` as keyword arguments of :func:`pinvsc.optimize` (``maxiter``, ``seed``,
    ``basin_check``, ``popsize`` in ``options``, ``demand_mm`` as the ``ew_max_mm`` constraint)."""
    from pinvsc.sim.integrals import criteria
    from pinvsc.tuning.search import LAYOUTS, METHODS, SPACES

    spec = sc.section("optimize")
    out = {}
    for key, valid in (("criterion", criteria()), ("space", SPACES), ("layout", LAYOUTS), ("method", METHODS)):
        if key in spec:
            out[key] = choice(sc, "optimize", key, spec[key], valid)
    options = {key: number(sc, "optimize", key, spec[key], positive=key in ("maxiter", "popsize"), integer=True)
               for key in ("maxiter", "seed", "basin_check", "popsize") if key in spec}
    if options:
        out["options"] = options
    for key in ("bounds", "constraints"):
        if key in spec and not isinstance(spec[key], dict):
            raise ScenarioError(f"{sc.where('optimize', key)} must be a table, e.g. {key} = "
                                + ("{ lam = [1, 200] }" if key == "bounds" else "{ effort_ratio_max = 1.0 }"))
    if "bounds" in spec:
        out["bounds"] = {k: tuple(vector(sc, "optimize", f"bounds.{k}", v, 2)) for k, v in spec["bounds"].items()}
    out.update(_constraints(sc, spec))
    if "default_constraints" in spec:
        if not isinstance(spec["default_constraints"], bool):
            raise ScenarioError(f"{sc.where('optimize', 'default_constraints')} = {spec['default_constraints']!r} "
                                "must be true or false")
        out["default_constraints"] = spec["default_constraints"]
    if "tune" in spec:
        if not isinstance(spec["tune"], list) or not all(isinstance(t, str) for t in spec["tune"]):
            raise ScenarioError(f"{sc.where('optimize', 'tune')} must be a list of parameter names")
        out["tune"] = list(spec["tune"])
    return out


def _constraints(sc: Scenario, spec: dict) -> dict:
    """``[optimize] constraints`` (``metric = limit`` or ``false``: that default off) and ``demand_mm``."""
    from pinvsc.sim.integrals import criteria
    from pinvsc.tuning.objective import CONSTRAINABLE

    cons = {}
    for key, value in spec.get("constraints", {}).items():
        if key not in CONSTRAINABLE + criteria():
            raise ScenarioError(f"{sc.where('optimize', f'constraints.{key}')}: unknown metric; valid: "
                                f"{', '.join(CONSTRAINABLE + criteria())}")
        cons[key] = None if value is False else number(sc, "optimize", f"constraints.{key}", value)
    if "demand_mm" in spec:
        cons["ew_max_mm"] = number(sc, "optimize", "demand_mm", spec["demand_mm"])
    return {"constraints": cons} if cons else {}
