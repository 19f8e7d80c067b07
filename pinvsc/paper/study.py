"""The paper's whole study on the paper arm: baseline, Tables 1-6, claims C1-C7.

:func:`run_study` runs every optimisation through an executor, keeps
``results.json`` up to date after each one (atomically: an interrupted run
keeps what is done, and ``resume=True`` continues from it), then writes the
report (:mod:`pinvsc.paper.report`) and figures.
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import asdict
from functools import partial
from pathlib import Path

import numpy as np

from pinvsc.paper.arms import paper_setup
from pinvsc.paper.lock import study_lock
from pinvsc.paper.stored import baseline_problem, section_problem, task_problem
from pinvsc.paper.config import SENSITIVITY, StudyConfig
from pinvsc.paper.sections import landscapes, pareto_front, robustness_runs, study_settings
from pinvsc.sim.acceptance import CHATTERING_HZ
from pinvsc.control import PD, VSC, SuperTwisting, paper_vsc
from pinvsc.errors import ResumeError
from pinvsc.io import check_output_dir, read_json, write_json
from pinvsc.tuning.layouts import MixedLayout
from pinvsc.tuning.parallel import optimize_many
from pinvsc.paths.reference import paper_reference
from pinvsc.sim.loop import simulate


def variant_arm(arm, name: str):
    """The paper arm with one sensitivity change (see ``SENSITIVITY``)."""
    from dataclasses import replace

    from pinvsc.model.robot import Robot

    period_factor, delay, l_factor = SENSITIVITY[name]
    st = arm.sim_settings
    plant_step = st.sample_period / st.substeps
    period = st.sample_period * period_factor
    settings = replace(st, sample_period=period, substeps=max(1, int(round(period / plant_step))),
                       delay=st.delay + delay if delay is not None else st.delay)
    drives = {j: replace(d, inductance=d.inductance * l_factor) for j, d in zip(arm.joint_names, arm.drives)}
    return Robot.from_urdf(arm.urdf_path, tool_frame=arm.tool_frame, drives=drives, sim_settings=settings)


def _tasks(config: StudyConfig, arm, ref, done: dict) -> dict[str, dict]:
    """Optimisation tasks keyed by id; mixed tasks need T1/T2's loop-3 result."""
    tasks = {}
    # The paper's own problem: no default constraints (Tables 3-4 unconstrained as in the paper, Table 4c
    # with its chattering constraint) and per-loop searches from the non-optimal gains, as the paper's.
    common = {"arm": arm, "ref": ref, "method": config.method, "settings": study_settings(arm, config),
              "default_constraints": False}

    def options(maxiter, basin_check=config.basin_points):
        return {"seed": config.seed, "basin_check": basin_check, "warm_start": False, "maxiter": maxiter}

    if config.sensitivity_maxfev:
        for name in SENSITIVITY:
            v_arm = variant_arm(arm, name)
            for table, switch in (("T3", "sign"), ("T4", "sat")):
                tasks[f"S-{table}-{name}"] = {**common, "arm": v_arm, "ref": paper_reference(v_arm),
                                              "settings": study_settings(v_arm, config),
                                              "criterion": "ITAE", "controller": VSC(switch=switch),
                                              "layout": "shared", "space": "tool",
                                              "options": options(config.sensitivity_maxfev, 0)}
    for table, switch in (("T1", "sign"), ("T2", "sat")):
        tasks[table] = {**common, "criterion": "IAE", "controller": VSC(switch=switch), "layout": "joint-per-loop",
                        "options": options(config.maxfev_2d)}
    for table, switch in (("T3", "sign"), ("T4", "sat")):
        for c in config.criteria:
            tasks[f"{table}-{c}"] = {**common, "criterion": c, "controller": VSC(switch=switch), "layout": "shared",
                                     "space": "tool", "options": options(config.maxfev_2d)}
    # Beyond the paper: the super-twisting controller on the same sigma, tuned with the same criterion
    tasks["STA-ITAE"] = {**common, "criterion": "ITAE", "layout": "shared", "space": "tool",
                         "controller": SuperTwisting(), "tune": ("lam", "alpha", "beta"),
                         "options": options(config.maxfev_3d)}
    # Beyond the paper: the PD baseline tuned the same way (for the robustness section)
    tasks["PD-ITAE"] = {**common, "criterion": "ITAE", "layout": "shared", "space": "tool",
                        "controller": PD(), "tune": ("kp", "kd"), "options": options(config.maxfev_2d)}
    # Beyond the paper: Table 4 again with a no-chattering constraint
    for c in config.criteria:
        tasks[f"T4c-{c}"] = {**common, "criterion": c, "controller": VSC(switch="sat"), "layout": "shared",
                             "space": "tool", "options": options(config.maxfev_2d),
                             "constraints": {"chattering_max_hz": CHATTERING_HZ}}
    for table, joint_table, switch in (("T5", "T1", "sign"), ("T6", "T2", "sat")):
        if joint_table not in done:
            continue
        lam3, gamma3 = done[joint_table]["x"][4:6]
        for c in config.criteria:
            tasks[f"{table}-{c}"] = {**common, "criterion": c, "controller": VSC(switch=switch),
                                     "layout": MixedLayout(joint_gains={2: (lam3, gamma3)}),
                                     "options": options(config.maxfev_4d)}
    return tasks


