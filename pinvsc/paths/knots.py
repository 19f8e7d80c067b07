"""The IK knots along a path: where they go, how many, and the check that the joint spline stays on the path.

The joint reference is a cubic Hermite spline through IK knots
(:mod:`pinvsc.paths.ik` solves each). The knots are ``n_knots`` evenly
spaced values of ``s`` and the path's breakpoints (a blend's ends, a pose),
so that no spline piece straddles a kink, and as many more as the path needs:

* **its turning.** A path whose tangent turns a lot (a circle of 100 turns)
  gets at least one knot each :data:`KNOT_TURN` of turning, so that each IK
  solve starts near its answer (warm-started from the knot before);
* **the check between knots.** The spline is evaluated half-way between
  every two knots and the tool placed there by forward kinematics; where it
  leaves the path by more than the IK's own tolerance (position
  :func:`~pinvsc.paths.ik.position_tolerance`, orientation
  :data:`~pinvsc.paths.ik.IK_ROTATION_TOL`, or twice what its knots missed
  by), a knot is added there, up to :data:`REFINE_ROUNDS` times and
  :data:`MAX_KNOTS` knots; a path still off then is a
  :class:`~pinvsc.errors.ParameterWarning` saying by how much.

A path that meets the check with its first knots (every path the project
shipped before: the paper's line, init's circle and square) keeps exactly
those knots, so its reference is what it was, bit for bit. A long path shows
its IK's progress (:func:`pinvsc.progress.progress_bar`).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicHermiteSpline

from pinvsc import checks
from pinvsc.errors import ParameterError, ParameterWarning, TrajectoryError
from pinvsc.model.robot import Robot
from pinvsc.paths.ik import IK_ROTATION_TOL, path_rotation, position_tolerance, solve_point, unreachable
from pinvsc.progress import progress_bar

MAX_KNOTS = 100_000  # IK knots along a path (each is one IK solve), n_knots and the added ones
KNOT_TURN = math.pi / 8  # [rad] of the tangent's turning, at most, between two knots (16 knots a circle)
TURN_SAMPLES = 4096  # values of s at which the turning is measured
REFINE_ROUNDS = 12  # rounds of knots added half-way where the spline leaves the path
PROGRESS_KNOTS = 2000  # a path of more knots shows the IK's progress


def path_knots(path, n_knots: int) -> np.ndarray:
    """``n_knots`` evenly spaced values of ``s`` in [0, 1] and the path's breakpoints, sorted, distinct."""
    s = np.union1d(np.linspace(0.0, 1.0, n_knots), np.clip(np.asarray(path.breakpoints(), float), 0.0, 1.0))
    return s[np.concatenate([[True], np.diff(s) > 1e-12])]


def turning(path, samples: int = TURN_SAMPLES) -> float:
    """The angle [rad] the path's tangent turns through, summed between its breakpoints (a kink there
    has a knot already); a zero tangent (a turn in place) adds nothing."""
    s = np.linspace(0.0, 1.0, samples)
    t = np.asarray(path.tangent(s), dtype=float).reshape(samples, 3)
    norm = np.linalg.norm(t, axis=1)
    u = np.divide(t, norm[:, None], out=np.zeros_like(t), where=norm[:, None] > 0)
    angle = np.arccos(np.clip(np.sum(u[1:] * u[:-1], axis=1), -1.0, 1.0))
    angle[(norm[1:] == 0) | (norm[:-1] == 0)] = 0.0
    breaks = np.asarray(path.breakpoints(), float)
    if breaks.size:
        within = np.searchsorted(breaks, s[1:], side="left") == np.searchsorted(breaks, s[:-1], side="right")
        angle = angle[within]
    return float(np.sum(angle[np.isfinite(angle)]))


