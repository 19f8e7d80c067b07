"""Checks of a URDF's numbers and structure before Pinocchio's parser sees it.

urdfdom (behind ``pin.buildModelFromUrdf``) drops an ``<inertial>`` it cannot
parse (``nan``, ``inf``, text, empty) with only a line on stderr, accepts a
negative mass or an impossible inertia, and ignores ``<transmission>`` and
``<mimic>`` as far as pinvsc is concerned. :func:`check_urdf` refuses all of
these with an error naming the link or joint, the element and attribute and
the valid range; :func:`check_mimic` refuses mimic joints that would be
driven. The limits are documented in docs/urdf-drive-format.md ("What pinvsc
refuses").
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable

import numpy as np

from pinvsc.errors import JointLimitError, ModelError
from pinvsc.model.drives import FRICTION_RULES

# A decimal number as urdfdom reads it: no nan/inf, no text, no "1_000".
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")

MAX_LENGTH = 1e3  # |x| of any origin, geometry size, axis component [m]
MAX_ANGLE = 1e2  # |rpy| [rad]
MAX_MASS = 1e6  # [kg]
MAX_INERTIA = 1e6  # [kg m^2]
MAX_POSITION = 1e4  # |lower|, |upper| of a joint [rad or m]
MAX_RATE = 1e6  # velocity, effort, damping, friction, calibration, safety gains
MIN_AXIS = 1e-6  # the largest |component| of a joint axis
# A driven joint's effort [N m or N] and velocity [rad/s or m/s] limits: above these floors, 100x below the
# smallest in example-robot-data's 70 robots (effort 0.1 N m, velocity 0.01 rad/s); under them a limit is a
# placeholder or a slip of units, and every run would break it.
MIN_EFFORT = 1e-3
MIN_VELOCITY = 1e-4
# Inertia values are compared with this absolute tolerance besides the relative one (1e-9 of the largest):
# 1e-12 kg m^2 is a milligram at a millimetre (a gram-sized part has 1e-8 or more), nothing in an arm; it
# lets an inertia of round-off size count as zero instead of "not positive semi-definite" (ixy = 1e-300 on
# a massless frame; iCub's 1.3 kg head and leg links, whose inertias are 1e-35 and 1e-18 round-off).
INERTIA_ATOL = 1e-12
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
INERTIA_ATTRIBUTES = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
DRIVEN_TYPES = ("revolute", "prismatic", "continuous")

# element tag -> {attribute: (count, lowest, highest)}; a count of 0 means "1 .. any".
_SPECS: dict[str, dict[str, tuple[int, float, float]]] = {
    "origin": {"xyz": (3, -MAX_LENGTH, MAX_LENGTH), "rpy": (3, -MAX_ANGLE, MAX_ANGLE)},
    "axis": {"xyz": (3, -MAX_LENGTH, MAX_LENGTH)},
    "mass": {"value": (1, 0.0, MAX_MASS)},
    "inertia": {a: (1, -MAX_INERTIA, MAX_INERTIA) for a in INERTIA_ATTRIBUTES},
    "limit": {"lower": (1, -MAX_POSITION, MAX_POSITION), "upper": (1, -MAX_POSITION, MAX_POSITION),
              "velocity": (1, 0.0, MAX_RATE), "effort": (1, 0.0, MAX_RATE)},
    # the bounds of pinvsc.Friction's viscous and coulomb terms, so <dynamics> and <pinvsc:friction> agree
    "dynamics": {"damping": (1, *FRICTION_RULES["viscous"][:2]), "friction": (1, *FRICTION_RULES["coulomb"][:2])},
    "calibration": {"rising": (1, -MAX_RATE, MAX_RATE), "falling": (1, -MAX_RATE, MAX_RATE)},
    "safety_controller": {a: (1, -MAX_RATE, MAX_RATE)
                          for a in ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")},
    "box": {"size": (3, 0.0, MAX_LENGTH)},
    "cylinder": {"radius": (1, 0.0, MAX_LENGTH), "length": (1, 0.0, MAX_LENGTH)},
    "sphere": {"radius": (1, 0.0, MAX_LENGTH)},
    "capsule": {"radius": (1, 0.0, MAX_LENGTH), "length": (1, 0.0, MAX_LENGTH)},
    "mesh": {"scale": (3, -MAX_LENGTH, MAX_LENGTH)},
    "color": {"rgba": (4, 0.0, 1.0)},
    "mimic": {"multiplier": (1, -MAX_RATE, MAX_RATE), "offset": (1, -MAX_RATE, MAX_RATE)},
}
_REQUIRED = {"mass": ("value",), "inertia": INERTIA_ATTRIBUTES, "limit": ("velocity", "effort")}


def parse_numbers(raw: str | None, count: int, lo: float, hi: float, where: str,
                  error: type = ModelError) -> list[float]:
    """The numbers of one attribute, each finite and in ``[lo, hi]``, else ``error`` naming ``where``."""
    parts = (raw or "").split()
    need = f"{count} number{'s' if count > 1 else ''}" if count else "numbers"
    bad = [p for p in parts if not _NUMBER.fullmatch(p)]
    if bad or not parts or (count and len(parts) != count):
        raise error(f"{where}={raw!r} is not valid: need {need}, each finite and in [{lo:g}, {hi:g}]")
    values = [float(p) for p in parts]
    out = [v for v in values if not (lo <= v <= hi)]
    if out:
        raise error(f"{where}={raw!r}: {out[0]!r} is outside the valid range [{lo:g}, {hi:g}]")
    return values


def _owner(element: ET.Element, kind: str) -> str:
    return f"{kind} {element.get('name', '?')!r}"


def _check_element(el: ET.Element, owner: str, path: str, kind: str) -> None:
    spec = _SPECS.get(el.tag)
    if spec is None:
        return
    error = JointLimitError if el.tag == "limit" else ModelError
    for attr in _REQUIRED.get(el.tag, ()):
        if attr not in el.attrib and not (el.tag == "limit" and kind == "fixed"):
            lo, hi = spec[attr][1:]
            raise error(f"{owner} {path}: attribute {attr!r} is missing; need a finite number in [{lo:g}, {hi:g}]")
    for attr, (count, lo, hi) in spec.items():
        if attr in el.attrib:
            values = parse_numbers(el.get(attr), count, lo, hi, f"{owner} {path} {attr}", error)
            if el.tag == "axis" and kind != "fixed" and max(abs(v) for v in values) < MIN_AXIS:
                raise ModelError(f"{owner} {path} xyz={el.get(attr)!r}: the axis has zero length; "
                                 f"need a direction with a component of magnitude >= {MIN_AXIS:g}")


def _walk(el: ET.Element, owner: str, path: str, kind: str) -> None:
    for child in el:
        if not isinstance(child.tag, str) or child.tag.startswith("{"):
            continue  # comments, and namespaced (drake:, pinvsc:) elements read by pinvsc.model.urdf
        sub = f"{path}<{child.tag}>"
        _check_element(child, owner, sub, kind)
        _walk(child, owner, sub, kind)


def check_numbers(root: ET.Element) -> None:
    """Every numeric attribute of links, joints and materials is finite and of sane magnitude."""
    for kind in ("link", "joint"):
        for el in root.findall(kind):
            if not (el.get("name") or "").strip():
                raise ModelError(f"a <{kind}> has name={el.get('name')!r}: every {kind} needs a non-empty name "
                                 "(its joints, transmissions and scenario keys refer to it by name)")
    for j in root.findall("joint"):
        if j.get("type") not in JOINT_TYPES:
            raise ModelError(f"joint {j.get('name', '?')!r}: type={j.get('type')!r} is not a URDF joint type; "
                             f"valid: {', '.join(JOINT_TYPES)}")
    for kind in ("link", "joint", "material"):
        for el in root.findall(kind):
            _walk(el, _owner(el, kind), "", el.get("type", "") if kind == "joint" else "")


def _inertia_matrix(inertia: ET.Element) -> np.ndarray:
    v = {a: float(inertia.get(a)) for a in INERTIA_ATTRIBUTES}
    return np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                     [v["ixz"], v["iyz"], v["izz"]]])


def check_inertial(link: ET.Element) -> None:
    """One link's ``<inertial>``: mass > 0 (0 only for a massless frame), inertia PSD and triangle inequality."""
    inertials = link.findall("inertial")
    where = _owner(link, "link")
    if len(inertials) > 1:
        raise ModelError(f"{where} has {len(inertials)} <inertial> elements; give at most one")
    if not inertials:
        return
    mass_el, inertia_el = inertials[0].find("mass"), inertials[0].find("inertia")
    for tag, el in (("mass", mass_el), ("inertia", inertia_el)):
        if el is None:
            raise ModelError(f"{where} <inertial> has no <{tag}> element; an <inertial> needs <mass> and <inertia>")
    mass = float(mass_el.get("value"))
    inertia = _inertia_matrix(inertia_el)
    scale = float(np.abs(inertia).max())
    if mass == 0.0 and scale > INERTIA_ATOL:
        raise ModelError(f"{where} <inertial><mass> value=0 with a nonzero <inertia>: a body with rotational "
                         "inertia needs mass > 0 (mass 0 only for a massless frame, all inertia values 0)")
    ev = np.linalg.eigvalsh(inertia)  # ascending
    tol = 1e-9 * scale + INERTIA_ATOL
    if ev[0] < -tol:
        raise ModelError(f"{where} <inertial><inertia> is not positive semi-definite: principal moments "
                         f"{ev.tolist()} [kg m^2], each must be >= 0")
    if ev[0] + ev[1] < ev[2] - tol:
        raise ModelError(f"{where} <inertial><inertia> breaks the triangle inequality: principal moments "
                         f"{ev.tolist()} [kg m^2]; the two smaller must sum to at least the largest")


