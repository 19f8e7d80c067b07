"""Which loops a search frees and what scores them: the layouts of :func:`pinvsc.optimize`.

``layout=`` is a name of :data:`LAYOUTS` or a :class:`MixedLayout`, the
``"mixed"`` layout with its details (which loops are tool loops, which are
joint loops, and joint loops already tuned). :func:`plan` turns a layout into
the :class:`~pinvsc.tuning.objective.Stage` searches it runs, in order;
:func:`start_values` and :func:`stage_start` give each search its start.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from pinvsc.checks import indices, real, whole
from pinvsc.errors import ChoiceError, OptimizationError, ParameterError
from pinvsc.sim.integrals import PER_JOINT_SPACES, SPACES  # noqa: F401 (the spaces optimize takes)
from pinvsc.tuning.objective import Stage

# The spaces that score a tool loop of the "mixed" layout: each one error of the whole tool (not per joint).
TOOL_SPACES = tuple(s for s in SPACES if s not in PER_JOINT_SPACES)
LAYOUTS = ("shared", "per-loop", "joint-per-loop", "mixed")


@dataclass(frozen=True)
class MixedLayout:
    """The ``"mixed"`` layout (Tables 5-6) with its details; ``layout="mixed"`` is ``MixedLayout()``.

    Attributes:
        tool_loops: loops tuned per loop on the tool-space criterion (or
            the pose space's, ``space="pose"``; 0-based; default: every
            loop not in ``joint_loops``).
        joint_loops: loops tuned first, each on its own joint error
            (0-based; default: the last loop).
        joint_gains: ``{loop: (values of tune)}`` already tuned in joint
            space; those joint searches are skipped and the loops start there.
    """

    tool_loops: tuple[int, ...] | None = None
    joint_loops: tuple[int, ...] | None = None
    joint_gains: Mapping | None = None

    def checked(self, n: int) -> MixedLayout:
        """This layout's values checked against an arm of ``n`` loops (loop indices as ints)."""
        gains = self.joint_gains
        if gains is not None:
            if not isinstance(gains, Mapping):
                raise OptimizationError(f"joint_gains={gains!r} must be a dict {{loop: (values of tune)}}")
            for loop, values in gains.items():
                whole("joint_gains loop", loop, 0, n - 1, what="a loop index")
                if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
                    raise OptimizationError(f"joint_gains[{loop!r}]={values!r} must be a sequence of numbers")
                for v in values:
                    real(f"joint_gains[{loop!r}] entry", v, 0.0)
            gains = {int(k): tuple(v) for k, v in gains.items()}
        return MixedLayout(indices("tool_loops", self.tool_loops, n), indices("joint_loops", self.joint_loops, n),
                           gains)


def layout_of(layout) -> tuple[str, MixedLayout | None]:
    """``(name, details)`` of ``layout=``: a name of :data:`LAYOUTS` or a :class:`MixedLayout`."""
    if isinstance(layout, MixedLayout):
        return "mixed", layout
    if not isinstance(layout, str) or layout not in LAYOUTS:
        raise ChoiceError("layout", layout, LAYOUTS + ("MixedLayout(...)",))
    return layout, MixedLayout() if layout == "mixed" else None


def _mixed_stages(mixed: MixedLayout, space, n: int, tune, warm: bool) -> list[Stage]:
    if space is not None and space not in TOOL_SPACES:
        raise ParameterError(f"layout='mixed' scores the tool loops on an error of the whole tool; space={space!r} "
                             f"does not apply (use space={' or '.join(map(repr, TOOL_SPACES))} or leave it out)")
    tool_space = space or "tool"
    if n < 2:
        raise OptimizationError(
            f"layout='mixed' needs at least 2 loops (tool loops and joint loops); the arm has {n}. "
            f"Valid layouts for it: 'shared', 'per-loop', 'joint-per-loop'")
    joint_loops = tuple(mixed.joint_loops) if mixed.joint_loops is not None else (n - 1,)
    tool_loops = (tuple(mixed.tool_loops) if mixed.tool_loops is not None
                  else tuple(i for i in range(n) if i not in joint_loops))
    for i in joint_loops + tool_loops:
        if not 0 <= i < n:
            raise OptimizationError(f"loop index {i} does not exist: the arm has loops 0..{n - 1}")
    if set(joint_loops) & set(tool_loops) or not joint_loops or not tool_loops:
        raise OptimizationError(f"mixed layout needs disjoint, non-empty tool_loops {tool_loops} "
                                f"and joint_loops {joint_loops}")
    skip = {int(k) for k in mixed.joint_gains or {}}
    return [Stage((i,), False, "joint", (i,), tune) for i in joint_loops if i not in skip] + (
        [Stage(tool_loops, True, tool_space, tool_loops, tune)] if warm else []) + [
        Stage(tool_loops, False, tool_space, tool_loops, tune)]


