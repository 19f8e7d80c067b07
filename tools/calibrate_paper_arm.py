#!/usr/bin/env python
"""Calibrate the paper arm's physical parameters on the paper's non-optimal figures.

Targets (NOTES.md, non-optimal gains K_sigma 0.01, lambda 13.74, gamma 3.837,
delta 0.05 in all loops, i.e. ``paper_vsc``), and ONLY these (Tables 1-6 are
validation, never targets):

* saturation: e_wmax < 0.5 mm (we demand <= 0.45 mm), no chattering,
  E_sat = 19.023 J (within 5 %);
* sign: E_sign = 51.193 J (within 10 %).

and one structural demand, a fact of the paper's Tables 3-4 (not their
values): the tool-space shared-gain ITAE optimum, sign and saturation, lies
inside the search box (checked on a 14 x 10 (lambda, gamma) grid).

Procedure: URDF variants are made from the bundled paper_arm.urdf by text
substitution (<link>, <transmission> and <pinvsc:controller> elements),
written to a temp file, loaded with Robot.from_urdf and simulated with the
arm's own digital controller. Fitted here: the controller period T_s and
delay (a grid of digital position-loop rates), the electrical time constants
tau_e = L/R of motors 1-2 and of motor 3, and the rotor inertias J_m of
motors 1-2 and of motor 3. The wrist mass m3, R and K_t of motors 1-2 keep
the values of the first calibration (they set E_sat and e_wmax, which the
new parameters leave unchanged: the saturation run's current is slow).
Stage 1 screens a grid on the energies; stage 2 maps (lambda, gamma) for
the best points and keeps those with interior optima; stage 3 polishes
(tau_12, tau_3) by Nelder-Mead. The result is rounded to datasheet
precision and re-verified. Cost, ranges and results: docs/paper-arm.md.

Run:  .venv/bin/python tools/calibrate_paper_arm.py [--workers 2] [--write]
      (--write puts the rounded values into pinvsc/urdf/paper_arm.urdf)
      .venv/bin/python tools/calibrate_paper_arm.py --verify
      (no fit: simulate the bundled URDF as it is and print its figures)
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
from pinvsc.control import paper_vsc  # noqa: E402
from pinvsc.paths.reference import paper_reference  # noqa: E402
from pinvsc.model.robot import Robot  # noqa: E402
from pinvsc.sim.loop import simulate  # noqa: E402

URDF_PATH = pinvsc.paper_arm_urdf()
BASE_TEXT = URDF_PATH.read_text()

# Paper targets (non-optimal gains), from pinvsc.paper.data
E_SAT_TARGET = paper_data.NONOPTIMAL["sat"]["energy_J"]  # [J]
E_SIGN_TARGET = paper_data.NONOPTIMAL["sign"]["energy_J"]  # [J]
EW_LIMIT_MM = paper_data.EW_MAX_DEMAND_MM  # paper's demand
EW_AIM_MM = 0.45  # our margin
CHATTER_LIMIT_HZ = 5.0  # sat must not flip U at the sample rate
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


def evaluate(p: dict) -> dict:
    """Sat and sign runs of the URDF variant ``p`` with the paper's non-optimal gains."""
    arm = load_variant(p)
    ref = paper_reference(arm)
    out = {}
    for sw in ("sat", "sign"):
        res = simulate(arm, ref, paper_vsc(sw), record="metrics", threads=1)
        m = res.metrics()
        out[sw] = {"E": m["energy_J"], "ew": m["ew_max_mm"], "chat": m["chattering_max_hz"],
                   "Epm": m["energy_per_motor_J"], "div": bool(m["diverged"])}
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
        land = landscape(arm, ref, x_values=GRID_LAM, y_values=GRID_GAMMA, switch=sw, threads=threads)
        lx, ly = land.argmin("ITAE")
        i, j = int(np.argmin(np.abs(GRID_LAM - lx))), int(np.argmin(np.abs(GRID_GAMMA - ly)))
        out[sw] = {"lam": lx, "gamma": ly, "edge": land.min_on_edge("ITAE"),
                   "ew": float(land.metrics["ew_max_mm"][i, j]), "E": float(land.metrics["energy_J"][i, j]),
                   "chat": float(land.metrics["chattering_max_hz"][i, j])}
    return out