def check_transmissions(root: ET.Element, joint_types: dict[str, str]) -> None:
    """One joint and one actuator per drive transmission, one drive transmission per joint, joints that exist."""
    from pinvsc.model.urdf import is_drive_transmission  # here: urdf.py does not import this module

    driven_by: dict[str, str] = {}
    for t in root.findall("transmission"):
        if not is_drive_transmission(t):
            continue
        where = f"transmission {t.get('name', '?')!r}"
        joints, actuators = t.findall("joint"), t.findall("actuator")
        if len(joints) != 1 or len(actuators) != 1:
            raise ModelError(f"{where} has {len(joints)} <joint> and {len(actuators)} <actuator> elements; "
                             "a pinvsc drive transmission has exactly one of each")
        name = joints[0].get("name")
        if name not in joint_types:
            raise ModelError(f"{where} drives joint {name!r}, which does not exist; joints: "
                             f"{', '.join(repr(j) for j in joint_types)}")
        if joint_types[name] not in DRIVEN_TYPES:
            raise ModelError(f"{where} drives joint {name!r} of type {joint_types[name]!r}; a drive needs a "
                             f"joint of type {', '.join(DRIVEN_TYPES)}")
        if name in driven_by:
            raise ModelError(f"joint {name!r} has two drive transmissions, {driven_by[name]!r} and "
                             f"{t.get('name', '?')!r}; give one transmission per joint")
        driven_by[name] = t.get("name", "?")


