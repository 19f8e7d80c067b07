#!/usr/bin/env python
"""Calibrate the paper arm's physical parameters on the paper's non-optimal figures.

Targets (NOTES.md, non-optimal gains K_sigma 0.01, lambda 13.74, gamma 3.837,
delta 0.05 in all loops, i.e. ``paper_vsc``), and ONLY these (Tables 1-6 are
validation, never targets):

* saturation: e_wmax < 0.5 mm (we demand <= 0.45 mm), no chattering,
  E_sat = 19.023 J;
* sign: E_sign = 51.193 J (at least > 1.5 E_sat).

Procedure: URDF variants are made from the bundled paper_arm.urdf by text
substitution inside its <link>/<transmission> blocks, written to a temp
file, loaded with Robot.from_urdf, and simulated with the default settings
(T_s = 0.1 ms, horizon Ts = 4.44 s, equilibrium start). Fitted: the wrist
mass m3, R and K_t = K_e of motors 1-2, and one electrical time constant
tau_e = L/R of all motors. Stage 1 screens a coarse (m3, R, K_t) grid on the
saturation run; stage 2 runs sat and sign for its best points times a tau_e
grid; stage 3 polishes the best point by Nelder-Mead (log-parameters,
box-clipped, one restart). The result is rounded to datasheet precision and
re-verified. Cost, ranges and results: docs/paper-arm.md.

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
from pinvsc.controllers import paper_vsc  # noqa: E402
from pinvsc.reference import paper_reference  # noqa: E402
from pinvsc.robot import Robot  # noqa: E402
from pinvsc.simulate import simulate  # noqa: E402

URDF_PATH = pinvsc.paper_arm_urdf()
BASE_TEXT = URDF_PATH.read_text()

# Paper targets (non-optimal gains)
E_SAT_TARGET = 19.023  # [J]
E_SIGN_TARGET = 51.193  # [J]
EW_LIMIT_MM = 0.5  # paper's demand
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
    [kg m^2], R{i} [Ohm], L{i} [H], Kt{i} [N m/A] (K_e = K_t).
    """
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
def evaluate(p: dict, switches=("sat", "sign")) -> dict:
    """Simulate the URDF variant ``p`` with the paper's non-optimal gains."""
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
        f.write(urdf_text(p))
        path = f.name
    try:
        arm = Robot.from_urdf(path, tool_frame="tool")
    finally:
        os.unlink(path)
    ref = paper_reference(arm)
    out = {}
    for sw in switches:
        res = simulate(arm, ref, paper_vsc(sw), record="metrics", threads=1)
        m = res.metrics()
        out[sw] = {
            "E": m["energy_J"], "ew": m["ew_max_mm"], "chat": m["chattering_hz"],
            "Epm": m["energy_per_motor_J"], "Upk": m["peak_voltage_V"],
            "div": bool(m["diverged"]), "rev": res.reversals[0].tolist(),
            "ew_rms": m["ew_rms_mm"],
        }
    return out


# ---------------------------------------------------------------- the fit
# Parameters held fixed at their datasheet-typical / geometric values (they
# are written into every variant, so the fit does not depend on the file's
# current state).
FIXED = dict(m1=1.5, m2=1.0, N1=300, N2=300, N3=100, Jm1=3.0e-6, Jm2=3.0e-6, Jm3=1.0e-6,
             R3=2.0, Kt3=0.010)

# The fitted parameters theta:
#   m3    wrist point mass [kg]                  (datasheet/lab range 0.2 .. 2)
#   R12   armature resistance of motors 1, 2 [Ohm] (0.3 .. 10)
#   Kt12  torque constant = back-EMF constant of motors 1, 2 [N m/A] (0.005 .. 0.06)
#   tau_e electrical time constant L/R of all three motors [s]; L_i = tau_e R_i
#         (one motor family; L_i must stay in 0.05 .. 5 mH)
NAMES = ("m3", "R12", "Kt12", "tau_e")
# First-guess datasheet-typical values (the pre-calibration URDF): the centre
# of the weak prior that picks one point of the fit's solution manifold.
NOMINAL = dict(m3=0.5, R12=1.0, Kt12=0.012, tau_e=2.0e-4)
BOUNDS = dict(m3=(0.2, 2.0), R12=(0.3, 10.0), Kt12=(0.005, 0.06), tau_e=(2.5e-5, 2.5e-3))
L_RANGE = (0.05e-3, 5e-3)  # [H]

