"""One scheduler of batches: many simulation requests, those that can share a batch run as one call.

The batched loop is at its best on many runs at once (docs/simulation.md), while a study asks for
runs a few at a time: a search's simplex step, a band's neighbouring gain sets, a map's grid.
:func:`simulate_batches` takes any number of requests (an arm, a reference, a controller of one or
more gain sets, settings, a sensor) and simulates the requests with equal :func:`batch_key` (the
same arm, reference and sensor objects, equal settings, the same law) as ONE :func:`pinvsc.simulate`
call with their gain sets concatenated (:func:`merged`), then hands each request its own runs
(:meth:`pinvsc.sim.results.SimResult.runs`). The runs of a batch are independent (each integrated
on its own, :mod:`pinvsc.sim.stepping`), so every request gets the numbers it would get alone.

The lock-step searches (:mod:`pinvsc.tuning.lockstep`) and the study's bands
(:mod:`pinvsc.paper.bands`) submit their runs here.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from pinvsc.sim.loop import simulate


@dataclass(eq=False)
class Request:
    """One simulation asked for: ``simulate(arm, ref, controller, settings, sensor, record="metrics")``."""

    arm: object
    ref: object
    controller: object
    settings: object = None
    sensor: object = None

    @property
    def key(self) -> tuple:
        return batch_key(self.arm, self.ref, self.controller, self.settings, self.sensor)


def batch_key(arm, ref, controller, settings, sensor) -> tuple:
    """Requests with equal keys share one simulate call: the same arm, reference and sensor objects,
    equal settings, and the same law (the controller's class and its fields other than gains)."""
    options = tuple((f.name, repr(getattr(controller, f.name))) for f in fields(controller)
                    if f.name not in controller.params)
    return id(arm), id(ref), id(sensor), repr(settings), type(controller), options


def merged(controllers: list, n: int):
    """One controller of every run of ``controllers`` (same law), in order, and each one's batch size."""
    gains = [c.gains(n) for c in controllers]
    sizes = [g.shape[1] for g in gains]
    first = controllers[0]
    together = first.replace(**{name: np.concatenate([g[i] for g in gains], axis=0)
                                for i, name in enumerate(first.params)})
    return together, sizes


def simulate_group(group: list) -> list:
    """The results of requests that share a :func:`batch_key`, from one simulate call (metrics only);
    the derived arrays (``SimResult.DERIVED``) are computed once, over the whole batch."""
    first = group[0]
    if len(group) == 1:
        together, sizes = first.controller, None
    else:
        together, sizes = merged([r.controller for r in group], first.arm.nv)
    res = simulate(first.arm, first.ref, together, settings=first.settings, sensor=first.sensor,
                   record="metrics")
    for name in res.DERIVED:
        getattr(res, name)
    if sizes is None:
        return [res]
    out, start = [], 0
    for req, size in zip(group, sizes):
        out.append(res.runs(start, start + size, req.controller))
        start += size
    return out


def groups(requests: list) -> list[list[int]]:
    """The indices of ``requests`` by :func:`batch_key`, in order of first appearance."""
    by_key: dict[tuple, list[int]] = {}
    for i, req in enumerate(requests):
        by_key.setdefault(req.key, []).append(i)
    return list(by_key.values())


def simulate_batches(requests: list, workers: int = 1) -> list:
    """Each of ``requests`` (:class:`Request`) simulated, one call per :func:`batch_key`: their results in order.

    ``workers`` > 1: that many batches at once, each on a Python thread of its own and on one simulation
    thread (the compiled serial loop releases the GIL), the largest first. A batch split among threads
    waits for all of them at every segment (2,220 times in a paper-arm run, about 80 us each), which at
    K = 15 made two threads slower than one (0.25 against 0.13 s); whole batches side by side never wait.
    The numbers are the same either way (each run is integrated on its own).
    """
    idx = groups(requests)
    out = [None] * len(requests)
    if workers <= 1 or len(idx) <= 1:
        for group in idx:
            for i, res in zip(group, simulate_group([requests[i] for i in group])):
                out[i] = res
        return out
    from concurrent.futures import ThreadPoolExecutor

    def one_thread(group):
        return simulate_group([replace(requests[i], settings=one_thread_settings(requests[i].arm, requests[i].settings))
                               for i in group])

    idx.sort(key=lambda g: -sum(requests[i].controller.gains(requests[i].arm.nv).shape[1] for i in g))
    with ThreadPoolExecutor(workers, thread_name_prefix="pinvsc-batches") as pool:
        for group, results in zip(idx, pool.map(one_thread, idx)):
            for i, res in zip(group, results):
                out[i] = res
    return out


def one_thread_settings(arm, settings):
    """``settings`` (None: the arm's own) on one simulation thread: a batch run beside others."""
    from pinvsc.sim.loop import resolve_settings

    return resolve_settings(arm, settings).replace(threads=1)
