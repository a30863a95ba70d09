"""Recording readers and writers: every supported file format to one :class:`Recording`.

The format is found from the content, never from the file name, and a gzip stream (by its magic
bytes, whatever the name) is decompressed on the way in. Whatever the bytes, the only exception
that leaves :func:`read_recording` is :class:`~studio.errors.RecordingFormatError` (or its
subclass :class:`~studio.errors.RecordingTooLargeError`), with a one-line message naming the
file, the line or field, and what was expected. See ``docs/formats.md`` for each format's
conventions.

Formats (:data:`FORMATS`):

``ntu``
    NTU RGB+D ``.skeleton`` text (Kinect v2, 30 Hz, no time stamps).
``kinectron``
    Kinectron JSON array of body records (Kinect v2, irregular time stamps).
``k4abt_json`` / ``k4abt_csv``
    Azure Kinect body tracking: offline_processor JSON, or the ``;``-separated CSV export
    (32 joints mapped onto 25, mm -> m, axes rotated to Kinect v2's).
``bvh``
    BioVision hierarchy motion capture (forward kinematics, named joints mapped onto 25).
``native``
    The studio's zip of ``recording.json`` + ``.npy`` arrays (bit-exact round trip).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import re
import zlib
from collections.abc import Callable

from studio.errors import ConfigError, RecordingFormatError, RecordingTooLargeError
from studio.skeleton.model import Recording
from studio.skeleton.readers.bvh import BVH_UNITS, read_bvh
from studio.skeleton.readers.k4abt import read_k4abt_csv, read_k4abt_json
from studio.skeleton.readers.kinectron import dumps_kinectron, read_kinectron, write_kinectron
from studio.skeleton.readers.native import dumps_native, read_native, write_native
from studio.skeleton.readers.ntu import dumps_ntu, read_ntu, write_ntu

__all__ = [
    "DEFAULT_MAX_BYTES",
    "FORMATS",
    "INTERNAL_ERROR_MARK",
    "detect_format",
    "dumps_kinectron",
    "dumps_native",
    "dumps_ntu",
    "parse_recording",
    "read_recording",
    "write_kinectron",
    "write_native",
    "write_ntu",
]

#: Every format :func:`read_recording` understands, by its short name.
FORMATS: tuple[str, ...] = ("ntu", "kinectron", "k4abt_json", "k4abt_csv", "bvh", "native")
#: Default size limit, applied to the file and again to its decompressed content.
DEFAULT_MAX_BYTES = 256 * 2**20

#: Starts the message of an error no reader check foresaw (a bug, not a fault of the file).
INTERNAL_ERROR_MARK = "internal reader error"

_GZIP_MAGIC = b"\x1f\x8b"
_NTU_START = re.compile(rb"[ \t]*\d+[ \t]*(\r?\n|$)")
_SNIFF = 4096


def read_recording(
    path: str | os.PathLike[str],
    *,
    format: str | None = None,
    max_bytes: int = DEFAULT_MAX_BYTES,
    bvh_unit: str = "auto",
) -> Recording:
    """Read a recording file of any supported format.

    Parameters
    ----------
    path
        The file; gzip-compressed files are read transparently, whatever their name.
    format
        One of :data:`FORMATS` to skip detection; ``None`` detects it from the content.
    max_bytes
        Refuse files larger than this, before and after decompression.
    bvh_unit
        Length unit of BVH files: ``"m"``, ``"cm"``, ``"mm"``, ``"inch"`` or ``"auto"`` (guess
        from the figure's height). Other formats declare their units.

    Returns
    -------
    Recording
        Times in seconds, positions ``(T, 25, 3)`` in metres (see
        :mod:`studio.skeleton.model` for the frame), ``source.sha256`` of the file's bytes as
        stored on disk (for the native format: the stored provenance, unchanged) and
        ``source.read_from`` the ``path`` given here (what later messages name).

    Raises
    ------
    RecordingFormatError
        The file cannot be opened or is not a valid recording; the message names file,
        line/field and what was expected.
    RecordingTooLargeError
        The file, or its decompressed content, exceeds ``max_bytes``.
    ConfigError
        ``format`` or ``bvh_unit`` is not a known name (a caller's mistake, not the file's).
    """
    name = str(path)
    _check_options(format, bvh_unit)
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            if size > max_bytes:
                raise RecordingTooLargeError(
                    name, f"file is {size} bytes; the limit is {max_bytes} bytes"
                )
            # Read one byte past the limit: a file that grew (or a pipe) is caught too.
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise RecordingFormatError(name, f"cannot read the file ({exc.strerror or exc})") from None
    return parse_recording(raw, name=name, format=format, max_bytes=max_bytes, bvh_unit=bvh_unit)


def parse_recording(
    raw: bytes,
    *,
    name: str = "<upload>",
    format: str | None = None,
    max_bytes: int = DEFAULT_MAX_BYTES,
    bvh_unit: str = "auto",
) -> Recording:
    """Parse a recording from bytes (an upload, a session member); see :func:`read_recording`.

    ``name`` stands for the file in messages, in ``source.read_from`` and (except for native
    files, which keep their stored provenance) in ``source.path``.
    """
    _check_options(format, bvh_unit)
    if len(raw) > max_bytes:
        raise RecordingTooLargeError(name, f"more than {max_bytes} bytes; that is the limit")
    data = _gunzip(raw, name, max_bytes) if raw[:2] == _GZIP_MAGIC else raw
    fmt = format or detect_format(data, name)
    readers: dict[str, Callable[[], Recording]] = {
        "ntu": lambda: read_ntu(data, name),
        "kinectron": lambda: read_kinectron(data, name),
        "k4abt_json": lambda: read_k4abt_json(data, name),
        "k4abt_csv": lambda: read_k4abt_csv(data, name),
        "bvh": lambda: read_bvh(data, name, unit=bvh_unit),
        "native": lambda: read_native(data, name, max_bytes=max_bytes),
    }
    try:
        recording = readers[fmt]()
    except RecordingFormatError:
        raise
    except Exception as exc:
        # A parser bug or a resource failure on hostile input must still reach the user as one
        # line about the file, not as a traceback. Every deliberate error names its line or
        # field; this one says it is a bug (the fuzz tests assert it never happens).
        detail = " ".join(str(exc).split())[:200]
        raise RecordingFormatError(
            name,
            f"{INTERNAL_ERROR_MARK} while reading as {fmt}: {type(exc).__name__}: {detail} "
            "(please report this with the file)",
        ) from exc
    if fmt == "native":
        # The stored provenance stays as it is; only where it was read from is added.
        return dataclasses.replace(
            recording, source=dataclasses.replace(recording.source, read_from=name)
        )
    return dataclasses.replace(
        recording,
        source=dataclasses.replace(
            recording.source, sha256=hashlib.sha256(raw).hexdigest(), read_from=name
        ),
    )


def _check_options(format: str | None, bvh_unit: str) -> None:
    if format is not None and format not in FORMATS:
        raise ConfigError(f"unknown recording format {format!r}; expected one of {FORMATS}")
    if bvh_unit not in (*BVH_UNITS, "auto"):
        raise ConfigError(f"unknown BVH unit {bvh_unit!r}; expected one of {(*BVH_UNITS, 'auto')}")


def _gunzip(raw: bytes, name: str, max_bytes: int, *, limit_only: bool = False) -> bytes:
    """Decompress a (possibly multi-member) gzip stream, stopping past ``max_bytes``.

    With ``limit_only`` a stream cut short is not an error (used to sniff the first bytes).
    """
    out: list[bytes] = []
    total = 0
    rest = raw
    try:
        while rest:
            dec = zlib.decompressobj(wbits=31)
            # max_length bounds the memory a gzip bomb can take before we notice it.
            chunk = dec.decompress(rest, max_bytes + 1 - total)
            total += len(chunk)
            out.append(chunk)
            if total > max_bytes:
                if limit_only:
                    break
                raise RecordingTooLargeError(
                    name, f"decompresses to more than {max_bytes} bytes; that is the limit"
                )
            if not dec.eof:
                if limit_only:
                    break
                raise RecordingFormatError(name, "gzip stream is truncated")
            rest = dec.unused_data
            # Trailing zero padding after the last member is legal in gzip files.
            if rest.strip(b"\x00") == b"":
                break
            if rest[:2] != _GZIP_MAGIC:
                raise RecordingFormatError(name, "unexpected bytes after the gzip stream")
    except zlib.error as exc:
        if limit_only and out:
            return b"".join(out)
        raise RecordingFormatError(name, f"corrupt gzip stream ({exc})") from None
    return b"".join(out)


def detect_format(data: bytes, path: str | os.PathLike[str]) -> str:
    """The format of a recording from its first bytes.

    Parameters
    ----------
    data
        The content (a gzip stream is decompressed as far as needed to look inside).
    path
        Used in the error message only; the name's extension plays no part.

    Returns
    -------
    str
        One of :data:`FORMATS`.

    Raises
    ------
    RecordingFormatError
        Empty, binary or unrecognised content.
    """
    name = str(path)
    head = data[:_SNIFF]
    if head[:2] == _GZIP_MAGIC:
        head = _gunzip(data, name, _SNIFF, limit_only=True)[:_SNIFF]
    if not head:
        raise RecordingFormatError(name, "empty file; expected a recording")
    if head[:4] in (b"PK\x03\x04", b"PK\x05\x06"):
        return "native"
    if b"\x00" in head:
        raise RecordingFormatError(
            name, "binary content; expected a text recording or a native zip", line=1
        )
    text = head.lstrip(b"\xef\xbb\xbf").lstrip()
    if not text:
        raise RecordingFormatError(name, "the file holds only white space; expected a recording")
    first_line = text.split(b"\n", 1)[0]
    if text.startswith(b"HIERARCHY"):
        return "bvh"
    if text[:1] == b"[":
        return "kinectron"
    if text[:1] == b"{":
        return "k4abt_json"
    if b";" in first_line and b"timestamp" in first_line.lower():
        return "k4abt_csv"
    if _NTU_START.match(text):
        return "ntu"
    shown = first_line[:40].decode("utf-8", "replace")
    raise RecordingFormatError(
        name,
        f"unknown recording format (starts with {shown!r}); expected NTU .skeleton text, a "
        "Kinectron JSON array, k4abt JSON or ;-separated CSV, BVH (HIERARCHY) or a native zip",
        line=1,
    )
