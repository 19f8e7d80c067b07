"""The static HTML page of an animation, and its writing.

The page inlines Meshcat's viewer script (``viewer/dist/main.min.js``),
then the recorded scene as base64 msgpack commands, which it decodes and
replays synchronously, in order (no ``fetch`` of data URLs), animation
last; a command that throws is logged (``console.error``) and skipped. A
legend (top left) gives the controller, the colours, the magnification,
the tool frame's axes, e_w,max and the playback; a JSON block
``<script type="application/json" id="pinvsc-animation">`` records the
same for tools and tests. :func:`write_page` writes the file atomically
through :func:`pinvsc.io.write_text`.
"""

from __future__ import annotations

import base64
import html as _html
import json
from pathlib import Path

import numpy as np

from pinvsc.errors import ParameterError, RobotFileError
from pinvsc.io import write_text
from pinvsc.viz.animate.scene import REF_COLOR, TOOL_COLOR, Scene
from pinvsc.viz.animate.triads import AXIS_COLORS

_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
  body {{ margin: 0; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
  #pinvsc-legend {{
    position: absolute; left: 10px; top: 10px; padding: 6px 10px;
    background: rgba(255, 255, 255, 0.85); border-radius: 4px; pointer-events: none;
    font: 13px/1.45 sans-serif; color: #222;
  }}
  #pinvsc-legend .swatch {{ display: inline-block; width: 22px; height: 4px;
    vertical-align: middle; margin-right: 6px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="pinvsc-legend">
  <b>{title}</b><br>
  {legend}
</div>
<script>
{meshcat_js}
</script>
<script type="application/json" id="pinvsc-animation">{meta}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var pinvscCommands = [
{commands}
];
(function () {{
  function bytes(b64) {{
    var bin = atob(b64), out = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }}
  for (var i = 0; i < pinvscCommands.length; i++) {{
    // One command that fails (a mesh three.js cannot parse) must not drop the rest.
    try {{
      viewer.handle_command_bytearray(bytes(pinvscCommands[i]));
    }} catch (err) {{
      console.error("pinvsc: Meshcat command " + i + " failed: Error " + err);
    }}
  }}
}})();
</script>
</body>
</html>
"""


def _meshcat_js() -> str:
    """Meshcat's viewer script, safe to inline in a ``<script>`` element.

    Raises:
        RobotFileError: the script of the installed meshcat cannot be read.
    """
    import meshcat

    js = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    try:
        text = js.read_text(encoding="utf-8")
    except OSError as exc:
        raise RobotFileError(f"the Meshcat viewer script {str(js)!r} cannot be read: {exc}", file=str(js)) from exc
    # Inline in <script>: a literal "</script" would end the element early.
    return text.replace("</script", "<\\/script")


def _json_in_html(obj) -> str:
    """``obj`` as JSON that cannot close the ``<script>`` element holding it."""
    return json.dumps(obj).replace("</", "<\\/")


def _page(title: str, legend_lines: list[str], meta: dict, commands: list[bytes]) -> str:
    """The whole page.

    Args:
        title: the page title and legend heading (plain text, escaped here).
        legend_lines: the legend's lines (HTML).
        meta: the JSON metadata block.
        commands: the scene as msgpack blobs, in replay order.

    Returns:
        The HTML text.
    """
    blobs = ",\n".join('"' + base64.b64encode(c).decode("ascii") + '"' for c in commands)
    return _PAGE.format(
        title=_html.escape(title),
        legend="<br>\n  ".join(legend_lines),
        meshcat_js=_meshcat_js(),
        meta=_json_in_html(meta),
        commands=blobs,
    )


def _controller_label(desc: dict) -> str:
    """The controller's legend line (HTML), e.g. ``VSC sat: λ = 20, γ = 6``.

    Args:
        desc: the controller's ``describe()`` dict (``type``, optional
            ``switch``, then gains, scalar or per joint).
    """
    def fmt(v):
        a = np.atleast_1d(np.asarray(v, dtype=float))
        if np.all(a == a[0]):
            return f"{a[0]:.4g}"
        return "[" + ", ".join(f"{x:.4g}" for x in a) + "]"

    names = {"lam": "&lambda;", "gamma": "&gamma;", "k_sigma": "K<sub>&sigma;</sub>",
             "delta": "&delta;", "kp": "K<sub>p</sub>", "kd": "K<sub>d</sub>"}
    kind = desc.get("type", "controller")
    head = f"{kind} {desc['switch']}" if "switch" in desc else kind
    gains = [f"{names.get(n, _html.escape(n))} = {fmt(v)}" for n, v in desc.items()
             if n not in ("type", "class", "source", "switch")]  # the description's keys, not gains
    return _html.escape(head) + (": " + ", ".join(gains) if gains else "")


def _triad_line(scene: Scene) -> str:
    """The legend's line (HTML) for the tool frame's axes and the reference's."""
    css = ", ".join(f"#{c:06x} {100 * i // 3}% {100 * (i + 1) // 3}%" for i, c in enumerate(AXIS_COLORS))
    swatch = f'<span class="swatch" style="background:linear-gradient(90deg, {css})"></span>'
    ref = ("the reference's translucent" if scene.triads["reference"] is not None
           else "no reference frame: orientation free")
    return f"{swatch}tool frame axes x, y, z ({scene.triads['length_m'] * 100:.3g} cm; {ref})"


