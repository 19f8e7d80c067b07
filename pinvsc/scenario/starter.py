"""``pinvsc init``: a commented scenario for any URDF, that runs as written.

The scenario's default path is a short straight tool line from a posture
inside the workspace and the limits (:mod:`pinvsc.scenario.posture`): the
given ``q0``, else an SRDF's ``home``/``ready`` group state (beside the URDF,
or ``--srdf``), else the most dexterous of the neutral posture, the middle of
the limits and seeded random postures with the tool above the base plane,
away from the joint limits and able to be held; the scenario's ``q0``
comment says which. The line
runs along the first of +y, -y, +x, -x, +z, -z that the tool can follow
with its orientation held (then, none feasible, free: position-only IK;
free from the start for fewer than 6 moving joints), without a singularity
and inside the limits. Joints that cannot move the tool frame (not its
ancestors: grippers, joints past the tool) are locked (:func:`moving_chain`);
its duration is twice the shortest the velocity limits allow, at least 1 s.
``--path circle`` and ``--path square`` write a 4 cm circle or square from
the same posture instead (:mod:`pinvsc.scenario.init_paths`).

The controller is a VSC with a boundary layer on top of the arm's own
model: ``[simulation] feedforward = "model"`` adds the voltages the
nominal model needs along the path (:mod:`pinvsc.sim.feedforward`), so the
law only corrects what the model gets wrong, and ``lam_i = 100 1/s^2``
(a critically damped surface at the start lambda) removes the steady error
a model error leaves at rest. ``lambda = 20 1/s``, ``gamma = U_max / 2``,
``delta = 0.05`` (gamma is the strongest drive's, each loop's its U_max share), and ``K_sigma`` per joint so that in the boundary layer
the derivative part of each loop, ``K_d = K_sigma (gamma / delta +
lambda)`` [V s/rad], stays under a quarter of the gain at which the sampled
velocity loop (1 ms, one sample of delay, the drive's L/R; ``J =
1 / (M^-1(q0))_ii / N^2`` the inertia the motor sees) turns unstable
(:func:`pinvsc.control.sampled_loop.derivative_gain_limit`) anywhere in the
search box (gamma up to U_max, lambda up to 1000 1/s). Without the
feedforward, tuned gains miss a 1 mm demand on most arms: the law must
then grow an error to supply the holding voltage (docs/bring-your-own-arm.md,
"Feedforward"). Shared gains in volts
per motor radian cannot suit a 150 N m shoulder and a 28 N m wrist at once
(one chatters, the other lags), so this start is per joint; ``pinvsc
optimize`` then tunes lambda and gamma. The scenario's controller runs at
1 kHz with one sample of computation delay (the voltage computed from a
sample is applied at the next): without that delay the criteria keep
falling as the gains grow and the optimum sits on the search bound (on
the UR5: lambda = 200 on its bound; with it lambda = 230, gamma = 16 V inside
the box).

The path is followed by a hold of max(1 s, 25 % of the duration)
(:func:`pinvsc.paths.reference.default_hold`), and the tracking demand
``[optimize] demand_mm`` is the 1-2-5 step nearest 0.1 % of the arm's reach
(the summed joint offsets from the base to the tool: 0.5 mm for the paper's
0.6 m arm, 1 mm for a UR5): a starting point to replace by the task's own
tolerance. ``pinvsc optimize`` then keeps its default constraints
(:mod:`pinvsc.sim.acceptance`): the demand, no chattering, settled in the hold,
inside the drives' current and effort limits.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pinvsc.sim.acceptance import CHATTERING_HZ
from pinvsc.control.sampled_loop import (DAMPING_SHARE, LAMBDA, LAMBDA_I, LAMBDA_MAX,  # noqa: F401 (init.s start)
                                         starting_vsc)
from pinvsc.errors import PinvscError, ScenarioError
from pinvsc.scenario.init_paths import (DIRECTIONS, INIT_PATHS, ORIENTATION_NOTE, default_shape,  # noqa: F401
                                        orientation_note, path_lines, path_orientation, path_summary, toml_value)
from pinvsc.scenario.posture import (BASE_CLEARANCE, HOLD_SHARE, LIMIT_MARGIN, SAMPLES,  # noqa: F401 (init's rule)
                                     given_posture, reach, rule_posture, start_posture)

SAMPLE_PERIOD = 1e-3  # [s] the scenario's controller period
DELAY = 1  # [samples] the scenario's computation delay


def choose_posture(arm, seed: int = 0, samples: int = SAMPLES, orientation: str | None = None) -> np.ndarray:
    """A start posture by the rule of :mod:`pinvsc.scenario.posture` (the highest-scoring candidate).

    The arm's joints are its moving ones (locked joints are not in its
    model); ``orientation`` (default :func:`path_orientation`) ``"free"``
    scores the position Jacobian (3 rows), ``"hold"`` the whole one.
    """
    return rule_posture(arm, orientation or path_orientation(arm), seed, samples).q


def default_line(arm, q0, length: float = 0.08, direction: str | None = None, orientation: str | None = None):
    """``(direction, reference)`` of the first feasible short line from ``q0``.

    ``orientation`` (default :func:`path_orientation`): ``"hold"`` tries
    every direction with the tool orientation held, then (none feasible)
    every direction with it free; ``"free"`` only the latter. The
    reference's ``orientation`` says which one was found.
    """
    if direction is not None and direction not in DIRECTIONS:
        raise ScenarioError(f"--direction {direction!r}; valid: {', '.join(DIRECTIONS)}")
    orientation = orientation or path_orientation(arm)
    tried = []
    for mode in (["hold", "free"] if orientation == "hold" else ["free"]):
        for name in ([direction] if direction else list(DIRECTIONS)):
            try:
                return name, _line(arm, q0, length, name, mode)
            except PinvscError as exc:
                tried.append(f"{name} ({mode}): {exc}")
    raise ScenarioError(f"no {length} m tool line from q0 = {np.round(q0, 4).tolist()} is feasible; "
                        + "; ".join(tried))


def _line(arm, q0, length, direction, orientation):
    from pinvsc.paths.reference import line_reference, shortest_duration

    start = arm.tool_position(q0)
    end = start + length * np.array(DIRECTIONS[direction], dtype=float)
    t_min = shortest_duration(arm, start, end, q0=q0, orientation=orientation)
    duration = max(1.0, math.ceil(20 * t_min) / 10)
    return line_reference(arm, start, end, duration, q0=q0, orientation=orientation)


def default_demand_mm(arm) -> float:
    """The 1-2-5 step [mm] nearest (in log) 0.1 % of :func:`reach`."""
    want = max(reach(arm), 1e-3)  # 0.1 % of the reach in m is the reach in mm
    steps = [s * 10.0**e for e in range(-2, 4) for s in (1, 2, 5)]
    return float(min(steps, key=lambda v: abs(math.log(v / want))))


def _locked_comment(auto_locked: dict, tool_frame: str) -> str:
    if not auto_locked:
        return "joints held still (removed from the model)"
    where = ", ".join(f"{n} at {v:g}" for n, v in auto_locked.items())
    return (f"joints held still (removed from the model); locked by init ({where}): they cannot move "
            f"the tool frame {tool_frame!r} (not on the chain from the base to it)")


def scenario_text(urdf: str, tool_frame: str, arm, ref, q0, drives: dict | None, package_dirs, locked,
                  direction: str, auto_locked: dict | None = None,
                  xacro_args: dict | None = None, kind: str = "line", xacro: bool | None = None,
                  posture_rule: str | None = None) -> str:
    """The commented TOML of a scenario (drives written per joint when given).

    ``locked`` are all the locked joints, ``auto_locked`` (name -> position)
    those init locked because they cannot move the tool frame; ``kind`` the
    path (:data:`~pinvsc.scenario.init_paths.INIT_PATHS`), ``direction`` its
    line's direction, or its shape's plane and side.
    """
    umax = float(arm.drive_arrays.voltage_limit.max())
    start = starting_vsc(arm, q0)
    lines = ["# pinvsc scenario written by `pinvsc init`; edit it, then run",
             "#   pinvsc simulate THIS_FILE   pinvsc optimize THIS_FILE   pinvsc animate THIS_FILE",
             "# Format: docs/bring-your-own-arm.md. Lengths m, angles rad, times s, voltages V.", "",
             "[arm]", f"urdf = {toml_value(urdf)}", f"tool_frame = {toml_value(tool_frame)}",
             f"package_dirs = {toml_value(list(package_dirs))}     # folders holding package:// meshes",
             f"locked_joints = {toml_value(list(locked))}     # {_locked_comment(auto_locked or {}, tool_frame)}",
             *([f"xacro_args = {toml_value(dict(xacro_args))}     # the xacro file's name:=value arguments"]
               if xacro_args else []),
             *(["xacro = true     # expand the file as xacro whatever its name (a xacro file is code: "
                "docs/bring-your-own-arm.md)"] if xacro else []),
             f"# payload = {{ frame = {toml_value(tool_frame)}, mass = 0.5, offset = [0.0, 0.0, 0.0] }}"
             "   # a point mass [kg] at offset [m] in the frame", ""]
    if drives:
        lines += ["# Drives derived by `--drives auto` from each joint's effort and velocity limits",
                  "# (rule: docs/bring-your-own-arm.md): replace them by your motors' data sheets.",
                  "# Fields the URDF's <transmission> gives are not repeated here (the URDF's stand);",
                  "# a [drives] table with the same keys sets one default for every joint."]
        for name, values in drives.items():
            if values:
                lines += [f"[drives.joints.{name}]"] + [f"{k} = {toml_value(v)}" for k, v in values.items()] + [""]
    lines += path_lines(arm, ref, q0, kind, direction, posture_rule)
    lines += ["[controller]", 'type = "vsc"     # vsc | pd | super-twisting', 'switch = "sat"     # sat | sign']
    lines += [f"lam = {float(np.ravel(start.lam)[0])!r}     # [1/s]", f"gamma = {float(np.ravel(start.gamma)[0])!r}     # [V]",
              f"k_sigma = {toml_value(np.ravel(start.k_sigma).tolist())}     # per joint: K_d under a quarter "
              "of the sampled loop's stability bound in the whole box (rule: pinvsc.init_scenario)",
              f"delta = {float(np.ravel(start.delta)[0])!r}",
              f"lam_i = {float(np.ravel(start.lam_i)[0])!r}     # [1/s^2] integral action: removes the steady error "
              "a model error leaves (0: the paper's law)"]
    lines += ["", "[simulation]     # the digital controller: period, plant steps per period, delay",
              f"sample_period = {SAMPLE_PERIOD!r}", "substeps = 4",
              f"delay = {DELAY}     # the voltage computed from a sample is applied at the next one",
              'feedforward = "model"     # the arm\'s model along the path (RNEA + drives) added to the law; '
              '"none": the paper\'s law alone', "",
              "[optimize]", 'criterion = "ITAE"     # IAE | ISE | ITAE | ITSE', 'space = "tool"     # tool | joint | pose',
              'layout = "shared"     # shared | per-loop | joint-per-loop | mixed',
              'method = "nelder-mead"     # or differential-evolution', "seed = 0",
              "# maxiter: the evaluation budget (default 200 per tuned gain)",
              f"bounds = {toml_value({'lam': [1.0, LAMBDA_MAX], 'gamma': [0.2, umax]})}     # gamma up to the strongest "
              "drive's U_max (each loop gets its U_max share)",
              f"demand_mm = {default_demand_mm(arm)!r}     # the tracking demand e_wmax over path and hold [mm] "
              "(0.1 % of the reach; put your task's tolerance)",
              f"# Kept by default besides the demand: no chattering (<= {CHATTERING_HZ:g} voltage reversals/s "
              "per motor),",
              "# settled in the hold, peak current <= U_max/R, peak torque <= the URDF effort limit.",
              "# Change one with constraints = { chattering_max_hz = 10 }, drop one with = false,",
              "# all with default_constraints = false.", ""]
    return "\n".join(lines)


def drive_report(arm, rule: bool = False) -> str:
    """The drive table with each value's source (and the auto rule when ``rule``), as init and info print it."""
    from pinvsc.model.autodrive import drive_table, rule_text

    effort = dict(zip(arm.joint_names, arm.effort_limits.tolist()))
    lines = list(arm.drive_notes)
    if rule:
        lines.append(rule_text(arm.model))
    lines.append("drives (stall = N K_t U_max / R [N m], effort = the URDF limit; source: drake / pinvsc:motor = "
                 "the URDF, auto = the rule, scenario = [drives], given = drives=):")
    lines.append(drive_table(dict(zip(arm.joint_names, arm.drives)), effort, arm.drive_sources))
    return "\n".join(lines)


