"""The electrically driven arm: a Pinocchio model plus drives and friction.

:class:`Robot` holds what is built once (the Pinocchio ``Model`` with
``armature = N^2 J_m``, the drives, the friction parameters, the tool frame);
scratch ``Data`` is created per call site, one per batch worker, as in
Pinocchio itself.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from .drives import DCMotor, DriveArrays, Friction, FrictionArrays, friction_torque
from .errors import DriveError, FrameNotFound, JointLimitError, JointNotFound, RobotFileError
from .settings import SimSettings
from .urdf import read_controller, read_drives, read_joints, read_xml

def paper_arm_urdf() -> Path:
    """Path of the bundled paper-arm URDF (``urdf/paper_arm.urdf`` in the source tree)."""
    return Path(str(resources.files("pinvsc").joinpath("urdf", "paper_arm.urdf")))

DriveSpec = DCMotor | Mapping[str, "DCMotor | Mapping[str, float]"] | None


def _as_motor(spec: object, where: str) -> DCMotor:
    if isinstance(spec, DCMotor):
        return spec
    if isinstance(spec, Mapping):
        return DCMotor.from_dict(dict(spec), where)
    raise DriveError(f"{where}: expected a DCMotor or a mapping of its fields, got {type(spec).__name__}")


@dataclass
class Robot:
    """An arm with DC drives, built from a URDF.

    Attributes:
        model: Pinocchio model, ``model.armature = N^2 J_m`` per joint.
        joint_names: the actuated joints, in velocity order.
        drives: one :class:`DCMotor` per actuated joint.
        frictions: one :class:`Friction` per actuated joint.
        tool_frame: name of the frame whose origin is the tool tip.
        tool_frame_id: its Pinocchio frame index.
        urdf_path: the file the model came from (for visual geometry).
        package_dirs: where ``package://`` meshes are looked up.
        sim_settings: the arm's digital controller (sample period, delay,
            plant substeps), from the URDF's ``<pinvsc:controller>`` or
            :class:`SimSettings`' defaults; :func:`pinvsc.simulate` starts
            from it.
    """

    model: pin.Model
    joint_names: list[str]
    drives: list[DCMotor]
    frictions: list[Friction]
    tool_frame: str
    urdf_path: Path
    package_dirs: list[str] = field(default_factory=list)
    locked_joints: dict[str, float] = field(default_factory=dict)
    sim_settings: SimSettings = field(default_factory=SimSettings)

    def __post_init__(self) -> None:
        self.tool_frame_id = self.model.getFrameId(self.tool_frame)
        self.data = self.model.createData()
        self.drive_arrays = DriveArrays.stack(self.drives)
        self.friction_arrays = FrictionArrays.stack(self.frictions)

    def __reduce__(self):
        # Pickled as the recipe (URDF path + specs), rebuilt in the receiving
        # process: what process pools and dask workers need.
        return (_rebuild_robot, (str(self.urdf_path), self.tool_frame,
                                 dict(zip(self.joint_names, self.drives)),
                                 dict(self.locked_joints),
                                 dict(zip(self.joint_names, self.frictions)),
                                 list(self.package_dirs), self.sim_settings))

    # ------------------------------------------------------------------ build
    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        tool_frame: str = "tool",
        drives: DriveSpec = None,
        locked_joints: Sequence[str] | Mapping[str, float] | None = None,
        friction: Friction | Mapping[str, Friction] | None = None,
        package_dirs: Sequence[str] | None = None,
        sim_settings: SimSettings | None = None,
    ) -> "Robot":
        """Load an arm from a URDF file.

        Args:
            path: the URDF file.
            tool_frame: the frame whose origin is the tool tip.
            drives: drive data overriding (or supplying) the file's
                ``<transmission>`` data: one :class:`DCMotor` for every
                joint, or a mapping ``joint name -> DCMotor`` (or a mapping of
                DCMotor fields). Joints the mapping leaves out keep the file's
                drive. A joint with no drive at all is an error.
            locked_joints: joints to lock (removed through Pinocchio's reduced
                model): names (locked at 0, or the middle of the limits if 0
                is outside them) or a mapping ``name -> position``.
            friction: friction overriding the file's ``<dynamics>``: one
                :class:`Friction` for every joint, or a mapping per joint.
            package_dirs: folders where ``package://`` URIs are resolved.
            sim_settings: the arm's digital controller, overriding the file's
                ``<pinvsc:controller>`` (default: the file's, else
                :class:`SimSettings`' defaults).
        """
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
                raise JointLimitError(f"joint {uj.name!r} has no <limit> element; pinvsc needs "
                                      "position, velocity and effort limits for every driven joint")
        try:
            full = pin.buildModelFromUrdf(str(path))
        except Exception as exc:  # urdfdom/Boost errors carry a useful text
            raise RobotFileError(f"URDF file {str(path)!r} could not be loaded: {exc}") from None

        locked = cls._locked_positions(full, locked_joints)
        model = full
        if locked:
            q_lock = pin.neutral(full)
            for name, value in locked.items():
                q_lock[full.joints[full.getJointId(name)].idx_q] = value
            ids = [full.getJointId(n) for n in locked]
            model = pin.buildReducedModel(full, ids, q_lock)

        joint_names = list(model.names)[1:]
        for jid, name in enumerate(joint_names, start=1):
            if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
                raise RobotFileError(
                    f"joint {name!r} has nq={model.joints[jid].nq}, nv={model.joints[jid].nv}; "
                    "pinvsc drives one-degree-of-freedom joints (revolute, prismatic). "
                    "Lock it with locked_joints=[...] if it need not be driven."
                )
            uj = urdf_joints.get(name)
            if uj is not None and not uj.has_limit:
                raise JointLimitError(f"joint {name!r} has no <limit> element; pinvsc needs "
                                      "position, velocity and effort limits for every driven joint")
        cls._check_limits(model, joint_names)

        motors = cls._resolve_drives(joint_names, file_drives, drives, list(full.names)[1:])
        frictions = cls._resolve_friction(joint_names, urdf_joints, friction)
        model.armature = np.array([m.armature for m in motors])
        # Pinocchio's own damping/friction fields are informative only here:
        # pinvsc applies friction itself (arm.friction), so zero them to make
        # clear no Pinocchio algorithm adds them a second time.
        model.damping = np.zeros(model.nv)
        model.friction = np.zeros(model.nv)

        if not model.existFrame(tool_frame):
            raise FrameNotFound(tool_frame, [f.name for f in model.frames])
        dirs = list(package_dirs or [])
        return cls(model, joint_names, motors, frictions, tool_frame, path, dirs, locked, settings)

    @staticmethod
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
                jid = model.getJointId(name)
                i = model.joints[jid].idx_q
                lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
                value = 0.0 if lo <= 0.0 <= hi else 0.5 * (lo + hi)
            out[name] = float(value)
        return out

    @staticmethod
    def _check_limits(model: pin.Model, joint_names: list[str]) -> None:
        for i, name in enumerate(joint_names):
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            vel, eff = model.velocityLimit[i], model.effortLimit[i]
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise JointLimitError(
                    f"joint {name!r}: position limits [{lo}, {hi}] are not a finite interval"
                )
            if not (np.isfinite(vel) and vel > 0):
                raise JointLimitError(f"joint {name!r}: velocity limit {vel} must be > 0")
            if not (np.isfinite(eff) and eff > 0):
                raise JointLimitError(f"joint {name!r}: effort limit {eff} must be > 0")

    @staticmethod
    def _resolve_drives(joint_names, file_drives, spec, all_names) -> list[DCMotor]:
        chosen: dict[str, DCMotor] = {n: d for n, d in file_drives.items() if n in joint_names}
        if isinstance(spec, DCMotor):
            chosen = {n: spec for n in joint_names}
        elif isinstance(spec, Mapping):
            fields_ = set(DCMotor.__dataclass_fields__)
            if spec and set(spec) <= fields_:  # one field mapping for all joints
                motor = DCMotor.from_dict(dict(spec))
                chosen = {n: motor for n in joint_names}
            else:
                for name, item in spec.items():
                    if name not in joint_names:
                        valid = joint_names
                        what = "drive spec joint" if name not in all_names else "drive spec joint (locked)"
                        raise JointNotFound(name, valid, what=what)
                    chosen[name] = _as_motor(item, f"drive spec for joint {name!r}")
        elif spec is not None:
            raise DriveError(
                f"drives= must be None, a DCMotor or a mapping joint -> DCMotor; got {type(spec).__name__}"
            )
        missing = [n for n in joint_names if n not in chosen]
        if missing:
            raise DriveError(
                f"no drive data for joints {missing}: the URDF has no <transmission> with "
                "<drake:gear_ratio>, <drake:rotor_inertia> and <pinvsc:motor> for them. Give "
                "drives=pinvsc.DCMotor(...) for all joints, or drives={'joint': DCMotor(...)} "
                "per joint, or lock the joint with locked_joints=[...]"
            )
        return [chosen[n] for n in joint_names]

    @staticmethod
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

    # ------------------------------------------------------------- properties
    @property
    def nv(self) -> int:
        """Number of driven joints."""
        return self.model.nv

    @property
    def gear_ratios(self) -> np.ndarray:
        return self.drive_arrays.gear_ratio

    @property
    def lower_limits(self) -> np.ndarray:
        return self.model.lowerPositionLimit.copy()

    @property
    def upper_limits(self) -> np.ndarray:
        return self.model.upperPositionLimit.copy()

    @property
    def velocity_limits(self) -> np.ndarray:
        return self.model.velocityLimit.copy()

    @property
    def effort_limits(self) -> np.ndarray:
        return self.model.effortLimit.copy()

    # ------------------------------------------------------------- dynamics
    def _batched(self, fn, *arrays):
        arrays = [np.asarray(a, dtype=float) for a in arrays]
        if arrays[0].ndim == 1:
            return np.array(fn(*arrays))
        return np.stack([np.array(fn(*row)) for row in zip(*arrays)])

    def rnea(self, q, v, a) -> np.ndarray:
        """Joint torques of rigid body + armature, no friction: M(q) a + h(q, v).

        Shapes ``(n,)`` or batch-first ``(K, n)``.
        """
        return self._batched(lambda q_, v_, a_: pin.rnea(self.model, self.data, q_, v_, a_), q, v, a)

    def aba(self, q, v, tau) -> np.ndarray:
        """Joint accelerations for joint torques ``tau`` (rigid body + armature)."""
        return self._batched(lambda q_, v_, t_: pin.aba(self.model, self.data, q_, v_, t_), q, v, tau)

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia M(q) including armature, symmetric, ``(n, n)``."""
        M = pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(M) + np.triu(M, 1).T

    def gravity(self, q) -> np.ndarray:
        """Gravity torques g(q), ``(n,)`` or ``(K, n)``."""
        return self._batched(lambda q_: pin.computeGeneralizedGravity(self.model, self.data, q_), q)

    def friction(self, v) -> np.ndarray:
        """Joint friction torques b(v) opposing motion, shape of ``v`` (``(..., n)``)."""
        return friction_torque(self.friction_arrays, v)

    # ------------------------------------------------------------ kinematics
    def tool_pose(self, q) -> pin.SE3:
        """Pose of the tool frame in the world for one configuration."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.tool_frame_id].copy()

    def tool_position(self, q) -> np.ndarray:
        """Tool-tip position [m], ``(3,)`` for ``(n,)``, ``(..., 3)`` for ``(..., n)``."""
        q = np.asarray(q, dtype=float)
        flat = q.reshape(-1, self.model.nq)
        out = np.empty((flat.shape[0], 3))
        fid = self.tool_frame_id
        for k, qk in enumerate(flat):
            pin.forwardKinematics(self.model, self.data, qk)
            out[k] = pin.updateFramePlacement(self.model, self.data, fid).translation
        return out.reshape(q.shape[:-1] + (3,))

    def tool_jacobian(self, q) -> np.ndarray:
        """6 x n Jacobian of the tool frame, LOCAL_WORLD_ALIGNED (linear rows first)."""
        q = np.asarray(q, dtype=float)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return np.reshape(J, (6, self.model.nv))  # eigenpy returns a 6x1 Jacobian as (6,)

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    def summary(self) -> str:
        """A human-readable table of joints, drives and friction."""
        lines = [f"{self.model.name}: {self.nv} driven joints, tool frame {self.tool_frame!r}"]
        head = f"{'joint':<14}{'N':>7}{'J_m':>10}{'N2Jm':>9}{'R':>7}{'L':>9}{'K_t':>8}{'U_max':>7}{'b_v':>7}{'F_c':>6}{'F_s':>6}"
        lines.append(head)
        for n, d, f in zip(self.joint_names, self.drives, self.frictions):
            lines.append(
                f"{n:<14}{d.gear_ratio:>7g}{d.rotor_inertia:>10.2e}{d.armature:>9.4f}"
                f"{d.resistance:>7g}{d.inductance:>9.2e}{d.torque_constant:>8g}{d.voltage_limit:>7g}"
                f"{f.viscous:>7g}{f.coulomb:>6g}{f.static:>6g}"
            )
        q = self.neutral()
        lines.append(f"mass matrix at q = 0 (with armature):\n{np.array2string(self.mass_matrix(q), precision=4)}")
        lines.append(f"gravity torque at q = 0 [N m]: {np.array2string(self.gravity(q), precision=4)}")
        lines.append(f"tool position at q = 0 [m]: {np.array2string(self.tool_position(q), precision=4)}")
        return "\n".join(lines)


def _rebuild_robot(path, tool_frame, drives, locked, frictions, package_dirs, sim_settings=None) -> Robot:
    return Robot.from_urdf(path, tool_frame=tool_frame, drives=drives, locked_joints=locked or None,
                           friction=frictions, package_dirs=package_dirs, sim_settings=sim_settings)


def load_paper_arm(**kwargs) -> Robot:
    """The paper's three-axis planar arm, from the bundled ``paper_arm.urdf``."""
    return Robot.from_urdf(paper_arm_urdf(), tool_frame="tool", **kwargs)
