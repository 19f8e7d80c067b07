"""Atomic file output: write to a temporary file beside the target, then rename.

A reader never sees a half-written result, and an interrupted run leaves the
previous file (or none), never a truncated one.

Only regular files are ever replaced: an output path that is a device, a
FIFO, a socket or lies on a kernel file system (/proc, /sys, /dev) is an
:class:`~pinvsc.errors.OutputError` before any work (:func:`check_output_file`,
:func:`check_output_dir`) and again at write time, and an ``OSError`` while
writing (disk full, no permission, a read-only file system, an I/O error)
becomes an ``OutputError`` naming the file, with no partial file left
(docs/output-safety.md).
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
import tempfile
from contextlib import contextmanager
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


# File systems whose files are the kernel's switches and devices, never results.
KERNEL_FILESYSTEMS = frozenset({
    "proc", "sysfs", "devtmpfs", "devpts", "cgroup", "cgroup2", "debugfs", "securityfs", "tracefs", "configfs",
    "pstore", "bpf", "efivarfs", "binfmt_misc", "fusectl", "mqueue", "hugetlbfs", "autofs", "nsfs", "rpc_pipefs"})
# Where there is no /proc/self/mounts to read: the usual mount points of those file systems.
KERNEL_PREFIXES = ("/proc", "/sys", "/dev")
NOT_KERNEL_PREFIXES = ("/dev/shm",)  # a tmpfs under /dev that is for files
KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
         (stat.S_ISSOCK, "a socket"))
INSTEAD = ("; to keep no result file, leave the option out where it is optional (optimize --out; --quiet "
           "silences the progress bar), else give a regular path, e.g. in a temporary folder")


def _mounts() -> list[tuple[str, str]]:
    """``(mount point, file system type)`` of every mount, longest mount point first (empty without /proc)."""
    try:
        with open("/proc/self/mounts", encoding="utf-8", errors="replace") as f:
            rows = [line.split()[1:3] for line in f if len(line.split()) >= 3]
    except OSError:
        return []
    unescape = lambda text: re.sub(r"\\([0-7]{3})", lambda m: chr(int(m.group(1), 8)), text)  # noqa: E731
    # longest first; among mounts on one point, the last mounted (the one in view) first
    return sorted(((unescape(point), kind) for point, kind in reversed(rows)), key=lambda r: -len(r[0]))


def _within(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip("/") + "/")


def kernel_filesystem(path) -> str | None:
    """The kernel file system (``"proc"``, ``"sysfs"`` ...) ``path`` lies on, or None for an ordinary one."""
    real = os.path.realpath(path)
    mounts = _mounts()
    for point, kind in mounts:
        if _within(real, point):
            return kind if kind in KERNEL_FILESYSTEMS else None
    if not mounts and any(_within(real, r) for r in KERNEL_PREFIXES) \
            and not any(_within(real, r) for r in NOT_KERNEL_PREFIXES):
        return "a kernel file system"
    return None


def special_kind(path) -> str | None:
    """What ``path`` is if it exists and is neither a regular file nor a folder ("a FIFO (named pipe)" ...)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    for test, kind in KINDS:
        if test(mode):
            return kind
    return None if stat.S_ISREG(mode) or stat.S_ISDIR(mode) else "not a regular file"


def refuse_special(path, flag: str = "output") -> None:
    """An :class:`~pinvsc.errors.OutputError` if ``path`` is a device, FIFO, socket or on a kernel file system."""
    from pinvsc.errors import OutputError

    kind = special_kind(path)
    if kind is not None:
        raise OutputError(f"{flag} {str(path)!r} is {kind}, not a regular file: pinvsc never writes onto or "
                          f"replaces one" + INSTEAD)
    fs = kernel_filesystem(path)
    if fs is not None:
        raise OutputError(f"{flag} {str(path)!r} lies on {fs} (the kernel's files, not a place for results); "
                          "choose a path on an ordinary file system")


def write_error(path, exc: OSError):
    """The :class:`~pinvsc.errors.OutputError` of an ``OSError`` while writing ``path`` (disk full, EPERM ...)."""
    from pinvsc.errors import OutputError

    name = errno.errorcode.get(exc.errno, "OSError") if exc.errno else type(exc).__name__
    return OutputError(f"writing {str(path)!r} failed: {exc.strerror or exc} ({name}); nothing was written "
                       "there (a previous file is kept)")


def _tmp_beside(path: Path, suffix: str):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    try:  # mkstemp makes the file 0600; results are for sharing: the usual 0644 (less the umask)
        os.chmod(tmp, 0o666 & ~_umask())
    except BaseException:
        os.close(fd)
        os.unlink(tmp)
        raise
    return fd, Path(tmp)


