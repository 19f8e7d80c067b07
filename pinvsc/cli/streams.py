"""The command's streams: text any terminal prints, a closed stderr tolerated, a reader gone from stdout seen."""

from __future__ import annotations

import os
import sys


def tolerant_streams() -> list:
    """stdout and stderr print any text (a non-ASCII path on an ASCII terminal as ``\\xe9``); the old settings."""
    old = []
    for stream in (sys.stdout, sys.stderr):
        errors = getattr(stream, "errors", None)
        if hasattr(stream, "reconfigure") and errors not in (None, "backslashreplace"):
            try:
                stream.reconfigure(errors="backslashreplace")
                old.append((stream, errors))
            except (ValueError, OSError, AttributeError):  # a stream that cannot change: leave it
                pass
    return old


def say(text: str) -> None:
    """A line on stderr, even when stderr is a closed pipe (then nothing)."""
    try:
        print(text, file=sys.stderr)
    except (OSError, ValueError):
        pass


def stdout_gone() -> bool:
    """Is stdout a pipe whose reader has gone (``pinvsc simulate | head -1``)? Then it is pointed at
    /dev/null, so that the interpreter's last flush is quiet too (Python's documented recipe)."""
    import select

    try:
        fd = sys.stdout.fileno()
        poll = select.poll()
        poll.register(fd, select.POLLOUT)
        events = dict(poll.poll(0)).get(fd, 0)  # a pipe without reader: POLLERR; a socket: POLLHUP
    except (OSError, ValueError, AttributeError):
        return False
    if not events & (select.POLLERR | select.POLLHUP):
        return False
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
    except OSError:
        pass
    return True
