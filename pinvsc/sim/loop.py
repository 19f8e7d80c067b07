"""Closed-loop simulation of K arms in lock-step.

Per sample period ``T_s`` (zero-order hold) the controller computes the
armature voltages of every loop from the motor-shaft errors; in between,
the plant is integrated with ``substeps`` fixed steps ``h = T_s / substeps``:

* mechanics ``M(q) qdd + h(q, qd) = N K_t I - b(qd)`` by Heun's method
  (explicit trapezoidal RK2), the accelerations of each stage from
  Pinocchio's ABA (the reference method, ``dynamics_every=1``) or from its
  linearisation every m plant steps (:mod:`pinvsc.sim.multirate`);
  ``M`` includes ``N^2 J_m``;
* armature current ``L dI/dt = U - R I - K_e N qd`` by the exponential
  integrator ETD2, exact for a linear-in-time back-EMF over the step and
  stable for any ``h`` however small ``L/R`` is (``L = 0`` gives the
  quasi-static current ``(U - K_e N qd) / R``);
* energy: ``U I`` (signed and positive part, eq. 12), ``R I^2`` and
  ``b(qd) qd`` by the trapezoidal rule at every step.

This module checks the arguments and builds the initial state; the loop
itself is :mod:`pinvsc.sim.stepping`, its state :mod:`pinvsc.sim.state`.
The rationale and the measured convergence are in docs/simulation.md.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from functools import partial

import numpy as np
import pinocchio as pin

from pinvsc.sim import kernels as kern
from pinvsc import checks
from pinvsc.sim import compiling, feedforward, multirate, stepping
from pinvsc.sim.plan import Recording, RunPlan, SampledReference
from pinvsc.sim import state as loop_state
from pinvsc.control import Controller
from pinvsc.errors import ChoiceError, ParameterError
from pinvsc.model.limits import check_holding, warn_limits
from pinvsc.paths.reference import Reference
from pinvsc.sim.results import SimResult
from pinvsc.control.sensor_base import SensorModel, check_sensor
from pinvsc.control.sensors import Sensor
from pinvsc.sim.settings import (INITIAL_STATES, SimSettings, check_dynamics_every,  # noqa: F401 (INITIAL_STATES re-exported)
                                 refuse_keywords, warn_few_records)
from pinvsc.model.robot import Robot

RECORDS = ("full", "metrics")
RECORD_PERIOD = 1e-3  # [s] default spacing of recorded traces (rounded to a multiple of T_s)
# A run whose joint error |q - q_r| exceeds this [rad, or m for a prismatic
# joint] at a recorded instant has lost the path (a falling arm, drives too
# weak): it is flagged diverged like a run that left its limits.
LOST_TRACKING = 1.0
# The keywords simulate takes besides arm, ref, controller.
KEYWORDS = ("settings", "sensor", "record", "check_limits", "model")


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


def _check_memory(M: int, every: int, K: int, n: int, n_traces: int, sensor: SensorModel) -> None:
    """Refuse a run whose traces, reference samples and noise would exceed ``checks.MEMORY_LIMIT``."""
    records = M // every + 2
    nbytes = 8.0 * (K * records * n * n_traces  # the recorded traces
                    + (M + 1) * (7 + 8 * n)  # the reference at every sample, with its intermediates
                    + ((M + 1) * K * n if sensor.draws_noise else 0))  # the sensor's noise
    checks.memory(nbytes, f"this simulation ({M + 1} samples x {K} runs x {n} joints, {records} recorded "
                          f"instants of {n_traces} traces)",
                  "record='metrics' keeps 3 traces, a longer record_period fewer instants, "
                  "a shorter horizon both")


def _flag_lost(q: np.ndarray, alive: np.ndarray, died_at: np.ndarray, q_ref: np.ndarray, t_rec: np.ndarray) -> None:
    """Flag diverged the runs whose joint error exceeds ``LOST_TRACKING`` at a recorded instant."""
    err = np.abs(q - q_ref[None]).max(axis=2)  # (K, T)
    lost = (err > LOST_TRACKING).any(axis=1) & alive
    for k in np.flatnonzero(lost):
        alive[k] = False
        died_at[k] = t_rec[int(np.argmax(err[k] > LOST_TRACKING))]


def _reference_samples(ref: Reference, M: int, period: float) -> tuple[np.ndarray, dict]:
    """The sample instants and the reference at them, kept in the reference's cache (an optimiser
    samples the same reference thousands of times; the arrays are only read)."""
    key = ("samples", M, period)
    if key not in ref.cache:
        t = np.arange(M + 1) * period
        ref.cache[key] = (t, ref.sample(t))
    return ref.cache[key]


def _check_inputs(arm, ref, controller, record, sensor, check_limits) -> SensorModel:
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
    check_sensor(sensor)
    return sensor


def _initial_state(arm: Robot, ref0: dict, controller: Controller, G: np.ndarray, initial: str, K: int,
                   u_rest: np.ndarray):
    """q, v, I ``(K, n)`` and the law's state at t = 0 (see :class:`SimSettings`' ``initial``).

    ``"equilibrium"``: at rest at the start of the path, holding the arm
    against gravity with the motor error the controller needs for the
    holding voltage ``R I`` less the feedforward at rest ``u_rest (n,)``
    (fixed-point iteration: gravity depends on q).
    """
    n = arm.nv
    D = arm.drive_arrays
    q = np.repeat(ref0["q"][None, :], K, axis=0)
    v = np.repeat(ref0["qd"][None, :], K, axis=0)
    if initial == "reference":
        I = np.zeros((K, n))
        return q, v, I, controller.initial_law_state(D.resistance * I - u_rest, G)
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
        e = controller.holding_error(D.resistance * I - u_rest, G)  # at rest: U = R I, the law's share
        q_new = q_ref - e / D.gear_ratio
        step = np.abs(q_new - q).max(axis=1)
        q[moving] = q_new[moving]
        I[moving] = arm.gravity(q[moving]) / scale
        moving &= step >= 1e-15
    return q, v, I, controller.initial_law_state(D.resistance * I - u_rest, G)


def _feedforward(model: Robot, ref: Reference, settings: SimSettings, M: int, r: dict):
    """The feedforward table on the sample grid and the voltage at rest before the path, from the
    nominal ``model``; the table is kept in the reference's cache (an optimiser reuses it)."""
    mode = settings.feedforward
    key = ("feedforward", mode, M, settings.sample_period)
    cached = ref.cache.get(key)
    if cached is None or cached[0] is not model:  # the arm held in the entry: an id is never reused
        cached = ref.cache[key] = (model, feedforward.voltage_table(model, r, settings.sample_period, mode),
                                   feedforward.resting_voltage(model, r["q"][0], mode))
    return cached[1], cached[2]


