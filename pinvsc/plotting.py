"""Figures an engineer expects from a run (the paper's Figures 3-5).

* tool-tip path, reference and actual, with the tool-tip error e_w(t);
* motor-shaft angle errors e_i(t) [motor rad];
* armature (control) voltages U_i(t) [V].
"""

from __future__ import annotations

import numpy as np

# Sub-millimetre errors are invisible on a 0.4 m path: the path plot shows
# the deviation from the reference magnified by this factor.
PATH_MAGNIFICATION = 100.0


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - a GUI backend already in use
            pass
    import matplotlib.pyplot as plt

    return plt


def plot_result(res, k: int = 0, fig=None, label: str | None = None):
    """Figures 3-5 of the paper for run ``k`` of ``res`` in one 2 x 2 figure."""
    plt = _pyplot()
    if fig is None:
        fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), layout="constrained")
    else:
        axes = np.array(fig.axes).reshape(2, 2)
    t = res.t
    tool, ref = res.tool[k], res.tool_ref
    ctl = res.controller.describe()
    title = label or f"{ctl['type']} {ctl.get('switch', '')}".strip()

    ax = axes[0, 0]
    magnified = ref + PATH_MAGNIFICATION * (tool - ref)
    ax.plot(ref[:, 0], ref[:, 2], "k--", lw=1, label="reference")
    ax.plot(magnified[:, 0], magnified[:, 2], lw=1.2, label=f"{title} (error x{PATH_MAGNIFICATION:g})")
    ax.set(xlabel="x [m]", ylabel="z [m] (paper y)", title="Tool-tip path (Fig. 3)")
    ax.axis("equal")
    ax.legend(loc="best", fontsize=8)

    ax = axes[0, 1]
    ax.plot(t, res.ew[k] * 1e3, lw=1, label=title)
    ax.axhline(0.5, color="r", lw=0.8, ls=":", label="0.5 mm demand")
    ax.set(xlabel="t [s]", ylabel="e_w [mm]", title="Tool-tip error (eq. 11)")
    ax.legend(loc="best", fontsize=8)

    ax = axes[1, 0]
    for j, name in enumerate(res.arm.joint_names):
        ax.plot(t, res.traces["e"][k, :, j], lw=0.8, label=f"e_{j + 1} ({name})")
    ax.set(xlabel="t [s]", ylabel="motor error [rad]", title="Motor angle errors (Fig. 4)")
    ax.legend(loc="best", fontsize=8)

    ax = axes[1, 1]
    for j, name in enumerate(res.arm.joint_names):
        ax.plot(t, res.traces["voltage"][k, :, j], lw=0.6, label=f"U_{j + 1}")
    ax.set(xlabel="t [s]", ylabel="U_a [V]", title="Control voltages (Fig. 5)")
    ax.legend(loc="best", fontsize=8)
    m = res.metrics(k)
    fig.suptitle(
        f"{title}: e_wmax = {m['ew_max_mm']:.4f} mm, E = {m['energy_J']:.2f} J, "
        f"chattering {m['chattering_hz']:.0f} reversals/s"
    )
    return fig


def plot_comparison(results: dict, path=None):
    """Overlay several K = 1 results (e.g. sign vs sat): e_w, errors, voltages."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), layout="constrained", sharex=True)
    for label, res in results.items():
        axes[0].plot(res.t, res.ew[0] * 1e3, lw=1, label=label)
        axes[1].plot(res.t, res.traces["e"][0, :, 0], lw=0.8, label=f"{label}: e_1")
        axes[2].plot(res.t, res.traces["voltage"][0, :, 0], lw=0.5, label=f"{label}: U_1")
    axes[0].axhline(0.5, color="r", lw=0.8, ls=":", label="0.5 mm")
    axes[0].set(ylabel="e_w [mm]", title="Tool-tip error")
    axes[1].set(ylabel="e_1 [motor rad]", title="Motor 1 angle error")
    axes[2].set(ylabel="U_1 [V]", xlabel="t [s]", title="Motor 1 voltage")
    for ax in axes:
        ax.legend(loc="best", fontsize=8)
    if path is not None:
        from .io import save_figure

        save_figure(fig, path)
    return fig


def plot_landscape(land, metric: str = "ITAE", marks: dict | None = None, ax=None, title: str | None = None):
    """Heat map of ``metric`` over a :class:`pinvsc.landscape.Landscape` (log colour).

    Drawn on top: the e_wmax = 0.5 mm contour (the paper's demand), the
    chattering onset (the contour where the busiest motor's voltage starts
    reversing sign more than 5 times a second), diverged runs hatched, the
    grid's minimum, and ``marks`` (``label -> (x, y)``).
    """
    from matplotlib.colors import LogNorm

    from .landscape import CHATTERING_ONSET_HZ

    plt = _pyplot()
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
    if ew.min() < 0.5 < ew.max():
        ax.contour(X, Y, ew, levels=[0.5], colors="cyan", linewidths=1.5)
        ax.plot([], [], color="cyan", lw=1.5, label="e_wmax = 0.5 mm")
    ch = np.where(np.isfinite(land.metrics["chattering_max_hz"]), land.metrics["chattering_max_hz"], 1e9)
    if ch.min() < CHATTERING_ONSET_HZ < ch.max():
        ax.contour(X, Y, ch, levels=[CHATTERING_ONSET_HZ], colors="red", linewidths=1.5, linestyles="--")
        ax.plot([], [], color="red", lw=1.5, ls="--", label=f"chattering onset ({CHATTERING_ONSET_HZ:g} reversals/s)")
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
    plt = _pyplot()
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
    plt = _pyplot()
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
