"""Where a URDF's files are: ``package://`` and relative mesh paths resolved, every visual mesh checked to exist."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from pinvsc.errors import RobotFileError
from pinvsc.model.urdf import read_visual_meshes
from pinvsc.model.xacro_files import NOT_FOUND, find_package, package_error, search_dirs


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


def check_meshes(root, urdf: Path, package_dirs: Sequence[str]) -> None:
    """Every visual mesh of the URDF exists, else :class:`RobotFileError` naming the folders searched."""
    missing = []
    for link, filename in read_visual_meshes(root):
        found, searched = resolve_mesh(filename, urdf, package_dirs)
        if found is None:
            missing.append((link, filename, searched))
    if not missing:
        return
    link, filename, searched = missing[0]
    more = f" (and {len(missing) - 1} more meshes)" if len(missing) > 1 else ""
    package = package_of(filename)
    if package is not None and find_package(package, searched) is None:
        raise package_error(package, package_dirs, searched, f"link {link!r}: mesh {filename!r}{more}")
    if package is not None:
        raise RobotFileError(f"link {link!r}: mesh {filename!r} not found{more}: package {package!r} is "
                             f"{str(find_package(package, searched))!r} and has no such file")
    raise RobotFileError(
        f"link {link!r}: mesh {filename!r} not found{more}; folders searched: {searched}. "
        "Give package_dirs=[...] (scenario: package_dirs, CLI: --package-dir) with the folder "
        "that holds the package, or copy the meshes beside the URDF")


def package_of(filename: str) -> str | None:
    """``PKG`` of ``package://PKG/...`` (None for other URIs); a $(find) marker names its package too."""
    for prefix in ("package://", NOT_FOUND):
        if prefix in filename:
            return filename.split(prefix, 1)[1].split("/", 1)[0]
    return None
