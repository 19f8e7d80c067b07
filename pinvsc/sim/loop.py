"""Closed-loop simulation of K arms in lock-step.

Per sample period ``T_s`` (zero-order hold) the controller computes the
armature voltages of every loop from the motor-shaft errors; in between,
the plant is integrated with ``substeps`` fixed steps ``h = T_s / substeps``:

* mechanics ``M(q) qdd + h(q, qd) = N K_t I - b(qd)`` by Heun's method
  (explicit trapezoidal RK2), each stage one call of Pinocchio's
  ``abaInParallel`` over the whole batch (``M`` includes ``N^2 J_m``);
* armature current ``L dI/dt = U - R I - K_e N qd`` by the exponential
  integrator ETD2, exact for a linear-in-time back-EMF over the step and
  stable for any ``h`` however small ``L/R`` is (``L = 0`` gives the
  quasi-static current ``(U - K_e N qd) / R``);
* energy: ``U I`` (signed and positive part, eq. 12), ``R I^2`` and
  ``b(qd) qd`` by the trapezoidal rule at every step.

The rationale and the measured convergence are in docs/simulation.md.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np
import pinocchio as pin

from pinvsc.sim import kernels as kern
from pinvsc import checks
from pinvsc.sim import multirate
from pinvsc.control import Controller
from pinvsc.errors import ChoiceError, ParameterError
from pinvsc.model.limits import check_holding, warn_limits
from pinvsc.paths.reference import Reference
from pinvsc.sim.results import SimResult
from pinvsc.control.sensors import Sensor
from pinvsc.control.sensors import measure as measure_kernel
from pinvsc.sim.settings import INITIAL_STATES, SimSettings, refuse_keywords  # noqa: F401 (INITIAL_STATES re-exported)
from pinvsc.model.robot import Robot

RECORDS = ("full", "metrics")
RECORD_PERIOD = 1e-3  # [s] default spacing of recorded traces (rounded to a multiple of T_s)
# A run whose joint error |q - q_r| exceeds this [rad, or m for a prismatic
# joint] at a recorded instant has lost the path (a falling arm, drives too
# weak): it is flagged diverged like a run that left its limits.
LOST_TRACKING = 1.0
# The keywords simulate takes besides arm, ref, controller.
KEYWORDS = ("settings", "sensor", "record", "check_limits")


def resolve_settings(arm: Robot, settings: SimSettings | None = None) -> SimSettings:
    """``settings``, or the arm's own (``arm.sim_settings``) when None; anything else is a ParameterError."""
    base = settings if settings is not None else getattr(arm, "sim_settings", None) or SimSettings()
    if not isinstance(base, SimSettings):
        raise ParameterError(f"settings must be a pinvsc.SimSettings (e.g. arm.sim_settings.replace(horizon=2.0)), "
                             f"got {type(base).__name__}")
    return base


def _validate(settings: SimSettings, ref: Reference) -> tuple[int, int, float]:
    ts = settings.sample_period  # SimSettings checked each field; here what needs the reference
    horizon = ref.horizon if settings.horizon is None else float(settings.horizon)
    if not horizon / ts <= 1e15:  # far beyond any memory (and beyond an exact int conversion)
        checks.memory(8.0 * 7 * (horizon / ts), f"horizon={horizon!r} s at sample_period={ts!r} s",
                      "shorten the horizon or lengthen the sample period")
    M = int(round(horizon / ts))
    if M < 1:
        raise ParameterError(f"horizon {horizon} s is shorter than one sample period {ts} s")
    if settings.record_period is None:
        every = max(1, int(round(RECORD_PERIOD / ts)))
    elif not settings.record_period / ts <= 1e15:
        raise ParameterError(f"record_period={settings.record_period!r} must be a positive multiple of "
                             f"sample_period={ts!r} no longer than 1e15 sample periods")
    else:
        every = int(round(settings.record_period / ts))
    if settings.record_period is not None and (
            every < 1 or abs(every * ts - settings.record_period) > 1e-9 * settings.record_period):
        raise ParameterError(
            f"record_period={settings.record_period!r} must be a positive multiple of "
            f"sample_period={ts!r}"
        )
    return M, every, horizon


