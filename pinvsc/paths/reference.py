"""Tool-space references: a straight tool-tip line, its timing, and IK.

A reference is built in two steps, as in textbook trajectory planning:

1. the *path*: the tool tip on the segment ``x(s) = start + s (end - start)``,
   ``s`` in [0, 1], with a constant tool orientation (``"hold"``) or the
   position alone (``"free"``, :data:`ORIENTATIONS`), solved by inverse
   kinematics at ``n_knots`` values of ``s`` (Pinocchio's frame Jacobian,
   damped least squares, warm-started along the path), with the path
   tangent ``q'(s) = J^+ x'(s)``;
2. the *timing*: ``s = s(t / T)`` with a trapezoidal-velocity or quintic
   profile over the duration ``T``.

Joint references follow by the chain rule, ``q_r(t) = q(s(t))``,
``qd_r = q'(s) ds/dt``, ``qdd_r = q''(s) (ds/dt)^2 + q'(s) d2s/dt2``, and the
motor references are ``theta_r = N q_r``. Because velocity scales with
``1/T`` and acceleration with ``1/T^2``, the shortest duration the joint
limits allow is found in closed form (:func:`shortest_duration`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicHermiteSpline

from pinvsc import checks
from pinvsc.errors import ChoiceError, ParameterError, TrajectoryError
from pinvsc.model.robot import Robot

PROFILES = ("trapezoid", "quintic")
# The tool orientation along a path: "hold" keeps the start's (or the given
# rotation), "free" solves the position alone and lets the orientation follow
# (arms with fewer than 6 moving joints). The one list of choices.
ORIENTATIONS = ("hold", "free")
# IK acceptance, each residual in its unit (the solve itself iterates towards 1e-10):
IK_POSITION_SHARE = 1e-7  # position tolerance, of the line's length
IK_POSITION_FLOOR = 1e-9  # [m] at least
IK_ROTATION_TOL = 1e-6  # [rad]
STALL_STEP = 1e-13  # [rad] an IK step this small ends the solve (it has stalled)
REFINE_ITERS = 10  # Gauss-Newton steps of the tolerance-weighted solve of a missed held point
# The hold phase: after its duration a reference stays at its end point for
# `hold` seconds, so that a run shows what the gains do once the arm stops
# (docs/simulation.md, "The hold phase"). Default for any path but the paper's:
HOLD_MIN = 1.0  # [s]
HOLD_SHARE = 0.25  # of the path's duration
MAX_HOLD = 1e6  # [s]


def default_hold(duration: float) -> float:
    """The default hold [s] after a path of ``duration`` [s]: max(1 s, 25 % of the duration)."""
    return float(max(HOLD_MIN, HOLD_SHARE * float(duration)))

# Paper values (NOTES.md): A -> B in the vertical plane, Ts = 4.44 s.
PAPER_START = (0.2, 0.0, 0.0)  # world (x, y, z) [m]; paper (x, y) = world (x, z)
PAPER_END = (0.2, 0.0, 0.4)
PAPER_DURATION = 4.44  # [s]
# Elbow-up start guess and a tool pointing straight down (phi = -pi/2).
PAPER_Q0 = (1.23, -2.46, -0.34)
PAPER_TOOL_ANGLE = -np.pi / 2  # q1 + q2 + q3, kept constant along the path [rad]


def time_scaling(tau: np.ndarray, profile: str, blend: float = 0.25):
    """Normalised timing ``s(tau)``, ``ds/dtau``, ``d2s/dtau2`` for tau in [0, 1].

    ``trapezoid``: constant acceleration for the first ``blend`` of the time,
    constant velocity, constant deceleration for the last ``blend``.
    ``quintic``: ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero velocity and
    acceleration at both ends).
    """
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    if profile == "quintic":
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        sd = 30 * tau**2 * (1 - tau) ** 2
        sdd = 60 * tau * (1 - tau) * (1 - 2 * tau)
        return s, sd, sdd
    if profile == "trapezoid":
        if not 0 < blend <= 0.5:
            raise ParameterError(f"blend={blend!r} must be in (0, 0.5] (fraction of the duration)")
        vmax = 1.0 / (1.0 - blend)
        amax = vmax / blend
        s = np.where(
            tau < blend,
            0.5 * amax * tau**2,
            np.where(tau <= 1 - blend, 0.5 * amax * blend**2 + vmax * (tau - blend),
                     1.0 - 0.5 * amax * (1 - tau) ** 2),
        )
        sd = np.where(tau < blend, amax * tau, np.where(tau <= 1 - blend, vmax, amax * (1 - tau)))
        sdd = np.where(tau < blend, amax, np.where(tau <= 1 - blend, 0.0, -amax))
        return s, sd, sdd
    raise ChoiceError("profile", profile, PROFILES)


def _solve_ik(arm: Robot, target: pin.SE3, q_start: np.ndarray, position_only: bool,
              tol: float = 1e-10, iters: int = 200, damping: float = 1e-8, rotation_weight: float = 1.0):
    """Damped least squares IK of the tool frame; returns (q, residual norm).

    ``rotation_weight`` scales the rotation rows [m/rad] (1: metres and
    radians alike, as the path's IK has always done).
    """
    model, data, fid = arm.model, arm.model.createData(), arm.tool_frame_id
    q = q_start.copy()
    err = np.inf
    for _ in range(iters):
        pin.forwardKinematics(model, data, q)
        oMf = pin.updateFramePlacement(model, data, fid)
        J = np.reshape(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED), (6, model.nv))
        e = np.concatenate([target.translation - oMf.translation,
                            pin.log3(target.rotation @ oMf.rotation.T)])
        if position_only:
            e, J = e[:3], J[:3]
        elif rotation_weight != 1.0:
            e, J = e * _row_weights(rotation_weight), J * _row_weights(rotation_weight)[:, None]
        err = np.linalg.norm(e)
        if err < tol:
            break
        dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(J.shape[0]), e)
        step = np.linalg.norm(dq)
        if step < STALL_STEP:  # a least-squares optimum short of the target: more steps do not move
            break
        if step > 0.5:  # keep Newton steps local: the path is followed, not jumped
            dq *= 0.5 / step
        q = pin.integrate(model, q, dq)
    return q, err


def _row_weights(rotation_weight: float) -> np.ndarray:
    return np.array([1.0, 1.0, 1.0, rotation_weight, rotation_weight, rotation_weight])


def position_tolerance(length: float) -> float:
    """The IK's position acceptance [m] on a line of ``length`` [m]: 1e-7 of it, at least 1e-9 m."""
    return max(IK_POSITION_SHARE * float(length), IK_POSITION_FLOOR)


def ik_residuals(arm: Robot, target: pin.SE3, q) -> tuple[float, float]:
    """``(position [m], rotation [rad])`` residuals of the tool frame at ``q`` against ``target``."""
    pose = arm.tool_pose(q)
    return (float(np.linalg.norm(target.translation - pose.translation)),
            float(np.linalg.norm(pin.log3(target.rotation @ pose.rotation.T))))


def _solve_point(arm: Robot, target: pin.SE3, q, orientation: str, pos_tol: float):
    """IK of one path point, accepted on its residuals in units: ``(q, position [m], rotation [rad], ok)``.

    A held orientation the first solve misses (e.g. a 5-joint arm whose
    rounded URDF angles tilt its plane by a few microradians) is solved
    again with the rows weighted by their tolerances, so that the miss goes
    where the tolerance is; a point the first solve reaches is not touched.
    """
    free = orientation == "free"
    q, _ = _solve_ik(arm, target, q, position_only=free)
    pos, rot = ik_residuals(arm, target, q)
    if not free and (pos > pos_tol or rot > IK_ROTATION_TOL):
        q2, _ = _solve_ik(arm, target, q, position_only=False, iters=REFINE_ITERS,
                          rotation_weight=pos_tol / IK_ROTATION_TOL)
        pos2, rot2 = ik_residuals(arm, target, q2)
        if max(pos2 / pos_tol, rot2 / IK_ROTATION_TOL) < max(pos / pos_tol, rot / IK_ROTATION_TOL):
            q, pos, rot = q2, pos2, rot2
    return q, pos, rot, pos <= pos_tol and (free or rot <= IK_ROTATION_TOL)


@dataclass(frozen=True)
class Reference:
    """A timed tool-tip reference with its joint and motor references.

    Attributes:
        start, end: tool-tip line end points in the world [m], ``(3,)``.
        duration: T [s] of the path.
        hold: seconds after the path during which the reference stays at
            its end point (the simulated horizon is ``duration + hold``).
        profile: ``"trapezoid"`` or ``"quintic"``; ``blend`` for trapezoid.
        rotation: the constant tool orientation, ``(3, 3)`` (orientation
            ``"free"``: the tool's at the start, which the path does not hold).
        s_knots: path parameter at the IK knots, ``(S,)``.
        q_knots, dq_ds_knots: joint path and its tangent at the knots, ``(S, n)``.
        gear_ratio: N per joint, for motor references ``theta = N q``.
        orientation: ``"hold"`` (the tool keeps ``rotation`` all along) or
            ``"free"`` (position-only IK: the orientation follows), :data:`ORIENTATIONS`.
    """

    start: np.ndarray
    end: np.ndarray
    duration: float
    profile: str
    blend: float
    rotation: np.ndarray
    s_knots: np.ndarray
    q_knots: np.ndarray
    dq_ds_knots: np.ndarray
    gear_ratio: np.ndarray
    hold: float = 0.0
    orientation: str = "hold"
    # Derived arrays keyed by what they depend on (e.g. the tool-position
    # expansion at the recorded instants), so that repeated simulations of
    # one reference, as an optimiser makes, compute them once.
    cache: dict = field(default_factory=dict, compare=False, repr=False)

    def __getstate__(self):
        state = dict(self.__dict__)
        state["cache"] = {}
        return state

    def __setstate__(self, state):
        state.setdefault("hold", 0.0)  # pickles made before the hold phase
        state.setdefault("orientation", "hold")  # and before the free orientation
        self.__dict__.update(state)

    @property
    def horizon(self) -> float:
        """The simulated time [s]: the path and its hold."""
        return self.duration + self.hold

    def with_hold(self, hold: float) -> "Reference":
        """The same path and timing with another hold [s]."""
        from dataclasses import replace

        return replace(self, hold=checks.real("hold", hold, 0.0, MAX_HOLD, unit="s"), cache={})

    def _spline(self):
        return CubicHermiteSpline(self.s_knots, self.q_knots, self.dq_ds_knots, axis=0)

    def sample(self, t: np.ndarray):
        """Reference at times ``t`` (``(T,)``), held at the end after ``duration``.

        Returns:
            dict with ``t`` ``(T,)``, ``x`` tool position ``(T, 3)``, ``xd``
            ``(T, 3)``, ``q``, ``qd``, ``qdd`` ``(T, n)``, ``theta``,
            ``theta_d`` (motor angles and speeds, ``(T, n)``).
        """
        t = np.asarray(t, dtype=float)
        tau = t / self.duration
        s, sd, sdd = time_scaling(tau, self.profile, self.blend)
        after = tau > 1.0
        sd = np.where(after, 0.0, sd) / self.duration
        sdd = np.where(after, 0.0, sdd) / self.duration**2
        spl = self._spline()
        q = spl(s)
        dq = spl(s, 1)
        ddq = spl(s, 2)
        qd = dq * sd[:, None]
        qdd = ddq * sd[:, None] ** 2 + dq * sdd[:, None]
        delta = self.end - self.start
        return {
            "t": t,
            "x": self.start + s[:, None] * delta,
            "xd": sd[:, None] * delta,
            "q": q,
            "qd": qd,
            "qdd": qdd,
            "theta": q * self.gear_ratio,
            "theta_d": qd * self.gear_ratio,
        }

    def normalized_peaks(self, n: int = 2001):
        """Per-joint peaks of |dq/dtau| and |d2q/dtau2| for T = 1 (see module doc)."""
        tau = np.linspace(0.0, 1.0, n)
        s, sd, sdd = time_scaling(tau, self.profile, self.blend)
        spl = self._spline()
        dq, ddq = spl(s, 1), spl(s, 2)
        vel = np.abs(dq * sd[:, None]).max(axis=0)
        acc = np.abs(ddq * sd[:, None] ** 2 + dq * sdd[:, None]).max(axis=0)
        return vel, acc

    def check_limits(self, arm: Robot, acceleration_limits=None, n: int = 2001) -> None:
        """Raise :class:`TrajectoryError` naming the joint and time of a violated limit."""
        t = np.linspace(0.0, self.duration, n)
        r = self.sample(t)
        checks = [("position", r["q"], arm.lower_limits, arm.upper_limits)]
        vl = arm.velocity_limits
        checks.append(("velocity", r["qd"], -vl, vl))
        if acceleration_limits is not None:
            al = np.broadcast_to(np.asarray(acceleration_limits, float), (arm.nv,))
            checks.append(("acceleration", r["qdd"], -al, al))
        for what, values, lo, hi in checks:
            bad = (values < lo - 1e-12) | (values > hi + 1e-12)
            if bad.any():
                k, j = np.argwhere(bad)[0]
                raise TrajectoryError(
                    f"joint {arm.joint_names[j]!r} exceeds its {what} limit "
                    f"[{lo[j]:.4g}, {hi[j]:.4g}] at t = {t[k]:.3f} s (value {values[k, j]:.4g}); "
                    f"a longer duration (see pinvsc.shortest_duration) or another path is needed"
                )


def _path_rotation(arm: Robot, start, q_guess, rotation, orientation, pos_tol):
    """The orientation of a path: the given one ("hold"), else the tool's at the start point reached from the guess."""
    if rotation is not None and orientation == "hold":
        return checks.rotation("rotation", rotation)
    q_first, _ = _solve_ik(arm, pin.SE3(np.eye(3), start), q_guess, position_only=True)
    err = float(np.linalg.norm(start - arm.tool_position(q_first)))
    if err > pos_tol:
        raise TrajectoryError(
            f"the start point {start.tolist()} is not reachable by the tool frame "
            f"{arm.tool_frame!r} (IK residual {err:.3g} m at t = 0, tolerance {pos_tol:.3g} m)"
        )
    return arm.tool_pose(q_first).rotation


def _unreachable(point, s, pos, rot, pos_tol, orientation) -> TrajectoryError:
    held = orientation == "hold"
    return TrajectoryError(
        f"the tool path leaves the workspace: point {np.round(point, 6).tolist()} "
        f"(s = {s:.3f} along the line) is not reachable "
        + ("with the tool orientation kept constant" if held else "by the tool (orientation free)")
        + f" (IK residuals: position {pos:.3g} m, tolerance {pos_tol:.3g} m; rotation {rot:.3g} rad"
        + (f", tolerance {IK_ROTATION_TOL:.3g} rad)" if held else ", not held)")
    )


def _joint_path(arm: Robot, start, end, q0, rotation, n_knots, orientation="hold"):
    """IK along the line: joint knots, tangents and the orientation used (the start's when free)."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    q_guess = arm.neutral() if q0 is None else checks.array("q0", q0, (arm.model.nq,), what="numbers (joint angles)")
    pos_tol = position_tolerance(np.linalg.norm(end - start))
    rotation = _path_rotation(arm, start, q_guess, rotation, orientation, pos_tol)
    rows = slice(0, 3) if orientation == "free" else slice(0, 6)
    s_knots = np.linspace(0.0, 1.0, n_knots)
    q_knots = np.empty((n_knots, arm.nv))
    dq_knots = np.empty((n_knots, arm.nv))
    twist = np.concatenate([end - start, np.zeros(3)])[rows]
    q = q_guess
    sigma_ref = None
    for i, s in enumerate(s_knots):
        point = start + s * (end - start)
        q, pos, rot, ok = _solve_point(arm, pin.SE3(rotation, point), q, orientation, pos_tol)
        if not ok:
            raise _unreachable(point, s, pos, rot, pos_tol, orientation)
        J = arm.tool_jacobian(q)[rows]
        sv = np.linalg.svd(J, compute_uv=False)
        rank = int(np.sum(sv > 1e-9 * sv[0]))
        if sigma_ref is None:
            sigma_ref = (rank, sv[rank - 1] / sv[0])
        elif rank < sigma_ref[0] or sv[sigma_ref[0] - 1] / sv[0] < 1e-3 * sigma_ref[1]:
            raise TrajectoryError(
                f"the tool path crosses a singularity near point {np.round(point, 6).tolist()} "
                f"(s = {s:.3f} along the line): the tool Jacobian loses rank there"
            )
        q_knots[i] = q
        dq_knots[i] = np.linalg.lstsq(J, twist, rcond=None)[0]
    if orientation == "free":
        rotation = arm.tool_pose(q_knots[0]).rotation
    return s_knots, q_knots, dq_knots, rotation


MAX_KNOTS = 100_000  # IK knots along a line (each is one IK solve)
MAX_DURATION = 1e9  # [s] (about 30 years): beyond, the timing's 1/T^2 arithmetic overflows


def _check_line_args(arm, profile, blend, n_knots, acceleration_limits, check) -> int:
    """Check the arguments of :func:`line_reference` but the points; return ``n_knots`` as an int."""
    if not isinstance(arm, Robot):
        raise ParameterError(f"arm must be a pinvsc.Robot (e.g. pinvsc.load_paper_arm()), got {type(arm).__name__}")
    if not isinstance(profile, str) or profile not in PROFILES:
        raise ChoiceError("profile", profile, PROFILES)
    if profile == "trapezoid":
        checks.real("blend", blend, 0.0, 0.5, lo_open=True, unit="fraction of the duration")
    else:
        checks.real("blend", blend)
    n_knots = checks.whole("n_knots", n_knots, 2, MAX_KNOTS)
    if acceleration_limits is not None:
        al = checks.array("acceleration_limits", acceleration_limits, what="joint accelerations [rad/s^2]")
        if al.ndim > 1 or al.size not in (1, arm.nv) or np.any(al <= 0):
            raise ParameterError(f"acceleration_limits={acceleration_limits!r} must be one number > 0 or "
                                 f"{arm.nv} (one per joint) [rad/s^2]")
    checks.flag("check", check)
    return n_knots


def line_reference(
    arm: Robot,
    start,
    end,
    duration: float,
    profile: str = "trapezoid",
    blend: float = 0.25,
    q0=None,
    rotation=None,
    n_knots: int = 201,
    acceleration_limits=None,
    check: bool = True,
    hold: float | None = None,
    orientation: str = "hold",
) -> Reference:
    """A straight tool-tip line from ``start`` to ``end`` [m] in ``duration`` [s].

    Args:
        arm: the robot.
        start, end: world positions of the tool tip, ``(3,)`` [m].
        duration: T [s], in (0, 1e9].
        profile: ``"trapezoid"`` (``blend``: accelerating fraction of T) or
            ``"quintic"``.
        q0: IK start guess (selects the arm's posture, e.g. elbow up).
        rotation: constant tool orientation (a 3x3 rotation: orthonormal,
            det +1, within 1e-6); default: the orientation
            the tool has at the start point reached from ``q0``. Ignored
            when ``orientation="free"``.
        n_knots: IK knots along the line, a whole number in [2, 100000].
        acceleration_limits: joint acceleration limits [rad/s^2] to check
            (URDF has none); velocity and position limits are always checked.
        check: check the joint limits (raises :class:`TrajectoryError`).
        hold: seconds the reference stays at ``end`` after ``duration``, in
            [0, 1e6]; default :func:`default_hold` (max(1 s, 25 % of the
            duration)), so that every run shows what the gains do once the arm stops.
        orientation: ``"hold"`` (the tool orientation kept constant, 6-D IK)
            or ``"free"`` (position-only IK, the orientation follows: arms with
            fewer than 6 moving joints). Each IK point is accepted when its
            position residual is at most 1e-7 of the line's length (at least
            1e-9 m) and, when held, its rotation residual at most 1e-6 rad;
            else :class:`TrajectoryError` names s and both residuals.
    """
    n_knots = _check_line_args(arm, profile, blend, n_knots, acceleration_limits, check)
    if not isinstance(orientation, str) or orientation not in ORIENTATIONS:
        raise ChoiceError("orientation", orientation, ORIENTATIONS)
    duration = checks.real("duration", duration, 0.0, MAX_DURATION, lo_open=True, unit="s")
    hold = default_hold(duration) if hold is None else checks.real("hold", hold, 0.0, MAX_HOLD, unit="s")
    start_a, end_a = checks.array("start", start, (3,), what="numbers (a 3D point [m])"), checks.array(
        "end", end, (3,), what="numbers (a 3D point [m])")
    if np.linalg.norm(end_a - start_a) == 0:
        raise ParameterError("start and end are the same point; the line has zero length")
    time_scaling(np.array([0.0]), profile, blend)  # validates blend
    s_knots, q_knots, dq_knots, rot = _joint_path(arm, start_a, end_a, q0, rotation, n_knots,
                                                   orientation)
    ref = Reference(start_a, end_a, duration, profile, blend, rot, s_knots, q_knots, dq_knots,
                    arm.gear_ratios.copy(), hold, orientation)
    if check:
        ref.check_limits(arm, acceleration_limits)
    return ref


def shortest_duration(arm: Robot, start, end, profile: str = "trapezoid", blend: float = 0.25,
                      acceleration_limits=None, **kwargs) -> float:
    """The shortest duration [s] for which the line respects the joint limits.

    With ``q(t) = q(s(t / T))`` the joint velocity scales as ``1/T`` and the
    acceleration as ``1/T^2``, so ``T_min = max_i max(v_i / vmax_i,
    sqrt(a_i / amax_i))`` where ``v_i, a_i`` are the peaks for T = 1.
    """
    checks.keywords("shortest_duration", kwargs, ("q0", "rotation", "n_knots", "orientation"))
    ref = line_reference(arm, start, end, 1.0, profile, blend, check=False, **kwargs)
    vel, acc = ref.normalized_peaks()
    t_min = np.max(vel / arm.velocity_limits)
    if acceleration_limits is not None:
        al = np.broadcast_to(np.asarray(acceleration_limits, float), (arm.nv,))
        t_min = max(t_min, float(np.max(np.sqrt(acc / al))))
    return float(t_min)


def paper_reference(arm: Robot, duration: float = PAPER_DURATION, profile: str = "trapezoid",
                    **kwargs) -> Reference:
    """The paper's line A = (0.2, 0) m -> B = (0.2, 0.4) m in Ts = 4.44 s.

    Elbow up, tool pointing down (``q1 + q2 + q3 = -pi/2``) all along. The
    paper's horizon is [0, Ts]: its criteria and energies end with the path,
    so the hold is 0 unless given (``hold=1.0`` shows what happens after).
    """
    checks.keywords("paper_reference", kwargs, ("blend", "n_knots", "acceleration_limits", "check", "hold"))
    kwargs.setdefault("hold", 0.0)
    rot = pin.utils.rotate("y", -PAPER_TOOL_ANGLE)  # joint axes are -y
    return line_reference(arm, PAPER_START, PAPER_END, duration, profile,
                          q0=np.array(PAPER_Q0), rotation=rot, **kwargs)
