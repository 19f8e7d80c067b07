"""The ``pinvsc`` command: a thin layer over the Python API.

``pinvsc info``      the arm's drives, friction and dynamics summary;
``pinvsc simulate``  the paper arm (or any URDF) with the paper's gains,
                     writing metrics JSON and the Figures 3-5;
``pinvsc optimize``  tune the gains (criterion, space, layout, method);
``pinvsc paper``     the paper's whole study (Tables 1-6, claims, figures);
``pinvsc landscape`` a criterion over a grid of (lambda, gamma): where the optimum sits;
``pinvsc animate``   the paper arm as a static browser animation (HTML).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .errors import PinvscError


def _load_arm(args):
    from .robot import Robot, load_paper_arm

    if args.urdf:
        return Robot.from_urdf(args.urdf, tool_frame=args.tool_frame)
    return load_paper_arm()


def _add_arm_args(p):
    p.add_argument("--urdf", help="URDF file with drive data (default: the bundled paper arm)")
    p.add_argument("--tool-frame", default="tool", help="tool frame name (default: tool)")


def cmd_info(args) -> int:
    print(_load_arm(args).summary())
    return 0


def cmd_simulate(args) -> int:
    from .controllers import VSC
    from .io import write_json
    from .plotting import plot_comparison, plot_result
    from .reference import paper_reference
    from .simulate import simulate
    from .io import save_figure

    arm = _load_arm(args)
    ref = paper_reference(arm)
    switches = ["sat", "sign"] if args.switch == "both" else [args.switch]
    out = Path(args.out)
    results, summary = {}, {}
    for sw in switches:
        ctl = VSC(args.lam, args.gamma, args.k_sigma, args.delta, switch=sw)
        res = simulate(arm, ref, ctl, sample_period=args.sample_period, delay=args.delay)
        m = res.metrics()
        results[sw] = res
        summary[sw] = {"metrics": m, "controller": ctl.describe(), "settings": res.settings,
                       "wall_time_s": res.wall_time}
        print(f"{sw:>4}: e_wmax = {m['ew_max_mm']:.4f} mm   E = {m['energy_J']:.3f} J   "
              f"ITAE = {m['ITAE']:.4g} m s^2   peak U = {m['peak_voltage_V']:.2f} V   "
              f"chattering = {m['chattering_hz']:.0f} /s   ({res.wall_time:.2f} s)")
        save_figure(plot_result(res), out / f"figures_{sw}.png")
    if len(results) > 1:
        plot_comparison(results, out / "sign_vs_sat.png")
    write_json(out / "metrics.json", summary)
    print(f"wrote {out / 'metrics.json'} and figures in {out}/")
    return 0


def cmd_paper(args) -> int:
    from .study import run_study

    t0 = time.perf_counter()
    results = run_study(args.out, quick=args.quick, resume=args.resume, max_workers=args.workers)
    for c in results.get("claims", []):
        print(f"{c['id']}: {'holds' if c['holds'] else 'does NOT hold'}")
    print(f"report: {Path(args.out) / 'report.md'} ({time.perf_counter() - t0:.0f} s)")
    return 0


def cmd_optimize(args) -> int:
    from .io import write_json
    from .optimize import optimize
    from .reference import paper_reference

    arm = _load_arm(args)
    ref = paper_reference(arm)
    bounds = {k: tuple(v) for k, v in (("lam", args.lam_bounds), ("gamma", args.gamma_bounds)) if v}
    opt = optimize(arm, ref, criterion=args.criterion, space=args.space, switch=args.switch,
                   bounds=bounds or None, horizon=args.horizon,
                   layout=args.layout, method=args.method, seed=args.seed, maxiter=args.maxiter,
                   ew_max_limit=args.ew_max_limit, chattering_limit=args.chattering_limit,
                   sample_period=args.sample_period, delay=args.delay,
                   progress=not args.quiet)
    m = opt.metrics
    if opt.on_bounds:
        print(f"pinvsc: warning: the optimum has {', '.join(opt.on_bounds)} on a search bound: the "
              "answer is set by the box, not by the arm. Widen the bounds, or model what limits the "
              "gains (the controller's --sample-period and --delay)", file=sys.stderr)
    if opt.basin is not None and opt.basin["better_elsewhere"]:
        print(f"pinvsc: warning: a coarse scan found a lower cost at {opt.basin['grid_best_x']}"
              + (" in another basin" if opt.basin["other_basin"] else "")
              + "; try --method differential-evolution", file=sys.stderr)
    print(f"{opt.layout} {opt.criterion} ({opt.space} space) {opt.switch}: "
          + ", ".join(f"{n} = {v:.4f}" for n, v in zip(opt.x_names, opt.x)))
    print(f"criterion {opt.fun:.5g}, e_wmax {m['ew_max_mm']:.4f} mm, E {m['energy_J']:.2f} J, "
          f"{opt.nfev} runs, {opt.wall_time:.1f} s; {opt.message}")
    if args.out:
        write_json(Path(args.out), opt.to_json())
        print(f"wrote {args.out}")
    return 0


def _grid(text: str, name: str):
    """``lo:hi:n`` (log-spaced) or a comma list of values."""
    import numpy as np

    from .errors import ParameterError

    try:
        if ":" in text:
            lo, hi, n = text.split(":")
            return np.geomspace(float(lo), float(hi), int(n))
        return np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise ParameterError(f"--{name} {text!r}: give lo:hi:n (log-spaced) or v1,v2,...") from None


def cmd_landscape(args) -> int:
    from .io import save_figure, write_json
    from .landscape import landscape
    from .reference import paper_reference

    arm = _load_arm(args)
    ref = paper_reference(arm)
    out = Path(args.out)
    for sw in (["sat", "sign"] if args.switch == "both" else [args.switch]):
        land = landscape(arm, ref, x="lam", y="gamma", x_values=_grid(args.lam, "lam"),
                         y_values=_grid(args.gamma, "gamma"), switch=sw,
                         sample_period=args.sample_period, delay=args.delay)
        lx, ly = land.argmin(args.criterion)
        where = "on the grid's edge" if land.min_on_edge(args.criterion) else "inside the grid"
        print(f"{sw:>4}: {land.x.size} x {land.y.size} = {land.x.size * land.y.size} runs in "
              f"{land.wall_time:.1f} s; smallest {args.criterion} at lam = {lx:.4g}, gamma = {ly:.4g} ({where})")
        land.marks = {"non-optimal (paper)": (13.74, 3.837)}
        write_json(out / f"landscape_{sw}.json", land.to_json())
        save_figure(land.plot(args.criterion), out / f"landscape_{sw}.png")
    print(f"wrote landscape_*.json and landscape_*.png in {out}/")
    return 0


def cmd_animate(args) -> int:
    from .animate import export_html
    from .controllers import paper_vsc
    from .reference import paper_reference
    from .robot import load_paper_arm
    from .simulate import simulate

    arm = load_paper_arm()
    res = simulate(arm, paper_reference(arm), paper_vsc(args.switch))
    out = export_html(res, args.out, fps=args.fps, speed=args.speed, magnify=args.magnify,
                      loop=args.loop)
    m = res.metrics()
    print(f"{args.switch}: e_wmax = {m['ew_max_mm']:.4f} mm; wrote {out} "
          f"(a static page: open it in any browser, no server needed)")
    return 0


def _add_digital_args(p):
    p.add_argument("--sample-period", type=float, default=None, help="controller period [s] (default: the arm's)")
    p.add_argument("--delay", type=int, default=None, help="computation delay [samples] (default: the arm's)")


def _parser_simulate(sub):
    from .controllers import PAPER_DELTA, PAPER_GAMMA, PAPER_K_SIGMA, PAPER_LAMBDA

    p = sub.add_parser("simulate", help="simulate the paper scenario with given gains")
    _add_arm_args(p)
    p.add_argument("--switch", choices=["sat", "sign", "both"], default="both")
    p.add_argument("--lam", type=float, default=PAPER_LAMBDA, help="lambda (all loops)")
    p.add_argument("--gamma", type=float, default=PAPER_GAMMA, help="gamma [V] (all loops)")
    p.add_argument("--k-sigma", type=float, default=PAPER_K_SIGMA, help="K_sigma (all loops)")
    p.add_argument("--delta", type=float, default=PAPER_DELTA, help="boundary layer delta")
    _add_digital_args(p)
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.set_defaults(func=cmd_simulate)


def _parser_paper(sub):
    p = sub.add_parser("paper", help="the paper's whole study: Tables 1-6, claims, figures")
    p.add_argument("--quick", action="store_true", help="quick mode (a smoke run of the pipeline)")
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/results.json")
    p.add_argument("--workers", type=int, default=None, help="parallel optimisations (default: cores)")
    p.set_defaults(func=cmd_paper)


def _parser_optimize(sub):
    from .criteria import criteria
    from .optimize import LAYOUTS, METHODS, SPACES

    p = sub.add_parser("optimize", help="tune the gains on the paper scenario")
    _add_arm_args(p)
    p.add_argument("--criterion", choices=criteria(), default="ITAE")
    p.add_argument("--space", choices=SPACES, default=None)
    p.add_argument("--switch", choices=["sat", "sign"], default="sat")
    p.add_argument("--layout", choices=LAYOUTS, default="shared")
    p.add_argument("--method", choices=METHODS, default="nelder-mead")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--maxiter", type=int, default=None)
    p.add_argument("--ew-max-limit", type=float, default=None, help="constraint e_wmax <= limit [mm]")
    p.add_argument("--chattering-limit", type=float, default=None,
                   help="constraint: every motor's voltage reverses sign at most this often [1/s]")
    _add_digital_args(p)
    p.add_argument("--lam-bounds", type=float, nargs=2, metavar=("LO", "HI"), default=None,
                   help="search bounds of lambda [1/s] (default 1 200)")
    p.add_argument("--gamma-bounds", type=float, nargs=2, metavar=("LO", "HI"), default=None,
                   help="search bounds of gamma [V] (default 0.2 12)")
    p.add_argument("--horizon", type=float, default=None, help="simulated time [s] (default: the path's duration)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", default=None, help="write the result as JSON to this file")
    p.set_defaults(func=cmd_optimize)


def _parser_landscape(sub):
    from .criteria import criteria

    p = sub.add_parser("landscape", help="a criterion over a grid of (lambda, gamma): where the optimum sits")
    _add_arm_args(p)
    p.add_argument("--switch", choices=["sat", "sign", "both"], default="both")
    p.add_argument("--criterion", choices=criteria(), default="ITAE")
    p.add_argument("--lam", default="5:200:14", help="lambda grid, lo:hi:n log-spaced or a list (default 5:200:14)")
    p.add_argument("--gamma", default="1:12:10", help="gamma grid [V] (default 1:12:10)")
    _add_digital_args(p)
    p.add_argument("--out", default="landscape", help="output folder (default: landscape)")
    p.set_defaults(func=cmd_landscape)


def _parser_animate(sub):
    p = sub.add_parser("animate", help="animate the paper scenario in a static HTML page (Meshcat)")
    p.add_argument("--switch", choices=["sat", "sign"], default="sat")
    p.add_argument("--out", default="arm.html", help="HTML file to write (default: arm.html)")
    p.add_argument("--fps", type=float, default=30.0, help="animation frames per second (default: 30)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default: 1)")
    p.add_argument("--magnify", type=float, default=100.0,
                   help="draw the tool-path deviation from the reference x this (default: 100; 1 = true path)")
    p.add_argument("--loop", action="store_true", help="replay the animation endlessly")
    p.set_defaults(func=cmd_animate)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pinvsc", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print the arm's drives and dynamics summary")
    _add_arm_args(p)
    p.set_defaults(func=cmd_info)
    for add in (_parser_simulate, _parser_paper, _parser_optimize, _parser_landscape, _parser_animate):
        add(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except PinvscError as exc:
        print(f"pinvsc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pinvsc: interrupted; files already written are complete", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