def _bands(config: StudyConfig, arm, ref, results: dict, log, executor=None, max_workers=None) -> dict:
    """Each sign or chattering run over neighbouring gain sets (:mod:`pinvsc.paper.bands`)."""
    from pinvsc.paper.bands import study_bands

    runs_on = {tid: (k["arm"], k["ref"], k["settings"]) for tid, k in _tasks(config, arm, ref, results["tasks"]).items()}
    return study_bands(results, runs_on, (arm, ref, study_settings(arm, config)), config.band_samples,
                       config.band_rel, config.seed, log, executor, max_workers)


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


def _read_previous(path: Path) -> dict | None:
    """``path``'s results (None if absent); :class:`ResumeError` if it is not a study's results file."""
    if not path.exists():
        return None
    try:
        old = read_json(path)
    except (ValueError, UnicodeDecodeError, OSError) as exc:  # JSONDecodeError is a ValueError
        reason = f"not valid JSON ({exc})"
    else:
        if isinstance(old, dict) and isinstance(old.get("config"), dict) and isinstance(old.get("tasks"), dict):
            return old
        reason = "not a pinvsc study's results (no config and tasks)"
    raise ResumeError(f"{str(path)!r} is damaged: {reason}. Nothing was changed; move it away, or run with "
                      "--force to start afresh (its content is overwritten)")


DERIVED = ("landscapes", "robustness", "pareto", "bands", "feedforward")  # computed from the optima, after them


def _keep_sound(results: dict, old: dict, log) -> None:
    """Take over ``old``'s baseline and derived sections that are sound (a damaged one is recomputed, with a
    warning) and its optima (checked task by task in :func:`_phases`, where their tasks are known)."""
    results["tasks"] = dict(old["tasks"])
    problem = baseline_problem(old.get("baseline")) if old.get("baseline") else None
    if problem:
        log(f"warning: results.json: the baseline is damaged ({problem}); recomputing it")
    elif old.get("baseline"):
        results["baseline"] = old["baseline"]
    for key in DERIVED:
        if old.get(key):
            problem = section_problem(key, old[key])
            if problem:
                log(f"warning: results.json: {key} is damaged ({problem}); recomputing it")
            else:
                results[key] = old[key]


