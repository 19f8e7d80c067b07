"""Atomic file output: write to a temporary file beside the target, then rename.

A reader never sees a half-written result, and an interrupted run leaves the
previous file (or none), never a truncated one.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np


def _umask() -> int:
    """The process umask, read without changing it (os.umask would set it for every thread)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    umask = os.umask(0o022)  # no /proc: read by setting, at once restored
    os.umask(umask)
    return umask


def _tmp_beside(path: Path, suffix: str):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    # mkstemp makes the file 0600; results are for sharing: the usual 0644 (less the umask)
    os.chmod(tmp, 0o666 & ~_umask())
    return fd, Path(tmp)


def write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    path = Path(path)
    fd, tmp = _tmp_beside(path, ".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path, data) -> Path:
    """Write ``data`` as indented JSON atomically (numpy values converted; inf as "inf")."""
    return write_text(path, json.dumps(_jsonable(data), indent=2) + "\n")


def save_figure(fig, path, dpi: int = 120) -> Path:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    fd, tmp = _tmp_beside(path, path.suffix)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path


def read_json(path):
    """Read JSON written by :func:`write_json` ("inf" strings back to floats)."""

    def back(obj):
        if isinstance(obj, dict):
            return {k: back(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [back(v) for v in obj]
        if obj in ("inf", "-inf", "nan"):
            return float(obj)
        return obj

    return back(json.loads(Path(path).read_text(encoding="utf-8")))


def _writable_ancestor(path: Path, flag: str) -> None:
    """The nearest existing ancestor of ``path`` is a folder this process may write in."""
    from pinvsc.errors import OutputError

    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{flag} {str(path)!r}: {str(parent)!r} is a file, so nothing can be "
                                  "written under it; choose another path")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise OutputError(f"{flag} {str(path)!r}: no permission to write in {str(parent)!r}")
            return


def check_output_dir(path, flag: str = "--out") -> Path:
    """Raise :class:`~pinvsc.errors.OutputError` now if ``path`` cannot become an output folder."""
    from pinvsc.errors import OutputError

    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise OutputError(f"{flag} {str(path)!r} is a file, not a folder; give a folder to write into")
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputError(f"{flag} {str(path)!r}: no permission to write in it")
        return path
    _writable_ancestor(path, flag)
    return path


def check_output_file(path, flag: str = "--out") -> Path:
    """Raise :class:`~pinvsc.errors.OutputError` now if ``path`` cannot be written as a file."""
    from pinvsc.errors import OutputError

    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{flag} {str(path)!r} is a folder; give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"{flag} {str(path)!r}: no permission to overwrite it")
    _writable_ancestor(path, flag)
    return path