W_SIGN = 1.0  # weight of the sign-energy term
W_PRIOR = 1e-3  # weight of sum ln(theta / nominal)^2

# Coarse grids. Stage 1 screens (m3, R12, Kt12) on the saturation run alone
# (that is where e_wmax, chattering and E_sat are decided); stage 2 runs
# both controllers for the best stage-1 points times a tau_e grid.
GRID1 = dict(m3=[0.2, 0.3, 0.45, 0.65, 0.9, 1.3, 1.8],
             R12=[0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0],
             Kt12=[0.005, 0.007, 0.010, 0.014, 0.020, 0.028, 0.040, 0.056])
GRID_TAU = [1.0e-4, 1.5e-4, 2.0e-4, 3.0e-4, 4.5e-4, 7.0e-4, 1.0e-3]
STAGE1_KEEP = 12


def urdf_params(theta: dict) -> dict:
    """URDF parameters (see :func:`urdf_text`) of a fit point ``theta``."""
    p = dict(FIXED)
    p.update(m3=theta["m3"], R1=theta["R12"], R2=theta["R12"], Kt1=theta["Kt12"], Kt2=theta["Kt12"])
    if "L12" in theta:  # rounded values carry their own inductances
        p.update(L1=theta["L12"], L2=theta["L12"], L3=theta["L3"])
    else:
        tau = theta.get("tau_e", NOMINAL["tau_e"])
        p.update(L1=tau * theta["R12"], L2=tau * theta["R12"], L3=tau * FIXED["R3"])
    return p


def _worker(job):
    theta, switch = job
    try:
        return evaluate(urdf_params(theta), (switch,))[switch]
    except Exception as exc:  # a broken variant scores as diverged
        return {"E": math.inf, "ew": math.inf, "chat": math.inf, "Epm": [math.inf] * 3,
                "Upk": math.inf, "div": True, "rev": [math.inf] * 3, "ew_rms": math.inf,
                "error": repr(exc)}


def chat_hz(r: dict) -> float:
    """Largest per-motor sign-reversal rate of U [1/s] (stricter than the mean)."""
    return max(r["rev"]) / HORIZON


HORIZON = 4.44  # [s], paper Ts; the simulations' default horizon


def prior(theta: dict) -> float:
    return sum(math.log(theta[k] / NOMINAL[k]) ** 2 for k in NAMES if k in theta)


def penalties(sat: dict, sign: dict | None, theta: dict) -> float:
    if sat["div"] or (sign is not None and sign["div"]) or not math.isfinite(sat["E"]):
        return 1e3
    pen = 10.0 * max(0.0, sat["ew"] - EW_AIM_MM) / EW_AIM_MM
    pen += 10.0 * max(0.0, chat_hz(sat) - CHATTER_LIMIT_HZ) / CHATTER_LIMIT_HZ
    if sign is not None:
        pen += 10.0 * max(0.0, 1.5 - sign["E"] / sat["E"])
    p = urdf_params(theta)
    for k in ("L1", "L3"):
        lo, hi = L_RANGE
        pen += 10.0 * (max(0.0, math.log(lo / p[k])) + max(0.0, math.log(p[k] / hi)))
    return pen


def cost(sat: dict, sign: dict | None, theta: dict) -> float:
    c = ((sat["E"] - E_SAT_TARGET) / E_SAT_TARGET) ** 2 if math.isfinite(sat["E"]) else 1e3
    if sign is not None:
        c += W_SIGN * ((sign["E"] - E_SIGN_TARGET) / E_SIGN_TARGET) ** 2 if math.isfinite(sign["E"]) else 1e3
    return c + penalties(sat, sign, theta) + W_PRIOR * prior(theta)


