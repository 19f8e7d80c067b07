"""The tool path's panel of a run's figure: in the path's plane, or in 3D.

A reference whose points lie in a plane (a line, a circle, a square of
waypoints, an arc) is drawn in that plane with equal axes, so that a circle
shows as a circle and a square as a square; one that leaves its best-fit
plane (a helix, a pose list that climbs) is drawn on 3D axes, with an equal
scale on the three axes (``set_box_aspect``).

Planarity is read from the singular values ``s1 >= s2 >= s3`` of the
centred reference points (:func:`out_of_plane`): the path is planar when
``s3 <= PLANAR_TOLERANCE * s1``, i.e. its RMS distance from its best-fit
plane is at most 1 % of its RMS extent along its principal axis. On a panel
about 8 cm wide, 1 % is under a millimetre of paper: an excursion that small
would hardly show on 3D axes either, while a plane view reads both in-plane
coordinates exactly. The IK's residuals (1e-7 of the path's length) are far
below it, so a circle or a square built by the reference layer is always
planar; a helix rising 1 cm over a 4 cm radius (s3/s1 about 0.1) is not.

The axes of a plane view: for a straight line, along it and across it (the
direction the actual path deviates in); for a planar curve, "up" is the
world axis nearest the plane (z, else y, else x) projected into it, and
"right" is square to it in the plane, so a circle in a vertical x-z plane
is drawn x to the right, z up (the paper's convention), and a horizontal one
x to the right, y up.
"""

from __future__ import annotations

import numpy as np

# The largest s3/s1 (RMS out-of-plane over RMS principal extent) drawn as a plane view.
PLANAR_TOLERANCE = 0.01
# Below this ratio s2/s1 the reference is a straight line (its plane: where the actual path deviates).
STRAIGHT_TOLERANCE = 1e-3


