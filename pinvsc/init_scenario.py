"""``pinvsc init``: a commented scenario for any URDF, that runs as written.

The scenario's default path is a short straight tool line from a posture
inside the workspace and the limits: the given ``q0``, else the best of the
neutral posture, the middle of the limits and seeded random postures,
scored by the manipulability of the tool Jacobian (the product of its
largest ``min(n, 6)`` singular values: wrist singularities count) among
those at least 10 % of each joint's range from its limits and needing at
most half of each drive's stall torque to hold against gravity. The line
runs along the first of +y, -y, +x, -x, +z, -z that the tool can follow
with its orientation fixed, without a singularity and inside the limits;
its duration is twice the shortest the velocity limits allow, at least 1 s.

The controller is a VSC with a boundary layer, ``lambda = 20 1/s``,
``gamma = U_max / 2``, ``delta = 0.05``, and ``K_sigma`` per joint so that
in the boundary layer the derivative part of each loop,
``K_d = gamma K_sigma / delta`` [V s/rad], damps the motor at a quarter of
what one sample period can take: ``K_t K_d / R * T_s / J = 0.25`` with
``J = M_ii(q0) / N^2`` the inertia the motor sees. Shared gains in volts
per motor radian cannot suit a 150 N m shoulder and a 28 N m wrist at once
(one chatters, the other lags), so this start is per joint; ``pinvsc
optimize`` then tunes lambda and gamma. The scenario's controller runs at
1 kHz with one sample of computation delay (the voltage computed from a
sample is applied at the next): without that delay the criteria keep
falling as the gains grow and the optimum sits on the search bound (on
the UR5: lambda = 200 on its bound; with it lambda = 230, gamma = 16 V inside
the box).

The path is followed by a hold of max(1 s, 25 % of the duration)
(:func:`pinvsc.reference.default_hold`), and the tracking demand
``[optimize] demand_mm`` is the 1-2-5 step nearest 0.1 % of the arm's reach
(the summed joint offsets from the base to the tool: 0.5 mm for the paper's
0.6 m arm, 1 mm for a UR5): a starting point to replace by the task's own
tolerance. ``pinvsc optimize`` then keeps its default constraints
(:mod:`pinvsc.acceptance`): the demand, no chattering, settled in the hold,
inside the drives' current and effort limits.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .errors import PinvscError, ScenarioError

DIRECTIONS = {"+y": (0, 1, 0), "-y": (0, -1, 0), "+x": (1, 0, 0), "-x": (-1, 0, 0),
              "+z": (0, 0, 1), "-z": (0, 0, -1)}
LIMIT_MARGIN = 0.1  # of each joint's range
HOLD_SHARE = 0.4  # of the stall torque, at most, to hold the start posture (below gamma = U_max / 2)
SAMPLE_PERIOD = 1e-3  # [s] the scenario's controller period
DAMPING_SHARE = 0.25  # K_t K_d / R * T_s / J of each loop


def _sampling_box(arm):
    lo, hi = arm.lower_limits, arm.upper_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    return lo, hi


def _score(arm, q, lo, hi) -> float:
    from .limits import stall_torque

    span = hi - lo
    if np.any(q < lo + LIMIT_MARGIN * span) or np.any(q > hi - LIMIT_MARGIN * span):
        return -1.0
    if np.any(np.abs(arm.gravity(q)) > HOLD_SHARE * stall_torque(arm)):
        return -1.0
    sv = np.linalg.svd(arm.tool_jacobian(q), compute_uv=False)
    return float(np.prod(sv[:min(arm.nv, 6)]))


def choose_posture(arm, seed: int = 0, samples: int = 200) -> np.ndarray:
    """A start posture by the module's rule (the highest-scoring candidate)."""
    lo, hi = _sampling_box(arm)
    rng = np.random.default_rng(seed)
    cands = [np.clip(arm.neutral(), lo, hi), 0.5 * (lo + hi)] + list(rng.uniform(lo, hi, (samples, arm.nv)))
    scores = [_score(arm, q, lo, hi) for q in cands]
    best = int(np.argmax(scores))
    if scores[best] <= 0:
        raise ScenarioError(
            "no start posture found: every candidate is near a joint limit, singular, or needs more "
            f"than {HOLD_SHARE:.0%} of a drive's stall torque against gravity; give one with --q0")
    return np.round(cands[best], 4)


def default_line(arm, q0, length: float = 0.08, direction: str | None = None):
    """``(direction, reference)`` of the first feasible short line from ``q0``."""
    from .reference import line_reference, shortest_duration

    start = arm.tool_position(q0)
    tried = []
    for name in ([direction] if direction else list(DIRECTIONS)):
        if name not in DIRECTIONS:
            raise ScenarioError(f"--direction {name!r}; valid: {', '.join(DIRECTIONS)}")
        end = start + length * np.array(DIRECTIONS[name], dtype=float)
        try:
            t_min = shortest_duration(arm, start, end, q0=q0)
            duration = max(1.0, math.ceil(20 * t_min) / 10)
            return name, line_reference(arm, start, end, duration, q0=q0)
        except PinvscError as exc:
            tried.append(f"{name}: {exc}")
    raise ScenarioError(f"no {length} m tool line from q0 = {np.round(q0, 4).tolist()} is feasible; "
                        + "; ".join(tried))