# ---------------------------------------------------------------- the fit
# Held fixed: geometry and masses of links 1-2, gear ratios, motor 3's R and
# K_t (datasheet-typical), and the first calibration's m3, R_12, K_t12 (they
# set E_sat and e_wmax; see docs/paper-arm.md).
FIXED = dict(m1=1.5, m2=1.0, m3=0.62, N1=300, N2=300, N3=100, R1=1.25, R2=1.25, R3=2.0,
             Kt1=0.00746, Kt2=0.00746, Kt3=0.010)
PLANT_STEP = 1e-4  # [s]: the plant step stays fine while the controller period grows

# The digital controller: (sample period [s], delay [samples]) of common
# digital position loops: 4 kHz with a one-sample computation delay, 2 kHz
# with and without it, 1.25 kHz and 1 kHz without.
DIGITAL = [(2.5e-4, 1), (5e-4, 0), (5e-4, 1), (8e-4, 0), (1e-3, 0)]
# Continuous parameters, ranges for small iron-core DC motors with gearheads:
#   tau12, tau3: electrical time constant L/R of motors 1-2 and 3 [s] (0.3-5 ms)
#   Jm12, Jm3:   rotor inertia of motors 1-2 and 3 [kg m^2] (1e-6 - 2e-5)
NAMES = ("tau12", "tau3", "Jm12", "Jm3")
NOMINAL = dict(tau12=2e-3, tau3=2e-3, Jm12=3e-6, Jm3=3e-6)  # prior centre (datasheet-typical)
BOUNDS = dict(tau12=(3e-4, 5e-3), tau3=(3e-4, 5e-3), Jm12=(1e-6, 2e-5), Jm3=(1e-6, 2e-5))
GRID = dict(tau12=[7e-4, 1e-3, 1.4e-3, 2e-3, 2.8e-3], tau3=[1e-3, 2e-3, 4e-3],
            Jm12=[2e-6, 3e-6, 6e-6], Jm3=[2.5e-6, 5e-6, 1e-5])
W_PRIOR = 1e-3
STAGE2_KEEP = 8
E_SAT_TOL, E_SIGN_TOL = 0.05, 0.10  # acceptance: within 5 % and 10 %


def urdf_params(theta: dict) -> dict:
    p = dict(FIXED)
    T, d = theta["T"], theta["d"]
    p.update(T=T, d=d, sub=max(1, int(round(T / PLANT_STEP))), Jm1=theta["Jm12"], Jm2=theta["Jm12"],
             Jm3=theta["Jm3"])
    p.update(L1=theta["tau12"] * p["R1"], L2=theta["tau12"] * p["R2"], L3=theta["tau3"] * p["R3"])
    return p


def _worker(theta):
    try:
        return evaluate(urdf_params(theta))
    except Exception as exc:  # a broken variant scores as diverged
        bad = {"E": math.inf, "ew": math.inf, "chat": math.inf, "Epm": [math.inf] * 3, "div": True}
        return {"sat": bad, "sign": dict(bad), "error": repr(exc)}


def _interior_worker(theta):
    return interior(urdf_params(theta))


def prior(theta: dict) -> float:
    return sum(math.log(theta[k] / NOMINAL[k]) ** 2 for k in NAMES)


def cost(r: dict, theta: dict) -> float:
    sat, sign = r["sat"], r["sign"]
    if sat["div"] or sign["div"] or not (math.isfinite(sat["E"]) and math.isfinite(sign["E"])):
        return 1e3
    c = ((sat["E"] - E_SAT_TARGET) / E_SAT_TARGET) ** 2 + ((sign["E"] - E_SIGN_TARGET) / E_SIGN_TARGET) ** 2
    c += 10.0 * max(0.0, sat["ew"] - EW_AIM_MM) / EW_AIM_MM
    c += 10.0 * max(0.0, sat["chat"] - CHATTER_LIMIT_HZ) / CHATTER_LIMIT_HZ
    return c + W_PRIOR * prior(theta)


