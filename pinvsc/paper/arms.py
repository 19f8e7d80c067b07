"""The study's arm: the bundled paper arm, or another description of it (``pinvsc paper --urdf``)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

PAPER_FRAMES = ("tool", "wrist_mass")  # the study reads the tool tip and puts the payload at the wrist


def paper_setup(urdf=None):
    """The study's arm and line, from the bundled paper scenario (``scenarios/paper_arm.toml``).

    ``urdf``: another description of the paper arm (e.g. another calibration of its drives) in place of the
    bundled URDF; it must have the paper arm's three joints and its frames ``tool`` and ``wrist_mass``.
    """
    from pinvsc.errors import ModelError
    from pinvsc.scenario.files import load_scenario
    from pinvsc.scenario.schema import bundled_scenario

    scenario = load_scenario(bundled_scenario())
    if urdf is not None:
        scenario = replace(scenario, arm=replace(scenario.arm, urdf=Path(urdf)))
    arm, ref, _, _ = scenario.build()
    missing = [f for f in PAPER_FRAMES if not arm.model.existFrame(f)]
    if arm.nv != 3 or missing:
        raise ModelError(f"{str(urdf)!r} is not a description of the paper arm: the study needs 3 joints "
                         f"(it has {arm.nv}) and the frames {', '.join(PAPER_FRAMES)}"
                         + (f" (missing: {', '.join(missing)})" if missing else ""))
    return arm, ref
