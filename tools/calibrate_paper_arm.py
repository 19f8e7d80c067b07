#!/usr/bin/env python
"""Calibrate the paper arm's drives on the paper's non-optimal figures, as its tables imply them.

Targets (NOTES.md, non-optimal gains K_sigma 0.01, lambda 13.74, gamma 3.837,
delta 0.05 in all loops, i.e. ``paper_vsc``), and ONLY these (the lambda,
gamma, e_wmax and E of Tables 1-6 are validation, never targets):

* e_wmax of the non-optimal run: 0.0965 mm with saturation and 0.1274 mm with
  sign, within 15 %. The paper prints them in Tables 1-2, column 3: that
  column tunes loop 3 only (the tool roll, which by eq. (15) cannot move the
  tool tip) and leaves loops 1-2 at the non-optimal gains, so its e_wmax is
  the non-optimal run's (docs/paper-arm.md, "The column-3 argument");
* E_sat = 19.023 J within 5 %, E_sign = 51.193 J within 10 %;
* saturation without chattering (every motor's U reverses sign < 5 times/s);
* the structural demand, a fact of Tables 3-4 (not their values): the
  tool-space shared-gain ITAE optimum, sign and saturation, lies inside the
  search box (the smallest ITAE of a 14 x 10 (lambda, gamma) grid is not on
  the grid's edge).

Sign runs are ill-conditioned (their e_wmax moves by tens of per cent when
anything changes by 1e-6), so the sign figures are the median over 15
neighbouring gain sets, lambda and gamma x (1 +- 1 %) (``sign_band``: the
study's band of the non-optimal sign run, pinvsc.paper.bands).

Free parameters (catalogue ranges in docs/paper-arm.md): the gear ratio N,
the rotor inertia J_m (through the reflected N^2 J_m), the electrical time
constant L/R and the torque constant K_t = K_e of motors 1-2, and the digital
controller's period and delay. Stage 1 screens a grid (K_t = K_m / N with the
joint-side torque constant K_m = N K_t and R kept: they set E_sat); stage 2
adds the sign band and the (lambda, gamma) maps of the best points; stage 3
polishes (N, N^2 J_m, L/R) by Nelder-Mead. The result is rounded to datasheet
precision and re-verified. Cost, ranges, results: docs/paper-arm.md.

Run:  .venv/bin/python tools/calibrate_paper_arm.py [--workers 2] [--write]
      (--write puts the rounded values into pinvsc/urdf/paper_arm.urdf)
      .venv/bin/python tools/calibrate_paper_arm.py --verify
      (no fit: simulate the bundled URDF as it is, print its figures and
      the checks; exit 1 if one fails)
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import re
import sys
import tempfile
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import pinvsc  # noqa: E402
from pinvsc.paper import data as paper_data  # noqa: E402
from pinvsc.paper.bands import band  # noqa: E402
from pinvsc.control import paper_vsc  # noqa: E402
from pinvsc.paths.reference import paper_reference  # noqa: E402
from pinvsc.model.robot import Robot  # noqa: E402
from pinvsc.sim.loop import simulate  # noqa: E402

URDF_PATH = pinvsc.paper_arm_urdf()
BASE_TEXT = URDF_PATH.read_text()

# Paper targets (non-optimal gains), from pinvsc.paper.data
E_SAT_TARGET = paper_data.NONOPTIMAL["sat"]["energy_J"]  # [J]
E_SIGN_TARGET = paper_data.NONOPTIMAL["sign"]["energy_J"]  # [J]
EW_SAT_TARGET = paper_data.NONOPTIMAL["sat"]["ew_max_mm"]  # [mm], implied (Table 2, column 3)
EW_SIGN_TARGET = paper_data.NONOPTIMAL["sign"]["ew_max_mm"]  # [mm], implied (Table 1, column 3)
TOL = {"ew_sat": 0.15, "ew_sign": 0.15, "E_sat": 0.05, "E_sign": 0.10}  # the acceptance, relative
CHATTER_LIMIT_HZ = 5.0  # sat must not flip U at the sample rate
BAND_N, BAND_REL, BAND_SEED = 15, 0.01, 0  # the sign band: 15 gain sets, lambda, gamma x (1 +- 1 %), as the study's
LINK_LENGTH = 0.30  # [m], fixed: the path geometry depends on it

# ------------------------------------------------------------------ URDF text
def _sub_block(text: str, tag: str, name: str, fn) -> str:
    """Apply ``fn`` to the ``<tag name="name"> ... </tag>`` block of ``text``."""
    pat = re.compile(rf'(<{tag} name="{re.escape(name)}".*?</{tag}>)', re.S)
    m = pat.search(text)
    if m is None:
        raise KeyError(f"<{tag} name={name!r}> not found in the URDF")
    return text[: m.start()] + fn(m.group(1)) + text[m.end():]


def _set_attr(block: str, element: str, attr: str, value: str) -> str:
    """Set ``attr="..."`` of the first ``<element ...>`` in ``block``."""
    pat = re.compile(rf'(<{re.escape(element)}\b[^>]*?\b{attr}=")([^"]*)(")', re.S)
    m = pat.search(block)
    if m is None:
        raise KeyError(f"{element}@{attr} not found")
    try:
        if float(m.group(2)) == float(value):
            return block  # same number: keep the file's own spelling
    except ValueError:
        pass
    return block[: m.start(2)] + value + block[m.end(2):]


def _sub_number(text: str, pattern: str, value: float) -> str:
    """Replace group 2 of ``pattern`` (a number in a comment) if it differs from ``value``."""
    m = re.search(pattern, text)
    if m is None or float(m.group(2)) == float(value):
        return text
    return text[: m.start(2)] + fmt(value) + text[m.end(2):]


def fmt(x: float) -> str:
    """Shortest faithful decimal text of a (rounded) value."""
    return f"{x:.6g}"


def sci(x: float) -> str:
    """Small values in the file's style, e.g. 2.8e-4, 3.0e-6."""
    mant, exp = f"{x:.6e}".split("e")
    mant = mant.rstrip("0")
    if mant.endswith("."):
        mant += "0"
    return f"{mant}e{int(exp)}"


