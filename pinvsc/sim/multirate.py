"""Multirate plant integration: the rigid-body model linearised every m plant steps.

With the reflected rotor inertia ``N^2 J_m`` on the diagonal of ``M(q)``,
the rigid-body terms change little over many plant steps, while the
current, the friction and the controller change at every one. So every
``m`` plant steps the simulation computes, per run, the forward dynamics
and its derivatives at the current state ``(q0, v0)`` and the last torque
``tau0`` (what Pinocchio's ``computeABADerivatives`` gives), and in
between integrates the linearised model

    qdd = a0 + A_q (q - q0) + A_v (qd - v0) + M^-1(q0) (tau - tau0),

with ``a0 = ABA(q0, v0, tau0)``, ``A_q``, ``A_v`` its derivatives and
``tau = N K_t I - b(qd)`` at the fine step. The model is exact at the
linearisation point and its error is second order in the state's change
over the interval (a chattering velocity is followed, not extrapolated).

Everything between two evaluations (sensor, control law, delay, Heun +
ETD2 plant steps, energy integrals, divergence checks, recording) is the
simulation loop of :mod:`pinvsc.sim.stepping`, one compiled generator;
this module is the default ``m`` and :class:`Dynamics`, which sets up the
linearisation the loop reads (:data:`pinvsc.sim.state.Linearisation`, used
by :func:`pinvsc.sim.kernels.linearised_accelerations`). For an arm of
revolute and prismatic joints (every arm pinvsc loads from a URDF) the loop
computes it itself, run by run at the start of each segment, on its
threads (:func:`pinvsc.sim.rigid.linearise`, from the model exported once
into an array); for any other model it yields to Python, which asks
Pinocchio run after run (:meth:`Dynamics.evaluate`). ``m = 1`` is not this
scheme: it is the reference method (ABA at both Heun stages of every step,
Pinocchio's ``abaInParallel``), a mode of the same loop. The default ``m``,
its rationale and the measured errors are in docs/simulation.md.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from pinvsc.sim import kernels as kern
from pinvsc.sim import rigid
from pinvsc.sim.state import LAW_TYPE, Linearisation  # noqa: F401 (LAW_TYPE re-exported)
from pinvsc.sim.stepping import compiled_run  # noqa: F401 (re-exported: the kernel that workers load first)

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


class Dynamics:
    """The rigid-body model linearised at the kept state, per run.

    ``a0 = ABA(q0, v0, tau0)``, its derivatives ``A_q``, ``A_v`` and ``M^-1``
    (its derivative in the torque); ``linear`` is the :data:`Linearisation`
    the loop reads. For a model of the joints :mod:`pinvsc.sim.rigid`
    supports (``linear.body``, the model exported into an array), the loop
    computes them itself, run by run at the start of each segment; for any
    other (``linear.body`` empty), ``evaluate`` asks Pinocchio
    (``computeABADerivatives``), run after run, whenever the loop yields
    ``LINEARISE``.
    """

    def __init__(self, model: pin.Model, X: np.ndarray, tau0: np.ndarray):
        K, n = X.shape[1], X.shape[2]
        self.model = model
        q0, v0 = X[kern.X_Q].copy(), X[kern.X_V].copy()
        tau0 = np.ascontiguousarray(tau0, dtype=float)
        body = rigid.export(model)
        self.linear = lin = Linearisation(
            Minv=np.zeros((K, n, n)), Aq=np.zeros((K, n, n)), Av=np.zeros((K, n, n)), a0=np.zeros((K, n)),
            q0=q0, v0=v0, tau0=tau0, body=rigid.no_model() if body is None else body,
            W=np.zeros(rigid.work_shape(0 if body is None else K, n)))
        if body is None:
            self.data = model.createData()
            self.rows = [(lin.q0[k], lin.v0[k], lin.tau0[k], lin.a0[k], lin.Aq[k], lin.Av[k], lin.Minv[k])
                         for k in range(K)]

    def evaluate(self) -> None:
        """Pinocchio at the kept state of every run (a model :mod:`pinvsc.sim.rigid` does not support)."""
        model, data, aba_derivatives = self.model, self.data, pin.computeABADerivatives
        for q, v, tau, a, Aq, Av, Minv in self.rows:
            Aq[:], Av[:], Minv[:] = aba_derivatives(model, data, q, v, tau)
            a[:] = data.ddq
