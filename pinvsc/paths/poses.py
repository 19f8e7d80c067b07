"""Paths given as data: a list of tool poses, or joint rows, each timed or not.

``Poses``: positions and unit quaternions ``(w, x, y, z)``, in code or from a
CSV with the header ``t,x,y,z,qw,qx,qy,qz`` (``t`` optional). The position
runs through the poses on a cubic spline and the orientation on scipy's
``RotationSpline`` (both twice differentiable), over a parameter ``u``: the
poses' times when timed (the spline then starts and ends at rest in
position), else the cumulative distance ``|dp| + POSE_LENGTH |d angle|``
between poses, so that a pure turn in place is a path too. ``s = u / u_end``.

``JointTrajectory``: joint positions at times (CSV header ``t,<joint>,...``,
the arm's joint names or ``q1..qn`` in the arm's order), a clamped cubic
spline in joint space (at rest at both ends); its tool path is the forward
kinematics of that spline (no IK), bound to the arm by
:func:`pinvsc.path_reference`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from pinvsc import checks
from pinvsc.errors import ParameterError
from pinvsc.paths.protocol import Path
from pinvsc.paths.tables import check_times, read_table

POSE_LENGTH = 0.1  # [m per rad]: a turn's share of the distance between untimed poses (1 deg ~ 1.75 mm)
QUATERNION_TOL = 1e-3  # |norm - 1| accepted (and normalised); a quaternion further off is refused
POSE_HEADER = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")


def _row(file: str, i: int) -> str:
    return f"line {i + 2} of {file!r}" if file else f"row {i}"


def _unit_quaternions(quaternions, n: int, file: str) -> np.ndarray:
    quat = checks.array("quaternions", quaternions, what="unit quaternions (w, x, y, z)")
    if quat.shape != (n, 4):
        raise ParameterError(f"quaternions has shape {quat.shape}; give one (w, x, y, z) per position: ({n}, 4)",
                             name='quaternions')
    norm = np.linalg.norm(quat, axis=1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > QUATERNION_TOL)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"the quaternion of pose {_row(file, i)} has norm {norm[i]:.6g}; a rotation is a "
                             f"unit quaternion (norm 1 within {QUATERNION_TOL:g}) (w, x, y, z)", name='quaternions')
    return quat / norm[:, None]


def _check_distinct(u: np.ndarray, file: str) -> None:
    same = np.flatnonzero(np.diff(u) <= 1e-12)
    if same.size:
        i = int(same[0])
        raise ParameterError(f"poses {_row(file, i)} and {_row(file, i + 1)} are the same pose "
                             "(same position and orientation); consecutive poses must differ", name='file')


@dataclass(frozen=True, eq=False)
class Poses(Path):
    """Tool poses: ``positions`` ``(N, 3)`` [m], ``quaternions`` ``(N, 4)`` (w, x, y, z), ``times`` ``(N,)`` [s] or None.

    ``file``: the CSV it was read from ("" if none), named by errors.
    """

    positions: np.ndarray
    quaternions: np.ndarray
    times: np.ndarray | None = None
    file: str = ""
    kind = "poses"
    oriented = True

    def __post_init__(self) -> None:
        p = checks.array("positions", self.positions, what="[x, y, z] positions [m]")
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
            raise ParameterError(f"positions has shape {p.shape}; give at least 2 poses, each [x, y, z] [m]",
                                 name='positions')
        quat = _unit_quaternions(self.quaternions, len(p), self.file)
        rots = Rotation.from_quat(quat[:, [1, 2, 3, 0]])
        if self.times is not None:
            t = checks.array("times", self.times, (len(p),), what="times [s], one per pose")
            u = check_times(t - t[0], "times", 2 if self.file else None)
            object.__setattr__(self, "times", t)
        else:
            turn = (rots[:-1].inv() * rots[1:]).magnitude()
            u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1) + POSE_LENGTH * turn)])
            _check_distinct(u, self.file)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "quaternions", quat)
        bc = "clamped" if self.times is not None else ("natural" if len(p) > 2 else "not-a-knot")
        spline = CubicSpline(u, p, bc_type=bc) if len(p) > 2 or self.times is not None else None
        object.__setattr__(self, "_fit", (u, spline, RotationSpline(u, rots)))

    @classmethod
    def from_csv(cls, file) -> Poses:
        """Poses from a CSV with the header ``t,x,y,z,qw,qx,qy,qz`` (``t`` optional), one pose per line."""
        header, values = read_table(file, "poses")
        if tuple(header) not in (POSE_HEADER, POSE_HEADER[1:]):
            raise ParameterError(f"poses file {str(file)!r}: header {','.join(header)!r}; expected "
                                 f"{','.join(POSE_HEADER)!r} (t optional: {','.join(POSE_HEADER[1:])!r})", name='file')
        if len(values) < 2:
            raise ParameterError(f"poses file {str(file)!r} has {len(values)} pose(s); a path needs at least 2",
                                 name='file')
        timed = header[0] == "t"
        return cls(values[:, 1:4] if timed else values[:, 0:3], values[:, 4:8] if timed else values[:, 3:7],
                   values[:, 0] if timed else None, file=str(file))

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and all(
            np.array_equal(getattr(self, f), getattr(other, f)) for f in ("positions", "quaternions", "times"))

    __hash__ = None

    @property
    def duration(self) -> float | None:
        return None if self.times is None else float(self.times[-1] - self.times[0])

    def _u(self, s):
        s = np.asarray(s, dtype=float)
        return np.clip(s, 0.0, 1.0) * self._fit[0][-1], self._fit[0][-1]

    def position(self, s):
        u, total = self._u(s)
        if self._fit[1] is None:  # two untimed poses: the segment between them
            w = (u / total)[..., None] if np.ndim(u) else u / total
            return self.positions[0] + w * (self.positions[1] - self.positions[0])
        return self._fit[1](u)

    def tangent(self, s):
        u, total = self._u(s)
        if self._fit[1] is None:
            d = self.positions[1] - self.positions[0]
            return np.broadcast_to(d, np.shape(u) + (3,)).copy() if np.ndim(u) else d
        return self._fit[1](u, 1) * total

    def rotation(self, s):
        u, _ = self._u(s)
        return self._fit[2](u).as_matrix()

    def angular_rate(self, s):
        u, total = self._u(s)
        rot = self._fit[2](u).as_matrix()
        body = self._fit[2](u, 1)  # scipy's rate is in the rotating (tool) frame
        return np.einsum("...ij,...j->...i", rot, body) * total

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())

    def breakpoints(self) -> np.ndarray:
        u = self._fit[0]
        return u[1:-1] / u[-1]

    def where(self, s: float) -> str:
        u = self._fit[0]
        at = float(np.clip(s, 0, 1)) * u[-1]
        i = int(np.clip(np.searchsorted(u, at, side="right") - 1, 0, len(u) - 2))
        word, first = ("line", 2) if self.file else ("row", 0)  # a file's line 1 is its header
        of = f" of {self.file!r}" if self.file else ""
        for k in (i, i + 1):
            if abs(at - u[k]) <= 1e-9 * u[-1]:
                return f"s = {float(s):.3f}, at the pose on {word} {k + first}{of}"
        return f"s = {float(s):.3f}, between the poses on {word}s {i + first} and {i + 1 + first}{of}"


@dataclass(frozen=True, eq=False)
class JointTrajectory(Path):
    """Joint positions ``q`` ``(N, n)`` [rad] at ``times`` ``(N,)`` [s]; ``joint_names``: the columns' joints (None: the arm's order)."""

    times: np.ndarray
    q: np.ndarray
    joint_names: tuple | None = None
    file: str = ""
    kind = "joints"
    oriented = True
    joint_space = True

    def __post_init__(self) -> None:
        q = checks.array("q", self.q, what="joint positions [rad]")
        if q.ndim != 2 or len(q) < 2:
            raise ParameterError(f"q has shape {q.shape}; give at least 2 rows of joint positions (rows, joints)",
                                 name='q')
        t = checks.array("times", self.times, (len(q),), what="times [s], one per row")
        check_times(t, "times", 2 if self.file else None)
        if self.joint_names is not None:
            names = tuple(str(n) for n in self.joint_names)
            if len(names) != q.shape[1]:
                raise ParameterError(f"joint_names has {len(names)} names for {q.shape[1]} columns of q",
                                     name='joint_names')
            object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "_arm", None)

    @classmethod
    def from_csv(cls, file) -> JointTrajectory:
        """Rows ``t,<joint>,...`` [s, rad]: the header names the arm's joints (or ``q1..qn`` in its order)."""
        header, values = read_table(file, "joint trajectory")
        if len(header) < 2 or header[0] != "t":
            raise ParameterError(f"joint trajectory file {str(file)!r}: header {','.join(header)!r}; expected "
                                 "'t,<joint name>,...' (the arm's joint names, or q1,q2,... in its order)", name='file')
        if len(values) < 2:
            raise ParameterError(f"joint trajectory file {str(file)!r} has {len(values)} row(s); at least 2",
                                 name='file')
        generic = header[1:] == [f"q{i + 1}" for i in range(len(header) - 1)]
        return cls(values[:, 0], values[:, 1:], None if generic else tuple(header[1:]), file=str(file))

    def __eq__(self, other) -> bool:
        return (type(other) is type(self) and np.array_equal(self.times, other.times)
                and np.array_equal(self.q, other.q) and self.joint_names == other.joint_names)

    __hash__ = None

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def columns(self, arm) -> np.ndarray:
        """``q`` with its columns in the arm's joint order (checked against the arm)."""
        if self.q.shape[1] != arm.nv:
            raise ParameterError(f"the joint trajectory has {self.q.shape[1]} joint columns; the arm has {arm.nv}: "
                                 f"{', '.join(arm.joint_names)}")
        if self.joint_names is None:
            return self.q
        unknown = [n for n in self.joint_names if n not in arm.joint_names]
        if unknown or len(set(self.joint_names)) != arm.nv:
            raise ParameterError(f"joint trajectory columns {', '.join(unknown) or 'repeat a joint'}: give each of "
                                 f"the arm's joints once: {', '.join(arm.joint_names)} (or q1..q{arm.nv})")
        return self.q[:, [self.joint_names.index(n) for n in arm.joint_names]]

    def joint_knots(self, arm, n_knots: int):
        q = self.columns(arm)
        s = (self.times - self.times[0]) / self.duration
        spline = CubicSpline(s, q, bc_type="clamped")
        object.__setattr__(self, "_arm", arm)
        object.__setattr__(self, "_spline", spline)
        return s, q, spline(s, 1)

    def _bound(self):
        if self._arm is None:
            raise ParameterError("a JointTrajectory's tool path is its forward kinematics: build its reference "
                                 "with pinvsc.path_reference(arm, trajectory) first")
        return self._arm, self._spline

    def _joints(self, s):
        arm, spline = self._bound()
        s = np.asarray(s, dtype=float)
        return arm, np.atleast_2d(spline(np.clip(s, 0.0, 1.0))), np.atleast_2d(spline(np.clip(s, 0.0, 1.0), 1)), s.ndim == 0

    def position(self, s):
        arm, q, _, scalar = self._joints(s)
        p = arm.tool_position(q)
        return p[0] if scalar else p

    def tangent(self, s):
        arm, q, dq, scalar = self._joints(s)
        t = np.stack([arm.tool_jacobian(qi)[:3] @ di for qi, di in zip(q, dq)])
        return t[0] if scalar else t

    def rotation(self, s):
        arm, q, _, scalar = self._joints(s)
        r = np.stack([arm.tool_pose(qi).rotation for qi in q])
        return r[0] if scalar else r

    @property
    def length(self) -> float:
        if self._arm is None:
            return 0.0
        return float(np.linalg.norm(np.diff(self.position(np.linspace(0, 1, 201)), axis=0), axis=1).sum())
