"""Controllers: variable-structure (sliding-mode) control and a PD baseline.

Both act on motor-shaft errors (eqs. 1-2 of the paper), ``e = theta_r -
theta`` and ``ed = thetad_r - thetad`` with ``theta = N q`` [motor rad], and
output the armature voltage [V], clipped to the drive's ``U_max``.

Gains are scalars (the same in every loop), per-joint vectors ``(n,)``, or a
batch of K gain sets ``(K, n)`` (``(K, 1)`` for K shared gain sets): a batched
controller makes :func:`pinvsc.simulate` run K arms in lock-step.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ._kernels import MODE_PD, MODE_SAT, MODE_SIGN
from .errors import ChoiceError, ParameterError

SWITCHES = ("sign", "sat")

# The paper's non-optimal gains, used in every loop (NOTES.md).
PAPER_K_SIGMA = 0.01
PAPER_LAMBDA = 13.74
PAPER_GAMMA = 3.837
PAPER_DELTA = 0.05


def _gain(name: str, value, allow_zero: bool = True) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"gain {name}={value!r} is not a number or array of numbers") from None
    if arr.ndim > 2:
        raise ParameterError(f"gain {name} has shape {arr.shape}; use a scalar, (n,) or (K, n)")
    bad = ~np.isfinite(arr) | ((arr < 0) if allow_zero else (arr <= 0))
    if bad.any():
        need = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"gain {name}={value!r} must be finite and {need}")
    return arr


def _expand(name: str, arr: np.ndarray, n: int) -> np.ndarray:
    """Broadcast a scalar, (n,), (K, 1) or (K, n) gain to (K, n)."""
    if arr.ndim == 0:
        return np.full((1, n), float(arr))
    if arr.ndim == 1:
        if arr.shape[0] != n:
            raise ParameterError(
                f"gain {name} has {arr.shape[0]} entries but the arm has {n} joints; "
                "give one per joint, a scalar, or a (K, n) batch"
            )
        return arr[None, :].copy()
    if arr.shape[1] not in (1, n):
        raise ParameterError(f"gain {name} has shape {arr.shape}; expected (K, 1) or (K, {n})")
    return np.ascontiguousarray(np.broadcast_to(arr, (arr.shape[0], n)))


class Controller(ABC):
    """A sampled controller of K arms: ``(e, ed) -> U`` in every loop."""

    mode: int

    @abstractmethod
    def kernel_gains(self, n: int) -> tuple[np.ndarray, ...]:
        """Four ``(K, n)`` parameter arrays for :func:`pinvsc._kernels.control`."""

    def batch_size(self, n: int) -> int:
        return max(g.shape[0] for g in self.kernel_gains(n))

    @abstractmethod
    def select(self, k: int, n: int) -> "Controller":
        """The controller of run k of a batch (K = 1) for an n-joint arm."""

    @abstractmethod
    def describe(self) -> dict:
        """The controller's type and gains, JSON-ready."""


@dataclass(frozen=True)
class VSC(Controller):
    """Variable-structure controller (eqs. 3, 5, 6).

    .. math::
        \\sigma = K_\\sigma (\\lambda e + \\dot e), \\qquad
        U = \\gamma\\,\\mathrm{sgn}(\\sigma) + K_\\sigma \\lambda \\dot e
        \\quad\\text{or}\\quad
        U = \\gamma\\,\\mathrm{sat}(\\sigma/\\delta) + K_\\sigma \\lambda \\dot e

    Args:
        lam: lambda, slope of the sliding line [1/s].
        gamma: switching amplitude [V].
        k_sigma: K_sigma, scale of sigma (units as in the paper, errors in motor rad).
        delta: boundary layer of ``sat`` (ignored by ``sign``), > 0.
        switch: ``"sign"`` or ``"sat"``.
    """

    lam: object = PAPER_LAMBDA
    gamma: object = PAPER_GAMMA
    k_sigma: object = PAPER_K_SIGMA
    delta: object = PAPER_DELTA
    switch: str = "sat"

    def __post_init__(self) -> None:
        if self.switch not in SWITCHES:
            raise ChoiceError("switch", self.switch, SWITCHES)
        for name in ("lam", "gamma", "k_sigma"):
            object.__setattr__(self, name, _gain(name, getattr(self, name)))
        object.__setattr__(self, "delta", _gain("delta", self.delta, allow_zero=False))

    @property
    def mode(self) -> int:  # type: ignore[override]
        return MODE_SIGN if self.switch == "sign" else MODE_SAT

    def kernel_gains(self, n: int):
        g = [_expand(nm, getattr(self, nm), n) for nm in ("lam", "gamma", "k_sigma", "delta")]
        K = max(a.shape[0] for a in g)
        for nm, a in zip(("lam", "gamma", "k_sigma", "delta"), g):
            if a.shape[0] not in (1, K):
                raise ParameterError(f"gain {nm} has a batch of {a.shape[0]}, others have {K}")
        return tuple(np.ascontiguousarray(np.broadcast_to(a, (K, n))) for a in g)

    def select(self, k: int, n: int) -> "VSC":
        lam, gamma, ks, dl = self.kernel_gains(n)
        return VSC(lam[k], gamma[k], ks[k], dl[k], self.switch)

    def describe(self) -> dict:
        return {
            "type": "VSC",
            "switch": self.switch,
            "lam": np.asarray(self.lam).tolist(),
            "gamma": np.asarray(self.gamma).tolist(),
            "k_sigma": np.asarray(self.k_sigma).tolist(),
            "delta": np.asarray(self.delta).tolist(),
        }


@dataclass(frozen=True)
class PD(Controller):
    """PD baseline on motor-shaft errors: ``U = K_p e + K_d ed`` [V].

    Args:
        kp: K_p [V / rad].
        kd: K_d [V s / rad].
    """

    kp: object = 10.5
    kd: object = 0.9

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _gain("kp", self.kp))
        object.__setattr__(self, "kd", _gain("kd", self.kd))

    mode = MODE_PD

    def kernel_gains(self, n: int):
        kp, kd = _expand("kp", self.kp, n), _expand("kd", self.kd, n)
        K = max(kp.shape[0], kd.shape[0])
        z = np.zeros((K, n))
        return (np.ascontiguousarray(np.broadcast_to(kp, (K, n))),
                np.ascontiguousarray(np.broadcast_to(kd, (K, n))), z, z + 1.0)

    def select(self, k: int, n: int) -> "PD":
        kp, kd, _, _ = self.kernel_gains(n)
        return PD(kp[k], kd[k])

    def describe(self) -> dict:
        return {"type": "PD", "kp": np.asarray(self.kp).tolist(), "kd": np.asarray(self.kd).tolist()}


def paper_vsc(switch: str = "sat") -> VSC:
    """The paper's non-optimal gains in all loops (K_sigma 0.01, lambda 13.74, gamma 3.837, delta 0.05)."""
    return VSC(PAPER_LAMBDA, PAPER_GAMMA, PAPER_K_SIGMA, PAPER_DELTA, switch)
