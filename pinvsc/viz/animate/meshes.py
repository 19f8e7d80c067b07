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
Pinocchio loaded is drawn instead, in the URDF colour (a
:class:`~pinvsc.errors.MeshWarning` says so). glTF, GLB and OBJ files are
read by :mod:`~pinvsc.viz.animate.mesh_files` (trimesh: scene graph, glTF +Y up
turned +Z up as Drake does, material colours) into the same kind of mesh.
Any mesh over the face budget is decimated (:func:`visual_meshes`). STL
meshes within the budget and the primitives (box, cylinder, sphere, ...) go
through Pinocchio's ``MeshcatVisualizer.loadViewerGeometryObject``, in the
URDF's colour.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinvsc.errors import MeshWarning, RobotFileError
from pinvsc.viz.animate.mesh_files import FACE_BUDGET, GLTF_SUFFIXES, GLTF_TO_URDF, TRIMESH_SUFFIXES, MeshPart, decimate, group_parts, trimesh_parts, unit, vertex_normals


def _diffuse(material) -> tuple[float, float, float, float] | None:
    """The diffuse RGBA of a pycollada material, or None (no material, a texture)."""
    diffuse = getattr(getattr(material, "effect", None), "diffuse", None)
    if not isinstance(diffuse, tuple) or len(diffuse) < 3:
        return None
    alpha = float(diffuse[3]) if len(diffuse) > 3 else 1.0
    return (float(diffuse[0]), float(diffuse[1]), float(diffuse[2]), alpha if alpha > 0 else 1.0)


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
        normals = vertex_normals(vertices, faces)
    return vertices, unit(normals), faces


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
        raise RobotFileError(f"Collada mesh {str(path)!r} cannot be read: {exc}", file=str(path)) from exc
    if not prims:
        raise RobotFileError(f"Collada mesh {str(path)!r} has no triangles to draw", file=str(path))
    default = tuple(float(c) for c in default_rgba)
    textured = [p for p in prims if p.material is not None and _diffuse(p.material) is None
                and getattr(getattr(p.material, "effect", None), "diffuse", None) is not None]
    if textured:
        warnings.warn(MeshWarning(f"Collada mesh {str(path)!r}: {len(textured)} triangle set(s) have a texture, "
                                  f"which is not drawn; the URDF colour {default} is used instead"), stacklevel=3)
    return group_parts([(_diffuse(p.material) or default, _indexed(p)) for p in prims])


def _coal_parts(g) -> list[MeshPart]:
    """Pinocchio's own mesh of a visual (coal, via assimp) as one part in the URDF colour."""
    mesh = g.geometry
    n_tris = int(getattr(mesh, "num_tris", 0) or 0)
    if n_tris == 0:
        return []
    vertices = np.asarray(mesh.vertices(), dtype=float)
    faces = np.array([[t[i] for i in range(3)] for t in map(mesh.tri_indices, range(n_tris))], dtype=np.int64)
    return [MeshPart(vertices.astype(np.float32), vertex_normals(vertices, faces).astype(np.float32),
                     faces.astype(np.uint32), tuple(float(c) for c in g.meshColor))]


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
            raise RobotFileError(f"visual {g.name!r}: {exc}") from exc
        warnings.warn(MeshWarning(f"visual {g.name!r}: {exc}; drawn from Pinocchio's mesh in the URDF colour"),
                      stacklevel=3)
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


def _suffix(g) -> str | None:
    """The lower-case suffix of a visual's mesh file, or None (a primitive, a missing file)."""
    path = Path(g.meshPath)
    return path.suffix.lower() if path.suffix and path.is_file() else None


def _fallback(g, exc, rotate: bool) -> list[MeshPart]:
    """Pinocchio's mesh of ``g`` in the URDF colour, with a :class:`MeshWarning` naming ``exc``."""
    parts = _coal_parts(g)
    if not parts:
        cause = exc if isinstance(exc, BaseException) else None  # ``exc`` is the reader's error, or a sentence
        raise RobotFileError(f"visual {g.name!r}: {exc}") from cause
    if rotate:  # assimp reads a glTF's vertices as they are: turned to +Z up as trimesh's are
        R = GLTF_TO_URDF[:3, :3].astype(np.float32)
        parts = [MeshPart(p.vertices @ R.T, p.normals @ R.T, p.faces, p.rgba) for p in parts]
    warnings.warn(MeshWarning(f"visual {g.name!r}: {exc}; drawn from Pinocchio's mesh in the URDF colour"
                              + (" (turned +Z up; node transforms as assimp applied them)" if rotate else "")),
                  stacklevel=3)
    return parts