def _relative(path: Path, folder: Path) -> str:
    """``path`` relative to ``folder``, with ``..`` where needed (the scenario and the arm move together).

    Written with ``/`` on every system (a TOML file travels); absolute only
    where no relative path exists (another drive on Windows).
    """
    import os

    path, folder = Path(path).resolve(), Path(folder).resolve()
    try:
        return Path(os.path.relpath(path, folder)).as_posix()
    except ValueError:
        return str(path)


def moving_chain(full, tool_frame: str, locked=(), log=print) -> tuple[list[str], dict]:
    """``(locked, auto)``: the joints to lock, ``locked`` and those that cannot move ``tool_frame``.

    ``auto`` maps each joint init locks itself (not an ancestor of the tool
    frame: gripper fingers, joints past the tool, their mimic joints) to its
    position: 0 when inside its limits, else the middle of them.
    """
    from pinvsc.model.loading import locked_positions, off_chain_joints

    locked = list(locked)
    off = [n for n in off_chain_joints(full, tool_frame) if n not in locked]
    auto = locked_positions(full, off)
    if auto:
        log(f"locked joints that cannot move the tool frame {tool_frame!r} (not on the chain from the base to "
            f"it; [arm] locked_joints): {', '.join(f'{n} at {v:g}' for n, v in auto.items())}")
    return locked + off, auto


