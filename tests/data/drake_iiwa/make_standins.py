"""Write the small glTF stand-ins of Drake's iiwa14 visual meshes (see README.md).

    python tests/data/drake_iiwa/make_standins.py ORIGINAL_VISUAL_DIR [FACES]

ORIGINAL_VISUAL_DIR is drake_models' iiwa_description/meshes/iiwa14/visual.
Each .gltf keeps its JSON as it is (nodes, node transforms, materials, names)
except the one mesh primitive's accessors, buffer views and buffer, which
hold the triangles decimated (pinvsc's vertex clustering) to at most FACES
(default 1200) triangles, with area-weighted normals; asset.extras says so.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from pinvsc.viz.animate.mesh_files import MeshPart, decimate, vertex_normals

OUT = Path(__file__).parent / "drake_models" / "iiwa_description" / "meshes" / "iiwa14" / "visual"
DTYPES = {5126: np.float32, 5125: np.uint32, 5123: np.uint16}


def _read(gltf: dict, folder: Path, index: int) -> np.ndarray:
    acc = gltf["accessors"][index]
    view = gltf["bufferViews"][acc["bufferView"]]
    data = (folder / gltf["buffers"][view["buffer"]]["uri"]).read_bytes()
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    width = {"VEC3": 3, "SCALAR": 1}[acc["type"]]
    return np.frombuffer(data, DTYPES[acc["componentType"]], acc["count"] * width, start).reshape(-1, width)


def standin(src: Path, faces: int) -> None:
    gltf = json.loads(src.read_text())
    (prim,) = [p for m in gltf["meshes"] for p in m["primitives"]]
    v = _read(gltf, src.parent, prim["attributes"]["POSITION"]).astype(float)
    f = _read(gltf, src.parent, prim["indices"]).reshape(-1, 3).astype(np.int64)
    (part,) = decimate([MeshPart(v, vertex_normals(v, f), f, (1, 1, 1, 1))], faces)
    arrays = [part.vertices.astype(np.float32), part.normals.astype(np.float32), part.faces.astype(np.uint16).ravel()]
    blob, views = b"", []
    for a in arrays:
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": a.nbytes})
        blob += a.tobytes() + b"\0" * (-a.nbytes % 4)
    keys = [prim["attributes"]["POSITION"], prim["attributes"]["NORMAL"], prim["indices"]]
    for i, (key, a) in enumerate(zip(keys, arrays)):
        acc = gltf["accessors"][key]
        acc.update(bufferView=i, byteOffset=0, count=len(a) if a.ndim == 2 else a.size)
        acc["min"], acc["max"] = ([float(x) for x in a.min(axis=0)], [float(x) for x in a.max(axis=0)]) \
            if a.ndim == 2 else ([int(a.min())], [int(a.max())])
        gltf["bufferViews"][i].update(views[i])
        if a.ndim == 1:
            gltf["accessors"][key]["componentType"] = 5123
    gltf["bufferViews"] = gltf["bufferViews"][:3]
    gltf["buffers"][0]["byteLength"] = len(blob)
    gltf["asset"]["extras"] = {"pinvsc": f"stand-in: {len(f)} triangles decimated to {len(part.faces)}"}
    (OUT / src.name).write_text(json.dumps(gltf, indent=2) + "\n")
    (OUT / gltf["buffers"][0]["uri"]).write_bytes(blob)
    print(f"{src.name}: {len(f)} -> {len(part.faces)} triangles, {len(blob)} bytes")


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    for path in sorted(Path(sys.argv[1]).glob("*.gltf")):
        standin(path, int(sys.argv[2]) if len(sys.argv) > 2 else 1200)
