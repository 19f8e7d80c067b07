"""What the ``pinvsc`` command does around a command: tolerant streams, a closed pipe, warnings, the exit.

:func:`pinvsc.cli.parser.main` calls these; none imports anything heavy.
"""

from __future__ import annotations

import os
import sys
import warnings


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


MESSAGE_MAX = 8000  # characters of one error line; a longer one is cut in its middle (a backstop: values are
# cut where they are echoed, pinvsc.errors.shown)


def say(text: str) -> None:
    """A line on stderr, even when stderr is a closed pipe (then nothing); at most :data:`MESSAGE_MAX`
    characters, its middle cut and the cut said (its start names the element, its end the choices)."""
    if len(text) > MESSAGE_MAX:
        keep = MESSAGE_MAX // 2
        text = f"{text[:keep]} [... {len(text) - 2 * keep} characters cut ...] {text[-keep:]}"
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


PYTHON_FORMAT = warnings.formatwarning


def format_warning(message, category, filename, lineno, line=None) -> str:
    """pinvsc's own warnings as ``pinvsc: warning: ...`` lines, like its errors; others as Python prints them."""
    from pinvsc.errors import LimitWarning, MeshWarning, ParameterWarning

    if issubclass(category, (ParameterWarning, LimitWarning, MeshWarning)):
        return f"pinvsc: warning: {message}\n"
    return PYTHON_FORMAT(message, category, filename, lineno, line)


def forget_interrupt_in_exec() -> None:
    """Clear CPython's "unhandled Ctrl-C" mark: every interrupt has been handled once ``main`` ends.

    CPython marks an interrupt that escapes ``exec``/``eval`` of a string (a dataclass or a namedtuple
    being made during a lazy import, scipy.stats' for one) as unhandled, even when a caller catches it;
    at exit the interpreter then kills itself with SIGINT (status -2), after ``main`` has saved the
    results and returned 130. The mark is reset at the start of each such ``exec``
    (``run_eval_code_obj`` in CPython's pythonrun.c), so one empty ``exec`` of a string clears it.
    """
    exec("None")  # noqa: S102 -- a constant, for the side effect above