def _check_memory(M: int, every: int, K: int, n: int, n_traces: int, sensor: Sensor) -> None:
    """Refuse a run whose traces, reference samples and noise would exceed ``checks.MEMORY_LIMIT``."""
    records = M // every + 2
    nbytes = 8.0 * (K * records * n * n_traces  # the recorded traces
                    + (M + 1) * (7 + 8 * n)  # the reference at every sample, with its intermediates
                    + ((M + 1) * K * n if sensor.noise_std else 0))  # the sensor's noise
    checks.memory(nbytes, f"this simulation ({M + 1} samples x {K} runs x {n} joints, {records} recorded "
                          f"instants of {n_traces} traces)",
                  "record='metrics' keeps 3 traces, a longer record_period fewer instants, "
                  "a shorter horizon both")


def _flag_lost(run: "_Run", q_ref: np.ndarray, t_rec: np.ndarray) -> None:
    """Flag diverged the runs whose joint error exceeds ``LOST_TRACKING`` at a recorded instant."""
    err = np.abs(run.traces["q"] - q_ref[None]).max(axis=2)  # (K, T)
    lost = (err > LOST_TRACKING).any(axis=1) & run.alive
    for k in np.flatnonzero(lost):
        run.alive[k] = False
        run.died_at[k] = t_rec[int(np.argmax(err[k] > LOST_TRACKING))]


def _reference_samples(ref: Reference, M: int, period: float) -> tuple[np.ndarray, dict]:
    """The sample instants and the reference at them, kept in the reference's cache (an optimiser
    samples the same reference thousands of times; the arrays are only read)."""
    key = ("samples", M, period)
    if key not in ref.cache:
        t = np.arange(M + 1) * period
        ref.cache[key] = (t, ref.sample(t))
    return ref.cache[key]


def _check_inputs(arm, ref, controller, record, sensor, check_limits) -> Sensor:
    if not isinstance(arm, Robot):
        raise ParameterError(f"arm must be a pinvsc.Robot (e.g. pinvsc.load_paper_arm()), got {type(arm).__name__}")
    if not isinstance(ref, Reference):
        raise ParameterError(f"ref must be a pinvsc.Reference (e.g. pinvsc.line_reference(...)), "
                             f"got {type(ref).__name__}")
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller must be a pinvsc controller (VSC, PD, SuperTwisting ...), "
                             f"got {type(controller).__name__}")
    if not isinstance(record, str) or record not in RECORDS:
        raise ChoiceError("record", record, RECORDS)
    checks.flag("check_limits", check_limits, allow_none=True)
    sensor = Sensor() if sensor is None else sensor
    if not isinstance(sensor, Sensor):
        raise ParameterError(f"sensor must be a pinvsc.Sensor, got {type(sensor).__name__}")
    return sensor


def _initial_state(arm: Robot, ref0: dict, controller: Controller, G: np.ndarray, initial: str, K: int):
    """q, v, I ``(K, n)`` and the law's state at t = 0 (see :class:`SimSettings`' ``initial``).

    ``"equilibrium"``: at rest at the start of the path, holding the arm
    against gravity with the motor error the controller needs for the
    holding voltage ``R I`` (fixed-point iteration: gravity depends on q).
    """
    n = arm.nv
    D = arm.drive_arrays
    q = np.repeat(ref0["q"][None, :], K, axis=0)
    v = np.repeat(ref0["qd"][None, :], K, axis=0)
    if initial == "reference":
        I = np.zeros((K, n))
        return q, v, I, controller.initial_law_state(D.resistance * I, G)
    check_holding(arm, q[0])
    q_ref = q.copy()
    scale = D.gear_ratio * D.torque_constant  # joint torque per amp
    I = arm.gravity(q) / scale
    # Each run iterates until its own fixed point (not until the batch's), so
    # that a run of a batch starts, to the last bit, where it starts alone.
    moving = np.full(K, initial == "equilibrium")
    for _ in range(50):
        if not moving.any():
            break
        e = controller.holding_error(D.resistance * I, G)  # at rest: U = R I
        q_new = q_ref - e / D.gear_ratio
        step = np.abs(q_new - q).max(axis=1)
        q[moving] = q_new[moving]
        I[moving] = arm.gravity(q[moving]) / scale
        moving &= step >= 1e-15
    return q, v, I, controller.initial_law_state(D.resistance * I, G)


