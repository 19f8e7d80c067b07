"""The study's arm: the bundled paper arm, or another description of it (``pinvsc paper --urdf``)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

PAPER_FRAMES = ("tool", "wrist_mass")  # the study reads the tool tip and puts the payload at the wrist


def paper_setup(urdf=None):
    """The study's arm and line, from the bundled paper scenario (``scenarios/paper_arm.toml``).

    The arm's settings count chattering as the paper does (every change of sign, no band) and add no
    feedforward. ``urdf``: another description of the paper arm (e.g. another calibration of its drives) in place of the
    bundled URDF; it must have the paper arm's three joints and its frames ``tool`` and ``wrist_mass``.
    """
    from pinvsc.scenario.files import load_scenario
    from pinvsc.scenario.schema import bundled_scenario

    scenario = load_scenario(bundled_scenario())
    if urdf is not None:
        _check_paper_arm(urdf)  # before the full build: a vendor arm's meshes are not the point
        scenario = replace(scenario, arm=replace(scenario.arm, urdf=Path(urdf)))
    arm, ref, _, _ = scenario.build()
    # The paper's "chattering" is any change of the voltage's sign: the study counts with no band
    # (SimSettings.chattering_band = 0), and runs without feedforward (the paper's laws have none).
    arm.sim_settings = arm.sim_settings.replace(chattering_band=0.0, feedforward="none")
    return arm, ref


def _check_paper_arm(urdf) -> None:
    """A :class:`ModelError` unless ``urdf`` has the paper arm's 3 joints and its frames ``PAPER_FRAMES``."""
    import xml.etree.ElementTree as ET

    import pinocchio as pin

    from pinvsc.errors import ModelError

    try:
        ET.parse(urdf)  # an XML error named with its line, before urdfdom prints its own
    except ET.ParseError as exc:
        raise ModelError(f"{str(urdf)!r} is not valid XML ({exc})", file=str(urdf)) from exc
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"{str(urdf)!r} cannot be read as a URDF ({str(exc).splitlines()[0][:200]})",
                         file=str(urdf)) from exc
    missing = [f for f in PAPER_FRAMES if not model.existFrame(f)]
    if model.nv != 3 or missing:
        raise ModelError(f"{str(urdf)!r} is not a description of the paper arm: the study needs its 3 joints "
                         f"(this file has {model.nv}) and the frames {', '.join(PAPER_FRAMES)}"
                         + (f" (missing: {', '.join(missing)})" if missing else "")
                         + "; for another arm, run `pinvsc init --urdf FILE` and the scenario commands instead",
                         file=str(urdf))
