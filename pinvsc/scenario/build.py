"""From a checked scenario's sections to the API's objects: the arm and the reference.

:func:`build_arm` loads ``[arm]`` and ``[drives]`` (the URDF read once) and
:func:`build_reference` times the ``[path]`` tool path on it
(:func:`pinvsc.path_reference`); what needs
the arm (joint names, the number of joints, frames) is checked here, and
errors name the section and key at fault. :class:`pinvsc.Scenario`'s
:meth:`~pinvsc.Scenario.build` calls them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pinvsc.errors import DriveError, FrameNotFound, JointNotFound, ScenarioError, shown
from pinvsc.scenario.schema import ArmSpec, PathSpec, PayloadSpec, where


def drives_argument(spec: ArmSpec):
    """``drives=`` of :func:`pinvsc.model.robot.load_robot` for ``[drives]`` (None: the URDF's own)."""
    from pinvsc.model.drive_spec import EVERY_JOINT

    if not spec.joint_drives:
        return dict(spec.drives) or None
    return {**({EVERY_JOINT: dict(spec.drives)} if spec.drives else {}), **spec.joint_drives}


def add_payload(payload: PayloadSpec | None, arm, source: Path):
    """``arm`` with the ``[arm] payload`` point mass (itself when there is none)."""
    import difflib

    if payload is None:
        return arm
    frames = [f.name for f in arm.model.frames]
    if payload.frame not in frames:
        near = difflib.get_close_matches(payload.frame, frames, n=5, cutoff=0.5)
        raise ScenarioError(f"{where(source, 'arm', 'payload.frame')} = {shown(payload.frame)}: no such frame in the "
                            "model; " + (f"nearest: {', '.join(near)}" if near else f"frames: {', '.join(frames)}"),
                            file=str(source), section='arm', key='payload.frame')
    from pinvsc.errors import ParameterError

    try:
        return arm.perturbed(payload_kg=payload.mass, payload_frame=payload.frame, payload_offset=list(payload.offset))
    except ParameterError as exc:
        if exc.name != "payload_offset":
            raise
        raise ScenarioError(f"{where(source, 'arm', 'payload.offset')} = {list(payload.offset)}: it is "
                            f"{np.linalg.norm(payload.offset):.4g} m from the frame {payload.frame!r}, beyond the "
                            f"arm's reach of {arm.reach:.4g} m; give the offset [m] of where the payload sits",
                            file=str(source), section="arm", key="payload.offset", value=list(payload.offset)) from exc


def build_arm(spec: ArmSpec, source: Path):
    """The :class:`~pinvsc.Robot` of ``[arm]`` and ``[drives]``, with ``[arm] payload`` added."""
    from pinvsc.model.robot import load_robot

    try:
        robot = load_robot(spec.urdf, tool_frame=spec.tool_frame, drives=drives_argument(spec),
                           locked_joints=spec.locked_joints or None, package_dirs=list(spec.package_dirs),
                           sim_settings=None, drive_label="scenario", xacro_args=spec.xacro_args,
                           xacro=spec.xacro)
    except FrameNotFound as exc:
        if exc.name != spec.tool_frame:
            raise
        raise ScenarioError(f"{where(source, 'arm', 'tool_frame')}: {exc}", file=str(source), section="arm",
                            key="tool_frame", value=spec.tool_frame) from exc
    except JointNotFound as exc:
        if exc.name not in spec.joint_drives:
            raise
        raise ScenarioError(f"{where(source, 'drives.joints', exc.name)}: no such driven joint; joints: "
                            f"{', '.join(exc.joints)}",
                            file=str(source), section='drives.joints', key=exc.name) from exc
    except DriveError as exc:
        given = [k for k, s in getattr(exc, "sources", {}).items() if s == "scenario"]
        if given:  # the drive the scenario's values make breaks a rule (docs/urdf-drive-format.md)
            section = f"drives.joints.{exc.joint}" if exc.joint in spec.joint_drives else "drives"
            raise ScenarioError(f"{where(source, section)} ({', '.join(given)}): {exc}",
                                file=str(source), section=section) from exc
        if "has no drive value" not in str(exc):
            raise
        raise ScenarioError(f"{Path(source).name}: {exc}; a scenario with auto drives: `pinvsc init --urdf FILE "
                            "--tool-frame NAME --drives auto`") from exc
    return add_payload(spec.payload, robot, source)


def start_posture(spec: PathSpec, arm, source: Path) -> np.ndarray | None:
    """``[path] q0`` as the arm's joint vector (None: not given)."""
    if spec.q0 is None:
        return None
    if len(spec.q0) != arm.nv:
        raise ScenarioError(f"{where(source, 'path', 'q0')} has {len(spec.q0)} values; give {arm.nv}",
                            file=str(source), section='path', key='q0')
    return np.array(spec.q0, dtype=float)


def line_path(spec: PathSpec, arm, q0, source: Path):
    """The two-point path of ``[path]`` (``kind = "line"``: a :class:`~pinvsc.paths.Line`): ``start``
    (default the tool at ``q0``) to ``end`` (or ``start + offset``), and its other fields."""
    from pinvsc.errors import ParameterError
    from pinvsc.paths import Line

    start = np.array(spec.start) if spec.start is not None else arm.tool_position(arm.neutral() if q0 is None else q0)
    end = np.array(spec.end) if spec.end is not None else start + np.array(spec.offset)
    try:
        return (spec.path_type or Line)(start, end, **spec.arguments)
    except ParameterError as exc:
        key = "end" if spec.end is not None else "offset"
        raise ScenarioError(f"{where(source, 'path', key)}: {exc}", file=str(source), section='path', key=key) from exc


def build_reference(spec: PathSpec, arm, source: Path):
    """The tool path of ``[path]`` (IK from ``q0``; orientation held, free or followed), timed by ``duration``
    (``"shortest"``: what the joint limits allow; None: a timed file's own times)."""
    import copy

    import pinocchio as pin

    from pinvsc.errors import ParameterError
    from pinvsc.paths.reference import path_reference

    q0 = start_posture(spec, arm, source)
    # a copy: a joint trajectory binds itself to the arm it is built on
    path = line_path(spec, arm, q0, source) if spec.shape is None else copy.copy(spec.shape)
    rotation = None if spec.tool_rpy is None else pin.rpy.rpyToMatrix(*spec.tool_rpy)
    try:
        return path_reference(arm, path, spec.duration, spec.profile, spec.blend, q0=q0, rotation=rotation,
                              hold=spec.hold, orientation=spec.orientation)
    except ParameterError as exc:
        raise ScenarioError(f"{where(source, 'path', 'file' if spec.file is not None else None)}: {exc}",
                            file=str(source), section='path', key='file' if spec.file is not None else None) from exc
