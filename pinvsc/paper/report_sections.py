"""The study report's sections on robustness and on the error-energy trade-off (beyond the paper).

The paper makes no numeric robustness claim and trades error against
energy by hand, so these sections report figures, not verdicts.
"""

from __future__ import annotations

import numpy as np

ROBUSTNESS_FIGURE = "robustness.png"
PARETO_FIGURE = "pareto_sat.png"


def fmt(v, digits: int = 4) -> str:
    """A report cell: ``digits`` significant digits, "-" for a missing or infinite value."""
    return "-" if v is None or not np.isfinite(v) else f"{v:.{digits}g}"


_fmt = fmt


def robustness_section(results: dict) -> list[str]:
    rob = results.get("robustness") or {}
    if not rob:
        return []
    levels = list(rob)
    first = rob[levels[0]]
    names = list(first["summary"])
    n = len(first["samples"])
    err = first["perturbations"]
    rows = []
    for name in names:
        row = [name]
        for lv in levels:
            s = rob[lv]["summary"][name]
            q = s["ew_max_mm_p5_p50_p95"]
            row.append(f"{s['share_meeting_demand']:.0%}, {_fmt(q[1] if q else None)} / {_fmt(q[2] if q else None)}"
                       + (f", {s['diverged']} diverged" if s["diverged"] else ""))
        rows.append(row)
    header = ["controller (at its tool-space ITAE optimum)"] + [f"payload +{float(lv):.0%} m_3" for lv in levels]
    table = "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                      + ["| " + " | ".join(r) + " |" for r in rows])
    return ["## Robustness (beyond the paper)", "",
            f"Each controller keeps the gains tuned on the nominal arm and meets {n} perturbed plants per "
            f"payload level (seeded, the same plants for every controller): the wrist mass m_3 plus the "
            f"payload, and every link mass, friction coefficient and motor constant (K_t, K_e, R) drawn "
            f"within ±{err['link_mass']:.0%}, ±{err['friction']:.0%}, ±{err['motor']:.0%}. Cells: share of "
            "plants within the 0.5 mm demand, then the median / 95th percentile of e_wmax [mm]. "
            "`pinvsc robustness` runs the same for any scenario.", "", table, "",
            f"![{ROBUSTNESS_FIGURE}]({ROBUSTNESS_FIGURE})", ""]


def pareto_section(results: dict) -> list[str]:
    front = results.get("pareto")
    if not front:
        return []
    fp = [front["points"][i] for i in front["front"]]
    rows = [[_fmt(p["energy_J"]), _fmt(p["ew_max_mm"]), ", ".join(f"{k} = {v:.4g}" for k, v in p["x"].items()),
             p["source"]] for p in fp]
    marks = [[name, _fmt(p["energy_J"]), _fmt(p["ew_max_mm"]),
              "on the front" if p in fp else "dominated"] for name, p in front["marks"].items()]
    tab = lambda h, rs: "\n".join(["| " + " | ".join(h) + " |", "|" + "---|" * len(h)]  # noqa: E731
                                  + ["| " + " | ".join(r) + " |" for r in rs])
    return ["## Error against energy (beyond the paper)", "",
            "The e_wmax-E Pareto front of the saturation VSC's shared (λ, γ): the smallest e_wmax for each "
            "energy budget (an ε-constraint sweep of Nelder-Mead searches), over a coarse scan of the box; "
            "the front is the candidates no other beats in both (`pinvsc pareto`).", "",
            tab(["E [J]", "e_wmax [mm]", "gains", "found by"], rows), "",
            tab(["marked", "E [J]", "e_wmax [mm]", "against the front"], marks), "",
            f"![{PARETO_FIGURE}]({PARETO_FIGURE})", ""]


def timings_line(results: dict) -> str:
    """Where this run's wall time went, section by section (``results["timings"]``; empty when absent,
    e.g. every section was resumed)."""
    parts = []
    for name, t in (results.get("timings") or {}).items():
        runs = t.get("runs")
        parts.append(f"{name} {t['seconds']:.1f} s" + (f" ({runs} runs, {runs / max(t['seconds'], 1e-9):.0f} runs/s)"
                                                      if runs else ""))
    return ("Time by section (this run): " + ", ".join(parts) + ".") if parts else ""
