"""Reading (and writing) drive data kept in a URDF, and loading a Robot from it.

Neither Pinocchio nor yourdfpy reads ``<transmission>`` (yourdfpy 0.0.60
skips it entirely), so pinvsc parses it here with the standard library.
:func:`load_robot` (behind :meth:`pinvsc.Robot.from_urdf`) joins that data with
Pinocchio's model of the same file. Imports go one way, robot -> urdf: this
module imports :class:`~pinvsc.robot.Robot` only inside :func:`load_robot`.

Format (see docs/urdf-drive-format.md)::

    <robot xmlns:drake="http://drake.mit.edu"
           xmlns:pinvsc="https://github.com/pinvsc/pinvsc/xmlns/drive/1">
      <joint name="joint1" type="revolute">
        ...
        <dynamics damping="0.05" friction="0.2"/>           <!-- b_v, F_c -->
        <pinvsc:friction static="0.3" stribeck_velocity="0.05"/>
      </joint>
      <transmission name="t1">
        <joint name="joint1"/>
        <actuator name="motor1">
          <drake:gear_ratio value="300"/>                   <!-- N -->
          <drake:rotor_inertia value="3e-6"/>               <!-- J_m -->
          <pinvsc:motor resistance=".." inductance=".." torque_constant=".."
                        back_emf_constant=".." voltage_limit=".."/>
        </actuator>
      </transmission>
    </robot>
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .drives import DCMotor, Friction
from .settings import SimSettings
from .errors import DriveError, FrameNotFound, JointLimitError, JointNotFound, RobotFileError

if TYPE_CHECKING:
    from .robot import Robot

DRAKE_NS = "http://drake.mit.edu"
PINVSC_NS = "https://github.com/pinvsc/pinvsc/xmlns/drive/1"

MOTOR_ATTRIBUTES = ("resistance", "inductance", "torque_constant", "back_emf_constant", "voltage_limit")


@dataclass(frozen=True)
class UrdfJoint:
    """What pinvsc reads of one URDF ``<joint>`` element."""

    name: str
    type: str
    friction: Friction
    has_limit: bool


def read_xml(path: Path) -> ET.Element:
    """Parse a URDF file, raising :class:`RobotFileError` with the reason."""
    path = Path(path)
    if not path.is_file():
        raise RobotFileError(f"URDF file {str(path)!r} does not exist or is not a file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotFileError(f"URDF file {str(path)!r} is not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise RobotFileError(f"URDF file {str(path)!r}: root element is <{root.tag}>, expected <robot>")
    return root


def _float_attr(element: ET.Element, attr: str, where: str, default: float | None = None) -> float:
    raw = element.get(attr)
    if raw is None:
        if default is not None:
            return default
        raise DriveError(f"{where}: attribute {attr!r} is missing")
    try:
        return float(raw)
    except ValueError:
        raise DriveError(f"{where}: attribute {attr}={raw!r} is not a number") from None


def read_joints(root: ET.Element) -> dict[str, UrdfJoint]:
    """Joint types, friction data and whether a ``<limit>`` exists."""
    joints = {}
    for j in root.findall("joint"):
        name = j.get("name", "")
        dyn = j.find("dynamics")
        viscous = coulomb = 0.0
        if dyn is not None:
            viscous = _float_attr(dyn, "damping", f"joint {name!r} <dynamics>", 0.0)
            coulomb = _float_attr(dyn, "friction", f"joint {name!r} <dynamics>", 0.0)
        extra = {}
        pf = j.find(f"{{{PINVSC_NS}}}friction")
        if pf is not None:
            where = f"joint {name!r} <pinvsc:friction>"
            for key in ("static", "stribeck_velocity", "regularization_velocity"):
                if pf.get(key) is not None:
                    extra[key] = _float_attr(pf, key, where)
        try:
            friction = Friction(viscous=viscous, coulomb=coulomb, **extra)
        except DriveError as exc:
            raise DriveError(f"joint {name!r}: {exc}") from None
        joints[name] = UrdfJoint(name, j.get("type", ""), friction, j.find("limit") is not None)
    return joints


def read_drives(root: ET.Element) -> dict[str, DCMotor]:
    """Drives found in ``<transmission>`` elements, keyed by joint name.

    A transmission without Drake's gear ratio/rotor inertia and pinvsc's
    motor element is not a drive pinvsc can use and is skipped; one that has
    some but not all of them is an error naming it.
    """
    drives = {}
    for t in root.findall("transmission"):
        tname = t.get("name", "?")
        joint = t.find("joint")
        actuator = t.find("actuator")
        if joint is None or actuator is None:
            continue
        gear = actuator.find(f"{{{DRAKE_NS}}}gear_ratio")
        rotor = actuator.find(f"{{{DRAKE_NS}}}rotor_inertia")
        motor = actuator.find(f"{{{PINVSC_NS}}}motor")
        present = [e is not None for e in (gear, rotor, motor)]
        if not any(present):
            continue
        where = f"transmission {tname!r} (joint {joint.get('name')!r})"
        if not all(present):
            names = ("drake:gear_ratio", "drake:rotor_inertia", "pinvsc:motor")
            missing = [n for n, p in zip(names, present) if not p]
            raise DriveError(f"{where}: incomplete drive data, missing {', '.join(missing)}")
        values = {"gear_ratio": _float_attr(gear, "value", f"{where} <drake:gear_ratio>"),
                  "rotor_inertia": _float_attr(rotor, "value", f"{where} <drake:rotor_inertia>")}
        for attr in MOTOR_ATTRIBUTES:
            values[attr] = _float_attr(motor, attr, f"{where} <pinvsc:motor>")
        try:
            drives[joint.get("name")] = DCMotor(**values)
        except DriveError as exc:
            raise DriveError(f"{where}: {exc}") from None
    return drives


CONTROLLER_ATTRIBUTES = ("sample_period", "delay", "substeps")


def read_controller(root: ET.Element) -> SimSettings | None:
    """The arm's digital controller, ``<pinvsc:controller sample_period=".." delay=".." substeps=".."/>``.

    ``sample_period`` [s] is required; ``delay`` [samples] defaults to 0 and
    ``substeps`` (plant steps per sample) to 1. None when the file has no
    such element (the arm then uses :class:`SimSettings`' defaults).
    """
    found = root.findall(f"{{{PINVSC_NS}}}controller")
    if not found:
        return None
    if len(found) > 1:
        raise RobotFileError(f"the URDF has {len(found)} <pinvsc:controller> elements; give one")
    el = found[0]
    where = "<pinvsc:controller>"
    unknown = set(el.attrib) - set(CONTROLLER_ATTRIBUTES)
    if unknown:
        raise RobotFileError(f"{where}: unknown attributes {sorted(unknown)}; valid: "
                             f"{', '.join(CONTROLLER_ATTRIBUTES)}")
    period = _float_attr(el, "sample_period", where)
    delay = _float_attr(el, "delay", where, 0.0)
    substeps = _float_attr(el, "substeps", where, 1.0)
    if not (period > 0 and period < 1.0):
        raise RobotFileError(f"{where}: sample_period={period!r} must be in (0, 1) s")
    for name, value, lo in (("delay", delay, 0), ("substeps", substeps, 1)):
        if value != int(value) or value < lo or value > 1000:
            raise RobotFileError(f"{where}: {name}={value!r} must be a whole number in [{lo}, 1000]")
    return SimSettings(sample_period=period, substeps=int(substeps), delay=int(delay))


def drive_elements(joint_name: str, drive: DCMotor, index: int = 1) -> str:
    """The ``<transmission>`` XML text for one drive (for writing URDFs)."""
    attrs = " ".join(f'{a}="{getattr(drive, a)!r}"' for a in MOTOR_ATTRIBUTES)
    return (
        f'  <transmission name="transmission_{joint_name}">\n'
        "    <type>transmission_interface/SimpleTransmission</type>\n"
        f'    <joint name="{joint_name}"><hardwareInterface>EffortJointInterface'
        "</hardwareInterface></joint>\n"
        f'    <actuator name="motor_{joint_name}">\n'
        f'      <drake:gear_ratio value="{drive.gear_ratio!r}"/>\n'
        f'      <drake:rotor_inertia value="{drive.rotor_inertia!r}"/>\n'
        f"      <pinvsc:motor {attrs}/>\n"
        "    </actuator>\n"
        "  </transmission>\n"
    )


def add_drives_to_urdf(urdf_text: str, drives: dict[str, DCMotor]) -> str:
    """Return URDF text with a transmission for each drive, namespaces declared.

    Used to give a public URDF (one without drive data) the drives of an
    explicit spec, so that the file alone describes the electrically driven
    arm. Round trip: ``read_drives(parse(add_drives_to_urdf(t, d))) == d``.
    """
    head, sep, tail = urdf_text.rpartition("</robot>")
    if not sep:
        raise RobotFileError("URDF text has no closing </robot> element")
    body = "".join(drive_elements(j, d) for j, d in drives.items())
    text = head + body + sep + tail
    start = text.find("<robot")
    end = text.find(">", start)
    tag = text[start:end]
    extra = ""
    if "xmlns:drake" not in tag:
        extra += f' xmlns:drake="{DRAKE_NS}"'
    if "xmlns:pinvsc" not in tag:
        extra += f' xmlns:pinvsc="{PINVSC_NS}"'
    return text[:end] + extra + text[end:]


# ------------------------------------------------------------------ loading
def paper_arm_urdf() -> Path:
    """Path of the bundled paper-arm URDF (``urdf/paper_arm.urdf`` in the source tree)."""
    return Path(str(resources.files("pinvsc").joinpath("urdf", "paper_arm.urdf")))

DriveSpec = DCMotor | Mapping[str, "DCMotor | Mapping[str, float]"] | None


def load_robot(path: str | Path, tool_frame: str = "tool", drives: DriveSpec = None,
               locked_joints: Sequence[str] | Mapping[str, float] | None = None,
               friction: Friction | Mapping[str, Friction] | None = None,
               package_dirs: Sequence[str] | None = None, sim_settings: SimSettings | None = None,
               robot_cls: type | None = None) -> Robot:
    """Load an arm from a URDF file: the body of :meth:`pinvsc.Robot.from_urdf`.

    Args are those of :meth:`~pinvsc.Robot.from_urdf`; ``robot_cls`` is the
    class to build (default :class:`~pinvsc.Robot`, the classmethod passes its
    own ``cls``).
    """
    if robot_cls is None:
        from .robot import Robot  # here, not at the top: robot.py imports this module
        robot_cls = Robot
    path = Path(path)
    root = read_xml(path)
    urdf_joints = read_joints(root)
    file_drives = read_drives(root)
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
    try:
        full = pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # urdfdom/Boost errors carry a useful text
        raise RobotFileError(f"URDF file {str(path)!r} could not be loaded: {exc}") from None
    locked = _locked_positions(full, locked_joints)
    model = _reduced_model(full, locked)
    joint_names = list(model.names)[1:]
    _check_driven_joints(model, joint_names, urdf_joints)
    _check_limits(model, joint_names)
    motors = _resolve_drives(joint_names, file_drives, drives, list(full.names)[1:])
    frictions = _resolve_friction(joint_names, urdf_joints, friction)
    model.armature = np.array([m.armature for m in motors])
    # Pinocchio's own damping/friction fields are informative only here:
    # pinvsc applies friction itself (arm.friction), so zero them to make
    # clear no Pinocchio algorithm adds them a second time.
    model.damping = np.zeros(model.nv)
    model.friction = np.zeros(model.nv)

    if not model.existFrame(tool_frame):
        raise FrameNotFound(tool_frame, [f.name for f in model.frames])
    dirs = list(package_dirs or [])
    return robot_cls(model, joint_names, motors, frictions, tool_frame, path, dirs, locked, settings)


def _no_limit(name: str) -> None:
    raise JointLimitError(f"joint {name!r} has no <limit> element; pinvsc needs "
                          "position, velocity and effort limits for every driven joint")


def _reduced_model(full: pin.Model, locked: dict[str, float]) -> pin.Model:
    """``full`` with the ``locked`` joints removed (Pinocchio's reduced model)."""
    if not locked:
        return full
    q_lock = pin.neutral(full)
    for name, value in locked.items():
        q_lock[full.joints[full.getJointId(name)].idx_q] = value
    ids = [full.getJointId(n) for n in locked]
    return pin.buildReducedModel(full, ids, q_lock)


def _check_driven_joints(model: pin.Model, joint_names: list[str], urdf_joints: dict[str, UrdfJoint]) -> None:
    for jid, name in enumerate(joint_names, start=1):
        if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
            raise RobotFileError(f"joint {name!r} has nq={model.joints[jid].nq}, nv={model.joints[jid].nv}; "
                                 "pinvsc drives one-degree-of-freedom joints (revolute, prismatic). "
                                 "Lock it with locked_joints=[...] if it need not be driven.")
        uj = urdf_joints.get(name)
        if uj is not None and not uj.has_limit:
            _no_limit(name)


def _locked_positions(model: pin.Model, locked) -> dict[str, float]:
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
        out[name] = float(value)
    return out


def _check_limits(model: pin.Model, joint_names: list[str]) -> None:
    for i, name in enumerate(joint_names):
        lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        vel, eff = model.velocityLimit[i], model.effortLimit[i]
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise JointLimitError(f"joint {name!r}: position limits [{lo}, {hi}] are not a finite interval")
        if not (np.isfinite(vel) and vel > 0):
            raise JointLimitError(f"joint {name!r}: velocity limit {vel} must be > 0")
        if not (np.isfinite(eff) and eff > 0):
            raise JointLimitError(f"joint {name!r}: effort limit {eff} must be > 0")


def _as_motor(spec: object, where: str) -> DCMotor:
    if isinstance(spec, DCMotor):
        return spec
    if isinstance(spec, Mapping):
        return DCMotor.from_dict(dict(spec), where)
    raise DriveError(f"{where}: expected a DCMotor or a mapping of its fields, got {type(spec).__name__}")


def _resolve_drives(joint_names, file_drives, spec, all_names) -> list[DCMotor]:
    chosen: dict[str, DCMotor] = {n: d for n, d in file_drives.items() if n in joint_names}
    if isinstance(spec, DCMotor):
        chosen = {n: spec for n in joint_names}
    elif isinstance(spec, Mapping):
        if spec and set(spec) <= set(DCMotor.__dataclass_fields__):  # one field mapping for all joints
            motor = DCMotor.from_dict(dict(spec))
            chosen = {n: motor for n in joint_names}
        else:
            for name, item in spec.items():
                if name not in joint_names:
                    what = "drive spec joint" if name not in all_names else "drive spec joint (locked)"
                    raise JointNotFound(name, joint_names, what=what)
                chosen[name] = _as_motor(item, f"drive spec for joint {name!r}")
    elif spec is not None:
        raise DriveError("drives= must be None, a DCMotor or a mapping joint -> DCMotor; "
                         f"got {type(spec).__name__}")
    missing = [n for n in joint_names if n not in chosen]
    if missing:
        raise DriveError(
            f"no drive data for joints {missing}: the URDF has no <transmission> with "
            "<drake:gear_ratio>, <drake:rotor_inertia> and <pinvsc:motor> for them. Give "
            "drives=pinvsc.DCMotor(...) for all joints, or drives={'joint': DCMotor(...)} "
            "per joint, or lock the joint with locked_joints=[...]"
        )
    return [chosen[n] for n in joint_names]


def _resolve_friction(joint_names, urdf_joints, spec) -> list[Friction]:
    out = {n: (urdf_joints[n].friction if n in urdf_joints else Friction()) for n in joint_names}
    if isinstance(spec, Friction):
        out = {n: spec for n in joint_names}
    elif isinstance(spec, Mapping):
        for name, fr in spec.items():
            if name not in joint_names:
                raise JointNotFound(name, joint_names, what="friction spec joint")
            out[name] = fr
    elif spec is not None:
        raise DriveError(f"friction= must be None, a Friction or a mapping; got {type(spec).__name__}")
    return [out[n] for n in joint_names]


def _rebuild_robot(path, tool_frame, drives, locked, frictions, package_dirs, sim_settings=None) -> Robot:
    # Target of Robot.__reduce__: a pickled Robot is this recipe, rebuilt here.
    return load_robot(path, tool_frame=tool_frame, drives=drives, locked_joints=locked or None,
                      friction=frictions, package_dirs=package_dirs, sim_settings=sim_settings)


def load_paper_arm(**kwargs) -> Robot:
    """The paper's three-axis planar arm, from the bundled ``paper_arm.urdf``."""
    return load_robot(paper_arm_urdf(), tool_frame="tool", **kwargs)