def rod_inertia(m: float, a: float = LINK_LENGTH) -> float:
    return m * a * a / 12.0


def urdf_text(p: dict, text: str = BASE_TEXT) -> str:
    """The URDF text with the parameters ``p`` substituted.

    Keys (all optional): m1, m2, m3 [kg]; per motor i in 1..3: N{i}, Jm{i}
    [kg m^2], R{i} [Ohm], L{i} [H], Kt{i} [N m/A] (K_e = K_t); the digital
    controller: T [s] (sample period), d [samples] (delay), sub (plant
    steps per sample).
    """
    if "T" in p:
        text = _set_attr(text, "pinvsc:controller", "sample_period", sci(p["T"]))
    if "d" in p:
        text = _set_attr(text, "pinvsc:controller", "delay", str(int(p["d"])))
    if "sub" in p:
        text = _set_attr(text, "pinvsc:controller", "substeps", str(int(p["sub"])))
    for i, link in ((1, "link1"), (2, "link2")):
        if f"m{i}" in p:
            m = p[f"m{i}"]
            I = fmt(round(rod_inertia(m), 8))

            def fl(b, m=m, I=I):
                b = _set_attr(b, "mass", "value", fmt(m))
                b = _set_attr(b, "inertia", "iyy", I)
                return _set_attr(b, "inertia", "izz", I)

            text = _sub_block(text, "link", link, fl)
            text = _sub_number(text, rf"(<!-- Link {i}: uniform rod, a{i} = 0\.30 m, m{i} = )([0-9.eE+-]+)( kg -->)", m)
    if "m3" in p:
        text = _sub_block(text, "link", "wrist_mass",
                          lambda b: _set_attr(b, "mass", "value", fmt(p["m3"])))
        text = _sub_number(text, r"(<!-- m3 = )([0-9.eE+-]+)( kg: a point mass)", p["m3"])
    for i in (1, 2, 3):
        def ft(b, i=i):
            if f"N{i}" in p:
                b = _set_attr(b, "drake:gear_ratio", "value", fmt(p[f"N{i}"]))
            if f"Jm{i}" in p:
                b = _set_attr(b, "drake:rotor_inertia", "value", sci(p[f"Jm{i}"]))
            if f"R{i}" in p:
                b = _set_attr(b, "pinvsc:motor", "resistance", fmt(p[f"R{i}"]))
            if f"L{i}" in p:
                b = _set_attr(b, "pinvsc:motor", "inductance", sci(p[f"L{i}"]))
            if f"Kt{i}" in p:
                b = _set_attr(b, "pinvsc:motor", "torque_constant", fmt(p[f"Kt{i}"]))
                b = _set_attr(b, "pinvsc:motor", "back_emf_constant", fmt(p[f"Kt{i}"]))
            if f"U{i}" in p:
                b = _set_attr(b, "pinvsc:motor", "voltage_limit", fmt(p[f"U{i}"]))
            return b

        text = _sub_block(text, "transmission", f"transmission{i}", ft)
    return text