def _posture_and_path(arm, q0, path: str, length, direction, where: dict):
    """``(posture, direction, reference)``: ``--q0``, else the SRDF's posture, else the rule's, and the path
    from it; an SRDF posture no path is feasible from gives way to the rule's (``where``: the start's sources)."""
    orientation = path_orientation(arm)
    posture = given_posture(arm, q0) if q0 is not None else start_posture(arm, orientation, **where)

    def path_from(q):
        return (default_line(arm, q, 0.08 if length is None else length, direction) if path == "line"
                else default_shape(arm, q, path))

    try:
        return (posture, *path_from(posture.q))
    except ScenarioError as exc:
        if not posture.source.startswith("SRDF"):
            raise
        where["log"](f"{posture.rule}: no path is feasible from it ({str(exc)[:200]}...); init's rule instead")
    posture = rule_posture(arm, orientation)
    return (posture, *path_from(posture.q))


def check_init_path(path, length, direction) -> None:
    """``--path`` is one of :data:`INIT_PATHS`, and ``--length``/``--direction`` are given for a line only."""
    if not isinstance(path, str) or path not in INIT_PATHS:
        raise ScenarioError(f"--path {path!r}; valid: {', '.join(INIT_PATHS)}")
    if path != "line" and (length is not None or direction is not None):
        raise ScenarioError(f"--length and --direction shape the tool line (--path line); the {path} is "
                            "chosen by init (docs/bring-your-own-arm.md): edit its [path] keys instead")


