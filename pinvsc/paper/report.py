"""The study report: the paper's tables with our numbers beside them, the
claims C1-C7 with verdicts computed from our numbers, and the figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pinvsc.paper.feedforward import feedforward_section
from pinvsc.paper.report_sections import (PARETO_FIGURE, ROBUSTNESS_FIGURE, pareto_section, robustness_section,
                                         timings_line)
from pinvsc.paper import data as P
from pinvsc.paper.bands import band_note, band_text, stored_band
from pinvsc.sim.acceptance import CHATTERING_HZ, DEMAND_MM
from pinvsc.paper.claims import check_claims
from pinvsc.paper.config import SENSITIVITY
from pinvsc.paper.figures import landscape_figure_name
from pinvsc.io import write_text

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


def _banded(results, key, metric, cell: str) -> str:
    """``cell`` and, when ``results`` hold a band of run ``key``, ``"· band median [p10-p90]"`` of ``metric``."""
    q = stored_band(results, key, metric) if results is not None and key is not None else None
    return f"{cell} · band {band_text(q)}" if q else cell


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


# ------------------------------------------------------------------ tables
def _baseline_table(results):
    rows = []
    for sw in ("sign", "sat"):
        m = results["baseline"][sw]["metrics"]
        paper_ew = P.NONOPTIMAL[sw]["ew_max_mm"]  # implied by Tables 1-2, column 3 (docs/paper-arm.md)
        key = f"baseline/{sw}"
        rows.append([sw, _banded(results, key, "ew_max_mm", _cell(m["ew_max_mm"], paper_ew)),
                     _banded(results, key, "energy_J", _cell(m["energy_J"], P.NONOPTIMAL[sw]["energy_J"])),
                     _f(m["ITAE"]), _f(m["chattering_hz"], 3), _f(m["peak_voltage_V"], 3)])
    return (_table(["switch", "e_wmax [mm]", "E [J]", "ITAE [m s²]", "chattering [1/s]", "peak U [V]"], rows)
            + "\n\nThe paper's e_wmax here is the one its Tables 1-2 imply: their column 3 tunes loop 3 alone (the "
            "tool roll, which cannot move the tool tip) with loops 1-2 at these gains, so column 3's e_wmax is this "
            f"run's; the paper's text says only \"below {P.NONOPTIMAL['sat']['ew_max_mm_below']:g} mm\" "
            "(docs/paper-arm.md, \"The column-3 argument\"). Voltage headroom: the saturation run's peak |U| is "
            f"{results['baseline']['sat']['metrics']['peak_voltage_V'] / P.NONOPTIMAL['gains']['gamma']:.3f} γ "
            "(γ_need/γ; near or above 1 the boundary layer saturates and e_wmax falls steeply with λ: the headroom "
            "mechanism, docs/study.md).")


def _arm_line(config) -> list[str]:
    """Which description of the paper arm the study ran on, when it is not the bundled one."""
    if not getattr(config, "urdf", None):
        return []
    return [f"**Arm: `{config.urdf}`** (SHA-256 {config.urdf_sha256[:12]}…), not the bundled paper arm "
            "(`pinvsc paper --urdf`).", ""]


def _joint_table(task, paper, results=None, tid=None):
    stages = task["stages"]
    header = ["", "loop 1", "loop 2", "loop 3", "all loops tuned (ours)"]
    rows = []
    for key, label in (("lam", "λ_i"), ("gamma", "γ_i")):
        row = [label] + [_cell(s["x"][0 if key == "lam" else 1], paper[key][i]) for i, s in enumerate(stages)]
        row.append(", ".join(_f(v) for v in task["controller"][key]))
        rows.append(row)
    for key, label in (("ew_max_mm", "e_wmax [mm]"), ("energy_J", "E [J]")):
        rows.append([label] + [_banded(results, f"{tid}/{i + 1}", key, _cell(s["metrics"][key], paper[key][i]))
                               for i, s in enumerate(stages)]
                    + [_banded(results, tid, key, _f(task["metrics"][key]))])
    rows.append(["chattering [1/s]"] + [_f(s["metrics"]["chattering_hz"], 3) for s in stages]
                + [_f(task["metrics"]["chattering_hz"], 3)])
    rows.append(["IAE of e_i [rad s]"] + [_f(s["fun"]) for s in stages] + [""])
    rows.append(["runs simulated"] + [str(s["nfev"]) for s in stages] + [str(task["nfev"])])
    return _table(header, rows)


def _criteria_footer(header, rows, tasks, paper, crit, results=None, table=None):
    """The rows Tables 3-6 share (results, cost, effort), and the table itself; a cell of a run with a
    band in ``results`` (task ``table-criterion``) shows it."""
    for key, label in (("ew_max_mm", "e_wmax [mm]"), ("energy_J", "E [J]")):
        rows.append([label] + [_banded(results, table and f"{table}-{c}", key,
                                       _cell(tasks[c]["metrics"][key], paper[c][key])) for c in crit])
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


def _shared_table(tasks, paper, crit, results=None, table=None):
    header = [""] + list(crit)
    rows = []
    for key, label in (("lam", "λ"), ("gamma", "γ")):
        rows.append([label] + [_cell(tasks[c]["x"][0 if key == "lam" else 1], paper[c][key]) for c in crit])
    rows.append(["on a search bound"] + [", ".join(tasks[c].get("on_bounds") or []) or "no" for c in crit])
    rows.append(["coarse scan of the box"] + [_basin_text(tasks[c]) for c in crit])
    return _criteria_footer(header, rows, tasks, paper, crit, results, table)


def _mixed_table(tasks, paper, crit, results=None, table=None):
    header = [""] + list(crit)
    rows = []
    for i in range(3):
        for key, label in (("lam", f"λ_{i + 1}"), ("gamma", f"γ_{i + 1}")):
            rows.append([label] + [_cell(tasks[c]["controller"][key][i], paper[c][key][i]) for c in crit])
    return _criteria_footer(header, rows, tasks, paper, crit, results, table)


def _on_bounds(tasks: dict) -> dict:
    """Optimisations whose tuned values lie on a search bound (as ``optimize`` reported them)."""
    out = {}
    for tid, t in tasks.items():
        hits = [f"{name} = {value:.4g}" for name, value in zip(t["x_names"], t["x"]) if name in (t.get("on_bounds") or [])]
        if hits:
            out[tid] = ", ".join(hits)
    return out


def _landscape_section(results: dict) -> list[str]:
    """What the maps of Tables 3-4 say, in words, with their figures."""
    from pinvsc.analyses.gain_map import Landscape

    lines = []
    for table, data in (results.get("landscapes") or {}).items():
        land = Landscape.from_json(data)
        name = landscape_figure_name(table, land.switch)
        lx, ly = land.argmin("ITAE")
        i, j = int(np.argmin(np.abs(land.x - lx))), int(np.argmin(np.abs(land.y - ly)))
        ch = land.metrics["chattering_max_hz"]
        ew = land.metrics["ew_max_mm"]
        edge = land.min_on_edge("ITAE")
        smooth = [land.x[k] for k in range(len(land.x)) if ch[k, j] <= CHATTERING_HZ]
        rough = [land.x[k] for k in range(len(land.x)) if ch[k, j] > CHATTERING_HZ]
        words = (f"**Table {table[1]} ({land.switch})**: over λ ∈ [{land.x[0]:.3g}, {land.x[-1]:.3g}] 1/s × "
                 f"γ ∈ [{land.y[0]:.3g}, {land.y[-1]:.3g}] V ({land.x.size * land.y.size} runs, one batched "
                 f"call, {land.wall_time:.1f} s), the smallest ITAE lies at λ = {lx:.3g}, γ = {ly:.3g} V, "
                 + ("**on the edge of the grid**" if edge else "inside the grid")
                 + f", with e_wmax {ew[i, j]:.4f} mm, E {land.metrics['energy_J'][i, j]:.2f} J and the "
                 f"busiest motor reversing its voltage {ch[i, j]:.0f} times a second. ")
        if edge:
            words += ("The grid does not bound the optimum: the criterion still falls towards the grid's "
                      "edge, so the map says only that the optimum lies beyond it.")
        elif rough and smooth and max(smooth) < min(rough):
            words += (f"Along γ = {ly:.3g} V the motors run smooth up to λ ≈ {max(smooth):.3g} 1/s and "
                      f"chatter (more than {CHATTERING_HZ:g} reversals/s) from λ ≈ {min(rough):.3g} 1/s "
                      "on; the optimum sits at that onset. Beyond it the sampled loops limit-cycle at the "
                      "controller period and the criterion rises again: what bounds the gains is the lag of "
                      "the digital controller (zero-order hold at its sample period) with the drives' "
                      "electrical time constant.")
        elif rough and not smooth and land.switch == "sign":
            words += ("Sign control reverses the voltage at the scale of the sample period everywhere on the "
                      "grid (that is the law), and the minimum is still interior: beyond it the limit cycle "
                      "of the sampled loops grows with the gains and the criterion rises again.")
        elif rough:
            words += (f"Along γ = {ly:.3g} V the busiest motor reverses its voltage more than "
                      f"{CHATTERING_HZ:g} times a second for λ in {min(rough):.3g}-{max(rough):.3g} 1/s; "
                      "the criterion rises where the sampled loops limit-cycle, which is what bounds the gains.")
        else:
            words += f"No run along γ = {ly:.3g} V chatters."
        share = float(np.mean(ew <= DEMAND_MM))
        words += f" {100 * share:.0f} % of the grid meets e_wmax ≤ {DEMAND_MM:g} mm."
        lines += [words, "", f"![{name}]({name})", ""]
    return lines


def _sensitivity_section(results: dict) -> list[str]:
    T = results["tasks"]
    rows = []
    for name in ["nominal"] + list(SENSITIVITY):
        row = [name]
        for table in ("T4", "T3"):
            tid = f"{table}-ITAE" if name == "nominal" else f"S-{table}-{name}"
            t = T.get(tid)
            if t is None:
                row += ["–"] * 4
                continue
            bound = " (on a bound)" if t.get("on_bounds") else ""
            row += [f"{t['x'][0]:.3g}, {t['x'][1]:.3g}{bound}",
                    _banded(results, tid, "ew_max_mm", _f(t["metrics"]["ew_max_mm"])),
                    _banded(results, tid, "energy_J", _f(t["metrics"]["energy_J"])),
                    _f(t["metrics"]["chattering_max_hz"], 3)]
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


def _super_twisting_section(results: dict) -> list[str]:
    T = results["tasks"]
    sta = T.get("STA-ITAE")
    rows = []
    for label, tid in (("VSC, sign (Table 3)", "T3-ITAE"), ("VSC, saturation (Table 4)", "T4-ITAE"),
                       ("super-twisting", "STA-ITAE")):
        t = T.get(tid)
        if t is None:
            continue
        gains = ", ".join(f"{n} {v:.4g}" for n, v in zip(t["x_names"], t["x"]))
        m = t["metrics"]
        rows.append([label, gains, _banded(results, tid, "ew_max_mm", _f(m["ew_max_mm"])),
                     _banded(results, tid, "energy_J", _f(m["energy_J"])), _f(m["chattering_max_hz"], 3),
                     _f(t["fun"]), ", ".join(t.get("on_bounds") or []) or "no"])
    if sta is None or len(rows) < 3:
        return []
    sat = T["T4-ITAE"]["metrics"]
    m = sta["metrics"]
    better = m["ew_max_mm"] < sat["ew_max_mm"]
    calmer = m["chattering_max_hz"] <= sat["chattering_max_hz"]
    figures = (f"e_wmax {m['ew_max_mm']:.4f} against {sat['ew_max_mm']:.4f} mm, chattering "
               f"{m['chattering_max_hz']:.3g} against {sat['chattering_max_hz']:.3g} reversals/s, E "
               f"{m['energy_J']:.2f} against {sat['energy_J']:.2f} J")
    if better and calmer:
        verdict = f"Super-twisting tracks better than saturation with no more chattering: {figures}."
    else:
        verdict = (f"Super-twisting does **not** track better than saturation with no more chattering "
                   f"here: {figures}.")
    return ["## Beyond the paper: super-twisting against sign and saturation", "",
            "The second-order sliding-mode (super-twisting) law on the same σ, "
            "`U = α√|σ| sgn σ + z + K_σλė`, `ż = β sgn σ` (continuous control, no boundary layer; "
            "`pinvsc.SuperTwisting`), with (λ, α, β) shared by all loops and tuned on the ITAE of e_w "
            "(Nelder-Mead from λ 13.74, α 2 V, β 20 V/s), beside the Table 3-4 ITAE optima.", "",
            _table(["controller", "tuned gains", "e_wmax [mm]", "E [J]", "chattering [1/s]", "ITAE",
                    "on a bound"], rows), "", verdict, ""]


def _claims_table(claims) -> str:
    """Our verdicts beside the verdicts on the paper's own numbers (:mod:`pinvsc.paper.own`, same thresholds)."""
    from pinvsc.paper.own import claims_on_paper

    own = {c["id"]: c["verdict"] for c in claims_on_paper()}
    return _table(["claim", "verdict", "on the paper's own numbers", "our figures"],
                  [[f"**{c['id']}** {c['claim']}", "holds" if c["holds"] else "**does not hold**",
                    own.get(c["id"].rstrip("*"), "–"), c["evidence"]] for c in claims])


