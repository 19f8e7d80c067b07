"""Controllers: each law in its own class and file (see :mod:`.base` for the interface).

All act on motor-shaft errors (eqs. 1-2 of the paper), ``e = theta_r -
theta`` and ``ed = thetad_r - thetad`` with ``theta = N q`` [motor rad], as
measured by the sensor, and output the armature voltage [V], clipped to the
drive's ``U_max``. Gains are scalars (the same in every loop), per-joint
vectors ``(n,)``, or a batch of K gain sets ``(K, n)`` (``(K, 1)`` for K
shared gain sets): a batched controller makes :func:`pinvsc.simulate` run K
arms in lock-step.
"""

from .base import Controller, as_gain, expand_gain
from .pd import PD
from .super_twisting import SuperTwisting
from .vsc import PAPER_DELTA, PAPER_GAMMA, PAPER_K_SIGMA, PAPER_LAMBDA, SWITCHES, VSC, paper_vsc



def from_description(d: dict):
    """The controller a :meth:`Controller.describe` dict (a TuningResult's ``controller``) describes."""
    import numpy as np

    from ..errors import ParameterError

    classes = {c.__name__: c for c in (VSC, PD, SuperTwisting)}
    if not isinstance(d, dict) or d.get("type") not in classes:
        kind = d.get("type") if isinstance(d, dict) else type(d).__name__
        raise ParameterError(f"controller description of type {kind!r}; known: {', '.join(classes)}")
    kwargs = {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v) for k, v in d.items() if k != "type"}
    try:
        return classes[d["type"]](**kwargs)
    except TypeError as exc:
        raise ParameterError(f"controller description {d!r} cannot be rebuilt: {exc}") from None


__all__ = ["Controller", "PD", "from_description", "PAPER_DELTA", "PAPER_GAMMA", "PAPER_K_SIGMA", "PAPER_LAMBDA", "SWITCHES",
           "SuperTwisting", "VSC", "as_gain", "expand_gain", "paper_vsc"]
