"""The paper's study: its published numbers, the runs, the claims C1-C7, figures and the report.

:mod:`.data` holds the paper's tables, :mod:`.study` runs the study
(:func:`~pinvsc.run_study`, ``pinvsc paper``), :mod:`.claims` judges the
claims on our numbers, :mod:`.figures` draws, and :mod:`.report` with
:mod:`.report_sections` writes ``report.md``.
"""