def _head(results: dict, config) -> list[str]:
    T = results["tasks"]
    sim = results["baseline"]["sat"]["settings"]
    lines = ["# Reproduction of the VSC criteria study on the paper arm", ""]
    if config.quick:
        lines += ["> **Quick mode**: truncated searches, coarse maps. The numbers show that the "
                  "pipeline works end to end; they are not the study's results.", ""]
    return lines + [
        "Produced by `pinvsc paper" + (" --quick" if config.quick else "") + "`. Each cell gives **ours "
        "(paper; ours/paper)**. The arm's parameters are not in the paper; ours are documented and calibrated "
        "on the non-optimal run only (docs/paper-arm.md). Tables 1-6 are validation, not targets."
        + (" " + band_note(results) if band_note(results) else ""), "", *_arm_line(config),
        f"Settings (the paper arm's digital controller, docs/paper-arm.md): sample period "
        f"{sim['sample_period'] * 1e3:g} ms (zero-order hold), computation delay {sim['delay']} samples, "
        f"Heun + ETD2 plant step {sim['sample_period'] / sim['substeps'] * 1e3:g} ms, horizon "
        f"[0, {sim['horizon']:g}] s, method {config.method}, at most "
        f"{config.maxfev_2d} runs per 2-gain search and {config.maxfev_4d} per 4-gain search, start at the "
        "paper's non-optimal gains (K_σ 0.01, λ 13.74, γ 3.837, δ 0.05), bounds λ ∈ [1, 200], γ ∈ [0.2, 12] V.",
        f"Total wall time {results.get('wall_time_s', float('nan')):.0f} s on "
        f"{results['versions'].get('cpus', '?')} cores (optimisations "
        f"{sum(t['wall_time_s'] for t in T.values()):.0f} s of search time, run in parallel). "
        + timings_line(results), "",
        "## Claims", "", "Each verdict is computed from our numbers; beside it, the same test on the paper's own "
        "Tables 1-6 and non-optimal figures (the e_wmax its Tables 1-2 imply; its columns 1-2 stand in for the "
        "all-loops run it does not print; C6's run counts are not in its tables): what the paper's numbers "
        "support by themselves (docs/study.md).", "",
        _claims_table(results.get("claims") or check_claims(results)), "",
        "## Non-optimal gains (all loops)", "", _baseline_table(results), ""]


