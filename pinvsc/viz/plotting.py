"""Figures an engineer expects from a run (on the paper arm, the paper's Figures 3-5).

* tool-tip path, reference and actual, with the tool-tip error e_w(t) and,
  when the result has it (``res.er``), the orientation error e_r(t) [deg]
  on the same panel's right-hand axis;
* motor-shaft angle errors e_i(t) [motor rad];
* armature (control) voltages U_i(t) [V].

The paper arm's figures carry the paper's labels ("Fig. 3", "paper y") and
its path in the world's x-z plane, the paper's plane; any other arm's path is
drawn in the plane it lies in, or in 3D when it leaves that plane
(:mod:`pinvsc.viz.path_view`), without them. Where the run goes on past the
reference's duration (a hold at the end point), every time plot shades that
interval, "hold".

e_r shares the e_w panel (a twin axis, dashed, in its own colour) rather
than taking a panel of its own: both are the tool's tracking error over the
same time axis, and the 2 x 2 layout (the paper's Fig. 3-5 panels) stays.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pinvsc.viz.path_view import draw_3d_view, draw_plane_view, is_planar, reference_extent
from pinvsc.viz.path_view import path_plane  # noqa: F401 (its former home: plotting.path_plane)

# Sub-millimetre errors are invisible on a 0.4 m path: the path plot shows
# the deviation from the reference magnified by this factor.
PATH_MAGNIFICATION = 100.0
HOLD_STYLE = dict(color="0.85", alpha=0.7, lw=0, zorder=0)
ER_COLOR = "tab:purple"  # the orientation error's line and axis


def agg_pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - a GUI backend already in use
            pass
    import matplotlib.pyplot as plt

    return plt


def is_paper_arm(arm) -> bool:
    """Whether ``arm`` is built from the bundled paper arm's URDF (its figures carry the paper's labels)."""
    from pinvsc.model.loading import paper_arm_urdf

    try:
        return Path(arm.urdf_path).resolve() == paper_arm_urdf().resolve()
    except (AttributeError, OSError, TypeError):
        return False


def hold_span(res) -> tuple[float, float] | None:
    """``(duration, end)``: the recorded time past the reference's end (its ``hold``), or None."""
    duration = float(res.reference.duration)
    end = float(res.t[-1])
    hold = float(getattr(res.reference, "hold", 0.0) or 0.0)
    past = end > duration + 1e-9 * max(1.0, duration)
    return (duration, end) if (hold > 0 or past) and end > duration else None


def _mark_hold(ax, span) -> None:
    if span is not None:
        ax.axvspan(*span, **HOLD_STYLE, label="hold")


def _path_panel(ax, res, k: int, title: str, paper: bool) -> None:
    """The paper arm: world x-z, the error x100 (Fig. 3); any other arm: the path in its plane, or
    in 3D when it leaves it (:mod:`pinvsc.viz.path_view`), the error magnified by the 1-2-5 step that
    draws it at about a tenth of the path's extent."""
    tool, ref = res.tool[k], res.tool_ref
    gain = PATH_MAGNIFICATION if paper else auto_magnify(res.reference, float(res.ew[k].max()) * 1e3)
    magnified = ref + gain * (tool - ref)
    curve = f"{title} (error x{gain:g})"
    if paper:
        ax.plot(ref[:, 0], ref[:, 2], "k--", lw=1, label="reference")
        ax.plot(magnified[:, 0], magnified[:, 2], lw=1.2, label=curve)
        ax.set(xlabel="x [m]", ylabel="z [m] (paper y)", title="Tool-tip path (Fig. 3)")
        ax.axis("equal")
    elif getattr(ax, "name", "") == "3d":
        draw_3d_view(ax, ref, magnified, curve)
    else:
        draw_plane_view(ax, ref, magnified, curve, tool)
    ax.legend(loc="best", fontsize=8)


ER_AXIS = "pinvsc: e_r"  # the label of the e_w panel's right-hand axis (a figure passed in drops it)


def _orientation_error(res, k: int):
    """e_r of run ``k`` [deg] ``(T,)`` when the result carries ``er`` [rad] ``(K, T)``, else None."""
    er = getattr(res, "er", None)
    return None if er is None else np.degrees(np.asarray(er, dtype=float)[k])