def _legend(res, k: int, scene: Scene, desc: dict, fps: float, speed: float,
            magnify: float) -> list[str]:
    """The legend's lines (HTML): controller, colours, e_w,max, playback, divergence."""
    frames = scene.frames
    horizon = frames.t_end - frames.t0
    ref_css, tool_css = f"#{REF_COLOR:06x}", f"#{TOOL_COLOR:06x}"
    mag_text = "" if magnify == 1.0 else f", deviation from the reference &times;{magnify:g}"
    feedforward = getattr(res.sim_settings, "feedforward", "none")
    legend = [
        _controller_label(desc) + ("" if feedforward == "none" else f" + the {feedforward} feedforward"),
        f'<span class="swatch" style="background:{ref_css};opacity:0.6"></span>reference tool path',
        f'<span class="swatch" style="background:{tool_css}"></span>actual tool-tip path{mag_text}',
        _triad_line(scene),
        f"e<sub>w,max</sub> = {scene.ew_max_mm:.4g} mm; {horizon:.3g} s simulated, "
        f"played at {speed:g}&times; real time, {fps:g} fps",
    ]
    if bool(res.diverged[k]):
        legend.append(f"<b>run diverged at t = {float(res.diverged_at[k]):.4g} s</b>")
    if scene.stand_ins:
        names = ", ".join(_html.escape(s["link"]) for s in scene.stand_ins)
        legend.append(f"drawn without their visual meshes (missing files): {names}")
    return legend


def _meta(res, k: int, scene: Scene, desc: dict, fps: float, speed: float, magnify: float,
          loop: bool) -> dict:
    """The page's JSON metadata (times in s, e_w,max in mm)."""
    frames = scene.frames
    return {
        "generator": "pinvsc.export_html", "robot": scene.root, "run": k, "runs": res.K,
        "frames": int(len(frames.key_t)), "fps": fps, "speed": speed, "magnify": magnify,
        "t_start": frames.t0, "t_end": frames.t_end, "duration_s": float(frames.key_t[-1] / fps),
        "ew_max_mm": scene.ew_max_mm, "controller": desc, "nodes": scene.nodes, "loop": bool(loop),
        "diverged": bool(res.diverged[k]), "view": scene.view, "decimated": scene.decimated,
        "triads": scene.triads, "stand_ins": scene.stand_ins,
    }


def page_html(res, k: int, scene: Scene, fps: float, speed: float, magnify: float,
              loop: bool) -> str:
    """The page of run ``k`` of ``res`` showing ``scene``.

    Args:
        res: the :class:`pinvsc.SimResult` the scene was built from.
        k: the run shown.
        scene: the recorded scene (:func:`pinvsc.viz.animate.scene.build_scene`).
        fps: animation frames per second of playback.
        speed: simulated seconds per second of playback.
        magnify: the drawn deviation factor of the actual path.
        loop: whether the animation repeats endlessly.

    Returns:
        The HTML text.
    """
    arm = res.arm
    desc = res.controller.select(k, arm.nv).describe() if res.K > 1 else res.controller.describe()
    title = f"pinvsc: {scene.root}, run {k} of {res.K}"
    legend = _legend(res, k, scene, desc, fps, speed, magnify)
    meta = _meta(res, k, scene, desc, fps, speed, magnify, loop)
    return _page(title, legend, meta, scene.commands)


def write_page(path: Path, text: str) -> Path:
    """Write the page ``text`` to ``path`` atomically (:func:`pinvsc.io.write_text`).

    Missing parent folders are created; the file gets the usual
    ``0666 & ~umask`` mode, since an animation is meant to be shared.

    Args:
        path: the ``.html`` file.
        text: the page.

    Returns:
        ``path``.

    Raises:
        ParameterError: ``path`` cannot be written (a parent is a file, no
            permission, disk full, ...); the message names ``path``.
    """
    for folder in path.parents:
        if folder.exists():
            if not folder.is_dir():
                raise ParameterError(f"path={str(path)!r} cannot be written: {str(folder)!r} is a file, "
                                     "not a folder")
            break
    try:
        return write_text(path, text)
    except OSError as exc:  # write_text has removed its temporary file
        raise ParameterError(f"path={str(path)!r} cannot be written: {exc.strerror or exc}") from exc
