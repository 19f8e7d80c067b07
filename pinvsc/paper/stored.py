"""What ``results.json`` holds, checked before ``--resume`` trusts it.

Each check returns None when the stored entry is sound, else a sentence
saying what is wrong with it (the study then recomputes the entry, naming it
and the sentence). The checks read what the report, the claims and the
figures read: types, lengths against the task's gains, finite numbers, the
metrics' keys, and that the stored gains agree with the stored controller
(docs/study.md, "Resuming").
"""

from __future__ import annotations

import math

from pinvsc.errors import PinvscError

# the metrics the report, the claims and the figures read from an optimum
TASK_METRICS = ("ew_max_mm", "energy_J", "chattering_hz", "chattering_max_hz", "IAE", "ISE", "ITAE", "ITSE")
# ... and from a run with the non-optimal gains
BASELINE_METRICS = TASK_METRICS + ("peak_voltage_V",)


def _real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _count(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _kind(v) -> str:
    return "missing (or null)" if v is None else type(v).__name__


def _values(n: int) -> str:
    return f"{n} value{'' if n == 1 else 's'}"


def numbers_problem(name: str, values, n: int) -> str | None:
    """``values`` is not a list of ``n`` finite numbers."""
    if not isinstance(values, list):
        return f"{name} is {_kind(values)}, not a list of {n} numbers"
    if len(values) != n:
        return f"{name} has {_values(len(values))}, {n} expected"
    bad = [v for v in values if not _real(v)]
    return f"{name} holds {bad[0]!r:.40}, not a finite number" if bad else None


def metrics_problem(name: str, metrics, keys=TASK_METRICS) -> str | None:
    """``metrics`` is not a dictionary with a finite number under each of ``keys``."""
    if not isinstance(metrics, dict):
        return f"{name} is {_kind(metrics)}, not a dictionary of metrics"
    missing = [k for k in keys if k not in metrics]
    if missing:
        return f"{name} lacks {', '.join(missing)}"
    bad = [k for k in keys if not _real(metrics[k])]
    return f"{name}[{bad[0]!r}] is {metrics[bad[0]]!r:.40}, not a finite number" if bad else None


def _search_problem(t, dim: int, where: str = "") -> str | None:
    """The fields every search result has: x, x_names, fun, nfev, metrics."""
    if not isinstance(t, dict):
        return f"{where or 'the entry'} is {_kind(t)}, not a dictionary"
    problem = numbers_problem(f"{where}x", t.get("x"), dim)
    if problem:
        return problem
    names = t.get("x_names")
    if not (isinstance(names, list) and len(names) == dim and all(isinstance(s, str) for s in names)):
        return f"{where}x_names is {names!r:.60}, not {dim} names"
    if not _real(t.get("fun")):
        return f"{where}fun is {t.get('fun')!r:.40}, not a finite number"
    if not _count(t.get("nfev")):
        return f"{where}nfev is {t.get('nfev')!r:.40}, not a run count"
    return metrics_problem(f"{where}metrics", t.get("metrics"))


def _history_problem(history) -> str | None:
    if not isinstance(history, list) or not all(
            isinstance(h, list) and len(h) == 2 and all(_real(v) or v == math.inf for v in h) for h in history):
        return f"history is {history!r:.60}, not a list of (nfev, best) pairs"
    return None


def _basin_problem(basin) -> str | None:
    if basin is None:
        return None
    if not (isinstance(basin, dict) and isinstance(basin.get("better_elsewhere"), bool)
            and isinstance(basin.get("other_basin"), bool) and _count(basin.get("n_points"))
            and isinstance(basin.get("grid_best_x"), list) and all(_real(v) for v in basin["grid_best_x"])):
        return f"basin is {basin!r:.60}, not a coarse scan's summary"
    return None


def _controller_problem(t, tune, n_loops: int, shared: bool, expected: dict | None) -> str | None:
    """The stored controller is of the task's class (``expected``: its description's ``type``, ``class``,
    ``switch``), rebuilds, and its gains are the stored x."""
    from pinvsc.control import from_description

    ctl = t.get("controller")
    if not isinstance(ctl, dict):
        return f"controller is {_kind(ctl)}, not a controller's description"
    for key, value in (expected or {}).items():  # before rebuilding it: never import a class the task has not
        if ctl.get(key) != value:
            return f"controller[{key!r}] is {ctl.get(key)!r:.60}, this task's is {value!r}"
    try:
        from_description(ctl)
    except (PinvscError, TypeError, ValueError, KeyError, AttributeError) as exc:
        return f"controller does not rebuild ({type(exc).__name__}: {exc})"
    for i, name in enumerate(tune):
        problem = numbers_problem(f"controller[{name!r}]", ctl.get(name), n_loops)
        if problem:
            return problem
        wanted = [t["x"][i]] * n_loops if shared else t["x"][i::len(tune)]
        if not all(math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0) for a, b in zip(ctl[name], wanted)):
            return f"controller[{name!r}] = {ctl[name]} disagrees with x = {t['x']}"
    return None


