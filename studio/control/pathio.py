"""Reading a path file: ``x,y`` in metres, one point per line, optional header.

Limits (so that a typo cannot exhaust the memory of the reference builder, which resamples the
path every 2 mm): every coordinate within ±:data:`MAX_COORD_M`, a total length within
:data:`MIN_LENGTH_M` … :data:`MAX_LENGTH_M`, and at least two distinct points.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from studio.errors import PathFileError

#: Refuse files larger than this (a path of 1 mm steps over 1 km is about 20 MB).
MAX_BYTES = 50_000_000
#: Largest |x| or |y| accepted [m]: a floor path, not a map (1 km).
MAX_COORD_M = 1_000.0
#: Longest path accepted [m]; resampled every 2 mm it is a million points (about 16 MB).
MAX_LENGTH_M = 2_000.0
#: Shortest path accepted [m]: the reference needs a few smoothing widths (σ 1 cm) of arc.
MIN_LENGTH_M = 0.05
#: Separators, in the order they are tried on the first data line (``None``: blanks/tabs).
_SEPARATORS: tuple[str | None, ...] = (",", ";", None)
_SEP_NAME = {",": "','", ";": "';'", None: "whitespace"}


def _split(line: str, sep: str | None) -> list[str]:
    return [c.strip() for c in line.split(sep)]


def _floats(cells: list[str]) -> list[float] | None:
    try:
        return [float(c) for c in cells]
    except ValueError:
        return None


def _guess_separator(line: str) -> tuple[str | None, list[float]] | None:
    """The separator that reads ``line`` as numbers, preferring two columns; None if none does."""
    found: tuple[str | None, list[float]] | None = None
    for sep in _SEPARATORS:
        if sep is not None and sep not in line:
            continue
        values = _floats(_split(line, sep))
        if values is None:
            continue
        if len(values) == 2:
            return sep, values
        found = found or (sep, values)
    return found


def load_path_csv(path: str | Path) -> np.ndarray:
    """Read a floor path from a CSV (or whitespace-separated) file.

    Format: one point per line, ``x,y`` in metres (extra columns are an error). The separator is
    ``,``, ``;`` or blanks/tabs, decided from the first data line and then required on every
    line. A first line that does not read as numbers is taken as a header; blank lines and
    lines starting with ``#`` are skipped.

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    np.ndarray
        Shape (N, 2), float64 [m], N ≥ 2, at least two distinct points, every |coordinate|
        ≤ :data:`MAX_COORD_M`, length in [:data:`MIN_LENGTH_M`, :data:`MAX_LENGTH_M`].

    Raises
    ------
    PathFileError
        Unreadable file, a non-numeric or non-finite value, a wrong column count or separator,
        a coordinate out of range, fewer than two distinct points, or a path too short or too
        long; the message names the file, the line where there is one, and what was expected.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_BYTES:
            raise PathFileError(p, f"file is {size} bytes, more than the {MAX_BYTES} allowed")
        text = p.read_text(encoding="utf-8-sig")
    except PathFileError:
        raise
    except UnicodeDecodeError:
        raise PathFileError(p, "not a text file (expected UTF-8 CSV of x,y)") from None
    except OSError as exc:
        raise PathFileError(p, f"cannot read file ({exc.strerror or exc})") from None
    points: list[tuple[float, float]] = []
    sep: str | None = ","
    sep_known = False
    first = True
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if not sep_known:
            guess = _guess_separator(line)
            if guess is None:
                if first:  # the header
                    first = False
                    continue
                raise PathFileError(
                    p, f"expected two numbers x,y in metres, got {line[:60]!r}", line=lineno
                )
            sep, values = guess
            sep_known = True
        else:
            parsed = _floats(_split(line, sep))
            if parsed is None:
                raise PathFileError(
                    p,
                    f"expected two numbers x,y in metres separated by {_SEP_NAME[sep]} "
                    f"(as on the first data line), got {line[:60]!r}",
                    line=lineno,
                )
            values = parsed
        first = False
        if len(values) != 2:
            raise PathFileError(
                p, f"expected 2 columns (x,y in metres), got {len(values)}", line=lineno
            )
        if not all(math.isfinite(v) for v in values):
            raise PathFileError(p, "non-finite coordinate (nan or inf)", line=lineno)
        if max(abs(values[0]), abs(values[1])) > MAX_COORD_M:
            raise PathFileError(
                p,
                f"coordinate {max(values, key=abs):g} m is outside ±{MAX_COORD_M:g} m "
                "(x,y are metres on the floor)",
                line=lineno,
            )
        points.append((values[0], values[1]))
    if len(points) < 2:
        raise PathFileError(p, f"a path needs at least 2 points, found {len(points)}")
    arr = np.asarray(points, dtype=np.float64)
    seg = np.hypot(*np.diff(arr, axis=0).T)
    if int(np.count_nonzero(seg > 1e-12)) == 0:
        raise PathFileError(
            p, "all points are the same: the path has no length (at least 2 distinct points needed)"
        )
    total = float(np.sum(seg))
    if total > MAX_LENGTH_M:
        # name the line (counting only data lines) where the path passes the limit
        i = int(np.searchsorted(np.cumsum(seg), MAX_LENGTH_M, side="right")) + 1
        data_lines = [
            n
            for n, raw in enumerate(text.splitlines(), start=1)
            if raw.strip() and not raw.strip().startswith("#")
        ]
        line_no = data_lines[len(data_lines) - len(points) + i]
        raise PathFileError(
            p,
            f"the path is {total:.6g} m long, more than the {MAX_LENGTH_M:g} m allowed "
            f"(it passes {MAX_LENGTH_M:g} m here)",
            line=line_no,
        )
    if total < MIN_LENGTH_M:
        raise PathFileError(
            p, f"the path is too short ({total:.3f} m); at least {MIN_LENGTH_M:g} m is needed"
        )
    return arr
