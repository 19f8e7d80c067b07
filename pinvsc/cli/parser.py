"""The ``pinvsc`` command: a thin layer over the Python API.

``pinvsc init``      write a scenario (TOML) for any URDF, drives derived if asked;
``pinvsc info``      the arm's drives, friction and dynamics summary;
``pinvsc simulate``  a scenario (default: the paper's) -> metrics JSON and figures;
``pinvsc optimize``  tune the gains (criterion, space, layout, method);
``pinvsc landscape`` a criterion over a grid of two gains (the VSC's lambda, gamma): where the optimum sits;
``pinvsc animate``   a scenario as a static browser animation (HTML);
``pinvsc robustness`` a Monte Carlo of the scenario's (or tuned) controllers over perturbed plants;
``pinvsc pareto``    the e_wmax-E Pareto front of the scenario's gains;
``pinvsc paper``     the paper's whole study (Tables 1-6, claims, figures);
``pinvsc expand``    the URDF pinvsc makes of a xacro file.

Nothing heavy is imported before the arguments are parsed (``pinvsc
--help`` stays fast); the commands themselves are in
:mod:`pinvsc.cli.commands`.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from pinvsc.cli.exit_codes import EXIT_BAD_INPUT, HELP as EXIT_HELP, Terminated
from pinvsc.cli.xacro_command import add_expand_parser, add_xacro_flags
from pinvsc.errors import PinvscError
from pinvsc.cli.streams import (forget_interrupt_in_exec, format_warning, say, stdout_gone,
                                tolerant_streams)

# Choices the parser offers without importing the modules that define them;
# tests/test_cli.py checks they equal pinvsc.tuning.search.SPACES etc.
SPACES = ("tool", "joint", "pose")
LAYOUTS = ("shared", "per-loop", "joint-per-loop", "mixed")
METHODS = ("nelder-mead", "differential-evolution")
SWITCHES = ("sat", "sign")
VIEWS = ("iso", "front", "side", "top")
SCENARIO_HELP = "scenario file (TOML, see `pinvsc init`); default: the paper's (bundled paper_arm.toml)"


def _add_scenario_args(p, urdf_overrides: bool = True, switch: str | None = None):
    """The scenario, its [arm] overrides, --set, and (switch="one" or "both") --switch."""
    p.add_argument("scenario", nargs="?", default=None, help=SCENARIO_HELP)
    if switch is not None:
        both = switch == "both"
        p.add_argument("--switch", choices=SWITCHES + (("both",) if both else ()), default=None,
                       help="the VSC's switch (default: the scenario's" + ("; the paper scenario: both)" if both else ")"))
    if urdf_overrides:
        p.add_argument("--urdf", default=None, help="override [arm] urdf (a file or an example-robot-data name)")
        p.add_argument("--tool-frame", default=None, help="override [arm] tool_frame")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override any scenario field, VALUE in TOML syntax (repeatable), "
                        "e.g. --set path.duration=2.0 --set 'controller.lam=[20, 30, 40]'")
    p.add_argument("--plugin", dest="plugins", action="append", default=[], metavar="FILE|DIR|MODULE",
                   help="run this user code: a .py file (loaded), a folder of them, or a module (imported) "
                        "that the scenario's 'file.py:Class' or a controller file's class/source may name "
                        "(repeatable); nothing else is ever loaded (docs/extending.md)")


# (flag, type, help) of the flags that override one scenario field each
DIGITAL_FLAGS = (("--sample-period", float, "controller period [s] (override [simulation])"),
                 ("--substeps", int, "plant steps per controller period"),
                 ("--delay", int, "computation delay [samples]"),
                 ("--horizon", float, "simulated time [s] (default: the path's duration and its hold)"),
                 ("--hold", float, "seconds the reference holds its end point after the path (override [path] hold)"),
                 ("--dynamics-every", int, "plant steps between rigid-body evaluations (1: the reference "
                                           "method; default: the rule of docs/simulation.md)"))
GAIN_FLAGS = (("--lam", float, "lambda [1/s], all loops (override [controller])"),
              ("--gamma", float, "gamma [V], all loops"),
              ("--k-sigma", float, "K_sigma, all loops"),
              ("--delta", float, "boundary layer delta"))


def _add_flags(p, table):
    for flag, kind, text in table:
        p.add_argument(flag, type=kind, default=None, help=text)


def _add_digital_args(p):
    _add_flags(p, DIGITAL_FLAGS)


def _add_gain_args(p):
    _add_flags(p, GAIN_FLAGS)


def _add_controller_file(p):
    p.add_argument("--controller", dest="controller_file", default=None, metavar="FILE",
                   help="run this controller instead of the scenario's [controller]: an `optimize --out` JSON "
                        "or a scenario TOML (a VSC keeps its own switch unless --switch is given)")


def _add_run_args(p, switch: str):
    """What a command that runs one scenario takes: the scenario, --switch, --controller, gains, timing."""
    _add_scenario_args(p, switch=switch)
    _add_controller_file(p)
    _add_gain_args(p)
    _add_digital_args(p)


def _add_dask_arg(p):
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the work on a Dask scheduler (e.g. tcp://host:8786), see docs/clusters.md")


def _parser_init(sub):
    p = sub.add_parser("init", help="write a commented scenario for a URDF (a file or an example-robot-data name)")
    p.add_argument("--urdf", required=True, help="URDF file, or an example-robot-data name (ur5, panda, kinova ...)")
    p.add_argument("--tool-frame", required=True, help="the frame whose origin is the tool tip")
    p.add_argument("-o", "--out", default="scenario.toml", help="scenario file to write (default: scenario.toml)")
    p.add_argument("--drives", choices=("file", "auto"), default="file",
                   help="file: the URDF's <transmission> drive data; auto: derive drives from each joint's "
                        "effort and velocity limits (printed; rule in docs/bring-your-own-arm.md)")
    p.add_argument("--lock", action="append", default=[], metavar="JOINT", help="lock a joint (repeatable)")
    add_xacro_flags(p)  # --package-dir, --xacro-arg, --xacro
    p.add_argument("--q0", type=float, nargs="+", default=None, help="start posture [rad] (default: --srdf's "
                   "home/ready posture, else the tool above the base, away from limits and singularities)")
    p.add_argument("--srdf", default=None, help="SRDF whose home/ready group state starts the path "
                   "(default: one beside the URDF)")
    p.add_argument("--path", choices=("line", "circle", "square"), default="line",
                   help="the tool path: line (default), circle (4 cm radius in 2 s) or square (4 cm waypoints, "
                        "corners blended within 5 mm), from the tool at q0, in a plane the arm can follow")
    p.add_argument("--length", type=float, default=None, help="tool line length [m] (default 0.08; --path line)")
    p.add_argument("--direction", default=None,
                   help="+x, -x, +y, -y, +z or -z (default: the first feasible; --path line)")
    p.set_defaults(command_name="init")


def _parser_info(sub):
    p = sub.add_parser("info", help="print the arm's drives and dynamics summary")
    _add_scenario_args(p)
    p.set_defaults(command_name="info")


def _parser_simulate(sub):
    p = sub.add_parser("simulate", help="simulate a scenario (default: the paper's, both switches)")
    _add_run_args(p, switch="both")
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.set_defaults(command_name="simulate")


def _parser_paper(sub):
    p = sub.add_parser("paper", help="the paper's whole study: Tables 1-6, claims, figures")
    p.add_argument("--quick", action="store_true", help="quick mode (a smoke run of the pipeline)")
    p.add_argument("--out", default="report", help="output folder (default: report)")
    p.add_argument("--resume", action="store_true",
                   help="continue from OUT/results.json (an error if it is damaged or made with other settings)")
    p.add_argument("--force", action="store_true",
                   help="start afresh even if OUT/results.json holds finished optimisations (they are overwritten)")
    p.add_argument("--workers", type=int, default=None, help="parallel optimisations (default: cores)")
    p.add_argument("--urdf", default=None,
                   help="run the study on another description of the paper arm (e.g. another calibration of its "
                        "drives: a copy of the bundled paper_arm.urdf with other values); default the bundled one")
    _add_dask_arg(p)
    p.set_defaults(command_name="paper")


def _parser_optimize(sub):
    from pinvsc.sim.acceptance import CHATTERING_HZ, DEMAND_MM

    p = sub.add_parser("optimize", help="tune the gains of a scenario (default: the paper's)")
    _add_scenario_args(p, switch="one")
    p.add_argument("--criterion", default=None, help="IAE, ISE, ITAE, ITSE or a registered one (default: [optimize])")
    p.add_argument("--space", choices=SPACES, default=None,
                   help="tool: the tool-tip error e_w; joint: the motor errors; pose: e_w and the tool's "
                        "orientation error, sqrt(e_w^2 + (L e_r)^2), L = 0.1 m/rad (default: [optimize] space)")
    p.add_argument("--layout", choices=LAYOUTS, default=None)
    p.add_argument("--method", choices=METHODS, default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--maxiter", type=int, default=None)
    p.add_argument("--demand", "--ew-max-limit", dest="ew_max_limit", type=float, default=None,
                   help="the tracking demand: e_wmax over path and hold <= this [mm] (default: [optimize] demand_mm, "
                        f"else {DEMAND_MM:g})")
    p.add_argument("--chattering-limit", type=float, default=None,
                   help="constraint: every motor's voltage reverses sign at most this often [1/s] "
                        f"(default {CHATTERING_HZ:g})")
    p.add_argument("--within-limits", action="store_true",
                   help="constraints: peak torque <= URDF effort limit, peak current <= U_max/R (on by default; "
                        "this keeps them with --no-default-constraints)")
    p.add_argument("--constraint", action="append", default=[], metavar="METRIC=LIMIT",
                   help="add or change a constraint, e.g. settle_time_s=0.2; METRIC=off switches a default off "
                        "(repeatable)")
    p.add_argument("--no-default-constraints", action="store_true",
                   help="drop the default constraints (demand, no chattering, settled, drive limits): only the "
                        "given ones")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=LO,HI",
                   help="search bounds of a tuned parameter, e.g. alpha=0.5,50 (repeatable; default: [optimize] "
                        "bounds, else the controller class's own)")
    p.add_argument("--lam-bounds", type=float, nargs=2, metavar=("LO", "HI"), default=None,
                   help="the same as --bounds lam=LO,HI [1/s]")
    p.add_argument("--gamma-bounds", type=float, nargs=2, metavar=("LO", "HI"), default=None,
                   help="the same as --bounds gamma=LO,HI [V, on the strongest drive]")
    _add_digital_args(p)
    _add_dask_arg(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", default=None, metavar="X.json|DIR",
                   help="write the result as JSON to X.json and the tuned scenario (TOML, [controller] = the "
                        "tuned controller) to X.toml beside it; a name without .json is a folder: "
                        "DIR/optimum.json and DIR/tuned.toml")
    p.set_defaults(command_name="optimize")


def _parser_landscape(sub):
    p = sub.add_parser("landscape", help="a criterion over a grid of (lambda, gamma): where the optimum sits")
    _add_scenario_args(p, switch="both")
    _add_controller_file(p)
    p.add_argument("--criterion", default="ITAE", help="IAE, ISE, ITAE, ITSE (default ITAE)")
    p.add_argument("--space", choices=SPACES, default="tool",
                   help="the criterion's space (default tool; joint: summed over the loops; pose: e_w and the "
                        "tool's orientation error)")
    p.add_argument("--lam", dest="lam_grid", default=None,
                   help="lambda grid, lo:hi:n log-spaced or a list (default: 14 points log-spaced over the "
                        "scenario's [optimize] bounds; the paper scenario, or no bounds: 5:200:14)")
    p.add_argument("--gamma", dest="gamma_grid", default=None,
                   help="gamma grid [V] (default: 10 points over the scenario's [optimize] bounds; the paper "
                        "scenario, or no bounds: 1:12:10)")
    _add_digital_args(p)
    _add_dask_arg(p)
    p.add_argument("--out", default="landscape", help="output folder (default: landscape)")
    p.set_defaults(command_name="landscape")


def _parser_animate(sub):
    p = sub.add_parser("animate", help="animate a scenario in a static HTML page (Meshcat)")
    _add_run_args(p, switch="one")
    p.add_argument("--out", default="arm.html", help="HTML file to write (default: arm.html)")
    p.add_argument("--fps", type=float, default=30.0, help="animation frames per second (default: 30)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default: 1)")
    p.add_argument("--magnify", type=float, default=None,
                   help="draw the tool-path deviation from the reference x this (1 = true path; default: "
                        "the 1-2-5 step that draws the largest deviation at about a tenth of the path's length)")
    p.add_argument("--loop", action="store_true", help="replay the animation endlessly")
    p.add_argument("--view", choices=VIEWS, default="iso",
                   help="the camera's initial view, framing the whole arm and the path: iso (default), "
                        "front (from -y), side (from +x), top (from +z)")
    p.add_argument("--face-budget", type=int, default=20000, metavar="N",
                   help="most triangles drawn per mesh file; bigger meshes are decimated for display (default 20000)")
    p.set_defaults(command_name="animate")


def _add_controller_files(p, verb: str):
    p.add_argument("--controller", action="append", default=[], metavar="FILE",
                   help=f"{verb} a tuned controller: an `optimize --out` JSON, or a scenario TOML (repeatable)")


def _add_study_tail(p, name: str, dask: bool):
    """Timing overrides, --dask, --quiet and --out FOLDER (default: the command's name)."""
    _add_digital_args(p)
    if dask:
        _add_dask_arg(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", default=name, help=f"output folder (default: {name})")
    p.set_defaults(command_name=name)


def _parser_robustness(sub):
    p = sub.add_parser("robustness", help="Monte Carlo: the controllers' e_wmax, E and chattering over perturbed plants")
    _add_scenario_args(p, switch="both")
    _add_controller_files(p, "also run")
    p.add_argument("-n", "--samples", type=int, default=50, help="perturbed plants (default 50)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--payload-kg", type=float, nargs="+", default=None, metavar="KG",
                   help="payload [kg], a point mass at --payload-frame: a value or LO HI")
    p.add_argument("--payload", type=float, nargs="+", default=[0.0], metavar="X",
                   help="payload as a factor of --payload-mass: a value or LO HI (default 0); refused on a "
                        "link lighter than 1 g, give --payload-kg")
    p.add_argument("--payload-frame", default=None, help="where the payload sits (default: the tool frame)")
    p.add_argument("--payload-mass", type=float, default=None,
                   help="reference mass [kg] (default: the URDF mass of --payload-frame's link)")
    for flag, text in (("--link-mass", "link masses"), ("--friction", "friction"), ("--motor", "K_t, K_e, R")):
        p.add_argument(flag, type=float, default=0.0, help=f"relative uncertainty of {text} (e.g. 0.2 = +-20 %%)")
    p.add_argument("--counts", type=int, nargs="+", default=None, help="encoder counts per revolution, drawn among these")
    p.add_argument("--noise", type=float, nargs="+", default=[0.0], help="angle noise [motor rad]: a value or LO HI")
    p.add_argument("--period", type=float, nargs="+", default=[1.0], help="controller period factor: a value or LO HI")
    _add_study_tail(p, "robustness", dask=True)


def _parser_pareto(sub):
    p = sub.add_parser("pareto", help="the e_wmax-E Pareto front of the gains (an energy-budget sweep)")
    _add_scenario_args(p, switch="one")
    _add_controller_files(p, "mark")
    p.add_argument("--budgets", type=int, default=6, help="energy budgets of the sweep (default 6)")
    p.add_argument("--grid", type=int, default=8, help="scan points per gain (default 8)")
    p.add_argument("--maxiter", type=int, default=40, help="iterations of each search (default 40)")
    _add_study_tail(p, "pareto", dask=False)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pinvsc", description=__doc__.splitlines()[0], epilog=EXIT_HELP,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_parser_init, _parser_info, _parser_simulate, _parser_optimize, _parser_landscape,
                _parser_animate, _parser_robustness, _parser_pareto, _parser_paper, add_expand_parser):
        add(sub)
    return parser


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv=None) -> int:
    import importlib
    import signal

    old_streams = tolerant_streams()
    args = build_parser().parse_args(argv)
    warnings.formatwarning = format_warning
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread: leave SIGTERM alone
        previous = None
    try:
        default = "pinvsc.cli.analyses" if args.command_name in ("robustness", "pareto") else "pinvsc.cli.commands"
        module = importlib.import_module(getattr(args, "command_module", default))  # expand has its own
        code = getattr(module, f"cmd_{args.command_name}")(args)
        if sys.stdout is not None:  # flushed here, not at the interpreter's exit, so that a closed pipe is seen below
            sys.stdout.flush()
        return code
    except PinvscError as exc:
        say(f"pinvsc: error: {exc}")
        return EXIT_BAD_INPUT
    except BrokenPipeError as exc:
        if stdout_gone():  # the reader of our output left: stop quietly, as a program killed by SIGPIPE
            return 128 + signal.SIGPIPE
        say(f"pinvsc: error: a pipe closed while writing: {exc}")
        return 1
    except KeyboardInterrupt as exc:
        stop = exc.__cause__ if isinstance(exc.__cause__, KeyboardInterrupt) else exc
        what = "terminated (SIGTERM)" if isinstance(stop, Terminated) else "interrupted"
        say(f"pinvsc: {what}; workers stopped, files already written are complete")
        return 143 if isinstance(stop, Terminated) else 130
    finally:
        forget_interrupt_in_exec()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        for stream, errors in old_streams:
            try:
                stream.reconfigure(errors=errors)
            except (ValueError, OSError):
                pass


if __name__ == "__main__":
    sys.exit(main())