def starting_vsc(arm, q0, sample_period: float = SAMPLE_PERIOD):
    """The module's starting VSC for ``arm`` at posture ``q0`` (per-joint ``K_sigma``)."""
    from .controllers import VSC

    D = arm.drive_arrays
    gamma, delta = 0.5 * float(D.voltage_limit.min()), 0.05
    inertia = np.diag(arm.mass_matrix(q0)) / D.gear_ratio**2
    k_sigma = DAMPING_SHARE * inertia * D.resistance / (D.torque_constant * sample_period) * delta / gamma
    return VSC(lam=20.0, gamma=gamma, k_sigma=np.array([float(f"{k:.3g}") for k in k_sigma]), delta=delta)


def reach(arm) -> float:
    """The arm's reach [m]: the joint offsets summed along the chain from the base to the tool frame."""
    model = arm.model
    frame = model.frames[arm.tool_frame_id]
    total, j = float(np.linalg.norm(frame.placement.translation)), frame.parentJoint
    while j > 0:
        total += float(np.linalg.norm(model.jointPlacements[j].translation))
        j = model.parents[j]
    return total


def default_demand_mm(arm) -> float:
    """The 1-2-5 step [mm] nearest (in log) 0.1 % of :func:`reach`."""
    want = max(reach(arm), 1e-3)  # 0.1 % of the reach in m is the reach in mm
    steps = [s * 10.0**e for e in range(-2, 4) for s in (1, 2, 5)]
    return float(min(steps, key=lambda v: abs(math.log(v / want))))


def _value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    return repr(float(v)) if isinstance(v, (float, np.floating)) else str(v)


def scenario_text(urdf: str, tool_frame: str, arm, ref, q0, drives: dict | None, package_dirs, locked,
                  direction: str, xacro_args: dict | None = None) -> str:
    """The commented TOML of a scenario (drives written per joint when given)."""
    umax = float(arm.drive_arrays.voltage_limit.min())
    start = starting_vsc(arm, q0)
    lines = ["# pinvsc scenario written by `pinvsc init`; edit it, then run",
             "#   pinvsc simulate THIS_FILE   pinvsc optimize THIS_FILE   pinvsc animate THIS_FILE",
             "# Format: docs/bring-your-own-arm.md. Lengths m, angles rad, times s, voltages V.", "",
             "[arm]", f"urdf = {_value(urdf)}", f"tool_frame = {_value(tool_frame)}",
             f"package_dirs = {_value(list(package_dirs))}     # folders holding package:// meshes",
             f"locked_joints = {_value(list(locked))}     # joints held still (removed from the model)",
             *([f"xacro_args = {_value(dict(xacro_args))}     # the xacro file's name:=value arguments"]
               if xacro_args else []),
             f"# payload = {{ frame = {_value(tool_frame)}, mass = 0.5, offset = [0.0, 0.0, 0.0] }}"
             "   # a point mass [kg] at offset [m] in the frame", ""]
    if drives:
        lines += ["# Drives derived by `--drives auto` from each joint's effort and velocity limits",
                  "# (rule: docs/bring-your-own-arm.md): replace them by your motors' data sheets.",
                  "# A [drives] table with the same keys sets one default for every joint."]
        for name, d in drives.items():
            lines += [f"[drives.joints.{name}]"] + [f"{k} = {_value(getattr(d, k))}" for k in (
                "gear_ratio", "rotor_inertia", "resistance", "inductance", "torque_constant",
                "back_emf_constant", "voltage_limit")] + [""]
    lines += ["[path]   # a straight tool line, orientation kept from the start",
              f"q0 = {_value(np.round(q0, 4).tolist())}     # start posture (IK seed)",
              f"offset = {_value(np.round(ref.end - ref.start, 6).tolist())}     # end - start [m] ({direction}); "
              "or start = [x, y, z] and end = [x, y, z]",
              f"duration = {ref.duration!r}     # [s], or \"shortest\" (what the velocity limits allow)",
              f"hold = {ref.hold!r}     # [s] the end point held after the path: what the gains do once the arm "
              "stops (max(1 s, 25 % of the duration))",
              'profile = "trapezoid"     # or "quintic"', "",
              "[controller]", 'type = "vsc"     # vsc | pd | super-twisting', 'switch = "sat"     # sat | sign']
    lines += [f"lam = {float(np.ravel(start.lam)[0])!r}     # [1/s]", f"gamma = {float(np.ravel(start.gamma)[0])!r}     # [V]",
              f"k_sigma = {_value(np.ravel(start.k_sigma).tolist())}     # per joint (rule: pinvsc.init_scenario)",
              f"delta = {float(np.ravel(start.delta)[0])!r}"]
    lines += ["", "[simulation]     # the digital controller: period, plant steps per period, delay",
              f"sample_period = {SAMPLE_PERIOD!r}", "substeps = 4",
              "delay = 1     # the voltage computed from a sample is applied at the next one", "",
              "[optimize]", 'criterion = "ITAE"     # IAE | ISE | ITAE | ITSE', 'space = "tool"     # tool | joint',
              'layout = "shared"     # shared | per-loop | joint-per-loop | mixed',
              'method = "nelder-mead"     # or differential-evolution', "seed = 0",
              "# maxiter: the evaluation budget (default 200 per tuned gain)",
              f"bounds = {_value({'lam': [1.0, 1000.0], 'gamma': [0.2, umax]})}     # gamma up to the supply U_max",
              f"demand_mm = {default_demand_mm(arm)!r}     # the tracking demand e_wmax over path and hold [mm] "
              "(0.1 % of the reach; put your task's tolerance)",
              "# Kept by default besides the demand: no chattering (<= 5 voltage reversals/s per motor),",
              "# settled in the hold, peak current <= U_max/R, peak torque <= the URDF effort limit.",
              "# Change one with constraints = { chattering_max_hz = 10 }, drop one with = false,",
              "# all with default_constraints = false.", ""]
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


