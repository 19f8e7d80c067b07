"""``pinvsc paper --urdf``: the study on another description of the paper arm (issue 22: claims judged on
more than one plausible calibration)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pinvsc.errors import ModelError, ParameterError
from pinvsc.paper.arms import paper_setup
from pinvsc.paper.config import StudyConfig
from pinvsc.paper.study import run_study

VARIANTS = Path(__file__).resolve().parents[1] / "examples" / "paper_variants"
CAL2 = VARIANTS / "paper_arm_cal2.urdf"


def test_a_variant_urdf_replaces_the_bundled_arm():
    arm, ref = paper_setup(CAL2)
    bundled, _ = paper_setup()
    assert arm.drives[0].gear_ratio == 300.0 and bundled.drives[0].gear_ratio != 300.0
    assert arm.sim_settings.sample_period == 8e-4  # its own digital controller, from its URDF
    assert ref.sample(np.array([0.0]))["q"].shape[-1] == 3


def test_every_variant_is_a_paper_arm_with_plausible_drives():
    for path in sorted(VARIANTS.glob("*.urdf")):
        arm, _ = paper_setup(path)
        assert arm.nv == 3 and arm.model.existFrame("wrist_mass"), path


def test_the_variant_is_part_of_the_settings_a_resume_checks(tmp_path):
    copy = tmp_path / "arm.urdf"
    copy.write_text(CAL2.read_text())
    a = StudyConfig.make(True, copy)
    assert a.urdf == str(copy.resolve()) and len(a.urdf_sha256) == 64
    copy.write_text(CAL2.read_text().replace('value="300"', 'value="310"', 1))
    assert StudyConfig.make(True, copy).urdf_sha256 != a.urdf_sha256
    assert StudyConfig.make(True).urdf is None


def test_an_arm_that_is_not_the_paper_arm_is_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "out"
    other = tmp_path / "other.urdf"
    other.write_text(CAL2.read_text().replace('"wrist_mass"', '"wrist_load"'))  # no wrist frame for the payload
    with pytest.raises(ModelError, match=r"not a description of the paper arm.*missing: wrist_mass"):
        run_study(out, quick=True, urdf=other)
    assert not out.exists()
    with pytest.raises(ParameterError, match="urdf: cannot read"):
        run_study(out, quick=True, urdf=tmp_path / "missing.urdf")
    assert not out.exists()


def test_cli_refuses_a_missing_urdf(tmp_path, capsys):
    from pinvsc.cli.parser import main

    assert main(["paper", "--quick", "--out", str(tmp_path / "o"), "--urdf", str(tmp_path / "nope.urdf")]) == 2
    err = capsys.readouterr().err
    assert "nope.urdf" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_a_vendor_arm_is_pointed_to_the_scenario_commands(tmp_path):
    """A real 6-joint description (example-robot-data's UR5, meshes unresolved) is refused as not the
    paper arm, before its meshes are looked for; a file that is not XML is named with its line."""
    from pinvsc.model.loading import example_robot

    urdf, _ = example_robot("ur5")
    with pytest.raises(ModelError, match=r"this file has 6\).*pinvsc init --urdf"):
        run_study(tmp_path / "o", quick=True, urdf=urdf)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'>\n  <link name='a'>\n</robot>\n")
    with pytest.raises(ModelError, match=r"not valid XML .*line 3"):
        run_study(tmp_path / "o", quick=True, urdf=bad)
    assert not (tmp_path / "o").exists()
