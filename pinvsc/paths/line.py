"""The straight tool-tip line, the first :class:`~pinvsc.paths.protocol.Path`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pinvsc import checks
from pinvsc.errors import ParameterError
from pinvsc.paths.protocol import Path


@dataclass(frozen=True)
class Line(Path):
    """The segment ``p(s) = start + s (end - start)``, ``s`` in [0, 1], of the tool tip [m]."""

    start: np.ndarray
    end: np.ndarray
    kind = "line"

    def __post_init__(self) -> None:
        start = checks.array("start", self.start, (3,), what="numbers (a 3D point [m])")
        end = checks.array("end", self.end, (3,), what="numbers (a 3D point [m])")
        if np.linalg.norm(end - start) == 0:
            raise ParameterError("start and end are the same point; the line has zero length", name='start')
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and np.array_equal(self.start, other.start) and np.array_equal(
            self.end, other.end)

    __hash__ = None  # arrays: not hashable

    def position(self, s):
        s = np.asarray(s, dtype=float)
        return self.start + (s[..., None] if s.ndim else s) * (self.end - self.start)

    def tangent(self, s):
        s = np.asarray(s, dtype=float)
        delta = self.end - self.start
        return np.broadcast_to(delta, s.shape + (3,)) if s.ndim else delta

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))
