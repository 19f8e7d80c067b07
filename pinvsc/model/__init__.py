"""The arm: URDF reading and checks, DC drives and friction, loading, :class:`~pinvsc.Robot`.

:mod:`.urdf` reads the drive data a URDF carries, :mod:`.validation` refuses
what Pinocchio's parser would silently accept, :mod:`.xacro_files` expands
xacro, :mod:`.drives` and :mod:`.autodrive` are the motor models and the
default sizing rule, :mod:`.loading` joins Pinocchio's model with the drives,
:mod:`.robot` is the :class:`~pinvsc.Robot` that every later stage takes, and
:mod:`.limits` checks a run against the drives' ratings.
"""