def _error_panel(ax, res, k: int, title: str, demand_mm: float, tag, span) -> None:
    """e_w [mm] with the demand; e_r [deg] on the right-hand axis when the result has it."""
    t = res.t
    ax.plot(t, res.ew[k] * 1e3, lw=1, label=title)
    ax.axhline(demand_mm, color="r", lw=0.8, ls=":", label=f"{demand_mm:g} mm demand")
    ax.set(xlabel="t [s]", ylabel="e_w [mm]", title="Tool-tip error" + tag("eq. 11"))
    _mark_hold(ax, span)
    handles, labels = ax.get_legend_handles_labels()
    er = _orientation_error(res, k)
    if er is not None:
        twin = ax.twinx()
        twin.set_label(ER_AXIS)
        (line,) = twin.plot(t, er, color=ER_COLOR, lw=1, ls="--", label="e_r (orientation)")
        twin.set_ylabel("e_r [deg]", color=ER_COLOR)
        twin.tick_params(axis="y", colors=ER_COLOR)
        twin.set_ylim(bottom=0.0)
        ax.set_title("Tool-tip position and orientation errors" + tag("eq. 11"))
        handles, labels = handles + [line], labels + [line.get_label()]
    ax.legend(handles, labels, loc="best", fontsize=8)


def _result_axes(plt, fig, three_d: bool) -> list:
    """The figure's four panels (path, e_w, motor errors, voltages); the path panel on 3D axes when asked.

    A figure passed in keeps its first four axes (any others, an earlier e_r axis, are removed), its
    path panel replaced when its kind is not the one asked for.
    """
    if fig is None:
        fig = plt.figure(figsize=(11, 7.5), layout="constrained")
        grid = fig.add_gridspec(2, 2)
        return [fig.add_subplot(grid[0, 0], projection="3d" if three_d else None)] + [
            fig.add_subplot(grid[i, j]) for i, j in ((0, 1), (1, 0), (1, 1))]
    for twin in [a for a in fig.axes if a.get_label() == ER_AXIS]:  # an earlier run's e_r axis: drawn again
        twin.remove()

    def cell(ax):
        spec = ax.get_subplotspec()
        return (spec.rowspan.start, spec.colspan.start) if spec is not None else (99, 99)

    axes = sorted(fig.axes, key=cell)[:4]  # by grid place: a replaced 3D panel is last in fig.axes
    if (getattr(axes[0], "name", "") == "3d") != three_d:
        spec = axes[0].get_subplotspec()
        axes[0].remove()
        axes[0] = fig.add_subplot(spec, projection="3d" if three_d else None)
    return axes


def plot_result(res, k: int = 0, fig=None, label: str | None = None, paper: bool | None = None,
                demand_mm: float | None = None):
    """Tool path, tool-tip error, motor errors and voltages of run ``k`` of ``res`` in one 2 x 2 figure.

    ``paper``: the paper's labels and x-z path view (Figures 3-5); default:
    when the arm is the bundled paper arm (:func:`is_paper_arm`).
    ``demand_mm``: the tracking demand drawn (default :data:`pinvsc.sim.acceptance.DEMAND_MM`).
    """
    from pinvsc.sim.acceptance import DEMAND_MM

    demand_mm = DEMAND_MM if demand_mm is None else float(demand_mm)
    plt = agg_pyplot()
    paper = is_paper_arm(res.arm) if paper is None else bool(paper)
    axes = _result_axes(plt, fig, three_d=not paper and not is_planar(res.tool_ref))
    fig = axes[0].figure
    tag = (lambda text: f" ({text})") if paper else (lambda text: "")  # noqa: E731
    t, span = res.t, hold_span(res)
    ctl = res.controller.describe()
    title = label or f"{ctl['type']} {ctl.get('switch', '')}".strip()
    _path_panel(axes[0], res, k, title, paper)
    _error_panel(axes[1], res, k, title, demand_mm, tag, span)
    for ax, key, lw, name, unit in ((axes[2], "e", 0.8, "e", "motor error [rad]"),
                                    (axes[3], "voltage", 0.6, "U", "U_a [V]")):
        for j, jname in enumerate(res.arm.joint_names):
            ax.plot(t, res.traces[key][k, :, j], lw=lw, label=f"{name}_{j + 1}" + (f" ({jname})" if key == "e" else ""))
        ax.set(xlabel="t [s]", ylabel=unit, title=("Motor angle errors" + tag("Fig. 4")) if key == "e"
               else ("Control voltages" + tag("Fig. 5")))
        _mark_hold(ax, span)
        ax.legend(loc="best", fontsize=8)
    m = res.metrics(k)
    er_max = f", e_rmax = {m['er_max_deg']:.3g} deg" if "er_max_deg" in m else ""
    fig.suptitle(
        f"{title}: e_wmax = {m['ew_max_mm']:.4f} mm{er_max}, E = {m['energy_J']:.2f} J, "
        f"chattering {m['chattering_hz']:.0f} reversals/s"
    )
    return fig


