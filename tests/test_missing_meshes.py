"""Descriptions whose snapshot lacks visual meshes, or holds Git LFS pointers in their place.

Made here from real descriptions: example-robot-data's UR5 with 3 visual
meshes deleted (its links have collision meshes), and Drake's iiwa14
(tests/data/drake_iiwa, no collision geometry) with 3 glTF files replaced by
LFS pointer text. ``init``, ``simulate``, ``optimize`` and ``animate`` all
run, in real subprocesses, each with one warning naming the files; the page
draws each link's stand-in (its collision mesh, or the box of its inertia),
seen in headless Chromium.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import pinvsc
from pinvsc.errors import MeshWarning
from pinvsc.model import packages
from pinvsc.model.loading import example_robot
from pinvsc.model.packages import is_lfs_pointer, missing_meshes
from pinvsc.model.urdf import read_xml
from pinvsc.viz.animate.stand_ins import inertia_box, substitute

ERD = Path(example_robot("ur5")[0]).parents[1]  # .../robots/ur_description
DRAKE = Path(__file__).parent / "data" / "drake_iiwa"
UR5_GONE = ("shoulder", "forearm", "wrist2")  # visual/<name>.dae deleted
IIWA_LFS = ("link_1", "link_3", "link_5")  # visual/<name>.gltf replaced by a pointer
POINTER = ("version https://git-lfs.github.com/spec/v1\n"
           "oid sha256:4d7a214614ab2935c943f9e0ff69d22eadbb8f32b1258daaa5e2ca24d17e2393\nsize 61234\n")
CHROMIUM = Path("/usr/bin/chromium")
QUICK_OPT = ["--maxiter", "3", "--horizon", "0.3", "--quiet", "--set", "optimize.basin_check=0"]


def ur5_copy(folder: Path) -> Path:
    """example-robot-data's UR5 copied as it is (URDF, SRDF, UR5 meshes), 3 visual meshes deleted."""
    pkg = folder / "example-robot-data" / "robots" / "ur_description"
    for sub in ("urdf", "srdf"):
        shutil.copytree(ERD / sub, pkg / sub)
    shutil.copytree(ERD / "meshes" / "ur5", pkg / "meshes" / "ur5")
    for name in UR5_GONE:
        (pkg / "meshes" / "ur5" / "visual" / f"{name}.dae").unlink()
    return pkg / "urdf" / "ur5_robot.urdf"


def iiwa_copy(folder: Path) -> Path:
    """Drake's iiwa14 copied as it is, 3 glTF visuals replaced by Git LFS pointer files."""
    shutil.copytree(DRAKE, folder / "drake_iiwa")
    visual = folder / "drake_iiwa" / "drake_models" / "iiwa_description" / "meshes" / "iiwa14" / "visual"
    for name in IIWA_LFS:
        (visual / f"{name}.gltf").write_text(POINTER)
    return folder / "drake_iiwa" / "drake_models" / "iiwa_description" / "urdf" / "iiwa14_no_collision.urdf"


CASES = {  # name: (make the copy, tool frame, the files the warning must name)
    "ur5": (ur5_copy, "tool0", [f"visual/{n}.dae" for n in UR5_GONE]),
    "iiwa": (iiwa_copy, "iiwa_link_ee", [f"visual/{n}.gltf" for n in IIWA_LFS]),
}


# ------------------------------------------------------------- the library
def test_missing_files_and_lfs_pointers_are_told_apart(tmp_path):
    ur5 = ur5_copy(tmp_path / "a")
    found = missing_meshes(read_xml(ur5), ur5, [])
    assert [m.link for m in found] == ["shoulder_link", "forearm_link", "wrist_2_link"]
    assert not any(m.lfs for m in found)
    iiwa = iiwa_copy(tmp_path / "b")
    found = missing_meshes(read_xml(iiwa), iiwa, [])
    assert [m.link for m in found] == ["iiwa_link_1", "iiwa_link_3", "iiwa_link_5"]
    assert all(m.lfs and is_lfs_pointer(m.path) for m in found)
    assert not is_lfs_pointer(iiwa.parent.parent / "meshes" / "iiwa14" / "visual" / "link_2_grey.gltf")