def plan(layout: str, mixed: MixedLayout | None, space: str | None, n: int, tune, warm: bool = False) -> list[Stage]:
    """The searches a layout runs, in order (joint loops with ``joint_gains`` skipped).

    ``warm``: per-loop tool searches (``per-loop``, and ``mixed``'s tool
    loops) start from a shared search over the same loops, so that per-loop
    tuning can only improve on shared gains.
    """
    if layout in ("shared", "per-loop"):
        loops = tuple(range(n))
        last = Stage(loops, layout == "shared", space or "tool", loops, tune)
        return ([Stage(loops, True, space or "tool", loops, tune)] if warm and layout == "per-loop" else []) + [last]
    if layout == "joint-per-loop":
        if space not in (None, "joint"):
            raise ParameterError(
                f"layout='joint-per-loop' tunes each loop on its own joint error; space={space!r} "
                "does not apply (use space='joint' or leave it out)")
        return [Stage((i,), False, "joint", (i,), tune) for i in range(n)]
    return _mixed_stages(mixed, space, n, tune, warm)


def with_shares(stages: list[Stage], controller, voltage_limit) -> list[Stage]:
    """The stages with each shared stage's voltage gains (the controller's ``voltages`` it tunes)
    applied on loop j as ``value * U_max_j / max U_max`` (:func:`pinvsc.control.base.voltage_share`)."""
    from dataclasses import replace

    from pinvsc.control.base import voltage_share

    share = voltage_share(voltage_limit)
    out = []
    for stage in stages:
        volts = [name for name in stage.tune if name in type(controller).voltages]
        out.append(replace(stage, shares={name: share for name in volts}) if stage.shared and volts else stage)
    return out


def start_values(controller, tune, n: int, b: dict, joint_gains) -> dict:
    """Per-loop start values ``name -> (n,)`` of the tuned parameters, ``joint_gains`` applied."""
    G = controller.gains(n)
    if G.shape[1] != 1:
        raise ParameterError(f"the controller to tune must be one gain set, not a batch of {G.shape[1]}")
    base = {name: G[controller.params.index(name), 0].copy() for name in tune}
    for name in tune:
        lo, hi = b[name]
        if np.any(base[name] < lo) or np.any(base[name] > hi):
            values = np.unique(base[name])
            shown = f"{values[0]:g}" if values.size == 1 else str(values.tolist())
            raise OptimizationError(
                f"the start value {name}={shown} lies outside bounds[{name!r}] = ({lo}, {hi}); "
                "widen the bounds or give another start")
    for loop, values in dict(joint_gains or {}).items():
        if len(values) != len(tune):
            raise OptimizationError(f"joint_gains[{loop}] = {values!r} needs one value per tuned parameter {tune}")
        for name, v in zip(tune, values):
            base[name][int(loop)] = float(v)
    return base


def stage_bounds(stage: Stage, b: dict) -> np.ndarray:
    """The box ``(dim, 2)`` of a stage's free values, in the order of ``stage.names()``."""
    names = stage.tune if stage.shared else [t for _ in stage.loops for t in stage.tune]
    return np.array([b[name] for name in names], dtype=float)


def stage_start(stage: Stage, base: dict, x0, sb: np.ndarray, si: int) -> np.ndarray:
    """A stage's start: ``x0`` if given (checked), else the current values of its free loops."""
    if x0 is None:
        start = np.array([base[name][stage.loops[0]] for name in stage.tune] if stage.shared else
                         [base[name][i] for i in stage.loops for name in stage.tune], dtype=float)
    else:
        try:
            start = np.asarray(x0, dtype=float)
        except (TypeError, ValueError) as exc:
            raise OptimizationError(f"x0={x0!r} is not an array of numbers") from exc
    if start.shape != (stage.dim,):
        raise OptimizationError(f"x0 has shape {start.shape}; stage {si} needs ({stage.dim},): {stage.names()}")
    if not np.all(np.isfinite(start)):
        raise OptimizationError(f"x0={start.tolist()} must be finite (no NaN or inf)")
    if np.any(start < sb[:, 0]) or np.any(start > sb[:, 1]):
        raise OptimizationError(f"x0 {start.tolist()} lies outside the bounds {sb.tolist()}")
    return start