def _plant_parameters(arm: Robot, h: float) -> np.ndarray:
    """The per-joint rows ``P (13, n)`` of :mod:`pinvsc.sim.kernels` for plant step h."""
    D, F = arm.drive_arrays, arm.friction_arrays
    tauh = D.inductance / D.resistance / h  # electrical time constant / step
    with np.errstate(divide="ignore", over="ignore"):
        E = np.where(tauh > 0, np.exp(-1.0 / np.where(tauh > 0, tauh, 1.0)), 0.0)
        one_minus_E = np.where(tauh > 0, -np.expm1(-1.0 / np.where(tauh > 0, tauh, 1.0)), 1.0)
    return np.ascontiguousarray(np.stack([
        D.gear_ratio, D.torque_constant, D.back_emf_constant, D.resistance, E, tauh,
        F.viscous, F.coulomb, F.static, F.stribeck_velocity, F.regularization_velocity,
        D.voltage_limit, one_minus_E * tauh]))


def _threads(settings: SimSettings, K: int) -> int:
    threads = settings.threads
    if threads is None:
        # Small batches do not repay OpenMP's start-up, and OpenMP threads
        # spin-wait: on a busy machine extra threads can cost far more than
        # they give (see docs/simulation.md).
        threads = 1 if K < 32 else (os.cpu_count() or 1)
    return int(max(1, min(threads, K)))


def check_run(arm: Robot, ref: Reference, controller: Controller, settings: SimSettings | None = None, *,
              sensor: Sensor | None = None, record: str = "full", check_limits: bool | None = None):
    """Refuse what :func:`simulate` refuses, without running: the arguments, the horizon and the memory.

    Returns ``(settings, sensor, G, M, every, horizon)``: the settings used
    (the arm's own when None), the sensor (the perfect one when None), the
    gains ``G``, the number of sample periods, the recording stride [samples]
    and the horizon [s].
    """
    sensor = _check_inputs(arm, ref, controller, record, sensor, check_limits)
    G = controller.gains(arm.nv)
    settings = resolve_settings(arm, settings)
    M, every, horizon = _validate(settings, ref)
    _check_memory(M, every, G.shape[1], arm.nv, 3 if record == "metrics" else 6 + len(controller.traces), sensor)
    return settings, sensor, G, M, every, horizon


