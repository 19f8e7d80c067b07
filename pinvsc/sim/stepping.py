"""The simulation loop: one compiled generator for both integration modes.

Per sample: measure (the sensor), control (the law, the delay line,
the voltage statistics) and record; per plant step: the Heun + ETD2 stages
of :mod:`pinvsc.sim.kernels` (current, friction, energy integrals); per
sample's end: the divergence check. Each of these is written once, here,
for one run (``r``); the two modes only order them differently and take
the rigid-body accelerations from different places:

* **multirate** (``Spec.every`` = m > 1): the generator yields
  ``LINEARISE`` every m plant steps (and at the path's end), Python asks
  Pinocchio for the linearised model (:class:`pinvsc.sim.multirate.Dynamics`),
  and the m steps run compiled, each run through the whole segment in turn
  (runs are independent: a batch is split among threads);
* **the reference method** (``Spec.exact``, m = 1): at every plant step the
  generator does the first stage of every run and yields ``STAGE0``,
  Python calls Pinocchio's ``abaInParallel`` over the batch for the
  accelerations, the generator does the predictor and yields ``STAGE1``,
  Pinocchio again, and the generator does the corrector.

The accumulators are copied into ``State.A_path`` at the plant step where
the path ends (``Spec.split``), the hold's share being the whole run's
minus the path's. The law is a first-class function argument, so the
generator is compiled once (and cached) for every controller; resuming it
costs about 0.2 us, far less than a compiled call.
"""

from __future__ import annotations

from functools import partial

import numba
import numpy as np
import pinocchio as pin
from numba import njit, prange

from pinvsc.control.sensors import measure_k
from pinvsc.errors import ParameterError
from pinvsc.sim import kernels as kern
from pinvsc.sim.multirate import LINEAR_TYPE, Dynamics, keep_state, linearised_accelerations, no_linearisation
from pinvsc.sim.state import LAW_TYPE, SPEC_TYPE, STATE_TYPE

# What the generator yields for: Pinocchio's linearisation (multirate), ABA at the first or second stage (exact).
LINEARISE, STAGE0, STAGE1 = 0, 1, 2


@njit(cache=True, inline="always")
def _sample(k, r, law, spec, state):
    """Measure, control and record run r at sample k."""
    if spec.measured:
        measure_k(state.X, spec.N, spec.mode, spec.resolution, spec.alpha,
                  spec.noise[k if spec.noise.shape[0] > 1 else 0], spec.period, state.Mt, state.Z, k == 0, r)
    kern.control_k(law, spec.measured, spec.theta_r[k], spec.theta_rd[k], state.Mt, spec.P, spec.G, state.LS,
                   state.O, state.alive, state.C, state.A, spec.period, state.B, k % max(state.B.shape[0], 1), r)
    i = spec.rec_of[k]
    if i >= 0:
        X, C, O, Rec, rec_src = state.X, state.C, state.O, state.Rec, spec.rec_src
        for t in range(rec_src.shape[0]):
            kind, row = rec_src[t, 0], rec_src[t, 1]
            for j in range(X.shape[2]):
                Rec[t, r, i, j] = X[row, r, j] if kind == 0 else (C[row, r, j] if kind == 1 else O[row, r, j])


