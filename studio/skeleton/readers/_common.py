"""Helpers shared by the format readers and writers (private).

Everything here works on bytes already read and decompressed; opening files, size limits and gzip
live in :mod:`studio.skeleton.readers`.
"""

from __future__ import annotations

import gzip
import os
import re
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from studio.errors import DataError, RecordingFormatError, RecordingTooLargeError
from studio.skeleton.model import N_JOINTS, BodyTrack, Recording

#: Largest believable coordinate (metres). Kinect v2 sees 0.5 to 4.5 m, Azure up to about 6 m and
#: a motion-capture hall some tens of metres; anything beyond this is a corrupt value.
MAX_ABS_COORD_M = 100.0
#: Longest time span a recording may cover (s): a day. Longer spans are corrupt time stamps (a
#: resampled day at 30 Hz is already 2.6 million frames).
MAX_SPAN_S = 24 * 3600.0
#: Largest believable absolute time stamp (s, about 317 years): epoch seconds (1.7e9) pass, and
#: float64 still resolves a few microseconds there.
MAX_ABS_TIME_S = 1e10
#: Smallest time step between two frames (s): 1 ms, i.e. 1000 Hz. Closer time stamps are
#: duplicates or corrupt; the readers refuse them rather than merge frames (the real Kinectron
#: sample has steps of exactly 1 ms, which pass).
MIN_STEP_S = 1e-3
#: Tolerance of the step check, for time stamps converted from ms or µs (s); a few units in the
#: last place of the stamps are added to it.
_STEP_TOL_S = 1e-9
#: Largest number of body-frames (bodies × frames) a reader expands to dense ``(T, 25, 3)``
#: arrays: about 2.7 GB of positions. A day at 30 Hz of one body is 2.6 million.
MAX_BODY_FRAMES = 2**22

#: A plain ASCII decimal number as the text formats write it (``nan``/``inf`` are let through
#: so that the range checks can name them as non-finite).
_NUMBER = re.compile(
    r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:nan|inf|infinity)",
    re.IGNORECASE,
)


def decode_text(data: bytes, path: str) -> str:
    """UTF-8 text of a text recording, or a :class:`RecordingFormatError` naming the bad line.

    A leading byte-order mark is dropped (Windows tools write one).
    """
    nul = data.find(b"\x00")
    if nul >= 0:
        raise RecordingFormatError(
            path,
            "binary data (NUL byte) in what should be a text recording",
            line=data.count(b"\n", 0, nul) + 1,
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RecordingFormatError(
            path,
            f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})",
            line=data.count(b"\n", 0, exc.start) + 1,
        ) from None
    return text[1:] if text.startswith("\ufeff") else text


def num(value: object, digits: int = 12) -> str:
    """A number for a message: plain digits, never a numpy repr (``245``, ``0.033333``, ``nan``).

    ``digits`` significant digits: 12 shows a file's value as written, 4 suits derived
    quantities (spans, steps).
    """
    return f"{float(value):.{digits}g}"  # type: ignore[arg-type]


def is_number_token(token: str) -> bool:
    """True for an ASCII decimal number (no ``_`` separators, no non-ASCII digits or spaces,
    which Python's ``float`` would accept)."""
    return _NUMBER.fullmatch(token.strip(" \t\r")) is not None


def strict_ascii(text: str) -> bool:
    """Fast pre-check of text whose tokens ``float`` already accepted: they are then plain ASCII
    numbers unless the text holds a non-ASCII character or an underscore."""
    return text.isascii() and "_" not in text