def plot_comparison(results: dict, path=None):
    """Overlay several K = 1 results (e.g. sign vs sat): e_w, errors, voltages, and e_r in a fourth
    row when the results carry it (the hold shaded)."""
    from pinvsc.sim.acceptance import DEMAND_MM

    plt = agg_pyplot()
    er = {label: _orientation_error(res, 0) for label, res in results.items()}
    rows = 4 if any(e is not None for e in er.values()) else 3
    fig, axes = plt.subplots(rows, 1, figsize=(10, 3 * rows), layout="constrained", sharex=True)
    for label, res in results.items():
        axes[0].plot(res.t, res.ew[0] * 1e3, lw=1, label=label)
        axes[1].plot(res.t, res.traces["e"][0, :, 0], lw=0.8, label=f"{label}: e_1")
        axes[2].plot(res.t, res.traces["voltage"][0, :, 0], lw=0.5, label=f"{label}: U_1")
        if rows == 4 and er[label] is not None:
            axes[3].plot(res.t, er[label], lw=1, label=f"{label}: e_r")
    spans = [sp for sp in (hold_span(r) for r in results.values()) if sp is not None]
    span = (min(a for a, _ in spans), max(b for _, b in spans)) if spans else None
    axes[0].axhline(DEMAND_MM, color="r", lw=0.8, ls=":", label=f"{DEMAND_MM:g} mm")
    axes[0].set(ylabel="e_w [mm]", title="Tool-tip error")
    axes[1].set(ylabel="e_1 [motor rad]", title="Motor 1 angle error")
    axes[2].set(ylabel="U_1 [V]", title="Motor 1 voltage")
    if rows == 4:
        axes[3].set(ylabel="e_r [deg]", title="Tool orientation error")
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        _mark_hold(ax, span)
        ax.legend(loc="best", fontsize=8)
    if path is not None:
        from pinvsc.io import save_figure

        save_figure(fig, path)
    return fig


