"""Many optimisations at once, through any ``concurrent.futures.Executor``.

The default is a process pool of spawned workers on this machine, one
simulation thread each; a dask cluster's ``Client.get_executor()`` sends
the same tasks to more machines.
"""

from __future__ import annotations

import contextlib
import sys

from pinvsc.errors import ClusterError, ParameterError


def _worker_init(parent: int | None = None) -> None:
    # Ctrl-C reaches the whole process group: the parent stops the workers itself
    # (see _stop_pool), so a worker does not die mid-task printing a traceback.
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent is not None:
        exit_with_parent(parent)


def exit_with_parent(parent: int, poll_s: float = 1.0) -> None:
    """End this process when its parent ``parent`` dies (SIGKILL, SIGHUP ...: no chance to stop its pool).

    On Linux the kernel sends SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``);
    elsewhere, and as a backstop, a daemon thread checks ``os.getppid()`` every ``poll_s``
    seconds (an orphan is re-parented). A worker whose parent is already gone exits at once.
    The kernel's "parent" is the thread that started the worker: :func:`optimize_many` starts
    and stops its pool within one call, so that thread outlives the workers.
    """
    import os
    import signal
    import threading
    import time

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # no libc prctl: the polling below does it
            pass
    if os.getppid() != parent:  # died before the line above took effect
        os._exit(1)

    def watch():
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="pinvsc-parent-watch", daemon=True).start()


def _stop_pool(executor) -> None:
    """Terminate a process pool's workers now (after an error, Ctrl-C or SIGTERM), queued work cancelled."""
    processes = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.terminate()
    for p in processes:
        p.join(timeout=5)
        if p.is_alive():
            p.kill()
            p.join(timeout=5)


@contextlib.contextmanager
def process_pool(workers: int):
    """A pool of ``workers`` spawned processes on this machine, as :func:`optimize_many` makes its own:
    the simulation kernel compiled (or loaded) here first, each worker ending with its parent, and the
    workers terminated at once on an error or Ctrl-C (queued work cancelled)."""
    import concurrent.futures as cf
    import multiprocessing as mp
    import os

    from pinvsc.sim.compiling import compiled_run

    compiled_run()
    pool = cf.ProcessPoolExecutor(max_workers=max(1, workers), mp_context=mp.get_context("spawn"),
                                  initializer=_worker_init, initargs=(os.getpid(),))
    try:
        yield pool
    except BaseException:
        _stop_pool(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)  # a no-op after _stop_pool


def _optimize_task(kwargs: dict, criteria=()):
    """One :func:`optimize` call in a worker, the parent's registered ``criteria`` (``(name, fn)``) first."""
    from pinvsc.sim.integrals import install_criteria

    install_criteria(criteria)
    from pinvsc.tuning.search import optimize

    return optimize(**_worker_kwargs(kwargs))


def _optimize_bundle(bundle: list[dict], criteria=()):
    """Several :func:`optimize` calls in one worker, in lock-step (:mod:`pinvsc.tuning.lockstep`):
    their runs simulated together. Pickled as one object, the tasks keep sharing their arm and reference."""
    from functools import partial

    from pinvsc.sim.integrals import install_criteria
    from pinvsc.tuning.lockstep import LockStep
    from pinvsc.tuning.search import optimize

    install_criteria(criteria)
    return LockStep().run([partial(optimize, **_worker_kwargs(kwargs)) for kwargs in bundle])