def moving_points(points) -> np.ndarray:
    """``points`` ``(T, 3)`` without the repeats of a standing tool (the hold at the end, a pause),
    so that the principal axes weigh the path's shape, not where the tool waited."""
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return p
    keep = np.ones(len(p), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-12
    return p[keep]


def _singular(points) -> tuple[np.ndarray, np.ndarray]:
    """The singular values ``(3,)`` (zeros past the number of points) and the right singular vectors
    ``(min(3, points), 3)`` of the centred moving points."""
    p = moving_points(points)
    _, sv, vt = np.linalg.svd(p - p.mean(axis=0), full_matrices=False)  # never the (T, T) left factor
    return np.pad(sv, (0, 3 - sv.size)), vt


def out_of_plane(ref_pts) -> float:
    """``s3 / s1`` of the reference points (module doc): 0 for a plane curve, 0 for a still tool."""
    sv, _ = _singular(ref_pts)
    return float(sv[2] / sv[0]) if sv[0] > 1e-12 else 0.0


def is_planar(ref_pts) -> bool:
    """Whether the reference is drawn in its plane (``s3 <= PLANAR_TOLERANCE * s1``), else in 3D."""
    return out_of_plane(ref_pts) <= PLANAR_TOLERANCE


def reference_extent(ref) -> float:
    """The largest distance between two points of a reference's path [m]: a line's length, a circle's
    diameter (its end points alone give 0 for a closed path), from ``ref.path`` at 129 values of s
    when the reference has one, else ``|end - start|``."""
    chord = float(np.linalg.norm(np.asarray(ref.end, dtype=float) - np.asarray(ref.start, dtype=float)))
    path = getattr(ref, "path", None)
    if path is None:
        return chord
    p = np.asarray(path.position(np.linspace(0.0, 1.0, 129)), dtype=float).reshape(-1, 3)
    widest = float(np.linalg.norm(p[:, None] - p[None], axis=-1).max())
    return max(chord, widest) if np.isfinite(widest) else chord


def axis_name(u: np.ndarray) -> str:
    """``"+y"`` for a world axis, else the direction's world components."""
    i = int(np.argmax(np.abs(u)))
    if abs(u[i]) > 0.999:
        return ("+" if u[i] > 0 else "-") + "xyz"[i]
    return "world (" + ", ".join(f"{c:.2f}" for c in u) + ")"


def _line_across(ref_pts, tool_pts, along) -> np.ndarray:
    """A straight line's second axis: where the actual path deviates most, else the world axis most
    square to the line."""
    dev = np.zeros((1, 3)) if tool_pts is None else np.asarray(tool_pts, dtype=float) - ref_pts
    dev = dev - np.outer(dev @ along, along)
    if np.abs(dev).max() > 1e-12:
        return np.linalg.svd(dev, full_matrices=False)[2][0]
    return np.eye(3)[int(np.argmin(np.abs(along)))]


def _plane_axes(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(right, up)`` in the plane of ``normal`` (module doc): up is the first world axis of z, y, x
    at most 60 degrees from the plane, projected into it; right is square to it, its largest world
    component positive."""
    for i in (2, 1, 0):
        up = np.eye(3)[i] - normal[i] * normal
        if np.linalg.norm(up) >= 0.5:
            break
    up /= np.linalg.norm(up)
    right = np.cross(up, normal)
    right /= np.linalg.norm(right)
    if right[int(np.argmax(np.abs(right)))] < 0:
        right = -right
    return right, up


def path_plane(ref_pts, tool_pts=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(origin, along, across)``: the plane a tool path is drawn in, unit vectors in the world.

    ``origin`` is the first reference point. For a straight reference (its
    second singular value at most :data:`STRAIGHT_TOLERANCE` of its first),
    ``along`` is the line (from start to end) and ``across`` the direction
    the actual path ``tool_pts`` deviates most in, else the world axis most
    square to the line; for a curve, the plane's "right" and "up" (module
    doc). A tool that stands still is drawn in the world's x-z plane.
    """
    ref_pts = np.asarray(ref_pts, dtype=float)
    origin = ref_pts[0]
    sv, vt = _singular(ref_pts)
    if sv[0] < 1e-12:  # the tool stands still: the world's x-z plane
        return origin, np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    if sv[1] > STRAIGHT_TOLERANCE * sv[0]:
        along, across = _plane_axes(vt[2])
        return origin, along, across
    along = vt[0] if (ref_pts[-1] - ref_pts[0]) @ vt[0] >= 0 else -vt[0]
    across = _line_across(ref_pts, tool_pts, along)
    across = across - (across @ along) * along
    across /= np.linalg.norm(across)
    if across[int(np.argmax(np.abs(across)))] < 0:
        across = -across
    return origin, along, across


def draw_plane_view(ax, ref, magnified, curve: str, tool=None) -> None:
    """The reference (dashed) and the magnified actual path (``curve``) in their plane [mm from the start]."""
    origin, along, across = path_plane(ref, tool)
    sv, _ = _singular(ref)
    ab = lambda p: ((p - origin) @ along * 1e3, (p - origin) @ across * 1e3)  # noqa: E731
    ax.plot(*ab(ref), "k--", lw=1, label="reference")
    ax.plot(*ab(magnified), lw=1.2, label=curve)
    ax.plot(*ab(ref[:1]), "ko", ms=4, label="start")
    if sv[1] <= STRAIGHT_TOLERANCE * sv[0]:
        ax.set(xlabel=f"along the path, {axis_name(along)} [mm]", ylabel=f"across, {axis_name(across)} [mm]",
               title="Tool-tip path, in its plane")
    else:
        normal = np.cross(along, across)
        ax.set(xlabel=f"{axis_name(along)} [mm]", ylabel=f"{axis_name(across)} [mm]",
               title=f"Tool-tip path, in its plane (normal {axis_name(normal)})")
    ax.axis("equal")


def draw_3d_view(ax, ref, magnified, curve: str) -> None:
    """The reference and the magnified actual path on 3D axes, world x, y, z [mm from the start],
    one scale on all three (the box's sides proportional to the drawn ranges)."""
    origin = ref[0]
    r, m = ((np.asarray(p, dtype=float) - origin) * 1e3 for p in (ref, magnified))
    ax.plot(*r.T, "k--", lw=1, label="reference")
    ax.plot(*m.T, lw=1.2, label=curve)
    ax.plot(*r[:1].T, "ko", ms=4, label="start")
    both = np.concatenate([r, m[np.isfinite(m).all(axis=1)]])
    lo, hi = both.min(axis=0), both.max(axis=0)
    span = np.maximum(hi - lo, 0.02 * max(float(np.max(hi - lo)), 1e-9))  # no flat side
    mid = 0.5 * (lo + hi)
    for setter, c, h in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid, 0.5 * span):
        setter(c - h, c + h)
    ax.set_box_aspect(tuple(span))
    ax.set(xlabel="x [mm]", ylabel="y [mm]", zlabel="z [mm]",
           title=f"Tool-tip path in 3D (off its best-fit plane by {100 * out_of_plane(ref):.2g} %)")
