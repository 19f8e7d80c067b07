"""Reading ``[path]``: its ``kind``, the keys that kind takes, and every value checked where it is read.

``kind`` names a class of :data:`pinvsc.paths.PATHS` (``line``, ``waypoints``,
``circle``, ``poses``, ``joints``, a kind a plug-in registers, or
``"file.py:ClassName"``, a user's class in a file relative to the
scenario, :func:`~pinvsc.scenario.schema.plugin_class`); the class says
which keys it takes (:meth:`pinvsc.paths.Path.scenario_keys`: its
dataclass fields), and a key of another kind is refused, naming the kind
and the keys it takes. The values' types are checked here (numbers finite;
a list of numbers as long as the field's default; a list of lists a list
of [x, y, z] points), then the path's own class checks the rest (at least 2
points, a radius > 0, a normal that is not zero, a CSV's header, rows, unit
quaternions and increasing times), its :class:`~pinvsc.errors.ParameterError`
re-raised as a :class:`~pinvsc.errors.ScenarioError` naming the file and
``[path] KEY`` (the error's ``name`` field, :func:`key_at_fault`; a user's
class that raises without one gets the section named). A two-point path (the
``line``: its start may be the tool at ``q0``) is built when the arm is;
every other shape is built here, once (:attr:`PathSpec.shape`).
"""

from __future__ import annotations

from dataclasses import MISSING, fields, is_dataclass
from pathlib import Path

from pinvsc.errors import ParameterError, ScenarioError
from pinvsc.scenario.schema import (PATH_COMMON, PathSpec, ScenarioFile, choice, number, path_keys, plugin_class,
                                     vector)

ORIENTATION_HELP = ("hold: the tool orientation kept constant; free: the tool position alone; "
                    "follow: the path's own rotations, poses and joints")
POINTS = ("start", "end", "offset", "tool_rpy")  # a two-point path's points and any held orientation: [x, y, z]


def path_class(sc: ScenarioFile, kind):
    """The :class:`~pinvsc.paths.Path` class ``[path] kind`` names (through ``PATHS``, or a user's file)."""
    from pinvsc.paths import PATHS

    return plugin_class(sc, PATHS, "path", "kind", kind)


def check_kind_keys(sc: ScenarioFile, kind: str, cls, path: dict) -> None:
    """Every key of ``[path]`` belongs to ``kind`` (or to every kind); a key of no kind is unknown."""
    valid = PATH_COMMON + cls.scenario_keys()
    for key in path:
        if key not in path_keys((cls,)):
            raise ScenarioError(f"{sc.where('path', key)}: unknown key; valid: {', '.join(path_keys((cls,)))}",
                                file=str(sc.source), section='path', key=key)
        if key not in valid:
            raise ScenarioError(f"{sc.where('path', key)}: not a key of kind = {kind!r}; kind = {kind!r} takes "
                                f"{', '.join(valid)}", file=str(sc.source), section='path', key=key)


def key_at_fault(exc: Exception, keys) -> str | None:
    """The key of ``keys`` an error is about: its ``name`` field (a path class's checks fill it), or None."""
    name = getattr(exc, "name", None)
    return name if name in keys else None


def construct_path(sc: ScenarioFile, cls, kwargs: dict):
    """``cls(**kwargs)``, its refusal a :class:`ScenarioError` naming ``[path] KEY``."""
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        raise ScenarioError(f"{sc.where('path', key_at_fault(exc, kwargs))}: {exc}",
                            file=str(sc.source), section='path', key=key_at_fault(exc, kwargs)) from exc
    except TypeError as exc:  # a user's class whose constructor refuses its own fields
        raise ScenarioError(f"{sc.where('path')}: {cls.__name__} cannot be built: {exc}",
                            file=str(sc.source), section='path') from exc


def required(sc: ScenarioFile, path: dict, kind: str, key: str, what: str) -> None:
    if key not in path:
        raise ScenarioError(f"{sc.where('path', key)} is required for kind = {kind!r}: {what}",
                            file=str(sc.source), section='path', key=key)


