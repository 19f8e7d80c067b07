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
(T_s = 0.1 ms, horizon Ts = 4.44 s, equilibrium start). A coarse grid over
the fitted parameters is followed by a Nelder-Mead polish (log-parameters,
box-clipped) of the best grid point, then the result is rounded to
datasheet precision and re-verified.

Run:  .venv/bin/python tools/calibrate_paper_arm.py [--workers 2] [--write]
      (--write puts the rounded values into pinvsc/urdf/paper_arm.urdf)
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
    pat = re.compile(rf'(<{re.escape(element)}\b[^>]*?\b{attr}=")[^"]*(")', re.S)
    new, n = pat.subn(rf"\g<1>{value}\g<2>", block, count=1)
    if n != 1:
        raise KeyError(f"{element}@{attr} not found")
    return new


def fmt(x: float) -> str:
    """Shortest faithful decimal text of a (rounded) value."""
    return f"{x:.6g}"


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
            text = re.sub(rf"(<!-- Link {i}: uniform rod, a{i} = 0\.30 m, m{i} = )[0-9.eE+-]+( kg -->)",
                          rf"\g<1>{fmt(m)}\g<2>", text)
    if "m3" in p:
        text = _sub_block(text, "link", "wrist_mass",
                          lambda b: _set_attr(b, "mass", "value", fmt(p["m3"])))
        text = re.sub(r"(<!-- m3 = )[0-9.eE+-]+( kg: a point mass)", rf"\g<1>{fmt(p['m3'])}\g<2>", text)
    for i in (1, 2, 3):
        def ft(b, i=i):
            if f"N{i}" in p:
                b = _set_attr(b, "drake:gear_ratio", "value", fmt(p[f"N{i}"]))
            if f"Jm{i}" in p:
                b = _set_attr(b, "drake:rotor_inertia", "value", f"{p[f'Jm{i}']:.3g}")
            if f"R{i}" in p:
                b = _set_attr(b, "pinvsc:motor", "resistance", fmt(p[f"R{i}"]))
            if f"L{i}" in p:
                b = _set_attr(b, "pinvsc:motor", "inductance", f"{p[f'L{i}']:.3g}")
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
