"""Gain optimisation: the objective over a population, the search, many searches on an executor.

:mod:`.objective` turns gain vectors into criterion values (one batched
simulation a population); :mod:`.search` is :func:`~pinvsc.optimize` and
:class:`~pinvsc.TuningResult`; :mod:`.parallel` runs many searches on any
``concurrent.futures.Executor`` (a process pool, or a Dask cluster).
"""
