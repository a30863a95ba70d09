"""The stage cache and the inputs a pipeline works on.

A stage result is kept under the stage's name (and the source it belongs to) with the key it was
computed for: its own parameters and the keys of everything upstream. A lookup with another key
recomputes and replaces it, so only what a change invalidates is recomputed.
"""

from __future__ import annotations

import hashlib
import math
import re
import time
from collections import Counter
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from pathlib import Path, PureWindowsPath
from typing import Any, Literal, TypeVar

import numpy as np

from studio.errors import ConfigError, InputFileError

T = TypeVar("T")

SourceKind = Literal["recording", "trajectory", "joints"]
#: Every source kind: a skeleton recording, an x, y[, t] floor-path table (mobile sessions), a
#: Sawyer joint table ``t,right_j0..right_j6`` (an arm session's kinesthetic demonstration,
#: :func:`studio.pipeline.arm.read_joint_table`).
SOURCE_KINDS: tuple[str, ...] = ("recording", "trajectory", "joints")

#: What an id from outside may look like: it names a member of a session file and a URL part.
ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")

#: File endings of demonstration trajectories (x, y[, t] tables) rather than recordings.
TRAJECTORY_SUFFIXES = (".csv", ".tsv", ".txt")


def check_id(value: str, what: str = "id") -> str:
    """``value`` if it is a safe id (letters, digits, ``_.-``, 1–64 characters, no ``..``)."""
    if not isinstance(value, str) or not ID_PATTERN.match(value) or ".." in value:
        raise ConfigError(
            f"{what} {value!r} is not a valid id: 1-64 letters, digits, '_', '-' or '.', "
            "starting with a letter or digit",
            field=what,
        )
    return value


def id_from_name(name: str, taken: set[str] | frozenset[str] = frozenset()) -> str:
    """A safe, unused id made from a file name (``"C shape (1).json.gz"`` → ``"C_shape_1"``)."""
    stem = Path(name).name
    for suffix in (".gz", ".json", ".skeleton", ".csv", ".bvh", ".tsv", ".txt", ".zip"):
        if stem.lower().endswith(suffix):
            stem = stem[: -len(suffix)]
    base = re.sub(r"[^A-Za-z0-9_-]+", "_", stem).strip("_-")[:48] or "recording"
    if not base[0].isalnum():
        base = "r" + base
    candidate, n = base, 2
    while candidate in taken:
        candidate, n = f"{base}-{n}", n + 1
    return candidate


@dataclass(frozen=True)
class Source:
    """One input file of a session, held as its bytes (so a session file is self-contained).

    ``kind``: ``"recording"`` (a skeleton recording in any supported format),
    ``"trajectory"`` (a CSV demonstration, x, y[, t] in metres and seconds) or ``"joints"``
    (a kinesthetic arm demonstration: CSV ``t,right_j0..right_j6`` in s and rad; never guessed,
    the caller says so).
    ``path``: where it was read from, when it came from disk (then a change on disk is noticed
    by :meth:`Pipeline.refresh <studio.pipeline.walk.Pipeline.refresh>`).
    """

    id: str
    name: str
    data: bytes = field(repr=False)
    kind: SourceKind = "recording"
    sha256: str = ""
    path: str | None = None
    stamp: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        check_id(self.id, "recording id")
        if not self.sha256:
            object.__setattr__(self, "sha256", hashlib.sha256(self.data).hexdigest())

    @property
    def size(self) -> int:
        return len(self.data)

    @classmethod
    def from_bytes(
        cls,
        name: str,
        data: bytes,
        *,
        id: str | None = None,
        kind: SourceKind | None = None,
        taken: set[str] | frozenset[str] = frozenset(),
    ) -> Source:
        """A source from an upload; ``kind`` from the name when not given."""
        return cls(
            id=check_id(id, "recording id") if id is not None else id_from_name(name, taken),
            name=clean_name(name),
            data=data,
            kind=kind or guess_kind(name, data),
        )

    @classmethod
    def from_path(
        cls,
        path: str | Path,
        *,
        id: str | None = None,
        kind: SourceKind | None = None,
        taken: set[str] | frozenset[str] = frozenset(),
        max_bytes: int = 1 << 30,
    ) -> Source:
        """A source read from a file on disk (remembering where, to notice changes)."""
        p = Path(path)
        try:
            st = p.stat()
            if st.st_size > max_bytes:
                raise InputFileError(p, f"{st.st_size} bytes, more than the {max_bytes} allowed")
            data = p.read_bytes()
        except OSError as exc:
            raise InputFileError(p, f"cannot read the file ({exc.strerror or exc})") from None
        src = cls.from_bytes(p.name, data, id=id, kind=kind, taken=taken)
        return cls(
            id=src.id,
            name=src.name,
            data=data,
            kind=src.kind,
            sha256=src.sha256,
            path=str(p),
            stamp=(st.st_size, st.st_mtime_ns),
        )


