"""A polyline through waypoints, its corners blended with circular arcs, and the circle (or arc).

``Waypoints``: straight segments between the points; at each inner point the
corner is cut by the circular arc tangent to both segments that leaves the
incoming segment ``blend_radius`` before the point and joins the outgoing
one ``blend_radius`` after it (the "blend radius" of industrial arm
programming: the tool passes within ``blend_radius`` of the waypoint, never
through it unless the radius is 0). The arc's own radius is
``blend_radius / tan(alpha / 2)`` for a turn of ``alpha``. ``s`` is arc length
over the whole path; the arcs' ends are :meth:`~Waypoints.breakpoints` (the
curvature jumps there), where the IK places knots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pinvsc import checks
from pinvsc.errors import ParameterError
from pinvsc.paths.protocol import Path

STRAIGHT = 1e-9  # [rad] a turn this small is no corner
MAX_POINTS = 100_000


def _as_s(s):
    s = np.asarray(s, dtype=float)
    return s, s.ndim == 0


@dataclass(frozen=True, eq=False)
class Waypoints(Path):
    """The tool through ``points`` (``(N, 3)`` [m], N >= 2), corners blended within ``blend_radius`` [m].

    A corner (any inner point where the path turns) needs ``blend_radius > 0``
    (a sharp corner would ask an infinite acceleration of a path timed without
    a stop); a blend may use at most half of each segment it joins.
    """

    points: np.ndarray
    blend_radius: float = 0.0
    kind = "waypoints"

    def __post_init__(self) -> None:
        try:
            pts = np.asarray(self.points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"points={self.points!r} must be a list of [x, y, z] points [m]",
                                 name="points", value=self.points) from exc
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ParameterError(f"points must be a list of [x, y, z] points [m], got shape {pts.shape}", name='points')
        if not 2 <= len(pts) <= MAX_POINTS:
            raise ParameterError(f"points has {len(pts)} point(s); a path needs at least 2 (at most {MAX_POINTS})",
                                 name='points')
        pts = checks.array("points", pts, what="[x, y, z] points [m]")
        blend = checks.real("blend_radius", self.blend_radius, 0.0, unit="m")
        seg = np.diff(pts, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        if np.any(lengths <= 1e-12 * max(1.0, float(np.abs(pts).max()))):
            i = int(np.argmax(lengths <= 1e-12 * max(1.0, float(np.abs(pts).max()))))
            raise ParameterError(f"points {i} and {i + 1} coincide ({pts[i].tolist()}); "
                                 "consecutive waypoints must differ", name='points')
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "blend_radius", blend)
        object.__setattr__(self, "_pieces", _pieces(pts, seg / lengths[:, None], lengths, blend))
        lens = np.array([p[-1] for p in self._pieces])
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(lens)]))

    def __eq__(self, other) -> bool:
        return (type(other) is type(self) and np.array_equal(self.points, other.points)
                and self.blend_radius == other.blend_radius)

    __hash__ = None

    @property
    def length(self) -> float:
        return float(self._cum[-1])

    def breakpoints(self) -> np.ndarray:
        return self._cum[1:-1] / self._cum[-1]

    def _eval(self, s, derivative: bool):
        s, scalar = _as_s(s)
        d = np.clip(np.atleast_1d(s), 0.0, 1.0) * self._cum[-1]
        idx = np.clip(np.searchsorted(self._cum, d, side="right") - 1, 0, len(self._pieces) - 1)
        out = np.empty(d.shape + (3,))
        for i, piece in enumerate(self._pieces):
            sel = idx == i
            if sel.any():
                out[sel] = _piece_eval(piece, d[sel] - self._cum[i], derivative)
        if derivative:
            out *= self._cum[-1]
        return out[0] if scalar else out

    def position(self, s):
        return self._eval(s, False)

    def tangent(self, s):
        return self._eval(s, True)

    def where(self, s: float) -> str:
        d = float(np.clip(s, 0.0, 1.0)) * self._cum[-1]
        near = int(np.argmin(np.linalg.norm(self.points - self.position(s), axis=1)))
        return f"s = {float(s):.3f} ({d:.4g} m) along the waypoints, nearest points[{near}]"


def _pieces(pts, u, lengths, blend):
    """The path as pieces ``("line", a, dir, L)`` and ``("arc", c, r, e1, e2, L)``, in order."""
    n = len(pts)
    cut = np.zeros(n)  # how far before/after point i its blend starts/ends
    arcs = {}
    for i in range(1, n - 1):
        cos = float(np.clip(u[i - 1] @ u[i], -1.0, 1.0))
        alpha = float(np.arccos(cos))
        if alpha <= STRAIGHT:
            continue
        if blend <= 0:
            raise ParameterError(
                f"points[{i}] {pts[i].tolist()} is a corner (the path turns {np.degrees(alpha):.3g} deg there); "
                "give blend_radius > 0 [m] so that the tool rounds it", name='points')
        if alpha > np.pi - 1e-6:
            raise ParameterError(f"points[{i}] {pts[i].tolist()}: the path turns back on itself there, "
                                 "which no blend can round; insert a point beside it", name='points')
        cut[i] = blend
        radius = blend / np.tan(alpha / 2)
        normal = u[i] - cos * u[i - 1]
        normal /= np.linalg.norm(normal)
        arcs[i] = (pts[i] - blend * u[i - 1] + radius * normal, radius, -normal, u[i - 1], alpha)
    pieces = []
    for i in range(n - 1):
        room = lengths[i] - cut[i] - cut[i + 1]
        if room < -1e-12 * lengths[i]:
            raise ParameterError(
                f"blend_radius={blend:g} m is too large for the {lengths[i]:.4g} m segment from points[{i}] to "
                f"points[{i + 1}]: its blends need {cut[i] + cut[i + 1]:.4g} m of it", name='blend_radius')
        if i in arcs:
            c, r, e1, e2, alpha = arcs[i]
            pieces.append(("arc", c, r, e1, e2, alpha, r * alpha))
        if room > 0:
            pieces.append(("line", pts[i] + cut[i] * u[i], u[i], room))
    return pieces


def _piece_eval(piece, d, derivative: bool):
    """Position (or d/d(arc length)) at arc lengths ``d`` into ``piece``."""
    if piece[0] == "line":
        _, a, direction, _ = piece
        return np.broadcast_to(direction, d.shape + (3,)) if derivative else a + d[:, None] * direction
    _, c, r, e1, e2, _, _ = piece
    phi = (d / r)[:, None]
    if derivative:
        return -np.sin(phi) * e1 + np.cos(phi) * e2
    return c + r * (np.cos(phi) * e1 + np.sin(phi) * e2)


@dataclass(frozen=True, eq=False)
class Circle(Path):
    """A circle (``turns = 1``) or arc (``|turns| < 1``) of the tool, ``s`` proportional to arc length.

    ``p(s) = center + radius (cos a e1 + sin a e2)``, ``a = start_angle + 2 pi turns s``,
    with ``e1`` the world x axis projected on the plane square to ``normal``
    (the world y axis when ``normal`` is along x) and ``e2 = normal x e1``:
    ``turns > 0`` runs counter-clockwise seen from the normal's tip.

    Attributes:
        center: the circle's center [m], ``(3,)``; radius [m] > 0; normal ``(3,)`` not zero;
        start_angle [rad] from ``e1``; turns: signed, not 0, at most 1000 in size.
    """

    center: np.ndarray
    radius: float
    normal: np.ndarray = (0.0, 0.0, 1.0)
    start_angle: float = 0.0
    turns: float = 1.0
    kind = "circle"

    def __post_init__(self) -> None:
        center = checks.array("center", self.center, (3,), what="numbers (a 3D point [m])")
        radius = checks.real("radius", self.radius, 0.0, lo_open=True, unit="m")
        normal = checks.array("normal", self.normal, (3,), what="numbers (a 3D direction)")
        if np.linalg.norm(normal) <= 1e-12:
            raise ParameterError(f"normal={normal.tolist()} is zero; give the circle's plane normal, e.g. [0, 0, 1]",
                                 name='normal')
        turns = checks.real("turns", self.turns, -1000.0, 1000.0)
        if turns == 0:
            raise ParameterError("turns=0: the circle has no length; give e.g. 1 (a circle) or 0.25 (a quarter arc)",
                                 name='turns')
        n = normal / np.linalg.norm(normal)
        e1 = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = e1 - (e1 @ n) * n
        e1 /= np.linalg.norm(e1)
        for name, value in (("center", center), ("normal", normal)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "turns", turns)
        object.__setattr__(self, "start_angle", checks.real("start_angle", self.start_angle, unit="rad"))
        object.__setattr__(self, "_basis", (e1, np.cross(n, e1), n))

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and all(
            np.array_equal(getattr(self, f), getattr(other, f))
            for f in ("center", "radius", "normal", "start_angle", "turns"))

    __hash__ = None

    @property
    def plane(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(e1, e2, n)``: the in-plane axes and the unit normal."""
        return self._basis

    def _angle(self, s):
        s, scalar = _as_s(s)
        return self.start_angle + 2 * np.pi * self.turns * np.atleast_1d(s), scalar

    def position(self, s):
        a, scalar = self._angle(s)
        e1, e2, _ = self._basis
        p = self.center + self.radius * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)
        return p[0] if scalar else p

    def tangent(self, s):
        a, scalar = self._angle(s)
        e1, e2, _ = self._basis
        t = 2 * np.pi * self.turns * self.radius * (-np.sin(a)[:, None] * e1 + np.cos(a)[:, None] * e2)
        return t[0] if scalar else t

    @property
    def length(self) -> float:
        return float(2 * np.pi * abs(self.turns) * self.radius)
