"""The arm's visual geometry as Meshcat objects.

Collada (``.dae``) meshes are read here, with pycollada, into one Meshcat
mesh per visual: an indexed ``BufferGeometry`` (positions, normals) with one
draw group per colour, and one Phong material per group. Meshcat's own
Collada path (three.js ColladaLoader, then ``merge_geometries``) loses every
part of a file whose ``<geometry>`` holds several material groups while the
file has more than one geometry: the merged mesh gets a material *array*
nested in its material list, which three.js does not draw.

The vertices are the file's, with its node transforms and without its
``<unit>`` or ``<up_axis>`` (the convention of Pinocchio's mesh loader, so the
drawn mesh matches the bounding boxes Pinocchio computes). A group's colour
is the Collada material's diffuse colour; the URDF ``<material>`` colour
serves the groups without one (no material, or a texture), as in RViz.

Should pycollada be missing, or fail on a file Pinocchio read, the mesh
Pinocchio loaded is drawn instead, in the URDF colour (a warning says so).
STL and OBJ meshes and the primitives (box, cylinder, sphere, ...) go
through Pinocchio's ``MeshcatVisualizer.loadViewerGeometryObject``, in the
URDF's colour.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import RobotFileError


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


def _diffuse(material) -> tuple[float, float, float, float] | None:
    """The diffuse RGBA of a pycollada material, or None (no material, a texture)."""
    diffuse = getattr(getattr(material, "effect", None), "diffuse", None)
    if not isinstance(diffuse, tuple) or len(diffuse) < 3:
        return None
    alpha = float(diffuse[3]) if len(diffuse) > 3 else 1.0
    return (float(diffuse[0]), float(diffuse[1]), float(diffuse[2]), alpha if alpha > 0 else 1.0)


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals of a triangle mesh (for files without normals)."""
    v = vertices[faces]
    face_n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_n)
    return normals


def _indexed(prim) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(vertices, normals, faces)`` of a bound triangle set, one vertex per (position, normal)."""
    vi = np.asarray(prim.vertex_index, dtype=np.int64).reshape(-1, 3)
    if prim.normal is not None and prim.normal_index is not None and len(prim.normal):
        ni = np.asarray(prim.normal_index, dtype=np.int64).reshape(-1, 3)
        pairs, inverse = np.unique(np.stack([vi.ravel(), ni.ravel()], axis=1), axis=0, return_inverse=True)
        faces = inverse.reshape(-1, 3)
        vertices, normals = prim.vertex[pairs[:, 0]], prim.normal[pairs[:, 1]]
    else:
        used, inverse = np.unique(vi.ravel(), return_inverse=True)
        faces = inverse.reshape(-1, 3)
        vertices = prim.vertex[used]
        normals = _vertex_normals(vertices, faces)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    return vertices, normals, faces


def _triangle_sets(path: Path):
    """The triangle primitives of the Collada file's scene, node transforms applied."""
    import collada
    from collada.polygons import BoundPolygons
    from collada.polylist import BoundPolylist
    from collada.triangleset import BoundTriangleSet

    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PendingDeprecationWarning)  # pycollada's numpy.matrix
        dae = collada.Collada(str(path), ignore=[collada.common.DaeUnsupportedError,
                                                 collada.common.DaeBrokenRefError])
        bound = (dae.scene.objects("geometry") if dae.scene is not None
                 else (g.bind(np.eye(4), {}) for g in dae.geometries))
        for geometry in bound:
            for prim in geometry.primitives():
                if isinstance(prim, (BoundPolylist, BoundPolygons)):
                    prim = prim.triangleset()
                if isinstance(prim, BoundTriangleSet) and len(prim) > 0:  # lines are not surfaces
                    out.append(prim)
    return out