def initial_knots(path, n_knots: int) -> np.ndarray:
    """:func:`path_knots` with at least one knot each :data:`KNOT_TURN` of the path's turning.

    Raises:
        ParameterError: the turning needs more than :data:`MAX_KNOTS` knots (a path of 1000s of turns).
    """
    needed = math.ceil(turning(path) / KNOT_TURN - 1e-9) + 1
    if needed > MAX_KNOTS:
        raise ParameterError(f"the {path.kind or type(path).__name__} path turns through {turning(path):.4g} rad: "
                             f"it needs {needed} IK knots, more than {MAX_KNOTS}; give fewer turns or split "
                             "the path", name="path")
    return path_knots(path, max(n_knots, needed))


class KnotSolver:
    """IK of the knots of one path: the joints, their tangents ``q'(s) = J^+ x'(s)`` and residuals.

    Args:
        arm, path: the arm and the path; rotation: the held orientation ``(3, 3)``; orientation:
            ``"hold"``, ``"follow"`` or ``"free"``; pos_tol: the IK's position tolerance [m].
    """

    def __init__(self, arm: Robot, path, rotation, orientation: str, pos_tol: float):
        self.arm, self.path, self.rotation, self.orientation, self.pos_tol = arm, path, rotation, orientation, pos_tol
        self.rows = slice(0, 3) if orientation == "free" else slice(0, 6)
        self.sigma_ref = None  # (rank, smallest / largest singular value) at the first knot

    def target(self, s: float):
        R = np.asarray(self.path.rotation(s)) if self.orientation == "follow" else self.rotation
        return pin.SE3(R, self.path.position(s))

    def solve(self, s: float, q_seed):
        """``(q, dq/ds, position residual [m], rotation residual [rad])`` of the knot at ``s``."""
        target = self.target(s)
        q, pos, rot, ok = solve_point(self.arm, target, q_seed, self.orientation, self.pos_tol)
        if not ok:
            raise unreachable(target.translation, self.path.where(s), pos, rot, self.pos_tol, self.orientation)
        J = self.arm.tool_jacobian(q)[self.rows]
        sv = np.linalg.svd(J, compute_uv=False)
        rank = int(np.sum(sv > 1e-9 * sv[0]))
        if self.sigma_ref is None:
            self.sigma_ref = (rank, sv[rank - 1] / sv[0])
        elif rank < self.sigma_ref[0] or sv[self.sigma_ref[0] - 1] / sv[0] < 1e-3 * self.sigma_ref[1]:
            raise TrajectoryError(
                f"the tool path crosses a singularity near point {np.round(target.translation, 6).tolist()} "
                f"({self.path.where(s)}): the tool Jacobian loses rank there"
            )
        rate = self.path.angular_rate(s) if self.orientation == "follow" else np.zeros(3)
        twist = np.concatenate([self.path.tangent(s), rate])[self.rows]
        return q, np.linalg.lstsq(J, twist, rcond=None)[0], pos, 0.0 if self.orientation == "free" else rot

    def solve_all(self, s_knots, q_seeds, chained: bool, progress=None):
        """Every knot of ``s_knots``: ``(q, dq, residuals (S, 2))``; ``chained``: each seeded by the knot
        before (``q_seeds`` the first's), else by its own row of ``q_seeds``."""
        S, n = len(s_knots), self.arm.nv
        q_out, dq_out, res = np.empty((S, n)), np.empty((S, n)), np.empty((S, 2))
        shown = S > PROGRESS_KNOTS if progress is None else progress
        bar = progress_bar(shown, S, f"IK knots along the {self.path.kind or 'path'}")
        q = np.asarray(q_seeds, dtype=float) if chained else None
        for i, s in enumerate(s_knots):
            q, dq_out[i], pos, rot = self.solve(s, q if chained else q_seeds[i])
            q_out[i], res[i] = q, (pos, rot)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        return q_out, dq_out, res

    def off_path(self, s, q, dq, res) -> tuple[np.ndarray, float, float]:
        """The pieces whose middle the spline puts off the path: ``(indices, worst position [m], at s)``."""
        mid = 0.5 * (s[1:] + s[:-1])
        q_mid = CubicHermiteSpline(s, q, dq, axis=0)(mid)
        pos = np.linalg.norm(self.arm.tool_position(q_mid) - np.asarray(self.path.position(mid)).reshape(-1, 3), axis=1)
        rot = np.zeros_like(pos)
        if self.orientation != "free":
            for i, (si, qi) in enumerate(zip(mid, q_mid)):
                rot[i] = np.linalg.norm(pin.log3(self.target(si).rotation @ self.arm.tool_pose(qi).rotation.T))
        knot_pos, knot_rot = np.maximum(res[1:], res[:-1]).T
        bad = (pos > np.maximum(self.pos_tol, 2 * knot_pos)) | (rot > np.maximum(IK_ROTATION_TOL, 2 * knot_rot))
        worst = int(np.argmax(pos))
        return np.flatnonzero(bad), float(pos[worst]), float(mid[worst])


