"""The study's section beyond the paper: what the arm's model as feedforward does on the paper arm.

The paper's laws have no model: every volt comes from the error. pinvsc can
add the nominal model's voltage along the reference (:mod:`pinvsc.sim.feedforward`).
This section runs the saturation VSC at the non-optimal gains and at the
Table 4 / 4c ITAE optima with each feedforward mode, tunes Table 4's ITAE
problem again with the model's feedforward on (the same search, from the
same start), and meets the robustness section's perturbed plants with the
model kept nominal (what model error costs). Tables 1-6 and the claims
never use it: the paper has no feedforward.
"""

from __future__ import annotations

from pinvsc.control import VSC, from_description, paper_vsc
from pinvsc.paper.report_sections import fmt as _fmt
from pinvsc.sim.feedforward import FEEDFORWARDS

KEPT = ("ew_max_mm", "ew_end_mm", "energy_J", "ITAE", "chattering_max_hz", "peak_voltage_V")


def _metrics(arm, ref, controller, settings) -> dict:
    from pinvsc.sim.loop import simulate

    m = simulate(arm, ref, controller, settings, record="metrics").metrics()
    return {k: m[k] for k in KEPT}


def feedforward_runs(config, arm, ref, tasks: dict, log, settings=None) -> dict:
    """The section's data: runs per (gains, mode), the re-tuned optimum and the robustness figures."""
    from pinvsc.analyses.monte_carlo import Perturbations, robustness
    from pinvsc.paper.config import MODEL_ERROR
    from pinvsc.sim.settings import CHATTERING_BAND
    from pinvsc.tuning.search import optimize

    # beyond the paper: chattering counted as pinvsc does elsewhere, across +-1 % U_max (with the paper's
    # "any change of sign", a feedback voltage of microvolts around zero would count)
    base = (settings if settings is not None else arm.sim_settings).replace(chattering_band=CHATTERING_BAND)
    gains = {"non-optimal": paper_vsc("sat")}
    gains.update({f"{t}-ITAE optimum": from_description(tasks[f"{t}-ITAE"]["controller"])
                  for t in ("T4", "T4c") if f"{t}-ITAE" in tasks})
    runs = {name: {mode: _metrics(arm, ref, ctl, base.replace(feedforward=mode)) for mode in FEEDFORWARDS}
            for name, ctl in gains.items()}
    model = base.replace(feedforward="model")
    opt = optimize(arm, ref, VSC(switch="sat"), criterion="ITAE", space="tool", layout="shared",
                   default_constraints=False, settings=model,
                   options={"seed": config.seed, "maxiter": config.maxfev_2d, "basin_check": 0,
                            "progress": False})
    tuned = {"x": [float(v) for v in opt.x], "x_names": list(opt.x_names), "nfev": int(opt.nfev),
             "on_bounds": list(opt.on_bounds), "message": str(opt.message),
             "controller": opt.controller.describe(), "metrics": {k: opt.metrics[k] for k in KEPT}}
    log(f"  feedforward: T4-ITAE re-tuned with the model's feedforward: e_wmax {opt.metrics['ew_max_mm']:.4g} mm, "
        f"E {opt.metrics['energy_J']:.4g} J ({opt.nfev} runs)")
    rob = {}
    if config.robustness_samples > 0 and "T4-ITAE optimum" in gains:
        p = Perturbations(payload=0.0, payload_frame="wrist_mass", **MODEL_ERROR)
        for name, ctl, st in (("T4-ITAE optimum, no feedforward", gains["T4-ITAE optimum"], base),
                              ("re-tuned, model feedforward", opt.controller, model)):
            r = robustness(arm, ref, {"sat": ctl}, p, n=config.robustness_samples, seed=config.seed,
                           progress=False, settings=st)
            s = r.summary["sat"]
            rob[name] = {"share_meeting_demand": s["share_meeting_demand"], "ew_max_mm_p5_p50_p95":
                         s["ew_max_mm_p5_p50_p95"], "n": len(r.samples)}
    return {"runs": runs, "tuned": tuned, "robustness": rob, "perturbations": dict(MODEL_ERROR)}


def feedforward_section(results: dict) -> list[str]:
    """The report's lines for :func:`feedforward_runs`' data (none when the study has no such section)."""
    ff = results.get("feedforward")
    if not ff:
        return []
    rows = []
    for name, modes in ff["runs"].items():
        for mode, m in modes.items():
            rows.append([name, mode, _fmt(m["ew_max_mm"]), _fmt(m["ew_end_mm"]), _fmt(m["energy_J"]),
                         _fmt(m["ITAE"]), _fmt(m["chattering_max_hz"], 3)])
    t = ff["tuned"]
    m = t["metrics"]
    rows.append(["T4-ITAE re-tuned with it: " + ", ".join(f"{k} = {v:.4g}" for k, v in zip(t["x_names"], t["x"]))
                 + (f" (on a bound: {', '.join(t['on_bounds'])})" if t["on_bounds"] else ""), "model",
                 _fmt(m["ew_max_mm"]), _fmt(m["ew_end_mm"]), _fmt(m["energy_J"]), _fmt(m["ITAE"]),
                 _fmt(m["chattering_max_hz"], 3)])
    head = ["saturation VSC gains", "feedforward", "e_wmax [mm]", "end error [mm]", "E [J]", "ITAE [m s^2]",
            "chattering [1/s]"]
    table = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]
    lines = ["## The model as feedforward (beyond the paper)", "",
             "The paper's laws take every volt from the error. `[simulation] feedforward` adds the nominal "
             "model's armature voltage along the reference (`gravity`: the holding voltage alone; `model`: "
             "RNEA with N²J_m and friction through each drive's R, L and K_e, docs/simulation.md, "
             "\"Feedforward\"), and the law corrects the rest. Tables 1-6 and the claims above never use it. "
             "Chattering here counts swings of the feedback voltage across ±1 % of U_max (pinvsc's default "
             "everywhere but the paper's tables, which count every change of sign).",
             "", *table, ""]
    if ff.get("robustness"):
        err = ff["perturbations"]
        rows = [[name, f"{r['share_meeting_demand']:.0%}", _fmt(r["ew_max_mm_p5_p50_p95"][1]),
                 _fmt(r["ew_max_mm_p5_p50_p95"][2])] for name, r in ff["robustness"].items()]
        lines += [f"Over {next(iter(ff['robustness'].values()))['n']} perturbed plants (link masses, friction, "
                  f"motor constants within ±{err['link_mass']:.0%}, ±{err['friction']:.0%}, ±{err['motor']:.0%}; "
                  "the robustness section's, no payload) the feedforward stays the nominal model's: "
                  "what model error costs.", "",
                  "| gains | within 0.5 mm | e_wmax median [mm] | e_wmax p95 [mm] |", "|---|---|---|---|",
                  *["| " + " | ".join(r) + " |" for r in rows], ""]
    return lines
