"""Robustness: how tuned controllers hold up when the plant, the sensor or the period changes.

:func:`robustness` draws ``n`` perturbed plants from a :class:`Perturbations`
(seeded; the same draws for every controller, common random numbers, so
the controllers are compared on the same arms) and simulates each
controller on each of them with its gains unchanged:

- **payload**: a point mass of ``payload_kg`` kilograms at ``payload_frame``
  (default: the tool frame), or ``payload x payload_mass``: a factor of a
  reference mass, by default the frame's own URDF link mass (the paper's load
  change is m_3 + Delta m at the wrist: ``payload_frame="wrist_mass"``, whose
  link mass is m_3). A factor of a link lighter than 1 g (a tool frame
  of 1e-9 kg) is refused: give the payload in kilograms;
- **link masses**: each driven joint's body (mass and rotational inertia)
  times ``U(1 - link_mass, 1 + link_mass)``;
- **friction**: viscous, Coulomb and static friction per joint times
  ``U(1 - friction, 1 + friction)``;
- **motor constants**: K_t, K_e and R per joint, each times
  ``U(1 - motor, 1 + motor)``;
- **sensor**: encoder counts per revolution drawn from ``counts_per_rev``,
  angle noise ``noise_std`` [motor rad];
- **controller period**: ``sample_period`` times a factor (plant step kept);
- **extra**: any user :class:`~pinvsc.analyses.perturbation.Perturbation`
  (a draw/apply pair, one class), drawn from a generator of its own so that
  the built-ins draw the same numbers with or without it.

A value given as a pair ``(lo, hi)`` is drawn uniformly in it; a single
value is fixed. Each (plant, controller) pair is one :func:`pinvsc.simulate`
call (arms with other inertias cannot share Pinocchio's model pool), run in
this process or through any ``concurrent.futures.Executor``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pinvsc.analyses.perturbation import (ARM_PARTS, PERTURBATIONS, AngleNoise, EncoderCounts, FrictionScale,
                                          LinkMass, MotorConstants, Payload, PeriodScale, Perturbation, Trial)
from pinvsc.sim.acceptance import DEMAND_MM
from pinvsc.sim.integrals import metric_key
from pinvsc import checks
from pinvsc.errors import ParameterError

MIN_REFERENCE_KG = 1e-3  # a payload factor needs a reference mass of at least 1 g


@dataclass(frozen=True)
class Perturbations:
    """What changes between the plant the gains were tuned on and the ones they meet (module docstring)."""

    payload: float | tuple = 0.0
    payload_mass: float | None = None
    payload_kg: float | tuple | None = None
    payload_frame: str | None = None
    link_mass: float = 0.0
    friction: float = 0.0
    motor: float = 0.0
    counts_per_rev: tuple = (None,)
    noise_std: float | tuple = 0.0
    sample_period: float | tuple = 1.0
    extra: tuple = ()

    def __post_init__(self):
        for name in ("link_mass", "friction", "motor"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and 0 <= v < 1):
                raise ParameterError(f"Perturbations {name}={v!r} must be a relative half-width in [0, 1)")
        for name, lo in (("payload", 0.0), ("noise_std", 0.0), ("sample_period", 1e-9)):
            _range(getattr(self, name), name, lo)
        if self.payload_mass is not None and not (np.isfinite(self.payload_mass) and self.payload_mass > 0):
            raise ParameterError(f"Perturbations payload_mass={self.payload_mass!r} must be a mass > 0 [kg]")
        if self.payload_kg is not None:
            _range(self.payload_kg, "payload_kg", 0.0)
            if self.payload != 0.0 or self.payload_mass is not None:
                raise ParameterError(f"Perturbations: give the payload in kilograms (payload_kg="
                                     f"{self.payload_kg!r}) or as a factor (payload, payload_mass), not both")
        if not isinstance(self.counts_per_rev, tuple) or not self.counts_per_rev:
            raise ParameterError("Perturbations counts_per_rev must be a non-empty tuple of counts (None: exact)")
        if not isinstance(self.extra, tuple) or not all(isinstance(e, Perturbation) for e in self.extra):
            raise ParameterError(f"Perturbations extra={self.extra!r} must be a tuple of Perturbation instances "
                                 f"(pinvsc.analyses.perturbation; registered types: "
                                 f"{', '.join(PERTURBATIONS.known_types())})")

    def parts(self, arm) -> list:
        """The built-in perturbations these fields make for ``arm``, in their drawing order."""
        in_kg = self.payload_kg is not None
        lo, hi = _range(self.payload_kg if in_kg else self.payload, "payload_kg" if in_kg else "payload", 0.0)
        return [Payload(lo, hi, _payload_mass(arm, self), in_kg), LinkMass(self.link_mass),
                FrictionScale(self.friction), MotorConstants(self.motor), EncoderCounts(self.counts_per_rev),
                AngleNoise(*_range(self.noise_std, "noise_std", 0.0)),
                PeriodScale(*_range(self.sample_period, "sample_period", 1e-9))]


def _range(value, name: str, lo: float) -> tuple[float, float]:
    pair = tuple(value) if isinstance(value, (tuple, list)) else (value, value)
    ok = len(pair) == 2 and all(isinstance(v, (int, float)) and np.isfinite(v) and v >= lo for v in pair)
    if not ok or pair[0] > pair[1]:
        raise ParameterError(f"Perturbations {name}={value!r}: give a value or a pair (lo, hi), lo <= hi, "
                             f"each finite and >= {lo:g}")
    return float(pair[0]), float(pair[1])


def _payload_mass(arm, p: Perturbations) -> float:
    """The mass the payload factor multiplies: ``payload_mass``, or the URDF mass of the link named by
    ``payload_frame`` (the paper's m_3); 1 when the payload is given in kilograms."""
    if p.payload_kg is not None:
        return 1.0
    if p.payload_mass is not None:
        return float(p.payload_mass)
    from pinvsc.model.urdf import read_xml

    name = p.payload_frame or arm.tool_frame
    for link in read_xml(arm.urdf_path, xacro=bool(getattr(arm, "xacro", False)) or None).findall("link"):
        mass = link.find("inertial/mass")
        if link.get("name") == name and mass is not None and float(mass.get("value", 0)) > 0:
            mass = float(mass.get("value"))
            if mass < MIN_REFERENCE_KG and p.payload != 0.0:
                hi = _range(p.payload, "payload", 0.0)[1]
                raise ParameterError(
                    f"Perturbations: payload={p.payload!r} is a factor of link {name!r}'s URDF mass, {mass:g} kg "
                    f"(< 1 g): at most {hi * mass:.3g} kg; give the payload in kilograms, payload_kg=(lo, hi) "
                    "(pinvsc robustness --payload-kg LO HI), or a reference mass payload_mass [kg]")
            return mass
    if p.payload == 0.0:
        return 0.0
    raise ParameterError(f"Perturbations: link {name!r} has no mass of its own in the URDF; give the payload in "
                         "kilograms, payload_kg (--payload-kg), or payload_mass [kg] (the payload is payload x "
                         "payload_mass)")


def draw(arm, p: Perturbations, n: int, seed: int) -> list[dict]:
    """``n`` perturbed plants, each a dict of what was drawn (the same for a given seed).

    The built-ins draw from ``default_rng(seed)``, one plant after the other;
    ``p.extra`` from ``default_rng((seed, 1))``, so that they leave those draws alone.
    """
    if not (isinstance(n, int) and n >= 1):
        raise ParameterError(f"n={n!r} must be a whole number of samples >= 1")
    rng, rng_extra = np.random.default_rng(seed), np.random.default_rng((int(seed), 1))
    parts = p.parts(arm)
    out = []
    for i in range(n):
        sample = {}
        for part in parts:
            sample.update(part.draw(rng, arm))
        sample["sensor_seed"] = int(seed) * 100003 + i
        for part in p.extra:
            sample.update(part.draw(rng_extra, arm))
        out.append(sample)
    return out


def plant(arm, sample: dict, payload_frame: str | None = None):
    """The perturbed arm of one drawn sample."""
    t = Trial(arm, payload_frame)
    for part in ARM_PARTS:
        part.apply(sample, t)
    return t.perturbed_arm()


def _run_one(arm, ref, controller, sample: dict, p: Perturbations, settings, sensor) -> dict:
    from pinvsc.control.sensors import Sensor
    from pinvsc.sim.loop import resolve_settings, simulate

    t = Trial(arm, p.payload_frame)
    for part in (*ARM_PARTS, EncoderCounts(), AngleNoise(), PeriodScale(), *p.extra):
        part.apply(sample, t)
    perturbed = t.perturbed_arm()
    st = resolve_settings(arm, settings)
    drawn = Sensor(seed=sample["sensor_seed"], **t.sensor)
    sensor = sensor if drawn.perfect else drawn  # a drawn encoder or noise replaces the nominal sensor
    period = st.sample_period * t.period_factor
    substeps = max(1, int(round(period / (st.sample_period / st.substeps))))  # the plant step kept
    res = simulate(perturbed, ref, controller, st.replace(sample_period=period, substeps=substeps, **t.settings),
                   sensor=sensor, record="metrics", check_limits=False,
                   model=arm)  # the feedforward (if any) is the nominal arm's: what model error costs
    m = res.metrics()
    return {k: m[k] for k in KEPT}


# Memory a drawn plant keeps (1.3 kB measured with tracemalloc over 20000 plants, all perturbations on)
# and a (plant, controller) run's row of metrics and job, in bytes: robustness's resource check.
PLANT_BYTES = 2048
RUN_BYTES = 1024
# The metrics kept per (plant, controller) run: the paper's tool-space figures, the tool orientation's
# (er_max_deg) and the ITAE in pose space (position and orientation, pinvsc.sim.integrals.metric_key).
KEPT = ("ew_max_mm", "ew_end_mm", "energy_J", "chattering_max_hz", "diverged", "ITAE", "effort_ratio_max", "current_ratio_max",
        "er_max_deg", metric_key("ITAE", "pose"))


@dataclass
class RobustnessResult:
    """Per controller, the metrics of every drawn plant, ``metrics[name][key] (n,)``.

    Attributes:
        samples: what was drawn for each plant (:func:`draw`).
        metrics: ``controller name -> metric -> (n,)`` (``KEPT``); a diverged
            run scores inf.
        controllers: each controller's :meth:`describe`.
        perturbations, seed, demand_mm, wall_time: what was asked and how long it took.
    """

    samples: list
    metrics: dict
    controllers: dict
    perturbations: dict
    seed: int
    demand_mm: float = DEMAND_MM
    wall_time: float = 0.0
    summary: dict = field(default_factory=dict)

    def __post_init__(self):
        self.summary = {name: self._summary(name) for name in self.metrics}

    def _summary(self, name: str) -> dict:
        m = self.metrics[name]
        ew = np.asarray(m["ew_max_mm"], dtype=float)
        worst = int(np.argmax(np.where(np.isfinite(ew), ew, np.inf)))
        q = lambda a: np.percentile(a, [5, 50, 95]).tolist() if np.all(np.isfinite(a)) else None  # noqa: E731
        return {"share_meeting_demand": float(np.mean(ew <= self.demand_mm)),
                "ew_max_mm_p5_p50_p95": q(ew), "energy_J_p5_p50_p95": q(np.asarray(m["energy_J"], float)),
                **({"er_max_deg_p5_p50_p95": q(np.asarray(m["er_max_deg"], float))} if "er_max_deg" in m else {}),
                "chattering_max_hz_p50": float(np.median(m["chattering_max_hz"])),
                "diverged": int(np.sum(m["diverged"])),
                "worst": {"ew_max_mm": float(ew[worst]), "sample": self.samples[worst], "index": worst}}

    def share_meeting(self, name: str, demand_mm: float | None = None) -> float:
        """The share of plants on which controller ``name`` keeps e_wmax within the demand."""
        ew = np.asarray(self.metrics[name]["ew_max_mm"], dtype=float)
        return float(np.mean(ew <= (self.demand_mm if demand_mm is None else demand_mm)))

    def to_json(self) -> dict:
        return {"samples": self.samples, "metrics": {c: {k: np.asarray(v).tolist() for k, v in m.items()}
                                                      for c, m in self.metrics.items()},
                "controllers": self.controllers, "perturbations": self.perturbations, "seed": self.seed,
                "demand_mm": self.demand_mm, "summary": self.summary, "wall_time_s": self.wall_time}

    def plot(self, fig=None):
        """Box plots of e_wmax and E per controller (the demand as a line)."""
        from pinvsc.viz.plotting import plot_robustness

        return plot_robustness(self, fig=fig)


def robustness(arm, ref, controllers: dict, perturbations: Perturbations | None = None, n: int = 50,
               seed: int = 0, executor=None, progress: bool | None = None, *, settings=None, sensor=None,
               **stale) -> RobustnessResult:
    """Seeded Monte Carlo of ``controllers`` (name -> controller, gains unchanged) over perturbed plants.

    Args:
        arm, ref: the nominal arm and the reference (the perturbed plants follow the same reference).
        controllers: ``{name: controller}``, each one gain set (K = 1).
        perturbations: what is drawn (:class:`Perturbations`; default: nothing, the nominal plant).
        n: plants drawn; seed: their seed (bit-for-bit reproducible).
        executor: a ``concurrent.futures.Executor`` for the (plant, controller) runs
            (default: this process, one after the other).
        progress: a progress bar (default: when stderr is a terminal).
        settings: the nominal :class:`~pinvsc.SimSettings` (None: the arm's own);
            a drawn sample period scales its ``sample_period``, the plant step kept.
        sensor: the nominal sensor (None: perfect); a plant that draws
            encoder counts or noise gets its own sensor instead.
    """
    import sys

    from pinvsc.control import Controller
    from pinvsc.sim.settings import refuse_keywords
    from pinvsc.tuning.objective import progress_bar

    refuse_keywords("robustness", stale, ("settings", "sensor"))
    p = Perturbations() if perturbations is None else perturbations
    if not isinstance(p, Perturbations):
        raise ParameterError(f"perturbations must be a pinvsc.Perturbations, got {type(p).__name__}")
    if not isinstance(controllers, dict) or not controllers or not all(
            isinstance(c, Controller) for c in controllers.values()):
        raise ParameterError("controllers must be a non-empty dict name -> pinvsc controller")
    seed = checks.whole("seed", seed, 0, 2**63 - 1, what="a whole number (a numpy seed)")
    n = checks.whole("n", n, 1, what="a whole number of plants")
    checks.memory(n * (PLANT_BYTES + RUN_BYTES * len(controllers)),
                  f"robustness with n={n} plants x {len(controllers)} controllers", "draw fewer plants (n)")
    t0 = time.perf_counter()
    samples = draw(arm, p, n, seed)
    jobs = [(name, i) for name in controllers for i in range(n)]
    bar = progress_bar(sys.stderr.isatty() if progress is None else progress, len(jobs), "robustness runs")
    args = lambda name, i: (arm, ref, controllers[name], samples[i], p, settings, sensor)  # noqa: E731
    if executor is None:
        rows = []
        for name, i in jobs:
            rows.append(_run_one(*args(name, i)))
            if bar is not None:
                bar.update(1)
    else:
        futures = [executor.submit(_run_one, *args(name, i)) for name, i in jobs]
        rows = [f.result() for f in futures]
    if bar is not None:
        bar.close()
    metrics = {name: {k: np.array([rows[j][k] for j, (nm, _) in enumerate(jobs) if nm == name]) for k in KEPT}
               for name in controllers}
    return RobustnessResult(samples, metrics, {k: c.describe() for k, c in controllers.items()},
                            _describe(p), int(seed), wall_time=time.perf_counter() - t0)


def _describe(p: Perturbations) -> dict:
    from dataclasses import fields

    out = {f.name: getattr(p, f.name) for f in fields(p) if f.name != "extra"}
    out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in out.items()}
    if p.extra:  # absent when empty: descriptions written before it stay the same
        out["extra"] = [e.describe() for e in p.extra]
    return out
