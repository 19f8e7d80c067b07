"""Argument checks shared by the API's entry points.

Every check raises a :class:`pinvsc.errors.ParameterError` (or a subclass)
whose message names the argument, the value received and what is valid.
The checks return the value in the form the caller computes with (a float,
an int, an array); for valid input they return exactly what ``float(v)``,
``int(v)`` or ``np.asarray(v, float)`` would, so results do not change.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping

import numpy as np

from pinvsc.errors import OptimizationError, ParameterError, ResourceError

GIB = 2.0**30
# A run refuses to start when its arrays would take more than this [bytes]
# (docs/simulation.md, "Memory"); pinvsc.checks.MEMORY_LIMIT may be raised.
MEMORY_LIMIT = 4 * 2**30
# Search bounds beyond this magnitude (or spanning more decades than this
# ratio) overflow the laws' arithmetic and the log-scale scans: refused.
BOUND_MAX = 1e12


def is_real(value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Real):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def _range_text(lo, hi, lo_open, hi_open) -> str:
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '<='} {hi:g}")
    return " and ".join(parts)


def real(name: str, value, lo=None, hi=None, *, lo_open=False, hi_open=False, allow_none=False,
         unit: str = "") -> float | None:
    """A finite real number in the given range (bools and text refused)."""
    if value is None and allow_none:
        return None
    rng = _range_text(lo, hi, lo_open, hi_open)
    need = f"a finite number{' ' + rng if rng else ''}{f' [{unit}]' if unit else ''}" + (
        " or None" if allow_none else "")
    if not is_real(value):
        raise ParameterError(f"{name}={value!r} is not valid: it must be {need}", name=name, value=value)
    x = float(value)
    bad = not math.isfinite(x)
    bad = bad or (lo is not None and (x <= lo if lo_open else x < lo))
    bad = bad or (hi is not None and (x >= hi if hi_open else x > hi))
    if bad:
        raise ParameterError(f"{name}={value!r} is not valid: it must be {need}", name=name, value=value)
    return x


def whole(name: str, value, lo=None, hi=None, *, allow_none=False, what: str = "a whole number") -> int | None:
    """A whole number (an int, or a float with no fraction) in ``[lo, hi]``."""
    if value is None and allow_none:
        return None
    rng = _range_text(lo, hi, False, False)
    need = f"{what}{' ' + rng if rng else ''}" + (" or None" if allow_none else "")
    ok = is_real(value) and math.isfinite(float(value)) and float(value) == int(value)
    if ok:
        i = int(value)
        ok = (lo is None or i >= lo) and (hi is None or i <= hi)
    if not ok:
        raise ParameterError(f"{name}={value!r} is not valid: it must be {need}", name=name, value=value)
    return int(value)


def flag(name: str, value, *, allow_none=False) -> bool | None:
    """A bool (numpy bools too)."""
    if value is None and allow_none:
        return None
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name}={value!r} must be True or False" + (" (or None)" if allow_none else ""),
                             name=name, value=value)
    return bool(value)


def array(name: str, value, shape: tuple | None = None, *, what: str = "numbers") -> np.ndarray:
    """A finite float array (of ``shape`` if given)."""
    try:
        if isinstance(value, (str, bytes)) or value is None:
            raise TypeError
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name}={value!r} is not an array of {what}"
                             + (f" of shape {shape}" if shape else ""), name=name, value=value) from exc
    if shape is not None and arr.shape != tuple(shape):
        raise ParameterError(f"{name} has shape {arr.shape}, expected {tuple(shape)} ({what})", name=name, value=value)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}={value!r} must be finite (no NaN or inf)", name=name, value=value)
    return arr


def rotation(name: str, value, tol: float = 1e-6) -> np.ndarray:
    """A 3x3 rotation matrix: finite, orthonormal, det +1 (within ``tol``)."""
    R = array(name, value, (3, 3), what="a 3x3 rotation matrix")
    ortho = float(np.max(np.abs(R.T @ R - np.eye(3))))
    det = float(np.linalg.det(R))
    if ortho > tol or abs(det - 1.0) > tol:
        raise ParameterError(
            f"{name} is not a rotation matrix: |R^T R - I| = {ortho:.3g}, det R = {det:.6g}; a rotation "
            f"is orthonormal with det +1 (within {tol:g})", name=name, value=value)
    return R


def keywords(where: str, given: Iterable[str], valid: Iterable[str]) -> None:
    """Refuse keywords of ``given`` not in ``valid``, listing the valid ones."""
    valid = list(valid)
    unknown = sorted(set(given) - set(valid))
    if unknown:
        raise ParameterError(f"{where}: unknown keyword argument(s) {', '.join(map(repr, unknown))}; "
                             f"valid keywords: {', '.join(valid)}")


def memory(nbytes: float, what: str, hint: str) -> None:
    """Refuse a run whose arrays would need more than :data:`MEMORY_LIMIT` bytes."""
    if nbytes > MEMORY_LIMIT:
        raise ResourceError(f"{what} would need {nbytes / GIB:.3g} GiB of memory, more than the limit of "
                            f"{MEMORY_LIMIT / GIB:.3g} GiB (pinvsc.checks.MEMORY_LIMIT); {hint}")


def seed(name: str, value):
    """None, an int >= 0, or a numpy Generator / RandomState."""
    if value is None or isinstance(value, (np.random.Generator, np.random.RandomState)):
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ParameterError(f"{name}={value!r} must be None, an int >= 0 or a numpy random Generator",
                             name=name, value=value)
    return int(value)


def indices(name: str, values, n: int) -> tuple[int, ...] | None:
    """Loop indices: whole numbers in ``0 .. n-1``, or None."""
    if values is None:
        return None
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise ParameterError(f"{name}={values!r} must be a sequence of loop indices 0..{n - 1}",
                             name=name, value=values)
    return tuple(whole(f"{name} entry", v, 0, n - 1, what="a loop index") for v in values)


def bound_pair(name: str, pair) -> tuple[float, float]:
    """A search interval ``(lo, hi)``: finite, 0 <= lo < hi <= BOUND_MAX, hi/lo <= BOUND_MAX.

    Raises :class:`OptimizationError` (the search problem is ill-posed).
    """
    try:
        items = None if isinstance(pair, (str, bytes, Mapping)) or not isinstance(pair, Iterable) else list(pair)
        if items is None or len(items) != 2:
            raise ParameterError(f"{name}={pair!r} must be a pair (lo, hi) of numbers with 0 <= lo < hi",
                                 name=name, value=pair)
        lo, hi = (real(f"{name} {side}", v, 0.0, BOUND_MAX) for side, v in zip(("lo", "hi"), items))
    except ParameterError as err:
        raise OptimizationError(str(err)) from err
    if not lo < hi:
        raise OptimizationError(f"{name}=({lo:g}, {hi:g}) must have lo < hi")
    if lo > 0 and hi / lo > BOUND_MAX:
        raise OptimizationError(f"{name}=({lo:g}, {hi:g}) spans a ratio hi/lo = {hi / lo:.3g}, more than "
                                f"{BOUND_MAX:g}: narrow the search box")
    return lo, hi


def callable_or_none(name: str, value):
    if value is not None and not callable(value):
        raise ParameterError(f"{name}={value!r} must be a function or None", name=name, value=value)
    return value


# What a TOML or JSON input may hold (issue 31): tables and lists nested at most this deep (a scenario
# nests 4, a study's results.json 10), and text values (and keys) of at most this many characters
# (a path on Linux is at most 4096 bytes). Deeper or longer is a typo or an attack, refused naming where.
MAX_NESTING = 32
MAX_TEXT = 4096


def tree_fault(data, max_depth: int = MAX_NESTING, max_text: int = MAX_TEXT) -> tuple[list, str] | None:
    """The first place where parsed TOML/JSON ``data`` nests deeper than ``max_depth`` or holds a text
    (value or key) longer than ``max_text``: ``(keys to it, what is wrong)``, or None. Iterative: a
    tree of any depth is walked without recursion."""
    stack = [(data, [], 0)]
    while stack:
        node, keys, depth = stack.pop()
        if isinstance(node, str) and len(node) > max_text:
            return keys, f"is a text of {len(node)} characters; at most {max_text}"
        if isinstance(node, (dict, list)):
            if depth >= max_depth:
                return keys, f"nests tables or lists deeper than {max_depth} levels"
            items = node.items() if isinstance(node, dict) else enumerate(node)
            for key, value in items:
                if isinstance(key, str) and len(key) > max_text:
                    return keys + [key[:40] + "..."], f"is a key of {len(key)} characters; at most {max_text}"
                stack.append((value, keys + [key], depth + 1))
    return None


def key_path(keys) -> str:
    """``keys`` as ``a.b[3].c``, each name cut to 40 characters."""
    out = ""
    for key in keys:
        if isinstance(key, int):
            out += f"[{key}]"
        else:
            text = str(key) if len(str(key)) <= 40 else str(key)[:40] + "..."
            out += ("." if out else "") + text
    return out


def parse_bounded(parse, text):
    """``parse(text)`` (``json.loads``, ``tomllib.loads``) of an input file, bounded: nesting that
    exhausts Python's recursion, or deeper than :data:`MAX_NESTING`, and a text over :data:`MAX_TEXT`
    characters are a ``ValueError`` saying where (the caller names the file)."""
    try:
        data = parse(text)
    except RecursionError:
        raise ValueError(f"it nests tables or lists deeper than {MAX_NESTING} levels (far deeper: Python's "
                         "parser gave up)") from None
    fault = tree_fault(data)
    if fault is not None:
        keys, what = fault
        raise ValueError(f"{key_path(keys) or 'its top level'} {what}")
    return data


def text(name: str, value, max_text: int = MAX_TEXT) -> str:
    """``value``, a text of at most ``max_text`` characters (a name, a path), else a ParameterError naming
    ``name`` and the size (the text itself is not echoed)."""
    from pinvsc.errors import shown

    if not isinstance(value, str):
        raise ParameterError(f"{name}={shown(value)} must be text", name=name, value=value)
    if len(value) > max_text:
        raise ParameterError(f"{name} is a text of {len(value)} characters; at most {max_text}: {shown(value, 60)}",
                             name=name)
    return value
