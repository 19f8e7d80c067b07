"""Multirate plant integration: the rigid-body model from Pinocchio every m plant steps.

With the reflected rotor inertia ``N^2 J_m`` on the diagonal of ``M(q)``,
the rigid-body terms change little over many plant steps, while the
current, the friction and the controller change at every one. So every
``m`` plant steps the simulation asks Pinocchio, per run, for the forward
dynamics and its derivatives at the current state ``(q0, v0)`` and the
last torque ``tau0`` (``computeABADerivatives``), and in between integrates
the linearised model

    qdd = a0 + A_q (q - q0) + A_v (qd - v0) + M^-1(q0) (tau - tau0),

with ``a0 = ABA(q0, v0, tau0)``, ``A_q``, ``A_v`` its derivatives and
``tau = N K_t I - b(qd)`` at the fine step. The model is exact at the
linearisation point and its error is second order in the state's change
over the interval (a chattering velocity is followed, not extrapolated).

Everything between two evaluations (sensor, control law, delay, Heun +
ETD2 plant steps, energy integrals, divergence checks, recording) runs in
one compiled generator, resumed once per interval: the law is a
first-class function argument, so the generator is compiled once (and
cached) for every controller. Runs are independent: a batch is split among
threads, and each run of a batch is, to the last bit, the run alone.
``m = 1`` is not this scheme: it is the reference method of
:mod:`pinvsc.simulate` (ABA at both Heun stages of every step). The default
``m``, its rationale and the measured errors are in docs/simulation.md.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pinocchio as pin
from numba import njit, prange, types

from pinvsc.sim import kernels as kern
from pinvsc.errors import ParameterError
from pinvsc.control.sensors import measure_k

# The default rule (docs/simulation.md): evaluate the dynamics at least every
# REFRESH_PERIOD of simulated time, and before the reference's fastest joint
# moves by REFRESH_ANGLE; in whole plant steps, within [1, MAX_EVERY].
REFRESH_PERIOD = 2e-3  # [s]
REFRESH_ANGLE = 5e-3  # [rad] (or m, a prismatic joint)
MAX_EVERY = 100


def default_every(plant_step: float, qd_ref: np.ndarray | None = None) -> int:
    """Plant steps between two rigid-body evaluations (the default rule).

    ``qd_ref``: the reference's joint rates at the samples (any shape); the
    interval is the shorter of ``REFRESH_PERIOD`` and ``REFRESH_ANGLE`` over
    the fastest rate.
    """
    period = REFRESH_PERIOD
    if qd_ref is not None and np.size(qd_ref):
        peak = float(np.max(np.abs(qd_ref)))
        if peak > 0.0:
            period = min(period, REFRESH_ANGLE / peak)
    return int(min(MAX_EVERY, max(1, math.floor(period / plant_step + 1e-9))))


@njit(cache=True, inline="always")
def _accelerations(Minv, Aq, Av, a0, q0, v0, t0, Y, row_q, row_v, S, row_tau, row_a, k):
    """Run k's ``qdd`` from the model linearised at the last evaluation.

    ``qdd = a0 + A_q (q - q0) + A_v (v - v0) + M^-1 (tau - tau0)``; q and v
    are rows ``row_q``, ``row_v`` of ``Y`` (the state, or the predicted stage).
    """
    n = a0.shape[1]
    for i in range(n):
        acc = a0[k, i]
        for j in range(n):
            acc += (Aq[k, i, j] * (Y[row_q, k, j] - q0[k, j]) + Av[k, i, j] * (Y[row_v, k, j] - v0[k, j])
                    + Minv[k, i, j] * (S[row_tau, k, j] - t0[k, j]))
        S[row_a, k, i] = acc


@njit(cache=True, inline="always")
def _plant_step(h, X, C, P, S, A, Minv, Aq, Av, a0, q0, v0, t0, k):
    """One Heun + ETD2 plant step of run k on the linearised rigid-body model."""
    n = X.shape[2]
    for j in range(n):
        kern.stage0_kj(X, C, P, S, k, j)
    _accelerations(Minv, Aq, Av, a0, q0, v0, t0, X, kern.X_Q, kern.X_V, S, kern.S_TAU0, kern.S_A0, k)
    for j in range(n):
        kern.predictor_kj(h, X, C, P, S, k, j)
    _accelerations(Minv, Aq, Av, a0, q0, v0, t0, S, kern.S_QS, kern.S_VS, S, kern.S_TAU1, kern.S_A1, k)
    for j in range(n):
        kern.corrector_kj(h, X, C, P, S, A, k, j)


f8_1, f8_2, f8_3, f8_4 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1], types.float64[:, :, :, ::1]
i8_1, i8_2 = types.int64[::1], types.int64[:, ::1]
# The law's type as a first-class function: the kernel is compiled (and cached) once for every law.
LAW_TYPE = types.FunctionType(types.float64(types.float64, types.float64, f8_3, f8_3, f8_3, types.int64,
                                            types.int64, types.float64))
N_ARRAYS3 = 14  # the 3-D arrays of ``run``, in the order of ``loop``'s tuple


@njit(cache=True, inline="always")
def _sample(k, r, law, measured, theta_r, theta_rd, X, Mt, Z, noise, G, LS, O, C, A, B, P, N, scal, mode, alive,
            Rec, rec_of, rec_src):
    """Measure, control and record run r at sample k."""
    ts = scal[2]
    if measured:
        measure_k(X, N, mode, scal[0], scal[1], noise[k if noise.shape[0] > 1 else 0], ts, Mt, Z, k == 0, r)
    kern.control_k(law, measured, theta_r[k], theta_rd[k], Mt, P, G, LS, O, alive, C, A, ts, B,
                   k % max(B.shape[0], 1), r)
    i = rec_of[k]
    if i >= 0:
        for t in range(rec_src.shape[0]):
            kind, row = rec_src[t, 0], rec_src[t, 1]
            for j in range(X.shape[2]):
                Rec[t, r, i, j] = X[row, r, j] if kind == 0 else (C[row, r, j] if kind == 1 else O[row, r, j])


@njit(cache=True)
def _segment(k0, k1, p0, p1, law, measured, sub, h, ref, A3, A2, A1, scal, mode, alive, Rec, rec_of, rec_src):
    """Runs ``[k0, k1)`` over plant steps ``[p0, p1)`` from Pinocchio's evaluation at step p0.

    A sample instant k = p / sub inside the range is measured and controlled
    first; the last sample (p1 = all steps) is done at the end. Runs are
    independent: each goes through the whole segment in turn. The tuples are
    unpacked here, once (an array taken from a tuple costs a reference count).
    """
    X, Mt, Z, noise, G, LS, O, C, A, B, S = A3[0], A3[1], A3[2], A3[3], A3[4], A3[5], A3[6], A3[7], A3[8], A3[9], A3[10]
    Minv, Aq, Av = A3[11], A3[12], A3[13]
    P, a0, q0, v0, t0 = A2[0], A2[1], A2[2], A2[3], A2[4]
    N, lower, upper, died_at = A1[0], A1[1], A1[2], A1[3]
    theta_r, theta_rd = ref[0], ref[1]
    ts, margin = scal[2], scal[3]
    total = (theta_r.shape[0] - 1) * sub
    for r in range(k0, k1):
        for p in range(p0, p1):
            if p % sub == 0:
                _sample(p // sub, r, law, measured, theta_r, theta_rd, X, Mt, Z, noise, G, LS, O, C, A, B, P, N,
                        scal, mode, alive, Rec, rec_of, rec_src)
            _plant_step(h, X, C, P, S, A, Minv, Aq, Av, a0, q0, v0, t0, r)
            if (p + 1) % sub == 0:
                if alive[r] and not kern.check_alive_k(X, S, lower, upper, margin, alive, r):
                    died_at[r] = ((p + 1) // sub) * ts
                if not alive[r]:
                    kern.freeze_k(X, S, r)
        keep_state(q0, v0, t0, X, S, r)
        if p1 == total:
            _sample(p1 // sub, r, law, measured, theta_r, theta_rd, X, Mt, Z, noise, G, LS, O, C, A, B, P, N,
                    scal, mode, alive, Rec, rec_of, rec_src)


@njit(cache=True, parallel=True)
def _segment_parallel(chunks, p0, p1, law, measured, sub, h, ref, A3, A2, A1, scal, mode, alive, Rec, rec_of,
                      rec_src):
    """:func:`_segment` over the run chunks ``[chunks[c], chunks[c + 1])``, one thread each."""
    for c in prange(chunks.shape[0] - 1):
        _segment(chunks[c], chunks[c + 1], p0, p1, law, measured, sub, h, ref, A3, A2, A1, scal, mode, alive,
                 Rec, rec_of, rec_src)


class Dynamics:
    """The rigid-body model linearised at the kept state, per run, from Pinocchio.

    ``computeABADerivatives`` at ``(q0, v0, tau0)`` gives the acceleration
    ``a0``, its derivatives ``A_q``, ``A_v`` and ``M^-1`` (its derivative in
    the torque).
    """

    def __init__(self, model: pin.Model, X: np.ndarray, tau0: np.ndarray):
        K, n = X.shape[1], X.shape[2]
        self.model, self.data = model, model.createData()
        self.q0, self.v0 = X[kern.X_Q].copy(), X[kern.X_V].copy()
        self.tau0 = np.ascontiguousarray(tau0, dtype=float)
        d = self.data
        if K == 1:
            # The kernel reads Pinocchio's own (row-major) results in place: no copies.
            self.Minv, self.Aq, self.Av, self.a0 = d.Minv[None], d.ddq_dq[None], d.ddq_dv[None], d.ddq[None]
            self.args = (model, d, self.q0[0], self.v0[0], self.tau0[0])
            self.evaluate = self._evaluate_one
            return
        self.Minv, self.Aq, self.Av = np.zeros((K, n, n)), np.zeros((K, n, n)), np.zeros((K, n, n))
        self.a0 = np.zeros((K, n))
        self.rows = [(self.q0[k], self.v0[k], self.tau0[k], self.a0[k], self.Aq[k], self.Av[k], self.Minv[k])
                     for k in range(K)]

    def evaluate(self) -> None:
        """Pinocchio at the kept state of every run."""
        model, data, aba_derivatives = self.model, self.data, pin.computeABADerivatives
        for q, v, tau, a, Aq, Av, Minv in self.rows:
            Aq[:], Av[:], Minv[:] = aba_derivatives(model, data, q, v, tau)
            a[:] = data.ddq

    def _evaluate_one(self) -> None:
        pin.computeABADerivatives(*self.args)


@njit(cache=True, inline="always")
def keep_state(q0, v0, t0, X, S, k):
    """Run k's state and last torque, the point of the next linearisation."""
    for i in range(X.shape[2]):
        q0[k, i] = X[0, k, i]
        v0[k, i] = X[1, k, i]
        t0[k, i] = S[kern.S_TAU1, k, i]