def field_defaults(cls) -> dict:
    """A path class's constructor fields and their defaults (``MISSING``: none, required)."""
    if not is_dataclass(cls):
        return {}
    out = {}
    for f in fields(cls):
        if f.init:
            out[f.name] = f.default if f.default_factory is MISSING else f.default_factory()
    return out


def path_value(sc: ScenarioFile, key: str, value, default=MISSING):
    """One value of a path class's field, its type checked: a number finite, a list of lists a list of
    [x, y, z] points, a list of numbers as long as the default (any other value as written)."""
    if isinstance(value, list) and value and all(isinstance(v, list) for v in value):
        return [vector(sc, "path", f"{key}[{i}]", v, 3) for i, v in enumerate(value)]
    if isinstance(value, list):
        size = len(default) if isinstance(default, (tuple, list)) else None
        return vector(sc, "path", key, value, size)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return number(sc, "path", key, value, positive=False)
    return value


def field_shape(sc: ScenarioFile, cls, kind: str, path: dict):
    """The path its class's fields make: ``cls(**fields)``, a field without a default required."""
    defaults = field_defaults(cls)
    summary = (cls.__doc__ or cls.__name__).strip().splitlines()[0].replace("``", "")
    kwargs = {}
    for key in cls.scenario_arguments():
        default = defaults.get(key, MISSING)
        if default is MISSING:
            required(sc, path, kind, key, f"a field of {cls.__name__} without a default ({summary})")
        if key in path:
            kwargs[key] = path_value(sc, key, path[key], default)
    return construct_path(sc, cls, kwargs)


def file_shape(sc: ScenarioFile, cls, kind: str, path: dict):
    """A class read from a CSV: ``(shape, file)`` of the CSV ``file`` (relative to the scenario)."""
    doc = (cls.from_csv.__doc__ or "").strip().splitlines()
    required(sc, path, kind, "file", f"a CSV file relative to the scenario, read by {cls.__name__}.from_csv"
             + (f": {doc[0]}".replace("``", "") if doc else ""))
    name = path["file"]
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError(f"{sc.where('path', 'file')} = {name!r} must be a file name (text), relative to "
                            "the scenario's folder", file=str(sc.source), section='path', key='file')
    file = (sc.source.parent / name).expanduser().resolve()
    try:
        return cls.from_csv(file), file
    except ParameterError as exc:
        raise ScenarioError(f"{sc.where('path', 'file')} = {name!r}: {exc}",
                            file=str(sc.source), section='path', key='file') from exc


def path_shape(sc: ScenarioFile, kind: str, cls, path: dict):
    """``(shape, file)``: the :class:`~pinvsc.paths.Path` of a kind that is not a two-point path."""
    if cls.reads_file():
        return file_shape(sc, cls, kind, path)
    return field_shape(sc, cls, kind, path), None


def read_orientation(sc: ScenarioFile, path: dict, kind: str, cls) -> str:
    """``[path] orientation``: default ``follow`` for a path that prescribes it (poses, joints), else ``hold``."""
    from pinvsc.paths.ik import ORIENTATIONS

    orientation = path.get("orientation", "follow" if cls.oriented else "hold")
    where = sc.where("path", "orientation")
    if not isinstance(orientation, str) or orientation not in ORIENTATIONS:
        raise ScenarioError(f"{where} = {orientation!r}; valid: {', '.join(ORIENTATIONS)} ({ORIENTATION_HELP})")
    if orientation == "follow" and not cls.oriented:
        raise ScenarioError(f"{where} = 'follow': a {kind} prescribes no tool orientation to follow; valid for "
                            f"kind = {kind!r}: hold, free (or kind = \"poses\", a CSV of poses)")
    if cls.joint_space and orientation != "follow":
        raise ScenarioError(f"{where} = {orientation!r}: a joint trajectory's tool orientation is its own (the "
                            "forward kinematics of its rows): 'follow', the default; remove orientation")
    if orientation != "hold" and "tool_rpy" in path:
        raise ScenarioError(f"{sc.where('path', 'tool_rpy')}: a tool orientation with orientation = "
                            f"\"{orientation}\" (which does not hold one); remove tool_rpy or set orientation = \"hold\"",
                            file=str(sc.source), section='path', key='tool_rpy')
    return orientation


