"""A scenario, read and checked once: :class:`Scenario`, the one public way to load a scenario file.

``pinvsc.load_scenario(path)`` returns it (:mod:`pinvsc.scenario.files`);
``scenario.build()`` gives ``(arm, reference, controller, settings)``, the
arguments of :func:`pinvsc.simulate` (with ``sensor=scenario.sensor``)::

    sc = pinvsc.load_scenario("arm.toml")
    arm, ref, ctl, settings = sc.build()
    res = pinvsc.simulate(arm, ref, ctl, settings, sensor=sc.sensor)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pinvsc.optin import OptIn
from pinvsc.scenario.build import build_arm, build_reference
from pinvsc.scenario.schema import ArmSpec, OptimizeSpec, PathSpec, where


@dataclass(frozen=True)
class Scenario:
    """A checked scenario file, as typed sections.

    Attributes:
        source: the file it came from (relative paths in it are relative to
            its folder).
        arm: ``[arm]`` and ``[drives]`` (:class:`~pinvsc.scenario.schema.ArmSpec`).
        path: ``[path]`` (:class:`~pinvsc.scenario.schema.PathSpec`).
        controller: ``[controller]``, the controller itself.
        simulation: the :class:`~pinvsc.SimSettings` fields ``[simulation]``
            sets, over the arm's own (:meth:`sim_settings`).
        sensor: ``[sensor]``, the :class:`~pinvsc.control.SensorModel` its ``type`` names (default
            the encoder, :class:`~pinvsc.Sensor`; None: the perfect sensor).
        optimize: ``[optimize]`` (:class:`~pinvsc.scenario.schema.OptimizeSpec`;
            ``optimize.kwargs`` are keyword arguments of :func:`pinvsc.optimize`).
        data: the file's tables as read, command-line overrides applied (what
            :mod:`pinvsc.scenario.write` writes back).
        plugins: the user code it was loaded with (:class:`pinvsc.optin.OptIn`).
    """

    source: Path
    arm: ArmSpec
    path: PathSpec
    controller: object
    simulation: dict = field(default_factory=dict)
    sensor: object = None
    optimize: OptimizeSpec = field(default_factory=OptimizeSpec)
    data: dict = field(default_factory=dict, repr=False, compare=False)
    plugins: OptIn = field(default_factory=OptIn, repr=False, compare=False)

    def where(self, section: str, key: str | None = None) -> str:
        """``"FILE: [section] key"``, as the scenario's errors name a value."""
        return where(self.source, section, key)

    def section(self, name: str) -> dict:
        """A section's table as read (a copy)."""
        return dict(self.data.get(name, {}))

    def build_arm(self):
        """The :class:`~pinvsc.Robot` of ``[arm]`` and ``[drives]`` (the URDF read once), payload added."""
        return build_arm(self.arm, self.source)

    def build_reference(self, arm):
        """The :class:`~pinvsc.Reference` of ``[path]`` for ``arm``."""
        return build_reference(self.path, arm, self.source)

    def sim_settings(self, arm):
        """``arm``'s own :class:`~pinvsc.SimSettings` with the ``[simulation]`` fields."""
        return arm.sim_settings.replace(**self.simulation) if self.simulation else arm.sim_settings

    def input_files(self) -> list[tuple[str, Path]]:
        """The files the scenario reads, each with what it is: the scenario itself, the URDF (or xacro),
        the meshes it names (visual and collision), the path's CSV, the user code it loaded (the opted-in
        files and the files of its user classes). No output may be one of them (docs/output-safety.md)."""
        from pinvsc.plugins import source_file

        out = [("scenario", Path(self.source)), ("URDF", Path(self.arm.urdf))]
        out += [("mesh", m) for m in mesh_files(self.arm.urdf, self.arm.package_dirs, self.arm.xacro_args,
                                                          self.arm.xacro)]
        if self.path.file is not None:
            out.append(("path file", Path(self.path.file)))
        out += [("plugin", f) for f in self.plugins.files]
        for obj in (self.controller, self.sensor, self.path.shape, self.path.path_type):
            cls = obj if isinstance(obj, type) else type(obj)
            if obj is not None and source_file(cls) is not None:
                out.append(("user code", Path(source_file(cls))))
        return out

    def build(self) -> tuple:
        """``(arm, reference, controller, settings)``: what :func:`pinvsc.simulate` takes
        (the sensor is :attr:`sensor`)."""
        arm = self.build_arm()
        return arm, self.build_reference(arm), self.controller, self.sim_settings(arm)


def mesh_files(urdf: Path, package_dirs=(), xacro_args=None, xacro: bool | None = None) -> list[Path]:
    """The mesh files a URDF's ``<mesh filename=...>`` elements resolve to (the animation's rule,
    :func:`pinvsc.model.packages.resolve_mesh`); none for a file that does not read (its errors are the
    arm's to raise, when it is built)."""
    from pinvsc.errors import PinvscError
    from pinvsc.model.packages import resolve_mesh
    from pinvsc.model.urdf import read_xml

    try:
        root = read_xml(Path(urdf), list(package_dirs), dict(xacro_args or {}), xacro)
    except (PinvscError, OSError, ValueError):
        return []
    found = [resolve_mesh(m.get("filename"), Path(urdf), list(package_dirs))[0] for m in root.iter("mesh")
             if m.get("filename")]
    found = [f for f in found if f is not None]
    return list(dict.fromkeys(found + [part for f in found if f.suffix == ".gltf" for part in gltf_parts(f)]))


def gltf_parts(gltf: Path) -> list[Path]:
    """The files a glTF mesh reads besides itself: its buffers' and images' relative URIs (none if it does
    not read as glTF JSON)."""
    import json

    from pinvsc.checks import parse_bounded

    try:
        data = parse_bounded(json.loads, gltf.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return []
    if not isinstance(data, dict):
        return []
    uris = [item.get("uri") for key in ("buffers", "images") for item in (data.get(key) or [])
            if isinstance(item, dict)]
    return [gltf.parent / u for u in uris if isinstance(u, str) and u and ":" not in u and (gltf.parent / u).is_file()]