RUN_SIGNATURE = (LAW_TYPE, types.boolean, types.int64, types.int64, types.int64, types.float64, types.UniTuple(f8_2, 2),
                 types.UniTuple(f8_3, N_ARRAYS3), types.UniTuple(f8_2, 5), types.UniTuple(f8_1, 4),
                 types.UniTuple(types.float64, 4), types.int64, types.boolean[::1], f8_4, i8_1, i8_2, i8_1)


@njit(cache=True)
def run(law, measured, every, split, sub, h, ref, A3, A2, A1, scal, mode, alive, Rec, rec_of, rec_src, chunks):
    """The whole simulation as a generator: it yields before each segment for Pinocchio's evaluation.

    Segments are ``every`` plant steps long, except that one ends at plant
    step ``split`` (the path's end, where the caller keeps the accumulators);
    ``split`` = all steps leaves the segments as they were.

    Resuming a compiled generator costs far less than a compiled call (no
    arguments to unbox), and the law is a first-class function, so this
    compiles once for every controller. ``chunks`` splits the runs among
    threads (two entries ``[0, K]``: one thread, no parallel region).
    """
    total = (ref[0].shape[0] - 1) * sub
    K = alive.shape[0]
    p0 = 0
    while p0 < total:
        yield p0
        p1 = min(p0 + every, total)
        if p0 < split < p1:
            p1 = split
        if chunks.shape[0] > 2:
            _segment_parallel(chunks, p0, p1, law, measured, sub, h, ref, A3, A2, A1, scal, mode, alive, Rec,
                              rec_of, rec_src)
        else:
            _segment(0, K, p0, p1, law, measured, sub, h, ref, A3, A2, A1, scal, mode, alive, Rec, rec_of,
                     rec_src)
        p0 = p1


