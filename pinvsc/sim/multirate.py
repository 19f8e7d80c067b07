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
ETD2 plant steps, energy integrals, divergence checks, recording) is the
simulation loop of :mod:`pinvsc.sim.stepping`, one compiled generator
resumed once per interval; this module is what it reads the rigid-body
accelerations from: the linearisation (:data:`Linearisation`, kept up to
date by :class:`Dynamics`) and :func:`linearised_accelerations`. ``m = 1``
is not this scheme: it is the reference method (ABA at both Heun stages of
every step), a mode of the same loop. The default ``m``, its rationale and
the measured errors are in docs/simulation.md.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
import pinocchio as pin
from numba import njit, types

from pinvsc.sim import kernels as kern
from pinvsc.sim.state import LAW_TYPE, f8_2, f8_3  # noqa: F401 (LAW_TYPE re-exported)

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


LINEAR_FIELDS = {
    "Minv": f8_3,  # (K, n, n) M^-1(q0), the acceleration's derivative in the torque
    "Aq": f8_3,  # (K, n, n) its derivative in q
    "Av": f8_3,  # (K, n, n) its derivative in v
    "a0": f8_2,  # (K, n) the acceleration at the linearisation point
    "q0": f8_2,  # (K, n) the point: joint positions
    "v0": f8_2,  # (K, n) velocities
    "tau0": f8_2,  # (K, n) and torques
}
Linearisation = namedtuple("Linearisation", LINEAR_FIELDS)
LINEAR_TYPE = types.NamedTuple(tuple(LINEAR_FIELDS.values()), Linearisation)


def no_linearisation() -> Linearisation:
    """An empty :data:`Linearisation`, for the reference method (which never reads it)."""
    return Linearisation(*(np.zeros((0,) * (3 if t is f8_3 else 2)) for t in LINEAR_FIELDS.values()))


@njit(cache=True, inline="always")
def linearised_accelerations(lin, Y, row_q, row_v, S, row_tau, row_a, k):
    """Run k's ``qdd`` from the model linearised at the last evaluation, into ``S[row_a, k]``.

    ``qdd = a0 + A_q (q - q0) + A_v (v - v0) + M^-1 (tau - tau0)``; q and v
    are rows ``row_q``, ``row_v`` of ``Y`` (the state, or the predicted
    stage), tau row ``row_tau`` of ``S``.
    """
    Minv, Aq, Av, a0, q0, v0, t0 = lin.Minv, lin.Aq, lin.Av, lin.a0, lin.q0, lin.v0, lin.tau0
    n = a0.shape[1]
    for i in range(n):
        acc = a0[k, i]
        for j in range(n):
            acc += (Aq[k, i, j] * (Y[row_q, k, j] - q0[k, j]) + Av[k, i, j] * (Y[row_v, k, j] - v0[k, j])
                    + Minv[k, i, j] * (S[row_tau, k, j] - t0[k, j]))
        S[row_a, k, i] = acc


@njit(cache=True, inline="always")
def keep_state(lin, X, S, k):
    """Run k's state and last torque, the point of the next linearisation."""
    for i in range(X.shape[2]):
        lin.q0[k, i] = X[kern.X_Q, k, i]
        lin.v0[k, i] = X[kern.X_V, k, i]
        lin.tau0[k, i] = S[kern.S_TAU1, k, i]


class Dynamics:
    """The rigid-body model linearised at the kept state, per run, from Pinocchio.

    ``computeABADerivatives`` at ``(q0, v0, tau0)`` gives the acceleration
    ``a0``, its derivatives ``A_q``, ``A_v`` and ``M^-1`` (its derivative in
    the torque); ``linear`` is the :data:`Linearisation` the loop reads.
    """

    def __init__(self, model: pin.Model, X: np.ndarray, tau0: np.ndarray):
        K, n = X.shape[1], X.shape[2]
        self.model, self.data = model, model.createData()
        q0, v0 = X[kern.X_Q].copy(), X[kern.X_V].copy()
        tau0 = np.ascontiguousarray(tau0, dtype=float)
        d = self.data
        if K == 1:
            # The kernel reads Pinocchio's own (row-major) results in place: no copies.
            self.linear = Linearisation(Minv=d.Minv[None], Aq=d.ddq_dq[None], Av=d.ddq_dv[None], a0=d.ddq[None],
                                        q0=q0, v0=v0, tau0=tau0)
            self.args = (model, d, q0[0], v0[0], tau0[0])
            self.evaluate = self._evaluate_one
            return
        self.linear = lin = Linearisation(Minv=np.zeros((K, n, n)), Aq=np.zeros((K, n, n)), Av=np.zeros((K, n, n)),
                                          a0=np.zeros((K, n)), q0=q0, v0=v0, tau0=tau0)
        self.rows = [(lin.q0[k], lin.v0[k], lin.tau0[k], lin.a0[k], lin.Aq[k], lin.Av[k], lin.Minv[k])
                     for k in range(K)]

    def evaluate(self) -> None:
        """Pinocchio at the kept state of every run."""
        model, data, aba_derivatives = self.model, self.data, pin.computeABADerivatives
        for q, v, tau, a, Aq, Av, Minv in self.rows:
            Aq[:], Av[:], Minv[:] = aba_derivatives(model, data, q, v, tau)
            a[:] = data.ddq

    def _evaluate_one(self) -> None:
        pin.computeABADerivatives(*self.args)
