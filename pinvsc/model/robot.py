"""The electrically driven arm: a Pinocchio model plus drives and friction.

:class:`Robot` holds what is built once (the Pinocchio ``Model`` with
``armature = N^2 J_m``, the drives, the friction parameters, the tool frame);
scratch ``Data`` is one per thread (created on a thread's first call, kept in a
``threading.local``), so the helpers may be called from several threads at once,
as in Pinocchio itself (one ``Data`` per worker).
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinvsc.errors import MeshWarning
from pinvsc.model.drives import DCMotor, DriveArrays, Friction, FrictionArrays, friction_torque
from pinvsc.sim.settings import SimSettings
from pinvsc.model.drive_spec import DriveSpec
from pinvsc.model.loading import paper_arm_urdf, robot_parts, tool_frame_id


def _model_vector(attr: str, doc: str) -> property:
    """A read-only property returning a copy of ``model.<attr>``."""
    return property(lambda self: getattr(self.model, attr).copy(), doc=doc)


BUNDLED_PAPER_ARM = "pinvsc:paper_arm.urdf"  # how a pickled Robot names the bundled URDF


def _rebuild_bundled(path, tool_frame, drives, locked, frictions, package_dirs, sim_settings,
                     perturbation=None, xacro_args=None, xacro=None) -> "Robot":
    # Target of Robot.__reduce__: the bundled arm by name, any other URDF by its path,
    # then the perturbation of the inertias (drives and friction are in the recipe).
    with warnings.catch_warnings():  # the sending process warned of missing meshes already
        warnings.simplefilter("ignore", MeshWarning)
        arm = rebuild_robot(str(paper_arm_urdf()) if path == BUNDLED_PAPER_ARM else path, tool_frame, drives,
                            locked, frictions, package_dirs, sim_settings, xacro_args, xacro)
    return _apply_perturbation(arm, perturbation) if perturbation else arm


def _apply_perturbation(arm: "Robot", record: dict) -> "Robot":
    """``arm`` perturbed as ``record`` says, the perturbations it was built on (``"before"``) first."""
    record = dict(record)
    before = record.pop("before", None)
    if before:
        arm = _apply_perturbation(arm, before)
    return arm.perturbed(**record)


class _Scratch(threading.local):
    """One scratch ``pin.Data`` of ``model`` per thread: ``threading.local`` calls ``__init__``
    again, with the same ``model``, the first time each thread reads ``.data``."""

    def __init__(self, model: pin.Model):
        self.data = model.createData()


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
        xacro_args: the ``name:=value`` arguments a xacro file was expanded with.
        xacro: whether the file was read as xacro (named ``.xacro``, or
            ``xacro=True`` given).
        sim_settings: the arm's digital controller (sample period, delay,
            plant substeps), from the URDF's ``<pinvsc:controller>`` or
            :class:`SimSettings`' defaults; :func:`pinvsc.simulate` starts
            from it.
        drive_sources: ``joint -> {field: source}``, where each drive value
            came from: ``"drake"`` / ``"pinvsc:motor"`` (the URDF),
            ``"auto"`` (:mod:`pinvsc.model.autodrive`), ``"given"`` (``drives=``)
            or ``"scenario"`` (a scenario's ``[drives]``).
        drive_notes: one line per URDF ``<transmission>`` pinvsc ignored
            (ROS transmissions without drive data).
        data: the calling thread's scratch ``pin.Data`` (each thread has its
            own, so the helpers below are thread-safe).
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
    perturbation: dict = field(default_factory=dict)
    drive_sources: dict = field(default_factory=dict)
    drive_notes: list = field(default_factory=list)
    xacro_args: dict[str, str] = field(default_factory=dict)
    xacro: bool = False

    def __post_init__(self) -> None:
        self.tool_frame_id = tool_frame_id(self.model, self.tool_frame)
        self._scratch = _Scratch(self.model)  # one scratch Data per thread (see data)
        self.drive_arrays = DriveArrays.stack(self.drives)
        self.friction_arrays = FrictionArrays.stack(self.frictions)

    def __reduce__(self):
        # Pickled as the recipe (URDF path + specs), rebuilt in the receiving
        # process: what process pools and dask workers need.
        # The bundled paper arm travels by name, so a worker with pinvsc installed
        # anywhere (another machine of a cluster) finds its own copy.
        bundled = Path(self.urdf_path).resolve() == paper_arm_urdf().resolve()
        return (_rebuild_bundled, (BUNDLED_PAPER_ARM if bundled else str(self.urdf_path), self.tool_frame,
                                   dict(zip(self.joint_names, self.drives)),
                                   dict(self.locked_joints),
                                   dict(zip(self.joint_names, self.frictions)),
                                   list(self.package_dirs), self.sim_settings, dict(self.perturbation),
                                   dict(self.xacro_args), self.xacro))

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
        xacro_args: Mapping[str, str] | None = None,
        drive_label: str = "given",
        xacro: bool | None = None,
    ) -> "Robot":
        """Load an arm from a URDF file: the one builder of a Robot (:func:`load_robot`,
        :func:`load_paper_arm` and unpickling all come here).

        Args:
            path: the URDF file.
            tool_frame: the frame whose origin is the tool tip.
            drives: drive data overriding (or supplying) the file's
                ``<transmission>`` data: one :class:`DCMotor` for every
                joint, or a mapping ``joint name -> DCMotor`` (or a mapping of
                DCMotor fields). Joints the mapping leaves out keep the file's
                drive; a key ``"*"`` gives fields every joint gets (a joint's
                own entry wins). A joint with no drive at all is an error. ``"auto"``:
                drives derived from each joint's URDF effort and velocity
                limits by :mod:`pinvsc.model.autodrive`'s documented rule.
            locked_joints: joints to lock (removed through Pinocchio's reduced
                model): names (locked at 0, or the middle of the limits if 0
                is outside them) or a mapping ``name -> position``.
            friction: friction overriding the file's ``<dynamics>``: one
                :class:`Friction` for every joint, or a mapping per joint.
            package_dirs: folders where ``package://`` URIs are resolved.
            sim_settings: the arm's digital controller, overriding the file's
                ``<pinvsc:controller>`` (default: the file's, else
                :class:`SimSettings`' defaults).
            xacro_args: ``name -> value`` arguments (``name:=value``) of a
                xacro file; a ``.xacro`` file is expanded in memory, with
                pinvsc's restricted evaluator (docs/bring-your-own-arm.md, "A
                xacro file is code"), ``$(find PKG)`` and ``package://PKG``
                found in ``package_dirs``.
            drive_label: the source :attr:`drive_sources` gives ``drives`` (``"scenario"`` for a
                scenario's ``[drives]``).
            xacro: expand the file as xacro whatever its name (True), read
                it as a URDF (False); None: xacro when its name ends in ``.xacro``.
        """
        # The reading and checking is pinvsc.model.loading.robot_parts.
        return cls(**robot_parts(path, tool_frame, drives, locked_joints, friction, package_dirs,
                                 sim_settings, drive_label, xacro_args, xacro))

    def perturbed(self, payload_kg: float = 0.0, payload_frame: str | None = None, body_scale=None,
                  drives: Sequence[DCMotor] | None = None, frictions: Sequence[Friction] | None = None,
                  payload_offset=None) -> "Robot":
        """The same arm with a payload, scaled body inertias, or other drives and friction.

        Args:
            payload_kg: a point mass [kg] added at ``payload_frame``'s origin
                (default: the tool frame), >= 0.
            payload_offset: where the point mass sits in ``payload_frame``
                [m], ``(3,)`` (default: its origin), within :attr:`reach` of it.
            body_scale: a factor per driven joint's body, ``(n,)``: its mass
                and rotational inertia (all links rigidly carried by that
                joint, as Pinocchio merges them) are multiplied by it, > 0.
            drives, frictions: one per joint, replacing the arm's.

        The simulation model keeps its armature; the perturbation travels
        with the arm when it is pickled (process pools, clusters), with the
        perturbations this arm already carried (a scenario's payload, then a
        robustness draw).
        """
        from pinvsc.errors import ParameterError

        model = self.model.copy()
        scale = np.ones(self.nv) if body_scale is None else np.asarray(body_scale, dtype=float)
        if scale.shape != (self.nv,) or not np.all(np.isfinite(scale) & (scale > 0)):
            raise ParameterError(f"body_scale must be {self.nv} finite factors > 0, got {body_scale!r}")
        if not (np.isfinite(payload_kg) and payload_kg >= 0):
            raise ParameterError(f"payload_kg={payload_kg!r} must be a finite mass >= 0 [kg]")
        for j in range(1, model.njoints):
            I = model.inertias[j]
            model.inertias[j] = pin.Inertia(I.mass * scale[j - 1], I.lever, I.inertia * scale[j - 1])
        offset = self._payload_offset(payload_offset)
        frame = model.frames[tool_frame_id(model, payload_frame or self.tool_frame)]
        if payload_kg > 0:
            point = frame.placement.act(offset)  # the offset in the frame, as a point of the parent joint
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + pin.Inertia(
                float(payload_kg), point, np.zeros((3, 3)))
        drives = list(drives or self.drives)
        model.armature = np.array([d.armature for d in drives])
        record = {"payload_kg": float(payload_kg), "payload_frame": payload_frame, "body_scale": scale.tolist()}
        if payload_offset is not None:
            record["payload_offset"] = offset.tolist()
        if self.perturbation:
            record["before"] = dict(self.perturbation)
        return Robot(model, list(self.joint_names), drives, list(frictions or self.frictions),
                     self.tool_frame, self.urdf_path, list(self.package_dirs), dict(self.locked_joints),
                     self.sim_settings, record, self.drive_sources, list(self.drive_notes), dict(self.xacro_args),
                     self.xacro)

    def _payload_offset(self, payload_offset) -> np.ndarray:
        """``payload_offset`` as 3 finite numbers [m] no farther than :attr:`reach` from the frame's origin."""
        from pinvsc.errors import ParameterError, shown

        offset = np.zeros(3) if payload_offset is None else np.asarray(payload_offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise ParameterError(f"payload_offset={shown(payload_offset)} must be 3 finite numbers [m]",
                                 name="payload_offset", value=payload_offset)
        if np.linalg.norm(offset) > self.reach:
            raise ParameterError(f"payload_offset={offset.tolist()} is {np.linalg.norm(offset):.4g} m from its frame, "
                                 f"beyond the arm's reach of {self.reach:.4g} m (its links' lengths and its frames' "
                                 "offsets added up): a payload the arm carries sits within it", name="payload_offset",
                                 value=offset.tolist())
        return offset

    # ------------------------------------------------------------- properties
    @property
    def reach(self) -> float:
        """An upper bound of how far any point of the arm is from its base [m]: the lengths of every joint's
        placement in its parent and the longest frame offset, added up (the bound a payload's offset keeps)."""
        joints = sum(float(np.linalg.norm(p.translation)) for p in self.model.jointPlacements)
        return joints + max(float(np.linalg.norm(f.placement.translation)) for f in self.model.frames)

    @property
    def nv(self) -> int:
        """Number of driven joints."""
        return self.model.nv

    @property
    def gear_ratios(self) -> np.ndarray:
        return self.drive_arrays.gear_ratio

    lower_limits = _model_vector("lowerPositionLimit", "Lower position limits [rad or m], ``(n,)``.")
    upper_limits = _model_vector("upperPositionLimit", "Upper position limits [rad or m], ``(n,)``.")
    velocity_limits = _model_vector("velocityLimit", "Velocity limits [rad/s or m/s], ``(n,)``.")
    effort_limits = _model_vector("effortLimit", "Effort limits [N m or N], ``(n,)`` (the URDF's).")

    @property
    def data(self) -> pin.Data:
        """This thread's scratch ``pin.Data`` of ``model`` (created on the thread's first use)."""
        return self._scratch.data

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
        model, data = self.model, self._scratch.data
        return self._batched(lambda q_, v_, a_: pin.rnea(model, data, q_, v_, a_), q, v, a)

    def aba(self, q, v, tau) -> np.ndarray:
        """Joint accelerations for joint torques ``tau`` (rigid body + armature)."""
        model, data = self.model, self._scratch.data
        return self._batched(lambda q_, v_, t_: pin.aba(model, data, q_, v_, t_), q, v, tau)

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia M(q) including armature, symmetric, ``(n, n)``."""
        M = pin.crba(self.model, self._scratch.data, np.asarray(q, dtype=float))  # this thread's data.M
        return np.triu(M) + np.triu(M, 1).T

    def gravity(self, q) -> np.ndarray:
        """Gravity torques g(q), ``(n,)`` or ``(K, n)``."""
        model, data = self.model, self._scratch.data
        return self._batched(lambda q_: pin.computeGeneralizedGravity(model, data, q_), q)

    def friction(self, v) -> np.ndarray:
        """Joint friction torques b(v) opposing motion, shape of ``v`` (``(..., n)``)."""
        return friction_torque(self.friction_arrays, v)

    # ------------------------------------------------------------ kinematics
    def tool_pose(self, q) -> pin.SE3:
        """Pose of the tool frame in the world for one configuration."""
        data = self._scratch.data
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        return data.oMf[self.tool_frame_id].copy()

    def tool_position(self, q) -> np.ndarray:
        """Tool-tip position [m], ``(3,)`` for ``(n,)``, ``(..., 3)`` for ``(..., n)``."""
        q = np.asarray(q, dtype=float)
        flat = q.reshape(-1, self.model.nq)
        out = np.empty((flat.shape[0], 3))
        model, data, fid = self.model, self._scratch.data, self.tool_frame_id
        for k, qk in enumerate(flat):
            pin.forwardKinematics(model, data, qk)
            out[k] = pin.updateFramePlacement(model, data, fid).translation
        return out.reshape(q.shape[:-1] + (3,))

    def tool_jacobian(self, q) -> np.ndarray:
        """6 x n Jacobian of the tool frame, LOCAL_WORLD_ALIGNED (linear rows first)."""
        q = np.asarray(q, dtype=float)
        J = pin.computeFrameJacobian(self.model, self._scratch.data, q, self.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return np.reshape(J, (6, self.model.nv))  # eigenpy returns a 6x1 Jacobian as (6,)

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    def summary(self, q=None, posture: str | None = None) -> str:
        """A human-readable table of joints, drives and friction, and M, g, the tool at posture ``q``.

        ``q`` defaults to the neutral posture; ``posture`` names it in the text.
        """
        lines = [f"{self.model.name}: {self.nv} driven joints, tool frame {self.tool_frame!r}"]
        head = f"{'joint':<14}{'N':>7}{'J_m':>10}{'N2Jm':>9}{'R':>7}{'L':>9}{'K_t':>8}{'U_max':>7}{'b_v':>7}{'F_c':>6}{'F_s':>6}"
        lines.append(head)
        for n, d, f in zip(self.joint_names, self.drives, self.frictions):
            lines.append(
                f"{n:<14}{d.gear_ratio:>7g}{d.rotor_inertia:>10.2e}{d.armature:>9.4f}"
                f"{d.resistance:>7g}{d.inductance:>9.2e}{d.torque_constant:>8g}{d.voltage_limit:>7g}"
                f"{f.viscous:>7g}{f.coulomb:>6g}{f.static:>6g}"
            )
        q = self.neutral() if q is None else np.asarray(q, dtype=float)
        at = f"q = {np.array2string(q, precision=4)}" + (f" ({posture})" if posture else " (the neutral posture)")
        lines.append(f"posture {at}")
        lines.append(f"mass matrix M(q) (with armature):\n{np.array2string(self.mass_matrix(q), precision=4)}")
        lines.append(f"gravity torque g(q) [N m]: {np.array2string(self.gravity(q), precision=4)}")
        lines.append(f"tool position at q [m]: {np.array2string(self.tool_position(q), precision=4)}")
        return "\n".join(lines)


def load_robot(path: str | Path, tool_frame: str = "tool", drives: DriveSpec = None,
               locked_joints: Sequence[str] | Mapping[str, float] | None = None,
               friction: Friction | Mapping[str, Friction] | None = None,
               package_dirs: Sequence[str] | None = None, sim_settings: SimSettings | None = None,
               drive_label: str = "given", xacro_args: Mapping[str, str] | None = None,
               xacro: bool | None = None) -> Robot:
    """:meth:`Robot.from_urdf` (kept as a function: the scenario and the paper's tools call it)."""
    return Robot.from_urdf(path, tool_frame, drives, locked_joints, friction, package_dirs, sim_settings,
                           xacro_args, drive_label, xacro)


def rebuild_robot(path, tool_frame, drives, locked, frictions, package_dirs, sim_settings=None,
                  xacro_args=None, xacro=None) -> Robot:
    """A pickled Robot's recipe, rebuilt (the target of ``Robot.__reduce__``)."""
    return load_robot(path, tool_frame=tool_frame, drives=drives, locked_joints=locked or None,
                      friction=frictions, package_dirs=package_dirs, sim_settings=sim_settings,
                      xacro_args=xacro_args, xacro=xacro)


def load_paper_arm(**kwargs) -> Robot:
    """The paper's three-axis planar arm, from the bundled ``paper_arm.urdf``."""
    return load_robot(paper_arm_urdf(), tool_frame="tool", **kwargs)