def _target(path) -> Path:
    """Where a write of ``path`` lands: a symbolic link's target (the link is kept), checked to be replaceable."""
    path = Path(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    refuse_special(path)
    return path


def _replace(tmp: Path, path: Path) -> None:
    # the last look before the rename: a FIFO or device made at the path during the work stays untouched
    refuse_special(path)
    os.replace(tmp, path)


@contextmanager
def _atomic(path: Path, suffix: str):
    """``(fd, tmp)``: a temporary file beside ``path``, renamed onto it when the block ends; removed on any
    error, an OSError becoming an OutputError naming ``path``."""
    tmp = None
    try:
        fd, tmp = _tmp_beside(path, suffix)
        yield fd, tmp
        _replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise write_error(path, exc) from exc
        raise


def write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (an OSError becomes an OutputError naming ``path``)."""
    path = _target(path)
    with _atomic(path, ".tmp") as (fd, _):
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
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


def json_text(data) -> str:
    """``data`` as the indented JSON :func:`write_json` writes (numpy values converted; inf as "inf")."""
    return json.dumps(_jsonable(data), indent=2) + "\n"


def write_json(path, data) -> Path:
    """Write ``data`` as indented JSON atomically (numpy values converted; inf as "inf")."""
    return write_text(path, json_text(data))


def save_figure(fig, path, dpi: int = 120) -> Path:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    try:
        path = _target(path)
        with _atomic(path, path.suffix) as (fd, tmp):
            os.close(fd)
            fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
    return path


def rescue_text(text: str, name: str) -> Path | None:
    """Save ``text`` to a new file ``pinvsc-NAME-*`` in the system's temporary folder, or None if that fails too.

    Where a result goes when its own output cannot be written, so that a long computation is not lost.
    """
    stem, dot, suffix = name.rpartition(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f"pinvsc-{stem or name}-", suffix=f".{suffix}" if dot else "")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
    except OSError:
        return None
    return Path(tmp)


def read_json(path):
    """Read JSON written by :func:`write_json` ("inf" strings back to floats); nesting deeper than
    :data:`pinvsc.checks.MAX_NESTING` or a text over :data:`pinvsc.checks.MAX_TEXT` characters is a
    ``ValueError`` (as a damaged file is), never a RecursionError."""
    from pinvsc.checks import parse_bounded

    def back(obj):
        if isinstance(obj, dict):
            return {k: back(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [back(v) for v in obj]
        if obj in ("inf", "-inf", "nan"):
            return float(obj)
        return obj

    return back(parse_bounded(json.loads, Path(path).read_text(encoding="utf-8")))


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
    refuse_special(path, flag)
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
    refuse_special(path, flag)
    if path.is_dir():
        raise OutputError(f"{flag} {str(path)!r} is a folder; give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"{flag} {str(path)!r}: no permission to overwrite it")
    _writable_ancestor(path, flag)
    return path


def check_output_files(folder, names, flag: str = "--out") -> Path:
    """:func:`check_output_file` for each of ``names`` in ``folder`` (the files a command will write there);
    returns ``folder``."""
    folder = Path(folder)
    for name in names:
        check_output_file(folder / name, flag)
    return folder


def same_file(a, b) -> bool:
    """Do paths ``a`` and ``b`` name one file: the same path once symbolic links are resolved, or (both
    existing) the same inode (a hard link, a bind mount)?"""
    try:
        if os.path.realpath(a) == os.path.realpath(b):
            return True
        return os.path.exists(a) and os.path.exists(b) and os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def refuse_inputs(outputs, inputs, flag: str = "--out") -> None:
    """No output is an input: an :class:`~pinvsc.errors.OutputError` if one of ``outputs`` (paths) is
    one of ``inputs`` (``(what, path)``: the scenario, the URDF, a mesh, a CSV, a controller file, user
    code) by :func:`same_file`, before the work, so that a typo (``animate arm.toml --out arm.urdf``)
    never replaces an input by a result (docs/output-safety.md)."""
    from pinvsc.errors import OutputError

    inputs = list(inputs)
    for out in outputs:
        for what, path in inputs:
            if same_file(out, path):
                via = "" if os.path.realpath(out) == os.path.abspath(out) else \
                    f" (through a link, {os.path.realpath(out)!r})"
                raise OutputError(f"{flag}: {str(out)!r}{via} is the input {what} {str(path)!r} of this command: "
                                  "writing there would replace it by a result; choose another name")