# ----------------------------------------------------------------- evaluation
def load_variant(p: dict) -> Robot:
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
        f.write(urdf_text(p))
        path = f.name
    try:
        return Robot.from_urdf(path, tool_frame="tool")
    finally:
        os.unlink(path)


def _figures(m: dict) -> dict:
    return {"E": m["energy_J"], "ew": m["ew_max_mm"], "chat": m["chattering_max_hz"],
            "Epm": m["energy_per_motor_J"], "div": bool(m["diverged"])}


def sign_band(arm, ref) -> dict:
    """Median and 10-90 % range of the sign run's e_wmax and E over the neighbouring gain sets: the study's
    own band of the non-optimal sign run (``pinvsc.paper.bands.band``, shared lambda and gamma, seed 0)."""
    b = band(arm, ref, paper_vsc("sign").describe(), ("lam", "gamma"), arm.sim_settings.replace(threads=1),
             n_sets=BAND_N, rel=BAND_REL, seed=BAND_SEED)
    out = {}
    for key, name in (("ew", "ew_max_mm"), ("E", "energy_J")):
        out[key], out[key + "_p10"], out[key + "_p90"] = b[name]["median"], b[name]["p10"], b[name]["p90"]
    return out


def evaluate(p: dict, band: bool = False) -> dict:
    """Sat and sign runs of the URDF variant ``p`` with the paper's non-optimal gains (and the sign band)."""
    arm = load_variant(p)
    ref = paper_reference(arm)
    out = {}
    for sw in ("sat", "sign"):
        res = simulate(arm, ref, paper_vsc(sw), arm.sim_settings.replace(threads=1), record="metrics")
        out[sw] = _figures(res.metrics())
    if band:
        out["band"] = sign_band(arm, ref)
    return out


# The (lambda, gamma) grid of the structural demand: the box of the
# measurements that showed the degeneracy (issue 7), log-spaced.
GRID_LAM = np.geomspace(5.0, 200.0, 14)
GRID_GAMMA = np.geomspace(1.0, 12.0, 10)


def interior(p: dict, threads: int = 1) -> dict:
    """Where the ITAE of e_w is smallest on the (lambda, gamma) grid, sign and sat."""
    from pinvsc.analyses.gain_map import landscape

    arm = load_variant(p)
    ref = paper_reference(arm)
    out = {}
    for sw in ("sat", "sign"):
        land = landscape(arm, ref, x_values=GRID_LAM, y_values=GRID_GAMMA, switch=sw,
                         settings=arm.sim_settings.replace(threads=threads))
        lx, ly = land.argmin("ITAE")
        i, j = int(np.argmin(np.abs(GRID_LAM - lx))), int(np.argmin(np.abs(GRID_GAMMA - ly)))
        itae = np.log10(land.metrics["ITAE"])
        inner = itae[1:-1, 1:-1].min()
        out[sw] = {"lam": lx, "gamma": ly, "edge": land.min_on_edge("ITAE"),
                   "ew": float(land.metrics["ew_max_mm"][i, j]), "E": float(land.metrics["energy_J"][i, j]),
                   "chat": float(land.metrics["chattering_max_hz"][i, j]),
                   # how far the best interior point beats the best edge point, in decades of ITAE (> 0: interior)
                   "margin": float(np.min(np.r_[itae[0], itae[-1], itae[:, 0], itae[:, -1]]) - inner)}
    return out


