"""The public entry point: :func:`export_html` checks its arguments, records
the scene (:mod:`pinvsc.viz.animate.scene`) and writes the page
(:mod:`pinvsc.viz.animate.page`)."""

from __future__ import annotations

import math
import numbers
from pathlib import Path

from pinvsc.errors import ParameterError
from pinvsc.viz.animate.geometry import VIEWS
from pinvsc.viz.animate.mesh_files import FACE_BUDGET
from pinvsc.viz.animate.page import page_html, write_page
from pinvsc.viz.animate.scene import build_scene, import_meshcat


# magnify is a typo guard above this: a sub-mm error x 1e6 is drawn kilometres off the scene already,
# and 1e300 overflowed the scene's geometry (auto_magnify picks at most 1000)
MAGNIFY_MAX = 1e6


def _check_args(res, k, fps, speed, magnify):
    """Check the arguments of :func:`export_html`.

    Returns:
        ``(k, fps, speed, magnify)`` as ``int`` and ``float``.

    Raises:
        ParameterError: ``res`` is not a :class:`pinvsc.SimResult`, or a
            value is out of range (the message gives the valid range).
    """
    from pinvsc.sim.results import SimResult

    if not isinstance(res, SimResult):
        raise ParameterError(f"res must be a pinvsc.SimResult (from pinvsc.simulate), got {type(res).__name__}")
    K = res.K
    if isinstance(k, bool) or not isinstance(k, numbers.Integral) or not 0 <= int(k) < K:
        raise ParameterError(f"k={k!r} is not a run of this result; valid: an integer 0 <= k <= {K - 1}")

    def positive(name, value, upper=None):
        ok = (isinstance(value, numbers.Real) and not isinstance(value, bool)
              and math.isfinite(float(value)) and float(value) > 0
              and (upper is None or float(value) <= upper))
        if not ok:
            rng = f"0 < {name} <= {upper:g}" if upper is not None else "a finite number > 0"
            raise ParameterError(f"{name}={value!r} is not valid; valid range: {rng}")
        return float(value)

    return (int(k), positive("fps", fps, 1000.0), positive("speed", speed),
            positive("magnify", magnify, MAGNIFY_MAX))


def export_html(res, path, k: int = 0, fps: float = 30.0, speed: float = 1.0,
                magnify: float = 1.0, loop: bool = False, view: str = "iso",
                face_budget: int = FACE_BUDGET) -> Path:
    """Write run ``k`` of ``res`` as a static, offline Meshcat HTML animation.

    The arm's visual geometry (from ``res.arm.urdf_path``; locked joints at
    their locked positions) follows the recorded joints ``res.traces["q"][k]``,
    sampled at ``fps`` frames per second of playback (joint angles linearly
    interpolated between the 1 ms records). The scene also holds the reference
    tool path (dark, wide, translucent) and the actual tool-tip path (red,
    narrow), each with a marker sphere moving along it.

    Args:
        res: a :class:`pinvsc.SimResult`.
        path: the ``.html`` file to write (written atomically: a temporary
            file in the same folder, then renamed).
        k: the run of the batch, ``0 <= k < res.K``.
        fps: animation frames per second of playback, ``0 < fps <= 1000``.
        speed: playback speed, simulated seconds per second (1 = real time,
            0.1 = ten times slower), > 0.
        magnify: draw the actual path as ``ref + magnify * (actual - ref)``
            (the tool-tip error is sub-millimetre: ``magnify=100`` makes it
            visible); 1 draws the true path. The arm itself is never
            magnified. > 0.
        loop: replay the animation endlessly instead of once.
        view: the camera's initial view: ``"iso"`` (default, from the front
            right and above), ``"front"`` (from -y), ``"side"`` (from +x) or
            ``"top"`` (from +z); each frames the whole arm and the path.
        face_budget: most triangles drawn per mesh file; bigger meshes are
            decimated for display (vertex clustering), >= 100.

    Returns:
        The path written. The page's JSON block lists what was decimated
        (``"decimated"``); :func:`export_report` gives it with the size.

    Raises:
        ParameterError: ``res``, ``k``, ``fps``, ``speed``, ``magnify``,
            ``view`` or ``face_budget`` out of range, or ``path`` cannot be
            written.
        RobotFileError: the arm's URDF or meshes can no longer be loaded.
    """
    return export_report(res, path, k, fps, speed, magnify, loop, view, face_budget)[0]


def export_report(res, path, k: int = 0, fps: float = 30.0, speed: float = 1.0, magnify: float = 1.0,
                  loop: bool = False, view: str = "iso", face_budget: int = FACE_BUDGET):
    """:func:`export_html`, also returning what the page holds.

    Returns:
        ``(path, report)``: the report has ``"bytes"`` (the page's size),
        ``"decimated"`` (per decimated visual: ``visual``, ``file``,
        ``faces`` in the file, ``drawn``) and ``"stand_ins"`` (per link whose
        visual meshes are missing or Git LFS pointers: ``link``, ``files``,
        ``drawn``, what is drawn instead; :mod:`pinvsc.viz.animate.stand_ins`).
    """
    import_meshcat()
    k, fps, speed, magnify = _check_args(res, k, fps, speed, magnify)
    if view not in VIEWS:
        raise ParameterError(f"view={view!r} is not valid; valid: {', '.join(map(repr, VIEWS))}")
    if isinstance(face_budget, bool) or not isinstance(face_budget, numbers.Integral) or face_budget < 100:
        raise ParameterError(f"face_budget={face_budget!r} is not valid; valid: an integer >= 100")
    path = Path(path)
    # Checked before the (slow) scene is built; the parent folders are
    # checked by write_page.
    if path.is_dir():
        raise ParameterError(f"path={str(path)!r} is a directory; give the .html file to write")
    scene = build_scene(res, k, fps, speed, magnify, loop, view, int(face_budget))
    out = write_page(path, page_html(res, k, scene, fps, speed, magnify, loop))
    return out, {"bytes": out.stat().st_size, "decimated": scene.decimated, "stand_ins": scene.stand_ins}
