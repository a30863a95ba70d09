"""Reading a path file: CSV of ``x,y`` in metres, one point per line, optional header."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from studio.errors import PathFileError

#: Refuse files larger than this (a path of 1 mm steps over 1 km is about 20 MB).
MAX_BYTES = 50_000_000


def load_path_csv(path: str | Path) -> np.ndarray:
    """Read a floor path from a CSV file.

    Format: one point per line, ``x,y`` in metres (extra columns are an error); a first line
    that is not numeric is taken as a header; blank lines and lines starting with ``#`` are
    skipped; ``;`` or tabs are accepted as separators too.

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    np.ndarray
        Shape (N, 2), float64 [m], N ≥ 2.

    Raises
    ------
    PathFileError
        Unreadable file, a non-numeric or non-finite value, a wrong column count, fewer than two
        points, or all points the same; the message names the line.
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
    seen_data = False
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.replace(";", ",").replace("\t", ",").split(",")]
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not seen_data and not points:
                seen_data = True  # the header
                continue
            raise PathFileError(
                p, f"expected two numbers x,y in metres, got {line[:60]!r}", line=lineno
            ) from None
        seen_data = True
        if len(values) != 2:
            raise PathFileError(
                p, f"expected 2 columns (x,y in metres), got {len(values)}", line=lineno
            )
        if not all(math.isfinite(v) for v in values):
            raise PathFileError(p, "non-finite coordinate (nan or inf)", line=lineno)
        points.append((values[0], values[1]))
    if len(points) < 2:
        raise PathFileError(p, f"a path needs at least 2 points, found {len(points)}")
    arr = np.asarray(points, dtype=np.float64)
    if float(np.max(np.ptp(arr, axis=0))) < 1e-9:
        raise PathFileError(p, "all points are the same: the path has no length")
    return arr