def _paper_tables(results: dict) -> list[str]:
    T = results["tasks"]
    crit = list(results["config"]["criteria"])
    lines = []
    for tid, title, paper in (("T1", "Table 1: joint space, IAE of e_i, sign", P.TABLE1),
                              ("T2", "Table 2: joint space, IAE of e_i, saturation", P.TABLE2)):
        if tid in T:
            lines += [f"## {title}", "",
                      "Loop i's (λ_i, γ_i) minimise the IAE of its own motor error e_i. Column i is the arm "
                      "run with loop i at that optimum and the other loops at the non-optimal gains; the "
                      "last column has every loop at its own optimum.", "",
                      _joint_table(T[tid], paper, results, tid), "", f"Search time {T[tid]['wall_time_s']:.1f} s.", ""]
    for table, title, paper, fmt, intro in (
            ("T3", "Table 3: tool space, shared gains, sign", P.TABLE3, _shared_table, "One λ and one γ for all loops, minimising the criterion of e_w."),
            ("T4", "Table 4: tool space, shared gains, saturation", P.TABLE4, _shared_table, "One λ and one γ for all loops, minimising the criterion of e_w."),
            ("T5", "Table 5: loops 1-2 tool space, loop 3 joint space, sign", P.TABLE5, _mixed_table,
             "Loop 3 keeps its joint-space IAE optimum (Table 1); (λ_1, γ_1, λ_2, γ_2) minimise the criterion of e_w."),
            ("T6", "Table 6: loops 1-2 tool space, loop 3 joint space, saturation", P.TABLE6, _mixed_table,
             "Loop 3 keeps its joint-space IAE optimum (Table 2); (λ_1, γ_1, λ_2, γ_2) minimise the criterion of e_w.")):
        tasks = {c: T.get(f"{table}-{c}") for c in crit}
        if all(tasks.values()):
            lines += [f"## {title}", "", intro, "", fmt(tasks, paper, crit, results, table), ""]
    return lines