def describe(theta: dict) -> str:
    return (f"T {theta['T'] * 1e3:.3g} ms d {theta['d']} tau12 {theta['tau12'] * 1e3:.3g} ms "
            f"tau3 {theta['tau3'] * 1e3:.3g} ms Jm12 {theta['Jm12']:.2e} Jm3 {theta['Jm3']:.2e}")


def row(theta, r, c) -> str:
    return (f"{describe(theta)} | sat E {r['sat']['E']:6.2f} ew {r['sat']['ew']:.3f} chat "
            f"{r['sat']['chat']:4.1f} | sign E {r['sign']['E']:6.2f} | cost {c:.5f}")


def round_theta(theta: dict) -> dict:
    """Datasheet precision: L to 2 significant digits, J_m to 2."""
    def sig(x, n):
        return float(f"{x:.{n}g}")

    out = dict(theta)
    out.update(tau12=sig(theta["tau12"] * FIXED["R1"], 2) / FIXED["R1"],
               tau3=sig(theta["tau3"] * FIXED["R3"], 2) / FIXED["R3"],
               Jm12=sig(theta["Jm12"], 2), Jm3=sig(theta["Jm3"], 2))
    return out


def write_urdf(theta: dict, path: Path = URDF_PATH) -> None:
    """Write the rounded values into the bundled URDF (structure and comments kept)."""
    path.write_text(urdf_text(urdf_params(theta), path.read_text()))


def checks(r: dict, inside: dict) -> dict:
    return {
        f"sat e_wmax < {EW_LIMIT_MM} mm (aim {EW_AIM_MM})": r["sat"]["ew"] < EW_LIMIT_MM,
        f"sat no chattering (< {CHATTER_LIMIT_HZ} Hz every motor)": r["sat"]["chat"] < CHATTER_LIMIT_HZ,
        f"E_sat within {E_SAT_TOL:.0%} of {E_SAT_TARGET} J": abs(r["sat"]["E"] / E_SAT_TARGET - 1) <= E_SAT_TOL,
        f"E_sign within {E_SIGN_TOL:.0%} of {E_SIGN_TARGET} J": abs(r["sign"]["E"] / E_SIGN_TARGET - 1) <= E_SIGN_TOL,
        "tool-space ITAE optimum inside the box, sat": not inside["sat"]["edge"],
        "tool-space ITAE optimum inside the box, sign": not inside["sign"]["edge"],
    }


def report(r: dict, inside: dict) -> bool:
    for sw in ("sat", "sign"):
        x = r[sw]
        print(f"  {sw:4}: E = {x['E']:.3f} J ({100 * (x['E'] / (E_SAT_TARGET if sw == 'sat' else E_SIGN_TARGET) - 1):+.2f} %), "
              f"per motor [{', '.join(f'{e:.3f}' for e in x['Epm'])}] J, e_wmax = {x['ew']:.4f} mm, "
              f"chattering (busiest motor) {x['chat']:.1f} /s")
        o = inside[sw]
        print(f"        grid ITAE optimum lam = {o['lam']:.4g}, gamma = {o['gamma']:.4g} "
              f"({'ON THE EDGE' if o['edge'] else 'inside'}), e_wmax {o['ew']:.4f} mm, E {o['E']:.2f} J, "
              f"chattering {o['chat']:.0f} /s")
    ok = checks(r, inside)
    for k, v in ok.items():
        print(f"  [{'ok' if v else 'FAILED'}] {k}")
    return all(ok.values())


