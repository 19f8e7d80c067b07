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
from dataclasses import asdict, replace

import numpy as np
import pinocchio as pin

from . import _kernels as kern
from .controllers import PD, VSC, Controller
from .errors import ChoiceError, ParameterError
from .reference import Reference
from .results import SimResult
from .settings import SETTINGS_FIELDS, SimSettings
from .robot import Robot

INITIAL_STATES = ("equilibrium", "holding", "reference")
RECORDS = ("full", "metrics")
RECORD_PERIOD = 1e-3  # [s] default spacing of recorded traces (rounded to a multiple of T_s)


def resolve_settings(arm: Robot, settings: SimSettings | None = None, **overrides) -> SimSettings:
    """The arm's settings, replaced by ``settings`` if given, then by the non-None ``overrides``."""
    base = settings if settings is not None else getattr(arm, "sim_settings", None) or SimSettings()
    if not isinstance(base, SimSettings):
        raise ParameterError(f"settings must be a pinvsc.SimSettings, got {type(base).__name__}")
    unknown = set(overrides) - set(SETTINGS_FIELDS)
    if unknown:
        raise ParameterError(f"unknown simulation settings {sorted(unknown)}; valid: {', '.join(SETTINGS_FIELDS)}")
    given = {k: v for k, v in overrides.items() if v is not None}
    return replace(base, **given) if given else base


def _validate(settings: SimSettings, ref: Reference) -> tuple[int, int, float]:
    ts = settings.sample_period
    if not (np.isfinite(ts) and ts > 0):
        raise ParameterError(f"sample_period={ts!r} must be > 0 [s]")
    if int(settings.substeps) != settings.substeps or settings.substeps < 1:
        raise ParameterError(f"substeps={settings.substeps!r} must be an integer >= 1")
    if int(settings.delay) != settings.delay or settings.delay < 0:
        raise ParameterError(f"delay={settings.delay!r} must be a whole number of samples >= 0")
    if settings.initial not in INITIAL_STATES:
        raise ChoiceError("initial", settings.initial, INITIAL_STATES)
    horizon = ref.duration if settings.horizon is None else float(settings.horizon)
    if not (np.isfinite(horizon) and horizon > 0):
        raise ParameterError(f"horizon={settings.horizon!r} must be > 0 [s]")
    M = int(round(horizon / ts))
    if M < 1:
        raise ParameterError(f"horizon {horizon} s is shorter than one sample period {ts} s")
    if settings.record_period is None:
        every = max(1, int(round(RECORD_PERIOD / ts)))
    else:
        every = int(round(settings.record_period / ts))
    if settings.record_period is not None and (
            every < 1 or abs(every * ts - settings.record_period) > 1e-9 * settings.record_period):
        raise ParameterError(
            f"record_period={settings.record_period!r} must be a positive multiple of "
            f"sample_period={ts!r}"
        )
    return M, every, horizon


def _initial_state(arm: Robot, ref0: dict, controller: Controller, gains, initial: str, K: int):
    n = arm.nv
    D = arm.drive_arrays
    q = np.repeat(ref0["q"][None, :], K, axis=0)
    v = np.repeat(ref0["qd"][None, :], K, axis=0)
    if initial == "reference":
        return q, v, np.zeros((K, n))
    q_ref = q.copy()
    scale = D.gear_ratio * D.torque_constant  # joint torque per amp
    I = np.zeros((K, n))
    for it in range(50 if initial == "equilibrium" else 1):
        g = arm.gravity(q)
        I = g / scale
        if initial != "equilibrium" or (isinstance(controller, VSC) and controller.switch == "sign"):
            break
        u_need = D.resistance * I  # at rest: U = R I
        p1, p2, p3, p4 = gains
        if isinstance(controller, PD):
            gain = p1  # U = K_p e
            linear = np.ones_like(u_need, dtype=bool)
        else:
            gain = p2 * p3 * p1 / p4  # U = gamma K_sigma lambda e / delta inside the layer
            linear = np.abs(u_need) < p2
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(linear & (gain > 0), u_need / gain, 0.0)
        q_new = q_ref - e / D.gear_ratio
        if np.max(np.abs(q_new - q)) < 1e-15:
            q = q_new
            break
        q = q_new
    return q, v, I