def mimic_joints(root: ET.Element) -> dict[str, str]:
    """``{mimic joint: joint it mimics}`` of every ``<mimic>`` element."""
    out = {}
    for j in root.findall("joint"):
        for m in j.findall("mimic"):
            out[j.get("name", "?")] = m.get("joint", "")
    return out


def check_mimic(root: ET.Element, locked: Iterable[str]) -> None:
    """Mimic joints are refused unless they and the joint they mimic are both held still (locked or fixed).

    pinvsc drives every unlocked joint with its own motor; a mimic coupling
    would be silently ignored, so it is an error naming the joint.
    """
    names = [j.get("name", "?") for j in root.findall("joint")]
    fixed = {j.get("name", "?") for j in root.findall("joint") if j.get("type") == "fixed"}
    locked = set(locked)
    for joint, master in mimic_joints(root).items():
        if master not in names:
            raise ModelError(f"joint {joint!r} <mimic joint={master!r}>: no such joint; joints: "
                             f"{', '.join(repr(n) for n in names)}")
        # a fixed joint does not move whatever it mimics (TALOS's gripper linkage); a
        # moving one is fine only when it and its master are both held still
        if joint in fixed and master in locked | fixed:
            continue
        if (joint not in locked and joint not in fixed) or master not in locked | fixed:
            raise ModelError(f"joint {joint!r} mimics joint {master!r} (<mimic>); pinvsc does not support "
                             f"mimic joints: lock both with locked_joints=[{joint!r}, {master!r}] or remove "
                             "the <mimic> element")


def check_urdf(root: ET.Element) -> None:
    """All checks of a parsed URDF that need no Pinocchio model (:func:`pinvsc.model.robot.load_robot` runs them)."""
    from pinvsc.model.urdf import check_pinvsc_elements  # here: urdf.py does not import this module

    check_numbers(root)
    check_pinvsc_elements(root)
    for link in root.findall("link"):
        check_inertial(link)
    check_transmissions(root, {j.get("name", "?"): j.get("type", "") for j in root.findall("joint")})
