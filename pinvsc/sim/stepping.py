"""The simulation loop: one compiled generator for both integration modes.

Per sample: measure (the sensor), control (the law, the delay line,
the voltage statistics) and record; per plant step: the Heun + ETD2 stages
of :mod:`pinvsc.sim.kernels` (current, friction, energy integrals); per
sample's end: the divergence check. Each of these is written once, here,
for one run (``r``); the two modes only order them differently and take
the rigid-body accelerations from different places:

* **multirate** (``Spec.every`` = m > 1): the plant steps run in segments
  of m (one ends at the path's end), each run through the whole segment in
  turn (runs are independent: a batch is split among threads), each from
  its linearised model at the segment's start: computed here, run by run
  before the steps, by the ``linearise`` argument
  (:func:`pinvsc.sim.rigid.linearise`) when the
  :data:`~pinvsc.sim.state.Linearisation` carries the model's body array,
  else the generator yields ``LINEARISE`` before the segment and Python
  asks Pinocchio for every run (:class:`pinvsc.sim.multirate.Dynamics`);
* **the reference method** (``Spec.exact``, m = 1): at every plant step the
  generator does the first stage of every run and yields ``STAGE0``,
  Python calls Pinocchio's ``abaInParallel`` over the batch for the
  accelerations, the generator does the predictor and yields ``STAGE1``,
  Pinocchio again, and the generator does the corrector.

The accumulators are copied into ``State.A_path`` at the plant step where
the path ends (``Spec.split``), the hold's share being the whole run's
minus the path's. The controller's law and the sensor's law
(:mod:`pinvsc.control.sensor_base`; skipped for the perfect sensor,
``Spec.measured`` False, whose measurement is the state itself) are
first-class function arguments, so the generator is compiled once (and
cached) for every controller and sensor; so is ``linearise``, so that its
code is compiled (and optimised) once, not again inside each compiled
caller. Resuming the generator
costs about 0.2 us, far less than a compiled call. What it reads and
writes is named in :mod:`pinvsc.sim.state`; :func:`pinvsc.simulate`
builds it and answers the generator's yields with Pinocchio's calls.
"""

from __future__ import annotations

import threading

import numba
import numpy as np
from numba import njit, prange

from pinvsc.sim import kernels as kern
from pinvsc.sim import rigid
from pinvsc.sim.state import (LAW_TYPE, LINEAR_TYPE, LINEARISE_TYPE, SENSOR_LAW_TYPE, SPEC_TYPE, STATE_TYPE,
                              STEPS_TYPE)

# What the generator yields for: Pinocchio's linearisation (multirate), ABA at the first or second stage (exact).
LINEARISE, STAGE0, STAGE1 = 0, 1, 2


# The parts of a plant step :func:`_steps` does (bits): the sample, if one is due, and the first stage;
# the predictor; the corrector and, at a sample's end, the divergence check (after the last step, the last sample).
FIRST, SECOND, LAST = 1, 2, 4


@njit(cache=True, inline="always")
def _sample(k, r, law, sensor, measured, X, Mt, Z, LS, O, C, A, B, alive, Rec, spec):
    """Measure (the ``sensor``'s law), control (the controller's ``law``) and record run r at sample k."""
    if measured:
        noise = spec.noise[k if spec.noise.shape[0] > 1 else 0]
        sensor(X, spec.N, spec.sensor_params, noise, spec.period, Mt, Z, k == 0, r)
    last = spec.u_ff.shape[0] - 1  # the feedforward table: a row per sample, or one row of zeros (none)
    kern.control_k(law, measured, spec.theta_r[k], spec.theta_rd[k], Mt, spec.P, spec.G, LS, O, alive, C, A,
                   spec.period, B, k % max(B.shape[0], 1), r, spec.u_ff[min(k, last)],
                   spec.u_ff[min(k + B.shape[0], last)], spec.band)
    i = spec.rec_of[k]
    if i >= 0:
        rec_src = spec.rec_src
        for t in range(rec_src.shape[0]):
            kind, row = rec_src[t, 0], rec_src[t, 1]
            for j in range(X.shape[2]):
                Rec[t, r, i, j] = X[row, r, j] if kind == 0 else (C[row, r, j] if kind == 1 else O[row, r, j])