def _beyond_the_paper(results: dict) -> list[str]:
    T = results["tasks"]
    crit = list(results["config"]["criteria"])
    lines = []
    tasks_c = {c: T.get(f"T4c-{c}") for c in crit}
    if all(tasks_c.values()):
        lines += ["## Beyond the paper: Table 4 with a no-chattering constraint", "",
                  "Table 4 again, with the constraint that no motor's voltage reverses sign more than "
                  f"{CHATTERING_HZ:g} times per second (`optimize(constraints={{'chattering_max_hz': {CHATTERING_HZ:g}}})`), "
                  "as the "
                  "paper's saturation "
                  "results show no chattering. The claims that rest on Table 4, re-checked with it "
                  "(marked *), follow.", "", _shared_table(tasks_c, P.TABLE4, crit, results, "T4c"), ""]
        if results.get("claims_no_chattering"):
            lines += [_claims_table(results["claims_no_chattering"]), ""]
    land_lines = _landscape_section(results)
    if land_lines:
        lines += ["## Where the tool-space optimum sits", "",
                  "The ITAE of e_w over a grid of shared gains, sign and saturation: log colour, the "
                  f"{DEMAND_MM:g} mm contour of e_wmax (cyan), the chattering onset (red dashes), the non-optimal "
                  "gains, our optimum and the paper's.", ""] + land_lines
    return (lines + _sensitivity_section(results) + _super_twisting_section(results)
            + _robustness_lines(results) + pareto_section(results) + feedforward_section(results))


