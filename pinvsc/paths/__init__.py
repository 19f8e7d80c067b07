"""Tool-space references: path geometry, time scaling under joint limits, IK to motor references.

:mod:`.protocol` is the :class:`Path` contract (``p(s)``, tangent, ``R(s)``,
length over ``s`` in [0, 1]) and ``PATHS``, the registry of shapes;
:mod:`.line` its first shape, :class:`Line`; :mod:`.waypoints` the
polyline with blended corners (:class:`Waypoints`) and :class:`Circle`;
:mod:`.poses` the data paths, :class:`Poses` (tool poses) and
:class:`JointTrajectory` (joint rows), read from CSV by :mod:`.tables`; :mod:`.timing` the time
scaling and the hold; :mod:`.ik` the IK along a path; :mod:`.reference`
holds :class:`~pinvsc.Reference` and its constructors
(:func:`~pinvsc.line_reference`, :func:`~pinvsc.paper_reference`,
:func:`path_reference`).
"""

from pinvsc.paths.line import Line
from pinvsc.paths.poses import JointTrajectory, Poses
from pinvsc.paths.protocol import PATHS, Path
from pinvsc.paths.waypoints import Circle, Waypoints

__all__ = ["Circle", "JointTrajectory", "Line", "PATHS", "Path", "Poses", "Waypoints"]