@njit(cache=True)
def _steps(k0, k1, p0, p1, parts, law, sensor, spec, state, lin):
    """Plant steps ``[p0, p1)`` of runs ``[k0, k1)``, run after run, the ``parts`` of each step.

    The rigid-body accelerations are the linearised model's (multirate) or,
    for the reference method (``spec.exact``), Pinocchio's, computed between
    the parts. The named tuples are unpacked here, once per call (an array
    taken from a tuple costs a reference count).
    """
    X, Mt, Z, LS, O, C, S, B, A = state.X, state.Mt, state.Z, state.LS, state.O, state.C, state.stages, state.B, state.A
    alive, died_at, Rec = state.alive, state.died_at, state.Rec
    P, lower, upper, h, sub, measured = spec.P, spec.lower, spec.upper, spec.h, spec.substeps, spec.measured
    Minv, Aq, Av, a0, q0, v0, t0 = lin.Minv, lin.Aq, lin.Av, lin.a0, lin.q0, lin.v0, lin.tau0
    linear = not spec.exact
    n = X.shape[2]
    total = (spec.theta_r.shape[0] - 1) * sub
    for r in range(k0, k1):
        for p in range(p0, p1):
            if parts & FIRST:
                if p % sub == 0:
                    _sample(p // sub, r, law, sensor, measured, X, Mt, Z, LS, O, C, A, B, alive, Rec, spec)
                for j in range(n):
                    kern.stage0_kj(X, C, P, S, r, j)
                if linear:
                    kern.linearised_accelerations(Minv, Aq, Av, a0, q0, v0, t0, X, kern.X_Q, kern.X_V,
                                                  S, kern.S_TAU0, kern.S_A0, r)
            if parts & SECOND:
                for j in range(n):
                    kern.predictor_kj(h, X, C, P, S, r, j)
                if linear:
                    kern.linearised_accelerations(Minv, Aq, Av, a0, q0, v0, t0, S, kern.S_QS, kern.S_VS,
                                                  S, kern.S_TAU1, kern.S_A1, r)
            if parts & LAST:
                for j in range(n):
                    kern.corrector_kj(h, X, C, P, S, A, r, j)
                if (p + 1) % sub == 0:
                    if alive[r] and not kern.check_alive_k(X, S, lower, upper, spec.margin, alive, r):
                        died_at[r] = ((p + 1) // sub) * spec.period
                    if not alive[r]:
                        kern.freeze_k(X, S, r)
        if parts & LAST:
            if linear:
                kern.keep_state(q0, v0, t0, X, S, r)
            if p1 == total:
                _sample(p1 // sub, r, law, sensor, measured, X, Mt, Z, LS, O, C, A, B, alive, Rec, spec)


@njit(cache=True)
def run(law, sensor, spec, state, lin, linearise, steps):
    """The whole simulation as a generator; it yields what Pinocchio must compute next.

    Multirate segments are ``every`` plant steps long, except that one ends
    at plant step ``split`` (the path's end); the reference method yields
    twice per plant step. All runs on this thread (a compiled model, no yields:
    :func:`run_serial`, :func:`run_parallel`).
    """
    K = state.alive.shape[0]
    total = (spec.theta_r.shape[0] - 1) * spec.substeps
    # int64 arguments, not literals: one compiled _steps rather than one per constant (compile time)
    zero, first, second, last = np.int64(0), np.int64(FIRST), np.int64(SECOND), np.int64(LAST)
    p0 = zero
    while p0 < total:
        if p0 == spec.split:
            kern.copy_runs(state.A_path, state.A, zero, K)
        if spec.exact:
            steps(zero, K, p0, p0 + 1, first, law, sensor, spec, state, lin)
            yield STAGE0
            steps(zero, K, p0, p0 + 1, second, law, sensor, spec, state, lin)
            yield STAGE1
            steps(zero, K, p0, p0 + 1, last, law, sensor, spec, state, lin)
            p0 += 1
        else:
            if lin.body.shape[0] == 0:  # no compiled model: Python asks Pinocchio
                yield LINEARISE
            p1 = min(p0 + spec.every, total)
            if p0 < spec.split < p1:
                p1 = spec.split
            for r in range(K if lin.body.shape[0] > 0 else 0):
                linearise(lin, r)
            steps(zero, K, p0, p1, first | second | last, law, sensor, spec, state, lin)
            p0 = p1
    if spec.split >= total:  # the path ends with the run (no hold)
        kern.copy_runs(state.A_path, state.A, zero, K)


@njit(cache=True, nogil=True)
def run_serial(law, sensor, spec, state, lin, linearise, steps):
    """The whole multirate simulation with a compiled linearisation (``lin.body`` set), on this thread, in
    one plain call: what :func:`run` does, yielding nothing. Without the GIL: simulations of other
    batches can run on other Python threads meanwhile (:func:`pinvsc.sim.batches.simulate_batches`)."""
    K = state.alive.shape[0]
    total = (spec.theta_r.shape[0] - 1) * spec.substeps
    zero, whole = np.int64(0), np.int64(FIRST | SECOND | LAST)
    p0 = zero
    while p0 < total:
        if p0 == spec.split:
            kern.copy_runs(state.A_path, state.A, zero, K)
        p1 = min(p0 + spec.every, total)  # a segment: every plant steps, or up to the path's end
        if p0 < spec.split < p1:
            p1 = spec.split
        for r in range(K):
            linearise(lin, r)
        steps(zero, K, p0, p1, whole, law, sensor, spec, state, lin)
        p0 = p1
    if spec.split >= total:  # the path ends with the run (no hold)
        kern.copy_runs(state.A_path, state.A, zero, K)


@njit(cache=True, parallel=True)
def _segment_parallel(p0, p1, law, sensor, spec, state, lin, linearise):
    """A multirate segment, plant steps ``[p0, p1)``, over the run chunks ``[chunks[c], chunks[c + 1])``,
    one thread each: each run's linearisation at the segment's start, then the chunk's steps
    (:func:`_steps`, whole steps; called, not passed: linked here it runs 6-8 % faster in batches)."""
    chunks = spec.chunks
    whole = np.int64(FIRST | SECOND | LAST)
    for c in prange(chunks.shape[0] - 1):
        for r in range(chunks[c], chunks[c + 1]):
            linearise(lin, r)
        _steps(chunks[c], chunks[c + 1], p0, p1, whole, law, sensor, spec, state, lin)


@njit(cache=True)
def run_parallel(law, sensor, spec, state, lin, linearise, steps):
    """:func:`run_serial` with each segment's chunks of runs on threads of their own (``Spec.chunks``);
    ``steps`` is taken for the one signature, :func:`_segment_parallel` calls :func:`_steps` itself."""
    K = state.alive.shape[0]
    total = (spec.theta_r.shape[0] - 1) * spec.substeps
    zero = np.int64(0)
    p0 = zero
    while p0 < total:
        if p0 == spec.split:
            kern.copy_runs(state.A_path, state.A, zero, K)
        p1 = min(p0 + spec.every, total)
        if p0 < spec.split < p1:
            p1 = spec.split
        _segment_parallel(p0, p1, law, sensor, spec, state, lin, linearise)
        p0 = p1
    if spec.split >= total:
        kern.copy_runs(state.A_path, state.A, zero, K)


RUN_SIGNATURE = (LAW_TYPE, SENSOR_LAW_TYPE, SPEC_TYPE, STATE_TYPE, LINEAR_TYPE, LINEARISE_TYPE, STEPS_TYPE)
# The forms of the loop (one signature, RUN_SIGNATURE). The generator is what any run can take; a multirate run with a
# compiled model (nearly every run) takes a plain call instead, on this thread or with its runs split
# among threads. Three functions, compiled as they are first needed, rather than one with branches: the
# generator takes 3 s to compile beyond what the serial loop shares with it (_steps, linearise: 5.5 s in
# all), the parallel one 4 s; and a serial loop that could also call the parallel function ran 15 %
# slower (K = 1: 12.2 against 10.6 ms).
KERNELS = {"serial": run_serial, "parallel": run_parallel, "generator": run}
_COMPILING = threading.RLock()  # threads that simulate at once: one compiles, the others find it compiled


def kernel_kind(exact: bool, compiled_model: bool, parallel: bool) -> str:
    """The loop a run takes (:data:`KERNELS`)."""
    if exact or not compiled_model:
        return "generator"
    return "parallel" if parallel else "serial"


def compiled_run(kind: str = "serial"):
    """The loop ``kind`` (:data:`KERNELS`) compiled for its signature (from numba's cache after the first
    time), then locked; so are the ``linearise`` and ``steps`` it is passed (:func:`compiled_linearise`,
    :func:`compiled_steps`): the process pools call this before they spawn their workers, which then load
    them from the cache."""
    fn = KERNELS[kind]
    with _COMPILING:
        _compile(fn, kind)
        compiled_linearise()
        compiled_steps()
    return fn


def _compile(fn, kind: str) -> None:
    """``fn`` (the loop ``kind``) compiled for :data:`RUN_SIGNATURE` unless it is, then locked."""
    if not fn.signatures:
        if kind == "parallel":
            # Start numba's threading layer first: the cached loop calls a parallel
            # function, whose scheduler symbols (allocate_sched ...) must be loaded before the
            # cache is (else "LLVM ERROR: Symbol not found: allocate_sched", an abort).
            numba.get_num_threads()
        fn.compile(RUN_SIGNATURE)
        fn.disable_compile()


def compiled_linearise():
    """:func:`pinvsc.sim.rigid.linearise` compiled for ``LINEARISE_TYPE`` (cached likewise), then locked."""
    fn = rigid.linearise
    with _COMPILING:
        if not fn.signatures:
            fn.compile(LINEARISE_TYPE.signature.args)
            fn.disable_compile()
    return fn


def compiled_steps():
    """:func:`_steps` compiled for ``STEPS_TYPE`` (cached likewise), then locked: passed to :func:`run` as a
    first-class function, so that its code is compiled and optimised once, not again inside each caller."""
    with _COMPILING:
        if not _steps.signatures:
            _steps.compile(STEPS_TYPE.signature.args)
            _steps.disable_compile()
    return _steps

