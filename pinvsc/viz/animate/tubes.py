"""The paths in the animation as tubes (WebGL ignores line widths, hence a tube rather than a line).

A tube follows any polyline: open or closed (a circle whose end is its
start), with corners (waypoints without blends) and with reversals (a path
that goes back the way it came), in the plane or in space. Its rings are
carried along the path by parallel transport, so a tube does not twist.
"""

from __future__ import annotations

import numpy as np


def thin(points: np.ndarray, most: int) -> np.ndarray:
    """At most ``most`` points of ``points``, uniformly spaced, ends kept."""
    if len(points) <= most:
        return points
    idx = np.unique(np.linspace(0, len(points) - 1, most).round().astype(int))
    return points[idx]


def tangents(p: np.ndarray) -> np.ndarray:
    """Unit tangents ``(N, 3)`` of a polyline of distinct consecutive points ``(N >= 2, 3)``.

    The central difference, except where it (nearly) vanishes, at a point
    where the path turns back: there the outgoing segment's direction (the
    incoming one at the last point).
    """
    seg = np.diff(p, axis=0)
    forward = np.concatenate([seg, seg[-1:]])
    tangent = np.gradient(p, axis=0)
    small = np.linalg.norm(tangent, axis=1) < 1e-6 * np.linalg.norm(forward, axis=1)
    tangent[small] = forward[small]
    return tangent / np.linalg.norm(tangent, axis=1, keepdims=True)


def _ring_normals(tangent: np.ndarray) -> np.ndarray:
    """A normal ``(N, 3)`` at each point, a first one carried along by parallel transport."""
    seed = np.eye(3)[np.argmin(np.abs(tangent[0]))]
    normal = np.cross(tangent[0], seed)
    normal /= np.linalg.norm(normal)
    normals = np.empty_like(tangent)
    for i, t in enumerate(tangent):
        normal = normal - (normal @ t) * t
        nn = np.linalg.norm(normal)
        if nn < 1e-9:  # a cusp: pick a fresh normal
            normal = np.cross(t, np.eye(3)[np.argmin(np.abs(t))])
            nn = np.linalg.norm(normal)
        normal = normal / nn
        normals[i] = normal
    return normals


def tube(points: np.ndarray, radius: float, most: int, sides: int = 8):
    """A closed-ring tube mesh along a polyline ``(N, 3)`` [m].

    Args:
        points: the polyline ``(N, 3)`` [m]; repeated points (a tool that
            stands still) are dropped, then at most ``most`` are kept.
        radius: the tube radius [m].
        most: the most points the tube follows.
        sides: the number of vertices per ring.

    Returns:
        A ``meshcat.geometry.TriangularMeshGeometry`` (a ``Sphere`` for a
        path of fewer than two distinct points).
    """
    import meshcat.geometry as mg

    points = np.asarray(points, dtype=float)
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9
    p = thin(points[keep], most)
    if len(p) < 2:
        return mg.Sphere(radius)
    tangent = tangents(p)
    normals = _ring_normals(tangent)
    binormals = np.cross(tangent, normals)
    ang = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.cos(ang)[None, :, None] * normals[:, None] + np.sin(ang)[None, :, None] * binormals[:, None]
    verts = (p[:, None] + radius * ring).reshape(-1, 3)
    i = np.arange(len(p) - 1)[:, None] * sides
    j = np.arange(sides)[None, :]
    a, b = i + j, i + (j + 1) % sides
    c, d = a + sides, b + sides
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3),
                            np.stack([a, d, c], -1).reshape(-1, 3)])
    return mg.TriangularMeshGeometry(verts, faces)
