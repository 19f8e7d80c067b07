"""The model's feedforward: the armature voltages the nominal arm needs along its reference.

A law of :mod:`pinvsc.control` maps the measured error to a voltage; it
knows nothing of the arm. The arm's Pinocchio model does: along the
reference (q_r, qd_r, qdd_r) the joints need the torque

.. math:: \\tau_r = M(q_r)\\,\\ddot q_r + h(q_r, \\dot q_r) + b(\\dot q_r)

(RNEA with the rotor inertia N^2 J_m as armature, plus the friction model),
and each drive turns it into a current and a voltage through its own
inverse (:func:`pinvsc.model.drives.armature_voltage`). That voltage, on
the controller's sample grid, is the **feedforward table** the loop adds to
the law's output before the ±U_max clip; the law is left to correct what
the model gets wrong. Modes (``SimSettings.feedforward``):

``"none"``     no table (the paper's laws as the paper has them);
``"gravity"``  the voltage that holds the arm against gravity at q_r (static: R g(q_r) / (N K_t));
``"model"``    the whole inverse model above.

The table is built from a **nominal** arm: :func:`pinvsc.simulate`'s
``model=`` (default the simulated arm itself), so that a perturbed plant
(``pinvsc.robustness``) meets the feedforward of the arm the gains were
tuned on, which is what model error costs. docs/simulation.md, "Feedforward".
"""

from __future__ import annotations

import numpy as np

from pinvsc.model.drives import armature_voltage
from pinvsc.sim.settings import FEEDFORWARDS  # noqa: F401 (the modes, re-exported)


def holding_voltage(drives, torque: np.ndarray) -> np.ndarray:
    """The static armature voltage ``R tau / (N K_t)`` [V] that makes joint torque ``tau`` at rest."""
    return drives.resistance * torque / (drives.gear_ratio * drives.torque_constant)


def voltage_table(arm, samples: dict, period: float, mode: str) -> np.ndarray:
    """The feedforward voltage ``(T, n)`` [V] at the T sample instants of ``samples`` (a reference's
    :meth:`~pinvsc.paths.reference.Reference.sample`: ``q``, ``qd``, ``qdd``), indexed by the sample
    it is applied at; ``(1, n)`` zeros for ``"none"``."""
    q = samples["q"]
    if mode == "none":
        return np.zeros((1, q.shape[1]))
    if mode == "gravity":
        return np.ascontiguousarray(holding_voltage(arm.drive_arrays, arm.gravity(q)))
    qd = samples["qd"]
    tau = arm.rnea(q, qd, samples["qdd"]) + arm.friction(qd)  # rigid body, N^2 J_m and friction
    return np.ascontiguousarray(armature_voltage(arm.drive_arrays, tau, qd, period))


def resting_voltage(arm, q0: np.ndarray, mode: str) -> np.ndarray:
    """The feedforward ``(n,)`` [V] of the arm at rest at ``q0``: what it gives before the path starts
    (the equilibrium initial state holds the arm with it)."""
    if mode == "none":
        return np.zeros(len(q0))
    return holding_voltage(arm.drive_arrays, arm.gravity(np.asarray(q0, dtype=float)))
