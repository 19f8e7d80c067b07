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


def joint_torques(arm, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, mode: str) -> np.ndarray:
    """The joint torques ``(T, n)`` the feedforward supplies along ``q, qd, qdd`` ``(T, n)``."""
    if mode == "gravity":
        return arm.gravity(q)
    return arm.rnea(q, qd, qdd) + arm.friction(qd)


def voltage_table(arm, samples: dict, period: float, mode: str) -> np.ndarray:
    """The feedforward voltage ``(T, n)`` [V] at the T sample instants of ``samples`` (a reference's
    :meth:`~pinvsc.paths.reference.Reference.sample`: ``q``, ``qd``, ``qdd``), indexed by the sample
    it is applied at; ``(1, n)`` zeros for ``"none"``."""
    n = samples["q"].shape[1]
    if mode == "none":
        return np.zeros((1, n))
    q, qd, qdd = samples["q"], samples["qd"], samples["qdd"]
    tau = joint_torques(arm, q, qd, qdd, mode)
    if mode == "gravity":
        D = arm.drive_arrays
        return np.ascontiguousarray(D.resistance * tau / (D.gear_ratio * D.torque_constant))
    return np.ascontiguousarray(armature_voltage(arm.drive_arrays, tau, qd, period))


def resting_voltage(arm, q0: np.ndarray, mode: str) -> np.ndarray:
    """The feedforward ``(n,)`` [V] of the arm at rest at ``q0``: what it gives before the path starts
    (the equilibrium initial state holds the arm with it)."""
    if mode == "none":
        return np.zeros(len(q0))
    D = arm.drive_arrays
    return D.resistance * arm.gravity(np.asarray(q0, dtype=float)) / (D.gear_ratio * D.torque_constant)