# ---------------------------------------------------------------- the fit
# Held: geometry, link masses and m3 (the first calibration's), friction, motor 3 (N 100, J_m 5e-6,
# R 2 Ohm, L 4 mH, K_t 0.010: it does not move the tool tip), R of motors 1-2 (1.25 Ohm) and their
# joint-side torque constant K_m = N K_t = 2.238 N m/A (first calibration: with R they set E_sat).
R12 = 1.25  # [Ohm]
KM12 = 300 * 0.00746  # [N m/A], N K_t of the first calibration
PLANT_STEP = 1e-4  # [s]: the plant step stays fine while the controller period grows
DIGITAL = [(2.5e-4, 1), (5e-4, 0), (5e-4, 1), (8e-4, 0), (1e-3, 0)]  # (sample period [s], delay [samples])
# Continuous parameters of motors 1-2 and their catalogue ranges (docs/paper-arm.md):
#   N:     gear ratio, 50-3000 (three- to five-stage planetary gearheads of 13-32 mm)
#   Jr:    reflected rotor inertia N^2 J_m [kg m^2]; J_m itself 1e-8 - 2e-5 kg m^2
#   tau:   electrical time constant L/R [s], 0.3-5 ms (iron-core and coreless windings)
#   Kt:    torque constant = K_e [N m/A], 1.5e-3 - 0.06 (stage 1-3: K_m / N)
NAMES = ("N", "Jr", "tau")
NOMINAL = dict(N=300.0, Jr=0.27, tau=2e-3)  # prior centre: the second calibration
BOUNDS = dict(N=(50.0, 3000.0), Jr=(300**2 * 1e-8, 3000**2 * 2e-5), tau=(3e-4, 5e-3))
JM_RANGE = (1e-8, 2e-5)
KT_RANGE = (1.5e-3, 0.06)
GRID = dict(N=[300, 500, 700, 1000, 1400, 2000], Jr=[0.27, 0.5, 0.7, 0.95, 1.2], tau=[1e-3, 2e-3, 3e-3, 4e-3])
W_PRIOR = 1e-3
STAGE2_KEEP = 8


def urdf_params(theta: dict) -> dict:
    T, d, N = theta["T"], theta["d"], theta["N"]
    kt = theta.get("Kt", KM12 / N)
    p = dict(T=T, d=d, sub=max(1, int(round(T / PLANT_STEP))), N1=N, N2=N, Kt1=kt, Kt2=kt, R1=R12, R2=R12,
             Jm1=theta["Jr"] / N**2, Jm2=theta["Jr"] / N**2, L1=theta["tau"] * R12, L2=theta["tau"] * R12)
    return p


def plausible(theta: dict) -> list[str]:
    """The catalogue ranges ``theta`` leaves (empty: inside all of them)."""
    p = urdf_params(theta)
    out = [f"{k} {theta[k]:.3g} outside {BOUNDS[k]}" for k in NAMES if not BOUNDS[k][0] <= theta[k] <= BOUNDS[k][1]]
    if not JM_RANGE[0] <= p["Jm1"] <= JM_RANGE[1]:
        out.append(f"J_m {p['Jm1']:.3g} outside {JM_RANGE}")
    if not KT_RANGE[0] <= p["Kt1"] <= KT_RANGE[1]:
        out.append(f"K_t {p['Kt1']:.3g} outside {KT_RANGE}")
    return out


BAD = {"E": math.inf, "ew": math.inf, "chat": math.inf, "Epm": [math.inf] * 3, "div": True}


