"""The study's figures: the runs behind them are made here, the report only links them.

* Figures 3-5 of the paper (tool path, motor errors, voltages) for the
  non-optimal gains and the tool-space ITAE optima, sign and saturation;
* the convergence of every search;
* the (lambda, gamma) maps of Tables 3-4, from the stored landscapes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pinvsc.control import VSC, paper_vsc
from pinvsc.io import save_figure
from pinvsc.analyses.gain_map import Landscape
from pinvsc.viz.plotting import agg_pyplot, plot_comparison, plot_result
from pinvsc.sim.loop import simulate


def landscape_figure_name(table: str, switch: str) -> str:
    return f"landscape_{table}_{switch}.png"


def _runs(out: Path, results, arm, ref, settings) -> list[str]:
    """Figures 3-5 of the non-optimal and tool-space ITAE runs (simulated again with full traces:
    the study keeps metrics, not traces)."""
    files = []
    base = {sw: simulate(arm, ref, paper_vsc(sw), settings) for sw in ("sign", "sat")}
    plot_comparison({f"non-optimal {sw}": r for sw, r in base.items()}, out / "baseline_sign_vs_sat.png")
    files.append("baseline_sign_vs_sat.png")
    for sw, r in base.items():
        save_figure(plot_result(r, label=f"non-optimal {sw}", paper=True), out / f"fig3-5_nonoptimal_{sw}.png")
        files.append(f"fig3-5_nonoptimal_{sw}.png")
    best = {}
    for table, sw in (("T3", "sign"), ("T4", "sat")):
        task = results["tasks"].get(f"{table}-ITAE")
        if task is None:
            continue
        c = task["controller"]
        best[sw] = simulate(arm, ref, VSC(c["lam"], c["gamma"], c["k_sigma"], c["delta"], sw), settings)
        save_figure(plot_result(best[sw], label=f"tool-space ITAE optimum {sw}", paper=True),
                    out / f"fig3-5_tool_itae_{sw}.png")
        files.append(f"fig3-5_tool_itae_{sw}.png")
    if best:
        plot_comparison({f"tool-space ITAE optimum {sw}": r for sw, r in best.items()},
                        out / "tool_optimum_sign_vs_sat.png")
        files.append("tool_optimum_sign_vs_sat.png")
    return files


def _convergence(out: Path, tasks: dict) -> str:
    plt = agg_pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), layout="constrained")
    for ax, table in zip(axes.ravel(), ("T1", "T3", "T5", "T2", "T4", "T6")):
        # T4c (the no-chattering variant) is drawn with Table 4
        for tid, task in tasks.items():
            if tid.split("-")[0].rstrip("c") != table:
                continue
            h = np.array(task["history"])
            if not h.size:
                continue
            # a multi-stage search (one per loop) restarts its count at each stage
            starts = [0] + [i + 1 for i in np.flatnonzero(np.diff(h[:, 0]) < 0)] + [len(h)]
            for si, (a, z) in enumerate(zip(starts[:-1], starts[1:])):
                seg = h[a:z]
                label = (tid.split("-")[-1] + (" no-chattering" if tid.startswith("T4c") else "")
                         if len(starts) == 2 else f"{tid} stage {si + 1}")
                ax.semilogy(seg[:, 0], seg[:, 1] / seg[0, 1], lw=1, label=label)
        ax.set(title=f"Table {table[1]} convergence", xlabel="runs simulated", ylabel="best criterion / start value")
        ax.legend(fontsize=8)
    save_figure(fig, out / "convergence.png")
    return "convergence.png"


def _maps(out: Path, landscapes: dict) -> list[str]:
    files = []
    for table, data in (landscapes or {}).items():
        land = Landscape.from_json(data)
        name = landscape_figure_name(table, land.switch)
        save_figure(land.plot("ITAE", title=f"Table {table[1]} ({land.switch}): ITAE of e_w over (λ, γ)"), out / name)
        files.append(name)
    return files


def _tradeoffs(out: Path, results: dict) -> list[str]:
    """The robustness figure (share within the demand against payload; e_wmax boxes at the heaviest)
    and the e_wmax-E Pareto front with the paper's Table 4 optima."""
    from pinvsc.paper import data as P
    from pinvsc.sim.acceptance import DEMAND_MM
    from pinvsc.analyses.tradeoff import ParetoFront
    from pinvsc.viz.plotting import agg_pyplot
    from pinvsc.paper.report_sections import PARETO_FIGURE, ROBUSTNESS_FIGURE

    files = []
    rob = results.get("robustness") or {}
    if rob:
        plt = agg_pyplot()
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
        levels = [float(lv) for lv in rob]
        names = list(next(iter(rob.values()))["summary"])
        for name in names:
            a1.plot([100 * lv for lv in levels], [100 * r["summary"][name]["share_meeting_demand"]
                                                  for r in rob.values()], "o-", label=name)
        a1.set(xlabel="payload [% of m_3]", ylabel=f"plants within {DEMAND_MM:g} mm [%]", ylim=(-5, 105))
        a1.legend(fontsize=8)
        a1.grid(alpha=0.3)
        last = list(rob.values())[-1]["metrics"]
        a2.boxplot([np.asarray(last[n]["ew_max_mm"], float) for n in names])
        a2.set_xticks(range(1, len(names) + 1), names)
        a2.axhline(DEMAND_MM, color="red", ls="--", lw=1)
        a2.set(yscale="log", ylabel="e_w,max [mm]", title=f"payload +{100 * levels[-1]:.0f} % m_3")
        fig.tight_layout()
        save_figure(fig, out / ROBUSTNESS_FIGURE)
        files.append(ROBUSTNESS_FIGURE)
    front = results.get("pareto")
    if front:
        pf = ParetoFront(front["points"], front["front"], front["marks"], tuple(front["tune"]))
        paper = {f"paper {c}" if i == 0 else c: (P.TABLE4[c]["energy_J"], P.TABLE4[c]["ew_max_mm"])
                 for i, c in enumerate(P.TABLE4)}
        save_figure(pf.plot(paper=paper), out / PARETO_FIGURE)
        files.append(PARETO_FIGURE)
    return files


def study_figures(out, results: dict, arm, ref, settings=None) -> list[str]:
    """Write every figure of the study into ``out``; returns their file names."""
    out = Path(out)
    return (_runs(out, results, arm, ref, settings) + [_convergence(out, results["tasks"])]
            + _maps(out, results.get("landscapes")) + _tradeoffs(out, results))
