"""Which drive and friction each joint gets: the file's data, a caller's ``drives=`` / ``friction=`` spec, or the ``"auto"`` rule.

Every value keeps its source (``Robot.drive_sources``), so a report can say
where each number came from.
"""

from __future__ import annotations

from collections.abc import Mapping

from pinvsc.errors import DriveError, JointNotFound
from pinvsc.model.drives import DCMotor, Friction
from pinvsc.model.urdf import DRIVE_FIELD_NAMES

DriveSpec = DCMotor | Mapping[str, "DCMotor | Mapping[str, float]"] | str | None


DRIVE_OPTIONS = ("drives=\"auto\" (CLI: pinvsc init --drives auto), a [drives] or [drives.joints.NAME] table "
                 "in the scenario (Python: drives=pinvsc.DCMotor(...) or {joint: {field: value}}), <transmission> "
                 "drive data in the URDF (docs/urdf-drive-format.md), or lock the joint (--lock NAME, "
                 "locked_joints=[...])")


# In a mapping joint -> drive, the key "*" gives the fields every joint gets (under its own entry).
EVERY_JOINT = "*"


def drive_overrides(spec, joint_names, all_names) -> dict[str, dict[str, float]]:
    """``joint -> {field: value}`` that an explicit ``drives=`` spec sets (any subset of the fields)."""
    def fields_of(item, where):
        if isinstance(item, DCMotor):
            return {k: getattr(item, k) for k in DRIVE_FIELD_NAMES}
        if isinstance(item, Mapping):
            unknown = sorted(set(item) - set(DRIVE_FIELD_NAMES))
            if unknown:
                raise DriveError(f"{where}: unknown keys {unknown}; drive fields: {', '.join(DRIVE_FIELD_NAMES)}")
            return dict(item)
        raise DriveError(f"{where}: expected a DCMotor or a mapping of its fields, got {type(item).__name__}")

    if isinstance(spec, DCMotor) or (isinstance(spec, Mapping) and spec and set(spec) <= set(DRIVE_FIELD_NAMES)):
        one = fields_of(spec, "drive spec")  # one drive (or some fields) for every joint
        return {n: dict(one) for n in joint_names}
    if not isinstance(spec, Mapping):
        got = repr(spec) if isinstance(spec, str) else type(spec).__name__
        raise DriveError(f"drives= must be None, \"auto\", a DCMotor or a mapping joint -> DCMotor; got {got}")
    every = fields_of(spec[EVERY_JOINT], "drive spec for every joint ('*')") if EVERY_JOINT in spec else {}
    for name in spec:
        if name not in joint_names and name != EVERY_JOINT:
            what = "drive spec joint" if name not in all_names else "drive spec joint (locked)"
            raise JointNotFound(name, joint_names, what=what)
    out = {n: dict(every) for n in joint_names} if every else {}
    for n, item in spec.items():
        if n != EVERY_JOINT:
            out[n] = {**every, **fields_of(item, f"drive spec for joint {n!r}")}
    return out


def drive_fields(joint_names, file_fields, spec, all_names, model, label) -> dict[str, dict]:
    """``joint -> {field: (value, source)}``: the file's, then ``"auto"`` for what is missing, or ``spec`` over both."""
    fields = {n: dict(file_fields.get(n, {})) for n in joint_names}
    if isinstance(spec, str) and spec == "auto":
        from pinvsc.model.autodrive import auto_drives

        for name, motor in auto_drives(model, joint_names).items():
            for k in DRIVE_FIELD_NAMES:
                fields[name].setdefault(k, (getattr(motor, k), "auto"))
    elif spec is not None:
        for name, values in drive_overrides(spec, joint_names, all_names).items():
            fields[name].update({k: (v, label) for k, v in values.items()})
    return fields


def given_motors(spec, joint_names) -> dict[str, DCMotor]:
    """``joint -> DCMotor`` for the joints a ``drives=`` spec gives a whole DCMotor object (used as it is:
    it was checked when built, a Monte Carlo's model error included, :meth:`DCMotor.with_model_error`)."""
    if isinstance(spec, DCMotor):
        return {n: spec for n in joint_names}
    if not isinstance(spec, Mapping) or isinstance(spec, str):
        return {}
    every = spec.get(EVERY_JOINT)
    out = {n: every for n in joint_names if isinstance(every, DCMotor) and n not in spec}
    out.update({n: m for n, m in spec.items() if n in joint_names and isinstance(m, DCMotor)})
    return out


def drive_motors(joint_names, fields, transmissions, given=None) -> tuple[list[DCMotor], dict[str, dict[str, str]]]:
    """The DCMotor of each joint from its fields (``given``: :func:`given_motors`, used as they are), and
    ``joint -> {field: source}``; errors name the joint."""
    motors, sources = [], {}
    given = given or {}
    for name in joint_names:
        have = fields[name]
        missing = [k for k in DRIVE_FIELD_NAMES if k not in have]
        if missing:
            given = (f"transmission {transmissions[name]!r} gives only {', '.join(have)}; "
                     if name in transmissions else "no <transmission> drive data; ")
            raise DriveError(f"joint {name!r} has no drive value for {', '.join(missing)} ({given}"
                             f"give them with {DRIVE_OPTIONS})")
        sources[name] = {k: have[k][1] for k in DRIVE_FIELD_NAMES}
        if name in given:
            motors.append(given[name])
            continue
        try:
            motors.append(DCMotor(**{k: have[k][0] for k in DRIVE_FIELD_NAMES}))
        except DriveError as exc:
            said = ", ".join(f"{k} from {s}" for k, s in sources[name].items())
            # a scenario names its own keys from joint and sources
            raise DriveError(f"joint {name!r}: {exc} (values: {said})", joint=name, sources=sources[name]) from exc
    return motors, sources


def resolve_friction(joint_names, urdf_joints, spec) -> list[Friction]:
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
