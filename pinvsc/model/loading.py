"""Loading a :class:`~pinvsc.Robot` from a URDF: Pinocchio's model joined with the drive data.

:func:`robot_parts` (behind :meth:`pinvsc.Robot.from_urdf`) builds the model
with :func:`build_model`, locks joints, resolves drives and friction
(:mod:`.drive_spec`) and checks limits, so that a broken arm is an error when
it is loaded, not after a simulation. Visual meshes are looked for too
(:mod:`.packages`), but only warned about: a simulation draws nothing, and
``pinvsc animate`` draws a stand-in for a mesh that is not there. Imports go one way, robot -> loading: this module returns
the parts and :mod:`pinvsc.model.robot` builds the :class:`~pinvsc.Robot`.

Continuous joints (URDF ``type="continuous"``) become revolute joints with
no position limit: Pinocchio models them as a unit complex number (nq = 2,
nv = 1), pinvsc as the motor's unwrapped angle (nq = nv = 1). A motor shaft
angle is a real number (an encoder counts turns), the tracking error
``q_r - q`` then never wraps, and every array in pinvsc keeps one position
per driven joint (docs/bring-your-own-arm.md).
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinvsc.model.drives import Friction
from pinvsc import checks
from pinvsc.errors import FrameNotFound, JointLimitError, JointNotFound, ParameterError, RobotFileError
from pinvsc.model.drive_spec import DriveSpec, drive_fields, drive_motors, given_motors, resolve_friction
from pinvsc.model.packages import check_meshes
from pinvsc.model.validation import MIN_EFFORT, MIN_VELOCITY, check_mimic, check_urdf
from pinvsc.sim.settings import SimSettings
from pinvsc.model.urdf import UrdfJoint, read_controller, read_drive_data, read_joints, read_xml, urdf_bytes


# Pinocchio's unbounded revolute joints and their bounded (nq = 1) twins.
_UNBOUNDED = {"JointModelRUBX": pin.JointModelRX, "JointModelRUBY": pin.JointModelRY,
              "JointModelRUBZ": pin.JointModelRZ}


def paper_arm_urdf() -> Path:
    """Path of the bundled paper-arm URDF (``urdf/paper_arm.urdf`` in the source tree)."""
    return Path(str(resources.files("pinvsc").joinpath("urdf", "paper_arm.urdf")))


def example_robot(name: str) -> tuple[Path, list[str]]:
    """The URDF of an example-robot-data arm (``"ur5"``, ``"panda"``, ``"kinova"`` ...) and its package folder.

    Returns:
        ``(urdf path, package_dirs)``, the folder that ``package://`` URIs
        of that URDF are resolved in.
    """
    try:
        from example_robot_data import getModelPath
        from example_robot_data.robots_loader import ROBOTS
    except ImportError as exc:  # pragma: no cover - a dependency of pinvsc
        raise RobotFileError("example-robot-data is not installed: pip install example-robot-data-loaders") from exc
    loader = ROBOTS.get(name)
    if loader is None or not getattr(loader, "urdf_filename", ""):
        valid = sorted(n for n, cls in ROBOTS.items() if getattr(cls, "urdf_filename", ""))
        raise RobotFileError(f"{name!r} is neither a URDF file nor an example-robot-data robot; "
                             f"robots: {', '.join(valid)}")
    robots = Path(getModelPath(loader.path)).resolve()  # .../share/example-robot-data/robots
    urdf = robots / loader.path / loader.urdf_subpath / loader.urdf_filename
    return urdf, [str(robots.parent.parent)]


@contextmanager
def captured_stderr() -> Iterator[list[str]]:
    """Capture what C/C++ code writes to file descriptor 2 (urdfdom's diagnostics).

    Yields a list that holds the captured text once the block ends; fd 2 is
    restored in any case. fd 2 is process-wide: other threads' stderr output
    during the block is captured too.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    out: list[str] = []
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace"))


def _diagnostics(text: str) -> str:
    lines = [" ".join(line.split()) for line in text.splitlines() if line.strip()]
    lines = [line for line in lines if not line.startswith("at line ")]  # urdfdom's source locations
    return "; ".join(lines)


def build_model(path: str | Path, package_dirs: Sequence[str] | None = None,
                xacro_args: Mapping[str, str] | None = None, xacro: bool | None = None) -> tuple[pin.Model, list[str]]:
    """Pinocchio's model of a URDF with continuous joints as unlimited revolute ones.

    A xacro file is expanded first (:func:`pinvsc.model.urdf.urdf_bytes`, with
    ``package_dirs``, ``xacro_args`` and ``xacro``). urdfdom's diagnostics (written to stderr) are captured: a failure, or any
    ``Error:`` line even when the parser went on (it drops an ``<inertial>``
    it cannot read), is a :class:`RobotFileError` quoting them.

    Returns:
        ``(model, continuous)``: the model (nq = nv) and the names of the
        joints that were continuous.
    """
    from pinvsc.model.xacro_files import is_xacro

    failure = None
    text = urdf_bytes(Path(path), package_dirs, xacro_args, xacro).decode("utf-8") if is_xacro(path, xacro) else None
    with captured_stderr() as captured:
        try:
            full = pin.buildModelFromUrdf(str(path)) if text is None else pin.buildModelFromXML(text)
        except Exception as exc:  # urdfdom/Boost errors; the culprit is in the captured text
            failure = str(exc)
    said = _diagnostics(captured[0])
    if failure is not None or "Error:" in said:
        detail = "; ".join(t for t in (said, failure) if t)
        raise RobotFileError(f"URDF file {str(path)!r} could not be loaded: {detail}")
    continuous = [full.names[j] for j in range(1, full.njoints) if _bounded_twin(full.joints[j]) is not None]
    if not continuous:
        return full, []
    return _unbound(full), continuous


def _bounded_twin(jm):
    kind = jm.shortname()
    if kind in _UNBOUNDED:
        return _UNBOUNDED[kind]()
    if kind == "JointModelRevoluteUnboundedUnaligned":
        # the Python binding of this joint does not expose its axis: read it off the motion subspace
        data = jm.createData()
        jm.calc(data, np.array([1.0, 0.0]))  # (cos, sin) of angle 0
        return pin.JointModelRevoluteUnaligned(np.asarray(data.S, dtype=float).reshape(6)[3:].copy())
    return None


def _unbound(full: pin.Model) -> pin.Model:
    """A copy of ``full`` with each unbounded revolute joint replaced by its nq = 1 twin."""
    model = pin.Model()
    model.name = full.name
    model.gravity = full.gravity
    for j in range(1, full.njoints):
        jm = full.joints[j]
        twin = _bounded_twin(jm)
        iq, iv = jm.idx_q, jm.idx_v
        if twin is None:
            lo = full.lowerPositionLimit[iq:iq + jm.nq]
            hi = full.upperPositionLimit[iq:iq + jm.nq]
        else:
            jm, lo, hi = twin, np.array([-np.inf]), np.array([np.inf])
        new = model.addJoint(full.parents[j], jm, full.jointPlacements[j], full.names[j],
                             full.effortLimit[iv:iv + jm.nv], full.velocityLimit[iv:iv + jm.nv], lo, hi)
        model.appendBodyToJoint(new, full.inertias[j], pin.SE3.Identity())
    for f in list(full.frames)[1:]:  # frame 0 is "universe", already in the new model
        model.addFrame(pin.Frame(f.name, f.parentJoint, f.parentFrame, f.placement, f.type, f.inertia),
                       False)
    return model


def robot_parts(path: str | Path, tool_frame: str = "tool", drives: DriveSpec = None,
                locked_joints: Sequence[str] | Mapping[str, float] | None = None,
                friction: Friction | Mapping[str, Friction] | None = None,
                package_dirs: Sequence[str] | None = None, sim_settings: SimSettings | None = None,
                drive_label: str = "given", xacro_args: Mapping[str, str] | None = None,
                xacro: bool | None = None) -> dict:
    """What :class:`~pinvsc.Robot` is built of, read and checked from a URDF file: its constructor's arguments.

    Args are those of :meth:`~pinvsc.Robot.from_urdf`; ``drive_label`` names the source of ``drives`` in
    ``Robot.drive_sources`` (``"scenario"`` for a scenario's ``[drives]``);
    ``xacro_args`` are the ``name:=value`` arguments of a
    xacro file (:mod:`pinvsc.model.xacro_files`), ``xacro`` whether the file
    is one (None: when its name ends in ``.xacro``).
    """
    from pinvsc.model.xacro_files import is_xacro, xacro_arguments

    path = Path(path)
    dirs = [str(d) for d in (package_dirs or [])]
    xargs = xacro_arguments(xacro_args)
    if xacro is not None and not isinstance(xacro, bool):
        raise RobotFileError(f"xacro must be True, False or None, got {xacro!r}", file=str(path))
    root = read_xml(path, dirs, xargs, xacro)
    check_urdf(root)  # numbers, inertials, transmissions (pinvsc.model.validation)
    urdf_joints = read_joints(root)
    file_fields, transmissions, notes = read_drive_data(root)
    file_settings = read_controller(root)
    if sim_settings is not None and not isinstance(sim_settings, SimSettings):
        raise RobotFileError(f"sim_settings must be a pinvsc.SimSettings, got {type(sim_settings).__name__}")
    settings = sim_settings or file_settings or SimSettings()
    # urdfdom rejects a revolute/prismatic joint without <limit> with a
    # generic "not a valid URDF model" (the joint name only goes to
    # stderr), so check here first to name the joint.
    for uj in urdf_joints.values():
        if uj.type in ("revolute", "prismatic") and not uj.has_limit:
            _no_limit(uj.name)
    check_meshes(root, path, dirs)
    full, continuous = build_model(path, dirs, xargs, xacro)
    locked = locked_positions(full, locked_joints)
    check_mimic(root, locked)
    model = reduced_model(full, locked)
    joint_names = list(model.names)[1:]
    _check_driven_joints(model, joint_names, urdf_joints)
    _check_limits(model, joint_names, set(continuous))
    fields = drive_fields(joint_names, file_fields, drives, list(full.names)[1:], model, drive_label)
    motors, sources = drive_motors(joint_names, fields, transmissions, given_motors(drives, joint_names))
    frictions = resolve_friction(joint_names, urdf_joints, friction)
    model.armature = np.array([m.armature for m in motors])
    # Pinocchio's own damping/friction fields are informative only here:
    # pinvsc applies friction itself (arm.friction), so zero them to make
    # clear no Pinocchio algorithm adds them a second time.
    model.damping = np.zeros(model.nv)
    model.friction = np.zeros(model.nv)

    if not model.existFrame(tool_frame):
        raise FrameNotFound(tool_frame, [f.name for f in model.frames])
    return dict(model=model, joint_names=joint_names, drives=motors, frictions=frictions, tool_frame=tool_frame,
                urdf_path=path, package_dirs=dirs, locked_joints=locked, sim_settings=settings,
                drive_sources=sources, drive_notes=notes, xacro_args=xargs, xacro=is_xacro(path, xacro))


def _no_limit(name: str) -> None:
    raise JointLimitError(f"joint {name!r} has no <limit> element; pinvsc needs "
                          "position, velocity and effort limits for every driven joint")


def reduced_model(full: pin.Model, locked: dict[str, float]) -> pin.Model:
    """``full`` with the ``locked`` joints removed (Pinocchio's reduced model).

    ``pin.buildReducedModel`` looks a locked joint's frame up by its name
    alone, which fails ("Several frames match the filter") where a link
    has the joint's name (the SO-100's ``gripper``): such links' frames are
    renamed in a copy for the reduction and get their names back after.
    """
    if not locked:
        return full
    model = pin.Model(full)
    joint_names = set(list(full.names)[1:])
    clash = [i for i, f in enumerate(model.frames)
             if i > 0 and f.type != pin.FrameType.JOINT and f.name in joint_names]
    for i in clash:
        model.frames[i].name = model.frames[i].name + _CLASH_TAG
    q_lock = pin.neutral(model)
    for name, value in locked.items():
        q_lock[model.joints[model.getJointId(name)].idx_q] = value
    reduced = pin.buildReducedModel(model, [model.getJointId(n) for n in locked], q_lock)
    for i, f in enumerate(reduced.frames):
        if f.name.endswith(_CLASH_TAG):
            reduced.frames[i].name = f.name[:-len(_CLASH_TAG)]
    return reduced


_CLASH_TAG = "\x00pinvsc-renamed"  # a suffix no URDF name has


def tool_chain(model: pin.Model, tool_frame: str) -> list[str]:
    """The joints on the chain from the base to ``tool_frame`` (its ancestors), base first."""
    chain, j = [], model.frames[tool_frame_id(model, tool_frame)].parentJoint
    while j > 0:
        chain.append(model.names[j])
        j = model.parents[j]
    return chain[::-1]


def off_chain_joints(model: pin.Model, tool_frame: str) -> list[str]:
    """The moving joints that cannot move ``tool_frame``: not its ancestors (fingers, joints past the tool)."""
    chain = set(tool_chain(model, tool_frame))
    return [model.names[j] for j in range(1, model.njoints) if model.names[j] not in chain]


def _check_driven_joints(model: pin.Model, joint_names: list[str], urdf_joints: dict[str, UrdfJoint]) -> None:
    for jid, name in enumerate(joint_names, start=1):
        if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
            raise RobotFileError(f"joint {name!r} has nq={model.joints[jid].nq}, nv={model.joints[jid].nv}; "
                                 "pinvsc drives one-degree-of-freedom joints (revolute, prismatic). "
                                 "Lock it with locked_joints=[...] if it need not be driven.")
        uj = urdf_joints.get(name)
        if uj is not None and not uj.has_limit:
            _no_limit(name)


def locked_positions(model: pin.Model, locked) -> dict[str, float]:
    if not locked:
        return {}
    names = list(model.names)[1:]
    items = locked.items() if isinstance(locked, Mapping) else [(n, None) for n in locked]
    out = {}
    for name, value in items:
        if name not in names:
            raise JointNotFound(name, names, what="locked joint")
        if value is None:
            i = model.joints[model.getJointId(name)].idx_q
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            value = 0.0 if lo <= 0.0 <= hi else 0.5 * (lo + hi)
        out[name] = checks.real(f"locked_joints[{name!r}]", value, unit="rad or m")
    if names and set(out) >= set(names):
        raise ParameterError(f"locked_joints locks every joint of the arm ({', '.join(names)}): nothing is left "
                             "to drive; lock fewer joints")
    return out


def _check_limits(model: pin.Model, joint_names: list[str], continuous: set[str]) -> None:
    for i, name in enumerate(joint_names):
        lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        vel, eff = model.velocityLimit[i], model.effortLimit[i]
        if name not in continuous and not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise JointLimitError(f"joint {name!r}: position limits [{lo}, {hi}] are not a finite interval")
        if not (np.isfinite(vel) and vel >= MIN_VELOCITY):
            raise JointLimitError(f"joint {name!r}: <limit velocity={vel:g}> must be >= {MIN_VELOCITY:g} "
                                  "(rad/s or m/s) for a driven joint (docs/urdf-drive-format.md)")
        if not (np.isfinite(eff) and eff >= MIN_EFFORT):
            raise JointLimitError(f"joint {name!r}: <limit effort={eff:g}> must be >= {MIN_EFFORT:g} "
                                  "(N m or N) for a driven joint (docs/urdf-drive-format.md)")


def tool_frame_id(model: pin.Model, name: str) -> int:
    """Index of the frame ``name``; where a link and a joint share it, the link's (BODY) frame."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        raise FrameNotFound(name, [f.name for f in model.frames])
    bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or ids)[0]