def simulate(
    arm: Robot,
    ref: Reference,
    controller: Controller,
    settings: SimSettings | None = None,
    *,
    sensor: Sensor | None = None,
    record: str = "full",
    check_limits: bool | None = None,
    **stale,
) -> SimResult:
    """Simulate the arm following ``ref`` under ``controller`` (K runs at once).

    Args:
        arm: the robot with drives.
        ref: the reference (tool line, joint and motor references).
        controller: any :class:`pinvsc.control.Controller`; a batch of K
            gain sets runs K arms in lock-step, a single gain set is K = 1.
        settings: a :class:`SimSettings`; default the arm's own
            (``arm.sim_settings``: for the paper arm its digital
            controller's period, delay and plant step, docs/paper-arm.md).
            To change a field: ``settings=arm.sim_settings.replace(horizon=2.0)``.
        record: ``"full"`` records every trace; ``"metrics"`` only those the
            metrics need (q, e, U), for optimisation.
        sensor: what the controller measures (:class:`pinvsc.Sensor`);
            default the perfect sensor.
        check_limits: warn (:class:`pinvsc.errors.LimitWarning`) for each
            run whose peak joint torque exceeds the URDF effort limit or
            whose peak current exceeds U_max/R (:mod:`pinvsc.model.limits`);
            default: when ``record="full"`` (the optimisers' and landscapes'
            ``"metrics"`` runs only report the ratios in the metrics).

    Raises:
        HoldingError: the drives cannot hold the start posture against
            gravity (``initial`` "equilibrium" or "holding").
        ParameterError: an argument of the wrong type or out of range, or
            an unknown keyword (the message lists the valid ones; a field of
            :class:`SimSettings` given as a keyword shows how to pass it as
            ``settings=``).
        ResourceError: the run's arrays would exceed
            ``pinvsc.checks.MEMORY_LIMIT`` (4 GiB; docs/simulation.md).

    Returns:
        :class:`SimResult`; runs that diverge (state not finite, a joint
        beyond its limits by ``divergence_margin``, or a joint error beyond
        ``LOST_TRACKING`` = 1 rad) are flagged, never raised.
    """
    refuse_keywords("simulate", stale, KEYWORDS)
    settings, sensor, G, M, every, horizon = check_run(arm, ref, controller, settings, sensor=sensor,
                                                       record=record, check_limits=check_limits)
    n, K = arm.nv, G.shape[1]
    settings = replace(settings, threads=_threads(settings, K), substeps=int(settings.substeps),
                       sample_period=float(settings.sample_period),
                       divergence_margin=float(settings.divergence_margin),
                       delay=int(settings.delay), record_period=every * settings.sample_period,
                       horizon=horizon)
    wall0 = time.perf_counter()
    t_samples, r = _reference_samples(ref, M, settings.sample_period)
    if settings.dynamics_every is None:
        settings = replace(settings, dynamics_every=multirate.default_every(settings.plant_step, r["qd"]))
    X = np.zeros((3, K, n))
    X[kern.X_Q], X[kern.X_V], X[kern.X_I], law_state = _initial_state(
        arm, {"q": r["q"][0], "qd": r["qd"][0]}, controller, G, settings.initial, K)
    initial_state = {"q": X[kern.X_Q].copy(), "qd": X[kern.X_V].copy(), "current": X[kern.X_I].copy()}
    run = _Run(arm, controller, sensor, settings, G, X, np.ascontiguousarray(law_state), M, every, record,
               split=min(M, int(round(ref.duration / settings.sample_period))))
    theta_r, theta_rd = np.ascontiguousarray(r["theta"]), np.ascontiguousarray(r["theta_d"])
    if settings.dynamics_every == 1:
        run.loop(theta_r, theta_rd)
    else:
        multirate.loop(run, theta_r, theta_rd, settings.dynamics_every)
    _flag_lost(run, r["q"][run.rec_idx], t_samples[run.rec_idx])
    q, v, I = X[kern.X_Q], X[kern.X_V], X[kern.X_I]
    A = run.A
    result = SimResult(
        arm=arm, reference=ref, controller=controller, sensor=sensor, sim_settings=settings,
        settings=settings.to_dict() | {"record": record, "sensor": sensor.describe()},
        t=t_samples[run.rec_idx], ref={key: val[run.rec_idx] for key, val in r.items()},  # copies
        traces=run.traces, diverged=~run.alive, diverged_at=run.died_at,
        energy_per_motor=A[kern.A_EPOS].copy(), signed_energy_per_motor=A[kern.A_ESIGNED].copy(),
        resistive_loss=A[kern.A_LOSSR].copy(), friction_loss=A[kern.A_LOSSF].copy(),
        peak_voltage=A[kern.A_PEAK].copy(), saturation_time=A[kern.A_SATTIME].copy(),
        reversals=A[kern.A_REV].copy(), peak_current=A[kern.A_IPEAK].copy(),
        path_accumulators=run.A_path, path_end_index=run.split,
        final_state={"q": q.copy(), "qd": v.copy(), "current": I.copy()},
        initial_state=initial_state, wall_time=time.perf_counter() - wall0,
    )
    if record == "full" if check_limits is None else check_limits:
        warn_limits(result)
    return result


