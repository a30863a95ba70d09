"""Reading a path file: ``x,y`` in metres, one point per line, optional header.

Limits (so that a typo cannot exhaust the memory of the reference builder, which resamples the
path every 2 mm): every coordinate within ±:data:`MAX_COORD_M`, a total length within
:data:`MIN_LENGTH_M` … :data:`MAX_LENGTH_M`, and at least two distinct points.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from studio.errors import PathFileError
from studio.robot.contract import MobileRobot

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
#: Units a path file may be written in, and their size in metres.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
#: A room-sized walk spans a few metres; a path wider than this is probably in cm or mm [m].
ROOM_EXTENT_M = 30.0


def scale_warning(path_xy: np.ndarray) -> str | None:
    """A line saying the path is far larger than a room-sized walk, or None.

    A 0.8 m walk written in millimetres reads as 800 m (and simulates for half an hour): an
    extent over :data:`ROOM_EXTENT_M` names millimetres and centimetres as the likely cause.
    """
    xy = np.asarray(path_xy, dtype=float)
    ext = float(np.max(np.ptp(xy, axis=0))) if xy.size else 0.0
    if ext <= ROOM_EXTENT_M:
        return None
    return (
        f"the path spans {ext:.4g} m, far more than a room-sized walk; if it is in "
        f"millimetres it is {ext / 1000:.3g} m (--unit mm), if in centimetres {ext / 100:.3g} m "
        "(--unit cm)"
    )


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


def _header_columns(line: str) -> tuple[int, int, int] | None:
    """(column of x, column of y, number of columns) named by a header line, or None.

    A column is x or y when its name is, ignoring case, a unit in brackets and a ``_m`` suffix
    (``x``, ``X [m]``, ``y_m``); the separator is the first of ``,``, ``;``, blanks that splits
    the line into several cells.
    """
    for sep in _SEPARATORS:
        if sep is not None and sep not in line:
            continue
        cells = _split(line, sep)
        if len(cells) < 2:
            continue
        names = [re.sub(r"\s*[\[(].*?[\])]\s*$", "", c).strip().lower() for c in cells]
        names = [n[:-2] if n.endswith("_m") else n for n in names]
        if "x" in names and "y" in names:
            return names.index("x"), names.index("y"), len(cells)
        return None
    return None


def load_path_csv(path: str | Path, *, unit: str = "m") -> np.ndarray:
    """Read a floor path from a CSV (or whitespace-separated) file.

    Format: one point per line, ``x,y`` in metres. The separator is ``,``, ``;`` or
    blanks/tabs, decided from the first data line and then required on every line. A first line
    that does not read as numbers is taken as a header: when it names columns ``x`` and ``y``
    (any order, any case, an optional unit such as ``x [m]``) those columns are read and others
    (a time column) are ignored; otherwise the two columns are x then y and extra columns are an
    error. Blank lines and lines starting with ``#`` are skipped. ``unit`` (``m``, ``cm``,
    ``mm``) says what the numbers are; the result is in metres either way.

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
    if unit not in UNITS:
        raise PathFileError(p, f"unknown unit {unit!r}; expected one of {', '.join(UNITS)}")
    scale = UNITS[unit]
    points: list[tuple[float, float]] = []
    sep: str | None = ","
    sep_known = False
    first = True
    columns: tuple[int, int, int] | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if not sep_known:
            guess = _guess_separator(line)
            if guess is None:
                if first:  # the header
                    first = False
                    columns = _header_columns(line)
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
        if columns is not None:
            ix, iy, ncol = columns
            if len(values) != ncol:
                raise PathFileError(
                    p, f"expected {ncol} columns (as the header names), got {len(values)}",
                    line=lineno,
                )  # fmt: skip
            values = [values[ix], values[iy]]
        elif len(values) != 2:
            raise PathFileError(
                p, f"expected 2 columns (x,y in metres), got {len(values)}", line=lineno
            )
        values = [v * scale for v in values]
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


def path_facts(path_xy: np.ndarray, speed_m_s: float) -> dict[str, object]:
    """What ``studio track`` echoes of a path: points, length, extent [m], speed, scale check."""
    xy = np.asarray(path_xy, dtype=float)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    return {
        "points": int(xy.shape[0]),
        "length_m": float(np.sum(np.hypot(*np.diff(xy, axis=0).T))),
        "extent_m": [float(hi[0] - lo[0]), float(hi[1] - lo[1])],
        "bbox_m": [float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])],
        "speed_m_s": float(speed_m_s),
        "scale_warning": scale_warning(xy),
    }


def robot_radii(robot: MobileRobot | None = None) -> dict[str, float]:
    """A mobile robot's tightest turning radii [m] (its steering box), for messages.

    ``robot``: any :class:`~studio.robot.contract.MobileRobot`; the default robot (the
    BIT-6NAZA, :func:`~studio.control.plant.default_robot`) when None.
    """
    from studio.control.plant import default_robot

    left, right = (robot if robot is not None else default_robot()).min_turn_radius()
    return {"min_radius_left_m": float(left), "min_radius_right_m": float(right)}