def check_times(
    times: np.ndarray,
    path: str,
    where: Sequence[tuple[int | None, str | None]],
    *,
    scale: float = 1.0,
    unit: str = "s",
) -> None:
    """Raise unless ``times`` ``(T,)`` s is finite, strictly increasing and believable.

    Believable: ``|t| <= MAX_ABS_TIME_S``, steps of at least :data:`MIN_STEP_S` and a span of
    at most :data:`MAX_SPAN_S`. ``where[k]`` is the ``(line, field)`` of frame ``k`` for the
    message, which shows the stamps as the file has them: ``seconds * scale`` in ``unit``.
    """

    def shown(k: int) -> str:
        return f"{num(times[k] * scale)} {unit}"

    bad = np.flatnonzero(~(np.abs(times) <= MAX_ABS_TIME_S))
    if bad.size:
        k = int(bad[0])
        line, fld = where[k]
        what = "not a finite number" if not np.isfinite(times[k]) else f"{shown(k)}, beyond"
        raise RecordingFormatError(
            path,
            f"time stamp is {what}"
            + ("" if not np.isfinite(times[k]) else f" {MAX_ABS_TIME_S:g} s"),
            line=line,
            field=fld,
        )
    step = np.diff(times)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        line, fld = where[k]
        raise RecordingFormatError(
            path,
            f"time goes backwards or repeats ({shown(k - 1)} then {shown(k)}); "
            "expected strictly increasing time stamps",
            line=line,
            field=fld,
        )
    check_steps(times, path, where, scale=scale, unit=unit)


def check_steps(
    times: np.ndarray,
    path: str,
    where: Sequence[tuple[int | None, str | None]],
    *,
    scale: float = 1.0,
    unit: str = "s",
) -> None:
    """Raise for increasing ``times`` (s) with a step below :data:`MIN_STEP_S` or a span above
    :data:`MAX_SPAN_S` (``where``, ``scale``, ``unit`` as for :func:`check_times`)."""
    if times.size < 2:
        return
    step = np.diff(times)
    tol = _STEP_TOL_S + 4 * float(np.spacing(np.abs(times).max()))
    bad = np.flatnonzero(step < MIN_STEP_S - tol)
    if bad.size:
        k = int(bad[0]) + 1
        line, fld = where[k]
        raise RecordingFormatError(
            path,
            f"time stamps too close ({num(times[k - 1] * scale)} {unit} then "
            f"{num(times[k] * scale)} {unit}, {num(step[k - 1] * 1000, 4)} ms apart); expected "
            f"frames at least {num(MIN_STEP_S * 1000)} ms apart (duplicate or corrupt frame?)",
            line=line,
            field=fld,
        )
    span = float(times[-1] - times[0])
    if span > MAX_SPAN_S:
        k = int(np.argmax(step)) + 1
        line, fld = where[k]
        raise RecordingFormatError(
            path,
            f"the recording spans {num(span / 3600, 4)} h (the largest jump, "
            f"{num(times[k - 1] * scale)} {unit} then {num(times[k] * scale)} {unit}, is here); "
            f"expected at most {num(MAX_SPAN_S / 3600)} h (corrupt time stamp?)",
            line=line,
            field=fld,
        )


def first_absurd(positions_m: np.ndarray) -> int | None:
    """Flat index (into ``positions_m.reshape(-1)``) of the first non-finite or absurd value."""
    flat = positions_m.reshape(-1)
    bad = ~(np.abs(flat) <= MAX_ABS_COORD_M)  # also catches NaN
    if not bad.any():
        return None
    return int(np.argmax(bad))


