"""Many optimisations at once, through any ``concurrent.futures.Executor``.

The default is a process pool of spawned workers on this machine, one
simulation thread each; a dask cluster's ``Client.get_executor()`` sends
the same tasks to more machines.
"""

from __future__ import annotations

import sys


def _optimize_task(kwargs: dict):
    kwargs = dict(kwargs)
    kwargs.setdefault("threads", 1)
    kwargs.setdefault("progress", False)
    from .optimize import optimize

    return optimize(**kwargs)


def optimize_many(tasks: list[dict], executor=None, max_workers: int | None = None,
                  progress: bool | None = None, on_result=None):
    """Run several :func:`optimize` calls through a ``concurrent.futures.Executor``.

    Args:
        tasks: keyword arguments of each :func:`optimize` call (``arm`` and
            ``ref`` included; both pickle).
        executor: any ``concurrent.futures.Executor`` (a dask
            ``Client.get_executor()`` for a cluster); default: a process pool
            (spawned workers, one simulation thread each) on this machine.
        max_workers: for the default pool (default: the number of cores).
        progress: one bar over the tasks (default: when stderr is a terminal).
        on_result: called as ``on_result(index, result)`` as each one finishes.

    Returns:
        the results in the order of ``tasks``.
    """
    import concurrent.futures as cf
    import multiprocessing as mp
    import os

    from .objective import _progress

    own = executor is None
    if own:
        workers = max_workers or min(len(tasks), os.cpu_count() or 1)
        executor = cf.ProcessPoolExecutor(max_workers=max(1, workers), mp_context=mp.get_context("spawn"))
    progress = sys.stderr.isatty() if progress is None else progress
    bar = _progress(progress, len(tasks), "optimisations")
    try:
        futures = [executor.submit(_optimize_task, t) for t in tasks]
        index = {f: i for i, f in enumerate(futures)}
        results = [None] * len(tasks)
        for f in cf.as_completed(futures):
            results[index[f]] = f.result()
            if on_result is not None:
                on_result(index[f], results[index[f]])
            if bar is not None:
                bar.update(1)
        return results
    finally:
        if bar is not None:
            bar.close()
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
