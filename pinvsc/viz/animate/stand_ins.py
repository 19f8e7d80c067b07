"""What the animation draws for a visual mesh that is not there: the link's collision geometry, or a box of its inertia.

A public snapshot of a description often lacks some mesh files, or holds
Git LFS pointers in their place (:mod:`pinvsc.model.packages`). The page is
still written: each ``<visual>`` whose mesh cannot be drawn is taken out of
the URDF the page is built from, and its link gets, in this order,

1. its ``<collision>`` geometry, each element whose geometry is a primitive
   or a mesh file that is there (its own origin; the missing visual's
   ``<material>``, so the colour stays, else a light grey), or
2. the box of its inertia: the solid box of the link's mass whose principal
   moments are the link's, ``a^2 = 6 (I_2 + I_3 - I_1) / m`` (and cyclic),
   centred and turned as the inertia (each side at least 2 % of the
   longest, and 1 mm), or
3. nothing, when the link has neither (it is said so).

:func:`substitute` says which for each link (``stand_ins`` in the page's
JSON, the report of :func:`pinvsc.viz.animate.export.export_report`, the
lines ``pinvsc animate`` prints).
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np

PRIMITIVES = ("box", "cylinder", "sphere", "capsule")
# The colour of a stand-in whose missing visual had no <material> (Pinocchio would draw it black).
STAND_IN_RGBA = (0.7, 0.72, 0.78, 1.0)
MIN_SIDE = 1e-3  # [m] the thinnest side of an inertia box


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    try:
        values = [float(v) for v in (text or "").split()]
    except ValueError:
        values = []
    return np.array(values if len(values) == n else [default] * n, dtype=float)


def _geometry_text(geometry: ET.Element) -> str | None:
    """A collision geometry in words, or None when it cannot be drawn (an unknown shape)."""
    for shape in geometry:
        if shape.tag == "mesh":
            return f"mesh {shape.get('filename')!r}"
        if shape.tag in PRIMITIVES:
            size = " ".join(f"{k} {v}" for k, v in shape.attrib.items())
            return f"{shape.tag} {size}".strip()
    return None


def _drawable_collisions(link: ET.Element, urdf: Path, package_dirs: Sequence[str]) -> list[tuple[ET.Element, str]]:
    """``(collision element, its geometry in words)`` for each collision of ``link`` that can be drawn."""
    from pinvsc.model.packages import usable_mesh

    out = []
    for col in link.findall("collision"):
        geometry = col.find("geometry")
        if geometry is None or (what := _geometry_text(geometry)) is None:
            continue
        mesh = geometry.find("mesh")
        if mesh is not None and usable_mesh(mesh.get("filename", ""), urdf, package_dirs)[0] is None:
            continue  # missing too, or a pointer
        out.append((col, what))
    return out


def inertia_box(link: ET.Element) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(sides (3,) [m], centre (3,) [m], rotation (3, 3))`` of the box of the link's inertia, in the
    link frame; None without a positive mass and a finite inertia."""
    inertial = link.find("inertial")
    if inertial is None or inertial.find("mass") is None or inertial.find("inertia") is None:
        return None
    try:
        mass = float(inertial.find("mass").get("value", "0"))
        i = {k: float(inertial.find("inertia").get(k, "0")) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    except ValueError:
        return None
    tensor = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                       [i["ixz"], i["iyz"], i["izz"]]])
    if not (mass > 0 and np.isfinite(tensor).all()):
        return None
    moments, axes = np.linalg.eigh(tensor)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    squares = 6.0 * (moments.sum() - 2.0 * moments) / mass  # a^2 = 6 (I2 + I3 - I1) / m
    sides = np.sqrt(np.clip(squares, 0.0, None))
    sides = np.maximum(sides, max(0.02 * float(sides.max()), MIN_SIDE))
    origin = inertial.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3)
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
    return sides, xyz, _rpy_matrix(rpy) @ axes


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    import pinocchio as pin

    return np.asarray(pin.rpy.rpyToMatrix(*map(float, rpy)))


def _visual(origin_xyz, origin_rpy, geometry: ET.Element, material: ET.Element | None) -> ET.Element:
    visual = ET.Element("visual")
    ET.SubElement(visual, "origin", xyz=" ".join(f"{v!r}" for v in map(float, origin_xyz)),
                  rpy=" ".join(f"{v!r}" for v in map(float, origin_rpy)))
    visual.append(geometry)
    if material is not None:
        visual.append(copy.deepcopy(material))
    return visual


def _stand_in(link: ET.Element, material, urdf: Path, package_dirs: Sequence[str]) -> str:
    """Append the link's stand-in visuals; return what is drawn, in words."""
    import pinocchio as pin

    collisions = _drawable_collisions(link, urdf, package_dirs)
    if collisions:
        for col, _ in collisions:
            visual = ET.Element("visual")
            for child in col:
                if child.tag in ("origin", "geometry"):
                    visual.append(copy.deepcopy(child))
            if material is not None:
                visual.append(copy.deepcopy(material))
            link.append(visual)
        return "its collision geometry (" + "; ".join(what for _, what in collisions) + ")"
    box = inertia_box(link)
    if box is None:
        return "nothing (the link has no collision geometry to draw and no inertia)"
    sides, centre, rotation = box
    geometry = ET.Element("geometry")
    ET.SubElement(geometry, "box", size=" ".join(f"{v:.6g}" for v in sides))
    link.append(_visual(centre, np.asarray(pin.rpy.matrixToRpy(rotation)), geometry, material))
    return "a box of its inertia (" + " x ".join(f"{v:.3g}" for v in sides) + " m)"


def substitute(root: ET.Element, urdf: Path, package_dirs: Sequence[str]) -> list[dict]:
    """Replace, in ``root`` (changed in place), every visual whose mesh cannot be drawn by its link's stand-in.

    Returns:
        One ``{"link", "files", "drawn"}`` per link that had such a visual: the
        mesh filenames taken out (a Git LFS pointer marked so) and what is drawn
        instead, in words.
    """
    from pinvsc.model.packages import usable_mesh

    out = []
    for link in root.findall("link"):
        bad, files = [], []
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is None or not mesh.get("filename"):
                continue
            _, why = usable_mesh(mesh.get("filename"), Path(urdf), package_dirs)
            if why is not None:
                bad.append(visual)
                files.append(mesh.get("filename") + (" (a Git LFS pointer)" if why.lfs else " (not found)"))
        if not bad:
            continue
        material = next((v.find("material") for v in bad if v.find("material") is not None), None)
        if material is None:
            material = ET.Element("material", name="pinvsc_stand_in")
            ET.SubElement(material, "color", rgba=" ".join(f"{c:g}" for c in STAND_IN_RGBA))
        for visual in bad:
            link.remove(visual)
        out.append({"link": link.get("name", "?"), "files": files,
                    "drawn": _stand_in(link, material, Path(urdf), package_dirs)})
    return out
