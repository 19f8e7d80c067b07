"""Where ``pinvsc optimize --out`` writes, and what it does when it cannot or is stopped.

A finished search writes ``X.json`` and the tuned scenario ``X.toml`` (a pair
that always agrees: both from one result); an interrupted one writes its
best-so-far to ``X.interrupted.json`` beside them, never over a finished
result (docs/output-safety.md).
"""

from __future__ import annotations

import sys
from pathlib import Path

from pinvsc.cli.exit_codes import Terminated
from pinvsc.errors import OutputError
from pinvsc.io import check_output_dir, check_output_file, json_text


def interrupted_name(result: Path) -> Path:
    """Where an interrupted search's best-so-far goes: ``X.interrupted.json`` beside ``X.json``."""
    return result.with_name(f"{result.stem}.interrupted.json")


def optimize_outputs(out: str | None) -> tuple[Path, Path, Path] | None:
    """Where ``optimize --out`` writes: ``(X.json, X.toml, X.interrupted.json)``, or
    ``(DIR/optimum.json, DIR/tuned.toml, DIR/optimum.interrupted.json)`` for a name without ``.json``;
    checked before the search runs. A finished search writes the first two (a pair that always agrees),
    an interrupted one only the third, so that it never replaces a finished result."""
    if out is None:
        return None
    if Path(out).suffix == ".json":
        result, tuned = check_output_file(out), check_output_file(Path(out).with_suffix(".toml"), "--out")
    else:
        folder = check_output_dir(out)
        result, tuned = folder / "optimum.json", folder / "tuned.toml"
        for path in (result, tuned):
            check_output_file(path)
    return result, tuned, check_output_file(interrupted_name(result))


def save_or_rescue(files) -> None:
    """Write each ``(path, text)``; if one cannot be written, save it (and the rest) in the system's
    temporary folder, or print it in full on stdout, and raise the OutputError naming where it went."""
    from pinvsc.io import rescue_text, write_text

    for k, (path, text) in enumerate(files):
        try:
            write_text(path, text)
        except OutputError as exc:
            saved = []
            for other, body in files[k:]:
                rescued = rescue_text(body, Path(other).name)
                if rescued is None:
                    print(body)
                    saved.append(f"{Path(other).name} printed above in full")
                else:
                    saved.append(f"{Path(other).name} saved as {rescued}")
            raise OutputError(f"{exc}; the computed result is not lost: {'; '.join(saved)}") from exc


def save_interrupted(stop, outs) -> int:
    """``optimize`` stopped by Ctrl-C (or SIGTERM): the best gains so far to ``X.interrupted.json`` beside
    ``--out``'s ``X.json`` (else stdout); a finished ``X.json`` and ``X.toml`` there stay as they were."""
    best = stop.best
    text = json_text(best)
    signal_name, code = ("SIGTERM", 143) if isinstance(stop.__cause__, Terminated) else ("Ctrl-C", 130)
    where = "printed above"
    if outs is None:
        print(text, end="")
    else:
        try:
            save_or_rescue([(outs[2], text)])  # beside the finished result, never over it
            kept = [str(p) for p in outs[:2] if p.exists()]
            where = f"saved to {outs[2]}" + (f" (the finished {' and '.join(kept)} kept as they were)" if kept else "")
        except OutputError as exc:
            where = str(exc)
    print(f"pinvsc: optimize interrupted ({signal_name}) after {best['nfev']} runs: the best gains so far "
          f"({', '.join(f'{n} = {v:.4g}' for n, v in zip(best['x_names'], best['x']))}), marked interrupted, "
          f"{where}", file=sys.stderr)
    return code
