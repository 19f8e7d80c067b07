"""Mesh files as triangles of one colour each: glTF, GLB and OBJ (trimesh), and display decimation.

glTF and GLB files are read with ``trimesh.load(path, force="scene")``: every
mesh node of the file's scene, with its node transform (the whole scene
graph), then the glTF convention turned into the URDF's. glTF is +Y up
(glTF 2.0 spec, 3.4); URDF and Drake are +Z up, and Drake's glTF loader
(``RenderEngineVtk::ImplementGltf``: ``X_GF = RotX(pi / 2)``) rotates the
file's frame by +90 degrees about x. pinvsc does the same, so a Drake model
looks as Drake renders it: ``(x, y, z)_file -> (x, -z, y)_geometry``. OBJ
files have no axis convention and are taken as they are (as Drake and
Pinocchio take them).

Colours: a glTF material's ``baseColorFactor``; an OBJ material's ``Kd``
(its MTL file). A texture is not drawn: its mean colour (times the factor)
is used instead, with a :class:`pinvsc.errors.MeshWarning`. Triangles with
no material take the URDF's colour, as in RViz.

Big meshes are decimated for display (:func:`decimate`, vertex clustering on
a uniform grid) to a face budget per file, which keeps the HTML page small.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pinvsc.errors import MeshWarning, RobotFileError

# glTF's +Y up to the URDF's +Z up: +90 degrees about x, as Drake's glTF loader.
GLTF_TO_URDF = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
GLTF_SUFFIXES = (".gltf", ".glb")
TRIMESH_SUFFIXES = GLTF_SUFFIXES + (".obj",)
# Most triangles drawn per mesh file; bigger ones are decimated for display.
FACE_BUDGET = 20_000


@dataclass(frozen=True)
class MeshPart:
    """Triangles of one colour.

    Attributes:
        vertices: ``(n, 3)`` float32 [m, mesh frame].
        normals: ``(n, 3)`` float32, unit.
        faces: ``(m, 3)`` uint32 into ``vertices``.
        rgba: the colour, each in [0, 1].
    """

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    rgba: tuple[float, float, float, float]


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit, area-weighted vertex normals of a triangle mesh (zero for unused vertices)."""
    v = vertices[faces]
    face_n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normals = np.zeros_like(vertices, dtype=float)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_n)
    return unit(normals)


def unit(normals: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals, dtype=float), where=length > 0)


def group_parts(pieces: list[tuple[tuple, tuple]]) -> list[MeshPart]:
    """One part per colour from ``[(rgba, (vertices, normals, faces)), ...]``, in order of first appearance."""
    by_colour: dict[tuple, list] = {}
    for rgba, piece in pieces:
        by_colour.setdefault(tuple(round(float(c), 4) for c in rgba), []).append(piece)
    parts = []
    for rgba, group in by_colour.items():
        offsets = np.cumsum([0] + [len(v) for v, _, _ in group[:-1]])
        parts.append(MeshPart(
            np.concatenate([v for v, _, _ in group]).astype(np.float32),
            np.concatenate([n for _, n, _ in group]).astype(np.float32),
            np.concatenate([f + o for (_, _, f), o in zip(group, offsets)]).astype(np.uint32),
            rgba))
    return parts


# ------------------------------------------------------------ glTF, GLB, OBJ
def _mean_texture(image) -> np.ndarray | None:
    """The mean RGBA in [0, 1] of a PIL image, or None if there is none."""
    if image is None:
        return None
    try:
        return np.asarray(image.convert("RGBA"), dtype=float).reshape(-1, 4).mean(axis=0) / 255.0
    except Exception:  # an image PIL cannot decode
        return None


def _factor_rgba(factor) -> np.ndarray:
    """A colour factor (floats in [0, 1] or bytes, RGB or RGBA) as RGBA floats; None is white."""
    if factor is None:
        return np.ones(4)
    raw = np.asarray(factor).ravel()[:4]
    rgba = raw.astype(float) / (255.0 if raw.dtype.kind in "ui" or raw.max() > 1.0 else 1.0)
    return np.concatenate([rgba, np.ones(4 - len(rgba))])


def _material_rgba(material, path: Path) -> tuple:
    """The colour of a trimesh material: glTF baseColorFactor, OBJ Kd; a texture as its mean colour."""
    factor = getattr(material, "baseColorFactor", None)
    image = getattr(material, "baseColorTexture", None)
    if factor is None and image is None and hasattr(material, "diffuse"):  # SimpleMaterial (OBJ)
        factor, image = material.diffuse, getattr(material, "image", None)
    rgba = _factor_rgba(factor)
    if image is not None:
        mean = _mean_texture(image)
        used = "its mean colour times the base colour" if mean is not None else "the base colour"
        rgba = rgba * mean if mean is not None else rgba
        warnings.warn(MeshWarning(f"mesh {str(path)!r}: a material's texture is not drawn; {used} "
                                  f"{tuple(round(float(c), 3) for c in rgba)} is used instead"), stacklevel=2)
    return tuple(float(c) for c in rgba)