def path_timing(sc: ScenarioFile, path: dict, kind: str, shape) -> tuple:
    """``(duration, profile, blend)``: a timed file's are its own (None, None, the default blend)."""
    from pinvsc.paths.timing import PROFILES

    if shape is not None and shape.duration is not None:
        for key in ("duration", "profile", "blend"):
            if key in path:
                # a CSV of poses may leave its t column out (joint rows may not)
                drop = " (or drop the file's t column to time it by a profile)" if not shape.joint_space else ""
                raise ScenarioError(f"{sc.where('path', key)}: the {kind} file is timed (its times last "
                                    f"{shape.duration:g} s) and is followed at its times; remove {key}{drop}",
                                    file=str(sc.source), section='path', key=key)
        return None, None, 0.25
    duration = path.get("duration", "shortest")
    if duration != "shortest":
        duration = number(sc, "path", "duration", duration)
    return (duration, choice(sc, "path", "profile", path.get("profile", "trapezoid"), PROFILES),
            number(sc, "path", "blend", path.get("blend", 0.25)))


def path_hold(sc: ScenarioFile, path: dict) -> float | None:
    """``[path] hold`` [s] (None: the default rule)."""
    from pinvsc.paths.timing import MAX_HOLD

    if "hold" not in path:
        return None
    hold = number(sc, "path", "hold", path["hold"], positive=False)
    if not 0.0 <= hold <= MAX_HOLD:
        raise ScenarioError(f"{sc.where('path', 'hold')} = {path['hold']!r} must be a finite number of "
                            f"seconds in [0, {MAX_HOLD:g}] (0: no hold)",
                            file=str(sc.source), section='path', key='hold')
    return hold


def two_point_arguments(sc: ScenarioFile, cls, path: dict) -> dict:
    """A two-point path's fields besides ``start`` and ``end``, checked (``end`` xor ``offset`` is given)."""
    if ("end" in path) == ("offset" in path):
        raise ScenarioError(f"{sc.where('path')}: give exactly one of end = [x, y, z] or offset = [dx, dy, dz] "
                            f"[m] (kind = {path.get('kind', 'line')!r})", file=str(sc.source), section='path')
    defaults = field_defaults(cls)
    out = {}
    for key in cls.scenario_arguments()[2:]:
        if defaults.get(key, MISSING) is MISSING:
            required(sc, path, path.get("kind", "line"), key, f"a field of {cls.__name__} without a default")
        if key in path:
            out[key] = path_value(sc, key, path[key], defaults[key])
    return out


def path_spec(sc: ScenarioFile) -> PathSpec:
    """``[path]``: its kind, the kind's keys and the shared ones, every value checked."""
    path = sc.section("path")
    kind = path.get("kind", "line")
    cls = path_class(sc, kind)
    check_kind_keys(sc, kind, cls, path)
    orientation = read_orientation(sc, path, kind, cls)
    points = {k: tuple(vector(sc, "path", k, path[k], 3)) if k in path else None for k in POINTS}
    shape, file, arguments = None, None, {}
    if cls.two_point():
        arguments = two_point_arguments(sc, cls, path)
    else:
        shape, file = path_shape(sc, kind, cls, path)
    duration, profile, blend = path_timing(sc, path, kind, shape)
    return PathSpec(**points, duration=duration, profile=profile, blend=blend,
                    q0=tuple(vector(sc, "path", "q0", path["q0"])) if "q0" in path else None,
                    hold=path_hold(sc, path), orientation=orientation, kind=kind, shape=shape,
                    file=None if file is None else Path(file), path_type=cls, arguments=arguments)
