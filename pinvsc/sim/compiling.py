"""The first run's note: the simulation kernels are compiled once, and the user is told so.

:func:`pinvsc.sim.stepping.compiled_run` compiles one form of the simulation
loop (``stepping.KERNELS``: serial, parallel or the generator, each the
first time a run needs it, with the kernels it calls) with numba, or loads
it from numba's on-disk cache. The first time on a machine that takes
about :data:`COMPILE_S` seconds, measured with an empty ``NUMBA_CACHE_DIR``
on a quiet 2-core machine (2026-12-24, docs/simulation.md "The first
compile, cut"): the whole first ``pinvsc simulate`` of the paper arm 8.4 and
8.6 s (16.7 and 17.1 s before the cut), the first ``pinvsc optimize`` after
it 6.2 s more (the parallel loop); a busy machine takes two or three times
as long. Without a word the user thinks it hangs, so :func:`compiled_run`
wraps it: before a compile it says once on stderr ``pinvsc: compiling the
simulation kernels (first run only, about 10 s, longer on a busy
machine)...``.

"Not cached yet" is read from numba's own cache index of the loop's form (e.g. the
``stepping.run_serial-*.nbi`` file in its ``__pycache__`` or ``NUMBA_CACHE_DIR``):
the entry for :data:`~pinvsc.sim.stepping.RUN_SIGNATURE`, this machine and
this source, the key numba looks up itself. That is one small pickle read,
and honest: a stale index (the source changed) has no entry. Should numba's
cache internals change, the note falls back on timing the compile: it is
said once the call has taken :data:`SAY_AFTER_S`.
"""

from __future__ import annotations

import sys
import threading

COMPILE_S = 10  # [s] about how long the first compile takes (module doc)
SAY_AFTER_S = 1.0  # [s] the fallback: said when the call takes longer than this
NOTE = ("pinvsc: compiling the simulation kernels (first run only, about {s} s, longer on a busy machine; "
        "later runs load them from numba's cache)...")

_said = False


def kernels_cached(kind: str = "serial") -> bool | None:
    """Whether the loop ``kind`` (:data:`pinvsc.sim.stepping.KERNELS`) is compiled in this process or in
    numba's cache for this machine and source.

    Returns:
        True or False; None when numba's cache cannot be read (its internals changed).
    """
    from pinvsc.sim import stepping

    run = stepping.KERNELS[kind]
    if run.signatures:
        return True
    try:
        cache = run._cache  # numba's FunctionCache of a cache=True function
        index = cache._cache_file._load_index()  # {} when missing or stale (another source or numba)
        key = cache._index_key(stepping.RUN_SIGNATURE, run.targetctx.codegen())
    except Exception:  # noqa: BLE001 (numba's private API: any change means "cannot tell")
        return None
    return key in index


def say(stream=None) -> None:
    """The note, once per process."""
    global _said
    if _said:
        return
    _said = True
    try:
        print(NOTE.format(s=COMPILE_S), file=stream or sys.stderr, flush=True)
    except (OSError, ValueError):  # a closed stderr
        pass


def compiled_run(kind: str = "serial"):
    """:func:`pinvsc.sim.stepping.compiled_run`, saying first (once) when it is about to compile."""
    from pinvsc.sim import stepping

    cached = kernels_cached(kind)
    if cached:
        return stepping.compiled_run(kind)
    if cached is False:
        say()
        return stepping.compiled_run(kind)
    timer = threading.Timer(SAY_AFTER_S, say)  # cannot tell: say it if the call is slow
    timer.daemon = True
    timer.start()
    try:
        return stepping.compiled_run(kind)
    finally:
        timer.cancel()