def _threads(settings: SimSettings, K: int) -> int:
    threads = settings.threads
    if threads is None:
        # Small batches do not repay OpenMP's start-up, and OpenMP threads
        # spin-wait: on a busy machine extra threads can cost far more than
        # they give (see docs/simulation.md).
        threads = 1 if K < 32 else (os.cpu_count() or 1)
    return int(max(1, min(threads, K)))


def check_run(arm: Robot, ref: Reference, controller: Controller, settings: SimSettings | None = None, *,
              sensor: SensorModel | None = None, record: str = "full", check_limits: bool | None = None,
              model: Robot | None = None) -> RunPlan:
    """Refuse what :func:`simulate` refuses, without running: the arguments, the horizon, the memory,
    drives that cannot hold the start posture (``initial`` other than ``"reference"``), a
    ``dynamics_every`` beyond 10x the default rule's; and warn of a ``record_period`` leaving too few
    recorded instants (``pinvsc info`` runs it: it refuses what ``simulate`` refuses).

    Returns the :class:`~pinvsc.sim.plan.RunPlan`: the settings used (the
    arm's own when None), the sensor (the perfect one when None), the gains,
    the number of sample periods, the recording stride [samples] and the
    horizon [s].
    """
    sensor = _check_inputs(arm, ref, controller, record, sensor, check_limits)
    if model is not None and (not isinstance(model, Robot) or model.nv != arm.nv):
        raise ParameterError(f"model must be the nominal pinvsc.Robot of the arm ({arm.nv} joints) that the "
                             f"feedforward is computed from, got {type(model).__name__}"
                             + (f" with {model.nv} joints" if isinstance(model, Robot) else ""))
    G = controller.gains(arm.nv)
    settings = resolve_settings(arm, settings)
    M, every, horizon = _validate(settings, ref)
    _check_memory(M, every, G.shape[1], arm.nv, 3 if record == "metrics" else 6 + len(controller.traces), sensor)
    _, r = _reference_samples(ref, M, settings.sample_period)  # cached: simulate reads the same samples
    if settings.initial != "reference":
        check_holding(arm, r["q"][0])  # the start posture, as the run's initial state checks it
    if settings.dynamics_every is not None:
        check_dynamics_every(settings.dynamics_every, multirate.default_every(settings.plant_step, r["qd"]),
                             settings.plant_step)
    if settings.record_period is not None:
        warn_few_records(settings.record_period, M // every + 1 + (M % every != 0), horizon)  # the end recorded too
    return RunPlan(settings, sensor, G, M, every, horizon, record)


def simulate(
    arm: Robot,
    ref: Reference,
    controller: Controller,
    settings: SimSettings | None = None,
    *,
    sensor: SensorModel | None = None,
    record: str = "full",
    check_limits: bool | None = None,
    model: Robot | None = None,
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
        sensor: what the controller measures: any
            :class:`pinvsc.control.SensorModel` (the encoder
            :class:`pinvsc.Sensor`, or a class of your own); default the
            perfect sensor.
        check_limits: warn (:class:`pinvsc.errors.LimitWarning`) for each
            run whose peak joint torque exceeds the URDF effort limit or
            whose peak current exceeds U_max/R (:mod:`pinvsc.model.limits`);
            default: when ``record="full"`` (the optimisers' and landscapes'
            ``"metrics"`` runs only report the ratios in the metrics).
        model: the nominal arm the feedforward (``settings.feedforward``) is
            computed from; default ``arm`` itself. A perturbed plant meets
            the feedforward of the arm the gains were tuned on this way
            (:func:`pinvsc.robustness` passes its nominal arm).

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
    plan = check_run(arm, ref, controller, settings, sensor=sensor, record=record, check_limits=check_limits,
                     model=model)
    wall0 = time.perf_counter()
    plan, sampled = _plan_the_run(arm if model is None else model, ref, plan)
    result = _run(arm, ref, controller, plan, sampled, wall0)
    if record == "full" if check_limits is None else check_limits:
        warn_limits(result)
    return result


def _plan_the_run(model: Robot, ref: Reference, plan: RunPlan) -> tuple[RunPlan, SampledReference]:
    """The plan with its settings made definite (threads, the recording period, the horizon, the multirate
    rule's ``dynamics_every``) and the reference and feedforward (from the nominal ``model``) at the samples."""
    st, M = plan.settings, plan.samples
    st = replace(st, threads=_threads(st, plan.runs), substeps=int(st.substeps), sample_period=float(st.sample_period),
                 divergence_margin=float(st.divergence_margin), delay=int(st.delay),
                 record_period=plan.record_every * st.sample_period, horizon=plan.horizon)
    t_samples, r = _reference_samples(ref, M, st.sample_period)
    if st.dynamics_every is None:
        st = replace(st, dynamics_every=multirate.default_every(st.plant_step, r["qd"]))
    table, at_rest = _feedforward(model, ref, st, M, r)
    return replace(plan, settings=st), SampledReference(t_samples, r, table, at_rest)


def _run(arm, ref, controller, plan: RunPlan, sampled: SampledReference, wall0: float) -> SimResult:
    """The simulation proper: the initial state, the loop (:mod:`pinvsc.sim.stepping`) and its result."""
    settings, sensor, G, r = plan.settings, plan.sensor, plan.gains, sampled.values
    K, n, M = plan.runs, arm.nv, plan.samples
    X = np.zeros((3, K, n))
    X[kern.X_Q], X[kern.X_V], X[kern.X_I], law_state = _initial_state(
        arm, {"q": r["q"][0], "qd": r["qd"][0]}, controller, G, settings.initial, K, sampled.feedforward_at_rest)
    initial_state = {"q": X[kern.X_Q].copy(), "qd": X[kern.X_V].copy(), "current": X[kern.X_I].copy()}
    split = min(M, int(round(ref.duration / settings.sample_period)))  # the sample where the path ends
    names = ("q", "e", "voltage") + (("qd", "current", "ed", *controller.traces) if plan.record == "full" else ())
    recording = Recording(names, loop_state.recorded(M, plan.record_every, split), split)
    spec, state = loop_state.build(arm, controller, plan, sampled, X, np.ascontiguousarray(law_state), recording)
    _integrate(arm, controller.law, sensor.law, spec, state, settings.threads)
    rec_idx = recording.samples
    traces = {nm: state.Rec[i] for i, nm in enumerate(names)}
    _flag_lost(traces["q"], state.alive, state.died_at, r["q"][rec_idx], sampled.t[rec_idx])
    q, v, I = X[kern.X_Q], X[kern.X_V], X[kern.X_I]
    A = state.A
    return SimResult(
        arm=arm, reference=ref, controller=controller, sensor=sensor, sim_settings=settings,
        record=plan.record,
        t=sampled.t[rec_idx], ref={key: val[rec_idx] for key, val in r.items()},  # copies
        traces=traces, diverged=~state.alive, diverged_at=state.died_at,
        energy_per_motor=A[kern.A_EPOS].copy(), signed_energy_per_motor=A[kern.A_ESIGNED].copy(),
        resistive_loss=A[kern.A_LOSSR].copy(), friction_loss=A[kern.A_LOSSF].copy(),
        peak_voltage=A[kern.A_PEAK].copy(), saturation_time=A[kern.A_SATTIME].copy(),
        reversals=A[kern.A_REV].copy(), peak_current=A[kern.A_IPEAK].copy(),
        path_accumulators=state.A_path, path_end_index=split,
        final_state={"q": q.copy(), "qd": v.copy(), "current": I.copy()},
        initial_state=initial_state, wall_time=time.perf_counter() - wall0,
    )


def _pinocchio_calls(arm, spec, state, threads):
    """The linearisation the kernel reads and what Python calls for each thing it yields."""
    X, S = state.X, state.stages
    if spec.exact:
        pool = pin.ModelPool(arm.model, threads)
        # Transposed views share memory with the (K, n) blocks: Pinocchio reads
        # and writes the (n, K) column-major matrices in place, no copies.
        first = partial(pin.abaInParallel, threads, pool, X[kern.X_Q].T, X[kern.X_V].T, S[kern.S_TAU0].T,
                        S[kern.S_A0].T)
        second = partial(pin.abaInParallel, threads, pool, S[kern.S_QS].T, S[kern.S_VS].T, S[kern.S_TAU1].T,
                         S[kern.S_A1].T)
        return loop_state.no_linearisation(), (None, first, second)
    D = arm.drive_arrays
    tau0 = D.gear_ratio * D.torque_constant * X[kern.X_I] - arm.friction(X[kern.X_V])
    dyn = multirate.Dynamics(arm.model, X, tau0)
    return dyn.linear, (dyn.evaluate, None, None)


def _integrate(arm, law, sensor_law, spec, state, threads: int) -> None:
    """Run the whole simulation: the compiled loop, Pinocchio whenever it yields."""
    lin, calls = _pinocchio_calls(arm, spec, state, threads)
    kind = stepping.kernel_kind(bool(spec.exact), lin.body.shape[0] > 0, spec.chunks.shape[0] > 2)
    kernel = compiling.compiled_run(kind)  # says once when it compiles (the first run)
    try:  # the laws become a LAW_TYPE and a SENSOR_LAW_TYPE here: one of another shape is an error now
        steps = kernel(law, sensor_law, spec, state, lin, stepping.compiled_linearise(), stepping.compiled_steps())
    except Exception as exc:  # numba's typing errors share no public base with its TypeErrors
        raise _law_error(law, sensor_law, exc) from exc
    for what in steps if kind == "generator" else ():  # a plain call has run the whole simulation
        calls[what]()


def _sensor_law_compiles(sensor_law) -> bool:
    """Whether the sensor's law compiles as a ``SENSOR_LAW_TYPE`` (its arguments and its None)."""
    sig = loop_state.SENSOR_LAW_TYPE.signature
    try:
        sensor_law.compile(sig.args)
        return sensor_law.overloads[sig.args].signature.return_type == sig.return_type
    except Exception:  # noqa: BLE001 (numba's errors, as in _integrate)
        return False


def _law_error(law, sensor_law, exc) -> ParameterError:
    """The error of a law that does not compile, naming the one at fault and its shape."""
    why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if not _sensor_law_compiles(sensor_law):
        return ParameterError(
            f"the sensor's law {getattr(sensor_law, '__name__', sensor_law)!r} does not compile as "
            "law(X, N, S, noise, period, Mt, Z, first, k) -> None (C-contiguous float64 arrays X (3, K, n), "
            "N, S 1-D, noise 2-D, Mt, Z 3-D; float64 period; bool first; int64 k; pinvsc.control.sensor_base): "
            f"{why}")
    return ParameterError(
        f"the controller's law {getattr(law, '__name__', law)!r} does not compile as "
        "law(e, ed, G, S, O, k, j, dt) -> float (float64 e, ed, dt; C-contiguous float64 arrays G, S, O; "
        f"int64 k, j; pinvsc.control.base): {why}")
