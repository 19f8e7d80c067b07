"""The command line: ``pinvsc paper|simulate|optimize|animate|...``.

:mod:`.parser` builds the argument parser and dispatches (it imports nothing
heavy before the arguments are parsed, so ``--help`` is fast);
:mod:`.commands` and :mod:`.analyses` are the commands, each a thin layer
over the API.
"""

from pinvsc.cli.parser import build_parser, main

__all__ = ["build_parser", "main"]
