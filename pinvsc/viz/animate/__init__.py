"""A simulation result as a static Meshcat HTML animation.

:func:`export_html` writes one self-contained ``.html`` file (the Meshcat
viewer's JavaScript inline, every mesh and keyframe embedded) that any
browser opens from disk, offline, without a server: the arm's visual
geometry follows the recorded joint trajectory of one run, with the
reference tool path and the actual tool-tip path drawn in the scene.

No Meshcat server is started. :class:`meshcat.Visualizer` talks to a
"window"; here the window is :class:`~pinvsc.viz.animate.recorder.SceneRecorder`,
which keeps the scene tree exactly as Meshcat's zmq server would
(``set_object`` / ``set_transform`` / ``set_property`` / ``delete`` /
``set_animation``) and hands it to the page writer, which produces the HTML
the server's ``static_html()`` would, except that the commands are decoded
synchronously and in order (no ``fetch`` of data URLs) and the animation is
replayed last, after the objects it moves. Collada meshes are read with
pycollada into one multi-colour mesh each (:mod:`~pinvsc.viz.animate.meshes`);
Pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer` loads the rest
(primitives, STL/OBJ meshes, URDF colours) into that viewer.

Modules:
    :mod:`~pinvsc.viz.animate.scene`: what is drawn: the run sampled at the
        frames, the paths and markers, the camera, the animation
        (:mod:`~pinvsc.viz.animate.geometry`: the arm's URDF visual model, its
        placements, the camera and the floor grid;
        :mod:`~pinvsc.viz.animate.meshes`: the visuals as Meshcat objects;
        :mod:`~pinvsc.viz.animate.recorder`: the server-less Meshcat window).
    :mod:`~pinvsc.viz.animate.page`: the static HTML page and its atomic writing.
    :mod:`~pinvsc.viz.animate.export`: :func:`export_html`, which checks its
        arguments and joins the two.
"""

from pinvsc.viz.animate.export import export_html
from pinvsc.viz.animate.geometry import CAMERA_FOV_DEG
from pinvsc.viz.animate.recorder import SceneRecorder
from pinvsc.viz.animate.scene import MAX_FRAMES, MAX_PATH_POINTS, REF_COLOR, TOOL_COLOR

__all__ = ["export_html"]