def _worker(args):
    theta, band = args
    try:
        return evaluate(urdf_params(theta), band=band)
    except Exception as exc:  # a broken variant scores as diverged
        out = {"sat": dict(BAD), "sign": dict(BAD), "error": repr(exc)}
        if band:
            out["band"] = {"ew": math.inf, "E": math.inf}
        return out


def _interior_worker(theta):
    return interior(urdf_params(theta))


def figures(r: dict) -> dict:
    """The four fitted figures: sign ones from the band's median when it was run."""
    b = r.get("band")
    return {"ew_sat": r["sat"]["ew"], "E_sat": r["sat"]["E"],
            "ew_sign": b["ew"] if b else r["sign"]["ew"], "E_sign": b["E"] if b else r["sign"]["E"]}


TARGETS = {"ew_sat": EW_SAT_TARGET, "ew_sign": EW_SIGN_TARGET, "E_sat": E_SAT_TARGET, "E_sign": E_SIGN_TARGET}


def prior(theta: dict) -> float:
    return sum(math.log(theta[k] / NOMINAL[k]) ** 2 for k in NAMES)


def cost(r: dict, theta: dict) -> float:
    """Sum over the four targets of (relative error / tolerance)^2, penalties, and a weak prior."""
    if r["sat"]["div"] or r["sign"]["div"]:
        return 1e3
    f = figures(r)
    if not all(math.isfinite(v) for v in f.values()):
        return 1e3
    c = sum(((f[k] - TARGETS[k]) / TARGETS[k] / TOL[k]) ** 2 for k in TARGETS)
    c += 10.0 * max(0.0, r["sat"]["chat"] - CHATTER_LIMIT_HZ) / CHATTER_LIMIT_HZ
    c += 10.0 * len(plausible(theta))
    return c + W_PRIOR * prior(theta)


def describe(theta: dict) -> str:
    p = urdf_params(theta)
    return (f"T {theta['T'] * 1e3:.3g} ms d {theta['d']} N {theta['N']:.4g} J_m {p['Jm1']:.3g} (N^2 J_m "
            f"{theta['Jr']:.3g}) L/R {theta['tau'] * 1e3:.3g} ms K_t {p['Kt1']:.4g}")


def row(theta, r, c) -> str:
    f = figures(r)
    return (f"{describe(theta)} | sat ew {f['ew_sat']:.4f} E {f['E_sat']:6.2f} chat {r['sat']['chat']:4.0f} | "
            f"sign ew {f['ew_sign']:.4f} E {f['E_sign']:6.2f} | cost {c:.4f}")


def round_theta(theta: dict) -> dict:
    """Datasheet precision: N, L and J_m to 2 significant digits (K_t follows K_m / N to 3)."""
    def sig(x, n):
        return float(f"{x:.{n}g}")

    out = dict(theta)
    n = sig(theta["N"], 2)
    out.update(N=n, tau=sig(theta["tau"] * R12, 2) / R12, Jr=sig(theta["Jr"] / n**2, 2) * n**2,
               Kt=sig(KM12 / n, 3))
    return out


def write_urdf(theta: dict, path: Path = URDF_PATH) -> None:
    """Write the rounded values into the bundled URDF (structure and comments kept)."""
    path.write_text(urdf_text(urdf_params(theta), path.read_text()))


def checks(r: dict, inside: dict) -> dict:
    f = figures(r)
    out = {}
    for k, what in (("ew_sat", "sat e_wmax"), ("ew_sign", "sign e_wmax (band median)"),
                    ("E_sat", "E_sat"), ("E_sign", "E_sign (band median)")):
        unit = "mm" if k.startswith("ew") else "J"
        out[f"{what} {f[k]:.4g} {unit} within {TOL[k]:.0%} of {TARGETS[k]:g}"] = abs(f[k] / TARGETS[k] - 1) <= TOL[k]
    out[f"sat no chattering (< {CHATTER_LIMIT_HZ:g} reversals/s, every motor)"] = r["sat"]["chat"] < CHATTER_LIMIT_HZ
    out["tool-space ITAE optimum inside the box, sat"] = not inside["sat"]["edge"]
    out["tool-space ITAE optimum inside the box, sign"] = not inside["sign"]["edge"]
    return out


