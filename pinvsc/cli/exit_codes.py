"""The exit status of ``pinvsc``: what a script can gate on (``pinvsc --help`` prints :data:`HELP`)."""

EXIT_OK = 0  # done; simulate and optimize: the verdict meets every constraint
EXIT_ERROR = 1  # another error (a pipe closed while writing ...)
EXIT_BAD_INPUT = 2  # a scenario, flag or file refused (a PinvscError): nothing was run
EXIT_MISSED = 3  # simulate, optimize: the verdict misses a constraint; the result files are still written

HELP = f"""exit status:
  {EXIT_OK}    done; for simulate and optimize: the verdict meets every constraint
  {EXIT_BAD_INPUT}    bad input (a scenario, flag or file refused; nothing was run)
  {EXIT_MISSED}    simulate, optimize: the run or the tuned gains MISS a constraint of the verdict
       (the result files are still written; optimize's status is then 4, infeasible)
  {EXIT_ERROR}    another error; 130 interrupted (Ctrl-C), 143 terminated (SIGTERM)"""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so the same clean-up as Ctrl-C runs (results kept, workers stopped).

    Here, beside the exit codes, so that the parser (which raises it) and the commands (which tell it
    from Ctrl-C) share the class without importing each other.
    """