def collada_parts(path, default_rgba) -> list[MeshPart]:
    """The triangles of a Collada file, one part per colour.

    Args:
        path: the ``.dae`` file.
        default_rgba: the colour of triangles whose material has no diffuse
            colour (the URDF's).

    Returns:
        The parts, in order of first appearance of their colour.

    Raises:
        RobotFileError: the file cannot be read or has no triangles.
    """
    try:
        prims = _triangle_sets(Path(path))
    except Exception as exc:  # pycollada's errors name the element, not the file
        raise RobotFileError(f"Collada mesh {str(path)!r} cannot be read: {exc}") from None
    if not prims:
        raise RobotFileError(f"Collada mesh {str(path)!r} has no triangles to draw")
    default = tuple(float(c) for c in default_rgba)
    by_colour: dict[tuple, list] = {}
    for prim in prims:
        rgba = _diffuse(prim.material) or default
        by_colour.setdefault(tuple(round(c, 4) for c in rgba), []).append(_indexed(prim))
    parts = []
    for rgba, pieces in by_colour.items():
        offsets = np.cumsum([0] + [len(v) for v, _, _ in pieces[:-1]])
        parts.append(MeshPart(
            np.concatenate([v for v, _, _ in pieces]).astype(np.float32),
            np.concatenate([n for _, n, _ in pieces]).astype(np.float32),
            np.concatenate([f + o for (_, _, f), o in zip(pieces, offsets)]).astype(np.uint32),
            rgba))
    return parts


def _coal_parts(g) -> list[MeshPart]:
    """Pinocchio's own mesh of a visual (coal, via assimp) as one part in the URDF colour."""
    mesh = g.geometry
    n_tris = int(getattr(mesh, "num_tris", 0) or 0)
    if n_tris == 0:
        return []
    vertices = np.asarray(mesh.vertices(), dtype=float)
    faces = np.array([[t[i] for i in range(3)] for t in map(mesh.tri_indices, range(n_tris))], dtype=np.int64)
    normals = _vertex_normals(vertices, faces)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    return [MeshPart(vertices.astype(np.float32), normals.astype(np.float32), faces.astype(np.uint32),
                     tuple(float(c) for c in g.meshColor))]


def visual_parts(g) -> list[MeshPart]:
    """The parts of a Collada visual: pycollada's, else Pinocchio's mesh in one colour.

    Pinocchio read the file already (assimp); when pycollada is missing or
    cannot read it, the mesh Pinocchio loaded is drawn in the URDF colour,
    with a warning.

    Raises:
        RobotFileError: neither reader gives triangles (names the visual).
    """
    try:
        return collada_parts(g.meshPath, g.meshColor)
    except RobotFileError as exc:
        parts = _coal_parts(g)
        if not parts:
            raise RobotFileError(f"visual {g.name!r}: {exc}") from None
        warnings.warn(f"visual {g.name!r}: {exc}; drawn from Pinocchio's mesh in the URDF colour",
                      UserWarning, stacklevel=3)
        return parts


def _hex(rgba) -> int:
    """0xRRGGBB of an RGBA in [0, 1]."""
    r, g, b = (min(max(int(round(c * 255)), 0), 255) for c in rgba[:3])
    return r << 16 | g << 8 | b


