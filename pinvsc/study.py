"""The paper's whole study on the paper arm: baseline, Tables 1-6, claims C1-C7.

:func:`run_study` runs every optimisation through an executor, keeps
``results.json`` up to date after each one (atomically: an interrupted run
keeps what is done, and ``resume=True`` continues from it), then writes the
report (:mod:`pinvsc.report`) and figures.
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .controllers import paper_vsc
from .io import read_json, write_json
from .optimize import optimize_many
from .reference import paper_reference
from .results import CRITERIA
from .robot import load_paper_arm
from .simulate import simulate


# "No chattering": no motor's voltage reverses sign more than this often [1/s]
NO_CHATTERING_HZ = 5.0


@dataclass(frozen=True)
class StudyConfig:
    """Settings of a study run (stored in results.json).

    Attributes:
        quick: the quick mode (short searches: a smoke run of the whole pipeline).
        sample_period: controller period [s].
        maxfev_2d, maxfev_4d: Nelder-Mead evaluations per 2- and 4-gain search.
        method: optimisation method (the paper's simplex search by default).
        seed: seed of stochastic methods.
        criteria: the criteria of Tables 3-6.
    """

    quick: bool = False
    sample_period: float = 1e-4
    maxfev_2d: int = 150
    maxfev_4d: int = 300
    method: str = "nelder-mead"
    seed: int = 0
    criteria: tuple = CRITERIA

    @classmethod
    def make(cls, quick: bool) -> "StudyConfig":
        if quick:
            return cls(quick=True, sample_period=1e-4, maxfev_2d=12, maxfev_4d=16)
        return cls()


def _tasks(config: StudyConfig, arm, ref, done: dict) -> dict[str, dict]:
    """Optimisation tasks keyed by id; mixed tasks need T1/T2's loop-3 result."""
    common = {"arm": arm, "ref": ref, "method": config.method, "seed": config.seed,
              "sample_period": config.sample_period}
    tasks = {}
    for table, switch in (("T1", "sign"), ("T2", "sat")):
        tasks[table] = {**common, "criterion": "IAE", "switch": switch, "layout": "joint-per-loop",
                        "maxiter": config.maxfev_2d}
    for table, switch in (("T3", "sign"), ("T4", "sat")):
        for c in config.criteria:
            tasks[f"{table}-{c}"] = {**common, "criterion": c, "switch": switch, "layout": "shared",
                                     "space": "tool", "maxiter": config.maxfev_2d}
    # Beyond the paper: Table 4 again with a no-chattering constraint
    for c in config.criteria:
        tasks[f"T4c-{c}"] = {**common, "criterion": c, "switch": "sat", "layout": "shared", "space": "tool",
                             "maxiter": config.maxfev_2d, "chattering_limit": NO_CHATTERING_HZ}
    for table, joint_table, switch in (("T5", "T1", "sign"), ("T6", "T2", "sat")):
        if joint_table not in done:
            continue
        lam3, gamma3 = done[joint_table]["x"][4:6]
        for c in config.criteria:
            tasks[f"{table}-{c}"] = {**common, "criterion": c, "switch": switch, "layout": "mixed",
                                     "joint_gains": {2: (lam3, gamma3)}, "maxiter": config.maxfev_4d}
    return tasks


def _summary(opt) -> dict:
    """JSON-ready essentials of an OptimizeResult."""
    hist = np.array(opt.history, dtype=float).reshape(-1, 2)
    return {
        "x": [float(v) for v in opt.x], "x_names": opt.x_names, "fun": opt.fun, "nfev": int(opt.nfev),
        "nit": int(opt.nit), "success": bool(opt.success), "message": opt.message,
        "controller": opt.controller.describe(), "metrics": opt.metrics,
        "layout": opt.layout, "criterion": opt.criterion, "space": opt.space, "switch": opt.switch,
        "method": opt.method, "wall_time_s": opt.wall_time, "history": hist.tolist(),
        "stages": [{"x": [float(v) for v in s.x], "x_names": s.x_names, "loops": s.loops,
                    "space": s.space, "fun": s.fun, "nfev": int(s.nfev), "success": bool(s.success),
                    "controller": s.controller.describe(), "metrics": s.metrics,
                    "wall_time_s": s.wall_time} for s in opt.stages],
        "settings": opt.settings,
    }


def _versions() -> dict:
    import importlib.metadata as md

    import os

    out = {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count()}
    for pkg in ("pinvsc", "pin", "numpy", "scipy", "numba", "matplotlib", "meshcat"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    return out


def run_study(out_dir, quick: bool = False, resume: bool = False, executor=None,
              max_workers: int | None = None, progress: bool | None = None, log=print) -> dict:
    """Run the study, write ``results.json``, ``report.md`` and figures into ``out_dir``.

    Args:
        out_dir: output folder (created).
        quick: the quick mode (under 2 minutes on 2 cores).
        resume: keep the optimisations already in ``out_dir/results.json``
            (made with the same settings) and run only the rest.
        executor: a ``concurrent.futures.Executor`` (default: a process pool).
        progress: progress bars (default: when stderr is a terminal).
        log: where one-line status messages go.

    Returns:
        the results dictionary written to ``results.json``.
    """
    from .report import check_claims, write_report

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config = StudyConfig.make(quick)
    path = out / "results.json"
    # the config as it reads back from JSON (tuples become lists), to compare on resume
    results = {"config": json.loads(json.dumps(asdict(config))), "versions": _versions(), "baseline": {}, "tasks": {},
               "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    if resume and path.exists():
        old = read_json(path)
        if old.get("config") == results["config"]:
            results["tasks"] = old.get("tasks", {})
            results["baseline"] = old.get("baseline", {})
            results["wall_time_before_s"] = old.get("wall_time_s", old.get("wall_time_before_s", 0.0))
            log(f"resuming: {len(results['tasks'])} optimisations already in {path}")
        else:
            log(f"not resuming: {path} was made with other settings; starting afresh")
    arm = load_paper_arm()
    ref = paper_reference(arm)
    t_start = time.perf_counter()

    if not results["baseline"]:
        for sw in ("sat", "sign"):
            res = simulate(arm, ref, paper_vsc(sw), sample_period=config.sample_period)
            results["baseline"][sw] = {"metrics": res.metrics(), "controller": res.controller.describe(),
                                       "settings": res.settings, "wall_time_s": res.wall_time}
        write_json(path, results)
    try:
        for phase in (1, 2):
            tasks = {k: v for k, v in _tasks(config, arm, ref, results["tasks"]).items()
                     if k not in results["tasks"]}
            if phase == 2 and not tasks:
                break
            if not tasks:
                continue
            ids = list(tasks)
            log(f"phase {phase}: {len(ids)} optimisations ({', '.join(ids)})")
            t0 = time.perf_counter()

            def keep(i, opt, ids=ids):
                results["tasks"][ids[i]] = _summary(opt)
                write_json(path, results)
                log(f"  {ids[i]:<8} {opt.switch:<4} {opt.layout:<15} {opt.criterion:<4} "
                    f"e_wmax {opt.metrics['ew_max_mm']:.4f} mm  E {opt.metrics['energy_J']:.2f} J  "
                    f"nfev {opt.nfev}  {opt.wall_time:.1f} s")

            optimize_many([tasks[i] for i in ids], executor=executor, max_workers=max_workers,
                          progress=progress, on_result=keep)
            log(f"phase {phase} done in {time.perf_counter() - t0:.1f} s")
    except KeyboardInterrupt:
        results["interrupted"] = True
        results["wall_time_s"] = time.perf_counter() - t_start + results.get("wall_time_before_s", 0.0)
        write_json(path, results)
        log(f"interrupted: {len(results['tasks'])} optimisations kept in {path}; "
            "rerun with --resume to continue")
        raise
    # total over this run and the runs it resumed
    results["wall_time_s"] = time.perf_counter() - t_start + results.get("wall_time_before_s", 0.0)
    results.pop("interrupted", None)
    results["claims"] = check_claims(results)
    if all(f"T4c-{c}" in results["tasks"] for c in config.criteria):
        results["claims_no_chattering"] = [
            c for c in check_claims(results, sat_table="T4c", suffix="*")
            if c["id"] in ("C3*", "C4*", "C5*", "C6*", "C7*")]
    write_json(path, results)
    write_report(out, results, arm, ref, config)
    return results
