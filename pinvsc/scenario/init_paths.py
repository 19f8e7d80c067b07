"""The tool paths ``pinvsc init --path`` writes, each feasible from the start posture ``q0``, and their ``[path]`` text.

``line`` (the default) is :func:`pinvsc.scenario.starter.default_line`'s
short straight line. ``circle``: a 4 cm radius circle through the tool's
position at ``q0``, in 2 s (or twice the shortest duration the velocity
limits allow, when that is longer); ``square``: a 4 cm square of waypoints
from the tool's position, closed (5 points: back to the first), its corners
rounded within ``blend_radius = 5 mm``, in twice the shortest duration
(at least 1 s), as the line. Both lie in a plane square to a world axis,
chosen the way the line's direction is: the axes in the order of
:data:`DIRECTIONS` (y, x, z), and in each plane the side the shape lies on
(the circle's center, the square's first side) in that order too; the
first the tool can follow with its orientation held (then, none feasible,
free; free from the start for fewer than 6 moving joints), without a
singularity and inside the limits.
"""

from __future__ import annotations

import math

import numpy as np

from pinvsc.errors import PinvscError, ScenarioError

DIRECTIONS = {"+y": (0, 1, 0), "-y": (0, -1, 0), "+x": (1, 0, 0), "-x": (-1, 0, 0),
              "+z": (0, 0, 1), "-z": (0, 0, -1)}
INIT_PATHS = ("line", "circle", "square")  # pinvsc init --path
CIRCLE_RADIUS = 0.04  # [m]
CIRCLE_DURATION = 2.0  # [s], at least
SQUARE_SIDE = 0.04  # [m]
SQUARE_BLEND = 0.005  # [m] the corners' blend_radius
SQUARE_CORNERS = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], dtype=float)  # in (side a, side b) units
ORIENTATION_NOTE = {"hold": "the tool orientation kept from the start all along the line",
                    "free": "the tool position alone; the orientation follows"}


def path_orientation(arm) -> str:
    """The orientation ``init`` first tries: ``"free"`` for fewer than 6 moving joints, else ``"hold"``."""
    return "free" if arm.nv < 6 else "hold"


def toml_value(v) -> str:
    """``v`` (text, a number, a list, a table) as a TOML value, as ``init`` writes it."""
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    return repr(float(v)) if isinstance(v, (float, np.floating)) else str(v)


def plane_axes() -> list[tuple[str, np.ndarray, list[str]]]:
    """``(axis, normal, in-plane directions)``: the world axes in the order of :data:`DIRECTIONS`, each
    with the directions square to it, in that order."""
    axes = list(dict.fromkeys(name[1] for name in DIRECTIONS))
    return [(axis, np.array(DIRECTIONS[f"+{axis}"], dtype=float), [n for n in DIRECTIONS if n[1] != axis])
            for axis in axes]


def circle_candidates(p0, radius: float = CIRCLE_RADIUS):
    """``(label, Circle)`` through ``p0`` (the start), in the module's order; the center rounded to 1 um."""
    from pinvsc.paths import Circle

    for axis, normal, inplane in plane_axes():
        for name in inplane:
            d = np.array(DIRECTIONS[name], dtype=float)
            center = np.round(p0 + radius * d, 6)
            e1, e2, _ = Circle(center, radius, normal).plane
            angle = float(np.arctan2(-d @ e2, -d @ e1))  # p(0) = center - radius d: the tool's position
            yield f"plane square to {axis}, center {name} of the start", Circle(center, radius, normal, angle)


def square_candidates(p0, side: float = SQUARE_SIDE, blend: float = SQUARE_BLEND):
    """``(label, Waypoints)``: the closed square from ``p0``, first side along a in-plane direction ``a``,
    second along ``normal x a``, in the module's order; the points rounded to 1 um."""
    from pinvsc.paths import Waypoints

    for axis, normal, inplane in plane_axes():
        for name in inplane:
            a = np.array(DIRECTIONS[name], dtype=float)
            sides = side * np.stack([a, np.cross(normal, a)])
            points = np.round(p0 + SQUARE_CORNERS @ sides, 6)
            yield f"plane square to {axis}, first side {name}", Waypoints(points, blend)


def round_duration(t_min: float, floor: float) -> float:
    """Twice ``t_min`` [s] rounded up to 0.1 s, at least ``floor``."""
    return max(floor, math.ceil(20 * t_min) / 10)


def timed_reference(arm, path, q0, orientation: str, floor: float):
    """``path``'s reference from ``q0`` in :func:`round_duration` of its shortest duration (limits checked)."""
    from pinvsc.paths.reference import path_reference

    shortest = path_reference(arm, path, "shortest", q0=q0, orientation=orientation, check=False)
    return path_reference(arm, path, round_duration(shortest.duration, floor), q0=q0, orientation=orientation)