def row(theta: dict, sat: dict, sign: dict | None, c: float) -> str:
    p = urdf_params(theta)
    s = (f"{theta['m3']:6.3f} {theta['R12']:6.3f} {theta['Kt12'] * 1e3:7.3f} "
         f"{p['L1'] * 1e3:6.3f} {p['L3'] * 1e3:6.3f} | {sat['E']:7.2f} {sat['ew']:6.3f} "
         f"{chat_hz(sat):5.1f} {sat['Upk']:5.2f}")
    if sign is not None:
        s += f" | {sign['E']:7.2f} {sign['ew']:6.3f}"
    return s + f" | {c:9.5f}"


HEADER = (f"{'m3':>6} {'R12':>6} {'Kt12':>7} {'L12':>6} {'L3':>6} | {'E_sat':>7} {'ew':>6} "
          f"{'chat':>5} {'Upk':>5} | {'E_sign':>7} {'ew_sg':>6} | {'cost':>9}\n"
          f"{'kg':>6} {'Ohm':>6} {'mNm/A':>7} {'mH':>6} {'mH':>6} | {'J':>7} {'mm':>6} "
          f"{'Hz':>5} {'V':>5} | {'J':>7} {'mm':>6} |")


def round_theta(theta: dict) -> dict:
    """Datasheet precision: m3 to 10 g, R and K_t to 3 significant digits,
    L to 2 significant digits (as DC-motor datasheets print them)."""
    def sig(x, n):
        return float(f"{x:.{n}g}")

    p = urdf_params(theta)
    return dict(m3=round(theta["m3"], 2), R12=sig(theta["R12"], 3), Kt12=sig(theta["Kt12"], 3),
                L12=sig(p["L1"], 2), L3=sig(p["L3"], 2))


def write_urdf(theta: dict, path: Path = URDF_PATH) -> None:
    """Write the rounded values into the bundled URDF (structure and comments kept)."""
    text = urdf_text(urdf_params(theta), path.read_text())
    note = "<!-- Drives: a DC motor with gearhead per joint -->"
    new_note = ("<!-- Drives: a DC motor with gearhead per joint. R, L, K_t = K_e of motors 1-2,\n"
                "       L of motor 3 and the wrist mass m3 are calibrated on the paper's\n"
                "       non-optimal figures by tools/calibrate_paper_arm.py (docs/paper-arm.md) -->")
    if note in text:
        text = text.replace(note, new_note)
    path.write_text(text)


