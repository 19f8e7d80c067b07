"""The paper arm's calibration tool (tools/calibrate_paper_arm.py): its --verify mode on the bundled arm,
and the column-3 reading of the paper's non-optimal e_wmax that its targets rest on."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from pinvsc.paper import data as P

pytestmark = pytest.mark.slow  # the module's runs take seconds each: `pytest -m "not slow"` skips them

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "calibrate_paper_arm.py"


def _tool():
    spec = importlib.util.spec_from_file_location("calibrate_paper_arm", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_targets_are_the_tables_column_3():
    # Tables 1-2, column 3: loop 3 tuned alone, loops 1-2 at the non-optimal gains; loop 3 cannot move the tip
    assert P.NONOPTIMAL["sign"]["ew_max_mm"] == P.TABLE1["ew_max_mm"][2]
    assert P.NONOPTIMAL["sat"]["ew_max_mm"] == P.TABLE2["ew_max_mm"][2]
    assert P.NONOPTIMAL["sat"]["ew_max_mm"] < P.NONOPTIMAL["sat"]["ew_max_mm_below"]


def test_urdf_text_substitutes_only_what_it_is_given():
    tool = _tool()
    assert tool.urdf_text({}) == tool.BASE_TEXT
    text = tool.urdf_text({"N1": 777, "Jm1": 1.5e-6, "L1": 3.0e-3, "Kt1": 0.0021, "U1": 12})
    assert 'value="777"' in text and "1.5e-6" in text and "3.0e-3" in text
    assert text.count('torque_constant="0.0021"') == 1 and text.count('back_emf_constant="0.0021"') == 1
    assert text.count('voltage_limit="12"') == 1
    with pytest.raises(KeyError):
        tool._set_attr("<a b='1'/>", "a", "c", "2")


def test_plausible_names_what_leaves_the_catalogue_ranges():
    tool = _tool()
    inside = {"T": 8e-4, "d": 0, "N": 1000.0, "Jr": 0.9, "tau": 2e-3}
    assert tool.plausible(inside) == []
    assert any("J_m" in s for s in tool.plausible(dict(inside, Jr=1e-4)))  # 1e-10 kg m^2: no such rotor
    assert any(s.startswith("N ") for s in tool.plausible(dict(inside, N=5000.0)))


def test_verify_runs_on_the_bundled_arm_and_meets_its_targets():
    """--verify simulates the bundled URDF as it is; exit 0 only if every check holds."""
    run = subprocess.run([sys.executable, str(TOOL), "--verify"], capture_output=True, text=True, timeout=600,
                         cwd=ROOT)
    out = run.stdout
    assert run.returncode == 0, out + run.stderr
    assert "FAILED" not in out and out.count("[ok]") == 7
    assert "sign band (15 gain sets" in out and "inside, margin" in out
