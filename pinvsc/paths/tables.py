"""Reading the CSV tables a path is given by (poses, joint rows): header, numbers, increasing times.

Every error names the file, the line (1 is the header) and the column at fault.
"""

from __future__ import annotations

import csv
from pathlib import Path as FilePath

import numpy as np

from pinvsc.errors import ParameterError

MAX_ROWS = 1_000_000


def read_table(file, what: str) -> tuple[list[str], np.ndarray]:
    """``(header, values (rows, columns))`` of a CSV file with a header line and numbers below it."""
    path = FilePath(file).expanduser()
    if not path.is_file():
        raise ParameterError(f"{what} file {str(path)!r} does not exist or is not a file")
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ParameterError(f"{what} file {str(path)!r} cannot be read as CSV text: {exc}") from exc
    if not rows:
        raise ParameterError(f"{what} file {str(path)!r} is empty; it needs a header line and rows")
    header = [c.strip() for c in rows[0]]
    if len(rows) - 1 > MAX_ROWS:
        raise ParameterError(f"{what} file {str(path)!r} has {len(rows) - 1} rows; at most {MAX_ROWS}")
    values = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ParameterError(f"{what} file {path.name!r} line {i}: {len(row)} values, the header "
                                 f"({','.join(header)}) has {len(header)}")
        for j, cell in enumerate(row):
            try:
                values[i - 2, j] = float(cell)
            except ValueError as exc:
                raise ParameterError(f"{what} file {path.name!r} line {i}, column {header[j]!r}: "
                                     f"{cell.strip()!r} is not a number") from exc
            if not np.isfinite(values[i - 2, j]):
                raise ParameterError(f"{what} file {path.name!r} line {i}, column {header[j]!r}: "
                                     f"{cell.strip()!r} is not finite")
    return header, values


def check_times(times, what: str = "times", line_offset: int | None = None) -> np.ndarray:
    """Times [s] that strictly increase (``line_offset``: name file lines, row 0 at that line)."""
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ParameterError(f"{what} must be finite numbers [s], one per row")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        at = f"line {i + line_offset}" if line_offset is not None else f"row {i}"
        raise ParameterError(f"{what} must increase: {at} has t = {t[i]:g} s after t = {t[i - 1]:g} s")
    return t
