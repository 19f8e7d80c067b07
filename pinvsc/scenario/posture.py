"""Where ``pinvsc init`` starts the arm: the description's own posture when it has one, else a rule.

**The description's own.** An SRDF beside the URDF (or given, ``--srdf``)
may name postures (``<group_state name=... >``, MoveIt's); the first of
:data:`SRDF_STATES` it holds is taken when it gives every moving joint of
the arm, lies inside the limits, can be held (below) and is not singular.
Otherwise init says why and falls back on the rule. "Beside" is the URDF's
folder, or a ``srdf/`` or ``config/`` folder next to it: a file of the
URDF's name (``panda.urdf``, ``srdf/panda.srdf``; ``.srdf.xacro`` too), or
the only ``.srdf`` file there.

**The rule.** The best of the neutral posture, the middle of the limits
and 200 seeded uniform postures, scored by the manipulability of the tool
Jacobian (the product of its largest singular values, as many as its rank
at the most dexterous candidate: a wrist singularity counts; a free
orientation scores the 3 position rows), among those that

* keep each joint at least :data:`LIMIT_MARGIN` of its range from its limits,
* need at most :data:`HOLD_SHARE` of each drive's stall torque against gravity,
* put the tool at least :data:`BASE_CLEARANCE` of the arm's reach, and every
  joint's origin, above the **base plane**: the plane through the origin of
  the link the arm's first moving joint hangs from, square to gravity. A
  table-mounted arm then starts over the table, not in it (before this rule
  init put the UR10e's tool 0.37 m below its base, the UR5's 0.30 m). Where
  no candidate clears it (an arm whose tool cannot rise above its base: a
  horizontal planar arm), the condition is dropped, and said.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pinvsc.errors import ScenarioError

LIMIT_MARGIN = 0.1  # of each joint's range
HOLD_SHARE = 0.4  # of the stall torque, at most, to hold the start posture (below gamma = U_max / 2)
BASE_CLEARANCE = 0.1  # of the reach: the tool at least this far above the base plane
JOINT_SLACK = 1e-3  # [m] how far below the base plane a joint's origin may be (its housing sits on the base)
SAMPLES = 200  # random candidates besides the neutral posture and the middle of the limits
SRDF_STATES = ("home", "ready", "default")  # the SRDF group states init takes, in this order


@dataclass(frozen=True)
class Posture:
    """A start posture and the rule that chose it.

    Attributes:
        q: the joint positions ``(nv,)`` [rad or m].
        rule: how it was chosen, in words (the scenario's ``q0`` comment).
        height: the tool's height above the base plane at ``q`` [m].
        source: where it came from, in short (``"init's rule"``, ``"SRDF 'home' (arm.srdf)"``, ``"--q0"``).
    """

    q: np.ndarray
    rule: str
    height: float
    source: str = "init's rule"

    @property
    def summary(self) -> str:
        """``source; tool H m above the base plane``, what ``init`` prints."""
        return f"{self.source}; tool {self.height:.3g} m above the base plane"


def reach(arm) -> float:
    """The arm's reach [m]: the joint offsets summed along the chain from the base to the tool frame."""
    model = arm.model
    frame = model.frames[arm.tool_frame_id]
    total, j = float(np.linalg.norm(frame.placement.translation)), frame.parentJoint
    while j > 0:
        total += float(np.linalg.norm(model.jointPlacements[j].translation))
        j = model.parents[j]
    return total


def base_point(arm) -> np.ndarray:
    """The origin [m, world] of the link the first moving joint of the tool's chain hangs from."""
    import pinocchio as pin

    model = arm.model
    j = model.frames[arm.tool_frame_id].parentJoint
    while j > 0 and model.parents[j] > 0:
        j = model.parents[j]
    if j == 0:
        return np.zeros(3)
    joint_frame = model.getFrameId(model.names[j], pin.FrameType.JOINT)
    parent = model.frames[joint_frame].parentFrame  # the link it hangs from (fixed to the world)
    return np.asarray(model.frames[parent].placement.translation, dtype=float).copy()


def up(arm) -> np.ndarray:
    """The unit vector against gravity (world z when gravity is zero)."""
    g = np.asarray(arm.model.gravity.linear, dtype=float)
    n = float(np.linalg.norm(g))
    return -g / n if n > 0 else np.array([0.0, 0.0, 1.0])


def base_height(arm, q) -> float:
    """The tool's height [m] above the base plane (:func:`base_point`, square to gravity) at ``q``."""
    return float((arm.tool_position(np.asarray(q, dtype=float)) - base_point(arm)) @ up(arm))


def joints_height(arm, q) -> float:
    """The height [m] above the base plane of the lowest joint origin of the arm at ``q``."""
    import pinocchio as pin

    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, np.asarray(q, dtype=float))
    points = np.array([data.oMi[j].translation for j in range(1, arm.model.njoints)])
    return float(((points - base_point(arm)) @ up(arm)).min())


