"""The study report: the paper's tables with our numbers beside them, the
claims C1-C7 with verdicts computed from our numbers, and the figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import paper_data as P
from .controllers import VSC, paper_vsc
from .io import save_figure, write_text
from .simulate import simulate

DEMAND = P.EW_MAX_DEMAND_MM


def _f(v, digits=4):
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    if not np.isfinite(v):
        return "diverged"
    return f"{v:.{digits}g}"


def _cell(ours, paper, digits=4):
    """``ours (paper; ours/paper)``: the ratio where both are numbers."""
    ratio = ""
    if isinstance(ours, (int, float)) and isinstance(paper, (int, float)) and paper and np.isfinite(ours):
        ratio = f"; {ours / paper:.2f}×"
    return f"{_f(ours, digits)} ({_f(paper, digits)}{ratio})"


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _gains(task, loop):
    c = task["controller"]
    return np.atleast_1d(c["lam"])[loop], np.atleast_1d(c["gamma"])[loop]


# ------------------------------------------------------------------ claims
def check_claims(results: dict, sat_table: str = "T4", suffix: str = "") -> list[dict]:
    """Each claim C1-C7 with a verdict computed from our numbers and its evidence.

    ``sat_table`` names the tasks that stand for Table 4 (``"T4c"``: the
    no-chattering variant); ``suffix`` marks the claim ids of such a variant.
    """
    b = results["baseline"]
    T = results["tasks"]
    crit = [c for c in results["config"]["criteria"]]
    claims = []

    def add(cid, text, holds, evidence):
        claims.append({"id": cid + suffix, "claim": text, "holds": bool(holds), "evidence": evidence})

    sat, sign = b["sat"]["metrics"], b["sign"]["metrics"]
    ratio = sign["energy_J"] / sat["energy_J"]
    add("C1", "With the non-optimal gains, saturation meets e_wmax < 0.5 mm without chattering, "
        "and sign draws far more energy (paper: 51.2 J against 19.0 J).",
        sat["ew_max_mm"] < DEMAND and sat["chattering_hz"] < 5 and ratio > 1.5,
        f"sat e_wmax {sat['ew_max_mm']:.4f} mm, chattering {sat['chattering_hz']:.1f} reversals/s; "
        f"E_sign/E_sat = {sign['energy_J']:.2f}/{sat['energy_J']:.2f} J = {ratio:.2f} (paper 2.69; "
        "'far more' taken as > 1.5)")

    if "T1" in T and "T2" in T:
        parts, ok = [], True
        for tid, sw in (("T1", "sign"), ("T2", "sat")):
            cols = [s["metrics"]["ew_max_mm"] for s in T[tid]["stages"]]
            comb = T[tid]["metrics"]
            miss = comb["ew_max_mm"] > DEMAND and max(cols[:2]) > DEMAND
            more = comb["energy_J"] > b[sw]["metrics"]["energy_J"]
            ok &= miss and more
            parts.append(f"{sw}: all loops tuned e_wmax {comb['ew_max_mm']:.4f} mm, loop columns "
                         f"{', '.join(f'{c:.4f}' for c in cols)} mm; E {comb['energy_J']:.2f} J vs "
                         f"non-optimal {b[sw]['metrics']['energy_J']:.2f} J")
        helps = T["T2"]["metrics"]["ew_max_mm"] < T["T1"]["metrics"]["ew_max_mm"]
        parts.append(f"saturation {'lowers' if helps else 'does not lower'} e_wmax against sign here")
        add("C2", "Joint-space optimisation (Tables 1-2) does not meet the 0.5 mm demand and raises the "
            "energy; saturation helps only a little there.", ok, "; ".join(parts))

    t3 = [T.get(f"T3-{c}") for c in crit]
    t4 = [T.get(f"{sat_table}-{c}") for c in crit]
    if all(t3) and all(t4):
        ews = {sw: [t["metrics"]["ew_max_mm"] for t in tt] for sw, tt in (("sign", t3), ("sat", t4))}
        es = {sw: [t["metrics"]["energy_J"] for t in tt] for sw, tt in (("sign", t3), ("sat", t4))}
        meets = all(v <= DEMAND for vs in ews.values() for v in vs)
        spread = {sw: (max(ews[sw]) / min(ews[sw]), max(es[sw]) / min(es[sw])) for sw in ews}
        similar = all(a <= 1.5 and e <= 1.5 for a, e in spread.values())
        add("C3", "Tool-space optimisation with shared gains (Tables 3-4) meets the demand for every "
            "criterion, and the four criteria give very similar results.", meets and similar,
            "; ".join(f"{sw}: e_wmax {', '.join(f'{v:.4f}' for v in ews[sw])} mm (max/min "
                      f"{spread[sw][0]:.2f}), E {', '.join(f'{v:.2f}' for v in es[sw])} J (max/min "
                      f"{spread[sw][1]:.2f})" for sw in ews) + "; 'very similar' taken as max/min <= 1.5")

        cut = {sw: [b[sw]["metrics"]["ew_max_mm"] / t["metrics"]["ew_max_mm"] for t in tt]
               for sw, tt in (("sign", t3), ("sat", t4))}
        grow = {sw: [t["metrics"]["energy_J"] / b[sw]["metrics"]["energy_J"] for t in tt]
                for sw, tt in (("sign", t3), ("sat", t4))}
        ok = (min(cut["sign"] + cut["sat"]) > 5 and max(grow["sign"]) < 3
              and all(0.8 <= g <= 1.25 for g in grow["sat"]))
        add("C4", "Against the non-optimal gains, tool-space optimisation cuts e_wmax more than 5 times, "
            "while E grows less than 3 times (sign) or stays about equal (saturation).", ok,
            "; ".join(f"{sw}: e_wmax cut {', '.join(f'{v:.1f}x' for v in cut[sw])}, E ratio "
                      f"{', '.join(f'{v:.2f}' for v in grow[sw])}" for sw in cut)
            + "; 'about equal' taken as 0.8-1.25")

        r_ew = [a["metrics"]["ew_max_mm"] / s["metrics"]["ew_max_mm"] for a, s in zip(t3, t4)]
        r_e = [a["metrics"]["energy_J"] / s["metrics"]["energy_J"] for a, s in zip(t3, t4)]
        ok = 2.0 <= np.mean(r_ew) <= 4.5 and 4.7 <= np.mean(r_e) <= 10.5
        add("C5", "In tool space, saturation instead of sign cuts e_wmax about 3 times and E about 7 times.",
            ok, f"e_wmax sign/sat {', '.join(f'{v:.2f}' for v in r_ew)} (mean {np.mean(r_ew):.2f}); "
            f"E sign/sat {', '.join(f'{v:.2f}' for v in r_e)} (mean {np.mean(r_e):.2f}); "
            "'about' taken as within a factor 1.5 of the paper's 3 and 7")

        t5 = [T.get(f"T5-{c}") for c in crit]
        t6 = [T.get(f"T6-{c}") for c in crit]
        if all(t5) and all(t6):
            cost_shared = sum(t["nfev"] for t in t3 + t4)
            cost_mixed = sum(t["nfev"] for t in t5 + t6)
            time_shared = sum(t["wall_time_s"] for t in t3 + t4)
            time_mixed = sum(t["wall_time_s"] for t in t5 + t6)
            longer = time_mixed > 1.5 * time_shared
            no_better = all(min(x["metrics"]["ew_max_mm"] for x in m) >= 0.9 * min(x["metrics"]["ew_max_mm"] for x in s)
                            for m, s in ((t5, t3), (t6, t4)))
            e_ratio = np.mean([m["metrics"]["energy_J"] / s["metrics"]["energy_J"] for m, s in zip(t6, t4)])
            doubles = 1.5 <= e_ratio <= 3.0
            add("C6", "Per-loop (mixed) optimisation (Tables 5-6) takes much longer, does not improve "
                "tool-tip tracking, and about doubles the energy with saturation.",
                longer and no_better and doubles,
                f"runs simulated mixed/shared {cost_mixed}/{cost_shared}, search time "
                f"{time_mixed:.0f}/{time_shared:.0f} s ({'longer' if longer else 'not 1.5x longer'}); "
                f"best e_wmax mixed vs shared: sign {min(x['metrics']['ew_max_mm'] for x in t5):.4f} vs "
                f"{min(x['metrics']['ew_max_mm'] for x in t3):.4f} mm, sat "
                f"{min(x['metrics']['ew_max_mm'] for x in t6):.4f} vs {min(x['metrics']['ew_max_mm'] for x in t4):.4f} mm "
                f"({'no improvement' if no_better else 'mixed improves'}); E mixed/shared with sat "
                f"{e_ratio:.2f} ('about doubles' taken as 1.5-3)")

            others = [("non-optimal sign", b["sign"]["metrics"]), ("non-optimal sat", b["sat"]["metrics"])]
            others += [("Table 1", T["T1"]["metrics"]), ("Table 2", T["T2"]["metrics"])] if "T1" in T and "T2" in T else []
            others += [(f"Table 3 {c}", t["metrics"]) for c, t in zip(crit, t3)]
            others += [(f"Table 5 {c}", t["metrics"]) for c, t in zip(crit, t5)]
            others += [(f"Table 6 {c}", t["metrics"]) for c, t in zip(crit, t6)]
            best_ew = min(o[1]["ew_max_mm"] for o in others)
            best_e = min(o[1]["energy_J"] for o in others)
            worst_t4_ew = max(t["metrics"]["ew_max_mm"] for t in t4)
            worst_t4_e = max(t["metrics"]["energy_J"] for t in t4)
            ok = worst_t4_ew <= best_ew and worst_t4_e <= best_e * 1.02
            add("C7", "Saturation plus tool-space optimisation gives the best tracking and the lowest "
                "energy, whichever criterion is used.", ok,
                f"Table 4 worst e_wmax {worst_t4_ew:.4f} mm vs best elsewhere {best_ew:.4f} mm "
                f"({min(others, key=lambda o: o[1]['ew_max_mm'])[0]}); Table 4 highest E {worst_t4_e:.2f} J vs "
                f"lowest elsewhere {best_e:.2f} J ({min(others, key=lambda o: o[1]['energy_J'])[0]}); "
                "energy ties within 2 % count as lowest")
    return claims


# ------------------------------------------------------------------ tables
def _baseline_table(b):
    rows = []
    for sw in ("sign", "sat"):
        m = b[sw]["metrics"]
        paper_ew = "< 0.5" if sw == "sat" else None
        rows.append([sw, _cell(m["ew_max_mm"], paper_ew), _cell(m["energy_J"], P.NONOPTIMAL[sw]["energy_J"]),
                     _f(m["ITAE"]), _f(m["chattering_hz"], 3), _f(m["peak_voltage_V"], 3)])
    return _table(["switch", "e_wmax [mm]", "E [J]", "ITAE [m s²]", "chattering [1/s]", "peak U [V]"], rows)


def _joint_table(task, paper):
    stages = task["stages"]
    header = ["", "loop 1", "loop 2", "loop 3", "all loops tuned (ours)"]
    rows = []
    for key, label in (("lam", "λ_i"), ("gamma", "γ_i")):
        row = [label] + [_cell(s["x"][0 if key == "lam" else 1], paper[key][i]) for i, s in enumerate(stages)]
        row.append(", ".join(_f(v) for v in task["controller"][key]))
        rows.append(row)
    for key, label in (("ew_max_mm", "e_wmax [mm]"), ("energy_J", "E [J]")):
        rows.append([label] + [_cell(s["metrics"][key], paper[key][i]) for i, s in enumerate(stages)]
                    + [_f(task["metrics"][key])])
    rows.append(["chattering [1/s]"] + [_f(s["metrics"]["chattering_hz"], 3) for s in stages]
                + [_f(task["metrics"]["chattering_hz"], 3)])
    rows.append(["IAE of e_i [rad s]"] + [_f(s["fun"]) for s in stages] + [""])
    rows.append(["runs simulated"] + [str(s["nfev"]) for s in stages] + [str(task["nfev"])])
    return _table(header, rows)


def _criteria_footer(header, rows, tasks, paper, crit):
    """The rows Tables 3-6 share (results, cost, effort), and the table itself."""
    for key, label in (("ew_max_mm", "e_wmax [mm]"), ("energy_J", "E [J]")):
        rows.append([label] + [_cell(tasks[c]["metrics"][key], paper[c][key]) for c in crit])
    rows.append(["chattering [1/s]"] + [_f(tasks[c]["metrics"]["chattering_hz"], 3) for c in crit])
    rows.append(["criterion value"] + [_f(tasks[c]["fun"]) for c in crit])
    rows.append(["runs simulated"] + [str(tasks[c]["nfev"]) for c in crit])
    rows.append(["search time [s]"] + [f"{tasks[c]['wall_time_s']:.1f}" for c in crit])
    return _table(header, rows) + f"\n\nTable search time {sum(tasks[c]['wall_time_s'] for c in crit):.1f} s (sum over its optimisations)."


def _basin_text(task) -> str:
    b = task.get("basin")
    if not b:
        return "–"
    if not b["better_elsewhere"]:
        return f"no lower point in {b['n_points']}"
    x = ", ".join(f"{v:.3g}" for v in b["grid_best_x"])
    return f"lower at ({x}){', other basin' if b['other_basin'] else ''}"


def _shared_table(tasks, paper, crit):
    header = [""] + list(crit)
    rows = []
    for key, label in (("lam", "λ"), ("gamma", "γ")):
        rows.append([label] + [_cell(tasks[c]["x"][0 if key == "lam" else 1], paper[c][key]) for c in crit])
    rows.append(["on a search bound"] + [", ".join(tasks[c].get("on_bounds") or []) or "no" for c in crit])
    rows.append(["coarse scan of the box"] + [_basin_text(tasks[c]) for c in crit])
    return _criteria_footer(header, rows, tasks, paper, crit)


def _mixed_table(tasks, paper, crit):
    header = [""] + list(crit)
    rows = []
    for i in range(3):
        for key, label in (("lam", f"λ_{i + 1}"), ("gamma", f"γ_{i + 1}")):
            rows.append([label] + [_cell(tasks[c]["controller"][key][i], paper[c][key][i]) for c in crit])
    return _criteria_footer(header, rows, tasks, paper, crit)


# ----------------------------------------------------------------- figures
def _figures(out: Path, results, arm, ref, config) -> list[str]:
    from .plotting import _pyplot, plot_comparison, plot_result

    plt = _pyplot()
    files = []
    sp = config.sample_period  # None: the arm's own digital controller
    base = {sw: simulate(arm, ref, paper_vsc(sw), sample_period=sp) for sw in ("sign", "sat")}
    plot_comparison({f"non-optimal {sw}": r for sw, r in base.items()}, out / "baseline_sign_vs_sat.png")
    files.append("baseline_sign_vs_sat.png")
    for sw, r in base.items():
        save_figure(plot_result(r, label=f"non-optimal {sw}"), out / f"fig3-5_nonoptimal_{sw}.png")
        files.append(f"fig3-5_nonoptimal_{sw}.png")
    T = results["tasks"]
    best = {}
    for table, sw in (("T3", "sign"), ("T4", "sat")):
        key = f"{table}-ITAE"
        if key in T:
            c = T[key]["controller"]
            best[sw] = simulate(arm, ref, VSC(c["lam"], c["gamma"], c["k_sigma"], c["delta"], sw), sample_period=sp)
            save_figure(plot_result(best[sw], label=f"tool-space ITAE optimum {sw}"),
                        out / f"fig3-5_tool_itae_{sw}.png")
            files.append(f"fig3-5_tool_itae_{sw}.png")
    if best:
        plot_comparison({f"tool-space ITAE optimum {sw}": r for sw, r in best.items()},
                        out / "tool_optimum_sign_vs_sat.png")
        files.append("tool_optimum_sign_vs_sat.png")

    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), layout="constrained")
    for ax, table in zip(axes.ravel(), ("T1", "T3", "T5", "T2", "T4", "T6")):
        # T4c (the no-chattering variant) is drawn with Table 4
        for tid, task in T.items():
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
        ax.set(title=f"Table {table[1]} convergence", xlabel="runs simulated",
               ylabel="best criterion / start value")
        ax.legend(fontsize=8)
    save_figure(fig, out / "convergence.png")
    files.append("convergence.png")
    return files


def _on_bounds(tasks: dict) -> dict:
    """Optimisations whose tuned gains lie within 0.5 % of a search bound."""
    out = {}
    for tid, t in tasks.items():
        b = t["settings"]["bounds"]
        hits = []
        for name, value in zip(t["x_names"], t["x"]):
            lo, hi = b["lam" if name.startswith("lam") else "gamma"]
            if value <= lo * 1.005 or value >= hi * 0.995:
                hits.append(f"{name} = {value:.4g}")
        if hits:
            out[tid] = ", ".join(hits)
    return out


def _landscape_section(out: Path, results: dict) -> tuple[list[str], list[str]]:
    """The maps of Tables 3-4 (figures written here) and what they say, in words."""
    from .landscape import CHATTERING_ONSET_HZ, Landscape

    lines, files = [], []
    for table, data in (results.get("landscapes") or {}).items():
        land = Landscape.from_json(data)
        name = f"landscape_{table}_{land.switch}.png"
        save_figure(land.plot("ITAE", title=f"Table {table[1]} ({land.switch}): ITAE of e_w over (λ, γ)"),
                    out / name)
        files.append(name)
        lx, ly = land.argmin("ITAE")
        i, j = int(np.argmin(np.abs(land.x - lx))), int(np.argmin(np.abs(land.y - ly)))
        ch = land.metrics["chattering_max_hz"]
        ew = land.metrics["ew_max_mm"]
        edge = land.min_on_edge("ITAE")
        smooth = [land.x[k] for k in range(len(land.x)) if ch[k, j] <= CHATTERING_ONSET_HZ]
        rough = [land.x[k] for k in range(len(land.x)) if ch[k, j] > CHATTERING_ONSET_HZ]
        if edge:
            words += ("The grid does not bound the optimum: the criterion still falls towards the grid's "
                      "edge, so the map says only that the optimum lies beyond it.")
        elif rough and smooth and max(smooth) < min(rough):
            words += (f"Along γ = {ly:.3g} V the motors run smooth up to λ ≈ {max(smooth):.3g} 1/s and "
                      f"chatter (more than {CHATTERING_ONSET_HZ:g} reversals/s) from λ ≈ {min(rough):.3g} 1/s "
                      "on; the optimum sits at that onset. Beyond it the sampled loops limit-cycle at the "
                      "controller period and the criterion rises again: what bounds the gains is the lag of "
                      "the digital controller (zero-order hold at its sample period) with the drives' "
                      "electrical time constant.")
        elif rough:
            words += (f"Along γ = {ly:.3g} V the busiest motor reverses its voltage more than "
                      f"{CHATTERING_ONSET_HZ:g} times a second for λ in {min(rough):.3g}-{max(rough):.3g} 1/s; "
                      "the criterion rises where the sampled loops limit-cycle, which is what bounds the gains.")
        else:
            words += f"No run along γ = {ly:.3g} V chatters."
        share = float(np.mean(ew <= 0.5))
        words += f" {100 * share:.0f} % of the grid meets e_wmax ≤ 0.5 mm."
        lines += [words, "", f"![{name}]({name})", ""]
    return lines, files


def _sensitivity_section(results: dict) -> list[str]:
    from .study import SENSITIVITY

    T = results["tasks"]
    rows = []
    for name in ["nominal"] + list(SENSITIVITY):
        row = [name]
        for table in ("T4", "T3"):
            t = T.get(f"{table}-ITAE") if name == "nominal" else T.get(f"S-{table}-{name}")
            if t is None:
                row += ["–"] * 4
                continue
            bound = " (on a bound)" if t.get("on_bounds") else ""
            row += [f"{t['x'][0]:.3g}, {t['x'][1]:.3g}{bound}", _f(t["metrics"]["ew_max_mm"]),
                    _f(t["metrics"]["energy_J"]), _f(t["metrics"]["chattering_max_hz"], 3)]
        rows.append(row)
    if all(r[1] == "–" for r in rows[1:]):
        return []
    sim = T.get("T4-ITAE", {}).get("settings", {}).get("simulation", {})
    return ["## Beyond the paper: how the tool-space optima move with the digital controller", "",
            "The ITAE optimum of Tables 3-4 (shared gains, Nelder-Mead from the non-optimal gains) when one "
            "thing of the paper arm changes: the controller period (the plant step kept), the computation "
            "delay, or every drive's electrical time constant τ_e = L/R. Nominal: "
            f"T_s = {sim.get('sample_period', float('nan')) * 1e3:g} ms, delay {sim.get('delay', '?')} samples.", "",
            _table(["variant", "sat λ, γ", "sat e_wmax [mm]", "sat E [J]", "sat chattering [1/s]",
                    "sign λ, γ", "sign e_wmax [mm]", "sign E [J]", "sign chattering [1/s]"], rows), ""]


def write_report(out: Path, results: dict, arm, ref, config) -> Path:
    """Write ``report.md`` and the figures into ``out``."""
    out = Path(out)
    files = _figures(out, results, arm, ref, config)
    T = results["tasks"]
    crit = list(results["config"]["criteria"])
    claims = results.get("claims") or check_claims(results)
    sim = results["baseline"]["sat"]["settings"]
    lines = ["# Reproduction of the VSC criteria study on the paper arm", ""]
    if config.quick:
        lines += ["> **Quick mode**: truncated searches, coarse maps. The numbers show that the "
                  "pipeline works end to end; they are not the study's results.", ""]
    lines += [
        "Produced by `pinvsc paper" + (" --quick" if config.quick else "") + "`. Each cell gives **ours "
        "(paper; ours/paper)**. The arm's parameters are not in the paper; ours are documented and calibrated on the "
        "non-optimal run only (docs/paper-arm.md). Tables 1-6 are validation, not targets.", "",
        f"Settings (the paper arm's digital controller, docs/paper-arm.md): sample period "
        f"{sim['sample_period'] * 1e3:g} ms (zero-order hold), computation delay {sim['delay']} samples, "
        f"Heun + ETD2 plant step {sim['sample_period'] / sim['substeps'] * 1e3:g} ms, horizon "
        f"[0, {sim['horizon']:g}] s, method {config.method}, at most "
        f"{config.maxfev_2d} runs per 2-gain search and {config.maxfev_4d} per 4-gain search, start at the "
        "paper's non-optimal gains (K_σ 0.01, λ 13.74, γ 3.837, δ 0.05), bounds λ ∈ [1, 200], γ ∈ [0.2, 12] V.",
        f"Total wall time {results.get('wall_time_s', float('nan')):.0f} s on "
        f"{results['versions'].get('cpus', '?')} cores (optimisations "
        f"{sum(t['wall_time_s'] for t in T.values()):.0f} s of search time, run in parallel).", "",
        "## Claims", "",
        _table(["claim", "verdict", "our figures"],
               [[f"**{c['id']}** {c['claim']}", "holds" if c["holds"] else "**does not hold**", c["evidence"]]
                for c in claims]), "",
        "## Non-optimal gains (all loops)", "", _baseline_table(results["baseline"]), "",
    ]
    for tid, title, paper in (("T1", "Table 1: joint space, IAE of e_i, sign", P.TABLE1),
                              ("T2", "Table 2: joint space, IAE of e_i, saturation", P.TABLE2)):
        if tid in T:
            lines += [f"## {title}", "",
                      "Loop i's (λ_i, γ_i) minimise the IAE of its own motor error e_i. Column i is the arm "
                      "run with loop i at that optimum and the other loops at the non-optimal gains; the "
                      "last column has every loop at its own optimum.", "",
                      _joint_table(T[tid], paper), "",
                      f"Search time {T[tid]['wall_time_s']:.1f} s.", ""]
    for table, title, paper in (("T3", "Table 3: tool space, shared gains, sign", P.TABLE3),
                                ("T4", "Table 4: tool space, shared gains, saturation", P.TABLE4)):
        tasks = {c: T.get(f"{table}-{c}") for c in crit}
        if all(tasks.values()):
            lines += [f"## {title}", "", "One λ and one γ for all loops, minimising the criterion of e_w.", "",
                      _shared_table(tasks, paper, crit), ""]
    for table, title, paper in (("T5", "Table 5: loops 1-2 tool space, loop 3 joint space, sign", P.TABLE5),
                                ("T6", "Table 6: loops 1-2 tool space, loop 3 joint space, saturation", P.TABLE6)):
        tasks = {c: T.get(f"{table}-{c}") for c in crit}
        if all(tasks.values()):
            lines += [f"## {title}", "",
                      "Loop 3 keeps its joint-space IAE optimum (Table " + ("1" if table == "T5" else "2")
                      + "); (λ_1, γ_1, λ_2, γ_2) minimise the criterion of e_w.", "",
                      _mixed_table(tasks, paper, crit), ""]
    tasks_c = {c: T.get(f"T4c-{c}") for c in crit}
    if all(tasks_c.values()):
        lines += ["## Beyond the paper: Table 4 with a no-chattering constraint", "",
                  "Table 4 again, with the constraint that no motor's voltage reverses sign more than "
                  "5 times per second (`optimize(chattering_limit=5)`), as the paper's saturation "
                  "results show no chattering. The claims that rest on Table 4, re-checked with it "
                  "(marked *), follow.", "",
                  _shared_table(tasks_c, P.TABLE4, crit), ""]
        alt = results.get("claims_no_chattering") or []
        if alt:
            lines += [_table(["claim", "verdict", "our figures"],
                             [[f"**{c['id']}** {c['claim']}", "holds" if c["holds"] else "**does not hold**",
                               c["evidence"]] for c in alt]), ""]
    land_lines, land_files = _landscape_section(out, results)
    if land_lines:
        lines += ["## Where the tool-space optimum sits", "",
                  "The ITAE of e_w over a grid of shared gains, sign and saturation: log colour, the "
                  "0.5 mm contour of e_wmax (cyan), the chattering onset (red dashes), the non-optimal "
                  "gains, our optimum and the paper's.", ""] + land_lines
    lines += _sensitivity_section(results)
    on_bound = _on_bounds({k: v for k, v in T.items()})
    if on_bound:
        lines += ["## Optima on the search bounds", "",
                  "These optima lie on a bound of the search box (λ ∈ [1, 200], γ ∈ [0.2, 12] V): the "
                  "criterion still falls beyond it on our arm.", "",
                  _table(["optimisation", "gains on a bound"], [[k, v] for k, v in on_bound.items()]), ""]
    lines += ["## Figures", ""] + [f"![{f}]({f})" for f in files] + ["",
              "## Versions", "", _table(["package", "version"], [[k, str(v)] for k, v in results["versions"].items()]), ""]
    return write_text(out / "report.md", "\n".join(lines))