#: Longest display name :func:`clean_name` keeps.
MAX_NAME_CHARS = 200
#: The endings a shortened name keeps: up to two short suffixes (``.csv.gz``, ``.json.gz``).
_SUFFIXES = re.compile(r"((?:\.[A-Za-z0-9]{1,10}){1,2})$")


def clean_name(name: str) -> str:
    """A file name from outside as a display name: the last part of any path (``/`` or ``\\``),
    without control characters, at most :data:`MAX_NAME_CHARS` characters.

    A longer name is shortened in its stem, so that its suffixes (``.csv``, ``.json.gz``),
    which tell its format, stay.
    """
    base = PureWindowsPath(str(name)).name  # splits on both separators
    base = "".join(ch for ch in base if ch.isprintable()).strip()
    if len(base) > MAX_NAME_CHARS:
        m = _SUFFIXES.search(base)
        suffix = m.group(1) if m and len(m.group(1)) < len(base) else ""
        base = base[: MAX_NAME_CHARS - len(suffix)].rstrip() + suffix
    return base or "upload"


def guess_kind(name: str, data: bytes = b"") -> SourceKind:
    """``"trajectory"`` for a table of 2–3 numeric columns, else ``"recording"``.

    A table file's name ends in ``.csv``, ``.tsv`` or ``.txt`` (``.gz`` too); Azure Kinect's
    k4abt CSV export ends in ``.csv`` as well but is a recording, told apart by its content
    (``;``-separated joint columns), which is looked at when ``data`` is given. A name without
    those endings (none at all, ``passwd``) is a recording, unless ``data`` is given and
    :func:`reads_as_table`.
    """
    from studio.pipeline.trajectory import looks_like_trajectory

    lower = name.lower().removesuffix(".gz")
    if not lower.endswith(TRAJECTORY_SUFFIXES):
        return "trajectory" if data and reads_as_table(data, name) else "recording"
    return "trajectory" if not data or looks_like_trajectory(data) else "recording"


def reads_as_table(data: bytes, name: str) -> bool:
    """Whether ``data``, whatever its name, is a demonstration table: no recording reader
    recognises it and it parses as an x,y[,t] table (the whole of it)."""
    from studio.errors import RecordingFormatError
    from studio.pipeline.trajectory import looks_like_trajectory, parse_trajectory
    from studio.skeleton.readers import detect_format

    if not looks_like_trajectory(data):
        return False
    try:
        detect_format(data, name)
    except RecordingFormatError:
        pass
    else:
        return False
    try:
        parse_trajectory(data, name)
    except InputFileError:
        return False
    return True


@dataclass
class StageCache:
    """Stage results under ``(stage, source id)`` with the key they were computed for.

    ``computed`` counts computations per stage name and ``seconds`` holds each stage's last
    duration (tests and the bench read them).
    """

    computed: Counter[str] = field(default_factory=Counter)
    seconds: dict[str, float] = field(default_factory=dict)
    _entries: dict[tuple[str, str], tuple[Hashable, Any]] = field(default_factory=dict)

    def get(self, stage: str, key: Hashable, compute: Callable[[], T], *, part: str = "") -> T:
        hit = self._entries.get((stage, part))
        if hit is not None and hit[0] == key:
            return hit[1]  # type: ignore[no-any-return]
        t0 = time.perf_counter()
        value = compute()
        self.seconds[stage] = time.perf_counter() - t0
        self.computed[stage] += 1
        self._entries[(stage, part)] = (key, value)
        return value

    def put(self, stage: str, key: Hashable, value: Any, *, part: str = "") -> None:
        """Store a result computed elsewhere (a streamed run that finished)."""
        self.computed[stage] += 1
        self._entries[(stage, part)] = (key, value)

    def peek(self, stage: str, key: Hashable, *, part: str = "") -> Any | None:
        """The cached result for ``key``, or None (computes nothing)."""
        hit = self._entries.get((stage, part))
        return hit[1] if hit is not None and hit[0] == key else None

    def forget(self, part: str) -> None:
        """Drop every result of one source."""
        for k in [k for k in self._entries if k[1] == part]:
            del self._entries[k]


def jsonable(value: Any, *, other: Callable[[Any], Any] = str) -> Any:
    """``value`` as plain JSON data: dicts with string keys, tuples and arrays as lists, numpy
    scalars as Python, non-finite floats as None, pydantic models dumped; anything else through
    ``other`` (default: its text; the session file raises instead)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v, other=other) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v, other=other) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), other=other)
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        return f if math.isfinite(f) else None
    if value is None or isinstance(value, str):
        return value
    if hasattr(value, "model_dump"):
        return jsonable(value.model_dump(mode="json"), other=other)
    return other(value)