class _Run:
    """The buffers of one batched simulation and its lock-step loop."""

    def __init__(self, arm, controller, sensor, settings, G, X, law_state, M, every, record, split):
        K, n = X.shape[1], X.shape[2]
        self.arm, self.sensor, self.settings, self.M = arm, sensor, settings, M
        # The path ends at sample `split`; the accumulators there (energy of the
        # plant steps before it, reversals of the samples before it) are kept in
        # A_path, so that the hold's share is the whole run's minus the path's.
        self.split, self.A_path = split, None
        self.G, self.X, self.law_state = G, X, law_state
        self.h = settings.sample_period / settings.substeps
        self.P = _plant_parameters(arm, self.h)
        self.law, self.law_traces = controller.law, tuple(controller.traces)
        self.O = np.zeros((len(controller.traces), K, n))
        self.S = np.zeros((kern.N_STAGE_ROWS, K, n))
        kern.init_friction(X, self.P, self.S)
        self.C = np.zeros((3, K, n))
        self.A = np.zeros((kern.N_ACCUMULATORS, K, n))
        self.A[kern.A_IPEAK] = np.abs(X[kern.X_I])
        self.Mt = np.zeros((2, K, n))
        self.Z = np.zeros((2, K, n))
        # computation delay: the last `delay` computed voltages, in slot order;
        # at rest they are the holding voltage R I
        self.B = np.repeat((arm.drive_arrays.resistance * X[kern.X_I])[None], settings.delay, axis=0)
        self.alive = np.ones(K, dtype=np.bool_)
        self.died_at = np.full(K, np.nan)
        rec_idx = sorted(set(range(0, M + 1, every)) | {M, split})  # the path's end is recorded
        self.rec_idx = np.array(rec_idx)
        names = ["q", "e", "voltage"] + (["qd", "current", "ed", *controller.traces] if record == "full" else [])
        self.traces = {nm: np.empty((K, len(rec_idx), n)) for nm in names}
        C, O = self.C, self.O
        self.sources = {"q": X[kern.X_Q], "e": C[kern.C_E], "voltage": C[kern.C_U], "qd": X[kern.X_V],
                        "current": X[kern.X_I], "ed": C[kern.C_ED],
                        **{nm: O[i] for i, nm in enumerate(controller.traces)}}

    def loop(self, theta_r: np.ndarray, theta_rd: np.ndarray) -> None:
        """The hot loop: per sample, measure and control; per plant step, Heun + ETD2."""
        X, P, S, C, A, G, O, B, Mt, Z = self.X, self.P, self.S, self.C, self.A, self.G, self.O, self.B, self.Mt, self.Z
        st, sensor, M, h, alive = self.settings, self.sensor, self.M, self.h, self.alive
        K, n = X.shape[1], X.shape[2]
        threads = st.threads
        ts = st.sample_period
        q, v = X[kern.X_Q], X[kern.X_V]
        pool = pin.ModelPool(self.arm.model, threads)
        aba = pin.abaInParallel
        # Transposed views share memory with the (K, n) blocks: Pinocchio reads
        # and writes the (n, K) column-major matrices in place, no copies.
        qT, vT = q.T, v.T
        tau0T, a0T, qsT, vsT, tau1T, a1T = (S[i].T for i in (kern.S_TAU0, kern.S_A0, kern.S_QS,
                                                            kern.S_VS, kern.S_TAU1, kern.S_A1))
        perfect = sensor.perfect
        control = kern.control_kernel(self.law, measured=not perfect)
        Mt = X if perfect else Mt  # the perfect sensor reads the state itself
        predictor, corrector, stage0, check_alive = kern.predictor, kern.corrector, kern.stage0, kern.check_alive
        measure, N = measure_kernel, np.ascontiguousarray(P[kern.P_N])
        s_mode, s_res, s_alpha = sensor.mode(), sensor.resolution, sensor.filter_gain(ts)
        noise = sensor.noise(M + 1, K, n)
        noisy = noise.shape[0] > 1
        law_state = self.law_state
        lower, upper = self.arm.lower_limits, self.arm.upper_limits
        margin = st.divergence_margin
        substeps_range = range(st.substeps)
        rec_at = {idx: i for i, idx in enumerate(self.rec_idx.tolist())}
        traces, sources = self.traces, self.sources
        n_slots = max(st.delay, 1)
        any_dead = False
        for k in range(M + 1):
            if k == self.split < M:
                self.A_path = A.copy()
            if not perfect:
                measure(X, N, s_mode, s_res, s_alpha, noise[k] if noisy else noise[0], ts, Mt, Z, k == 0)
            control(theta_r[k], theta_rd[k], Mt, P, G, law_state, O, alive, C, A, ts, B, k % n_slots)
            ri = rec_at.get(k)
            if ri is not None:
                for nm in traces:
                    traces[nm][:, ri] = sources[nm]
            if k == M:
                break
            for _ in substeps_range:
                stage0(X, C, P, S)
                aba(threads, pool, qT, vT, tau0T, a0T)
                predictor(h, X, C, P, S)
                aba(threads, pool, qsT, vsT, tau1T, a1T)
                corrector(h, X, C, P, S, A)
            if check_alive(X, S, lower, upper, margin, alive):
                self.died_at[np.isnan(self.died_at) & ~alive] = (k + 1) * ts
                any_dead = True
            if any_dead:
                kern.freeze_dead(X, S, alive)
        if self.A_path is None:  # the path ends with the run (no hold)
            self.A_path = A.copy()
