"""Simulation: settings, compiled kernels, the loop, results, criteria and the acceptance verdict.

:mod:`.settings` is :class:`~pinvsc.SimSettings`; :mod:`.kernels` and
:mod:`.multirate` are the compiled plant and controller steps; :mod:`.loop`
is :func:`~pinvsc.simulate`; :mod:`.results` is :class:`~pinvsc.SimResult`
and its metrics; :mod:`.integrals` the criteria registry (IAE, ISE, ITAE,
ITSE and user criteria); :mod:`.acceptance` what a tuned answer must meet.
"""