@pytest.mark.parametrize("name", list(CASES))
def test_the_load_warns_once_naming_every_file(tmp_path, name, monkeypatch):
    make, tool, files = CASES[name]
    urdf = make(tmp_path)
    monkeypatch.setattr(packages, "_WARNED", set())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(2):  # loaded twice, said once
            arm = pinvsc.Robot.from_urdf(urdf, tool_frame=tool, drives="auto")
    said = [str(w.message) for w in caught if issubclass(w.category, MeshWarning)]
    assert len(said) == 1 and arm.nv in (6, 7)
    assert all(f in said[0] for f in files), said
    if name == "iiwa":
        assert "Git LFS pointer" in said[0] and "git lfs pull" in said[0]
    else:
        assert "not found" in said[0] and "LFS" not in said[0]


def test_a_missing_package_warns_with_the_folder_to_give(tmp_path, monkeypatch):
    urdf = ur5_copy(tmp_path)
    moved = tmp_path / "elsewhere"
    (tmp_path / "example-robot-data").rename(moved)  # the URDF's parents no longer hold the package
    urdf = moved / "robots" / "ur_description" / "urdf" / "ur5_robot.urdf"
    monkeypatch.setattr(packages, "_WARNED", set())
    with pytest.warns(MeshWarning, match=r"7 visual meshes.*package 'example-robot-data' not found"):
        pinvsc.Robot.from_urdf(urdf, tool_frame="tool0", drives="auto")


def test_the_inertia_box_has_the_links_inertia():
    # a 2 kg box of sides 0.3 x 0.2 x 0.1 m turned 30 deg about z, its centre off the link origin
    m, sides = 2.0, np.array([0.3, 0.2, 0.1])
    moments = m / 12 * ((sides ** 2).sum() - sides ** 2)  # I_a = m (b^2 + c^2) / 12
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    I = R @ np.diag(moments) @ R.T
    link = ET.fromstring(f"""<link name="l"><inertial><origin xyz="0.1 0 0.2" rpy="0 0 0"/>
      <mass value="{m}"/><inertia ixx="{I[0, 0]}" iyy="{I[1, 1]}" izz="{I[2, 2]}" ixy="{I[0, 1]}"
      ixz="{I[0, 2]}" iyz="{I[1, 2]}"/></inertial></link>""")
    got_sides, centre, rotation = inertia_box(link)
    np.testing.assert_allclose(np.sort(got_sides), np.sort(sides), rtol=1e-9)
    np.testing.assert_allclose(centre, [0.1, 0, 0.2])
    # the box's own inertia, turned by the rotation found, is the link's
    own = m / 12 * ((got_sides ** 2).sum() - got_sides ** 2)
    np.testing.assert_allclose(rotation @ np.diag(own) @ rotation.T, I, atol=1e-12)
    assert inertia_box(ET.fromstring('<link name="l"/>')) is None


def test_substitute_prefers_the_collision_geometry(tmp_path):
    urdf = ur5_copy(tmp_path)
    root = read_xml(urdf)
    stand_ins = substitute(root, urdf, [])
    assert [s["link"] for s in stand_ins] == ["shoulder_link", "forearm_link", "wrist_2_link"]
    for s, name in zip(stand_ins, UR5_GONE):
        assert s["drawn"].startswith("its collision geometry") and f"collision/{name}.stl" in s["drawn"]
        assert s["files"] == [f"package://example-robot-data/robots/ur_description/meshes/ur5/visual/{name}.dae"
                              " (not found)"]
    assert missing_meshes(root, urdf, []) == []  # nothing left to miss


# ----------------------------------------------------------- the commands
def meta_urdf(folder: Path) -> str:
    """The URDF the scenario ``init`` wrote in ``folder`` names."""
    import tomllib

    return str((folder / tomllib.loads((folder / "arm.toml").read_text())["arm"]["urdf"]).resolve())


