"""Where a URDF's files are: ``package://`` and relative mesh paths resolved, every visual mesh looked for.

Meshes are needed only where something is drawn. A visual mesh that is not
there, or that is a Git LFS pointer (a text file of three lines, the first
``version https://git-lfs.github.com/spec/v1``, that a public snapshot or a
clone without ``git lfs`` holds in place of the file) does not stop a load:
:func:`check_meshes` warns once, naming every such file and why, and
``pinvsc animate`` draws a stand-in (:mod:`pinvsc.viz.animate.stand_ins`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pinvsc.errors import MeshWarning
from pinvsc.model.urdf import read_visual_meshes
from pinvsc.model.xacro_files import NOT_FOUND, find_package, package_error, search_dirs

LFS_HEADER = b"version https://git-lfs.github.com/spec/v1"  # the first line of a Git LFS pointer file


def resolve_mesh(filename: str, urdf: Path, package_dirs: Sequence[str]) -> tuple[Path | None, list[str]]:
    """Where a URDF mesh filename points: ``(path or None, folders searched)``.

    ``package://NAME/rest`` is looked up as ``DIR/NAME/rest`` for each DIR in
    ``package_dirs`` and then each parent folder of the URDF (where
    example-robot-data style trees keep their packages); ``file://`` and
    absolute paths are taken as they are; a relative path is relative to the
    URDF's folder.
    """
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        dirs = search_dirs(urdf, package_dirs)
        for d in dirs:
            if (Path(d) / rest).is_file():
                return Path(d) / rest, dirs
        return None, dirs
    name = filename[len("file://"):] if filename.startswith("file://") else filename
    p = Path(name) if Path(name).is_absolute() else urdf.resolve().parent / name
    return (p if p.is_file() else None), [str(p.parent)]


def is_lfs_pointer(path: str | Path) -> bool:
    """Whether the file is a Git LFS pointer (its first bytes are :data:`LFS_HEADER`), not the file itself."""
    try:
        with open(path, "rb") as f:
            return f.read(len(LFS_HEADER)) == LFS_HEADER
    except OSError:
        return False


@dataclass(frozen=True)
class MissingMesh:
    """A visual mesh that cannot be drawn.

    Attributes:
        link: the link whose ``<visual>`` names it.
        filename: the mesh filename as the URDF writes it.
        path: the file found, when it is a Git LFS pointer; None when no file was found.
        searched: the folders looked in.
    """

    link: str
    filename: str
    path: Path | None = None
    searched: list[str] = field(default_factory=list)

    @property
    def lfs(self) -> bool:
        """The file is there, but as a Git LFS pointer."""
        return self.path is not None


def usable_mesh(filename: str, urdf: Path, package_dirs: Sequence[str]) -> tuple[Path | None, MissingMesh | None]:
    """``(path, None)`` for a mesh file that is there, else ``(None, why)`` (``link`` left empty)."""
    found, searched = resolve_mesh(filename, urdf, package_dirs)
    if found is None:
        return None, MissingMesh("", filename, None, searched)
    if is_lfs_pointer(found):
        return None, MissingMesh("", filename, found, searched)
    return found, None


def missing_meshes(root, urdf: Path, package_dirs: Sequence[str]) -> list[MissingMesh]:
    """Every visual mesh of the URDF that is not there or is a Git LFS pointer, in file order."""
    out = []
    for link, filename in read_visual_meshes(root):
        _, why = usable_mesh(filename, urdf, package_dirs)
        if why is not None:
            out.append(MissingMesh(link, filename, why.path, why.searched))
    return out


def missing_text(missing: Sequence[MissingMesh], package_dirs: Sequence[str]) -> str:
    """What :func:`check_meshes` says of ``missing``: every file, why, and what to do."""
    absent = [m for m in missing if not m.lfs]
    lfs = [m for m in missing if m.lfs]
    parts = []
    if absent:
        files = ", ".join(f"link {m.link!r}: {m.filename!r}" for m in absent)
        parts.append(f"not found: {files}; {_absent_advice(absent, package_dirs)}")
    if lfs:
        files = ", ".join(f"link {m.link!r}: {str(m.path)!r}" for m in lfs)
        parts.append(f"Git LFS pointers (text files that stand for the meshes, not the meshes): {files}; "
                     "fetch them with `git lfs pull` in the repository they came from")
    n = len(missing)
    return (f"{n} visual mesh{'es' if n > 1 else ''} cannot be drawn (simulations do not need them; "
            "pinvsc animate draws the link's collision geometry, or a box of its inertia, in place of each): "
            + "; ".join(parts))


def _absent_advice(absent: Sequence[MissingMesh], package_dirs: Sequence[str]) -> str:
    """Where the absent files were looked for, and the package hint when their package itself is missing."""
    first = absent[0]
    package = package_of(first.filename)
    if package is not None and find_package(package, first.searched) is None:
        return str(package_error(package, package_dirs, first.searched, "the meshes' folder"))
    if package is not None:
        return f"package {package!r} is {str(find_package(package, first.searched))!r} and has no such files"
    return (f"folders searched: {first.searched}. Give package_dirs=[...] (scenario: package_dirs, CLI: "
            "--package-dir) with the folder that holds the package, or copy the meshes beside the URDF")


_WARNED: set[str] = set()  # the texts warned already: once each per process, whatever the warning filters do


def check_meshes(root, urdf: Path, package_dirs: Sequence[str]) -> list[MissingMesh]:
    """The visual meshes that cannot be drawn (:func:`missing_meshes`), warned once as one :class:`MeshWarning`.

    The warning names every such file and why (not found, or a Git LFS pointer); the same text is warned
    once per process, however often the arm is loaded.
    """
    missing = missing_meshes(root, Path(urdf), package_dirs)
    if missing:
        text = missing_text(missing, package_dirs)
        if text not in _WARNED:
            _WARNED.add(text)
            warnings.warn(MeshWarning(text), stacklevel=2)
    return missing


def package_of(filename: str) -> str | None:
    """``PKG`` of ``package://PKG/...`` (None for other URIs); a $(find) marker names its package too."""
    for prefix in ("package://", NOT_FOUND):
        if prefix in filename:
            return filename.split(prefix, 1)[1].split("/", 1)[0]
    return None
