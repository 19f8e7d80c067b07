"""Analyses built on the simulation and the search: gain maps, Monte Carlo robustness, error-energy trade-off.

:mod:`.gain_map` is :func:`~pinvsc.landscape`, :mod:`.monte_carlo` is
:func:`~pinvsc.robustness` with :class:`~pinvsc.Perturbations`, whose
parts are the draw/apply pairs of :mod:`.perturbation` (the
``PERTURBATIONS`` registry), and :mod:`.tradeoff` is :func:`~pinvsc.pareto`.
"""
