"""Reading ``[path]``: its ``kind``, the keys that kind takes, and every value checked where it is read.

``kind`` names a shape of :data:`pinvsc.paths.PATHS` (``line``, ``waypoints``,
``circle``, ``poses``, ``joints``: :data:`~pinvsc.scenario.schema.PATH_KINDS`
holds the keys of each); a key of another kind is refused, naming the kind
and the keys it takes. The types and sizes are checked here, then the
path's own class checks the rest (at least 2 points, a radius > 0, a normal
that is not zero, a CSV's header, rows, unit quaternions and increasing
times), its :class:`~pinvsc.errors.ParameterError` re-raised as a
:class:`~pinvsc.errors.ScenarioError` naming the file and ``[path] KEY``.
A ``line`` is built when the arm is (its start may be the tool at ``q0``);
every other shape is built here, once (:attr:`PathSpec.shape`).
"""

from __future__ import annotations

import re
from pathlib import Path

from pinvsc.errors import ParameterError, ScenarioError
from pinvsc.scenario.schema import PATH_COMMON, PATH_KINDS, PathSpec, ScenarioFile, choice, number, vector

ORIENTATION_HELP = ("hold: the tool orientation kept constant; free: the tool position alone; "
                    "follow: the path's own rotations, poses and joints")


def path_class(sc: ScenarioFile, kind):
    """The :class:`~pinvsc.paths.Path` class ``[path] kind`` names (through ``PATHS``)."""
    from pinvsc.paths import PATHS

    if not isinstance(kind, str) or kind not in PATH_KINDS:
        raise ScenarioError(f"{sc.where('path', 'kind')} = {kind!r}; valid: {', '.join(PATH_KINDS)}")
    return PATHS.get(kind, "[path] kind")


def check_kind_keys(sc: ScenarioFile, kind: str, path: dict) -> None:
    """Every key of ``[path]`` belongs to ``kind`` (or to every kind)."""
    valid = PATH_COMMON + PATH_KINDS[kind]
    for key in path:
        if key not in valid:
            raise ScenarioError(f"{sc.where('path', key)}: not a key of kind = {kind!r}; kind = {kind!r} takes "
                                f"{', '.join(valid)}")


def key_at_fault(message: str, keys) -> str | None:
    """The key of ``keys`` the message names first (a path class's error names its argument)."""
    found = [(m.start(), key) for key in keys for m in [re.search(rf"\b{re.escape(key)}\b", message)] if m]
    return min(found)[1] if found else None


def construct_path(sc: ScenarioFile, cls, kwargs: dict):
    """``cls(**kwargs)``, its refusal a :class:`ScenarioError` naming ``[path] KEY``."""
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        raise ScenarioError(f"{sc.where('path', key_at_fault(str(exc), kwargs))}: {exc}") from None


def required(sc: ScenarioFile, path: dict, kind: str, key: str, what: str) -> None:
    if key not in path:
        raise ScenarioError(f"{sc.where('path', key)} is required for kind = {kind!r}: {what}")


def waypoints_shape(sc: ScenarioFile, cls, path: dict):
    """``kind = "waypoints"``: ``points = [[x, y, z], ...]`` and ``blend_radius`` [m]."""
    required(sc, path, "waypoints", "points", "the list of [x, y, z] points [m] the tool passes")
    pts = path["points"]
    if not isinstance(pts, list) or not all(isinstance(p, list) for p in pts):
        raise ScenarioError(f"{sc.where('path', 'points')} = {pts!r} must be a list of [x, y, z] points [m], "
                            "e.g. points = [[0.4, 0.0, 0.3], [0.4, 0.05, 0.3]]")
    kwargs = {"points": [vector(sc, "path", f"points[{i}]", p, 3) for i, p in enumerate(pts)]}
    if "blend_radius" in path:
        kwargs["blend_radius"] = number(sc, "path", "blend_radius", path["blend_radius"], positive=False)
    return construct_path(sc, cls, kwargs)