def bundles(tasks: list[dict], workers: int = 1) -> list[list[int]]:
    """The indices of ``tasks`` in lock-step bundles, the costliest first.

    Tasks whose runs can share a batch (the same arm and reference objects, equal settings and sensor,
    one law: :func:`pinvsc.sim.batches.batch_key`) go together, at most a ``2 * workers``-th of
    the tasks in one bundle so that the pool's workers stay busy to the end (and a study keeps its
    results as bundles finish); a bundle's cost is its tasks' evaluation budgets.
    """
    from pinvsc.control.vsc import VSC
    from pinvsc.sim.batches import batch_key

    groups: dict[tuple, list[int]] = {}
    for i, t in enumerate(tasks):
        arm = t.get("arm")
        settings = t.get("settings") if t.get("settings") is not None else getattr(arm, "sim_settings", None)
        try:
            key = batch_key(arm, t.get("ref"), t.get("controller") or VSC(), settings, t.get("sensor"))
        except (TypeError, AttributeError):  # not a controller pinvsc knows how to join: a bundle of its own
            key = ("alone", i)
        groups.setdefault(key, []).append(i)
    cap = max(1, -(-len(tasks) // (2 * max(1, workers))))
    out = [g[k::-(-len(g) // cap)] for g in groups.values() for k in range(-(-len(g) // cap))]
    return sorted(out, key=lambda b: -sum(_budget(tasks[i]) for i in b))


def _budget(task: dict) -> float:
    """A task's evaluation budget, the cost :func:`bundles` balances (a per-loop layout: one per loop)."""
    maxiter = (task.get("options") or {}).get("maxiter") or 400
    layout = task.get("layout")
    stages = getattr(task.get("arm"), "nv", 1) if layout == "joint-per-loop" else 1
    return float(maxiter) * stages


def _worker_kwargs(kwargs: dict) -> dict:
    """A task's keywords as a worker runs them: one simulation thread (unless the task's ``settings``
    name a number) and no progress bar (unless its ``options`` ask for one)."""
    from dataclasses import replace

    from pinvsc.sim.settings import SimSettings

    kwargs = dict(kwargs)
    settings = kwargs.get("settings")
    if settings is None or (isinstance(settings, SimSettings) and settings.threads is None):
        base = settings if settings is not None else getattr(kwargs.get("arm"), "sim_settings", None)
        if isinstance(base, SimSettings):
            kwargs["settings"] = replace(base, threads=1)
    options = kwargs.get("options")
    if options is None or isinstance(options, dict):
        kwargs["options"] = {"progress": False, **(options or {})}
    return kwargs


def optimize_many(tasks: list[dict], executor=None, max_workers: int | None = None,
                  progress: bool | None = None, on_result=None, lockstep: bool | None = None):
    """Run several :func:`optimize` calls through a ``concurrent.futures.Executor``.

    Args:
        tasks: keyword arguments of each :func:`optimize` call (``arm`` and
            ``ref`` included; both pickle).
        executor: any ``concurrent.futures.Executor`` (a dask
            ``Client.get_executor()`` for a cluster, see :func:`dask_executor`); default: a process pool
            (spawned workers, one simulation thread each) on this machine.
        max_workers: for the default pool (default: the number of cores).
        progress: one bar over the tasks (default: when stderr is a terminal).
        on_result: called as ``on_result(index, result)`` as each one finishes (with ``lockstep``, as
            each bundle finishes).
        lockstep: run the tasks whose runs can share a batch (:func:`bundles`) together in one worker,
            in lock-step (:mod:`pinvsc.tuning.lockstep`; the same optima as one by one). Default: on
            for the default process pool, off for another executor (a cluster spreads the tasks instead).

    Criteria added with :func:`pinvsc.sim.integrals.register_criterion` go with
    each task (by reference, ``"module:qualname"``: the worker imports the
    function's module, and one it cannot import fails that task with a
    :class:`ParameterError`) and
    are registered in the worker before the task runs, for the process pool
    and Dask alike; the module must be importable there (on the workers'
    ``sys.path`` / ``PYTHONPATH``, or installed on a cluster's machines).

    Returns:
        the results in the order of ``tasks``.

    Raises:
        ParameterError: before any task is sent, when a registered criterion
            is not a module-level function of an importable module (a lambda).
    """
    import concurrent.futures as cf
    import multiprocessing as mp
    import os

    from pinvsc.sim.integrals import portable_criteria
    from pinvsc.tuning.objective import progress_bar

    criteria = portable_criteria()  # a criterion no worker can load is refused before any work starts
    own = executor is None
    if own:
        workers = max_workers or min(len(tasks), os.cpu_count() or 1)
        if workers > 1:
            # Compile (or load) the simulation kernel here first: spawned workers then
            # load it from numba's cache instead of each compiling it at once.
            from pinvsc.sim.compiling import compiled_run

            compiled_run()
        executor = cf.ProcessPoolExecutor(max_workers=max(1, workers), mp_context=mp.get_context("spawn"),
                                          initializer=_worker_init, initargs=(os.getpid(),))
    progress = sys.stderr.isatty() if progress is None else progress
    bar = progress_bar(progress, len(tasks), "optimisations")
    futures = []
    n_workers = workers if own else (max_workers or os.cpu_count() or 1)
    groups = (bundles(tasks, n_workers) if (own if lockstep is None else lockstep)
              else [[i] for i in range(len(tasks))])
    try:
        futures = [executor.submit(_optimize_bundle, [tasks[i] for i in g], criteria) if len(g) > 1
                   else executor.submit(_optimize_task, tasks[g[0]], criteria) for g in groups]
        members = {f: g for f, g in zip(futures, groups)}
        results = [None] * len(tasks)
        for f in cf.as_completed(futures):
            out = f.result()
            for i, r in zip(members[f], out if len(members[f]) > 1 else [out]):
                results[i] = r
                if on_result is not None:
                    on_result(i, r)
                if bar is not None:
                    bar.update(1)
        return results
    except BaseException:
        if own:  # the finished results were handed to on_result; the running ones are given up
            _stop_pool(executor)
        raise
    finally:
        if bar is not None:
            bar.close()
        if own:
            executor.shutdown(wait=True, cancel_futures=True)  # a no-op after _stop_pool
        else:  # after an error or Ctrl-C, leave no queued work on a shared executor (no-op when all done)
            for f in futures:
                f.cancel()


_ADDRESS_HINT = "give the scheduler's address, e.g. tcp://HOST:8786"


def _import_distributed(address: str):
    try:
        import distributed
    except ImportError as exc:
        raise ClusterError(f"cannot use the Dask cluster at {address!r}: dask.distributed is not installed; "
                           'pip install "dask[distributed]" (or pinvsc[cluster])') from exc
    return distributed


def _knock(address: str, timeout: float) -> None:
    """One handshake with ``address`` under a hard deadline, in a thread of its own (works
    inside a running event loop, e.g. a notebook). ``Client`` alone hangs forever on a port that
    accepts but does not answer (the dashboard's, dask/distributed#8071) and fails with a
    MemoryError on one that speaks another protocol."""
    import asyncio
    import concurrent.futures as cf

    from distributed import Security
    from distributed.comm import connect

    async def knock():
        args = Security().get_connection_args("client")
        try:
            comm = await asyncio.wait_for(connect(address, timeout=timeout, **args), timeout + 1.0)
        except (ValueError, TypeError) as e:
            return f"{address!r} is not a valid Dask address ({e}); {_ADDRESS_HINT}"
        except asyncio.TimeoutError:  # a TCP connection, but no Dask handshake
            return (f"something listens at {address!r} but no Dask scheduler answered within {timeout:g} s "
                    f"(the dashboard's port, 8787 by default, is not the scheduler's; {_ADDRESS_HINT})")
        except OSError as e:
            return f"no Dask scheduler reachable at {address!r} within {timeout:g} s: {e}"
        except Exception as e:  # noqa: BLE001 (garbage from a server speaking another protocol)
            return f"{address!r} does not answer as a Dask scheduler ({type(e).__name__}); {_ADDRESS_HINT}"
        await comm.close()
        return None

    with cf.ThreadPoolExecutor(1) as pool:
        problem = pool.submit(lambda: asyncio.run(knock())).result()
    if problem:
        raise ClusterError(problem)


@contextlib.contextmanager
def dask_executor(address: str, timeout: float = 10.0):
    """A ``concurrent.futures.Executor`` on a running Dask cluster, for :func:`optimize_many`,
    :func:`~pinvsc.analyses.gain_map.landscape` and :func:`~pinvsc.paper.study.run_study` (``executor=``).

    ``with dask_executor("tcp://HOST:8786") as ex: optimize_many(tasks, executor=ex)``;
    the client is closed (and any work still queued released) on leaving the block.

    Args:
        address: the scheduler's address (``tcp://HOST:8786``; docs/clusters.md).
        timeout: seconds to wait for the scheduler to answer.

    Raises:
        ClusterError: dask.distributed is not installed, ``address`` is malformed,
            or no Dask scheduler answers there within ``timeout``.
    """
    if not isinstance(address, str) or not address.strip():
        raise ClusterError(f"{address!r} is not a Dask scheduler address; {_ADDRESS_HINT}")
    if not timeout > 0:
        raise ParameterError(f"timeout={timeout!r} must be > 0 s")
    distributed = _import_distributed(address)
    _knock(address, timeout)
    problem = None
    try:
        client = distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as e:
        problem = f"no Dask scheduler reachable at {address!r} within {timeout:g} s: {e}"
    except (ValueError, TypeError) as e:
        problem = f"{address!r} is not a valid Dask address ({e}); {_ADDRESS_HINT}"
    if problem:  # raised outside the except block: the failed Client is not kept alive by the traceback
        raise ClusterError(problem)
    try:
        # pure=False: every submit is a task of its own (concurrent.futures semantics), never
        # merged with an equal-looking one by dask's argument hashing
        yield client.get_executor(pure=False)
    finally:
        client.close()