def plot_landscape(land, metric: str = "ITAE", marks: dict | None = None, ax=None, title: str | None = None):
    """Heat map of ``metric`` over a :class:`pinvsc.analyses.gain_map.Landscape` (log colour).

    Drawn on top: the contour of e_wmax at :data:`pinvsc.sim.acceptance.DEMAND_MM`
    (the paper's demand), the chattering onset (the contour where the busiest
    motor's voltage starts reversing sign more than
    :data:`pinvsc.sim.acceptance.CHATTERING_HZ` times a second), diverged runs hatched, the
    grid's minimum, and ``marks`` (``label -> (x, y)``).
    """
    from matplotlib.colors import LogNorm

    from pinvsc.sim.acceptance import CHATTERING_HZ, DEMAND_MM

    plt = agg_pyplot()
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.2, 5.4), layout="constrained")
    else:
        fig = ax.figure
    Z = np.asarray(land.metrics[metric], dtype=float)
    finite = np.isfinite(Z) & (Z > 0)
    Zm = np.ma.masked_where(~finite, Z)
    norm = LogNorm(vmin=Z[finite].min(), vmax=Z[finite].max()) if finite.any() else None
    X, Y = np.meshgrid(land.x, land.y, indexing="ij")
    pc = ax.pcolormesh(X, Y, Zm, norm=norm, shading="nearest", cmap="viridis")
    fig.colorbar(pc, ax=ax, label=f"{metric} (log scale)")
    if (~finite).any():
        ax.scatter(X[~finite], Y[~finite], marker="x", color="0.4", s=14, label="diverged")
    ew = np.where(np.isfinite(land.metrics["ew_max_mm"]), land.metrics["ew_max_mm"], 1e9)
    if ew.min() < DEMAND_MM < ew.max():
        ax.contour(X, Y, ew, levels=[DEMAND_MM], colors="cyan", linewidths=1.5)
        ax.plot([], [], color="cyan", lw=1.5, label=f"e_wmax = {DEMAND_MM:g} mm")
    ch = np.where(np.isfinite(land.metrics["chattering_max_hz"]), land.metrics["chattering_max_hz"], 1e9)
    if ch.min() < CHATTERING_HZ < ch.max():
        ax.contour(X, Y, ch, levels=[CHATTERING_HZ], colors="red", linewidths=1.5, linestyles="--")
        ax.plot([], [], color="red", lw=1.5, ls="--", label=f"chattering onset ({CHATTERING_HZ:g} reversals/s)")
    i, j = np.unravel_index(np.argmin(np.where(finite, Z, np.inf)), Z.shape)
    ax.plot(land.x[i], land.y[j], "s", mfc="none", mec="white", ms=11, mew=1.5, label="grid minimum")
    styles = ["o", "*", "^", "D", "v", "P"]
    colors = ["black", "gold", "magenta", "cyan", "orange", "lime"]
    for n, (label, (mx, my)) in enumerate((marks or {}).items()):
        ax.plot(mx, my, styles[n % len(styles)], color=colors[n % len(colors)], mec="black", ms=10, label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    units = {"lam": "λ [1/s]", "gamma": "γ [V]", "k_sigma": "K_σ", "delta": "δ"}
    ax.set(xlabel=units.get(land.x_name, land.x_name), ylabel=units.get(land.y_name, land.y_name),
           title=title or f"{metric} of e_w over ({land.x_name}, {land.y_name}), {land.switch}")
    ax.legend(fontsize=7, loc="lower left", framealpha=0.8)
    return fig


def plot_robustness(rob, fig=None):
    """Box plots of e_wmax and motor energy per controller over the drawn plants; the demand dashed."""
    plt = agg_pyplot()
    fig = fig or plt.figure(figsize=(9, 3.8))
    names = list(rob.metrics)
    for i, (key, label) in enumerate((("ew_max_mm", "e_w,max [mm]"), ("energy_J", "E [J]"))):
        ax = fig.add_subplot(1, 2, i + 1)
        data = [np.asarray(rob.metrics[n][key], float) for n in names]
        ax.boxplot([d[np.isfinite(d)] for d in data], showfliers=True)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=20)
        ax.set_ylabel(label)
        if key == "ew_max_mm":
            ax.axhline(rob.demand_mm, color="red", ls="--", lw=1, label=f"demand {rob.demand_mm:g} mm")
            ax.legend(loc="upper left", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{len(rob.samples)} perturbed plants (seed {rob.seed})", fontsize=10)
    fig.tight_layout()
    return fig


def plot_pareto(front, ax=None, paper: dict | None = None):
    """The e_wmax-E candidates (grey), the front (line) and the marked controllers (labelled)."""
    plt = agg_pyplot()
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.4))
    pts = front.points
    e = np.array([p["energy_J"] for p in pts])
    w = np.array([p["ew_max_mm"] for p in pts])
    ok = np.isfinite(e) & np.isfinite(w)
    ax.scatter(e[ok], w[ok], s=8, color="0.7", label="candidates")
    fp = front.front_points()
    ax.plot([p["energy_J"] for p in fp], [p["ew_max_mm"] for p in fp], "o-", color="tab:blue", ms=4,
            label="Pareto front")
    for (name, p), mk in zip(front.marks.items(), "s^vD<>ph*"):
        ax.scatter([p["energy_J"]], [p["ew_max_mm"]], marker=mk, s=40, zorder=3, label=name)
    if paper:  # published points (another arm model): one legend entry, no labels piled up
        ax.scatter([e for e, _ in paper.values()], [w for _, w in paper.values()], marker="x", s=40,
                   color="black", zorder=3, label=f"published ({', '.join(paper)})")
    # frame the front and the marks; far candidates (chattering or lagging gains) fall outside
    shown = fp + list(front.marks.values()) + [{"energy_J": e, "ew_max_mm": w} for e, w in (paper or {}).values()]
    ex = [p["energy_J"] for p in shown if np.isfinite(p["energy_J"])]
    wy = [p["ew_max_mm"] for p in shown if np.isfinite(p["ew_max_mm"])]
    if ex and wy:
        span = max(ex) - min(ex)
        ax.set_xlim(min(ex) - 0.1 * span - 0.01 * min(ex), max(ex) + 0.25 * span + 0.01 * max(ex))
        ax.set_ylim(min(wy) / 1.5, max(wy) * 1.5)
    ax.set_yscale("log")
    ax.set_xlabel("motor energy E [J]")
    ax.set_ylabel("e_w,max [mm]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.figure.subplots_adjust(left=0.16, bottom=0.13)
    return ax.figure


def auto_magnify(ref, ew_max_mm: float) -> float:
    """The 1-2-5 step that draws the largest tool-path deviation at about a tenth of the path's extent
    (:func:`pinvsc.viz.path_view.reference_extent`: a line's length, a circle's diameter)."""
    import math

    length = reference_extent(ref)
    if not (ew_max_mm > 0 and math.isfinite(ew_max_mm)):
        return 1.0
    want = min(max(0.1 * length / (ew_max_mm * 1e-3), 1.0), 1000.0)
    decade = 10 ** math.floor(math.log10(want))
    return float(max(s * decade for s in (1, 2, 5) if s * decade <= want))
