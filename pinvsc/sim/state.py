"""The named state of one batched simulation: what the compiled loop reads and writes.

The loop of :mod:`pinvsc.sim.stepping` takes two named tuples (numba
types them by field, so every access is by name and compiles to a field
read):

* :data:`Spec`, what a run is: the reference at the samples, the plant's
  and controller's parameters, the sensor, the limits, what is recorded,
  the plant step and the integration mode; read only;
* :data:`State`, what the loop updates: the plant state, the stage buffers,
  the sensor's and law's states, the delay line, the accumulators (and
  their copy at the path's end), the divergence flags and the recorded
  traces;
* :data:`Linearisation`, the rigid-body model the multirate method reads
  (set up by :class:`pinvsc.sim.multirate.Dynamics`, kept up to date by
  :func:`pinvsc.sim.rigid.linearise` in the loop, or by Pinocchio from
  Python for a model that one does not support).

Field names and numba types are listed once, in ``SPEC_FIELDS`` and
``STATE_FIELDS`` (and ``LINEAR_FIELDS``); :func:`build` makes both at t = 0. The array layouts
(rows ``P_*``, ``X_*``, ``S_*``, ``C_*``, ``A_*``) are those of
:mod:`pinvsc.sim.kernels`.
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np
from numba import types

from pinvsc.errors import ParameterError
from pinvsc.sim import kernels as kern

f8_1, f8_2, f8_3, f8_4 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1], types.float64[:, :, :, ::1]
i8_1, i8_2 = types.int64[::1], types.int64[:, ::1]
# The law's type as a first-class function (pinvsc.control.base): the loop is compiled (and cached) once for every law.
LAW_TYPE = types.FunctionType(types.float64(types.float64, types.float64, f8_3, f8_3, f8_3, types.int64,
                                            types.int64, types.float64))
# The sensor's law (pinvsc.control.sensor_base): law(X, N, S, noise, period, Mt, Z, first, k) -> None.
SENSOR_LAW_TYPE = types.FunctionType(types.none(f8_3, f8_1, f8_1, f8_2, types.float64, f8_3, f8_3, types.boolean,
                                                types.int64))

SPEC_FIELDS = {
    "theta_r": f8_2,  # (M + 1, n) motor-angle reference at the samples
    "theta_rd": f8_2,  # (M + 1, n) its rate
    "P": f8_2,  # (13, n) per-joint plant parameters, rows kern.P_*
    "N": f8_1,  # (n,) gear ratios (the sensor's scale)
    "sensor_params": f8_1,  # (P,) the sensor's parameters, sensor.parameters(period)
    "G": f8_3,  # (rows, K, n) the controller's parameters
    "noise": f8_3,  # (M + 1 or 1, K, n) the sensor's angle noise per sample
    "u_ff": f8_2,  # (M + 1 or 1, n) the feedforward voltage applied at each sample (pinvsc.sim.feedforward)
    "lower": f8_1,  # (n,) joint limits
    "upper": f8_1,
    "rec_of": i8_1,  # (M + 1,) the recorded instant of each sample, -1 if none
    "rec_src": i8_2,  # (traces, 2) what each trace records: kind (0 X, 1 C, 2 O) and row
    "chunks": i8_1,  # run boundaries of the threads' chunks ([0, K]: one thread)
    "h": types.float64,  # plant step [s]
    "period": types.float64,  # sample period [s]
    "margin": types.float64,  # divergence margin beyond the joint limits
    "band": types.float64,  # the chattering count's band, a share of U_max (SimSettings.chattering_band)
    "substeps": types.int64,  # plant steps per sample
    "every": types.int64,  # plant steps between two linearisations (multirate)
    "split": types.int64,  # the plant step where the path ends (accumulators kept there)
    "measured": types.boolean,  # False: the perfect sensor (the law reads the state itself)
    "exact": types.boolean,  # the reference method: Pinocchio at both stages of every plant step
}
STATE_FIELDS = {
    "X": f8_3,  # (3, K, n) q, v, I, rows kern.X_*
    "Mt": f8_3,  # (2, K, n) measured motor angle and rate (X itself for the perfect sensor)
    "Z": f8_3,  # (n_states, K, n) the sensor's state, sensor.initial_state(K, n)
    "LS": f8_3,  # the law's per-loop state
    "O": f8_3,  # (traces, K, n) the law's traced signals
    "C": f8_3,  # (4, K, n) applied voltage, errors, the chattering trigger's side, rows kern.C_*
    "stages": f8_3,  # (8, K, n) the integrator's stage buffers, rows kern.S_*
    "B": f8_3,  # (delay, K, n) the voltages computed, not yet applied
    "A": f8_3,  # (8, K, n) accumulators, rows kern.A_*
    "A_path": f8_3,  # the accumulators at the path's end
    "alive": types.boolean[::1],  # (K,) not diverged
    "died_at": f8_1,  # (K,) time of divergence, NaN while alive
    "Rec": f8_4,  # (traces, K, recorded instants, n) the recorded traces
}
LINEAR_FIELDS = {
    "Minv": f8_3,  # (K, n, n) M^-1(q0), the acceleration's derivative in the torque
    "Aq": f8_3,  # (K, n, n) its derivative in q
    "Av": f8_3,  # (K, n, n) its derivative in v
    "a0": f8_2,  # (K, n) the acceleration at the linearisation point
    "q0": f8_2,  # (K, n) the point: joint positions
    "v0": f8_2,  # (K, n) velocities
    "tau0": f8_2,  # (K, n) and torques
    "body": f8_2,  # (n, N_BODY) the rigid-body model, pinvsc.sim.rigid.export (empty: Pinocchio's, from Python)
    "W": f8_3,  # the compiled linearisation's scratch, pinvsc.sim.rigid.work_shape (empty: Pinocchio's, from Python)
}
Linearisation = namedtuple("Linearisation", LINEAR_FIELDS)
LINEAR_TYPE = types.NamedTuple(tuple(LINEAR_FIELDS.values()), Linearisation)
# pinvsc.sim.rigid.linearise(lin, k) as the loop takes it: a first-class function, compiled (and cached) on its
# own, not again as a part of each compiled caller (compile time)
LINEARISE_TYPE = types.FunctionType(types.none(LINEAR_TYPE, types.int64))


def no_linearisation() -> Linearisation:
    """An empty :data:`Linearisation`, for the reference method (which never reads it)."""
    return Linearisation(*(np.zeros((0,) * (3 if t is f8_3 else 2)) for t in LINEAR_FIELDS.values()))

Spec = namedtuple("Spec", SPEC_FIELDS)
State = namedtuple("State", STATE_FIELDS)
SPEC_TYPE = types.NamedTuple(tuple(SPEC_FIELDS.values()), Spec)
STATE_TYPE = types.NamedTuple(tuple(STATE_FIELDS.values()), State)
# The loop's plant steps (pinvsc.sim.stepping._steps): steps(k0, k1, p0, p1, parts, law, sensor, spec, state, lin).
STEPS_TYPE = types.FunctionType(types.none(types.int64, types.int64, types.int64, types.int64, types.int64, LAW_TYPE,
                                           SENSOR_LAW_TYPE, SPEC_TYPE, STATE_TYPE, LINEAR_TYPE))

# Where each trace is read: (kind, row); kind 0 the state X, 1 the signals C, 2 the law's traces O.
TRACE_SOURCES = {"q": (0, kern.X_Q), "qd": (0, kern.X_V), "current": (0, kern.X_I),
                 "voltage": (1, kern.C_U), "e": (1, kern.C_E), "ed": (1, kern.C_ED)}


def plant_parameters(arm, h: float) -> np.ndarray:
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


def chunks(K: int, threads: int, exact: bool) -> np.ndarray:
    """Run boundaries of ``threads`` near-equal chunks (and numba's thread count to match).

    The reference method's threads are Pinocchio's: its compiled part is one chunk.
    """
    threads = 1 if exact else max(1, min(threads, K))
    if threads > 1:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    return np.linspace(0, K, threads + 1).round().astype(np.int64)


def recorded(M: int, every: int, split: int) -> np.ndarray:
    """The recorded sample indices: every ``every``-th, the last and the path's end."""
    return np.array(sorted(set(range(0, M + 1, every)) | {M, split}))


def sensor_arrays(sensor, period: float, samples: int, K: int, n: int):
    """The sensor's noise ``(samples or 1, K, n)``, parameters ``S (P,)`` and state ``Z (rows, K, n)``,
    float64 and C-contiguous, each shape checked (a ParameterError names the sensor's class)."""
    name = type(sensor).__name__
    noise = np.ascontiguousarray(sensor.noise(samples, K, n), dtype=np.float64)
    S = np.ascontiguousarray(sensor.parameters(period), dtype=np.float64)
    Z = np.ascontiguousarray(sensor.initial_state(K, n), dtype=np.float64)
    if noise.ndim != 3 or noise.shape[0] not in (1, samples) or noise.shape[1:] != (K, n):
        raise ParameterError(f"{name}.noise({samples}, {K}, {n}) must be of shape ({samples} or 1, {K}, {n}), "
                             f"got {noise.shape}")
    if S.ndim != 1:
        raise ParameterError(f"{name}.parameters(period) must be a 1-D array, got shape {S.shape}")
    if Z.ndim != 3 or Z.shape[0] < 1 or Z.shape[1:] != (K, n):
        raise ParameterError(f"{name}.initial_state({K}, {n}) must be of shape (rows >= 1, {K}, {n}), "
                             f"got {Z.shape}")
    return noise, S, Z


def build(arm, controller, plan, sampled, X, law_state, recording):
    """The loop's :data:`Spec` and :data:`State` at t = 0.

    ``plan`` is the run's :class:`~pinvsc.sim.plan.RunPlan` (settings, sensor, gains), ``sampled`` the
    reference and feedforward at the samples (:class:`~pinvsc.sim.plan.SampledReference`), ``X (3, K, n)``
    the initial state (updated in place by the loop), ``law_state`` the law's, ``recording`` what is
    recorded (:class:`~pinvsc.sim.plan.Recording`).
    """
    settings, sensor, G = plan.settings, plan.sensor, plan.gains
    K, n = X.shape[1], X.shape[2]
    theta_r = np.ascontiguousarray(sampled.values["theta"])
    M = theta_r.shape[0] - 1
    h = settings.sample_period / settings.substeps
    P = plant_parameters(arm, h)
    rec_of = np.full(M + 1, -1, dtype=np.int64)
    rec_of[recording.samples] = np.arange(len(recording.samples))
    traces, names = tuple(controller.traces), recording.names
    rec_src = np.array([TRACE_SOURCES[nm] if nm in TRACE_SOURCES else (2, traces.index(nm)) for nm in names],
                       dtype=np.int64).reshape(len(names), 2)
    every = settings.dynamics_every
    noise, S_sensor, Z = sensor_arrays(sensor, settings.sample_period, M + 1, K, n)
    spec = Spec(theta_r=theta_r, theta_rd=np.ascontiguousarray(sampled.values["theta_d"]), P=P,
                N=np.ascontiguousarray(P[kern.P_N]), sensor_params=S_sensor, G=G, noise=noise,
                u_ff=np.ascontiguousarray(sampled.feedforward, dtype=np.float64), lower=arm.lower_limits,
                upper=arm.upper_limits, rec_of=rec_of, rec_src=rec_src,
                chunks=chunks(K, settings.threads, every == 1), h=float(h), period=float(settings.sample_period),
                margin=float(settings.divergence_margin), band=float(settings.chattering_band),
                substeps=int(settings.substeps), every=int(every), split=int(recording.split * settings.substeps),
                measured=not sensor.perfect, exact=every == 1)
    stages = np.zeros((kern.N_STAGE_ROWS, K, n))
    kern.init_friction(X, P, stages)
    A = np.zeros((kern.N_ACCUMULATORS, K, n))
    A[kern.A_IPEAK] = np.abs(X[kern.X_I])
    state = State(X=X, Mt=X if sensor.perfect else np.zeros((2, K, n)), Z=Z, LS=law_state,
                  O=np.zeros((len(traces), K, n)), C=np.zeros((kern.N_SIGNAL_ROWS, K, n)), stages=stages,
                  # the computation delay's voltages, in slot order; at rest the holding voltage R I
                  B=np.repeat((arm.drive_arrays.resistance * X[kern.X_I])[None], settings.delay, axis=0),
                  A=A, A_path=np.zeros_like(A), alive=np.ones(K, dtype=np.bool_), died_at=np.full(K, np.nan),
                  Rec=np.empty((len(names), K, len(recording.samples), n)))
    return spec, state
