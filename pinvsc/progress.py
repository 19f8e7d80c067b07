"""Progress of long work on stderr: a tqdm bar on a terminal, one line per phase in a log.

Every stage that runs long shows it the same way: the searches, the
optimisations of a pool, the Monte Carlo runs, the Pareto sweep, and the IK
along a long path (:mod:`pinvsc.paths.ik`). A base module, so that every
stage may import it.
"""

from __future__ import annotations

import sys


def progress_bar(enabled, total, desc):
    """A tqdm bar of ``total`` steps on a terminal; in a log (stderr not a terminal) one plain line
    saying the phase started, no carriage-return updates; None when not ``enabled``."""
    if not enabled:
        return None
    if not sys.stderr.isatty():
        print(f"{desc}: started ({total} at most)", file=sys.stderr, flush=True)
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, leave=False, file=sys.stderr, dynamic_ncols=True)
