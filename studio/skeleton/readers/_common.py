"""Helpers shared by the format readers and writers (private).

Everything here works on bytes already read and decompressed; opening files, size limits and gzip
live in :mod:`studio.skeleton.readers`.
"""

from __future__ import annotations

import gzip
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from studio.errors import DataError, RecordingFormatError
from studio.skeleton.model import N_JOINTS, BodyTrack, Recording

#: Largest believable coordinate (metres). Kinect v2 sees 0.5 to 4.5 m, Azure up to about 6 m and
#: a motion-capture hall some tens of metres; anything beyond this is a corrupt value.
MAX_ABS_COORD_M = 100.0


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


def check_times(
    times: np.ndarray, path: str, where: Sequence[tuple[int | None, str | None]]
) -> None:
    """Raise unless ``times`` ``(T,)`` is finite and strictly increasing.

    ``where[k]`` is the ``(line, field)`` of frame ``k`` for the message.
    """
    bad = np.flatnonzero(~np.isfinite(times))
    if bad.size:
        line, fld = where[int(bad[0])]
        raise RecordingFormatError(path, "time stamp is not a finite number", line=line, field=fld)
    step = np.diff(times)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        line, fld = where[k]
        raise RecordingFormatError(
            path,
            f"time goes backwards or repeats ({times[k - 1]!r} then {times[k]!r}); "
            "expected strictly increasing time stamps",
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
    """
    n_frames = times.shape[0]
    order: dict[str, list[int]] = {}
    for k, bid in enumerate(body_ids):
        order.setdefault(bid, []).append(k)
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

    Checks what the model itself does not: at least one frame, finite strictly increasing times,
    non-empty unique body ids, integer confidence in 0..2, coordinates within ±100 m.
    """
    if recording.n_frames == 0:
        raise DataError(f"cannot write a {fmt} file with no frames")
    times = np.asarray(recording.times, dtype=np.float64)
    if not np.isfinite(times).all() or (np.diff(times) <= 0).any():
        raise DataError(f"cannot write a {fmt} file: times must be finite and strictly increasing")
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