def _start(out: Path, config: StudyConfig, resume: bool, force: bool, log) -> dict:
    """A fresh results dictionary, or the one in ``out/results.json`` when resuming with the same settings.

    Finished optimisations are never overwritten on their own: a results file
    that is damaged, made with other settings (with ``resume``) or holding
    finished work (without it) is a :class:`ResumeError` unless ``force``.
    """
    path = out / "results.json"
    # the config as it reads back from JSON (tuples become lists), to compare on resume
    results = {"config": json.loads(json.dumps(asdict(config))), "versions": _versions(), "baseline": {},
               "tasks": {}, "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    if force:
        return results
    old = _read_previous(path)
    if old is None:
        return results
    if not resume:
        if old["tasks"]:
            raise ResumeError(f"{str(path)!r} holds {len(old['tasks'])} finished optimisations: --resume to "
                              "continue them, --force to start afresh (they are overwritten), or another --out")
        return results
    if old["config"] != results["config"]:
        differ = sorted(k for k in set(old["config"]) | set(results["config"])
                        if old["config"].get(k) != results["config"].get(k))
        raise ResumeError(f"--resume: {str(path)!r} was made with other settings (differing: {', '.join(differ)}; "
                          f"{'quick' if old['config'].get('quick') else 'full'} mode there). Nothing was changed; "
                          "resume with the same mode, use another --out, or --force to start afresh")
    _keep_sound(results, old, log)
    before = old.get("wall_time_s", old.get("wall_time_before_s", 0.0))
    results["wall_time_before_s"] = before if isinstance(before, (int, float)) and 0 <= before < np.inf else 0.0
    log(f"resuming: {len(results['tasks'])} optimisations already in {path}")
    return results


def _baseline(results: dict, arm, ref, config: StudyConfig) -> None:
    for sw in ("sat", "sign"):
        res = simulate(arm, ref, paper_vsc(sw), study_settings(arm, config))
        results["baseline"][sw] = {"metrics": res.metrics(), "controller": res.controller.describe(),
                                   "settings": res.settings, "wall_time_s": res.wall_time}


def _task_kind(kwargs: dict, n_loops: int) -> dict:
    """What a task's stored optimum must look like (:func:`pinvsc.paper.stored.task_problem`)."""
    layout = kwargs["layout"]
    mixed = isinstance(layout, MixedLayout)
    return {"layout": "mixed" if mixed else layout, "criterion": kwargs["criterion"], "loops": n_loops,
            "tune": tuple(kwargs.get("tune") or ("lam", "gamma")),
            "joint_gains": layout.joint_gains if mixed else None,
            "controller": {k: v for k, v in kwargs["controller"].describe().items() if k in ("type", "class", "switch")}}


def _drop_damaged(results: dict, tasks: dict, n_loops: int, log) -> None:
    """Forget (to recompute) each stored optimum of ``tasks`` that :func:`task_problem` finds damaged,
    and with any of them the sections computed from the optima."""
    for tid, kwargs in tasks.items():
        if tid not in results["tasks"]:
            continue
        problem = task_problem(results["tasks"][tid], _task_kind(kwargs, n_loops))
        if problem:
            log(f"warning: results.json: task {tid!r} is damaged ({problem}); recomputing it")
            del results["tasks"][tid]
            for key in DERIVED:
                results.pop(key, None)


def _drop_unknown(results: dict, tasks: dict, log) -> None:
    """Forget stored optima of tasks this study does not have (the report would never read them)."""
    for tid in [t for t in results["tasks"] if t not in tasks]:
        log(f"warning: results.json: task {tid!r} is not one of this study's; dropped")
        del results["tasks"][tid]


def _phases(results: dict, path: Path, config: StudyConfig, arm, ref, executor, max_workers, progress, log):
    """The optimisations, in two phases (the mixed tables need Tables 1-2); each kept as it finishes."""
    for phase in (1, 2):
        # phase 1 without the mixed tasks: they need Tables 1-2 checked (and redone if damaged) first
        every = _tasks(config, arm, ref, results["tasks"] if phase == 2 else {})
        _drop_damaged(results, every, arm.nv, log)
        if phase == 2:
            _drop_unknown(results, every, log)
        tasks = {k: v for k, v in every.items() if k not in results["tasks"]}
        if not tasks:
            continue
        ids = list(tasks)
        log(f"phase {phase}: {len(ids)} optimisations ({', '.join(ids)})")
        t0 = time.perf_counter()

        def keep(i, opt, ids=ids):
            results["tasks"][ids[i]] = opt.to_json()
            write_json(path, results)
            log(f"  {ids[i]:<8} {str(opt.switch or type(opt.controller).__name__):<4} {opt.layout:<15} "
                f"{opt.criterion:<4} e_wmax {opt.metrics['ew_max_mm']:.4f} mm  E {opt.metrics['energy_J']:.2f} J  "
                f"nfev {opt.nfev}  {opt.wall_time:.1f} s")

        optimize_many([tasks[i] for i in ids], executor=executor, max_workers=max_workers,
                      progress=progress, on_result=keep)
        seconds = time.perf_counter() - t0
        results["timings"][f"phase {phase}"] = {
            "seconds": seconds, "runs": sum(results["tasks"][i]["nfev"] for i in ids)}
        log(f"phase {phase} done in {seconds:.1f} s")


def run_study(out_dir, quick: bool = False, resume: bool = False, executor=None,
              max_workers: int | None = None, progress: bool | None = None, log=print,
              force: bool = False, urdf=None) -> dict:
    """Run the study, write ``results.json``, ``report.md`` and figures into ``out_dir``.

    Args:
        out_dir: output folder (created).
        quick: the quick mode (a smoke run of the whole pipeline).
        resume: keep the optimisations already in ``out_dir/results.json``
            (made with the same settings) and run only the rest; a damaged
            or mismatched file is a :class:`~pinvsc.errors.ResumeError`, a
            damaged optimum in it is recomputed with a warning
            (:mod:`pinvsc.paper.stored`).
        force: start afresh even if ``out_dir/results.json`` holds finished
            optimisations (otherwise an error: they are never overwritten on
            their own).
        urdf: run the study on another description of the paper arm (a
            URDF file with its joints and frames, e.g. another calibration
            of the drives; ``tools/calibrate_paper_arm.py``); default the
            bundled one. Its path and SHA-256 are part of the settings a
            resume checks.
        executor: a ``concurrent.futures.Executor`` (default: a process pool).
        progress: progress bars (default: when stderr is a terminal).
        log: where one-line status messages go.

    Returns:
        the results dictionary written to ``results.json``.

    Raises:
        ResumeError: another run holds ``out_dir``'s lock (:mod:`pinvsc.paper.lock`),
            or ``results.json`` is damaged, mismatched or holds finished work (see ``resume``, ``force``).
    """
    out = check_output_dir(out_dir)
    config = StudyConfig.make(quick, urdf)
    setup = paper_setup(config.urdf)  # a URDF that is not the paper arm's is refused before anything is written
    out.mkdir(parents=True, exist_ok=True)
    with study_lock(out, log):  # before results.json is read: another run may be writing it
        results = _start(out, config, resume, force, log)  # before anything is written
        return _run(out, config, results, setup, executor, max_workers, progress, log)


def _run(out: Path, config: StudyConfig, results: dict, setup: tuple, executor, max_workers, progress,
         log) -> dict:
    """:func:`run_study` from its starting ``results`` on, holding ``out``'s lock."""
    from pinvsc.paper.feedforward import feedforward_runs
    from pinvsc.paper.figures import study_figures
    from pinvsc.paper.claims import check_claims
    from pinvsc.paper.report import write_report

    path = out / "results.json"
    arm, ref = setup
    t_start = time.perf_counter()
    results["timings"] = {}  # this run's, section by section (a resumed section is not in it)
    if not results["baseline"]:
        _baseline(results, arm, ref, config)
        write_json(path, results)
    try:
        _phases(results, path, config, arm, ref, executor, max_workers, progress, log)
    except KeyboardInterrupt:
        results["interrupted"] = True
        results["wall_time_s"] = time.perf_counter() - t_start + results.get("wall_time_before_s", 0.0)
        write_json(path, results)
        log(f"interrupted: {len(results['tasks'])} optimisations kept in {path}; rerun with --resume to continue")
        raise
    for key, make, wanted in (("landscapes", landscapes, True),
                              ("robustness", robustness_runs, config.robustness_samples > 0),
                              ("pareto", pareto_front, config.pareto_shape[0] > 0),
                              ("bands", partial(_bands, executor=executor, max_workers=max_workers),
                               config.band_samples > 0),
                              ("feedforward", partial(feedforward_runs, settings=study_settings(arm, config)), True)):
        if wanted and not results.get(key):
            t0 = time.perf_counter()
            results[key] = make(config, arm, ref, results if key == "bands" else results["tasks"], log)
            results["timings"][key] = {"seconds": time.perf_counter() - t0}
            write_json(path, results)
    # total over this run and the runs it resumed
    results["wall_time_s"] = time.perf_counter() - t_start + results.get("wall_time_before_s", 0.0)
    results.pop("interrupted", None)
    results["claims"] = check_claims(results)
    if all(f"T4c-{c}" in results["tasks"] for c in config.criteria):
        results["claims_no_chattering"] = [c for c in check_claims(results, sat_table="T4c", suffix="*")
                                           if c["id"] in ("C3*", "C4*", "C5*", "C6*", "C7*")]
    t0 = time.perf_counter()
    results["figures"] = study_figures(out, results, arm, ref, study_settings(arm, config))
    results["timings"]["figures"] = {"seconds": time.perf_counter() - t0}
    write_json(path, results)
    write_report(out, results, config)
    return results
