"""Searches in lock-step: several optimisations advance together, their runs simulated as one batch.

A search asks for one or two gain sets at a time (a simplex step), while the batched simulation is at
its best on many runs at once. :class:`LockStep` runs each search of a group in a thread of its own,
scipy's searches unchanged; every simulation a search asks for (its objective's populations, the run
that checks a stage's optimum: :func:`simulate_metrics`) is handed to the lock-step instead, and the
search's thread waits. When every live search waits, the lock-step simulates the requests that can
share a batch (:func:`batch_key`: the same arm, reference, settings, sensor and law) as ONE
:func:`pinvsc.simulate` call, in the thread that called :meth:`LockStep.run`, and hands each search
its own runs back (:meth:`pinvsc.sim.results.SimResult.runs`).

The runs of a batch are independent (each is integrated on its own: :mod:`pinvsc.sim.stepping`), so a
search sees the same numbers as alone and takes the same steps to the same optimum
(``tests/test_lockstep.py``). Only the calling thread simulates: Pinocchio's data and numba's
threads are never shared by two threads at once, and the search threads do scipy's arithmetic.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from pinvsc.sim.batches import batch_key, simulate_group
from pinvsc.sim.loop import simulate

_local = threading.local()


def current():
    """The :class:`LockStep` the calling thread's searches go through, or None (simulate directly)."""
    return getattr(_local, "lockstep", None)


def simulate_metrics(arm, ref, controller, settings=None, sensor=None):
    """``simulate(..., record="metrics")``, through the calling thread's lock-step when it has one."""
    lockstep = current()
    if lockstep is None:
        return simulate(arm, ref, controller, settings=settings, sensor=sensor, record="metrics")
    return lockstep.request(arm, ref, controller, settings, sensor)


@dataclass(eq=False)
class _Request:
    arm: object
    ref: object
    controller: object
    settings: object
    sensor: object
    key: tuple  # batch_key: requests with equal keys share one simulate call
    result: object = None
    error: BaseException | None = None
    done: bool = False


class LockStep:
    """Run searches (zero-argument callables) in lock-step: :meth:`run`."""

    def __init__(self):
        self._cond = threading.Condition()
        self._pending: list[_Request] = []  # waiting to be served
        self._open: list[_Request] = []  # every request not yet answered (pending or being served)
        self._live = 0
        self._stopped = False
        self._cause: BaseException | None = None  # the first error a job raised (it stopped the others)
        self.batches = 0  # simulate calls made
        self.runs = 0  # runs simulated in them

    # ------------------------------------------------------ search threads
    def request(self, arm, ref, controller, settings, sensor):
        """A search's simulation (``record="metrics"``): queued, and waited for."""
        req = _Request(arm, ref, controller, settings, sensor, key=batch_key(arm, ref, controller, settings, sensor))
        with self._cond:
            if self._stopped:
                raise KeyboardInterrupt("the lock-step was stopped")
            self._pending.append(req)
            self._open.append(req)
            self._cond.notify_all()
            while not req.done:
                self._cond.wait()
        if req.error is not None:
            raise req.error
        return req.result

    def _body(self, job, i, results, errors, finished):
        _local.lockstep = self
        try:
            results[i] = job()
        except BaseException as exc:  # noqa: BLE001 (handed to the calling thread, which raises it)
            errors[i] = exc
        finally:
            with self._cond:
                self._live -= 1
                finished.append(i)
                self._cond.notify_all()

    # ---------------------------------------------------- calling thread
    def run(self, jobs: list, on_result=None) -> list:
        """Each of ``jobs`` in a thread of its own, their simulations served here until all end.

        ``on_result(i, result)`` is called here as each one finishes. The first error a job raises
        stops the others (their pending runs fail with KeyboardInterrupt) and is raised here once all
        have ended; so is a Ctrl-C in this thread.
        """
        results, errors, finished = [None] * len(jobs), [None] * len(jobs), []
        self._live = len(jobs)
        threads = [threading.Thread(target=self._body, args=(job, i, results, errors, finished), daemon=True,
                                    name=f"pinvsc-lockstep-{i}") for i, job in enumerate(jobs)]
        for t in threads:
            t.start()
        try:
            self._serve_until_done(results, errors, finished, on_result)
        except BaseException:
            self._stop()
            for t in threads:
                t.join()
            raise
        for t in threads:
            t.join()
        if self._cause is not None:
            raise self._cause
        return results

    def _serve_until_done(self, results, errors, finished, on_result) -> None:
        while True:
            with self._cond:
                while self._live > 0 and len(self._pending) < self._live and not finished:
                    self._cond.wait()
                done, finished[:] = list(finished), []
                batch = []
                if not done and self._live > 0:
                    batch, self._pending = self._pending, []
                live = self._live
            for i in done:
                if errors[i] is not None:
                    self._cause = self._cause or errors[i]
                    self._stop()
                elif on_result is not None:
                    on_result(i, results[i])
            if batch:
                self._serve(batch)
            if live == 0 and not done:
                return

    def _stop(self) -> None:
        with self._cond:
            self._stopped = True
            for req in self._open:
                if not req.done:
                    req.error, req.done = KeyboardInterrupt("the lock-step was stopped"), True
            self._pending, self._open = [], []
            self._cond.notify_all()

    def _serve(self, batch: list[_Request]) -> None:
        """Simulate the waiting requests, one call per :func:`batch_key`, and wake their searches."""
        groups: dict[tuple, list[_Request]] = {}
        for req in batch:
            groups.setdefault(req.key, []).append(req)
        for group in groups.values():
            try:
                self._simulate(group)
            except BaseException as exc:  # noqa: BLE001 (each search raises it in its own thread)
                for req in group:
                    req.error = exc
                if not isinstance(exc, Exception):
                    raise
            finally:
                with self._cond:
                    for req in group:
                        req.done = True
                    self._open = [r for r in self._open if not r.done]
                    self._cond.notify_all()

    def _simulate(self, group: list[_Request]) -> None:
        results = simulate_group(group)  # one call for the group (pinvsc.sim.batches)
        self.batches, self.runs = self.batches + 1, self.runs + sum(r.K for r in results)
        for req, res in zip(group, results):
            req.result = res