def _rows(orientation: str) -> int:
    return 3 if orientation == "free" else 6  # a free orientation: the position Jacobian


def _singular_values(arm, q, orientation: str) -> np.ndarray:
    return np.linalg.svd(arm.tool_jacobian(q)[:_rows(orientation)], compute_uv=False)


def _rank(arm, cands, orientation: str) -> int:
    """The tool Jacobian's rank at its most dexterous candidate (a planar arm's position Jacobian: 2)."""
    ranks = []
    for q in cands:
        sv = _singular_values(arm, q, orientation)
        ranks.append(int(np.sum(sv > 1e-9 * max(sv[0], 1e-300))))
    return max(ranks)


def sampling_box(arm) -> tuple[np.ndarray, np.ndarray]:
    """The joints' limits, a continuous joint's taken as [-pi, pi]."""
    lo, hi = arm.lower_limits, arm.upper_limits
    return np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)


def candidates(arm, seed: int = 0, samples: int = SAMPLES) -> list[np.ndarray]:
    """The neutral posture, the middle of the limits and ``samples`` seeded uniform postures in the limits."""
    lo, hi = sampling_box(arm)
    rng = np.random.default_rng(seed)
    return [np.clip(arm.neutral(), lo, hi), 0.5 * (lo + hi)] + list(rng.uniform(lo, hi, (samples, arm.nv)))


def _holds(arm, q) -> bool:
    from pinvsc.model.limits import stall_torque

    return bool(np.all(np.abs(arm.gravity(q)) <= HOLD_SHARE * stall_torque(arm)))


def _score(arm, q, lo, hi, orientation: str, rank: int, floor: float | None) -> float:
    """The candidate's manipulability, or -1 where it breaks a condition of the rule."""
    span = hi - lo
    if np.any(q < lo + LIMIT_MARGIN * span) or np.any(q > hi - LIMIT_MARGIN * span) or not _holds(arm, q):
        return -1.0
    if floor is not None and (base_height(arm, q) < floor or joints_height(arm, q) < -JOINT_SLACK):
        return -1.0
    return float(np.prod(_singular_values(arm, q, orientation)[:rank]))


def rule_posture(arm, orientation: str, seed: int = 0, samples: int = SAMPLES) -> Posture:
    """The posture of the module's rule (the highest-scoring candidate) and the rule in words.

    Raises:
        ScenarioError: no candidate meets the conditions (give ``--q0``).
    """
    lo, hi = sampling_box(arm)
    cands = candidates(arm, seed, samples)
    rank = _rank(arm, cands, orientation)
    floor = BASE_CLEARANCE * reach(arm)
    scores = [_score(arm, q, lo, hi, orientation, rank, floor) for q in cands]
    cleared = max(scores) > 0
    if not cleared:  # the tool cannot rise above the base plane (a horizontal planar arm): drop the clearance
        scores = [_score(arm, q, lo, hi, orientation, rank, None) for q in cands]
    best = int(np.argmax(scores))
    if scores[best] <= 0:
        raise ScenarioError(
            "no start posture found: every candidate is near a joint limit, singular, or needs more "
            f"than {HOLD_SHARE:.0%} of a drive's stall torque against gravity; give one with --q0")
    q = np.round(cands[best], 4)
    height = base_height(arm, q)
    above = (f"the tool >= {floor:.3g} m ({BASE_CLEARANCE:.0%} of the reach) and every joint above the base plane"
             if cleared else f"no candidate has the tool {floor:.3g} m above the base plane: that condition dropped")
    rule = (f"init's rule: the most dexterous of {len(cands)} postures with {above}, each joint >= "
            f"{LIMIT_MARGIN:.0%} of its range from its limits, <= {HOLD_SHARE:.0%} of each stall torque to hold "
            f"(tool {height:.3g} m above the base plane)")
    return Posture(q, rule, height)


# ------------------------------------------------------------------- SRDF
def srdf_beside(urdf: Path) -> Path | None:
    """The SRDF beside ``urdf`` (module doc), or None."""
    urdf = Path(urdf)
    stem = urdf.name
    for suffix in (".xacro", ".urdf"):
        stem = stem.removesuffix(suffix)
    for folder in (urdf.parent, urdf.parent.parent / "srdf", urdf.parent.parent / "config"):
        if not folder.is_dir():
            continue
        named = [folder / f"{stem}.srdf", folder / f"{stem}.srdf.xacro"]
        found = [p for p in named if p.is_file()]
        if found:
            return found[0]
        every = sorted(folder.glob("*.srdf"))
        if len(every) == 1:
            return every[0]
    return None