def verify() -> int:
    """Simulate the bundled paper_arm.urdf as it is, through the public API."""
    t0 = time.perf_counter()
    arm = pinvsc.load_paper_arm()
    ref = paper_reference(arm)
    ok = True
    E = {}
    for sw in ("sat", "sign"):
        res = simulate(arm, ref, paper_vsc(sw), record="metrics")
        m = res.metrics()
        E[sw] = m["energy_J"]
        print(f"{sw:4}: energy_J = {m['energy_J']:.3f}, energy_per_motor_J = "
              f"[{', '.join(f'{e:.3f}' for e in m['energy_per_motor_J'])}], "
              f"ew_max_mm = {m['ew_max_mm']:.4f}, ew_rms_mm = {m['ew_rms_mm']:.4f}, "
              f"chattering_hz = {m['chattering_hz']:.2f} (per motor "
              f"{[round(float(r) / HORIZON, 1) for r in res.reversals[0]]}), "
              f"peak_voltage_V = {m['peak_voltage_V']:.3f}, diverged = {m['diverged']}")
        if sw == "sat":
            ok &= m["ew_max_mm"] < EW_LIMIT_MM and max(res.reversals[0]) / HORIZON < CHATTER_LIMIT_HZ
    ok &= E["sign"] > 1.5 * E["sat"] and abs(E["sat"] / E_SAT_TARGET - 1) <= 0.25
    print(f"E_sat {100 * (E['sat'] / E_SAT_TARGET - 1):+.2f} % and E_sign "
          f"{100 * (E['sign'] / E_SIGN_TARGET - 1):+.2f} % off the paper's 19.023 J / 51.193 J; "
          f"E_sign / E_sat = {E['sign'] / E['sat']:.2f}; {'ok' if ok else 'TARGET NOT MET'} "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0 if ok else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--maxfev", type=int, default=240,
                    help="Nelder-Mead evaluations (60 %% first run, 40 %% restart)")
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
        # ------------------------------------------------ stage 1: sat screen
        grid1 = [dict(zip(("m3", "R12", "Kt12"), v), tau_e=NOMINAL["tau_e"])
                 for v in itertools.product(GRID1["m3"], GRID1["R12"], GRID1["Kt12"])]
        sats = pool.map(_worker, [(th, "sat") for th in grid1], chunksize=4)
        scored = sorted(((cost(s, None, th), th, s) for th, s in zip(grid1, sats)), key=lambda x: x[0])
        ok = [x for x in scored if x[0] < 1.0]
        feasible = sum(1 for th, s in zip(grid1, sats) if penalties(s, None, th) == 0)
        print(f"stage 1: {len(grid1)} saturation runs over m3 x R12 x Kt12 "
              f"({time.perf_counter() - t0:.0f} s); {feasible} meet e_wmax <= {EW_AIM_MM} mm "
              f"and no chattering; best {STAGE1_KEEP} by sat cost:")
        print(HEADER)
        for c, th, s in scored[:STAGE1_KEEP]:
            print(row(th, s, None, c))
        keep = [th for _, th, _ in (ok or scored)[:STAGE1_KEEP]]

        # --------------------------------------- stage 2: both, times tau_e
        t1 = time.perf_counter()
        grid2 = [dict(th, tau_e=tau) for th in keep for tau in GRID_TAU]
        jobs = [(th, sw) for th in grid2 for sw in ("sat", "sign")]
        out = pool.map(_worker, jobs, chunksize=2)
        results = [(cost(out[2 * i], out[2 * i + 1], th), th, out[2 * i], out[2 * i + 1])
                   for i, th in enumerate(grid2)]
        results.sort(key=lambda x: x[0])
        print(f"\nstage 2: {len(grid2)} points x (sat, sign) ({time.perf_counter() - t1:.0f} s); "
              "best 15 by full cost:")
        print(HEADER)
        for c, th, s, g in results[:15]:
            print(row(th, s, g, c))

        # ----------------------------------- stage 3: Nelder-Mead polish
        t2 = time.perf_counter()
        best = results[0][1]
        lo = np.log([BOUNDS[k][0] for k in NAMES])
        hi = np.log([BOUNDS[k][1] for k in NAMES])
        cache: dict = {}

        def theta_of(x):
            x = np.clip(x, lo, hi)
            return {k: float(math.exp(v)) for k, v in zip(NAMES, x)}

        def f(x):
            th = theta_of(x)
            key = tuple(round(v, 12) for v in th.values())
            if key not in cache:
                s, g = pool.map(_worker, [(th, "sat"), (th, "sign")])
                oob = float(np.sum(np.maximum(0, lo - x) + np.maximum(0, x - hi)))
                cache[key] = (cost(s, g, th) + 10 * oob, th, s, g)
            return cache[key][0]

        x0 = np.log([best[k] for k in NAMES])
        # Nelder-Mead, then one restart from its best point with a fresh,
        # smaller simplex (the E_sign surface is slightly noisy: chattering).
        nfev, msgs = 0, []
        for step, share in ((0.12, 0.6), (0.04, 0.4)):
            simplex = [x0] + [x0 + np.eye(4)[i] * step for i in range(4)]
            opt = minimize(f, x0, method="Nelder-Mead",
                           options=dict(initial_simplex=np.array(simplex),
                                        maxfev=int(args.maxfev * share), xatol=2e-3, fatol=1e-6))
            nfev += opt.nfev
            msgs.append(opt.message)
            x0 = np.log([min(cache.values(), key=lambda x: x[0])[1][k] for k in NAMES])
        opt.message = "; ".join(msgs)
        polished = sorted(cache.values(), key=lambda x: x[0])
        print(f"\nstage 3: Nelder-Mead in log-parameters plus one restart, {len(cache)} evaluations "
              f"({time.perf_counter() - t2:.0f} s), {opt.message}; best 5:")
        print(HEADER)
        for c, th, s, g in polished[:5]:
            print(row(th, s, g, c))
        c_opt, th_opt, s_opt, g_opt = polished[0]

        # ------------------------------------------- round and re-verify
        th_r = round_theta(th_opt)
        s_r, g_r = pool.map(_worker, [(th_r, "sat"), (th_r, "sign")])
    c_r = cost(s_r, g_r, th_r)
    p_r = urdf_params(th_r)
    print("\nchosen (rounded to datasheet precision) and re-verified:")
    print(f"  m3 = {th_r['m3']:g} kg (wrist point mass); m1 = {FIXED['m1']} kg, m2 = {FIXED['m2']} kg fixed")
    print(f"  motors 1, 2: R = {th_r['R12']:g} Ohm, L = {th_r['L12'] * 1e3:g} mH, "
          f"K_t = K_e = {th_r['Kt12']:g} N m/A (tau_e = {th_r['L12'] / th_r['R12'] * 1e3:.3g} ms)")
    print(f"  motor 3:     R = {FIXED['R3']:g} Ohm (fixed), L = {th_r['L3'] * 1e3:g} mH, "
          f"K_t = K_e = {FIXED['Kt3']:g} N m/A (fixed) (tau_e = {th_r['L3'] / FIXED['R3'] * 1e3:.3g} ms)")
    print(HEADER)
    print(row(th_r, s_r, g_r, c_r))
    for name, r in (("sat ", s_r), ("sign", g_r)):
        print(f"  {name}: E = {r['E']:.3f} J, per motor [{', '.join(f'{e:.3f}' for e in r['Epm'])}] J, "
              f"e_wmax = {r['ew']:.4f} mm, e_w rms = {r['ew_rms']:.4f} mm, "
              f"U sign reversals per motor {[int(v) for v in r['rev']]} "
              f"(max {chat_hz(r):.1f} Hz, mean {r['chat']:.1f} Hz), peak |U| = {r['Upk']:.3f} V")
    checks = {
        f"sat e_wmax < {EW_LIMIT_MM} mm (aim {EW_AIM_MM})": s_r["ew"] < EW_LIMIT_MM,
        f"sat no chattering (< {CHATTER_LIMIT_HZ} Hz every motor)": chat_hz(s_r) < CHATTER_LIMIT_HZ,
        "E_sat within +-25 % of 19.023 J": abs(s_r["E"] / E_SAT_TARGET - 1) <= 0.25,
        "E_sign > 1.5 E_sat": g_r["E"] > 1.5 * s_r["E"],
        "every L in 0.05..5 mH": all(L_RANGE[0] <= p_r[k] <= L_RANGE[1] for k in ("L1", "L3")),
    }
    for k, v in checks.items():
        print(f"  [{'ok' if v else 'FAILED'}] {k}")
    print(f"  E_sat off target by {100 * (s_r['E'] / E_SAT_TARGET - 1):+.2f} %, "
          f"E_sign by {100 * (g_r['E'] / E_SIGN_TARGET - 1):+.2f} %")
    if args.write:
        write_urdf(th_r)
        print(f"  written to {URDF_PATH}")
    print(f"total run time {time.perf_counter() - t0:.0f} s with {args.workers} workers")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
