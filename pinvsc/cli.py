"""The ``pinvsc`` command: a thin layer over the Python API.

``pinvsc info``      the arm's drives, friction and dynamics summary;
``pinvsc simulate``  the paper arm (or any URDF) with the paper's gains,
                     writing metrics JSON and the Figures 3-5.
"""

from __future__ import annotations

import argparse
import sys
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
        res = simulate(arm, ref, ctl, sample_period=args.sample_period)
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


def build_parser() -> argparse.ArgumentParser:
    from .controllers import PAPER_DELTA, PAPER_GAMMA, PAPER_K_SIGMA, PAPER_LAMBDA

    parser = argparse.ArgumentParser(prog="pinvsc", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="print the arm's drives and dynamics summary")
    _add_arm_args(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("simulate", help="simulate the paper scenario with given gains")
    _add_arm_args(p)
    p.add_argument("--switch", choices=["sat", "sign", "both"], default="both")
    p.add_argument("--lam", type=float, default=PAPER_LAMBDA, help="lambda (all loops)")
    p.add_argument("--gamma", type=float, default=PAPER_GAMMA, help="gamma [V] (all loops)")
    p.add_argument("--k-sigma", type=float, default=PAPER_K_SIGMA, help="K_sigma (all loops)")
    p.add_argument("--delta", type=float, default=PAPER_DELTA, help="boundary layer delta")
    p.add_argument("--sample-period", type=float, default=1e-4, help="controller period [s]")
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.set_defaults(func=cmd_simulate)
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
