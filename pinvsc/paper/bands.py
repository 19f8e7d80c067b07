"""Sign results as bands: an ill-conditioned run's metrics over neighbouring gain sets.

A sign-law run (and a chattering saturation run) is ill-conditioned: its
e_wmax moves by tens of percent when gravity changes by 1e-6, while a smooth
saturation run moves by 1e-5 %. One number of such a run is not a result, so
the study reports it as a band: the run's controller with each tuned gain
multiplied by a seeded factor in [1 - rel, 1 + rel] (N sets, one batched
:func:`simulate`), summarised by the median and the 10 % and 90 % quantiles.

Gain names follow the optimum's ``x_names``: a shared name (``lam``) scales
that gain in every loop by one factor, a per-loop name (``lam_2``) only its
loop. :func:`band_targets` says which runs of a study's results get a band
(every sign run, every run whose busiest motor chatters), :func:`band_text`
formats one, :func:`bands_problem` checks a stored section.
"""

from __future__ import annotations

import math
import os

import numpy as np

from pinvsc.sim.acceptance import CHATTERING_HZ

BAND_METRICS = ("ew_max_mm", "energy_J", "ITAE", "criterion", "chattering_max_hz")
BAND_SUMMARY = ("criterion", "space", "loops")  # band's keywords that only its summary reads
QUANTILES = ("p10", "median", "p90")


def neighbour_factors(n_sets: int, n_gains: int, rel: float, seed: int) -> np.ndarray:
    """``(n_sets, n_gains)`` factors drawn uniformly in ``[1 - rel, 1 + rel]`` (seeded: always the same)."""
    return np.random.default_rng(seed).uniform(1.0 - rel, 1.0 + rel, size=(n_sets, n_gains))


def _gain_name(name: str) -> tuple[str, int | None]:
    """``"lam_2"`` -> ``("lam", 1)`` (loop 2); ``"lam"`` -> ``("lam", None)`` (shared by every loop)."""
    base, _, loop = name.rpartition("_")
    if base and loop.isdigit():
        return base, int(loop) - 1
    return name, None


def neighbour_gains(controller: dict, x_names, n_loops: int, n_sets: int, rel: float, seed: int) -> dict:
    """The tuned gains of ``controller`` (a description) in ``n_sets`` neighbouring sets: ``{name: (N, n)}``.

    Each of ``x_names`` gets its own factor per set: a shared name scales the
    gain in every loop alike, a per-loop name (``lam_2``) that loop's only.
    """
    factors = neighbour_factors(n_sets, len(x_names), rel, seed)
    out = {}
    for i, name in enumerate(x_names):
        gain, loop = _gain_name(name)
        if gain not in out:
            base = np.broadcast_to(np.asarray(controller[gain], dtype=float), (n_loops,))
            out[gain] = np.tile(base, (n_sets, 1))
        if loop is None:
            out[gain] *= factors[:, i:i + 1]
        else:
            out[gain][:, loop] *= factors[:, i]
    return out


def _quantiles(values) -> dict | None:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return None
    p10, median, p90 = np.quantile(v, [0.1, 0.5, 0.9])
    return {"p10": float(p10), "median": float(median), "p90": float(p90)}


def band_request(arm, ref, controller: dict, x_names, settings=None, n_sets: int = 15, rel: float = 0.01,
                 seed: int = 0):
    """The simulation a band needs: ``controller`` (a description) at ``n_sets`` neighbouring gain sets
    (:func:`neighbour_gains`), as a :class:`pinvsc.sim.batches.Request`."""
    from pinvsc.control import from_description
    from pinvsc.sim.batches import Request

    batch = from_description(controller).replace(
        **neighbour_gains(controller, x_names, arm.nv, n_sets, rel, seed))
    return Request(arm, ref, batch, settings)


def band_summary(res, n_sets: int, rel: float, seed: int, criterion: str | None = None, space: str = "tool",
                 loops=None) -> dict:
    """A band's quantiles from its simulated gain sets ``res`` (a :class:`~pinvsc.sim.results.SimResult`)."""
    from pinvsc.sim.integrals import space_cost

    m = res.metrics_arrays()
    values = {key: m[key] for key in BAND_METRICS if key in m}
    if criterion is not None:
        values["criterion"] = space_cost(m, criterion, space, loops)
    out = {"n": int(n_sets), "rel": float(rel), "seed": int(seed),
           "diverged": int(np.count_nonzero(np.asarray(m["diverged"], dtype=bool)))}
    for key, v in values.items():
        q = _quantiles(v)
        if q is not None:
            out[key] = q
    return out


