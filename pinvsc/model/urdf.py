"""Reading (and writing) drive data kept in a URDF.

Neither Pinocchio nor yourdfpy reads ``<transmission>`` (yourdfpy 0.0.60
skips it entirely), so pinvsc parses it here with the standard library.
:mod:`pinvsc.model.loading` (behind :meth:`pinvsc.Robot.from_urdf`) joins that data
with Pinocchio's model of the same file.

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

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from pinvsc.model.drives import DCMotor, Friction
from pinvsc.sim.settings import SimSettings
from pinvsc.errors import DriveError, ParameterError, RobotFileError

DRAKE_NS = "http://drake.mit.edu"
PINVSC_NS = "https://github.com/pinvsc/pinvsc/xmlns/drive/1"

XACRO_TAGS = ("{http://www.ros.org/wiki/xacro}", "{http://ros.org/wiki/xacro}", "{http://wiki.ros.org/xacro}")
NOT_READ_AS_XACRO = ("only files named .xacro (or .urdf.xacro) are expanded, a xacro file being code "
                     "(docs/bring-your-own-arm.md, 'A xacro file is code'): rename it, or ask for it "
                     "(Python: xacro=True; scenario: [arm] xacro = true; CLI: init --xacro, expand --xacro)")
# a root that declares the xacro namespace and a ${...} or $(arg ...) in an attribute or a text (not a
# comment: xacro's output keeps both the declaration and the comments): an unexpanded xacro file
_XACRO_ROOT = re.compile(rb"<robot\b[^>]*xmlns:xacro\s*=", re.S)
_XACRO_USE = re.compile(r"\$\{[^}]*\}|\$\(\s*(?:arg|find|eval|env|optenv|dirname)\b")
MOTOR_ATTRIBUTES = ("resistance", "inductance", "torque_constant", "back_emf_constant", "voltage_limit")


@dataclass(frozen=True)
class UrdfJoint:
    """What pinvsc reads of one URDF ``<joint>`` element."""

    name: str
    type: str
    friction: Friction
    has_limit: bool


# URDF files are UTF-8: the encoding urdfdom's TinyXML reads (ASCII is a subset).
XML_ENCODINGS = ("utf-8", "utf8", "us-ascii", "ascii")
_DECLARED = re.compile(rb"""^<\?xml[^>]*?\bencoding\s*=\s*["']([^"']*)["']""")
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def _checked_text(path: Path) -> bytes:
    """The file's bytes, refused unless they are UTF-8 (declared, or without a declaration)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RobotFileError(f"URDF file {str(path)!r} cannot be read: {exc}", file=str(path)) from exc
    if data.startswith((b"\xff\xfe", b"\xfe\xff")) or (len(data) > 1 and 0 in data[:2]):
        raise RobotFileError(f"URDF file {str(path)!r} is UTF-16 or UTF-32 encoded; URDF files must be "
                             f"UTF-8 (valid XML declarations: encoding={', '.join(XML_ENCODINGS)})",
                             file=str(path))
    declared = _DECLARED.match(data.removeprefix(b"\xef\xbb\xbf"))
    if declared is not None and declared.group(1).decode("ascii", "replace").lower() not in XML_ENCODINGS:
        raise RobotFileError(f"URDF file {str(path)!r}: XML declaration encoding="
                             f"{declared.group(1).decode('ascii', 'replace')!r} is not supported; URDF files "
                             f"must be UTF-8 (valid: {', '.join(XML_ENCODINGS)}, or no encoding attribute)",
                             file=str(path))
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise RobotFileError(f"URDF file {str(path)!r} is not valid UTF-8: byte {data[exc.start]:#04x} "
                             f"at line {line}; URDF files must be UTF-8", file=str(path)) from exc
    return data


