"""Tool-space references: path geometry, time scaling under joint limits, IK to motor references.

:mod:`.reference` holds :class:`~pinvsc.Reference` and its constructors
(:func:`~pinvsc.line_reference`, :func:`~pinvsc.paper_reference`).
"""