@njit(cache=True, inline="always")
def _first_stage(p, r, law, spec, state, lin):
    """Plant step p of run r, up to the first stage's accelerations (the sample first, if one is due)."""
    if p % spec.substeps == 0:
        _sample(p // spec.substeps, r, law, spec, state)
    X, S = state.X, state.S
    for j in range(X.shape[2]):
        kern.stage0_kj(X, state.C, spec.P, S, r, j)
    if not spec.exact:
        linearised_accelerations(lin, X, kern.X_Q, kern.X_V, S, kern.S_TAU0, kern.S_A0, r)


@njit(cache=True, inline="always")
def _second_stage(r, spec, state, lin):
    """The predictor of run r and the second stage's accelerations."""
    X, S = state.X, state.S
    for j in range(X.shape[2]):
        kern.predictor_kj(spec.h, X, state.C, spec.P, S, r, j)
    if not spec.exact:
        linearised_accelerations(lin, S, kern.S_QS, kern.S_VS, S, kern.S_TAU1, kern.S_A1, r)


@njit(cache=True, inline="always")
def _last_stage(p, r, spec, state):
    """The corrector of run r at plant step p; at a sample's end, the divergence check."""
    X, S, alive = state.X, state.S, state.alive
    for j in range(X.shape[2]):
        kern.corrector_kj(spec.h, X, state.C, spec.P, S, state.A, r, j)
    if (p + 1) % spec.substeps == 0:
        if alive[r] and not kern.check_alive_k(X, S, spec.lower, spec.upper, spec.margin, alive, r):
            state.died_at[r] = ((p + 1) // spec.substeps) * spec.period
        if not alive[r]:
            kern.freeze_k(X, S, r)


@njit(cache=True)
def _segment(k0, k1, p0, p1, law, spec, state, lin):
    """Runs ``[k0, k1)`` over plant steps ``[p0, p1)`` on the model linearised at step p0, run after run."""
    for r in range(k0, k1):
        for p in range(p0, p1):
            _first_stage(p, r, law, spec, state, lin)
            _second_stage(r, spec, state, lin)
            _last_stage(p, r, spec, state)
        keep_state(lin, state.X, state.S, r)


@njit(cache=True, parallel=True)
def _segment_parallel(p0, p1, law, spec, state, lin):
    """:func:`_segment` over the run chunks ``[chunks[c], chunks[c + 1])``, one thread each."""
    chunks = spec.chunks
    for c in prange(chunks.shape[0] - 1):
        _segment(chunks[c], chunks[c + 1], p0, p1, law, spec, state, lin)


@njit(cache=True)
def run(law, spec, state, lin):
    """The whole simulation as a generator; it yields what Pinocchio must compute next.

    Multirate segments are ``every`` plant steps long, except that one ends
    at plant step ``split`` (the path's end); the reference method yields
    twice per plant step. The last sample is done after the last step.
    """
    K = state.alive.shape[0]
    M = spec.theta_r.shape[0] - 1
    total = M * spec.substeps
    p0 = 0
    while p0 < total:
        if p0 == spec.split:
            state.A_path[:] = state.A
        if spec.exact:
            for r in range(K):
                _first_stage(p0, r, law, spec, state, lin)
            yield STAGE0
            for r in range(K):
                _second_stage(r, spec, state, lin)
            yield STAGE1
            for r in range(K):
                _last_stage(p0, r, spec, state)
            p0 += 1
        else:
            yield LINEARISE
            p1 = min(p0 + spec.every, total)
            if p0 < spec.split < p1:
                p1 = spec.split
            if spec.chunks.shape[0] > 2:
                _segment_parallel(p0, p1, law, spec, state, lin)
            else:
                _segment(0, K, p0, p1, law, spec, state, lin)
            p0 = p1
    for r in range(K):
        _sample(M, r, law, spec, state)
    if spec.split >= total:  # the path ends with the run (no hold)
        state.A_path[:] = state.A


def chunks(K: int, threads: int, exact: bool) -> np.ndarray:
    """Run boundaries of ``threads`` near-equal chunks (and numba's thread count to match).

    The reference method's threads are Pinocchio's: its compiled part is one chunk.
    """
    threads = 1 if exact else max(1, min(threads, K))
    if threads > 1:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    return np.linspace(0, K, threads + 1).round().astype(np.int64)


RUN_SIGNATURE = (LAW_TYPE, SPEC_TYPE, STATE_TYPE, LINEAR_TYPE)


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


def _pinocchio_calls(arm, spec, state, threads):
    """The linearisation the kernel reads and what Python calls for each thing it yields."""
    X, S = state.X, state.S
    if spec.exact:
        pool = pin.ModelPool(arm.model, threads)
        # Transposed views share memory with the (K, n) blocks: Pinocchio reads
        # and writes the (n, K) column-major matrices in place, no copies.
        first = partial(pin.abaInParallel, threads, pool, X[kern.X_Q].T, X[kern.X_V].T, S[kern.S_TAU0].T,
                        S[kern.S_A0].T)
        second = partial(pin.abaInParallel, threads, pool, S[kern.S_QS].T, S[kern.S_VS].T, S[kern.S_TAU1].T,
                         S[kern.S_A1].T)
        return no_linearisation(), (None, first, second)
    D = arm.drive_arrays
    tau0 = D.gear_ratio * D.torque_constant * X[kern.X_I] - arm.friction(X[kern.X_V])
    dyn = Dynamics(arm.model, X, tau0)
    return dyn.linear, (dyn.evaluate, None, None)


def integrate(arm, law, spec, state, threads: int) -> None:
    """Run the whole simulation: the compiled loop, Pinocchio whenever it yields."""
    lin, calls = _pinocchio_calls(arm, spec, state, threads)
    kernel = compiled_run()
    try:  # the law becomes a LAW_TYPE here: a law of another shape is an error now, in its words
        steps = kernel(law, spec, state, lin)
    except Exception as exc:  # numba's typing errors share no public base with its TypeErrors
        raise ParameterError(
            f"the controller's law {getattr(law, '__name__', law)!r} does not compile as "
            "law(e, ed, G, S, O, k, j, dt) -> float (float64 e, ed, dt; C-contiguous float64 arrays G, S, O; "
            f"int64 k, j; pinvsc.control.base): {str(exc).strip().splitlines()[0]}") from None
    for what in steps:
        calls[what]()
