"""Write the path examples of a 6-DOF arm beside its scenario: circle.toml, square.toml, poses.toml + poses.csv.

Each is the arm's scenario (examples/arms/NAME/NAME.toml: the same drives,
controller, [simulation] and [optimize]) with another [path]:

* circle.toml: what `pinvsc init --path circle` writes from the scenario's q0
  (4 cm radius in 2 s, the tool orientation held);
* square.toml: `pinvsc init --path square` (a closed 4 cm square of 5
  waypoints, corners blended within 5 mm);
* poses.toml + poses.csv: 10 tool poses from the tool's pose at q0, moving
  3 cm along the scenario's line while the tool turns 20 deg about its own z
  axis, orientation = "follow". With --timed the CSV has a t column (the
  poses 2 s apart in all), else the scenario gives duration = 2.0.

    python examples/arms/write_path_examples.py examples/arms/ur5/ur5.toml --timed
    python examples/arms/write_path_examples.py examples/arms/gen3_6dof/gen3_6dof.toml
"""

from __future__ import annotations

import argparse
import re
import tomllib
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pinvsc.scenario.files import load_scenario
from pinvsc.scenario.init_paths import default_shape, path_lines, toml_value

POSES = 10
TURN_DEG = 20.0  # about the tool's z axis, over the poses
MOVE = 0.03  # [m] along the scenario's line
DURATION = 2.0  # [s]


def with_path(text: str, path_text: str) -> str:
    """The scenario ``text`` with its [path] section (header comment to the next section) replaced."""
    new, n = re.subn(r"^\[path\].*?(?=^\[controller\])", lambda _: path_text, text, count=1, flags=re.S | re.M)
    assert n == 1, "the scenario has no [path] section before [controller]"
    return new


def poses_csv(arm, q0, direction, timed: bool) -> str:
    pose = arm.tool_pose(q0)
    s = np.linspace(0.0, 1.0, POSES)
    positions = pose.translation + MOVE * s[:, None] * direction
    turns = Rotation.from_matrix(pose.rotation) * Rotation.from_euler("z", TURN_DEG * s[:, None], degrees=True)
    xyzw = turns.as_quat()
    quat = np.column_stack([xyzw[:, 3], xyzw[:, :3]])  # (w, x, y, z)
    rows = [(["t"] if timed else []) + ["x", "y", "z", "qw", "qx", "qy", "qz"]]
    for k in range(POSES):
        rows.append(([f"{DURATION * s[k]:.6g}"] if timed else [])
                    + [f"{v:.9f}" for v in (*positions[k], *quat[k])])
    return "\n".join(",".join(r) for r in rows) + "\n"


def poses_path(timed: bool, q0) -> str:
    lines = [f"[path]   # {POSES} tool poses (poses.csv): {MOVE * 100:g} cm along the line while the tool turns "
             f"{TURN_DEG:g} deg about its z axis",
             'kind = "poses"     # line | waypoints | circle | poses | joints',
             'file = "poses.csv"     # header t,x,y,z,qw,qx,qy,qz (t optional), relative to this file',
             'orientation = "follow"     # the poses\' orientations, interpolated between them (hold | free | follow)',
             f"q0 = {toml_value(list(q0))}     # start posture (IK seed)"]
    if timed:
        lines.append(f"# duration: none, the file's t column ({DURATION:g} s)")
    else:
        lines.append(f"duration = {DURATION!r}     # [s], or \"shortest\"; the file has no t column")
        lines.append('profile = "trapezoid"     # or "quintic"')
    lines.append("hold = 1.0     # [s] the end pose held after the path")
    return "\n".join(lines) + "\n\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", type=Path)
    ap.add_argument("--timed", action="store_true", help="write a t column in poses.csv")
    args = ap.parse_args()
    text = args.scenario.read_text()
    sc = load_scenario(args.scenario)
    arm = sc.build_arm()
    q0 = np.array(sc.path.q0)
    folder = args.scenario.parent
    for kind in ("circle", "square"):
        label, ref = default_shape(arm, q0, kind)
        (folder / f"{kind}.toml").write_text(with_path(text, "\n".join(path_lines(arm, ref, q0, kind, label)) + "\n"))
        print(f"{folder / f'{kind}.toml'}: {label}, {ref.duration:g} s, orientation {ref.orientation}")
    offset = np.array(tomllib.loads(text)["path"]["offset"], dtype=float)
    (folder / "poses.csv").write_text(poses_csv(arm, q0, offset / np.linalg.norm(offset), args.timed))
    (folder / "poses.toml").write_text(with_path(text, poses_path(args.timed, sc.path.q0)))
    print(f"{folder / 'poses.toml'} and poses.csv: {POSES} poses, {'timed' if args.timed else 'untimed'}")


if __name__ == "__main__":
    main()