def report(r: dict, inside: dict) -> bool:
    for sw in ("sat", "sign"):
        x = r[sw]
        print(f"  {sw:4}: E = {x['E']:.3f} J, per motor [{', '.join(f'{e:.3f}' for e in x['Epm'])}] J, "
              f"e_wmax = {x['ew']:.4f} mm, chattering (busiest motor) {x['chat']:.1f} /s")
    b = r.get("band")
    if b:
        print(f"  sign band ({BAND_N} gain sets x (1 +- {BAND_REL:.0%})): e_wmax {b['ew']:.4f} "
              f"[{b['ew_p10']:.4f}-{b['ew_p90']:.4f}] mm, E {b['E']:.2f} [{b['E_p10']:.2f}-{b['E_p90']:.2f}] J")
    for sw in ("sat", "sign"):
        o = inside[sw]
        print(f"  {sw:4} grid ITAE optimum lam = {o['lam']:.4g}, gamma = {o['gamma']:.4g} "
              f"({'ON THE EDGE' if o['edge'] else 'inside'}, margin {o['margin']:+.3f} decades), e_wmax "
              f"{o['ew']:.4f} mm, E {o['E']:.2f} J, chattering {o['chat']:.0f} /s")
    ok = checks(r, inside)
    for k, v in ok.items():
        print(f"  [{'ok' if v else 'FAILED'}] {k}")
    return all(ok.values())


def verify() -> int:
    """Simulate the bundled paper_arm.urdf as it is, through the public API."""
    t0 = time.perf_counter()
    arm = pinvsc.load_paper_arm()
    print(f"paper arm: {arm.sim_settings}")
    r = evaluate({}, band=True)
    inside = interior({}, threads=None)
    ok = report(r, inside)
    print(f"{'ok' if ok else 'TARGET NOT MET'} ({time.perf_counter() - t0:.1f} s)")
    return 0 if ok else 1


def _stage1(pool, t0):
    grid = [dict(T=T, d=d, **dict(zip(NAMES, v))) for T, d in DIGITAL
            for v in itertools.product(*(GRID[k] for k in NAMES))]
    res = pool.map(_worker, [(th, False) for th in grid], chunksize=4)
    scored = sorted(((cost(r, th), th, r) for th, r in zip(grid, res)), key=lambda x: x[0])
    print(f"stage 1: {len(grid)} points x (sat, sign) ({time.perf_counter() - t0:.0f} s); best 12:")
    for c, th, r in scored[:12]:
        print("  " + row(th, r, c))
    n_ok = sum(1 for c, th, r in scored if all(abs(figures(r)[k] / TARGETS[k] - 1) <= TOL[k] for k in TARGETS)
               and r["sat"]["chat"] < CHATTER_LIMIT_HZ)
    print(f"  {n_ok} of {len(grid)} points meet all four targets without chattering (sign from one run)")
    per: dict = {}
    keep = []
    for c, th, r in scored:  # at most two points per digital controller, so that stage 2 sees several
        key = (th["T"], th["d"])
        if per.get(key, 0) < 2:
            keep.append(th)
            per[key] = per.get(key, 0) + 1
        if len(keep) == STAGE2_KEEP:
            break
    return keep


def _stage2(pool, keep):
    t1 = time.perf_counter()
    banded = pool.map(_worker, [(th, True) for th in keep])
    inside = pool.map(_interior_worker, keep)
    print(f"\nstage 2: sign bands and (lambda, gamma) maps of the best {len(keep)} ({time.perf_counter() - t1:.0f} s):")
    ok = []
    for th, r, ins in zip(keep, banded, inside):
        c = cost(r, th)
        flag = "interior" if not (ins["sat"]["edge"] or ins["sign"]["edge"]) else "ON EDGE"
        print(f"  {row(th, r, c)} | sat opt ({ins['sat']['lam']:.3g}, {ins['sat']['gamma']:.3g}; "
              f"{ins['sat']['margin']:+.3f}) sign opt ({ins['sign']['lam']:.3g}, {ins['sign']['gamma']:.3g}; "
              f"{ins['sign']['margin']:+.3f}) {flag}")
        if flag == "interior":
            ok.append((c, th))
    return ok


