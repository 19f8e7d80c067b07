"""Where the optimum sits: a metric over a grid of two gains, in batched runs.

:func:`landscape` evaluates every metric of :meth:`SimResult.metrics_arrays`
on a grid of two VSC gains (the others fixed), one :func:`simulate` call per
chunk of the grid; chunks go through any ``concurrent.futures.Executor``.
:meth:`Landscape.plot` draws the heat map an engineer reads to see what
bounds the gains: the criterion in log colour, the contour of e_wmax at the
tracking demand (:data:`pinvsc.sim.acceptance.DEMAND_MM`), the onset of chattering
(:data:`pinvsc.sim.acceptance.CHATTERING_HZ`), and marked points (the start gains, our optimum,
the paper's).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pinvsc import checks
from pinvsc.control import SWITCHES, VSC, Controller
from pinvsc.control.base import voltage_share
from pinvsc.errors import ChoiceError, ParameterError
from pinvsc.paths.reference import Reference
from pinvsc.model.robot import Robot
from pinvsc.sim.integrals import (ROTATION_KEY, SPACES, criteria, install_criteria, metric_key, portable_criteria,
                                  space_cost)
from pinvsc.sim.loop import simulate
from pinvsc.sim.settings import refuse_keywords

# The grid the first measurement used: lambda 5-200 [1/s], gamma 1-12 [V], log-spaced.
DEFAULT_GRID = {"lam": np.geomspace(5.0, 200.0, 14), "gamma": np.geomspace(1.0, 12.0, 10)}
# Points of a default grid spanning search bounds (a scenario's [optimize] bounds).
DEFAULT_POINTS = {"lam": 14, "gamma": 10}
# Metrics kept per grid point (scalars per run); besides them, every registered criterion in every
# space (metric_key: ``ITAE``, ``ITAE_joint`` summed over the loops, ``ITAE_pose``) and of e_r (``ITAE_rot``).
KEPT = ("IAE", "ISE", "ITAE", "ITSE", "ew_max_mm", "ew_rms_mm", "energy_J", "peak_voltage_V",
        "chattering_hz", "chattering_max_hz", "diverged", "er_max_deg", "er_rms_deg")


@dataclass
class Landscape:
    """Metrics of a controller over a grid of two of its parameters (shared by every loop).

    Attributes:
        x_name, y_name: the two parameters (for the VSC ``lam``, ``gamma``, ``k_sigma``, ``delta``).
        x, y: grid values, ``(nx,)`` and ``(ny,)``.
        metrics: ``name -> (nx, ny)`` array (criteria, ``ew_max_mm``,
            ``er_max_deg``, ``energy_J``, ``chattering_max_hz`` ...; diverged
            runs inf). Every registered criterion is there in every space
            under :func:`pinvsc.sim.integrals.metric_key` (``ITAE`` of e_w,
            ``ITAE_pose`` of the pose error, ``ITAE_joint`` summed over the
            loops: what ``optimize(space=...)`` with shared gains minimises)
            and of the orientation error (``ITAE_rot``); :meth:`argmin`,
            :meth:`min_on_edge` and :meth:`plot` take such a key.
        switch: the VSC's ``"sign"`` or ``"sat"`` (None for other controllers).
        fixed: the other parameters' values.
        settings: the simulation settings of the runs.
        wall_time: seconds for the whole grid.
    """

    x_name: str
    y_name: str
    x: np.ndarray
    y: np.ndarray
    metrics: dict
    switch: str
    fixed: dict
    settings: dict
    wall_time: float
    marks: dict = field(default_factory=dict)

    def metric(self, metric: str) -> np.ndarray:
        """The map of ``metric``, ``(x.size, y.size)``; a :class:`ChoiceError` listing the kept ones
        for another name (the map is computed: a typo must not cost it a traceback)."""
        if not isinstance(metric, str) or metric not in self.metrics:
            raise ChoiceError("metric", metric, sorted(self.metrics))
        return self.metrics[metric]

    def argmin(self, metric: str = "ITAE") -> tuple[float, float]:
        """Grid point ``(x, y)`` of the smallest value of ``metric``."""
        values = self.metric(metric)
        i, j = np.unravel_index(np.argmin(values), values.shape)
        return float(self.x[i]), float(self.y[j])

    def min_on_edge(self, metric: str = "ITAE") -> bool:
        """Whether the grid's smallest ``metric`` lies on the grid's edge."""
        values = self.metric(metric)
        i, j = np.unravel_index(np.argmin(values), values.shape)
        return i in (0, len(self.x) - 1) or j in (0, len(self.y) - 1)

    def to_json(self) -> dict:
        return {"x_name": self.x_name, "y_name": self.y_name, "x": self.x.tolist(), "y": self.y.tolist(),
                "metrics": {k: np.asarray(v).tolist() for k, v in self.metrics.items()},
                "switch": self.switch, "fixed": self.fixed, "settings": self.settings,
                "wall_time_s": self.wall_time, "marks": self.marks}

    @classmethod
    def from_json(cls, d: dict) -> "Landscape":
        return cls(d["x_name"], d["y_name"], np.asarray(d["x"]), np.asarray(d["y"]),
                   {k: np.asarray(v, dtype=float) for k, v in d["metrics"].items()}, d["switch"],
                   d["fixed"], d["settings"], d["wall_time_s"], d.get("marks", {}))

    def plot(self, metric: str = "ITAE", marks: dict | None = None, ax=None, title: str | None = None):
        """Heat map of ``metric`` (log colour) with the e_wmax contour at the demand, the
        chattering onset and ``marks`` (``label -> (x, y)``; default: the stored ones)."""
        from pinvsc.viz.plotting import plot_landscape

        self.metric(metric)
        return plot_landscape(self, metric, self.marks if marks is None else marks, ax=ax, title=title)


def default_grid(name: str, bounds: dict | None = None, where: str = "bounds") -> np.ndarray:
    """The grid of gain ``name`` when none is given: log-spaced over ``bounds[name]`` (``(lo, hi)``,
    e.g. a scenario's ``[optimize] bounds``; ``DEFAULT_POINTS`` points), else ``DEFAULT_GRID``'s.

    ``where`` names the bounds in errors (a log grid needs 0 < lo < hi).
    """
    if bounds and name in bounds:
        pair = bounds[name]
        ok = (isinstance(pair, (tuple, list)) and len(pair) == 2
              and all(isinstance(v, (int, float)) and np.isfinite(v) for v in pair) and 0 < pair[0] < pair[1])
        if not ok:
            raise ParameterError(f"{where}.{name} = {pair!r}: a log grid over the bounds needs 0 < lo < hi; "
                                 f"give the grid values of {name!r} instead (pinvsc landscape --{name} lo:hi:n)")
        return np.geomspace(float(pair[0]), float(pair[1]), DEFAULT_POINTS.get(name, 10))
    if name not in DEFAULT_GRID:
        raise ParameterError(f"give the grid values of {name!r} (defaults exist for lam and gamma and for the "
                             "parameters a controller class bounds)")
    return DEFAULT_GRID[name].copy()


def class_grid(name: str, cls) -> np.ndarray:
    """A default grid from the controller class's own ``bounds[name]`` (log-spaced; a lower bound of 0 is
    taken as a thousandth of the upper), where neither given bounds nor :data:`DEFAULT_GRID` have one."""
    lo, hi = (float(v) for v in cls.bounds[name])
    return np.geomspace(lo if lo > 0 else hi * 1e-3, hi, DEFAULT_POINTS.get(name, 10))


def _grid_values(name: str, values, params, bounds: dict | None = None, cls=None) -> np.ndarray:
    if not isinstance(name, str) or name not in params:
        raise ChoiceError("landscape gain", name, params)
    if values is None:
        if not (bounds and name in bounds) and name not in DEFAULT_GRID and cls is not None and name in cls.bounds:
            return class_grid(name, cls)
        return default_grid(name, bounds)
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"grid values of {name!r} must be numbers, got {values!r}",
                             name=name, value=values) from exc
    if arr.ndim != 1 or arr.size < 2 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ParameterError(f"grid values of {name!r} must be a 1-D array of at least 2 finite values > 0",
                             name=name, value=values)
    return arr


def _chunk_metrics(arm, ref, base: Controller, gains: dict, settings, sensor, kept=KEPT, carried=(), scores=()):
    """Metrics ``kept`` and the costs ``scores`` (``(criterion, space)`` pairs, :func:`space_cost`) of one
    chunk of the grid: one batched :func:`simulate` call (in a worker, the parent's registered criteria
    ``carried`` installed first, as :func:`pinvsc.optimize_many` does)."""
    install_criteria(carried)
    # one value a run (K,) for every loop, or (K, n) for a voltage gain given its drives' shares
    ctl = base.replace(**{k: np.asarray(v, dtype=float) if np.ndim(v) == 2 else np.asarray(v, dtype=float)[:, None]
                          for k, v in gains.items()})
    res = simulate(arm, ref, ctl, settings, sensor=sensor, record="metrics")
    m = res.metrics_arrays()
    out = {k: np.asarray(m[k], dtype=float) for k in kept}
    out.update({metric_key(c, space): space_cost(m, c, space) for c, space in scores})
    return out, res.settings


def _grid_metrics(arm, ref, controller, gains: dict, size: int, executor, settings, sensor):
    """Every kept metric (the paper's, the registered criteria in every space) over the flattened grid
    ``gains``, in chunks of ``size`` runs (through ``executor``, the criteria carried to its workers)."""
    n_runs = len(next(iter(gains.values())))
    parts = [slice(a, min(a + size, n_runs)) for a in range(0, n_runs, size)]
    kept = KEPT + tuple(c + ROTATION_KEY for c in criteria())
    scores = tuple((c, space) for c in criteria() for space in SPACES)  # the criteria registered here too
    carried = portable_criteria() if executor is not None else ()
    jobs = [(arm, ref, controller, {k: v[sl] for k, v in gains.items()}, settings, sensor, kept, carried, scores)
            for sl in parts]
    if executor is None:
        outs = [_chunk_metrics(*job) for job in jobs]
    else:
        futures = [executor.submit(_chunk_metrics, *job) for job in jobs]
        outs = [f.result() for f in futures]
    return {k: np.concatenate([o[0][k] for o in outs]) for k in outs[0][0]}, outs[0][1]


def landscape(
    arm: Robot,
    ref: Reference,
    x: str | None = None,
    y: str | None = None,
    x_values=None,
    y_values=None,
    switch: str = "sat",
    controller: Controller | None = None,
    fixed: dict | None = None,
    chunk: int | None = None,
    executor=None,
    bounds: dict | None = None,
    *, settings=None, sensor=None, **stale,
) -> Landscape:
    """Every metric of a controller (default a VSC) over the grid ``x_values`` x ``y_values`` of two gains.

    Args:
        arm, ref: the robot and the reference.
        x, y: the gains on the axes (for the VSC ``lam``, ``gamma``, ``k_sigma``, ``delta``);
            one value shared by every loop; default the first two the controller
            tunes by default (:meth:`~pinvsc.control.base.Controller.tuned_by_default`:
            the VSC's ``lam``, ``gamma``). A voltage gain (the class's ``voltages``) is
            the value on the strongest drive, each loop getting its share, as
            :func:`pinvsc.optimize` applies it.
        x_values, y_values: grid values (default: log-spaced over ``bounds``
            of that gain; else for lam 14 from 5 to 200 1/s, for gamma 10
            from 1 to 12 V, the paper arm's box; else over the controller
            class's ``bounds``).
        switch: ``"sign"`` or ``"sat"`` (the default VSC's).
        controller: any controller (K = 1) whose parameters ``x``, ``y`` span
            the grid; default the VSC with ``switch`` and the paper's gains.
        fixed: values of the other gains (default: the controller's).
        chunk: runs per :func:`simulate` call (default: the whole grid in one call).
        executor: a ``concurrent.futures.Executor`` for the chunks (default:
            this process, one chunk after the other).
        bounds: ``{gain: (lo, hi)}`` (e.g. a scenario's ``[optimize] bounds``)
            the default grids span (:func:`default_grid`).
        settings, sensor: of every run (:func:`simulate`'s; None: the arm's
            own :class:`~pinvsc.SimSettings`, the perfect sensor), e.g.
            ``settings=arm.sim_settings.replace(sample_period=5e-4)``.

    Returns:
        :class:`Landscape` with ``(nx, ny)`` arrays of every metric.
    """
    refuse_keywords("landscape", stale, ("settings", "sensor"))
    if not isinstance(arm, Robot) or not isinstance(ref, Reference):
        raise ParameterError(f"arm and ref must be a pinvsc.Robot and a pinvsc.Reference, got "
                             f"{type(arm).__name__} and {type(ref).__name__}")
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise ParameterError(f"executor={executor!r} must be a concurrent.futures.Executor or None")
    if controller is None:
        if not isinstance(switch, str) or switch not in SWITCHES:
            raise ChoiceError("switch", switch, SWITCHES)
        controller = VSC(switch=switch)
    elif not isinstance(controller, Controller):
        raise ParameterError(f"controller must be a pinvsc controller, got {type(controller).__name__}")
    params = controller.params
    axes = (controller.tuned_by_default() + tuple(params))
    x = x if x is not None else axes[0]
    y = y if y is not None else next(p for p in axes if p != x)
    if x == y:
        raise ParameterError(f"the two landscape gains must differ, got x = y = {x!r}")
    if bounds is not None and not isinstance(bounds, dict):
        raise ParameterError(f"bounds={bounds!r} must be a dict {{gain: (lo, hi)}} or None")
    xv, yv = (_grid_values(x, x_values, params, bounds, type(controller)),
              _grid_values(y, y_values, params, bounds, type(controller)))
    if fixed is not None and not isinstance(fixed, dict):
        raise ParameterError(f"fixed={fixed!r} must be a dict {{gain: value}} or None")
    fixed = dict(fixed or {})
    for k in fixed:
        if k not in params or k in (x, y):
            raise ChoiceError("fixed gain", k, [g for g in params if g not in (x, y)])
    controller = controller.replace(**fixed) if fixed else controller
    G = controller.gains(arm.nv)
    if G.shape[1] != 1:
        raise ParameterError("the landscape's controller must be one gain set, not a batch")
    base = {nm: float(G[i, 0, 0]) if np.all(G[i] == G[i, 0, 0]) else G[i, 0].tolist()
            for i, nm in enumerate(params) if nm not in (x, y)}
    X, Y = np.meshgrid(xv, yv, indexing="ij")
    size = X.size if chunk is None else checks.whole("chunk", chunk, 1)
    t0 = time.perf_counter()
    share = voltage_share(arm.drive_arrays.voltage_limit)
    gains = {k: v.ravel()[:, None] * share if k in type(controller).voltages else v.ravel()
             for k, v in ((x, X), (y, Y))}
    metrics, run_settings = _grid_metrics(arm, ref, controller, gains, size, executor, settings, sensor)
    metrics = {k: v.reshape(X.shape) for k, v in metrics.items()}
    return Landscape(x, y, xv, yv, metrics, getattr(controller, "switch", None), base, run_settings,
                     time.perf_counter() - t0)

