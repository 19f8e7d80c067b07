"""Simulation results: traces of K runs, the paper's indices, and plots.

Shapes are batch-first: ``(K, T, n)`` for runs x recorded instants x joints,
``(K, T, 3)`` for tool positions, ``(K,)`` for per-run scalars.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from pinvsc.control import Controller
from pinvsc.model.limits import drive_loads
from pinvsc.sim.integrals import CRITERIA, ROTATION_KEY, criteria, criterion, metric_key  # noqa: F401  (re-exported for older imports)
from pinvsc.sim.kinematics import (TAYLOR_LIMIT, contraction, exact_poses, expanded_error, kinematic_key,
                                   reference_rotations, residuals, rotation_angle, rotation_expansion, tool_expansion)
from pinvsc.paths.reference import Reference
from pinvsc.model.robot import Robot
from pinvsc.control.sensor_base import SensorModel
from pinvsc.sim.settings import POSE_LENGTH, SimSettings

# What every metric of a diverged run reads (criteria, errors, energies, peaks,
# chattering, loads): +inf, so that "smaller is better" never prefers a diverged run.
DIVERGED_VALUE = np.inf


@dataclass
class SimResult:
    """K simulated runs of one arm, reference and controller.

    Shapes are batch-first: ``K`` runs, ``T`` recorded instants, ``n`` joints.

    Attributes:
        arm: the :class:`pinvsc.Robot` simulated.
        reference: the :class:`pinvsc.Reference` followed.
        controller: the controller (all K gain sets).
        sensor: the sensor the controller measured with (a :class:`pinvsc.control.SensorModel`).
        sim_settings: the :class:`pinvsc.SimSettings` of the run (resolved:
            threads, horizon and record period filled in).
        record: ``"full"`` or ``"metrics"``, what was recorded.
        settings (property): ``sim_settings`` as a JSON-ready dict, plus ``record`` and the
            sensor's description (what results files store); derived, never stored twice.
        t: recorded instants [s], ``(T,)``.
        ref: reference at ``t``: ``q`` [rad], ``qd`` [rad/s], ``theta``,
            ``theta_d`` (motor) [rad, rad/s], ``x`` tool position [m] ... ``(T, .)``.
        traces: ``q`` [rad], ``e`` measured motor error [rad], ``voltage``
            applied U_a [V] and, with ``record="full"``, ``qd`` [rad/s],
            ``current`` I_a [A], ``ed`` [rad/s] and the controller's own
            signals (``controller.traces``, e.g. ``sigma``, ``u1``, ``u2``);
            each ``(K, T, n)``. Also reachable as attributes (``res.q``).
        diverged: ``(K,)`` runs whose state left the limits or became NaN.
        diverged_at: ``(K,)`` time of divergence [s] (NaN if none).
        energy_per_motor: eq. (12) per motor [J], ``(K, n)``.
        signed_energy_per_motor: int U I dt per motor [J], ``(K, n)``.
        resistive_loss, friction_loss: int R I^2 dt, int b(qd) qd dt [J], ``(K, n)``.
        peak_voltage [V], saturation_time [s], reversals [-]: ``(K, n)``.
        peak_current: largest ``|I_a|`` per motor [A], ``(K, n)``.
        final_state, initial_state: ``q``, ``qd``, ``current``, each ``(K, n)``.
        wall_time: seconds the simulation took.
        path_accumulators: the kernel's accumulators at the path's end
            (``(N_ACCUMULATORS, K, n)``): the hold's energy and reversals are
            the whole run's minus these.
        path_end_index: the sample at which the path ends (the hold begins).

    Derived, computed on first use: :attr:`tool` (tool positions), :attr:`ew`
    (eq. 11), :attr:`er` (the tool orientation error), :attr:`ep` (the pose
    error); :meth:`metrics` (every index).
    """

    arm: Robot
    reference: Reference
    controller: Controller
    sensor: SensorModel
    sim_settings: SimSettings
    record: str
    t: np.ndarray
    ref: dict
    traces: dict
    diverged: np.ndarray
    diverged_at: np.ndarray
    energy_per_motor: np.ndarray
    signed_energy_per_motor: np.ndarray
    resistive_loss: np.ndarray
    friction_loss: np.ndarray
    peak_voltage: np.ndarray
    saturation_time: np.ndarray
    reversals: np.ndarray
    peak_current: np.ndarray
    final_state: dict
    initial_state: dict
    wall_time: float
    path_accumulators: np.ndarray | None = None
    path_end_index: int | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    # --------------------------------------------------------------- access
    @property
    def settings(self) -> dict:
        """:attr:`sim_settings` as a JSON-ready dict, with ``record`` and ``sensor`` (its description)."""
        if "settings" not in self._cache:
            self._cache["settings"] = self.sim_settings.to_dict() | {"record": self.record,
                                                                     "sensor": self.sensor.describe()}
        return dict(self._cache["settings"])

    @property
    def K(self) -> int:
        return self.diverged.shape[0]

    def __getattr__(self, name):
        traces = self.__dict__.get("traces", {})
        if name in traces:
            return traces[name]
        raise AttributeError(name)

    @property
    def energy_J(self) -> np.ndarray:
        """Eq. (12): motoring energy summed over motors [J], ``(K,)``."""
        return self.energy_per_motor.sum(axis=1)

    def _deviation(self) -> np.ndarray:
        """``q - q_ref`` [rad], ``(K, T, n)``: what the expansions about the reference take (computed once)."""
        if "dq" not in self._cache:
            self._cache["dq"] = self.traces["q"] - self.ref["q"][None]
        return self._cache["dq"]

    @cached_property
    def far_runs(self) -> np.ndarray:
        """Runs that stray more than ``TAYLOR_LIMIT`` rad from the reference joints: their tool
        position and rotation come from the exact forward kinematics."""
        return np.flatnonzero(np.abs(self._deviation()).max(axis=(1, 2)) > TAYLOR_LIMIT)

    def exact_pose(self, k: int):
        """Run k's exact tool positions ``(T, 3)`` and rotations ``(T, 3, 3)`` (computed once)."""
        key = ("exact_pose", k)
        if key not in self._cache:
            self._cache[key] = exact_poses(self.arm, self.traces["q"][k])
        return self._cache[key]

    def _expansion_key(self, name: str) -> tuple:
        """The key of an expansion about the reference joints in ``reference.cache`` (the kinematics
        and the recorded reference, fingerprinted once per result)."""
        if "expansion_key" not in self._cache:
            q_ref = self.ref["q"]
            self._cache["expansion_key"] = (kinematic_key(self.arm), q_ref.shape, hash(q_ref.tobytes()))
        return (name,) + self._cache["expansion_key"]

    @cached_property
    def tool(self) -> np.ndarray:
        """Tool-tip positions [m], ``(K, T, 3)``.

        Second-order expansion of the forward kinematics about the reference
        (exact FK for runs that stray more than ``TAYLOR_LIMIT`` rad).
        """
        p, J, H = _cached(self.reference.cache, self._expansion_key("tool_expansion"),
                          lambda: tool_expansion(self.arm, self.ref["q"]))
        dq = self._deviation()
        lin = np.einsum("tij,ktj->kti", J, dq)
        quad = 0.5 * np.einsum("ktj,tijl,ktl->kti", dq, H, dq)
        out = p[None] + lin + quad
        for k in self.far_runs:
            out[k] = self.exact_pose(k)[0]
        return out

    @property
    def tool_ref(self) -> np.ndarray:
        """Reference tool-tip positions [m], ``(T, 3)``."""
        return self.ref["x"]

    @cached_property
    def ew(self) -> np.ndarray:
        """Eq. (11): tool-tip distance error [m], ``(K, T)``."""
        return np.linalg.norm(self.tool_ref[None] - self.tool, axis=-1)

    @cached_property
    def er(self) -> np.ndarray:
        """Tool orientation error [rad], ``(K, T)``: the angle of ``R_ref(t)^T R(q(t))``.

        ``R_ref`` is ``ref["R"]`` (else the reference's constant ``rotation``);
        for ``orientation="free"`` the FK at the reference joints. Second-order
        expansion about the reference, exact FK for runs that stray more than
        ``TAYLOR_LIMIT`` rad (:mod:`pinvsc.sim.kinematics`).
        """
        key, cache = self._expansion_key("rotation_expansion"), self.reference.cache

        def expansion():
            R, J, H = rotation_expansion(self.arm, self.ref["q"])
            return R, contraction(J, H)

        R, G = _cached(cache, key, expansion)
        R_ref = reference_rotations(self.reference, self.ref)
        rid = (None if R_ref is None else hash(np.ascontiguousarray(R_ref).tobytes()) if "R" in self.ref
               else ("constant", hash(np.asarray(self.reference.rotation, dtype=float).tobytes())))
        rkey = key + ("residuals", rid)
        out = expanded_error(_cached(cache, rkey, lambda: residuals(R_ref, R)), G, self._deviation())
        for k in self.far_runs:
            out[k] = rotation_angle(np.einsum("tji,tjk->tik", R if R_ref is None else R_ref, self.exact_pose(k)[1]))
        return out

    @property
    def pose_length(self) -> float:
        """L [m/rad] of the pose error e_p = sqrt(e_w^2 + (L e_r)^2) (``SimSettings.pose_length``)."""
        return float(getattr(self.sim_settings, "pose_length", POSE_LENGTH))

    @cached_property
    def ep(self) -> np.ndarray:
        """Pose error [m], ``(K, T)``: ``sqrt(e_w^2 + (L e_r)^2)``, L = :attr:`pose_length`."""
        ew, er = self.ew, self.er
        return np.sqrt(ew * ew + (self.pose_length * er) ** 2)

    def select(self, k: int) -> "SimResult":
        """Run k of the batch as a K = 1 result."""
        return self.runs(k, k + 1, self.controller.select(k, self.arm.nv))

    #: What :meth:`runs` hands on, already computed, to a sub-batch (``(K, ...)`` arrays: sliced).
    DERIVED = ("tool", "ew", "er", "ep")

    def runs(self, start: int, stop: int, controller: Controller) -> "SimResult":
        """Runs ``[start, stop)`` of the batch as a result of their own, ``controller`` theirs (the gain
        sets of those runs): what a search of a lock-step batch gets back
        (:mod:`pinvsc.tuning.lockstep`). The derived arrays already computed here go with them."""
        sl = slice(start, stop)
        per_run = {nm: getattr(self, nm)[sl] for nm in (
            "diverged", "diverged_at", "energy_per_motor", "signed_energy_per_motor",
            "resistive_loss", "friction_loss", "peak_voltage", "saturation_time", "reversals",
            "peak_current")}
        out = SimResult(
            arm=self.arm, reference=self.reference, controller=controller, sensor=self.sensor,
            sim_settings=self.sim_settings, record=self.record,
            t=self.t, ref=self.ref, traces={nm: a[sl] for nm, a in self.traces.items()},
            final_state={nm: a[sl] for nm, a in self.final_state.items()},
            initial_state={nm: a[sl] for nm, a in self.initial_state.items()},
            wall_time=self.wall_time, path_end_index=self.path_end_index,
            path_accumulators=None if self.path_accumulators is None else self.path_accumulators[:, sl].copy(),
            **per_run,
        )
        for name in self.DERIVED:
            if name in self.__dict__:  # a cached_property computed here
                out.__dict__[name] = self.__dict__[name][sl]
        return out

    # ------------------------------------------------------ path and hold
    @property
    def path_end_time(self) -> float:
        """When the path ends and the hold begins [s]."""
        ts = self.sim_settings.sample_period
        idx = self.path_end_index
        return float(self.settings["horizon"] if idx is None else idx * ts)

    def phase_metrics(self, demand_mm: float) -> dict:
        """The path / hold split of the metrics (arrays over the batch); see :meth:`metrics`."""
        from pinvsc.sim import kernels as kern

        t, ew = self.t, self.ew
        t_end = self.path_end_time
        hold = max(float(self.settings["horizon"]) - t_end, 0.0)
        on_path = t <= t_end * (1 + 1e-12) + 1e-12
        in_hold = ~on_path
        out = {"ew_path_max_mm": ew[:, on_path].max(axis=1) * 1e3, "ew_end_mm": ew[:, -1] * 1e3,
               "er_path_max_deg": np.degrees(self.er[:, on_path].max(axis=1)), "er_end_deg": np.degrees(self.er[:, -1])}
        outside = (ew > demand_mm * 1e-3) & in_hold[None]
        last = np.where(outside.any(axis=1), t[len(t) - 1 - np.argmax(outside[:, ::-1], axis=1)], t_end)
        out["settle_time_s"] = np.where(outside[:, -1], np.inf, last - t_end)
        late = t >= t[-1] - 0.5 * hold if hold > 0 else np.zeros_like(t, dtype=bool)
        tool = self.tool
        out["hold_motion_mm"] = (np.linalg.norm(tool[:, late] - tool[:, -1:], axis=-1).max(axis=1) * 1e3
                                 if late.any() else np.zeros(self.K))
        A_path = self.path_accumulators if self.path_accumulators is not None else np.stack(
            [self.energy_per_motor, self.signed_energy_per_motor, self.resistive_loss, self.friction_loss,
             self.peak_voltage, self.saturation_time, self.reversals, self.peak_current])
        out["energy_path_J"] = A_path[kern.A_EPOS].sum(axis=1)
        out["energy_hold_J"] = self.energy_J - out["energy_path_J"]
        out["chattering_path_hz"] = A_path[kern.A_REV].max(axis=1) / max(t_end, 1e-300)
        hold_rev = self.reversals - A_path[kern.A_REV]
        out["chattering_hold_hz"] = hold_rev.max(axis=1) / hold if hold > 0 else np.zeros(self.K)
        volts = self.traces["voltage"][:, late]  # (K, T_late, n)
        out["ripple_hold_v"] = volts.std(axis=1).max(axis=1) if late.sum() > 1 else np.zeros(self.K)
        out["hold_s"] = np.full(self.K, hold)
        return out

    # -------------------------------------------------------------- metrics
    def metrics_arrays(self, demand_mm: float | None = None) -> dict:
        """Every index as arrays over the batch (``(K,)`` or ``(K, n)``); ``demand_mm``
        for ``settle_time_s`` (default :data:`pinvsc.sim.acceptance.DEMAND_MM`)."""
        from pinvsc.sim.acceptance import DEMAND_MM
        t = self.t
        ew = self.ew
        e = self.traces["e"]
        dead = self.diverged
        horizon = self.settings["horizon"]
        out = {}
        er, ep = self.er, self.ep
        for c in criteria():
            out[metric_key(c, "tool")] = np.where(dead, np.inf, criterion(ew, t, c))
            out[metric_key(c, "joint")] = np.where(dead[:, None], np.inf, criterion(np.moveaxis(e, 1, 2), t, c))
            out[c + ROTATION_KEY], out[metric_key(c, "pose")] = criterion(np.stack([er, ep]), t, c)
        out["ew_max_mm"] = np.where(dead, np.inf, ew.max(axis=1) * 1e3)
        out["ew_rms_mm"] = np.where(dead, np.inf, np.sqrt(criterion(ew, t, "ISE") / horizon) * 1e3)
        out["er_max_deg"] = np.degrees(er.max(axis=1))
        out["er_rms_deg"] = np.degrees(np.sqrt(criterion(er, t, "ISE") / horizon))
        out["energy_J"] = np.where(dead, np.inf, self.energy_J)
        out["energy_per_motor_J"] = self.energy_per_motor
        out["signed_energy_J"] = self.signed_energy_per_motor.sum(axis=1)
        out["peak_voltage_V"] = self.peak_voltage.max(axis=1)
        out["voltage_saturation_s"] = self.saturation_time.max(axis=1)
        out["chattering_hz"] = self.reversals.mean(axis=1) / horizon
        out["chattering_max_hz"] = self.reversals.max(axis=1) / horizon
        out["e_max_rad"] = np.abs(e).max(axis=1)
        out.update(drive_loads(self.arm, self.peak_current, dead))
        out.update(self.phase_metrics(DEMAND_MM if demand_mm is None else float(demand_mm)))
        for key, val in out.items():  # a diverged run scores inf in every metric (DIVERGED_VALUE)
            val = np.asarray(val, dtype=float)
            out[key] = np.where(dead.reshape(dead.shape + (1,) * (val.ndim - 1)), DIVERGED_VALUE, val)
        out["diverged"] = dead.copy()
        out["pose_length_m"] = np.full(self.K, self.pose_length)  # a setting, not a score: never inf
        return out

    def metrics(self, k: int | None = None, demand_mm: float | None = None) -> dict:
        """The paper's indices of run ``k`` (default: the only run, or all runs).

        Keys: ``IAE ISE ITAE ITSE`` of e_w (tool space, [m s], [m^2 s],
        [m s^2], [m^2 s^2]); ``IAE_joint`` ... of each motor error e_i (joint
        space, motor rad), lists per joint; ``IAE_rot`` ... of the tool
        orientation error e_r (:attr:`er`, [rad s], [rad^2 s], [rad s^2],
        [rad^2 s^2]); ``IAE_pose`` ... of the pose error e_p = sqrt(e_w^2 +
        (L e_r)^2) (pose space, [m s] ...; L = ``pose_length_m`` [m/rad],
        ``SimSettings.pose_length``); every registered criterion likewise;
        ``ew_max_mm``; ``ew_rms_mm``; ``er_max_deg``, ``er_rms_deg`` (e_r's
        peak and RMS over the run [deg]);
        ``energy_J`` (eq. 12); ``energy_per_motor_J``; ``signed_energy_J``;
        ``peak_voltage_V``; ``voltage_saturation_s`` (longest time a motor
        spent at U_max); ``chattering_hz`` (reversals per second of the
        feedback voltage, U less the feedforward, across the band
        ``+-SimSettings.chattering_band U_max``: a Schmitt trigger, default
        +-1 %; mean over motors) and ``chattering_max_hz`` (the worst motor),
        over the whole run (``chattering_path_hz`` and ``chattering_hold_hz``
        below split it);
        ``e_max_rad`` (motor error peaks); ``peak_current_A`` and
        ``peak_torque_Nm`` (per joint, the drive's ``N K_t |I|``),
        ``current_ratio_max`` (worst joint's peak current over its stall
        current U_max/R) and ``effort_ratio_max`` (worst joint's peak torque
        over its URDF effort limit): above 1 the arm asks more than its
        drives or gears allow (:func:`limit_violations`); ``diverged``.

        Path and hold (the reference's ``hold`` after its ``duration``):
        the criteria, ``ew_max_mm``, ``er_max_deg``, ``energy_J`` and
        ``chattering_*`` above cover the whole run; ``ew_path_max_mm`` and
        ``er_path_max_deg`` the path alone; ``ew_end_mm`` and ``er_end_deg``
        the errors at the run's end; ``settle_time_s`` the time
        from the path's end until e_w stays within ``demand_mm`` (inf: not
        within it at the end); ``hold_motion_mm`` how far the tool strays from
        its final position over the hold's last half; ``energy_path_J``,
        ``energy_hold_J``; ``chattering_path_hz``, ``chattering_hold_hz``
        (worst motor's reversals per second in each phase); ``ripple_hold_v``
        (the worst motor's voltage ripple over the hold's last half: the RMS of
        U about its mean there [V]); ``hold_s``.
        A diverged run scores ``inf`` in every metric (``DIVERGED_VALUE``),
        ``diverged`` and ``pose_length_m`` aside. With K > 1 and ``k=None``, every value
        is a list over runs.
        """
        arrays = self.metrics_arrays(demand_mm)
        if k is None and self.K == 1:
            k = 0
        if k is None:
            return {key: val.tolist() for key, val in arrays.items()}
        return {key: (val[k].tolist() if np.ndim(val[k]) else val[k].item())
                for key, val in arrays.items()}

    # ----------------------------------------------------------------- plots
    def plot(self, k: int = 0, fig=None, paper: bool | None = None):
        """Tool path, tool-tip error, motor errors, voltages of run k (the paper arm: its Figures 3-5;
        ``paper``: :func:`pinvsc.viz.plotting.plot_result`'s)."""
        from pinvsc.viz.plotting import plot_result

        return plot_result(self, k, fig=fig, paper=paper)


_FILLING = threading.Lock()


def _cached(cache: dict, key, build):
    """``cache[key]``, built by ``build()`` if missing: once, when results of one reference are read on
    several threads at once (:func:`pinvsc.sim.batches.simulate_batches`)."""
    if key not in cache:
        with _FILLING:
            if key not in cache:
                cache[key] = build()
    return cache[key]
