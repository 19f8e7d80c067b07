"""The study's sections computed from its optima: the ITAE maps, robustness over perturbed plants, the
e_wmax-E Pareto front (:func:`pinvsc.paper.study.run_study` runs them after the optimisations)."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np

from pinvsc.control import from_description, paper_vsc
from pinvsc.paper.config import MODEL_ERROR, ROBUST_CONTROLLERS, StudyConfig


def study_settings(arm, config: StudyConfig):
    """The simulation settings of the study's runs on ``arm``: its own, at the study's sample period if set."""
    if config.sample_period is None:
        return None
    return replace(arm.sim_settings, sample_period=config.sample_period)


def landscapes(config: StudyConfig, arm, ref, tasks: dict, log) -> dict:
    """The ITAE maps of Tables 3 (sign) and 4 (sat) over (lambda, gamma), one batched run each, the two side
    by side on two threads, each on one simulation thread (pinvsc.sim.batches: a batch split among threads
    waits at every segment; 2.2 s one after the other, each on two threads)."""
    from pinvsc.paper import data as P
    from pinvsc.analyses.gain_map import DEFAULT_GRID, landscape
    from pinvsc.sim.batches import one_thread_settings

    nl, ng = config.landscape_shape
    lam = np.geomspace(DEFAULT_GRID["lam"][0], DEFAULT_GRID["lam"][-1], nl)
    gam = np.geomspace(DEFAULT_GRID["gamma"][0], DEFAULT_GRID["gamma"][-1], ng)
    one_thread = one_thread_settings(arm, study_settings(arm, config))
    maps = (("T3", "sign", P.TABLE3), ("T4", "sat", P.TABLE4))
    with ThreadPoolExecutor(len(maps), thread_name_prefix="pinvsc-maps") as pool:
        lands = [pool.submit(landscape, arm, ref, "lam", "gamma", lam, gam, switch=switch, settings=one_thread)
                 for _, switch, _ in maps]
        lands = [f.result() for f in lands]
    out = {}
    for (table, switch, paper), land in zip(maps, lands):
        land.marks = {"non-optimal": (P.NONOPTIMAL["gains"]["lam"], P.NONOPTIMAL["gains"]["gamma"])}
        opt = tasks.get(f"{table}-ITAE")
        if opt is not None:
            land.marks["our ITAE optimum"] = tuple(opt["x"])
        land.marks["paper's ITAE optimum"] = (paper["ITAE"]["lam"], paper["ITAE"]["gamma"])
        log(f"  landscape {table} ({switch}): {lam.size * gam.size} runs in {land.wall_time:.1f} s")
        out[table] = land.to_json()
    return out


def robustness_runs(config: StudyConfig, arm, ref, tasks: dict, log) -> dict:
    """Each controller at its optimum over perturbed plants, per payload level (figures, no verdicts)."""
    ctls = {name: from_description(tasks[tid]["controller"]) for name, tid in ROBUST_CONTROLLERS if tid in tasks}
    out = {}
    # each (plant, controller) run is a K = 1 simulation of its own arm: on threads, one per core (the
    # compiled loop releases the GIL; the same numbers, 4.1-4.4 s -> 2.15 s on the full study's)
    with ThreadPoolExecutor(os.cpu_count() or 1, thread_name_prefix="pinvsc-robustness") as threads:
        for level in config.robustness_payloads:
            out[f"{level:g}"] = _robustness_level(config, arm, ref, ctls, level, threads, log)
    return out


def _robustness_level(config: StudyConfig, arm, ref, ctls: dict, level: float, executor, log) -> dict:
    from pinvsc.analyses.monte_carlo import Perturbations, robustness

    p = Perturbations(payload=level, payload_frame="wrist_mass", **MODEL_ERROR)
    rob = robustness(arm, ref, ctls, p, n=config.robustness_samples, seed=config.seed, progress=False,
                     settings=study_settings(arm, config), executor=executor)
    log(f"  robustness, payload +{level:.0%} m_3: " + ", ".join(
        f"{k} {v['share_meeting_demand']:.0%}" for k, v in rob.summary.items()) + f" ({rob.wall_time:.1f} s)")
    return rob.to_json()


def pareto_front(config: StudyConfig, arm, ref, tasks: dict, log) -> dict:
    """The e_wmax-E front of the saturation VSC's shared (lambda, gamma), Table 4's optima marked."""
    from pinvsc.analyses.tradeoff import pareto

    budgets, grid, maxiter = config.pareto_shape
    marks = {"non-optimal": paper_vsc("sat"), **{f"{c} optimum": from_description(tasks[f"T4-{c}"]["controller"])
                                                 for c in config.criteria if f"T4-{c}" in tasks}}
    front = pareto(arm, ref, switch="sat", budgets=budgets, grid=grid, maxiter=maxiter, marks=marks,
                   progress=False, settings=study_settings(arm, config))
    log(f"  Pareto front: {len(front.front)} of {len(front.points)} candidates ({front.wall_time:.1f} s)")
    return front.to_json()