def refuse_urdf_as_output(out: Path, urdf_file: Path, package_dirs, xacro_args, xacro=None) -> None:
    """``-o`` is not the URDF init reads, nor one of its meshes (:func:`pinvsc.io.refuse_inputs`)."""
    from pinvsc.io import refuse_inputs
    from pinvsc.scenario.spec import mesh_files

    meshes = mesh_files(urdf_file, package_dirs, xacro_args, xacro)
    refuse_inputs([out], [("URDF", urdf_file)] + [("mesh", m) for m in meshes], "-o")


def init_scenario(urdf: str, tool_frame: str, out, drives: str = "file", locked=(), package_dirs=(),
                  q0=None, length: float | None = None, direction: str | None = None, log=print,
                  xacro_args=None, path: str = "line", xacro: bool | None = None, srdf=None) -> Path:
    """Write a scenario for ``urdf`` to ``out`` and check that it runs as written.

    Args:
        urdf: a URDF file or an example-robot-data name (``"ur5"``).
        tool_frame: the tool frame's name.
        out: the TOML file to write (written to a temporary file, then renamed).
        drives: ``"file"`` (the URDF's ``<transmission>`` data) or ``"auto"``
            (:mod:`pinvsc.model.autodrive`'s rule, printed through ``log``).
        locked, package_dirs: as in :meth:`pinvsc.Robot.from_urdf`; joints
            that cannot move the tool frame are locked besides (:func:`moving_chain`).
        q0: the start posture (default: an SRDF's ``home``/``ready`` posture, else
            init's rule; :mod:`pinvsc.scenario.posture`).
        length, direction: the tool line [m] (default 0.08) and its direction
            (default: the first feasible of :data:`DIRECTIONS`); ``path="line"`` only.
        xacro_args: ``name -> value`` arguments of a xacro ``urdf``, written
            to the scenario's ``[arm] xacro_args``.
        xacro: expand ``urdf`` as xacro whatever its name (``[arm] xacro = true``).
        path: ``"line"``, ``"circle"`` (4 cm radius, 2 s) or ``"square"`` (4 cm
            waypoints, blended corners), :mod:`pinvsc.scenario.init_paths`.
        srdf: an SRDF whose group state gives the start posture (default: the one
            beside the URDF, if any; :func:`pinvsc.scenario.posture.srdf_beside`).
    """
    from pinvsc.io import write_text
    from pinvsc.model.loading import build_model, locked_positions, reduced_model
    from pinvsc.model.packages import check_meshes
    from pinvsc.model.robot import load_robot
    from pinvsc.scenario.files import load_scenario, resolve_urdf
    from pinvsc.model.urdf import DRIVE_FIELD_NAMES, read_drive_data, read_xml
    from pinvsc.model.xacro_files import xacro_arguments

    xargs = xacro_arguments(xacro_args, "--xacro-arg")
    if drives not in ("file", "auto"):
        raise ScenarioError(f"--drives {drives!r}; valid: file, auto")
    check_init_path(path, length, direction)
    out = Path(out)
    dirs = [str(Path(d).resolve()) for d in package_dirs]
    urdf_file, all_dirs = resolve_urdf(urdf, Path.cwd(), dirs, "--urdf")
    refuse_urdf_as_output(out, urdf_file, all_dirs, xargs, xacro)
    check_meshes(read_xml(urdf_file, all_dirs, xargs, xacro), urdf_file, all_dirs)  # warned before any work
    full, _ = build_model(urdf_file, all_dirs, xargs, xacro)
    locked, auto = moving_chain(full, tool_frame, locked, log)
    model = reduced_model(full, locked_positions(full, locked))
    names = list(model.names)[1:]
    written = None
    if drives == "file":
        fields = read_drive_data(read_xml(urdf_file, all_dirs, xargs, xacro))[0]
        missing = [n for n in names if len(fields.get(n, {})) < len(DRIVE_FIELD_NAMES)]
        if missing:
            raise ScenarioError(f"the URDF has no drive data (or not all of it) for joints {missing}: run "
                                "`pinvsc init` with --drives auto to fill in what is missing from their effort "
                                "and velocity limits, or add <transmission> drive data "
                                "(docs/urdf-drive-format.md), or --lock them")
    arm = load_robot(urdf_file, tool_frame, "auto" if drives == "auto" else None, locked or None, None, all_dirs,
                     xacro_args=xargs, xacro=xacro)
    if drives == "auto":
        written = {n: {k: getattr(d, k) for k, src in arm.drive_sources[n].items() if src == "auto"}
                   for n, d in zip(arm.joint_names, arm.drives)}
    log(drive_report(arm, drives == "auto"))
    posture, direction, ref = _posture_and_path(arm, q0, path, length, direction,
                                                dict(urdf=urdf_file, srdf=srdf, package_dirs=all_dirs,
                                                     xacro_args=xargs, log=log))
    q = posture.q
    name = urdf if Path(urdf_file) != (Path.cwd() / urdf).resolve() and not Path(urdf).is_file() else \
        _relative(urdf_file, out.parent)
    text = scenario_text(name, tool_frame, arm, ref, q, written, [_relative(d, out.parent) for d in dirs],
                         locked, direction, auto, xargs, path, xacro, posture.rule)
    trial = out.with_name(f".{out.name}.trial.toml")  # beside out: its relative paths hold
    write_text(trial, text)
    try:
        load_scenario(trial).build()  # it runs as written
        trial.replace(out)
    finally:
        trial.unlink(missing_ok=True)
    log(f"start posture q0 = {np.round(q, 4).tolist()} ({posture.summary}), {path_summary(path, direction, length)} in "
        f"{ref.duration:g} s, orientation {ref.orientation} ({orientation_note(ref.orientation, path)}); wrote {out}")
    return out