def refine(solver: KnotSolver, s, q, dq, res, progress=None):
    """Knots added half-way where the spline leaves the path (:meth:`KnotSolver.off_path`), round after
    round; a path still off after :data:`REFINE_ROUNDS` rounds, or at :data:`MAX_KNOTS` knots, is a
    :class:`~pinvsc.errors.ParameterWarning` saying by how much."""
    budget = max(MAX_KNOTS, 2 * len(s))
    for _ in range(REFINE_ROUNDS):
        bad, worst, at = solver.off_path(s, q, dq, res)
        if bad.size == 0:
            return s, q, dq
        if len(s) + bad.size > budget:
            break
        mid = 0.5 * (s[bad] + s[bad + 1])
        seeds = CubicHermiteSpline(s, q, dq, axis=0)(mid)  # the spline's joints there: the IK starts next to them
        q_new, dq_new, res_new = solver.solve_all(mid, seeds, chained=False, progress=progress)
        order = np.argsort(np.concatenate([s, mid]), kind="stable")
        s, q, dq, res = (np.concatenate(pair)[order] for pair in ((s, mid), (q, q_new), (dq, dq_new), (res, res_new)))
    else:
        bad, worst, at = solver.off_path(s, q, dq, res)
        if bad.size == 0:
            return s, q, dq
    warnings.warn(f"the joint reference leaves the {solver.path.kind or 'path'} by up to {worst:.3g} m between its "
                  f"{len(s)} IK knots ({solver.path.where(at)}; tolerance {solver.pos_tol:.3g} m): the path turns "
                  "faster than its knots follow; give fewer turns or a shorter path", ParameterWarning, stacklevel=4)
    return s, q, dq


def joint_path(arm: Robot, path, q0, rotation, n_knots, orientation="hold", progress=None):
    """IK along a :class:`~pinvsc.paths.protocol.Path`: joint knots, tangents and the orientation used.

    The orientation is the path's ``R(s)`` with ``"follow"``, else
    ``rotation`` (held), else the tool's at the start (held, or only
    reported when ``"free"``). The knots are :func:`initial_knots`, and more
    where the spline leaves the path (:func:`refine`). A path given in joint
    space (:meth:`~pinvsc.paths.protocol.Path.joint_knots`) needs no IK.
    ``progress``: show the IK's progress (None: for more than
    :data:`PROGRESS_KNOTS` knots).
    """
    given = path.joint_knots(arm, n_knots)
    if given is not None:
        s_knots, q_knots, dq_knots = given
        return s_knots, q_knots, dq_knots, arm.tool_pose(q_knots[0]).rotation
    q_guess = arm.neutral() if q0 is None else checks.array("q0", q0, (arm.model.nq,), what="numbers (joint angles)")
    pos_tol = position_tolerance(path.length)
    rotation = path_rotation(arm, path, q_guess, rotation, orientation, pos_tol)
    solver = KnotSolver(arm, path, rotation, orientation, pos_tol)
    s_knots = initial_knots(path, n_knots)
    q_knots, dq_knots, res = solver.solve_all(s_knots, q_guess, chained=True, progress=progress)
    s_knots, q_knots, dq_knots = refine(solver, s_knots, q_knots, dq_knots, res, progress)
    if orientation == "free":
        rotation = arm.tool_pose(q_knots[0]).rotation
    return s_knots, q_knots, dq_knots, rotation