def task_problem(t, kind: dict) -> str | None:
    """What is wrong with the stored optimum ``t`` of a task of ``kind``, or None.

    ``kind``: ``layout``, ``criterion``, ``tune`` (names), ``loops`` (the
    arm's), ``joint_gains`` (``{loop: values}`` a mixed task starts from,
    or None) and optionally ``controller`` (the entries its controller's
    description must have: ``type``, ``class``, ``switch``).
    """
    tune, n, layout = tuple(kind["tune"]), kind["loops"], kind["layout"]
    dim = len(tune) if layout == "shared" else n * len(tune)
    problem = _search_problem(t, dim)
    if problem:
        return problem
    for key in ("layout", "criterion"):
        if t.get(key) != kind[key]:
            return f"{key} is {t.get(key)!r:.40}, this task's is {kind[key]!r}"
    if not (_real(t.get("wall_time_s")) and t["wall_time_s"] >= 0):
        return f"wall_time_s is {t.get('wall_time_s')!r:.40}, not a duration"
    on_bounds = t.get("on_bounds")
    if not (isinstance(on_bounds, list) and all(isinstance(s, str) for s in on_bounds)):
        return f"on_bounds is {on_bounds!r:.40}, not a list of names"
    problem = (_history_problem(t.get("history")) or _basin_problem(t.get("basin"))
               or _controller_problem(t, tune, n, layout == "shared", kind.get("controller")))
    if problem:
        return problem
    stages = t.get("stages")
    if not isinstance(stages, list) or not stages:
        return f"stages is {stages!r:.40}, not a list of searches"
    if layout == "joint-per-loop":
        if len(stages) != n:
            return f"stages has {len(stages)} searches, {n} expected (one per loop)"
        for i, s in enumerate(stages):
            problem = _search_problem(s, len(tune), f"stages[{i}].")
            if problem:
                return problem
    for loop, values in (kind.get("joint_gains") or {}).items():
        got = [t["x"][loop * len(tune) + i] for i in range(len(tune))]
        if not all(math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0) for a, b in zip(got, values)):
            return f"loop {loop + 1}'s gains {got} are not those it was tuned from ({list(values)})"
    return None


def baseline_problem(baseline) -> str | None:
    """What is wrong with the stored runs with the non-optimal gains, or None."""
    if not isinstance(baseline, dict):
        return f"it is {_kind(baseline)}, not a dictionary"
    for sw in ("sat", "sign"):
        run = baseline.get(sw)
        if not isinstance(run, dict):
            return f"{sw} is {_kind(run)}, not a run"
        problem = metrics_problem(f"{sw}.metrics", run.get("metrics"), BASELINE_METRICS)
        if problem:
            return problem
    return None


def _landscapes_readable(maps) -> None:
    from pinvsc.analyses.gain_map import Landscape

    if not isinstance(maps, dict) or set(maps) != {"T3", "T4"}:
        raise ValueError("not the maps of Tables 3 and 4")
    for data in maps.values():
        land = Landscape.from_json(data)
        land.argmin("ITAE")
        for key in ("ew_max_mm", "energy_J", "chattering_max_hz"):
            if land.metrics[key].shape != (land.x.size, land.y.size):
                raise ValueError(f"metrics[{key!r}] does not cover the grid")


def section_problem(key: str, data) -> str | None:
    """What keeps the report from reading the stored section ``key`` (landscapes, robustness, pareto, bands),
    or None."""
    from pinvsc.paper.bands import bands_problem
    from pinvsc.paper.feedforward import feedforward_section
    from pinvsc.paper.report_sections import pareto_section, robustness_section

    if key == "bands":
        return bands_problem(data)
    read = {"landscapes": _landscapes_readable, "robustness": robustness_section, "pareto": pareto_section,
            "feedforward": feedforward_section}[key]
    if not isinstance(data, dict):
        return f"it is {_kind(data)}, not a dictionary"
    try:
        read({key: data} if key != "landscapes" else data)
    except Exception as exc:  # noqa: BLE001 (any failure to read it means: recompute it)
        return f"the report cannot read it ({type(exc).__name__}: {exc!s:.80})"
    return None