def band(arm, ref, controller: dict, x_names, settings=None, n_sets: int = 15, rel: float = 0.01,
         seed: int = 0, criterion: str | None = None, space: str = "tool", loops=None) -> dict:
    """The band of one run: ``controller`` (a description) at ``n_sets`` neighbouring gain sets, one batch.

    Args:
        arm, ref, settings: what the run was simulated on (settings None: the arm's own).
        controller: the run's controller description (``Controller.describe()``).
        x_names: its tuned gains (the optimum's ``x_names``).
        criterion, space, loops: the criterion the task minimised (its value is
            kept as ``criterion``; the joint space sums ``loops``); None: not kept.

    Returns:
        ``{"n", "rel", "seed", "diverged", "wall_time_s", metric: {"p10", "median", "p90"}}``
        for each of :data:`BAND_METRICS` (quantiles over the runs that did not diverge).
    """
    import time

    from pinvsc.sim.batches import simulate_batches

    t0 = time.perf_counter()
    (res,) = simulate_batches([band_request(arm, ref, controller, x_names, settings, n_sets, rel, seed)])
    out = band_summary(res, n_sets, rel, seed, criterion, space, loops)
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def needs_band(switch, chattering_max_hz) -> bool:
    """A run is ill-conditioned, so reported as a band: the sign switch, or its busiest motor chatters."""
    return switch == "sign" or (isinstance(chattering_max_hz, (int, float)) and chattering_max_hz > CHATTERING_HZ)


BAND_PREFIXES = ("T3-", "T5-", "S-T3-")  # sign tasks: always a band
CHATTER_PREFIXES = ("T4-", "T4c-", "T6-", "S-T4-", "STA-ITAE", "PD-ITAE")  # a band when they chatter


def _chatters(run: dict) -> bool:
    return needs_band(None, (run.get("metrics") or {}).get("chattering_max_hz"))


def _joint_targets(tid: str, t: dict, every: bool) -> dict:
    """Table 1-2's loop columns (``T1/1`` ...) and its all-loops column (``T1``): all or those that chatter."""
    out = {}
    for i, stage in enumerate(t.get("stages") or []):
        if every or _chatters(stage):
            out[f"{tid}/{i + 1}"] = {"task": tid, "stage": i}
    if every or _chatters(t):
        out[tid] = {"task": tid, "stage": None}
    return out


def band_targets(results: dict) -> dict:
    """Which runs of ``results`` get a band, keyed by what they describe.

    ``baseline/sign`` (and ``baseline/sat`` if it chatters), Table 1's loop
    columns ``T1/1``-``T1/3`` and all-loops column ``T1`` (Table 2's those that
    chatter), every T3-*, T5-*, S-T3-* task, and every T4-*, T4c-*, T6-*,
    S-T4-*, STA-ITAE, PD-ITAE task that chatters. Values: ``{"baseline": switch}``
    or ``{"task": id, "stage": loop index or None}``.
    """
    out = {}
    for sw, run in (results.get("baseline") or {}).items():
        if sw == "sign" or (isinstance(run, dict) and _chatters(run)):
            out[f"baseline/{sw}"] = {"baseline": sw}
    for tid, t in (results.get("tasks") or {}).items():
        if tid in ("T1", "T2"):
            out.update(_joint_targets(tid, t, every=tid == "T1"))
        elif tid.startswith(BAND_PREFIXES) or (tid.startswith(CHATTER_PREFIXES) and _chatters(t)):
            out[tid] = {"task": tid, "stage": None}
    return out


def target_run(results: dict, target: dict) -> dict:
    """What a band is made around: ``controller``, ``x_names``, ``criterion``, ``space``, ``loops``."""
    if "baseline" in target:
        run = results["baseline"][target["baseline"]]
        return {"controller": run["controller"], "x_names": ["lam", "gamma"], "criterion": None,
                "space": "tool", "loops": None}
    t = results["tasks"][target["task"]]
    if target["stage"] is not None:
        i = target["stage"]
        s = t["stages"][i]
        return {"controller": s["controller"], "x_names": s["x_names"], "criterion": t["criterion"],
                "space": s.get("space") or t.get("space") or "joint", "loops": [i]}
    return {"controller": t["controller"], "x_names": t["x_names"], "criterion": t["criterion"],
            "space": t.get("space") or "tool", "loops": None}