def urdf_bytes(path: Path, package_dirs=None, xacro_args=None, xacro: bool | None = None) -> bytes:
    """The URDF text of ``path``: the file's bytes, or a xacro file's expansion (:mod:`pinvsc.model.xacro_files`).

    ``xacro``: expand the file (True), read it as it is (False), or expand it
    when its name ends in ``.xacro`` (None).
    """
    from pinvsc.model.xacro_files import expand, is_xacro

    path = Path(path)
    if not path.is_file():
        raise RobotFileError(f"URDF file {str(path)!r} does not exist or is not a file", file=str(path))
    if is_xacro(path, xacro):
        return expand(path, package_dirs, xacro_args)
    return _checked_text(path)


def read_xml(path: Path, package_dirs=None, xacro_args=None, xacro: bool | None = None) -> ET.Element:
    """Parse a URDF file, raising :class:`RobotFileError` with the reason.

    The file must be UTF-8 (an XML declaration may say ``utf-8`` or
    ``us-ascii``); any other declared or detected encoding is refused. A
    xacro file (``xacro``, see :func:`urdf_bytes`) is expanded first, with
    ``package_dirs`` and ``xacro_args`` (both None: the options it was last
    expanded with, see :func:`pinvsc.model.xacro_files.expand`).
    """
    from pinvsc.model.xacro_files import is_xacro

    path = Path(path)
    data = urdf_bytes(path, package_dirs, xacro_args, xacro)
    try:
        root = ET.fromstring(data)
    except (ET.ParseError, ValueError, LookupError) as exc:
        hint = f"; it looks like xacro (<xacro:...>): {NOT_READ_AS_XACRO}" if b"<xacro:" in data else ""
        raise RobotFileError(f"URDF file {str(path)!r} is not well-formed XML: {exc}{hint}",
                             file=str(path)) from exc
    if root.tag != "robot":
        raise RobotFileError(f"URDF file {str(path)!r}: root element is <{root.tag}>, expected <robot>",
                             file=str(path))
    if any(t.tag.startswith(XACRO_TAGS) for t in root.iter() if isinstance(t.tag, str)) or (
            not is_xacro(path, xacro) and _XACRO_ROOT.search(data) and any(
                _XACRO_USE.search(text) for t in root.iter() for text in (t.text or "", *t.attrib.values()))):
        raise RobotFileError(f"URDF file {str(path)!r} has xacro elements (<xacro:...>) or substitutions "
                             f"(${{...}}, $(arg ...)) but is not read as xacro: {NOT_READ_AS_XACRO}",
                             file=str(path))
    return root


def _float_attr(element: ET.Element, attr: str, where: str, default: float | None = None) -> float:
    raw = element.get(attr)
    if raw is None:
        if default is not None:
            return default
        raise DriveError(f"{where}: attribute {attr!r} is missing")
    if not _NUMBER.fullmatch(raw.strip()):
        raise DriveError(f"{where}: attribute {attr}={raw!r} is not a finite decimal number")
    return float(raw)


FRICTION_ATTRIBUTES = ("static", "stribeck_velocity", "regularization_velocity")


def _one(parent: ET.Element, tag: str, where: str) -> ET.Element | None:
    """The one ``tag`` child of ``parent`` (None: none), :class:`DriveError` when there are more."""
    found = parent.findall(tag)
    if len(found) > 1:
        short = tag.replace(f"{{{PINVSC_NS}}}", "pinvsc:").replace(f"{{{DRAKE_NS}}}", "drake:")
        raise DriveError(f"{where} has {len(found)} <{short}> elements; give one")
    return found[0] if found else None


def _known(element: ET.Element, valid: tuple[str, ...], where: str) -> None:
    unknown = sorted(set(element.attrib) - set(valid))
    if unknown:
        raise DriveError(f"{where}: unknown attributes {unknown}; valid: {', '.join(valid)}")