def _stage3(pool, best, maxfev):
    from scipy.optimize import minimize

    t2 = time.perf_counter()
    lo = np.log([BOUNDS[k][0] for k in NAMES])
    hi = np.log([BOUNDS[k][1] for k in NAMES])
    cache = {}

    def theta_of(x):
        return dict(best, **{k: float(math.exp(v)) for k, v in zip(NAMES, np.clip(x, lo, hi))})

    def f(x):
        th = theta_of(x)
        key = tuple(round(th[k], 12) for k in NAMES)
        if key not in cache:
            r = _worker((th, True))
            cache[key] = (cost(r, th) + 10 * float(np.sum(np.maximum(0, lo - x) + np.maximum(0, x - hi))), th, r)
        return cache[key][0]

    x0 = np.log([best[k] for k in NAMES])
    simplex = np.array([x0] + [x0 + 0.1 * np.eye(len(NAMES))[i] for i in range(len(NAMES))])
    opt = minimize(f, x0, method="Nelder-Mead",
                   options=dict(initial_simplex=simplex, maxfev=maxfev, xatol=5e-3, fatol=1e-4))
    c3, th3, r3 = min(cache.values(), key=lambda x: x[0])
    print(f"\nstage 3: Nelder-Mead on {NAMES}, {len(cache)} evaluations ({time.perf_counter() - t2:.0f} s), "
          f"{opt.message}; best:\n  {row(th3, r3, c3)}")
    return th3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--maxfev", type=int, default=30, help="Nelder-Mead evaluations of stage 3")
    ap.add_argument("--write", action="store_true",
                    help="write the rounded values into pinvsc/urdf/paper_arm.urdf")
    ap.add_argument("--verify", action="store_true",
                    help="only simulate the bundled URDF as it is (no fit) and print its figures")
    args = ap.parse_args(argv)
    if args.verify:
        return verify()
    t0 = time.perf_counter()
    with Pool(args.workers) as pool:
        keep = _stage1(pool, t0)
        ok2 = _stage2(pool, keep)
        if not ok2:
            print("no candidate has interior optima")
            return 1
        best = min(ok2, key=lambda x: x[0])[1]
        th3 = _stage3(pool, best, args.maxfev)
        th_r = round_theta(th3)
        r_r = pool.map(_worker, [(th_r, True)])[0]
        ins_r = pool.map(_interior_worker, [th_r])[0]
        if ins_r["sat"]["edge"] or ins_r["sign"]["edge"]:
            print("  the polished point has an optimum on the edge: back to stage 2's best")
            th_r = round_theta(best)
            r_r, ins_r = pool.map(_worker, [(th_r, True)])[0], pool.map(_interior_worker, [th_r])[0]
    p = urdf_params(th_r)
    print(f"\nchosen (rounded to datasheet precision) and re-verified:\n  {describe(th_r)}")
    print(f"  URDF: <pinvsc:controller sample_period=\"{p['T']:g}\" delay=\"{p['d']}\" substeps=\"{p['sub']}\"/>, "
          f"motors 1-2: N {p['N1']:g}, J_m {p['Jm1']:.2g} kg m^2, L {p['L1'] * 1e3:g} mH, K_t = K_e {p['Kt1']:g} N m/A, "
          f"R {p['R1']:g} Ohm; outside the catalogue ranges: {plausible(th_r) or 'nothing'}")
    ok = report(r_r, ins_r)
    if args.write:
        write_urdf(th_r)
        print(f"  written to {URDF_PATH}")
    print(f"total run time {time.perf_counter() - t0:.0f} s with {args.workers} workers")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