def _mesh_rgba(mesh, path: Path, default) -> tuple:
    """The colour of a trimesh geometry: its material's, its (mean) colours, else ``default``."""
    visual = mesh.visual
    material = getattr(visual, "material", None)
    if material is not None:
        return _material_rgba(material, path)
    if getattr(visual, "kind", None) in ("face", "vertex"):
        colours = np.asarray(visual.face_colors if visual.kind == "face" else visual.vertex_colors, float) / 255
        if np.ptp(colours, axis=0).max() > 1 / 255:
            warnings.warn(MeshWarning(f"mesh {str(path)!r}: per-{visual.kind} colours are drawn as their "
                                      "mean colour"), stacklevel=2)
        return tuple(float(c) for c in colours.mean(axis=0))
    return tuple(float(c) for c in default)


def _placed(mesh, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(vertices, normals, faces)`` of a trimesh geometry under the 4x4 ``T``."""
    R = T[:3, :3]
    vertices = np.asarray(mesh.vertices, dtype=float) @ R.T + T[:3, 3]
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if np.linalg.det(R) < 0:  # a mirror turns the triangles inside out
        faces = faces[:, ::-1]
    try:
        normals = unit(np.asarray(mesh.vertex_normals, dtype=float) @ np.linalg.inv(R))
    except Exception:  # degenerate normals: from the faces
        normals = vertex_normals(vertices, faces)
    if len(normals) != len(vertices) or not np.isfinite(normals).all():
        normals = vertex_normals(vertices, faces)
    return vertices, normals, faces


def trimesh_parts(path, default_rgba) -> list[MeshPart]:
    """The triangles of a glTF, GLB or OBJ file, one part per colour.

    The file's scene graph is applied (each node's world transform); a glTF
    or GLB is then turned from +Y up to +Z up (:data:`GLTF_TO_URDF`).

    Args:
        path: the mesh file.
        default_rgba: the colour of triangles without a material (the URDF's).

    Raises:
        RobotFileError: the file cannot be read or has no triangles.
    """
    import trimesh

    path = Path(path)
    try:
        scene = trimesh.load(str(path), force="scene", process=False)
    except Exception as exc:
        raise RobotFileError(f"mesh {str(path)!r} cannot be read by trimesh: {exc}", file=str(path)) from exc
    up = GLTF_TO_URDF if path.suffix.lower() in GLTF_SUFFIXES else np.eye(4)
    pieces = []
    for node in scene.graph.nodes_geometry:
        T, name = scene.graph[node]
        mesh = scene.geometry.get(name)
        if isinstance(mesh, trimesh.Trimesh) and len(mesh.faces) > 0:  # points and lines are not surfaces
            pieces.append((_mesh_rgba(mesh, path, default_rgba), _placed(mesh, up @ np.asarray(T, float))))
    if not pieces:
        raise RobotFileError(f"mesh {str(path)!r} has no triangles to draw", file=str(path))
    return group_parts(pieces)


# ---------------------------------------------------------------- decimation
def _cluster(part: MeshPart, lo: np.ndarray, cell: float) -> MeshPart:
    """``part`` with its vertices merged per grid cell of side ``cell`` (their mean)."""
    keys = np.floor((part.vertices - lo) / cell).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    n = int(inverse.max()) + 1
    count = np.bincount(inverse, minlength=n)[:, None]
    vertices = np.stack([np.bincount(inverse, part.vertices[:, k], n) for k in range(3)], 1) / count
    faces = inverse[part.faces.astype(np.int64)]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[keep]
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    faces = faces[np.sort(first)]
    return MeshPart(vertices.astype(np.float32), vertex_normals(vertices, faces).astype(np.float32),
                    faces.astype(np.uint32), part.rgba)


def decimate(parts: list[MeshPart], budget: int = FACE_BUDGET) -> list[MeshPart]:
    """The parts with at most ``budget`` triangles in all, by vertex clustering on one grid.

    The grid's cell is the smallest (found by bisection) that brings the
    count under the budget; a part left without triangles is dropped.
    Parts already within the budget are returned as they are.
    """
    if sum(len(p.faces) for p in parts) <= budget:
        return parts
    points = np.concatenate([p.vertices for p in parts]).astype(float)
    lo = points.min(axis=0)
    small, big = 0.0, max(float(np.ptp(points, axis=0).max()), 1e-9)
    best = [_cluster(p, lo, big) for p in parts]
    for _ in range(14):
        cell = 0.5 * (small + big)
        trial = [_cluster(p, lo, cell) for p in parts]
        if sum(len(p.faces) for p in trial) <= budget:
            big, best = cell, trial
        else:
            small = cell
    return [p for p in best if len(p.faces)]