def simulate(
    arm: Robot,
    ref: Reference,
    controller: Controller,
    settings: SimSettings | None = None,
    *,
    sample_period: float | None = None,
    substeps: int | None = None,
    delay: int | None = None,
    record_period: float | None = None,
    horizon: float | None = None,
    initial: str | None = None,
    threads: int | None = None,
    record: str = "full",
) -> SimResult:
    """Simulate the arm following ``ref`` under ``controller`` (K runs at once).

    Args:
        arm: the robot with drives.
        ref: the reference (tool line, joint and motor references).
        controller: a :class:`VSC` or :class:`PD`; a batch of K gain sets runs
            K arms in lock-step, a single gain set is K = 1.
        settings: a :class:`SimSettings`; default the arm's own
            (``arm.sim_settings``: for the paper arm its digital
            controller's period, delay and plant step, docs/paper-arm.md).
        sample_period, substeps, delay, record_period, horizon, initial,
            threads: override the field of that name of ``settings`` (None
            keeps it); see :class:`SimSettings`.
        record: ``"full"`` records every trace; ``"metrics"`` only those the
            metrics need (q, e, U), for optimisation.

    Returns:
        :class:`SimResult`; runs that diverge are flagged, never raised.
    """
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller must be a pinvsc.VSC or pinvsc.PD, got {type(controller).__name__}")
    if record not in RECORDS:
        raise ChoiceError("record", record, RECORDS)
    n = arm.nv
    gains = controller.kernel_gains(n)
    K = gains[0].shape[0]
    settings = resolve_settings(arm, settings, sample_period=sample_period, substeps=substeps,
                                delay=delay, record_period=record_period, horizon=horizon,
                                initial=initial, threads=threads)
    threads = settings.threads
    if threads is None:
        # Small batches do not repay OpenMP's start-up, and OpenMP threads
        # spin-wait: on a busy machine extra threads can cost far more than
        # they give (see docs/simulation.md).
        threads = 1 if K < 32 else (os.cpu_count() or 1)
    threads = int(max(1, min(threads, K)))
    M, every, horizon = _validate(settings, ref)
    settings = replace(settings, threads=threads, substeps=int(settings.substeps), delay=int(settings.delay),
                       record_period=every * settings.sample_period)
    ts = settings.sample_period
    h = ts / settings.substeps
    wall0 = time.perf_counter()

    t_samples = np.arange(M + 1) * ts
    r = ref.sample(t_samples)
    theta_r = np.ascontiguousarray(r["theta"])
    theta_rd = np.ascontiguousarray(r["theta_d"])
    D, F = arm.drive_arrays, arm.friction_arrays
    tauh = D.inductance / D.resistance / h  # electrical time constant / step
    with np.errstate(divide="ignore", over="ignore"):
        E = np.where(tauh > 0, np.exp(-1.0 / np.where(tauh > 0, tauh, 1.0)), 0.0)
        one_minus_E = np.where(tauh > 0, -np.expm1(-1.0 / np.where(tauh > 0, tauh, 1.0)), 1.0)
    P = np.ascontiguousarray(np.stack([
        D.gear_ratio, D.torque_constant, D.back_emf_constant, D.resistance, E, tauh,
        F.viscous, F.coulomb, F.static, F.stribeck_velocity, F.regularization_velocity,
        D.voltage_limit, one_minus_E * tauh]))
    G = np.ascontiguousarray(np.stack(gains))

    X = np.zeros((3, K, n))
    X[kern.X_Q], X[kern.X_V], X[kern.X_I] = _initial_state(
        arm, {"q": r["q"][0], "qd": r["qd"][0]}, controller, gains, settings.initial, K)
    q, v, I = X[kern.X_Q], X[kern.X_V], X[kern.X_I]
    initial_state = {"q": q.copy(), "qd": v.copy(), "current": I.copy()}
    # computation delay: the last `delay` computed voltages, oldest first in
    # slot order; at rest they are the holding voltage R I
    B = np.repeat((D.resistance * I)[None], settings.delay, axis=0)
    S = np.zeros((7, K, n))
    C = np.zeros((6, K, n))
    A = np.zeros((7, K, n))
    alive = np.ones(K, dtype=np.bool_)
    died_at = np.full(K, np.nan)
    lower, upper = arm.lower_limits, arm.upper_limits

    rec_idx = list(range(0, M + 1, every))
    if rec_idx[-1] != M:
        rec_idx.append(M)
    T = len(rec_idx)
    names = ["q", "e", "voltage"] + (["qd", "current", "ed", "sigma", "u1", "u2"] if record == "full" else [])
    traces = {nm: np.empty((K, T, n)) for nm in names}
    sources = {"q": q, "e": C[kern.C_E], "voltage": C[kern.C_U], "qd": v, "current": I,
               "ed": C[kern.C_ED], "sigma": C[kern.C_SIGMA], "u1": C[kern.C_U1], "u2": C[kern.C_U2]}

    pool = pin.ModelPool(arm.model, threads)
    aba = pin.abaInParallel
    # Transposed views share memory with the (K, n) blocks: Pinocchio reads
    # and writes the (n, K) column-major matrices in place, no copies.
    qT, vT = q.T, v.T
    tau0T, a0T, qsT, vsT, tau1T, a1T = (S[i].T for i in (kern.S_TAU0, kern.S_A0, kern.S_QS,
                                                        kern.S_VS, kern.S_TAU1, kern.S_A1))
    control, predictor, corrector = kern.control, kern.predictor, kern.corrector
    check_alive = kern.check_alive
    stage0 = kern.stage0
    mode = controller.mode
    margin = settings.divergence_margin
    substeps_range = range(settings.substeps)
    rec_at = {idx: i for i, idx in enumerate(rec_idx)}
    n_slots = max(settings.delay, 1)
    any_dead = False
    for k in range(M + 1):
        control(theta_r[k], theta_rd[k], X, P, mode, G, alive, C, A, ts, B, k % n_slots)
        ri = rec_at.get(k)
        if ri is not None:
            for nm in names:
                traces[nm][:, ri] = sources[nm]
        if k == M:
            break
        for _ in substeps_range:
            stage0(X, C, P, S)
            aba(threads, pool, qT, vT, tau0T, a0T)
            predictor(h, X, C, P, S)
            aba(threads, pool, qsT, vsT, tau1T, a1T)
            corrector(h, X, C, P, S, A)
        if check_alive(X, lower, upper, margin, alive):
            died_at[np.isnan(died_at) & ~alive] = (k + 1) * ts
            any_dead = True
        if any_dead:
            kern.freeze_dead(X, alive)

    t_rec = t_samples[rec_idx]
    ref_rec = {key: val[rec_idx] for key, val in r.items()}
    return SimResult(
        arm=arm,
        reference=ref,
        controller=controller,
        settings=asdict(settings) | {"horizon": horizon, "record": record},
        t=t_rec,
        ref=ref_rec,
        traces=traces,
        diverged=~alive,
        diverged_at=died_at,
        energy_per_motor=A[kern.A_EPOS].copy(),
        signed_energy_per_motor=A[kern.A_ESIGNED].copy(),
        resistive_loss=A[kern.A_LOSSR].copy(),
        friction_loss=A[kern.A_LOSSF].copy(),
        peak_voltage=A[kern.A_PEAK].copy(),
        saturation_time=A[kern.A_SATTIME].copy(),
        reversals=A[kern.A_REV].copy(),
        final_state={"q": q.copy(), "qd": v.copy(), "current": I.copy()},
        initial_state=initial_state,
        wall_time=time.perf_counter() - wall0,
    )