def srdf_states(srdf: Path, package_dirs=(), xacro_args=None) -> dict[str, dict[str, float]]:
    """The SRDF's group states: ``name -> {joint: value}`` (a state given twice: its groups merged).

    Raises:
        ScenarioError: the file cannot be read, or a value is not a number (named).
    """
    from pinvsc.errors import RobotFileError
    from pinvsc.model.urdf import read_xml

    try:
        root = read_xml(Path(srdf), list(package_dirs), xacro_args)
    except RobotFileError as exc:
        raise ScenarioError(f"--srdf {str(srdf)!r}: {exc}", key="--srdf", value=str(srdf)) from exc
    states: dict[str, dict[str, float]] = {}
    for state in root.findall("group_state"):
        joints = states.setdefault(state.get("name", ""), {})
        for joint in state.findall("joint"):
            try:
                joints[joint.get("name", "")] = float(joint.get("value", "").split()[0])
            except (ValueError, IndexError) as exc:
                raise ScenarioError(f"{str(srdf)!r}: group_state {state.get('name')!r}, joint "
                                    f"{joint.get('name')!r}: value {joint.get('value')!r} is not a number",
                                    key="--srdf", value=str(srdf)) from exc
    return states


def _srdf_trouble(arm, q, orientation: str, rank: int) -> str | None:
    """Why an SRDF posture cannot start the scenario (None: it can)."""
    lo, hi = sampling_box(arm)
    outside = [n for n, v, a, b in zip(arm.joint_names, q, lo, hi) if not a <= v <= b]
    if outside:
        return f"joints {outside} are outside their limits"
    if not _holds(arm, q):
        return f"holding it needs more than {HOLD_SHARE:.0%} of a drive's stall torque"
    sv = _singular_values(arm, q, orientation)
    if int(np.sum(sv > 1e-6 * max(sv[0], 1e-300))) < rank:
        return f"it is singular (the tool Jacobian's rank is below {rank})"
    return None


def srdf_posture(arm, srdf: Path, orientation: str, package_dirs=(), xacro_args=None, log=print) -> Posture | None:
    """The first usable :data:`SRDF_STATES` posture of ``srdf``, or None (``log`` says why not)."""
    states = srdf_states(srdf, package_dirs, xacro_args)
    named = [n for n in SRDF_STATES if n in states]
    if not named:
        log(f"{str(srdf)!r} has no group state named {' or '.join(SRDF_STATES)}: init's rule chooses the start")
        return None
    rank = _rank(arm, candidates(arm, samples=20), orientation)  # the rank the arm reaches (its neutral may be singular)
    for name in named:
        given = states[name]
        missing = [j for j in arm.joint_names if j not in given]
        if missing:
            why = f"it does not give joints {missing}"
        else:
            q = np.round(np.array([given[j] for j in arm.joint_names], dtype=float), 4)
            why = _srdf_trouble(arm, q, orientation, rank)
            if why is None:
                height = base_height(arm, q)
                return Posture(q, f"the SRDF group state {name!r} ({Path(srdf).name}; tool {height:.3g} m above the "
                                  "base plane)", height, f"SRDF {name!r} ({Path(srdf).name})")
        log(f"SRDF group state {name!r} of {str(srdf)!r} not used: {why}")
    return None


def start_posture(arm, orientation: str, urdf=None, srdf=None, package_dirs=(), xacro_args=None,
                  log=print) -> Posture:
    """The start posture ``init`` writes: the SRDF's (given, else beside ``urdf``) when usable, else the rule."""
    srdf = Path(srdf) if srdf is not None else (srdf_beside(Path(urdf)) if urdf is not None else None)
    if srdf is not None:
        if not srdf.is_file():
            raise ScenarioError(f"--srdf {str(srdf)!r}: no such file", key="--srdf", value=str(srdf))
        found = srdf_posture(arm, srdf, orientation, package_dirs, xacro_args, log)
        if found is not None:
            return found
    return rule_posture(arm, orientation)


def given_posture(arm, q0) -> Posture:
    """``--q0`` as a :class:`Posture` (its length checked)."""
    q = np.asarray(q0, dtype=float)
    if q.shape != (arm.nv,):
        raise ScenarioError(f"--q0 has {q.size} values; the arm has {arm.nv} joints: {arm.joint_names}")
    height = base_height(arm, q)
    return Posture(q, f"given (--q0; tool {height:.3g} m above the base plane)", height, "--q0")