def _friction_extra(joint: ET.Element, name: str) -> dict[str, float]:
    """The fields a joint's ``<pinvsc:friction>`` gives, each checked by the Friction rules."""
    from pinvsc.model.drives import check_friction_field

    pf = _one(joint, f"{{{PINVSC_NS}}}friction", f"joint {name!r}")
    if pf is None:
        return {}
    where = f"joint {name!r} <pinvsc:friction>"
    _known(pf, FRICTION_ATTRIBUTES, where)
    extra = {}
    for key in FRICTION_ATTRIBUTES:
        if pf.get(key) is not None:
            try:
                extra[key] = check_friction_field(key, _float_attr(pf, key, where))
            except DriveError as exc:
                raise DriveError(f"{where} {key}: {exc}") from exc
    return extra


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
        extra = _friction_extra(j, name)
        try:
            friction = Friction(viscous=viscous, coulomb=coulomb, **extra)
        except DriveError as exc:
            raise DriveError(f"joint {name!r} <dynamics>/<pinvsc:friction>: {exc}") from exc
        joints[name] = UrdfJoint(name, j.get("type", ""), friction, j.find("limit") is not None)
    return joints


# Where each pinvsc: element may stand (its parent's tag); anywhere else it would be ignored, so it is an error.
PINVSC_PLACES = {"motor": "actuator", "friction": "joint", "controller": "robot"}


def check_pinvsc_elements(root: ET.Element) -> None:
    """Every ``pinvsc:`` element is one pinvsc reads, in the place it reads it from, else :class:`DriveError`."""
    parents = {child: parent for parent in root.iter() for child in parent}
    for el in root.iter():
        if not isinstance(el.tag, str) or not el.tag.startswith(f"{{{PINVSC_NS}}}"):
            continue
        tag = el.tag[len(PINVSC_NS) + 2:]
        parent = parents.get(el)
        where = f"<pinvsc:{tag}> in <{parent.tag if parent is not None else 'document'}>"
        if tag not in PINVSC_PLACES:
            raise DriveError(f"{where}: unknown pinvsc element; valid: "
                             + ", ".join(f"<pinvsc:{t}> in <{p}>" for t, p in PINVSC_PLACES.items()))
        if parent is None or parent.tag != PINVSC_PLACES[tag]:
            raise DriveError(f"{where}: <pinvsc:{tag}> belongs in a <{PINVSC_PLACES[tag]}> element "
                             "(docs/urdf-drive-format.md); here it would be ignored")


DRIVE_TAGS = (f"{{{DRAKE_NS}}}gear_ratio", f"{{{DRAKE_NS}}}rotor_inertia", f"{{{PINVSC_NS}}}motor")


def is_drive_transmission(t: ET.Element) -> bool:
    """Whether a ``<transmission>`` carries any pinvsc drive element (in any of its actuators)."""
    return any(a.find(tag) is not None for a in t.findall("actuator") for tag in DRIVE_TAGS)


SOURCE_DRAKE = "drake"  # <drake:gear_ratio>, <drake:rotor_inertia>
SOURCE_MOTOR = "pinvsc:motor"  # the electrical constants


def _actuator_fields(actuator: ET.Element, where: str) -> dict[str, tuple[float, str]]:
    """``field -> (value, source)`` of whatever drive elements one ``<actuator>`` carries."""
    from pinvsc.model.drives import check_drive_field, check_emf

    out = {}
    for tag, field in (("gear_ratio", "gear_ratio"), ("rotor_inertia", "rotor_inertia")):
        el = _one(actuator, f"{{{DRAKE_NS}}}{tag}", f"{where} <actuator>")
        if el is not None:
            _known(el, ("value",), f"{where} <drake:{tag}>")
            out[field] = (_float_attr(el, "value", f"{where} <drake:{tag}>"), SOURCE_DRAKE)
    motor = _one(actuator, f"{{{PINVSC_NS}}}motor", f"{where} <actuator>")
    if motor is not None:
        _known(motor, MOTOR_ATTRIBUTES, f"{where} <pinvsc:motor>")
        for attr in MOTOR_ATTRIBUTES:
            if motor.get(attr) is not None:
                out[attr] = (_float_attr(motor, attr, f"{where} <pinvsc:motor>"), SOURCE_MOTOR)
    try:
        for field, (value, _) in out.items():
            check_drive_field(field, value)
        if "gear_ratio" in out and "rotor_inertia" in out:
            DCMotor.check_armature(out["gear_ratio"][0], out["rotor_inertia"][0])
        if "torque_constant" in out and "back_emf_constant" in out:
            check_emf(out["torque_constant"][0], out["back_emf_constant"][0])
    except DriveError as exc:
        raise DriveError(f"{where}: {exc}") from exc
    return out