def _run(*args, cwd):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    return subprocess.run([sys.executable, "-m", "pinvsc.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600, env=env)


def _mesh_warnings(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.startswith("pinvsc: warning:") and "visual mesh" in ln]


@pytest.fixture(scope="module", params=list(CASES))
def case(request, tmp_path_factory):
    """``(name, folder, files, animate's stdout)``: init, simulate, optimize and animate run, one warning each."""
    name = request.param
    make, tool, files = CASES[name]
    folder = tmp_path_factory.mktemp(name)
    urdf = make(folder)
    steps = [("init", "--urdf", str(urdf), "--tool-frame", tool, "--drives", "auto", "-o", "arm.toml"),
             ("simulate", "arm.toml", "--horizon", "0.3", "--out", "sim"),
             ("optimize", "arm.toml", *QUICK_OPT, "--out", "opt.json"),
             ("animate", "arm.toml", "--horizon", "0.3", "--fps", "10", "--out", "arm.html")]
    out = {}
    for args in steps:
        proc = _run(*args, cwd=folder)
        assert proc.returncode in (0, 3), (args, proc.stderr[-3000:])  # 3: the verdict misses, files written
        said = _mesh_warnings(proc.stderr)
        assert len(said) == 1, (args[0], said)
        assert all(f in said[0] for f in files), (args[0], said)
        out[args[0]] = proc
    return name, folder, files, out


@pytest.mark.slow
def test_every_command_runs_and_animate_says_what_it_drew(case):
    name, folder, files, out = case
    assert (folder / "sim" / "metrics.json").is_file() and (folder / "opt.json").is_file()
    lines = [ln for ln in out["animate"].stdout.splitlines() if "drawn without its visual mesh" in ln]
    assert len(lines) == 3 and all(any(f in ln for ln in lines) for f in files), lines
    text = (folder / "arm.html").read_text(encoding="utf-8")
    meta = json.loads(re.search(r'id="pinvsc-animation">(.*?)</script>', text, re.S).group(1))
    drawn = {s["link"]: s["drawn"] for s in meta["stand_ins"]}
    want = "its collision geometry" if name == "ur5" else "a box of its inertia"
    assert len(drawn) == 3 and all(d.startswith(want) for d in drawn.values()), drawn
    assert "drawn without their visual meshes" in text  # the legend says so


@pytest.mark.slow
@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (Debian package chromium)")
def test_the_page_draws_the_stand_ins(case, tmp_path):
    from test_animate_arms import _chromium_probe

    name, folder, files, _ = case
    page = folder / "arm.html"
    meta = json.loads(re.search(r'id="pinvsc-animation">(.*?)</script>', page.read_text(encoding="utf-8"),
                                re.S).group(1))
    probe, log = _chromium_probe(page, tmp_path)
    assert probe["error"] is None, probe["error"]
    # Pinocchio names a link's visuals LINK_0, LINK_1 ... in order: the stand-in comes after those kept
    root = read_xml(Path(meta_urdf(folder)))
    kept = {link.get("name"): sum(1 for v in link.findall("visual") if v.find("geometry/mesh") is None
                                  or not any(f in v.find("geometry/mesh").get("filename") for f in files))
            for link in root.findall("link")}
    want = {f"{s['link']}_{kept[s['link']]}" for s in meta["stand_ins"]}
    nodes = {p: info for p, info in probe["nodes"].items() if p.rsplit("/", 1)[-1] in want}
    assert len(nodes) == 3, (want, sorted(probe["nodes"]))
    for path, info in nodes.items():
        assert info["meshes"] == 1 and info["vertices"] >= 8 and info["bad_materials"] == 0, (path, info)
        (lo, hi) = info["ndc"]
        assert -1 < min(lo[:2]) and max(hi[:2]) < 1, (path, info)  # in view
    # Hiding a stand-in changes the rendered pixels: it is drawn where its link is (one may hide
    # behind another part in this view, not all of them).
    shown = [p for p, info in nodes.items() if info["changed"] > 0.0005 * probe["pixels"]]
    assert len(shown) >= 2, {p: info["changed"] for p, info in nodes.items()}