def assemble(
    times: np.ndarray,
    frame_index: np.ndarray,
    body_ids: Sequence[str],
    positions: np.ndarray,
    confidence: np.ndarray,
    path: str = "<recording>",
) -> tuple[BodyTrack, ...]:
    """Scatter per-observation data onto full-length body tracks.

    Parameters
    ----------
    times
        ``(T,)`` seconds, the recording's time axis.
    frame_index
        ``(N,)`` int, the frame of each observation (one body seen in one frame).
    body_ids
        ``N`` body ids, one per observation. A body's first observation fixes its order.
    positions
        ``(N, 25, 3)`` float64 metres.
    confidence
        ``(N, 25)`` uint8 on the :class:`Confidence` scale.

    Returns
    -------
    tuple of BodyTrack
        Each ``(T, 25, 3)`` with NaN and ``MISSING`` in the frames where the body is absent.
        The caller must have ruled out one body twice in one frame.

    Raises
    ------
    RecordingTooLargeError
        When bodies × frames exceeds :data:`MAX_BODY_FRAMES` (the dense arrays would not fit).
    """
    n_frames = times.shape[0]
    order: dict[str, list[int]] = {}
    for k, bid in enumerate(body_ids):
        order.setdefault(bid, []).append(k)
    if len(order) * n_frames > MAX_BODY_FRAMES:
        raise RecordingTooLargeError(
            path,
            f"{len(order)} bodies × {n_frames} frames is more than the {MAX_BODY_FRAMES} "
            "body-frames a recording may expand to (split the recording)",
        )
    tracks = []
    for bid, obs in order.items():
        idx = np.asarray(obs, dtype=np.intp)
        pos = np.full((n_frames, N_JOINTS, 3), np.nan)
        conf = np.zeros((n_frames, N_JOINTS), dtype=np.uint8)
        pos[frame_index[idx]] = positions[idx]
        conf[frame_index[idx]] = confidence[idx]
        tracks.append(BodyTrack(body_id=bid, positions=pos, confidence=conf))
    return tuple(tracks)


def observations(recording: Recording) -> list[tuple[int, int]]:
    """``(frame, body)`` index pairs of every body present in every frame, frame-major.

    A body is present in a frame when at least one joint has a finite position or a confidence
    above ``MISSING``: writers use this to decide which bodies a frame lists.
    """
    present = [
        np.isfinite(body.positions).any(axis=2).any(axis=1) | (body.confidence > 0).any(axis=1)
        for body in recording.bodies
    ]
    pairs = []
    for f in range(recording.n_frames):
        for b in range(len(recording.bodies)):
            if present[b][f]:
                pairs.append((f, b))
    return pairs


def check_writable(recording: Recording, fmt: str) -> None:
    """Raise :class:`DataError` for a recording the readers would refuse once written.

    Checks what the model itself does not: at least one frame, finite strictly increasing times
    (steps of at least 1 ms, a span of at most 24 h), non-empty unique body ids, integer
    confidence in 0..2, coordinates within ±100 m.
    """
    if recording.n_frames == 0:
        raise DataError(f"cannot write a {fmt} file with no frames")
    times = np.asarray(recording.times, dtype=np.float64)
    if not np.isfinite(times).all() or (np.diff(times) <= 0).any():
        raise DataError(f"cannot write a {fmt} file: times must be finite and strictly increasing")
    try:
        check_times(times, "<recording>", [(None, None)] * times.size)
    except RecordingFormatError as exc:
        raise DataError(f"cannot write a {fmt} file: {exc.reason}") from None
    ids = [body.body_id for body in recording.bodies]
    if any(not isinstance(i, str) or not i for i in ids) or len(set(ids)) != len(ids):
        raise DataError(f"cannot write a {fmt} file: body ids must be non-empty and unique, {ids}")
    for body in recording.bodies:
        conf = body.confidence
        if not np.issubdtype(conf.dtype, np.integer) or (conf < 0).any() or (conf > 2).any():
            raise DataError(f"body {body.body_id!r}: confidence must be integers in 0..2")
        finite = body.positions[np.isfinite(body.positions)]
        if finite.size and np.abs(finite).max() > MAX_ABS_COORD_M:
            raise DataError(
                f"body {body.body_id!r}: a coordinate exceeds {MAX_ABS_COORD_M} m; "
                "the readers would refuse the file"
            )


def atomic_write(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; gzip it first when the name ends with ``.gz``.

    The bytes go to a temporary file in the same folder, are flushed to disk, then renamed over
    the target, so a crash never leaves a half-written file under the final name. Compression
    uses ``mtime=0`` so the same recording always gives the same bytes.
    """
    target = Path(path)
    if target.name.endswith(".gz"):
        data = gzip.compress(data, compresslevel=6, mtime=0)
    folder = target.parent if str(target.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        # mkstemp makes the file 0600; give it the mode an ordinary open() would (0666 & ~umask).
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