def default_shape(arm, q0, kind: str, orientation: str | None = None):
    """``(label, reference)`` of the first feasible ``"circle"`` or ``"square"`` from ``q0`` (module doc).

    ``orientation`` (default :func:`path_orientation`): ``"hold"`` tries every
    candidate with the tool orientation held, then every one with it free.
    """
    if kind not in ("circle", "square"):
        raise ScenarioError(f"--path {kind!r}; valid: {', '.join(INIT_PATHS)}")
    orientation = orientation or path_orientation(arm)
    p0 = arm.tool_position(q0)
    cands = list(circle_candidates(p0) if kind == "circle" else square_candidates(p0))
    floor = CIRCLE_DURATION if kind == "circle" else 1.0
    tried = []
    for mode in (["hold", "free"] if orientation == "hold" else ["free"]):
        for label, path in cands:
            try:
                return label, timed_reference(arm, path, q0, mode, floor)
            except PinvscError as exc:
                tried.append(f"{label} ({mode}): {exc}")
    size = f"{CIRCLE_RADIUS * 100:g} cm radius circle" if kind == "circle" else f"{SQUARE_SIDE * 100:g} cm square"
    raise ScenarioError(f"no {size} from q0 = {np.round(q0, 4).tolist()} is feasible (try another --q0); "
                        + "; ".join(tried))


def orientation_note(orientation: str, kind: str = "line") -> str:
    """:data:`ORIENTATION_NOTE`, said of the path ``init`` writes."""
    note = ORIENTATION_NOTE[orientation]
    return note if kind == "line" else note.replace("the line", "the path")


def path_summary(kind: str, label: str, length: float | None = None) -> str:
    """What ``init`` says it wrote: ``"tool line 0.08 m along +y"``, the circle's radius, the square's side."""
    return {"line": f"tool line {0.08 if length is None else length} m along {label}",
            "circle": f"tool circle of radius {CIRCLE_RADIUS:g} m ({label})",
            "square": f"tool square of side {SQUARE_SIDE:g} m ({label})"}[kind]


def orientation_comment(arm, ref, noun: str = "line") -> str:
    if ref.orientation == "hold":
        return f"hold ({arm.nv} moving joints) | free: the tool position alone, the orientation follows"
    why = (f"the arm has {arm.nv} moving joints (< 6)" if arm.nv < 6
           else f"no candidate {noun} was feasible with it held")
    return f"free: {why} | hold: the tool orientation kept constant"


def timing_lines(ref) -> list[str]:
    return [f"duration = {ref.duration!r}     # [s], or \"shortest\" (what the velocity limits allow)",
            f"hold = {ref.hold!r}     # [s] the end point held after the path: what the gains do once the arm "
            "stops (max(1 s, 25 % of the duration))",
            'profile = "trapezoid"     # or "quintic"']


def shape_lines(arm, ref, kind: str, label: str) -> list[str]:
    """The ``[path]`` keys of a circle or a square (after ``q0``)."""
    path = ref.path
    if kind == "circle":
        axis = "xyz"[int(np.argmax(np.abs(path.normal)))]
        return [f"center = {toml_value(path.center.tolist())}     # [m] world; the circle starts at the tool at q0",
                f"radius = {path.radius!r}     # [m]",
                f"normal = {toml_value(path.normal.tolist())}     # the plane is square to the world {axis} axis "
                "(turns > 0: counter-clockwise seen from the normal's tip)",
                f"start_angle = {path.start_angle!r}     # [rad] from the plane's first axis (the world x axis "
                "projected on it, y when the normal is x): where the tool is at q0",
                "turns = 1.0     # 1: a full circle; 0.25: a quarter arc; < 0: clockwise"]
    return [f"points = {toml_value(path.points.tolist())}     # [m] world: a {SQUARE_SIDE * 100:g} cm square from "
            "the tool at q0, back to the first point",
            f"blend_radius = {path.blend_radius!r}     # [m] each corner is rounded by an arc that leaves and joins "
            "its sides this far from it"]


def path_lines(arm, ref, q0, kind: str, label: str, posture_rule: str | None = None) -> list[str]:
    """The commented ``[path]`` section ``init`` writes for ``kind`` (``label``: the line's direction, the
    shape's plane and side; ``posture_rule``: how ``q0`` was chosen, :class:`pinvsc.scenario.posture.Posture`)."""
    noun = {"line": "line", "circle": "circle", "square": "square"}[kind]
    if kind == "line":
        head = f"[path]   # a straight tool line, {ORIENTATION_NOTE[ref.orientation]}"
    else:
        what = (f"a {CIRCLE_RADIUS * 100:g} cm radius tool circle" if kind == "circle" else
                f"a {SQUARE_SIDE * 100:g} cm tool square, its corners rounded")
        head = f"[path]   # {what} ({label}), {orientation_note(ref.orientation, kind)}"
    lines = [head] + ([] if kind == "line" else [
        f"kind = {toml_value(ref.path.kind)}     # line | waypoints | circle | poses | joints"])
    lines += [f"orientation = {toml_value(ref.orientation)}     # {orientation_comment(arm, ref, noun)}",
              f"q0 = {toml_value(np.round(q0, 4).tolist())}     # start posture (IK seed)"
              + (f": {posture_rule}" if posture_rule else "")]
    if kind == "line":
        lines.append(f"offset = {toml_value(np.round(ref.end - ref.start, 6).tolist())}     # end - start [m] "
                     f"({label}); or start = [x, y, z] and end = [x, y, z]")
    else:
        lines += shape_lines(arm, ref, kind, label)
    return lines + timing_lines(ref) + [""]
