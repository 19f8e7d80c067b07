"""Tool-space references: a path, its timing, and IK to joint and motor references.

A reference is built in two steps, as in textbook trajectory planning:

1. the *path*: a :class:`~pinvsc.paths.protocol.Path` over ``s`` in [0, 1]
   (the straight :class:`~pinvsc.paths.line.Line` of :func:`line_reference`,
   or any shape given to :func:`path_reference`), with a constant tool
   orientation (``"hold"``) or the position alone (``"free"``,
   :data:`ORIENTATIONS`), solved by inverse kinematics at ``n_knots`` values
   of ``s`` (:mod:`pinvsc.paths.ik`), with the path tangent ``q'(s) = J^+ x'(s)``;
2. the *timing*: ``s = s(t / T)`` with a trapezoidal-velocity or quintic
   profile over the duration ``T`` (:mod:`pinvsc.paths.timing`).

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
from pinvsc.paths.ik import (IK_POSITION_FLOOR, IK_POSITION_SHARE, IK_ROTATION_TOL, ORIENTATIONS,  # noqa: F401
                             ik_residuals, position_tolerance)
from pinvsc.paths.knots import MAX_KNOTS, joint_path  # noqa: F401 (MAX_KNOTS re-exported)
from pinvsc.paths.line import Line
from pinvsc.paths.protocol import Path
from pinvsc.paths.timing import (HOLD_MIN, HOLD_SHARE, MAX_DURATION, MAX_HOLD, PROFILES,  # noqa: F401 (re-exported)
                                 TIMED, default_hold, time_scaling)


# Paper values (NOTES.md): A -> B in the vertical plane, Ts = 4.44 s.
PAPER_START = (0.2, 0.0, 0.0)  # world (x, y, z) [m]; paper (x, y) = world (x, z)
PAPER_END = (0.2, 0.0, 0.4)
PAPER_DURATION = 4.44  # [s]
# Elbow-up start guess and a tool pointing straight down (phi = -pi/2).
PAPER_Q0 = (1.23, -2.46, -0.34)
PAPER_TOOL_ANGLE = -np.pi / 2  # q1 + q2 + q3, kept constant along the path [rad]



@dataclass(frozen=True)
class Reference:
    """A timed tool-tip reference with its joint and motor references.

    Attributes:
        start, end: the tool-tip path's end points in the world [m], ``(3,)``.
        duration: T [s] of the path.
        hold: seconds after the path during which the reference stays at
            its end point (the simulated horizon is ``duration + hold``).
        profile: ``"trapezoid"`` or ``"quintic"``; ``blend`` for trapezoid;
            ``"timed"`` for a path with its own times (``s = t / T``).
        rotation: the constant tool orientation, ``(3, 3)`` (orientation
            ``"free"``: the tool's at the start, which the path does not hold;
            ``"follow"``: the path's at its start).
        s_knots: path parameter at the IK knots, ``(S,)``.
        q_knots, dq_ds_knots: joint path and its tangent at the knots, ``(S, n)``.
        gear_ratio: N per joint, for motor references ``theta = N q``.
        orientation: ``"hold"`` (the tool keeps ``rotation`` all along),
            ``"follow"`` (the path's rotations ``R(s)``) or ``"free"``
            (position-only IK: the orientation follows), :data:`ORIENTATIONS`.
        path: the :class:`~pinvsc.paths.protocol.Path` the tool follows
            (default: the :class:`~pinvsc.paths.line.Line` from ``start`` to ``end``).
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
    path: Path | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.path is None:
            object.__setattr__(self, "path", Line(self.start, self.end))

    def __getstate__(self):
        state = dict(self.__dict__)
        state["cache"] = {}
        return state

    def __setstate__(self, state):
        state.setdefault("hold", 0.0)  # pickles made before the hold phase
        state.setdefault("orientation", "hold")  # and before the free orientation
        if state.get("path") is None:  # and before the Path protocol
            state["path"] = Line(state["start"], state["end"])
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
        return {
            "t": t,
            "x": self.path.position(s),
            "xd": sd[:, None] * self.path.tangent(s),
            "R": self.rotations(s),
            "q": q,
            "qd": qd,
            "qdd": qdd,
            "theta": q * self.gear_ratio,
            "theta_d": qd * self.gear_ratio,
        }

    def rotations(self, s) -> np.ndarray:
        """The reference tool rotation at path parameters ``s`` (``(S,)``), ``(S, 3, 3)``: the path's
        ``R(s)`` when followed, else the constant :attr:`rotation` (with ``"free"`` only the start's:
        the orientation is not a reference then)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if self.orientation == "follow":
            return np.asarray(self.path.rotation(s), dtype=float).reshape(len(s), 3, 3)
        return np.broadcast_to(self.rotation, (len(s), 3, 3)).copy()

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
    n_knots, duration, hold = _check_reference_args(arm, profile, blend, n_knots, acceleration_limits, check,
                                                     orientation, duration, hold)
    return path_reference(arm, Line(start, end), duration, profile, blend, q0, rotation, n_knots,
                          acceleration_limits, check, hold, orientation)


def _check_reference_args(arm, profile, blend, n_knots, acceleration_limits, check, orientation, duration, hold):
    """The checks every reference makes but the path's: ``(n_knots, duration, hold)`` as numbers."""
    n_knots = _check_line_args(arm, profile, blend, n_knots, acceleration_limits, check)
    if not isinstance(orientation, str) or orientation not in ORIENTATIONS:
        raise ChoiceError("orientation", orientation, ORIENTATIONS)
    duration = checks.real("duration", duration, 0.0, MAX_DURATION, lo_open=True, unit="s")
    hold = default_hold(duration) if hold is None else checks.real("hold", hold, 0.0, MAX_HOLD, unit="s")
    return n_knots, duration, hold


def _check_path(path, orientation, duration, profile):
    """``(orientation, duration, profile)`` of a path: its defaults filled, a timed path's own times taken."""
    if not isinstance(path, Path):
        raise ParameterError(f"path must be a pinvsc.paths.Path (e.g. pinvsc.paths.Line(start, end), Waypoints, "
                             f"Circle, Poses, JointTrajectory), got {type(path).__name__}")
    if orientation is None:
        orientation = "follow" if path.oriented else "hold"
    if path.joint_space and orientation != "follow":
        raise ParameterError(f"orientation={orientation!r}: a joint trajectory's tool orientation is its own "
                             "(the forward kinematics of its rows); use 'follow' or leave it out")
    if path.duration is None:
        if duration is None:
            raise ParameterError("duration is needed for an untimed path: seconds, or 'shortest' "
                                 "(the shortest the joint limits allow)")
        return orientation, duration, "trapezoid" if profile is None else profile
    if profile not in (None, TIMED):
        raise ParameterError(f"profile={profile!r}: the {path.kind} path is timed (its rows have times) and is "
                             "followed at them; leave profile out, or give the rows without times")
    if duration is not None and not (checks.is_real(duration) and abs(float(duration) - path.duration)
                                     <= 1e-9 * max(1.0, path.duration)):
        raise ParameterError(f"duration={duration!r}: the {path.kind} path is timed, its times last "
                             f"{path.duration:g} s; leave duration out")
    return orientation, path.duration, TIMED


def path_reference(arm: Robot, path: Path, duration=None, profile: str | None = None, blend: float = 0.25,
                   q0=None, rotation=None, n_knots: int = 201, acceleration_limits=None, check: bool = True,
                   hold: float | None = None, orientation: str | None = None) -> Reference:
    """The tool on ``path`` (a :class:`~pinvsc.paths.protocol.Path`) in ``duration`` [s].

    The arguments but ``path`` are :func:`line_reference`'s, with these defaults:

    * ``duration``: seconds, or ``"shortest"`` (the shortest the joint
      limits allow, :func:`shortest_duration`); a timed path (poses with
      times, joint rows) takes its own times: leave it out.
    * ``profile``: ``"trapezoid"``; a timed path is followed at its times
      (``"timed"``) and takes none.
    * ``orientation``: ``"follow"`` (the path's ``R(s)``) for a path that
      prescribes the tool's orientation (``Poses``, ``JointTrajectory``),
      else ``"hold"`` (``rotation``, else the tool's at the start).

    ``line_reference(arm, a, b, T)`` is ``path_reference(arm, Line(a, b), T)``.
    """
    orientation, duration, profile = _check_path(path, orientation, duration, profile)
    shortest, hold_given = isinstance(duration, str) and duration == "shortest", hold is not None
    timed = profile == TIMED
    n_knots, duration, hold = _check_reference_args(arm, "trapezoid" if timed else profile, blend, n_knots,
                                                     acceleration_limits, check, orientation,
                                                     1.0 if shortest else duration, hold)
    time_scaling(np.array([0.0]), profile, blend)  # validates blend
    s_knots, q_knots, dq_knots, rot = joint_path(arm, path, q0, rotation, n_knots, orientation)
    start, end = (np.array(path.position(s), dtype=float) for s in (0.0, 1.0))
    if isinstance(path, Line):
        start, end = path.start, path.end  # the line's own points, bit for bit
    ref = Reference(start, end, duration, profile, blend, rot, s_knots, q_knots, dq_knots,
                    arm.gear_ratios.copy(), hold, orientation, path=path)
    if shortest:
        from dataclasses import replace

        duration = _peak_duration(ref, arm, acceleration_limits)
        ref = replace(ref, duration=duration, hold=hold if hold_given else default_hold(duration))
    if check:
        ref.check_limits(arm, acceleration_limits)
    return ref


def _peak_duration(ref: Reference, arm: Robot, acceleration_limits) -> float:
    """The shortest duration of ``ref``'s path and profile under the joint limits (module doc)."""
    vel, acc = ref.normalized_peaks()
    t_min = np.max(vel / arm.velocity_limits)
    if acceleration_limits is not None:
        al = np.broadcast_to(np.asarray(acceleration_limits, float), (arm.nv,))
        t_min = max(t_min, float(np.max(np.sqrt(acc / al))))
    return float(t_min)


def shortest_duration(arm: Robot, start, end=None, profile: str = "trapezoid", blend: float = 0.25,
                      acceleration_limits=None, **kwargs) -> float:
    """The shortest duration [s] for which the path respects the joint limits.

    ``start`` is a :class:`~pinvsc.paths.protocol.Path` (``end`` left out),
    or the line's start point with ``end`` its end. With ``q(t) = q(s(t / T))``
    the joint velocity scales as ``1/T`` and the acceleration as ``1/T^2``,
    so ``T_min = max_i max(v_i / vmax_i, sqrt(a_i / amax_i))`` where ``v_i,
    a_i`` are the peaks for T = 1.
    """
    checks.keywords("shortest_duration", kwargs, ("q0", "rotation", "n_knots", "orientation"))
    if isinstance(start, Path):
        if end is not None:
            raise ParameterError("shortest_duration(arm, path): a path takes no end point")
        if start.duration is not None:
            raise ParameterError(f"the {start.kind} path is timed (its times last {start.duration:g} s): "
                                 "it has no shortest duration")
        ref = path_reference(arm, start, 1.0, profile, blend, check=False, **kwargs)
    else:
        ref = line_reference(arm, start, end, 1.0, profile, blend, check=False, **kwargs)
    return _peak_duration(ref, arm, acceleration_limits)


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