def verify() -> int:
    """Simulate the bundled paper_arm.urdf as it is, through the public API."""
    t0 = time.perf_counter()
    arm = pinvsc.load_paper_arm()
    print(f"paper arm: {arm.sim_settings}")
    p = {}
    r = evaluate(p)
    inside = interior(p, threads=None)
    ok = report(r, inside)
    print(f"{'ok' if ok else 'TARGET NOT MET'} ({time.perf_counter() - t0:.1f} s)")
    return 0 if ok else 1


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
    from scipy.optimize import minimize

    with Pool(args.workers) as pool:
        # -------------------------------------- stage 1: energies on a grid
        grid = [dict(T=T, d=d, **dict(zip(NAMES, v))) for T, d in DIGITAL
                for v in itertools.product(*(GRID[k] for k in NAMES))]
        res1 = pool.map(_worker, grid, chunksize=4)
        scored = sorted(((cost(r, th), th, r) for th, r in zip(grid, res1)), key=lambda x: x[0])
        print(f"stage 1: {len(grid)} points x (sat, sign) ({time.perf_counter() - t0:.0f} s); best 12:")
        for c, th, r in scored[:12]:
            print("  " + row(th, r, c))
        # at most two points per digital controller, so that stage 2 sees several
        keep, per = [], {}
        for c, th, r in scored:
            key = (th["T"], th["d"])
            if per.get(key, 0) < 2:
                keep.append((c, th, r))
                per[key] = per.get(key, 0) + 1
            if len(keep) == STAGE2_KEEP:
                break

        # ------------------------------- stage 2: the structural demand
        t1 = time.perf_counter()
        inside = pool.map(_interior_worker, [th for _, th, _ in keep])
        print(f"\nstage 2: (lambda, gamma) maps of the best {len(keep)} ({time.perf_counter() - t1:.0f} s):")
        ok2 = []
        for (c, th, r), ins in zip(keep, inside):
            flag = "interior" if not (ins["sat"]["edge"] or ins["sign"]["edge"]) else "ON EDGE"
            print(f"  {row(th, r, c)} | sat opt ({ins['sat']['lam']:.3g}, {ins['sat']['gamma']:.3g}) "
                  f"sign opt ({ins['sign']['lam']:.3g}, {ins['sign']['gamma']:.3g}) {flag}")
            if flag == "interior":
                ok2.append((c, th))
        if not ok2:
            print("no candidate has interior optima")
            return 1
        best = min(ok2, key=lambda x: x[0])[1]

        # -------------------------- stage 3: polish (tau12, tau3) by simplex
        t2 = time.perf_counter()
        free = ("tau12", "tau3")
        lo = np.log([BOUNDS[k][0] for k in free])
        hi = np.log([BOUNDS[k][1] for k in free])
        cache = {}

        def theta_of(x):
            return dict(best, **{k: float(math.exp(v)) for k, v in zip(free, np.clip(x, lo, hi))})

        def f(x):
            th = theta_of(x)
            key = tuple(round(th[k], 12) for k in free)
            if key not in cache:
                r = _worker(th)
                cache[key] = (cost(r, th) + 10 * float(np.sum(np.maximum(0, lo - x) + np.maximum(0, x - hi))), th, r)
            return cache[key][0]

        x0 = np.log([best[k] for k in free])
        opt = minimize(f, x0, method="Nelder-Mead",
                       options=dict(initial_simplex=np.array([x0, x0 + [0.15, 0], x0 + [0, 0.15]]),
                                    maxfev=args.maxfev, xatol=5e-3, fatol=1e-6))
        c3, th3, r3 = min(cache.values(), key=lambda x: x[0])
        print(f"\nstage 3: Nelder-Mead on (tau12, tau3), {len(cache)} evaluations "
              f"({time.perf_counter() - t2:.0f} s), {opt.message}; best:\n  {row(th3, r3, c3)}")

        # ------------------------------------------- round and re-verify
        th_r = round_theta(th3)
        r_r, ins_r = pool.map(_worker, [th_r])[0], pool.map(_interior_worker, [th_r])[0]
    print(f"\nchosen (rounded to datasheet precision) and re-verified:\n  {describe(th_r)}")
    p = urdf_params(th_r)
    print(f"  URDF: <pinvsc:controller sample_period=\"{p['T']:g}\" delay=\"{p['d']}\" substeps=\"{p['sub']}\"/>, "
          f"L1 = L2 = {p['L1'] * 1e3:g} mH, L3 = {p['L3'] * 1e3:g} mH, J_m1 = J_m2 = {p['Jm1']:g}, J_m3 = {p['Jm3']:g} kg m^2")
    ok = report(r_r, ins_r)
    if args.write:
        write_urdf(th_r)
        print(f"  written to {URDF_PATH}")
    print(f"total run time {time.perf_counter() - t0:.0f} s with {args.workers} workers")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
