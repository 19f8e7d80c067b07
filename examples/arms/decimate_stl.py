"""Replace STL meshes by small stand-ins of the same format (binary STL).

How the meshes under ``examples/arms/*/`` were made from the vendors' originals:

    python examples/arms/decimate_stl.py SRC.stl DST.stl [--faces 400]

Vertex clustering on a grid: the vertices of each cell are merged into their
mean and collapsed faces dropped, the cell grown by 15 % until at most ``faces``
faces remain (numpy + trimesh only). Quadric decimation
(``trimesh.Trimesh.simplify_quadric_decimation`` with ``fast-simplification``)
was tried first and stalls on these CAD exports at 50-90 % of the faces (long
sliver triangles), hence the clustering. Vertex coordinates
stay in the mesh's own frame and units, so the URDF's ``<origin>``/``scale``
apply unchanged; only the shape's detail is lost.
"""

import argparse

import numpy as np
import trimesh


def cluster(mesh, cell):
    """Merge the vertices of each grid cell of size ``cell`` into their mean."""
    keys = np.floor((mesh.vertices - mesh.bounds[0]) / cell).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    counts = np.bincount(inverse)
    verts = np.zeros((len(counts), 3))
    np.add.at(verts, inverse, mesh.vertices)
    verts /= counts[:, None]
    faces = inverse[mesh.faces]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = np.unique(np.sort(faces[keep], axis=1), axis=0, return_index=True)[1]
    faces = inverse[mesh.faces][keep][np.sort(faces)]
    out = trimesh.Trimesh(verts, faces, process=True)
    out.remove_unreferenced_vertices()
    return out


def decimate(src, dst, faces=400):
    mesh = trimesh.load(src, force="mesh")
    n0 = len(mesh.faces)
    small = mesh
    if n0 > faces:
        cell = mesh.scale / 200.0
        while len(small.faces) > faces:
            small = cluster(mesh, cell)
            cell *= 1.15
    small.export(dst, file_type="stl")  # binary STL
    return n0, len(small.faces), mesh.bounds, small.bounds


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src")
    parser.add_argument("dst")
    parser.add_argument("--faces", type=int, default=400)
    args = parser.parse_args()
    n0, n1, b0, b1 = decimate(args.src, args.dst, args.faces)
    print(f"{args.src}: {n0} -> {n1} faces; bounds {b0.tolist()} -> {b1.tolist()}")


if __name__ == "__main__":
    main()
