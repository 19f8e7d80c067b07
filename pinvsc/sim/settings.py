"""How a simulation is made: the digital controller and the plant step.

:class:`SimSettings` is what :func:`pinvsc.simulate` takes and what every
result stores. An arm carries its own (``Robot.sim_settings``): the paper
arm's controller period, computation delay and plant step are parameters of
the arm, kept in its URDF with its other parameters (docs/paper-arm.md).
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, replace

from pinvsc import checks
from pinvsc.errors import ChoiceError, ParameterError, ParameterWarning

INITIAL_STATES = ("equilibrium", "holding", "reference")
# The ranges SimSettings accepts, the single source of them (the URDF's
# <pinvsc:controller>, scenarios and the CLI are checked through SimSettings).
# The upper limits are typo guards, not physical or hardware limits.
SAMPLE_PERIOD_MAX = 1.0  # [s] T_s in (0, SAMPLE_PERIOD_MAX]
SUBSTEPS_MAX = 10_000  # plant steps per sample, in [1, SUBSTEPS_MAX]
DELAY_MAX = 10_000  # [samples] computation delay, in [0, DELAY_MAX]
MAX_THREADS = 4096  # threads, in [1, MAX_THREADS]
DYNAMICS_EVERY_MAX = 1_000_000  # plant steps between rigid-body evaluations, in [1, DYNAMICS_EVERY_MAX]
# ... and at most this many times the default rule's pick for the run's plant step and reference: the
# linearised model is measured up to there (the non-optimal sat run: 10x within 0.01 %, 100x 0.2 % on E,
# 1000x 21 % on e_wmax; benchmarks/bench_multirate_random.py, docs/simulation.md)
DYNAMICS_EVERY_FACTOR = 10
# fewer recorded instants than this on the horizon (an explicit record_period) and the criteria's
# quadrature is coarse: a warning (ITAE of the paper's run from 2 instants is 7.8 % off)
MIN_RECORDS = 100
# The pose error's length scale L [m/rad], e_p = sqrt(e_w^2 + (L e_r)^2): a tool turned by 1 degree
# counts as 1.75 mm off (docs/simulation.md, "The orientation error").
POSE_LENGTH = 0.1
# The feedforward's modes (pinvsc.sim.feedforward) and the chattering count's default band: a reversal of
# the feedback voltage counts when it swings from above +band U_max to below -band U_max or back (a
# Schmitt trigger; docs/simulation.md, "Chattering"); 0 counts every change of sign (the paper study's).
FEEDFORWARDS = ("none", "gravity", "model")
CHATTERING_BAND = 0.01

@dataclass(frozen=True)
class SimSettings:
    """How a simulation is made: the digital controller and the plant step.

    An arm carries its own (``Robot.sim_settings``, read from the URDF's
    ``<pinvsc:controller>`` element; docs/urdf-drive-format.md):
    :func:`simulate` starts from them and the caller overrides fields. Every
    :class:`SimResult` stores the settings it was made with.

    Attributes:
        sample_period: T_s, controller period, zero-order hold [s].
        substeps: plant steps per sample; step h = T_s / substeps [s].
        record_period: spacing of the recorded traces and of the criteria's
            quadrature [s], a multiple of T_s (None: the multiple nearest 1 ms).
        horizon: simulated time [s]; criteria integrate over [0, horizon]
            (None: the reference's duration).
        initial: ``"equilibrium"`` (arm at rest at the start point, holding
            itself against gravity with the error the controller needs),
            ``"holding"`` (zero error, holding current), ``"reference"``
            (zero error, zero current).
        threads: threads of ``pin.abaInParallel`` (None: 1 for K < 32, else
            all cores).
        divergence_margin: a run whose joint leaves its limits by more than
            this [rad or m], or whose state is not finite, is flagged diverged.
        delay: computation delay in whole samples [-]: the voltage computed
            from the measurement at sample k is applied from sample k + delay
            until k + delay + 1 (0: applied at once).
        dynamics_every: plant steps between two evaluations of the rigid-body
            dynamics (multirate integration, :mod:`pinvsc.sim.multirate`); 1 is
            the reference method (ABA at both stages of every plant step);
            None: the default rule, ``pinvsc.sim.multirate.default_every``
            (at least every 2 ms of simulated time and before the
            reference's fastest joint moves 5 mrad, at most 100 steps).
        pose_length: L [m/rad], the length scale of the pose error
            ``e_p = sqrt(e_w^2 + (L e_r)^2)`` that the ``NAME_pose`` criteria
            and ``space="pose"`` score (a scoring setting: the simulation
            itself does not read it). Default :data:`POSE_LENGTH`, 0.1 m/rad:
            1 degree of tool rotation counts as 1.75 mm.
        feedforward: ``"none"`` (the law alone, as the paper has it), ``"gravity"``
            (plus the voltage holding the reference posture against gravity) or
            ``"model"`` (plus the nominal model's whole inverse along the
            reference: RNEA with N^2 J_m and friction through each drive's
            R, L and K_e; :mod:`pinvsc.sim.feedforward`), added to the law's
            output before the ±U_max clip.
        chattering_band: the chattering count's hysteresis, a share of each
            drive's U_max [-]: a reversal counts when the feedback voltage
            (the applied voltage less the feedforward) swings from above
            ``+band U_max`` to below ``-band U_max`` or back (a Schmitt
            trigger); 0 counts every change of sign. Default
            :data:`CHATTERING_BAND`, 1 %.
    """

    sample_period: float = 1e-4
    substeps: int = 1
    record_period: float | None = None
    horizon: float | None = None
    initial: str = "equilibrium"
    threads: int | None = None
    divergence_margin: float = 0.1
    delay: int = 0
    dynamics_every: int | None = None
    pose_length: float = POSE_LENGTH
    feedforward: str = "none"
    chattering_band: float = CHATTERING_BAND

    def __post_init__(self) -> None:
        # field by field; what depends on the reference (horizon vs T_s, memory) is checked by simulate
        checks.real("sample_period", self.sample_period, 0.0, SAMPLE_PERIOD_MAX, lo_open=True, unit="s")
        checks.whole("substeps", self.substeps, 1, SUBSTEPS_MAX)
        checks.whole("delay", self.delay, 0, DELAY_MAX, what="a whole number of samples")
        checks.real("record_period", self.record_period, 0.0, lo_open=True, allow_none=True, unit="s")
        checks.real("horizon", self.horizon, 0.0, lo_open=True, allow_none=True, unit="s")
        if not isinstance(self.initial, str) or self.initial not in INITIAL_STATES:
            raise ChoiceError("initial", self.initial, INITIAL_STATES)
        checks.whole("threads", self.threads, 1, MAX_THREADS, allow_none=True)
        checks.whole("dynamics_every", self.dynamics_every, 1, DYNAMICS_EVERY_MAX, allow_none=True)
        checks.real("divergence_margin", self.divergence_margin, 0.0, lo_open=True, unit="rad or m")
        checks.real("pose_length", self.pose_length, 0.0, lo_open=True, unit="m/rad")
        if not isinstance(self.feedforward, str) or self.feedforward not in FEEDFORWARDS:
            raise ChoiceError("feedforward", self.feedforward, FEEDFORWARDS)
        checks.real("chattering_band", self.chattering_band, 0.0, 0.5, unit="share of U_max")

    @property
    def plant_step(self) -> float:
        """h = T_s / substeps [s]."""
        return self.sample_period / self.substeps

    def replace(self, **changes) -> "SimSettings":
        """These settings with the given fields changed (checked like any SimSettings), e.g.
        ``simulate(arm, ref, ctl, arm.sim_settings.replace(horizon=2.0))``."""
        unknown = sorted(set(changes) - set(SETTINGS_FIELDS))
        if unknown:
            raise ParameterError(f"SimSettings has no field(s) {', '.join(map(repr, unknown))}; "
                                 f"fields: {', '.join(SETTINGS_FIELDS)}")
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)


SETTINGS_FIELDS = tuple(SimSettings.__dataclass_fields__)


def check_dynamics_every(every: int, default: int, plant_step: float) -> None:
    """Refuse a ``dynamics_every`` beyond :data:`DYNAMICS_EVERY_FACTOR` times the default rule's pick
    ``default`` for this plant step and reference (:func:`pinvsc.sim.multirate.default_every`)."""
    limit = DYNAMICS_EVERY_FACTOR * default
    if every > limit:
        raise ParameterError(
            f"dynamics_every={every} is {every / default:.3g} times the default rule's {default} for this run "
            f"(plant step {plant_step * 1e3:g} ms: the rigid-body model every 2 ms and every 5 mrad of the "
            f"fastest joint): the linearised model is checked up to {DYNAMICS_EVERY_FACTOR} times it "
            f"(docs/simulation.md); give at most {limit}, or leave it unset for the default")


def warn_few_records(record_period: float, records: int, horizon: float) -> None:
    """A :class:`ParameterWarning` when ``record_period`` leaves fewer than :data:`MIN_RECORDS` recorded
    instants on the horizon: the criteria (IAE ... ITSE) are a quadrature over them."""
    if records < MIN_RECORDS:
        warnings.warn(f"record_period={record_period:g} s leaves {records} recorded instants on the {horizon:g} s "
                      f"horizon, fewer than {MIN_RECORDS}: the criteria (IAE, ITAE ...) integrate over them and "
                      f"are coarse; give record_period <= {horizon / MIN_RECORDS:.3g} s, or None (1 ms)",
                      ParameterWarning, stacklevel=4)


def refuse_keywords(where: str, given, valid) -> None:
    """A :class:`ParameterError` for keywords of ``given`` that ``where`` does not take.

    A field of :class:`SimSettings` (the per-field keywords before
    ``settings=``) gets a message showing how to give it now.
    """
    unknown = sorted(set(given) - set(valid))
    if not unknown:
        return
    stale = [k for k in unknown if k in SETTINGS_FIELDS]
    if stale:
        example = ", ".join(f"{k}=..." for k in stale)
        raise ParameterError(f"{where} takes no keyword {', '.join(map(repr, stale))}: simulation settings travel "
                             f"as settings=, e.g. settings=arm.sim_settings.replace({example})")
    raise ParameterError(f"{where}: unknown keyword argument(s) {', '.join(map(repr, unknown))}; "
                         f"valid keywords: {', '.join(valid)}")