def _ros_note(ignored: list[ET.Element]) -> list[str]:
    """One line on the ``<transmission>`` elements without drive data (ROS ones), or none."""
    if not ignored:
        return []
    names = ", ".join(f"{t.get('name', '?')!r}" for t in ignored)
    return [f"note: {len(ignored)} <transmission> without drake:/pinvsc: drive data ignored (ROS "
            f"transmissions: {names}); their <mechanicalReduction> is not used as a gear ratio"]


def read_drive_data(root: ET.Element) -> tuple[dict[str, dict[str, tuple[float, str]]], dict[str, str], list[str]]:
    """Drive data of every ``<transmission>``, field by field.

    Returns:
        ``(fields, transmissions, notes)``: ``joint -> {field: (value, source)}``
        with source ``"drake"`` (gear ratio, rotor inertia) or
        ``"pinvsc:motor"`` (the electrical constants), for whatever fields
        the file gives (any subset; the rest may come from ``drives="auto"``
        or a scenario's ``[drives]``); ``joint -> transmission name``; and
        one note line (or none) on the transmissions without drive
        elements (ROS ``ros_control`` ones), which are ignored.
    """
    fields, names, ignored = {}, {}, []
    for t in root.findall("transmission"):
        joint, actuator = t.find("joint"), t.find("actuator")
        if not is_drive_transmission(t):
            ignored.append(t)
            continue
        if joint is None or actuator is None:
            continue
        tname = t.get("name", "?")
        where = f"transmission {tname!r} (joint {joint.get('name')!r})"
        fields[joint.get("name")] = _actuator_fields(actuator, where)
        names[joint.get("name")] = tname
    return fields, names, _ros_note(ignored)


def read_drives(root: ET.Element) -> dict[str, DCMotor]:
    """The complete drives found in ``<transmission>`` elements, keyed by joint name.

    A joint whose transmission gives only some drive fields (Drake's gear
    ratio and rotor inertia without ``pinvsc:motor``, say) is left out here;
    :func:`pinvsc.model.robot.load_robot` fills its other fields from
    ``drives="auto"`` or a scenario's ``[drives]`` (:func:`read_drive_data`).
    """
    fields, _, _ = read_drive_data(root)
    return {j: DCMotor(**{k: v for k, (v, _) in f.items()}) for j, f in fields.items()
            if set(f) == set(DRIVE_FIELD_NAMES)}


DRIVE_FIELD_NAMES = ("gear_ratio", "rotor_inertia") + MOTOR_ATTRIBUTES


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
    try:  # SimSettings checks the ranges (pinvsc.sim.settings, their single source)
        SimSettings(sample_period=period, substeps=substeps, delay=delay)
    except ParameterError as exc:
        raise RobotFileError(f"{where}: {exc}") from exc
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


def read_visual_meshes(root: ET.Element) -> list[tuple[str, str]]:
    """``(link name, mesh filename)`` of every ``<visual>`` mesh, in file order."""
    out = []
    for link in root.findall("link"):
        for mesh in link.findall("visual/geometry/mesh"):
            if mesh.get("filename"):
                out.append((link.get("name", "?"), mesh.get("filename")))
    return out
