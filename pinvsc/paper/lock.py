"""One study run per output folder: a lock file holding the running process's id.

Two runs into one folder would both do all the work and overwrite each
other's ``results.json``. The lock is created with ``O_CREAT | O_EXCL`` (atomic
on a local file system); a lock left by a process that is no longer running
(SIGKILL, a power cut) is taken over with a note (docs/study.md, "Resuming").
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

from pinvsc.errors import ResumeError

LOCK_NAME = ".pinvsc-paper.lock"
# a lock file without a readable pid is a run between creating and writing it, unless it is this old [s]
UNWRITTEN_STALE_S = 10.0


def _holder(path: Path) -> int | None:
    """The pid written in the lock file, None if it holds none (or is gone)."""
    try:
        text = path.read_text(encoding="ascii", errors="replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user counts)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def _stale(path: Path, pid: int | None) -> bool:
    if pid is not None:
        return not pid_alive(pid)
    try:
        return time.time() - path.stat().st_mtime > UNWRITTEN_STALE_S
    except OSError:  # removed meanwhile: free
        return True


def _take(path: Path, out: Path, log) -> None:
    for attempt in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError as exc:
            pid = _holder(path)
            if attempt or not _stale(path, pid):
                who = f"pid {pid}" if pid is not None else "a process that has not written its pid yet"
                raise ResumeError(f"{str(out)!r} is in use by another 'pinvsc paper' run ({who}; lock file "
                                  f"{path.name}). Nothing was changed; wait for it to finish, or use another "
                                  "--out") from exc
            log(f"note: {str(out)!r}: taking over the lock of pid {pid if pid is not None else '?'}, "
                "which is no longer running")
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
            continue
        with os.fdopen(fd, "w", encoding="ascii") as f:
            f.write(f"{os.getpid()}\n")
        return


@contextlib.contextmanager
def study_lock(out: Path, log=print):
    """Hold ``out``'s lock for the block; :class:`ResumeError` naming ``out`` and the other pid if a running
    process holds it. The lock file is removed on leaving (also on an error or Ctrl-C)."""
    path = Path(out) / LOCK_NAME
    _take(path, Path(out), log)
    try:
        yield path
    finally:
        if _holder(path) == os.getpid():
            with contextlib.suppress(OSError):
                path.unlink()