def circle_shape(sc: ScenarioFile, cls, path: dict):
    """``kind = "circle"``: ``center``, ``radius`` > 0, ``normal``, ``turns``, ``start_angle``."""
    required(sc, path, "circle", "center", "the circle's center [x, y, z] [m]")
    required(sc, path, "circle", "radius", "the circle's radius [m], > 0")
    kwargs = {"center": vector(sc, "path", "center", path["center"], 3),
              "radius": number(sc, "path", "radius", path["radius"])}
    if "normal" in path:
        kwargs["normal"] = vector(sc, "path", "normal", path["normal"], 3)
    for key in ("turns", "start_angle"):
        if key in path:
            kwargs[key] = number(sc, "path", key, path[key], positive=False)
    return construct_path(sc, cls, kwargs)


def file_shape(sc: ScenarioFile, cls, kind: str, path: dict):
    """``kind = "poses"`` or ``"joints"``: ``(shape, file)`` of the CSV ``file`` (relative to the scenario)."""
    header = "t,x,y,z,qw,qx,qy,qz (t optional)" if kind == "poses" else "t,<joint name>,... (or t,q1,q2,...)"
    required(sc, path, kind, "file", f"a CSV file with the header {header}, relative to the scenario")
    name = path["file"]
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError(f"{sc.where('path', 'file')} = {name!r} must be a file name (text), relative to "
                            "the scenario's folder")
    file = (sc.source.parent / name).expanduser().resolve()
    try:
        return cls.from_csv(file), file
    except ParameterError as exc:
        raise ScenarioError(f"{sc.where('path', 'file')} = {name!r}: {exc}") from None


def path_shape(sc: ScenarioFile, kind: str, cls, path: dict):
    """``(shape, file)``: the :class:`~pinvsc.paths.Path` of a kind other than ``line``."""
    if kind == "waypoints":
        return waypoints_shape(sc, cls, path), None
    if kind == "circle":
        return circle_shape(sc, cls, path), None
    return file_shape(sc, cls, kind, path)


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
                            f"\"{orientation}\" (which does not hold one); remove tool_rpy or set orientation = \"hold\"")
    return orientation


def path_timing(sc: ScenarioFile, path: dict, kind: str, shape) -> tuple:
    """``(duration, profile, blend)``: a timed file's are its own (None, None, the default blend)."""
    from pinvsc.paths.timing import PROFILES

    if shape is not None and shape.duration is not None:
        for key in ("duration", "profile", "blend"):
            if key in path:
                drop = " (or drop the file's t column to time it by a profile)" if kind == "poses" else ""
                raise ScenarioError(f"{sc.where('path', key)}: the {kind} file is timed (its times last "
                                    f"{shape.duration:g} s) and is followed at its times; remove {key}{drop}")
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
                            f"seconds in [0, {MAX_HOLD:g}] (0: no hold)")
    return hold


def path_spec(sc: ScenarioFile) -> PathSpec:
    """``[path]``: its kind, the kind's keys and the shared ones, every value checked."""
    path = sc.section("path")
    kind = path.get("kind", "line")
    cls = path_class(sc, kind)
    check_kind_keys(sc, kind, path)
    orientation = read_orientation(sc, path, kind, cls)
    points = {k: tuple(vector(sc, "path", k, path[k], 3)) if k in path else None
              for k in ("start", "end", "offset", "tool_rpy")}
    shape, file = None, None
    if kind == "line":
        if ("end" in path) == ("offset" in path):
            raise ScenarioError(f"{sc.where('path')}: give exactly one of end = [x, y, z] or offset = [dx, dy, dz] "
                                "[m] (kind = \"line\")")
    else:
        shape, file = path_shape(sc, kind, cls, path)
    duration, profile, blend = path_timing(sc, path, kind, shape)
    return PathSpec(**points, duration=duration, profile=profile, blend=blend,
                    q0=tuple(vector(sc, "path", "q0", path["q0"])) if "q0" in path else None,
                    hold=path_hold(sc, path), orientation=orientation, kind=kind, shape=shape,
                    file=None if file is None else Path(file))