def study_bands(results: dict, runs_on: dict, nominal: tuple, n_sets: int, rel: float, seed: int = 0, log=print,
                executor=None, max_workers: int | None = None) -> dict:
    """The bands of every run :func:`band_targets` names, ``{key: band}``.

    ``runs_on``: ``{task id: (arm, ref, settings)}`` each task's run was
    simulated on (a sensitivity task's variant arm); ``nominal``: the same
    for the baseline and any task not in it.
    By default the bands run here, those that can share a batch (the same
    arm, settings and law: :func:`pinvsc.sim.batches.batch_key`) as one
    simulate call; with ``executor`` (any ``concurrent.futures.Executor``, a
    cluster's), one chunk of bands per worker (``max_workers``, default the cores).
    """
    import time

    t0 = time.perf_counter()
    jobs = {}  # band's keywords (band(**job)): the request's, then the summary's (BAND_SUMMARY)
    for key, target in band_targets(results).items():
        arm, ref, settings = runs_on.get(target.get("task"), nominal)
        run = target_run(results, target)
        jobs[key] = dict(arm=arm, ref=ref, controller=run["controller"], x_names=run["x_names"], settings=settings,
                         n_sets=n_sets, rel=rel, seed=seed, criterion=run["criterion"], space=run["space"],
                         loops=run["loops"])
    keys = list(jobs)
    if executor is None:  # here, every band's runs in the batches they can share (pinvsc.sim.batches)
        from pinvsc.sim.batches import simulate_batches

        requests = [band_request(**{k: v for k, v in jobs[key].items() if k not in BAND_SUMMARY}) for key in keys]
        done = simulate_batches(requests, workers=max_workers or os.cpu_count() or 1)
        share = (time.perf_counter() - t0) / max(len(keys), 1)
        out = {key: {**band_summary(res, **{k: jobs[key][k] for k in ("n_sets", "rel", "seed", *BAND_SUMMARY)}),
                     "wall_time_s": share} for key, res in zip(keys, done)}
    else:
        workers = min(max_workers or os.cpu_count() or 1, len(jobs))
        # one chunk of jobs per worker: a chunk pickles each arm once, so its runs share the arm's caches
        chunks = [[jobs[k] for k in keys[i::workers]] for i in range(workers)]
        done = list(executor.map(_band_chunk, chunks))
        out = {k: done[i % workers][i // workers] for i, k in enumerate(keys)}
    log(f"  bands: {len(out)} runs x {n_sets} neighbouring gain sets (rel {rel:g}) in "
        f"{time.perf_counter() - t0:.1f} s")
    return out


def _band_chunk(jobs: list) -> list:
    return [band(**job) for job in jobs]


def run_of(results: dict, key: str) -> dict | None:
    """The stored run (``metrics`` ...) that band ``key`` describes, or None."""
    target = band_targets(results).get(key)
    if target is None:
        return None
    if "baseline" in target:
        return results["baseline"][target["baseline"]]
    t = results["tasks"][target["task"]]
    return t if target["stage"] is None else t["stages"][target["stage"]]


def stored_band(results: dict, key: str, metric: str) -> dict | None:
    """Band ``key``'s quantiles of ``metric`` from ``results["bands"]``, or None (no band stored)."""
    b = (results.get("bands") or {}).get(key)
    q = b.get(metric) if isinstance(b, dict) else None
    return q if isinstance(q, dict) and all(_real(q.get(k)) for k in QUANTILES) else None


def band_text(q: dict | None, digits: int = 4) -> str:
    """``"median [p10-p90]"`` of a band's quantiles ('' without a band)."""
    if not q:
        return ""
    return f"{q['median']:.{digits}g} [{q['p10']:.{digits}g}-{q['p90']:.{digits}g}]"


def band_note(results: dict) -> str:
    """The report head's sentence on bands ('' when the results hold none)."""
    bands = results.get("bands") or {}
    first = next((b for b in bands.values() if isinstance(b, dict)), None)
    if first is None:
        return ""
    return (f"Sign runs and chattering runs are ill-conditioned (a change of gravity by 1e-6 moves a sign run's "
            f"e_wmax by tens of percent), so each such cell gives the optimum's own number and, after 'band', the median "
            f"[10 %-90 % quantiles] over {first['n']} neighbouring gain sets (every tuned gain times a seeded "
            f"factor in 1 ± {first['rel']:g}); the claims are judged on the medians.")


def _real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def bands_problem(data) -> str | None:
    """What is wrong with a stored bands section, or None (each band: n, rel, ordered finite quantiles)."""
    if not isinstance(data, dict):
        return f"it is {type(data).__name__}, not a dictionary"
    for key, b in data.items():
        if not isinstance(b, dict):
            return f"band {key!r} is {type(b).__name__}, not a dictionary"
        if not (isinstance(b.get("n"), int) and b["n"] > 0 and _real(b.get("rel"))):
            return f"band {key!r} has no sample count n or no rel"
        for metric in ("ew_max_mm", "energy_J"):
            q = b.get(metric)
            if not (isinstance(q, dict) and all(_real(q.get(k)) for k in QUANTILES)):
                return f"band {key!r} has no finite quantiles of {metric}"
            if not q["p10"] <= q["median"] <= q["p90"]:
                return f"band {key!r}'s {metric} quantiles are not ordered"
    return None