def init_scenario(urdf: str, tool_frame: str, out, drives: str = "file", locked=(), package_dirs=(),
                  q0=None, length: float = 0.08, direction: str | None = None, log=print,
                  xacro_args=None) -> Path:
    """Write a scenario for ``urdf`` to ``out`` and check that it runs as written.

    Args:
        urdf: a URDF file or an example-robot-data name (``"ur5"``).
        tool_frame: the tool frame's name.
        out: the TOML file to write (written to a temporary file, then renamed).
        drives: ``"file"`` (the URDF's ``<transmission>`` data) or ``"auto"``
            (:mod:`pinvsc.autodrive`'s rule, printed through ``log``).
        locked, package_dirs: as in :meth:`pinvsc.Robot.from_urdf`.
        q0: the start posture (default: :func:`choose_posture`).
        length, direction: the tool line [m] and its direction (default: the
            first feasible of :data:`DIRECTIONS`).
        xacro_args: ``name -> value`` arguments of a xacro ``urdf``, written
            to the scenario's ``[arm] xacro_args``.
    """
    from .autodrive import auto_drives, drive_table
    from .io import write_text
    from .loading import _locked_positions, _reduced_model, build_model, check_meshes, load_robot
    from .scenario import load_scenario
    from .scenario_build import build_arm, build_reference, resolve_urdf
    from .urdf import read_drives, read_xml
    from .xacro_files import xacro_arguments

    xargs = xacro_arguments(xacro_args, "--xacro-arg")
    if drives not in ("file", "auto"):
        raise ScenarioError(f"--drives {drives!r}; valid: file, auto")
    out = Path(out)
    dirs = [str(Path(d).resolve()) for d in package_dirs]
    path, all_dirs = resolve_urdf(urdf, Path.cwd(), dirs, "--urdf")
    check_meshes(read_xml(path, all_dirs, xargs), path, all_dirs)  # before any work
    motors = None
    full, _ = build_model(path, all_dirs, xargs)
    model = _reduced_model(full, _locked_positions(full, list(locked)))
    names = list(model.names)[1:]
    if drives == "file":
        missing = [n for n in names if n not in read_drives(read_xml(path, all_dirs, xargs))]
        if missing:
            raise ScenarioError(f"the URDF has no drive data for joints {missing}: run `pinvsc init` with "
                                "--drives auto to derive drives from their effort and velocity limits, or add "
                                "<transmission> drive data (docs/urdf-drive-format.md), or --lock them")
    else:
        motors = auto_drives(model, names)
        effort = {n: float(model.effortLimit[model.joints[model.getJointId(n)].idx_v]) for n in names}
        log("drives derived from the URDF's effort and velocity limits (--drives auto, rule in "
            "docs/bring-your-own-arm.md); stall = N K_t U_max / R [N m] is set to the effort limit:")
        log(drive_table(motors, effort))
    arm = load_robot(path, tool_frame, motors, list(locked) or None, None, all_dirs, xacro_args=xargs)
    if q0 is None:
        q = choose_posture(arm)
    else:
        q = np.asarray(q0, dtype=float)
        if q.shape != (arm.nv,):
            raise ScenarioError(f"--q0 has {q.size} values; the arm has {arm.nv} joints: {arm.joint_names}")
    direction, ref = default_line(arm, q, length, direction)
    name = urdf if Path(path) != (Path.cwd() / urdf).resolve() and not Path(urdf).is_file() else \
        _relative(path, out.parent)
    text = scenario_text(name, tool_frame, arm, ref, q, motors, [_relative(d, out.parent) for d in dirs],
                         list(locked), direction, xargs)
    trial = out.with_name(f".{out.name}.trial.toml")  # beside out: its relative paths hold
    write_text(trial, text)
    try:
        sc = load_scenario(trial)
        build_reference(sc, build_arm(sc))  # it runs as written
        trial.replace(out)
    finally:
        trial.unlink(missing_ok=True)
    log(f"start posture q0 = {np.round(q, 4).tolist()}, tool line {length} m along {direction} in "
        f"{ref.duration:g} s; wrote {out}")
    return out
