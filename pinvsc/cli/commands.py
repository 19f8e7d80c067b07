"""The commands behind :mod:`pinvsc.cli`, each ``cmd_NAME(args) -> exit code``.

Every command that runs an arm starts from a scenario (the given TOML file,
else the bundled paper scenario) with the command line's flags applied as
overrides of its fields (:func:`scenario_from_args`).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from pinvsc.cli.setup import Setup, executor_for, scenario_from_args, switches_of, warn_limits, xacro_flags
from pinvsc.errors import ScenarioError
from pinvsc.cli.exit_codes import EXIT_MISSED
from pinvsc.cli.optimize_files import optimize_outputs, save_interrupted, save_or_rescue
from pinvsc.io import check_output_dir, check_output_file, check_output_files, json_text, refuse_inputs


def cmd_init(args) -> int:
    from pinvsc.scenario.starter import init_scenario

    from pinvsc import checks

    check_output_file(args.out, "-o")
    for flag in ("urdf", "tool_frame"):  # names, echoed by the errors below: bounded where they enter
        checks.text(f"--{flag.replace('_', '-')}", getattr(args, flag))
    init_scenario(args.urdf, args.tool_frame, args.out, drives=args.drives, locked=args.lock,
                  package_dirs=args.package_dir, q0=args.q0, length=args.length, direction=args.direction,
                  xacro_args=xacro_flags(args.xacro_arg), path=args.path, xacro=args.xacro, srdf=args.srdf)
    print(f"next: pinvsc simulate {args.out}")
    return 0


def cmd_info(args) -> int:
    from pinvsc.scenario.build import start_posture
    from pinvsc.scenario.starter import drive_report
    from pinvsc.sim.loop import check_run

    s = scenario_from_args(args)  # everything simulate builds: arm, reference, controller, settings, sensor
    check_run(s.arm, s.ref, s.controller, s.settings, sensor=s.sensor)  # and what simulate refuses before it runs
    q0 = start_posture(s.scenario.path, s.arm, s.scenario.source)
    label = "[path] q0" if q0 is not None else "the neutral posture ([path] has no q0)"
    print(s.arm.summary(q0, label))
    print(drive_report(s.arm))
    return 0


def cmd_simulate(args) -> int:
    from pinvsc.io import save_figure, write_json
    from pinvsc.viz.plotting import plot_comparison, plot_result
    from pinvsc.sim.loop import simulate

    from pinvsc.sim.acceptance import verdict

    out = check_output_dir(args.out)
    s = scenario_from_args(args)
    results, summary, missed = {}, {}, False
    labels = [sw or type(s.controller).__name__.lower() for sw in switches_of(s, args.switch)]
    names = ["metrics.json", *(f"figures_{k}.png" for k in labels)] + (["sign_vs_sat.png"] if len(labels) > 1 else [])
    check_output_files(out, names)
    s.refuse_outputs([out / n for n in names])
    for sw in switches_of(s, args.switch):
        ctl = s.controller if sw is None else s.controller.replace(switch=sw)
        label = sw or type(ctl).__name__.lower()
        res = simulate(s.arm, s.ref, ctl, check_limits=False, **s.run)
        cons = _verdict_constraints(s, ctl)
        m = res.metrics(demand_mm=cons.get("ew_max_mm"))
        results[label] = res
        summary[label] = {"metrics": m, "controller": ctl.describe(), "settings": res.settings,
                          "wall_time_s": res.wall_time}
        print(f"{label:>4}: e_wmax = {m['ew_max_mm']:.4f} mm   E = {m['energy_J']:.3f} J   "
              f"ITAE = {m['ITAE']:.4g} m s^2   peak U = {m['peak_voltage_V']:.2f} V   "
              f"peak torque/effort = {m['effort_ratio_max']:.2f}   "
              f"chattering = {m['chattering_hz']:.0f} /s   ({res.wall_time:.2f} s)"
              + ("   DIVERGED" if m["diverged"] else ""))
        if m["hold_s"] > 0:
            print(f"      path e_wmax = {m['ew_path_max_mm']:.4f} mm; {m['hold_s']:g} s hold: error at the end "
                  f"{m['ew_end_mm']:.4f} mm, worst motor's reversals {m['chattering_hold_hz']:.0f} /s, "
                  f"E = {m['energy_hold_J']:.3f} J, tool motion over its last half {m['hold_motion_mm']:.3g} mm")
        v = verdict(m, cons)
        missed = missed or not v["meets_all"]
        summary[label]["verdict"] = v
        print(f"      verdict: {v['text']}")
        warn_limits(s.arm, m, f"{label}: ")
        demand = s.scenario.optimize.demand_mm
        save_figure(plot_result(res, demand_mm=demand), out / f"figures_{label}.png")
    if len(results) > 1:
        plot_comparison(results, out / "sign_vs_sat.png")
    write_json(out / "metrics.json", summary)
    print(f"wrote {out / 'metrics.json'} and figures in {out}/")
    return EXIT_MISSED if missed else 0


def _verdict_constraints(s: Setup, controller) -> dict:
    """What ``simulate`` judges a run against: the constraints ``optimize`` would keep for the scenario."""
    from pinvsc.tuning.search import search_constraints

    kw = s.scenario.optimize.kwargs
    return search_constraints(controller, s.ref, kw.get("constraints"), kw.get("default_constraints", True))


def cmd_paper(args) -> int:
    from pinvsc import checks
    from pinvsc.paper.study import run_study

    checks.whole("--workers", args.workers, 1, 4096, allow_none=True, what="a whole number of processes")
    t0 = time.perf_counter()
    out = check_output_files(check_output_dir(args.out), ["results.json", "report.md"])
    refuse_inputs([out / "results.json", out / "report.md"], [("URDF", args.urdf)] if args.urdf else [])
    with executor_for(args.dask) as ex:
        results = run_study(args.out, quick=args.quick, resume=args.resume, force=args.force,
                            max_workers=args.workers, executor=ex, urdf=args.urdf)
    for c in results.get("claims", []):
        print(f"{c['id']}: {'holds' if c['holds'] else 'does NOT hold'}")
    print(f"report: {Path(args.out) / 'report.md'} ({time.perf_counter() - t0:.0f} s)")
    return 0


def _optimize_args(args, s: Setup) -> dict:
    kw = dict(s.scenario.optimize.kwargs)
    for key in ("criterion", "space", "layout", "method"):
        if getattr(args, key) is not None:
            kw[key] = getattr(args, key)
    options = dict(kw.get("options", {}))
    options.update({key: getattr(args, key) for key in ("seed", "maxiter") if getattr(args, key) is not None})
    bounds = dict(kw.get("bounds", {}))
    bounds.update({k: tuple(v) for k, v in (("lam", args.lam_bounds), ("gamma", args.gamma_bounds)) if v})
    bounds.update(_parse_bounds(item) for item in getattr(args, "bounds", []))
    if bounds:
        kw["bounds"] = bounds
    cons = dict(kw.get("constraints", {}))
    if args.ew_max_limit is not None:
        cons["ew_max_mm"] = args.ew_max_limit
    if args.chattering_limit is not None:
        cons["chattering_max_hz"] = args.chattering_limit
    if args.within_limits:
        cons.update(effort_ratio_max=1.0, current_ratio_max=1.0)
    for item in args.constraint:
        cons.update([_parse_constraint(item)])
    if args.no_default_constraints:
        kw["default_constraints"] = False
    if cons:
        kw["constraints"] = cons
    options["progress"] = not args.quiet and args.dask is None
    return {**kw, "options": options, **s.run, "controller": s.controller}


def _parse_constraint(item: str) -> tuple[str, float | None]:
    """``METRIC=LIMIT`` (a number, or ``off``) of ``--constraint``."""
    from pinvsc.tuning.objective import CONSTRAINABLE

    key, sep, text = item.partition("=")
    if not sep or key.strip() not in CONSTRAINABLE:
        raise ScenarioError(f"--constraint {item!r}: give METRIC=LIMIT or METRIC=off with METRIC one of "
                            f"{', '.join(CONSTRAINABLE)}", key="--constraint", value=item)
    if text.strip().lower() == "off":
        return key.strip(), None
    try:
        return key.strip(), float(text)
    except ValueError as exc:
        raise ScenarioError(f"--constraint {item!r}: the limit must be a number or 'off'",
                            key="--constraint", value=item) from exc


def _parse_bounds(item: str) -> tuple[str, tuple[float, float]]:
    """``NAME=LO,HI`` of ``--bounds``."""
    key, sep, text = item.partition("=")
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        lo = None
    if not sep or not key.strip() or lo is None:
        raise ScenarioError(f"--bounds {item!r}: give NAME=LO,HI, e.g. --bounds alpha=0.5,50")
    return key.strip(), (lo, hi)


def _report_optimum(opt, default_constraints: bool = True, holding: float | None = None) -> None:
    from pinvsc.tuning.evidence import format_block, optimum_warnings

    m = opt.metrics
    for text in optimum_warnings(opt, default_constraints, holding):
        print(f"pinvsc: warning: {text}", file=sys.stderr)
    print(f"{opt.layout} {opt.criterion} ({opt.space} space) {opt.switch or ''}: "
          + ", ".join(f"{n} = {v:.4f}" for n, v in zip(opt.x_names, opt.x)))
    print(f"criterion {opt.fun:.5g}, e_wmax {m['ew_max_mm']:.4f} mm, E {m['energy_J']:.2f} J, "
          f"{opt.nfev} runs, {opt.wall_time:.1f} s; {opt.message}")
    if opt.get("checks"):
        print("\n".join(format_block(opt.checks)))


def cmd_optimize(args) -> int:
    from pinvsc.tuning.hints import holding_effort_ratio
    from pinvsc.tuning.search import SearchInterrupted, optimize
    from pinvsc.tuning.parallel import optimize_many
    from pinvsc.scenario.write import toml_text, tuned_scenario

    outs = optimize_outputs(args.out)
    s = scenario_from_args(args)
    s.refuse_outputs(outs or [])
    kw = _optimize_args(args, s)
    try:
        with executor_for(args.dask) as ex:
            if ex is None:
                opt = optimize(s.arm, s.ref, **kw)
            else:
                (opt,) = optimize_many([{"arm": s.arm, "ref": s.ref, **kw}], executor=ex)
    except SearchInterrupted as stop:
        return save_interrupted(stop, outs)
    _report_optimum(opt, kw.get("default_constraints", True), holding_effort_ratio(s.arm, s.ref))
    if outs is not None:
        text = toml_text(tuned_scenario(s.scenario, opt.controller))  # before writing: all or nothing
        save_or_rescue([(outs[0], json_text(opt.to_json())), (outs[1], text)])
        flags = "".join(f" --plugin {p}" for p in (*s.plugins.paths, *s.plugins.modules))  # user code: named again
        print(f"wrote {outs[0]} and the tuned scenario {outs[1]} "
              f"(pinvsc simulate {outs[1]}{flags}, or --controller {outs[0]}{flags})")
    return 0 if (opt.get("checks") or {}).get("verdict_meets_all", True) else EXIT_MISSED


def _grid(text: str, name: str):
    """``lo:hi:n`` (log-spaced) or a comma list of values."""
    import numpy as np

    from pinvsc.errors import ParameterError

    try:
        if ":" in text:
            lo, hi, n = text.split(":")
            return np.geomspace(float(lo), float(hi), int(n))
        return np.array([float(v) for v in text.split(",")])
    except ValueError as exc:
        raise ParameterError(f"--{name} {text!r}: give lo:hi:n (log-spaced) or v1,v2,...",
                             name=f"--{name}", value=text) from exc


def landscape_axes(controller) -> tuple[str, str]:
    """The map's two gains: the first two the controller tunes by default (the VSC's lam, gamma)."""
    axes = controller.tuned_by_default() + tuple(controller.params)
    return axes[0], next(p for p in axes if p != axes[0])


def _landscape_marks(s: Setup, ctl) -> dict:
    """The point marked on the map: a --controller file's gains on the axes when shared, else the paper's."""
    import numpy as np

    if s.controller_file is not None:
        values = [np.unique(np.asarray(getattr(ctl, g, np.nan), dtype=float)) for g in landscape_axes(ctl)]
        if all(v.size == 1 and np.isfinite(v[0]) for v in values):
            return {Path(s.controller_file).stem: (float(values[0][0]), float(values[1][0]))}
        return {}
    return {"non-optimal (paper)": (13.74, 3.837)} if s.paper else {}


def landscape_grids(args, s: Setup):
    """The grids of the map's two gains (:func:`landscape_axes`; ``--lam`` and ``--gamma`` give the VSC's):
    the flags', else log grids over the scenario's ``[optimize] bounds`` (the paper scenario: the paper
    arm's box, :data:`pinvsc.analyses.gain_map.DEFAULT_GRID`), else over the controller class's bounds."""
    from pinvsc.analyses.gain_map import DEFAULT_GRID, class_grid, default_grid

    bounds = {} if s.paper else s.scenario.optimize.bounds
    where = s.scenario.where("optimize", "bounds")
    flags = {"lam": args.lam_grid, "gamma": args.gamma_grid}
    cls = type(s.controller)
    return [_grid(flags[name], name) if flags.get(name) is not None else default_grid(name, bounds, where)
            if name in bounds or name in DEFAULT_GRID or name not in cls.bounds else class_grid(name, cls)
            for name in landscape_axes(s.controller)]


def cmd_landscape(args) -> int:
    from pinvsc.io import save_figure, write_json
    from pinvsc.analyses.gain_map import landscape
    from pinvsc.analyses.gain_map import KEPT
    from pinvsc.errors import ChoiceError
    from pinvsc.sim.integrals import criteria, metric_key

    space = getattr(args, "space", "tool")
    maps = tuple(dict.fromkeys(criteria() + (tuple(k for k in KEPT if k != "diverged") if space == "tool" else ())))
    if args.criterion not in maps:  # a criterion, or (tool space) another metric the map keeps
        raise ChoiceError("--criterion", args.criterion, maps)
    metric = metric_key(args.criterion, space) if args.criterion in criteria() else args.criterion
    out = check_output_dir(args.out)
    s = scenario_from_args(args)
    xs, ys = landscape_grids(args, s)
    x, y = landscape_axes(s.controller)
    labels = [sw or type(s.controller).__name__.lower() for sw in switches_of(s, args.switch)]
    names = [f"landscape_{k}.{e}" for k in labels for e in ("json", "png")]
    check_output_files(out, names)
    s.refuse_outputs([out / n for n in names])
    print(f"grid: {x} {xs[0]:.4g}-{xs[-1]:.4g} ({xs.size}), {y} {ys[0]:.4g}-{ys[-1]:.4g} ({ys.size})")
    with executor_for(args.dask) as ex:
        for sw in switches_of(s, args.switch):
            ctl = s.controller if sw is None else s.controller.replace(switch=sw)
            label = sw or type(ctl).__name__.lower()
            chunk = None if ex is None else max(1, -(-xs.size * ys.size // 8))
            land = landscape(s.arm, s.ref, x=x, y=y, x_values=xs, y_values=ys, controller=ctl,
                             chunk=chunk, executor=ex, **s.run)
            lx, ly = land.argmin(metric)
            where = "on the grid's edge" if land.min_on_edge(metric) else "inside the grid"
            print(f"{label:>4}: {land.x.size} x {land.y.size} = {land.x.size * land.y.size} runs in "
                  f"{land.wall_time:.1f} s; smallest {metric} at {x} = {lx:.4g}, {y} = {ly:.4g} ({where})")
            land.marks = _landscape_marks(s, ctl)
            write_json(out / f"landscape_{label}.json", land.to_json())
            save_figure(land.plot(metric), out / f"landscape_{label}.png")
    print(f"wrote landscape_*.json and landscape_*.png in {out}/")
    return 0


def cmd_animate(args) -> int:
    from pinvsc.viz.animate.export import export_report
    from pinvsc.viz.plotting import auto_magnify
    from pinvsc.sim.loop import simulate

    from pinvsc import checks
    from pinvsc.viz.animate.export import MAGNIFY_MAX

    check_output_file(args.out)
    # the page's numbers checked before the run, not after it
    checks.real("--fps", args.fps, 0.0, 1000.0, lo_open=True)
    checks.real("--speed", args.speed, 0.0, lo_open=True)
    checks.real("--magnify", args.magnify, 0.0, MAGNIFY_MAX, lo_open=True, allow_none=True)
    s = scenario_from_args(args)
    s.refuse_outputs([args.out])
    (sw,) = switches_of(s, args.switch) if args.switch or not s.paper or s.controller_file else ["sat"]
    ctl = s.controller if sw is None else s.controller.replace(switch=sw)
    res = simulate(s.arm, s.ref, ctl, check_limits=False, **s.run)
    m = res.metrics()
    magnify = args.magnify if args.magnify is not None else auto_magnify(s.ref, m["ew_max_mm"])
    view = getattr(args, "view", "iso")
    out, report = export_report(res, args.out, fps=args.fps, speed=args.speed, magnify=magnify, loop=args.loop,
                                view=view, face_budget=getattr(args, "face_budget", 20000))
    warn_limits(s.arm, m)
    print(f"{sw or type(ctl).__name__}: e_wmax = {m['ew_max_mm']:.4f} mm, deviation drawn x{magnify:g}; wrote {out} "
          f"({report['bytes'] / 1e6:.2f} MB, view {view}; a static page: open it in any browser, no server needed)")
    for d in report["decimated"]:
        print(f"  decimated for display: {d['visual']} ({d['file']}): {d['faces']} -> {d['drawn']} triangles")
    for d in report["stand_ins"]:
        print(f"  drawn without its visual mesh: link {d['link']!r} ({', '.join(d['files'])}): {d['drawn']}")
    return 0