def _chunks(K: int, threads: int) -> np.ndarray:
    """Run boundaries of ``threads`` near-equal chunks (set numba's thread count to match)."""
    threads = max(1, min(threads, K))
    if threads > 1:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    return np.linspace(0, K, threads + 1).round().astype(np.int64)


def compiled_run():
    """:func:`run` compiled for ``RUN_SIGNATURE`` (from numba's cache after the first time), then locked."""
    if not run.signatures:
        # Start numba's threading layer first: the cached generator calls a parallel
        # function, whose scheduler symbols (allocate_sched ...) must be loaded before the
        # cache is (else "LLVM ERROR: Symbol not found: allocate_sched", an abort).
        numba.get_num_threads()
        run.compile(RUN_SIGNATURE)
        run.disable_compile()
    return run


def loop(run_, theta_r: np.ndarray, theta_rd: np.ndarray, every: int) -> None:
    """Run the whole simulation of ``run_`` (a :class:`pinvsc.sim.loop._Run`), Pinocchio every ``every`` steps."""
    st, sensor = run_.settings, run_.sensor
    X, K, n, M = run_.X, run_.X.shape[1], run_.X.shape[2], run_.M
    ts = st.sample_period
    names = list(run_.traces)
    src = {"q": (0, kern.X_Q), "qd": (0, kern.X_V), "current": (0, kern.X_I),
           "voltage": (1, kern.C_U), "e": (1, kern.C_E), "ed": (1, kern.C_ED)}
    rec_src = np.array([src[nm] if nm in src else (2, run_.law_traces.index(nm)) for nm in names],
                       dtype=np.int64).reshape(len(names), 2)
    Rec = np.empty((len(names), K, len(run_.rec_idx), n))
    rec_of = np.full(M + 1, -1, dtype=np.int64)
    rec_of[run_.rec_idx] = np.arange(len(run_.rec_idx))
    D = run_.arm.drive_arrays
    tau0 = D.gear_ratio * D.torque_constant * X[kern.X_I] - run_.arm.friction(X[kern.X_V])
    dyn = Dynamics(run_.arm.model, X, tau0)
    A3 = (X, X if sensor.perfect else run_.Mt, run_.Z, sensor.noise(M + 1, K, n), run_.G, run_.law_state, run_.O,
          run_.C, run_.A, run_.B, run_.S, dyn.Minv, dyn.Aq, dyn.Av)
    A2 = (run_.P, dyn.a0, dyn.q0, dyn.v0, dyn.tau0)
    A1 = (np.ascontiguousarray(run_.P[kern.P_N]), run_.arm.lower_limits, run_.arm.upper_limits, run_.died_at)
    scal = (float(sensor.resolution), float(sensor.filter_gain(ts)), float(ts), float(st.divergence_margin))
    kernel, law = compiled_run(), run_.law
    try:  # the law becomes a LAW_TYPE here: a law of another shape is an error now, in its words
        split = run_.split * int(st.substeps)  # the path's end, in plant steps
        steps = kernel(law, not sensor.perfect, int(every), split, int(st.substeps), float(run_.h), (theta_r, theta_rd),
                       A3, A2, A1, scal, int(sensor.mode()), run_.alive, Rec, rec_of, rec_src, _chunks(K, st.threads))
    except Exception as exc:  # numba's typing errors share no public base with its TypeErrors
        raise ParameterError(
            f"the controller's law {getattr(law, '__name__', law)!r} does not compile as "
            "law(e, ed, G, S, O, k, j, dt) -> float (float64 e, ed, dt; C-contiguous float64 arrays G, S, O; "
            f"int64 k, j; pinvsc.control.base): {str(exc).strip().splitlines()[0]}") from None
    evaluate, A = dyn.evaluate, run_.A
    for p0 in steps:
        if p0 == split:
            run_.A_path = A.copy()
        evaluate()
    if run_.A_path is None:  # the path ends with the run (no hold)
        run_.A_path = A.copy()
    for i, nm in enumerate(names):
        run_.traces[nm] = Rec[i]