def _robustness_lines(results: dict) -> list[str]:
    """The robustness section, with the nominal-plant band of the sign controller (T3-ITAE) under its table."""
    lines = robustness_section(results)
    ew, e = stored_band(results, "T3-ITAE", "ew_max_mm"), stored_band(results, "T3-ITAE", "energy_J")
    if lines and ew and e:
        at = next(i for i, line in enumerate(lines) if line.startswith("![")) - 1
        own = results["tasks"]["T3-ITAE"]["metrics"]
        note = (f"The sign row is one ill-conditioned run per plant: on the nominal plant, its T3-ITAE optimum's "
                f"e_wmax band is {band_text(ew)} mm and its E band {band_text(e)} J (own numbers "
                f"{_f(own['ew_max_mm'])} mm, {_f(own['energy_J'])} J).")
        lines[at:at] = ["", note]
    return lines


def write_report(out: Path, results: dict, config) -> Path:
    """Write ``report.md`` into ``out``: formatting only, over the stored results
    (the figures the study made are listed in ``results["figures"]``)."""
    out = Path(out)
    files = [f for f in results.get("figures", []) if not f.startswith("landscape_")
             and f not in (ROBUSTNESS_FIGURE, PARETO_FIGURE)]
    lines = _head(results, config) + _paper_tables(results) + _beyond_the_paper(results)
    on_bound = _on_bounds(results["tasks"])
    if on_bound:
        lines += ["## Optima on the search bounds", "",
                  "These optima lie on a bound of their search box (`optimize` says so in `on_bounds` "
                  "and its message): the criterion still falls beyond the box there.", "",
                  _table(["optimisation", "gains on a bound"], [[k, v] for k, v in on_bound.items()]), ""]
    lines += ["## Figures", ""] + [f"![{f}]({f})" for f in files] + [
        "", "## Versions", "", _table(["package", "version"], [[k, str(v)] for k, v in results["versions"].items()]), ""]
    return write_text(out / "report.md", "\n".join(lines))
