"""What the study runs: its budgets and grids (quick or full), the sensitivity variants, the robustness set-up."""

from __future__ import annotations

from dataclasses import dataclass

from pinvsc.sim.integrals import PAPER_CRITERIA as CRITERIA


@dataclass(frozen=True)
class StudyConfig:
    """Settings of a study run (stored in results.json).

    Attributes:
        quick: the quick mode (short searches: a smoke run of the whole pipeline).
        sample_period: controller period [s]; None: the paper arm's own
            digital controller (period, delay and plant step from its URDF).
        maxfev_2d, maxfev_3d, maxfev_4d: Nelder-Mead evaluations per 2-, 3- and 4-parameter search.
        method: optimisation method (the paper's simplex search by default).
        seed: seed of stochastic methods.
        criteria: the criteria of Tables 3-6.
        sensitivity_maxfev: Nelder-Mead evaluations of each search of the
            sensitivity table (beyond the paper), 0 to skip it.
        landscape_shape: (lambda, gamma) grid points of the maps of Tables 3-4.
        basin_points: gain sets of the coarse scan after each search
            (``optimize(basin_check=...)``).
        robustness_payloads, robustness_samples: the robustness section's
            payload levels (Delta m / m_3) and perturbed plants per level
            (+-20 % on link masses, friction and motor constants), 0 samples to skip it.
        pareto_shape: (energy budgets, scan points per gain, iterations per
            search) of the e_wmax-E front, budgets 0 to skip it.
        band_samples, band_rel: neighbouring gain sets of each sign or
            chattering run, each tuned gain times a factor in [1 - rel, 1 + rel]
            (:mod:`pinvsc.paper.bands`), 0 samples to skip the bands.
        urdf, urdf_sha256: the arm's description when it is not the bundled
            paper arm (an absolute path) and its content's SHA-256 (None: the bundled arm).
    """

    quick: bool = False
    sample_period: float | None = None
    maxfev_2d: int = 150
    maxfev_3d: int = 220
    maxfev_4d: int = 300
    method: str = "nelder-mead"
    seed: int = 0
    criteria: tuple = CRITERIA
    sensitivity_maxfev: int = 60
    landscape_shape: tuple = (14, 10)
    basin_points: int = 32
    robustness_payloads: tuple = (0.0, 0.25, 0.5, 0.75, 1.0)
    robustness_samples: int = 16
    pareto_shape: tuple = (6, 8, 40)
    band_samples: int = 15
    band_rel: float = 0.01
    urdf: str | None = None
    urdf_sha256: str | None = None

    @classmethod
    def make(cls, quick: bool, urdf=None) -> "StudyConfig":
        arm = {} if urdf is None else _urdf_fields(urdf)
        if quick:
            return cls(quick=True, maxfev_2d=6, maxfev_3d=6, maxfev_4d=8, sensitivity_maxfev=3,
                       landscape_shape=(5, 4), basin_points=2, robustness_payloads=(0.0, 1.0),
                       robustness_samples=2, pareto_shape=(2, 4, 4), band_samples=3, **arm)
        return cls(**arm)


def _urdf_fields(urdf) -> dict:
    """The absolute path and SHA-256 of a URDF the study runs on; an ArgumentError if it cannot be read."""
    import hashlib
    from pathlib import Path

    from pinvsc.errors import ParameterError

    path = Path(urdf).expanduser().resolve()
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ParameterError(f"urdf: cannot read {str(urdf)!r} ({exc.strerror or exc}); give a URDF file of the "
                            "paper arm (e.g. a copy of pinvsc/urdf/paper_arm.urdf with other drive values)") from exc
    return {"urdf": str(path), "urdf_sha256": hashlib.sha256(data).hexdigest()}


# Beyond the paper: how the tool-space optima move with the digital
# controller and the drives' electrical time constant. Each variant changes
# one thing of the paper arm: name -> (sample-period factor, delay [samples]
# or None to keep, inductance factor).
SENSITIVITY = {
    "T_s / 2": (0.5, None, 1.0),
    "T_s x 2": (2.0, None, 1.0),
    "delay +1 sample": (1.0, 1, 1.0),
    "tau_e / 2": (1.0, None, 0.5),
    "tau_e x 2": (1.0, None, 2.0),
}


# The robustness section's controllers: each at its tool-space ITAE optimum.
ROBUST_CONTROLLERS = (("PD", "PD-ITAE"), ("sign", "T3-ITAE"), ("sat", "T4-ITAE"), ("super-twisting", "STA-ITAE"))


MODEL_ERROR = {"link_mass": 0.2, "friction": 0.2, "motor": 0.2}  # +-20 %