def own_parts(g, budget: int = FACE_BUDGET) -> list[MeshPart] | None:
    """The triangles pinvsc draws itself for visual ``g``, or None (Pinocchio's loader draws it).

    Collada through pycollada; glTF, GLB and OBJ through trimesh; an STL
    over the face budget, or a mesh of any other format, from Pinocchio's
    mesh (the latter with a :class:`MeshWarning`). Primitives and STL files
    within the budget return None.

    Raises:
        RobotFileError: the visual cannot be read by any reader (named).
    """
    suffix = _suffix(g)
    if suffix is None:
        return None
    if suffix == ".dae":
        return visual_parts(g)
    if suffix in TRIMESH_SUFFIXES:
        try:
            return trimesh_parts(g.meshPath, g.meshColor)
        except RobotFileError as exc:
            return _fallback(g, exc, rotate=suffix in GLTF_SUFFIXES)
    if suffix == ".stl":
        return _coal_parts(g) if int(getattr(g.geometry, "num_tris", 0) or 0) > budget else None
    return _fallback(g, f"mesh {g.meshPath!r}: the {suffix} format is not read by pinvsc", rotate=False)


def visual_meshes(geom, budget: int = FACE_BUDGET) -> tuple[list, list[dict]]:
    """The drawn triangles of each visual (None: Pinocchio's loader), decimated to ``budget`` faces a file.

    Returns:
        ``(parts, decimated)``: per geometry object its parts or None; and,
        for each decimated visual, ``{"visual", "file", "faces", "drawn"}``.
    """
    out, decimated = [], []
    for g in geom.geometryObjects:
        parts = own_parts(g, budget)
        if parts is not None:
            faces = sum(len(p.faces) for p in parts)
            if faces > budget:
                parts = decimate(parts, budget)
                decimated.append({"visual": g.name, "file": str(g.meshPath), "faces": faces,
                                  "drawn": sum(len(p.faces) for p in parts)})
        out.append(parts)
    return out, decimated


def _load_other(viz, g, node: str, recorder) -> None:
    """Load a non-Collada visual through Pinocchio; its failure is an error, not a warning."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        viz.loadViewerGeometryObject(g, pin.GeometryType.VISUAL)
    if not recorder.has_object(node):
        why = "; ".join(str(w.message) for w in caught) or "not supported by Meshcat"
        raise RobotFileError(f"visual {g.name!r} ({g.meshPath or type(g.geometry).__name__}) "
                             f"cannot be drawn: {why}")


def load_arm(vis, full, geom, root: str, first: list, meshes: list) -> list[str]:
    """Load the arm's visual geometry into ``vis`` at its first-frame placements.

    Args:
        vis: the ``meshcat.Visualizer`` (window: a
            :class:`~pinvsc.viz.animate.recorder.SceneRecorder`).
        full: the full model; ``geom`` its visual GeometryModel.
        geom: the visual GeometryModel.
        root: the arm's node name under ``/meshcat``.
        first: the ``pin.SE3`` of each geometry object at the first frame
            (also the still pose).
        meshes: the parts of each geometry object (:func:`visual_meshes`),
            None for those Pinocchio's loader draws.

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
    for g, M, parts in zip(geom.geometryObjects, first, meshes):
        node = viz.getViewerNodeName(g, pin.GeometryType.VISUAL)
        if parts is not None:
            vis.window.send(_SetMesh(vis[node].path.lower(), parts))
        else:
            _load_other(viz, g, vis[node].path.lower(), vis.window)
        T = M.homogeneous.copy()
        T[:3, :3] = T[:3, :3] * np.asarray(g.meshScale, dtype=float).ravel()[None, :]
        vis[node].set_transform(T)  # the first frame (also the still pose), mesh scale included
        nodes.append(node)
    return nodes