class _SetMesh:
    """A Meshcat ``set_object`` command for one mesh of several colour groups.

    ``meshcat.geometry`` has no multi-material mesh; this writes the three.js
    JSON ``ObjectLoader`` reads: an indexed ``BufferGeometry`` with
    ``groups``, and a ``Mesh`` whose ``material`` is the list of the groups'
    materials.
    """

    def __init__(self, path: str, parts: list[MeshPart]):
        self.path, self.parts = path, parts

    def lower(self) -> dict:
        import uuid

        import meshcat.geometry as mg

        offsets = np.cumsum([0] + [len(p.vertices) for p in self.parts[:-1]])
        faces = np.concatenate([p.faces + np.uint32(o) for p, o in zip(self.parts, offsets)]).ravel()
        starts = np.cumsum([0] + [3 * len(p.faces) for p in self.parts[:-1]])
        normals = np.concatenate([p.normals for p in self.parts])
        geometry = {"uuid": str(uuid.uuid4()), "type": "BufferGeometry", "data": {
            "attributes": {
                "position": mg.pack_numpy_array(np.concatenate([p.vertices for p in self.parts]).T),
                # unit normals as normalized bytes (x 127): 3 bytes a vertex instead of 12
                "normal": _packed(np.round(normals * 127).clip(-127, 127).astype(np.int8), 3, True)},
            "index": (_packed(faces.astype(np.uint16), 1) if offsets[-1] + len(self.parts[-1].vertices) <= 65535
                      else mg.pack_numpy_array(faces.astype(np.uint32))),
            "groups": [{"start": int(s), "count": 3 * len(p.faces), "materialIndex": i}
                       for i, (p, s) in enumerate(zip(self.parts, starts))]}}
        data = {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [geometry], "materials": []}
        uuids = []
        for p in self.parts:
            rgba = p.rgba
            material = mg.MeshPhongMaterial(color=_hex(rgba), opacity=rgba[3])  # transparent if < 1
            uuids.append(material.lower_in_object(data))
        data["object"] = {"uuid": str(uuid.uuid4()), "type": "Mesh", "geometry": geometry["uuid"],
                          "material": uuids if len(uuids) > 1 else uuids[0],
                          "matrix": list(np.eye(4).ravel())}
        return {"type": "set_object", "path": self.path, "object": data}


def _packed(array: np.ndarray, item_size: int, normalized: bool = False) -> dict:
    """A three.js buffer attribute of an int8 or uint16 array (``meshcat.geometry`` packs neither)."""
    import umsgpack

    kind, code = {np.dtype(np.int8): ("Int8Array", 0x11), np.dtype(np.uint16): ("Uint16Array", 0x14)}[array.dtype]
    return {"itemSize": item_size, "type": kind, "array": umsgpack.Ext(code, np.ascontiguousarray(array).tobytes()),
            "normalized": normalized}


def _is_collada(g) -> bool:
    return Path(g.meshPath).suffix.lower() == ".dae" and Path(g.meshPath).is_file()


def _load_other(viz, g, node: str, recorder) -> None:
    """Load a non-Collada visual through Pinocchio; its failure is an error, not a warning."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viz.loadViewerGeometryObject(g, pin.GeometryType.VISUAL)
    if not recorder.has_object(node):
        why = "; ".join(str(w.message) for w in caught) or "not supported by Meshcat"
        raise RobotFileError(f"visual {g.name!r} ({g.meshPath or type(g.geometry).__name__}) "
                             f"cannot be drawn: {why}")


def load_arm(vis, full, geom, root: str, first: list) -> list[str]:
    """Load the arm's visual geometry into ``vis`` at its first-frame placements.

    Args:
        vis: the ``meshcat.Visualizer`` (window: a
            :class:`~pinvsc.animate.recorder._SceneRecorder`).
        full: the full model; ``geom`` its visual GeometryModel.
        geom: the visual GeometryModel.
        root: the arm's node name under ``/meshcat``.
        first: the ``pin.SE3`` of each geometry object at the first frame
            (also the still pose).

    Returns:
        The viewer node of each geometry object, one per object.

    Raises:
        RobotFileError: a visual cannot be read or drawn (named).
    """
    from pinocchio.visualize import MeshcatVisualizer

    viz = MeshcatVisualizer(full, None, geom)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # e.g. "no get_image" notices
        viz.initViewer(viewer=vis)
    viz.viewerRootNodeName = root
    viz.viewerVisualGroupName = root + "/visuals"
    nodes = []
    for g, M in zip(geom.geometryObjects, first):
        node = viz.getViewerNodeName(g, pin.GeometryType.VISUAL)
        if _is_collada(g):
            vis.window.send(_SetMesh(vis[node].path.lower(), visual_parts(g)))
        else:
            _load_other(viz, g, vis[node].path.lower(), vis.window)
        T = M.homogeneous.copy()
        T[:3, :3] = T[:3, :3] * np.asarray(g.meshScale, dtype=float).ravel()[None, :]
        vis[node].set_transform(T)  # the first frame (also the still pose), mesh scale included
        nodes.append(node)
    return nodes
