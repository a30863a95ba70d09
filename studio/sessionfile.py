"""The session's one-file format: a zip of ``session.json`` and ``.npy`` arrays.

A session file is readable with the standard library and numpy alone (``zipfile``, ``json``,
``numpy.load(..., allow_pickle=False)``); nothing in it is pickled. Members::

    session.json             the manifest (below)
    sources/<id>             each source's raw bytes, as uploaded (the file is self-contained)
    videos/<id>              a recording's colour video, the file's bytes (only with videos)
    learned/t.npy            (M,) s        the learned path's time stamps   } only with a
    learned/path.npy         (M, 2) m      the learned path                 } learned result
    learned/covariance.npy   (M, 2, 2) m²  its GMR covariance (the band)    }
    learned/start.npy        (2,) m        the path's start                 }
    learned/goal.npy         (2,) m        the path's goal                  }
    run/<series>.npy         (K,)          each of ``session.RUN_SERIES``   only with a run

An arm session (``"kind": "arm"``) keeps its learned gesture and its reproduction instead::

    learned/t.npy            (M,) s          the learned joint trajectory's time stamps
    learned/q.npy            (M, 7) rad      what the arm plays (feasible)
    learned/mean.npy         (M, 7) rad      the GMR mean as learnt
    learned/covariance.npy   (M, 7, 7) rad²  its GMR covariance
    learned/band.npy         (M, 7) rad      2·sqrt(diag covariance)
    learned/pca_mean.npy     (7,) rad        } the PCA, only when learned after one
    learned/pca_components.npy (P, 7)        }
    run/<series>.npy         (K,)            each of ``pipeline.arm.ARM_RUN_SERIES`` (all finite)

with the learned gesture's scalars (gesture, demonstrations, K, PCA variance kept, errors) in
its report, from which :func:`~studio.pipeline.arm.plan_from_report` rebuilds the
:class:`~studio.pipeline.arm.ArmPlan`. Sources of kind ``"joints"`` (kinesthetic joint tables)
belong to arm sessions only. Both came without a schema bump: a mobile session's file is as it
was, and an older studio refuses an arm file's new members or kind by name.

``session.json`` (schema version 2)::

    {"format": "lfd-studio-session", "schema_version": 2, "name": ..., "created": ISO 8601,
     "modified": ISO 8601, "studio_version": ..., "notes": {str: str},
     "params": Params.model_dump(mode="json"),
     "sources": [{"id", "name", "kind", "size", "sha256", "member"}, ...],
     "results": {"learned": {"params", "inputs", "report", "arrays": {name: member}} | null,
                 "run": {"params", "inputs", "summary", "arrays": {name: member}} | null},
     "videos": [{"recording", "name", "size", "sha256", "member"}, ...],  (only with videos)
     "kind": "arm"}                                        (only for an arm session)

``inputs`` of a result is :meth:`Session.inputs_fingerprint
<studio.session.Session.inputs_fingerprint>` of the sources it was computed from (64 hex digits,
or ``""``: unknown): with its ``params`` it tells whether the result is current
(:meth:`Session.learned_is_current <studio.session.Session.learned_is_current>`). A result the
session's sources no longer match is saved as it is, stale, with the fingerprint it was made
from. A file written before ``inputs`` existed has none (same schema version 2): its results
get the fingerprint of the file's own sources on loading, since they were saved together.

``params.demos`` may name only the file's own recordings (``boundaries`` keys, ``excluded``
``RECORDING_ID/INDEX`` ids: :func:`studio.session.check_demo_refs`); another is refused.

``videos`` (one entry per recording that has a colour video, in the order of ``sources``;
``member`` is ``videos/<recording id>``) is written only when the session has a video, so a
session without one gives the same bytes as before videos existed; it needs no new schema
version (an older studio refuses the unknown field by name).

Every array is float64, little-endian, C order. Learned arrays and the run's ``t`` are finite;
the other run series may hold NaN where a quantity is undefined.

The bytes are deterministic: members in a fixed order with fixed times (1980-01-01) and
attributes, so ``session_to_bytes(session_from_bytes(b)) == b`` for every file this module
wrote. Sources that are already compressed (gzip, zip, bzip2, xz, zstd) and videos are stored,
everything else is deflated.

Loading validates everything and names what is wrong with
:class:`~studio.errors.SessionFileError` (``walks.zip: session.json [params.skill.n_components]:
...``, ``walks.zip: sources/c_shape: sha256 mismatch ...``): not a zip, unsafe member names
(absolute, ``..``, backslashes), too many members or too many bytes once inflated (zip bombs),
unknown or missing members, bad JSON, every manifest field, parameters (through
:func:`~studio.pipeline.params.validate_params`), checksums and sizes, array dtypes, shapes and
finiteness. A file of a newer schema is refused; an older one is migrated
(:func:`migrate_v1`).

Saving (:func:`save_session`) is atomic: the file is written to ``.<name>.tmp-XXXXXXXX`` in
the same folder, flushed, fsynced and renamed over the target, and the folder is fsynced, so a
crash at any moment leaves either the previous file or the new one. A leftover temporary file
starts with a dot and does not end in ``.zip``, so it is never taken for a session.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import hashlib
import io
import json
import math
import os
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import IO, Any, NoReturn

import numpy as np

from studio.errors import ConfigError, DataError, SessionFileError
from studio.pipeline import Params, Plan, Source, validate_params
from studio.pipeline.arm import ArmPlan, plan_from_report
from studio.pipeline.core import check_id, jsonable
from studio.session import (
    RUN_SERIES,
    VIDEO_EXTENSIONS,
    LearnedResult,
    RunResult,
    Session,
    Video,
    check_demo_refs,
)

#: The ``format`` field of every session file.
FORMAT = "lfd-studio-session"
#: The schema this module writes; it reads this one and every older one.
SCHEMA_VERSION = 2
#: The manifest member.
MANIFEST = "session.json"

#: Most bytes a session file may hold once inflated (all members together), by default.
MAX_SESSION_BYTES = 1 << 30
#: Most members a session file may have (its sources, arrays and the manifest).
MAX_MEMBERS = 2048
#: Most sources in one session.
MAX_SOURCES = 1000
#: Largest ``session.json``.
MAX_MANIFEST_BYTES = 16 << 20

#: The learned result's arrays: name → shape, ``"M"`` the path's sample count.
LEARNED_ARRAYS: dict[str, tuple[int | str, ...]] = {
    "t": ("M",),
    "path": ("M", 2),
    "covariance": ("M", 2, 2),
    "start": (2,),
    "goal": (2,),
}
#: Run series that must be finite (the others may hold NaN where a value is undefined).
FINITE_RUN_SERIES = ("t",)
#: An arm session's learned arrays (every one finite); ``"P"`` the PCA's components.
ARM_LEARNED_ARRAYS: dict[str, tuple[int | str, ...]] = {
    "t": ("M",),
    "q": ("M", 7),
    "mean": ("M", 7),
    "covariance": ("M", 7, 7),
    "band": ("M", 7),
}
#: ... and its PCA's, only when learned after one.
ARM_PCA_ARRAYS: dict[str, tuple[int | str, ...]] = {"pca_mean": (7,), "pca_components": ("P", 7)}
#: The learned report's keys an arm plan is rebuilt from.
ARM_PLAN_REPORT = (
    "gesture", "demos", "n_components", "pca_variance_kept", "rms_joint_error_rad", "ee_error_cm",
)  # fmt: skip


def learned_arrays(kind: str = "mobile", *, pca: bool = False) -> dict[str, tuple[int | str, ...]]:
    """The learned result's arrays of a session ``kind``: name → shape."""
    if kind == "arm":
        return {**ARM_LEARNED_ARRAYS, **(ARM_PCA_ARRAYS if pca else {})}
    return LEARNED_ARRAYS


def run_arrays(kind: str = "mobile") -> tuple[str, ...]:
    """The run's series of a session ``kind`` (each (K,))."""
    from studio.pipeline.arm import ARM_RUN_SERIES

    return ARM_RUN_SERIES if kind == "arm" else RUN_SERIES


def _finite_run(kind: str) -> tuple[str, ...]:
    return run_arrays(kind) if kind == "arm" else FINITE_RUN_SERIES


def _has_pca(plan: Any) -> bool:
    return getattr(plan, "pca_mean", None) is not None


#: Fixed member time (the zip epoch), so the same session gives the same bytes.
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
#: Magic numbers of data that deflate cannot shrink: stored as it is.
_COMPRESSED_MAGIC = (b"\x1f\x8b", b"PK\x03\x04", b"BZh", b"\xfd7zXZ\x00", b"\x28\xb5\x2f\xfd")
_KINDS = ("recording", "trajectory", "joints")
_MAX_TEXT = 200
_MAX_NOTE = 100_000


class SessionFileTooLargeError(SessionFileError):
    """A session file over a size limit, as it is or once inflated (the API answers 413)."""


class _ProblemError(Exception):
    """What is wrong, where: converted to :class:`SessionFileError` with the file's name."""

    def __init__(
        self, member: str | None, reason: str, field: str | None = None, *, too_large: bool = False
    ) -> None:
        super().__init__(reason)
        self.member, self.reason, self.field = member, reason, field
        self.too_large = too_large


def _fail(
    member: str | None, reason: str, field: str | None = None, *, too_large: bool = False
) -> NoReturn:
    raise _ProblemError(member, reason, field, too_large=too_large)


def _error(name: str, bad: _ProblemError) -> SessionFileError:
    where = (bad.member or "") + (f" [{bad.field}]" if bad.field else "")
    cls = SessionFileTooLargeError if bad.too_large else SessionFileError
    exc = cls(name, f"{where}: {bad.reason}" if where else bad.reason)
    # The API returns these beside the message.
    exc.member = bad.member  # type: ignore[attr-defined]
    exc.field = bad.field
    return exc


# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------


def source_member(source_id: str) -> str:
    """The member holding a source's bytes (``sources/<id>``)."""
    return f"sources/{source_id}"


def video_member(source_id: str) -> str:
    """The member holding a recording's video (``videos/<id>``)."""
    return f"videos/{source_id}"


def learned_member(name: str) -> str:
    return f"learned/{name}.npy"


def run_member(name: str) -> str:
    return f"run/{name}.npy"


def _unsavable(value: Any) -> Any:
    raise DataError(f"cannot save a {type(value).__name__} in session.json: {value!r:.80}")


def _jsonable(value: Any) -> Any:
    """Plain JSON data (:func:`studio.pipeline.core.jsonable`); anything else is refused."""
    return jsonable(value, other=_unsavable)


def session_manifest(s: Session) -> dict[str, Any]:
    """The ``session.json`` of ``s`` as plain JSON data (see the module docstring)."""
    learned = run = None
    if s.learned is not None:
        learned = {
            "params": s.learned.params.model_dump(mode="json"),
            "inputs": s.learned.inputs,
            "report": _jsonable(s.learned.report),
            "arrays": {
                k: learned_member(k) for k in learned_arrays(s.kind, pca=_has_pca(s.learned.plan))
            },
        }
    if s.run is not None:
        run = {
            "params": s.run.params.model_dump(mode="json"),
            "inputs": s.run.inputs,
            "summary": _jsonable(s.run.summary),
            "arrays": {k: run_member(k) for k in run_arrays(s.kind)},
        }
    manifest = _jsonable(
        {
            "format": FORMAT,
            "schema_version": SCHEMA_VERSION,
            "name": s.name,
            "created": s.created,
            "modified": s.modified,
            "studio_version": s.studio_version,
            "notes": dict(s.notes),
            "params": s.params.model_dump(mode="json"),
            "sources": [
                {
                    "id": src.id,
                    "name": src.name,
                    "kind": src.kind,
                    "size": src.size,
                    "sha256": src.sha256,
                    "member": source_member(src.id),
                }
                for src in s.sources
            ],
            "results": {"learned": learned, "run": run},
        }
    )
    if s.kind != "mobile":  # absent for a mobile session: such files are as they always were
        manifest["kind"] = s.kind
    if s.videos:
        order = [src.id for src in s.sources if src.id in s.videos]
        order += sorted(rid for rid in s.videos if rid not in set(order))  # refused on save
        manifest["videos"] = [
            {
                "recording": rid,
                "name": s.videos[rid].name,
                "size": s.videos[rid].size,
                "sha256": s.videos[rid].sha256,
                "member": video_member(rid),
            }
            for rid in order
        ]
    return manifest


def session_arrays(s: Session) -> dict[str, np.ndarray]:
    """The session's result arrays by member name (``learned/path.npy``, ``run/t.npy``, ...).

    float64, C order, as they are written; :meth:`Session.equals` compares these bit for bit.
    """
    out: dict[str, np.ndarray] = {}
    if s.learned is not None:
        plan = s.learned.plan
        for k in learned_arrays(s.kind, pca=_has_pca(plan)):
            if not hasattr(plan, k):
                raise DataError(
                    f"cannot save the learned result: a {s.kind} session's plan has no {k}"
                )
            out[learned_member(k)] = np.ascontiguousarray(getattr(plan, k), dtype="<f8")
    if s.run is not None:
        series = run_arrays(s.kind)
        missing = [k for k in series if k not in s.run.series]
        if missing:
            raise DataError(f"cannot save the run: series {', '.join(missing)} missing")
        for k in series:
            out[run_member(k)] = np.ascontiguousarray(s.run.series[k], dtype="<f8")
    return out


def _write_zip(fileobj: IO[bytes], s: Session) -> None:
    manifest = session_manifest(s)
    arrays = session_arrays(s)
    # What load would refuse is refused here, so a saved file always loads.
    try:
        parsed = _parse_manifest(manifest)
        _check_arrays(arrays, parsed)
    except _ProblemError as bad:
        raise DataError(f"cannot save session {s.name!r}: {_error('', bad).reason}") from None
    text = json.dumps(manifest, indent=1, ensure_ascii=False, allow_nan=False) + "\n"
    with zipfile.ZipFile(fileobj, "w", allowZip64=True) as zf:
        _put(zf, MANIFEST, text.encode("utf-8"))
        for src in s.sources:
            _put(
                zf,
                source_member(src.id),
                src.data,
                deflate=not src.data.startswith(_COMPRESSED_MAGIC),
            )
        for entry in manifest.get("videos", ()):
            # Video is compressed already: deflate would spend seconds to gain nothing.
            _put(zf, entry["member"], s.videos[entry["recording"]].data, deflate=False)
        for member, arr in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, arr, version=(1, 0), allow_pickle=False)
            _put(zf, member, buf.getvalue())


def _put(zf: zipfile.ZipFile, member: str, data: bytes, *, deflate: bool = True) -> None:
    info = zipfile.ZipInfo(member, date_time=_ZIP_TIME)
    info.create_system = 3  # Unix, whatever the platform: the same bytes everywhere
    info.external_attr = 0o644 << 16
    info.compress_type = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
    zf.writestr(info, data, compresslevel=6 if deflate else None)


def session_to_bytes(s: Session) -> bytes:
    """The session file of ``s`` (deterministic bytes)."""
    buf = io.BytesIO()
    _write_zip(buf, s)
    return buf.getvalue()


def save_session(s: Session, path: str | Path) -> Path:
    """Write ``s`` to ``path`` atomically; the previous file survives any crash. Returns path.

    Written to ``.<name>.tmp-XXXXXXXX`` beside it, flushed and fsynced, renamed over ``path``
    (``os.replace``), and the folder fsynced so the rename itself is on disk.
    """
    target = Path(path)
    folder = target.parent
    try:
        mode = target.stat().st_mode & 0o777
    except OSError:
        mode = 0o644
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.tmp-", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            if hasattr(os, "fchmod"):
                os.fchmod(f.fileno(), mode)  # mkstemp makes 0600; keep what the file had
            _write_zip(f, s)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        # Also on KeyboardInterrupt: the half-written file must not stay behind.
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(folder)
    return target


def _fsync_dir(folder: Path) -> None:
    try:
        dfd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return  # not every platform opens folders (Windows): the rename is what matters there
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def is_temp_name(name: str) -> bool:
    """Whether a file name is one of :func:`save_session`'s temporary files."""
    return name.startswith(".") and ".tmp-" in name


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------


def load_session(path: str | Path, *, max_bytes: int = MAX_SESSION_BYTES) -> Session:
    """The session in the file at ``path``; :class:`SessionFileError` naming what is wrong."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise SessionFileTooLargeError(p, f"{size} bytes, more than the {max_bytes} allowed")
        data = p.read_bytes()
    except OSError as exc:
        raise SessionFileError(p, f"cannot read the file ({exc.strerror or exc})") from None
    return session_from_bytes(data, str(p), max_bytes=max_bytes)


def session_from_bytes(
    data: bytes, name: str = "<upload>", *, max_bytes: int = MAX_SESSION_BYTES
) -> Session:
    """The session in a session file's bytes (an upload); ``name`` is used in messages.

    ``max_bytes`` bounds the file and the sum of its members once inflated.
    """
    try:
        return _read(data, max_bytes)
    except _ProblemError as bad:
        raise _error(name, bad) from None


def _read(data: bytes, max_bytes: int) -> Session:
    if len(data) > max_bytes:
        _fail(None, f"{len(data)} bytes, more than the {max_bytes} allowed", too_large=True)
    if not data.startswith(b"PK"):
        what = "a gzip file" if data.startswith(b"\x1f\x8b") else "not a zip archive"
        _fail(None, f"not a session file ({what}; expected a zip with {MANIFEST})")
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except Exception as exc:  # BadZipFile, NotImplementedError, UnicodeDecodeError, struct.error
        _fail(None, f"not a session file (not a readable zip archive: {_one_line(exc)})")
    with zf:
        members = _members(zf, max_bytes)
        manifest = _json(_read_member(zf, members, MANIFEST, MAX_MANIFEST_BYTES))
        manifest = _upgrade(manifest)
        return _build(zf, members, manifest)


def _members(zf: zipfile.ZipFile, max_bytes: int) -> dict[str, zipfile.ZipInfo]:
    """The file members by name, after the safety checks (names, count, sizes, methods)."""
    infos = zf.infolist()
    if len(infos) > MAX_MEMBERS:
        _fail(None, f"{len(infos)} members, more than the {MAX_MEMBERS} allowed")
    members: dict[str, zipfile.ZipInfo] = {}
    total = 0
    for info in infos:
        name = info.orig_filename
        _check_member_name(name)
        if name.endswith("/"):
            continue  # a folder entry (some zip tools add them): holds nothing
        if name in members:
            _fail(name, "the member appears twice")
        if info.flag_bits & 0x1:
            _fail(name, "encrypted members are not supported")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            _fail(
                name,
                f"compression method {info.compress_type} is not supported (stored or deflated)",
            )
        total += info.file_size
        if total > max_bytes:
            _fail(
                None,
                f"more than {max_bytes} bytes once inflated (the members say {total} "
                "so far): refused",
                too_large=True,
            )
        members[name] = info
    if MANIFEST not in members:
        _fail(MANIFEST, "missing: not a session file")
    return members


def _check_member_name(name: str) -> None:
    bad = (
        not name
        or len(name) > 300
        or name.startswith("/")
        or "\\" in name
        or any(ord(c) < 32 for c in name)
        or ":" in name
        or any(part in ("", ".", "..") for part in PurePosixPath(name.rstrip("/")).parts)
        or name.rstrip("/") != str(PurePosixPath(name.rstrip("/")))
    )
    if bad:
        _fail(
            repr(name)[1:-1][:120],
            "unsafe member name (absolute, '..', '\\', control characters or an empty part)",
        )


def _read_member(
    zf: zipfile.ZipFile, members: dict[str, zipfile.ZipInfo], name: str, limit: int | None = None
) -> bytes:
    info = members.get(name)
    if info is None:
        _fail(name, "missing member")
    if limit is not None and info.file_size > limit:
        _fail(name, f"{info.file_size} bytes, more than the {limit} allowed", too_large=True)
    try:
        with zf.open(info) as f:
            # Never inflate more than the member says it holds (the sum of which is bounded).
            data = f.read(info.file_size + 1)
    except Exception as exc:  # BadZipFile (CRC), zlib.error, EOFError: a corrupt stream
        _fail(name, f"corrupt member ({_one_line(exc)})")
    if len(data) != info.file_size:
        _fail(name, f"holds {len(data)} bytes, the zip directory says {info.file_size}")
    return data


def _json(raw: bytes) -> dict[str, Any]:
    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in items:
            if k in out:
                _fail(MANIFEST, f"key {k!r} appears twice")
            out[k] = v
        return out

    def constant(word: str) -> NoReturn:
        _fail(MANIFEST, f"{word} is not JSON (numbers must be finite)")

    try:
        text = raw.decode("utf-8")
        value = json.loads(text, object_pairs_hook=pairs, parse_constant=constant)
    except UnicodeDecodeError as exc:
        _fail(MANIFEST, f"not UTF-8 text ({exc.reason} at byte {exc.start})")
    except json.JSONDecodeError as exc:
        _fail(MANIFEST, f"bad JSON at line {exc.lineno} column {exc.colno}: {exc.msg}")
    except RecursionError:
        _fail(MANIFEST, "bad JSON: nested too deeply")
    if not isinstance(value, dict):
        _fail(MANIFEST, f"expected a JSON object, got {_kind(value)}")
    return value


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200] or type(exc).__name__


def _kind(value: Any) -> str:
    return {
        dict: "an object",
        list: "a list",
        str: "a string",
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        type(None): "null",
    }.get(type(value), "?")


def _upgrade(manifest: dict[str, Any]) -> dict[str, Any]:
    """Check format and schema version; migrate older schemas to the current one."""
    fmt = manifest.get("format")
    if fmt != FORMAT:
        _fail(
            MANIFEST,
            f"not an LfD Studio session (expected {FORMAT!r}, got {_short(fmt)})",
            "format",
        )
    version = manifest.get("schema_version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        _fail(MANIFEST, f"expected a positive integer, got {_short(version)}", "schema_version")
    if version > SCHEMA_VERSION:
        _fail(
            MANIFEST,
            f"written by a newer LfD Studio (schema {version}; this one reads up to "
            f"{SCHEMA_VERSION}): update LfD Studio",
            "schema_version",
        )
    if version == 1:
        manifest = _migrate_v1(manifest)
    return manifest


def _short(value: Any) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


# -- the manifest's fields ----------------------------------------------------------------------


class _Fields:
    """Typed access to a JSON object's fields, failing with the field's full name."""

    def __init__(self, obj: Any, where: str) -> None:
        if not isinstance(obj, dict):
            _fail(MANIFEST, f"expected an object, got {_kind(obj)}", where or None)
        self.obj, self.where = obj, where

    def name(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def only(self, *keys: str) -> None:
        extra = [k for k in self.obj if k not in keys]
        if extra:
            _fail(MANIFEST, f"unknown field; expected {', '.join(keys)}", self.name(extra[0]))

    def get(self, key: str, check: Callable[[Any], str | None]) -> Any:
        if key not in self.obj:
            _fail(MANIFEST, "missing field", self.name(key))
        value = self.obj[key]
        problem = check(value)
        if problem:
            _fail(MANIFEST, f"{problem}, got {_short(value)}", self.name(key))
        return value


def _text(limit: int = _MAX_TEXT, *, empty: bool = True) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        if not isinstance(v, str) or len(v) > limit or (not empty and not v):
            return f"expected a string of {'0' if empty else '1'} to {limit} characters"
        if any(ord(c) < 32 for c in v):
            return "expected a string without control characters"
        return None

    return check


def _timestamp(v: Any) -> str | None:
    if not isinstance(v, str) or len(v) > 40:
        return "expected an ISO 8601 time such as 2026-01-31T12:00:00Z"
    try:
        dt.datetime.fromisoformat(v)
    except ValueError:
        return "expected an ISO 8601 time such as 2026-01-31T12:00:00Z"
    return None


def _params(value: Any, where: str) -> Params:
    try:
        return validate_params(value)
    except ConfigError as exc:
        field = f"{where}.{exc.field}" if exc.field else where
        _fail(MANIFEST, str(exc).removeprefix(f"{exc.field}: ") if exc.field else str(exc), field)


@dataclass
class _Parsed:
    """A checked manifest: the session's fields and where its members are."""

    name: str
    created: str
    modified: str
    studio_version: str
    notes: dict[str, str]
    params: Params
    sources: list[tuple[str, str, str, int, str, str]]  # id, name, kind, size, sha256, member
    learned: tuple[Params, dict[str, Any], str | None] | None  # params, report, inputs
    run: tuple[Params, dict[str, Any], str | None] | None  # params, summary, inputs
    videos: list[tuple[str, str, int, str, str]]  # recording id, name, size, sha256, member
    kind: str = "mobile"
    #: the learned arrays' names and shapes (an arm plan's PCA is optional)
    learned_arrays: dict[str, tuple[int | str, ...]] | None = None


def _parse_manifest(manifest: dict[str, Any]) -> _Parsed:
    """Every field of a (current-schema) manifest checked; reads no member."""
    top = _Fields(manifest, "")
    top.only(
        "format",
        "schema_version",
        "name",
        "created",
        "modified",
        "studio_version",
        "notes",
        "params",
        "sources",
        "results",
        "videos",
        "kind",
    )
    name = top.get("name", _text())
    kind = top.get("kind", _one_of(SESSION_KINDS)) if "kind" in top.obj else "mobile"
    created = top.get("created", _timestamp)
    modified = top.get("modified", _timestamp)
    version = top.get("studio_version", _text(64))
    notes = top.get("notes", _object)
    for k, v in notes.items():
        if _text(64, empty=False)(k) or not isinstance(v, str) or len(v) > _MAX_NOTE:
            _fail(
                MANIFEST,
                f"expected a string of at most {_MAX_NOTE} characters under a key of "
                f"1 to 64 characters, got {_short(v)}",
                f"notes.{k[:64]}",
            )
    params = _params(top.get("params", _any), "params")
    sources = _source_entries(top.get("sources", _list(MAX_SOURCES)))
    for i, (_, _, skind, *_rest) in enumerate(sources):
        if skind == "joints" and kind != "arm":
            _fail(
                MANIFEST,
                "a joint table (kinesthetic demonstration) belongs to an arm session; this one "
                f"is {kind}",
                f"sources[{i}].kind",
            )
    try:
        check_demo_refs(params, [sid for sid, *_ in sources])
    except ConfigError as exc:  # "demos.excluded[2]: why" → [params.demos.excluded[2]]: why
        where, _, reason = str(exc).partition(": ")
        _fail(MANIFEST, reason, f"params.{where}")

    res = _Fields(top.get("results", _any), "results")
    res.only("learned", "run")
    specs = [learned_arrays(kind)] + ([learned_arrays(kind, pca=True)] if kind == "arm" else [])
    before = "normalised" if kind == "arm" else None
    learned, lspec = _result(res, "learned", "report", specs, learned_member, before)
    run, _ = _result(
        res, "run", "summary", [dict.fromkeys(run_arrays(kind), ("K",))], run_member, before
    )
    if learned is not None and kind == "arm":
        _arm_report_fields(learned[1])
    videos = _video_entries(top.obj["videos"], sources) if "videos" in top.obj else []
    return _Parsed(
        name,
        created,
        modified,
        version,
        dict(notes),
        params,
        sources,
        learned,
        run,
        videos,
        kind,
        lspec,
    )


def _arm_report_fields(report: dict[str, Any]) -> None:
    """The fields of an arm learned report an :class:`ArmPlan` is rebuilt from, checked."""

    def number(v: Any) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)

    checks: dict[str, tuple[Callable[[Any], bool], str]] = {
        "gesture": (lambda v: isinstance(v, str) and 0 < len(v) <= 64, "a gesture name"),
        "demos": (
            lambda v: isinstance(v, list) and all(isinstance(d, str) for d in v),
            "a list of demonstration ids",
        ),
        "n_components": (
            lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 100,
            "an integer K",
        ),
        "pca_variance_kept": (lambda v: number(v) and 0.0 <= v <= 1.0 + 1e-9, "a fraction"),
        "rms_joint_error_rad": (
            lambda v: isinstance(v, list) and len(v) == 7 and all(number(x) for x in v),
            "7 finite numbers",
        ),
        "ee_error_cm": (number, "a finite number"),
    }
    for key in ARM_PLAN_REPORT:
        ok, what = checks[key]
        if key not in report:
            _fail(
                MANIFEST,
                "missing field (an arm plan is rebuilt from it)",
                f"results.learned.report.{key}",
            )
        if not ok(report[key]):
            _fail(
                MANIFEST,
                f"expected {what}, got {_short(report[key])}",
                f"results.learned.report.{key}",
            )


def _result(
    res: _Fields,
    kind: str,
    body: str,
    specs: list[dict[str, tuple[int | str, ...]]],
    member_of: Callable[[str], str],
    time_warp_before: str | None = None,
) -> tuple[tuple[Params, dict[str, Any], str | None] | None, dict[str, tuple[int | str, ...]]]:
    """``results.<kind>`` (``learned`` or ``run``): ``(params, <body> object, inputs)`` or None,
    and which of the array ``specs`` (name → shape) its ``arrays`` name (the first if none).

    ``time_warp_before``: the ``arm.time_warp`` a result was made with when its parameters
    predate that field (an arm session's results before DTW were learned on normalised time, so
    they are not current under the new default)."""
    raw = res.get(kind, _any)
    if raw is None:
        return None, specs[0]
    f = _Fields(raw, f"results.{kind}")
    f.only("params", "inputs", body, "arrays")
    raw_params = f.get("params", _any)
    arm = raw_params.get("arm") if isinstance(raw_params, dict) else None
    if time_warp_before is not None and isinstance(arm, dict) and "time_warp" not in arm:
        raw_params = {**raw_params, "arm": {**arm, "time_warp": time_warp_before}}
    params = _params(raw_params, f"results.{kind}.params")
    inputs = f.get("inputs", _inputs) if "inputs" in f.obj else None
    obj = f.get(body, _object)
    names = [{k: member_of(k) for k in spec} for spec in specs]
    given = f.obj.get("arrays")
    chosen = next((i for i, n in enumerate(names) if n == given), 0)
    _array_names(f, names[chosen])
    return (params, obj, inputs), specs[chosen]


def _build(
    zf: zipfile.ZipFile, members: dict[str, zipfile.ZipInfo], manifest: dict[str, Any]
) -> Session:
    parsed = _parse_manifest(manifest)
    used = {MANIFEST}
    sources = []
    for sid, sname, kind, size, digest, member in parsed.sources:
        data = _read_member(zf, members, member)
        used.add(member)
        if len(data) != size:
            _fail(member, f"size mismatch: {len(data)} bytes, session.json says {size}")
        actual = hashlib.sha256(data).hexdigest()
        if actual != digest:
            _fail(
                member,
                f"sha256 mismatch: the bytes hash to {actual[:12]}..., session.json "
                f"says {digest[:12]}... (the file was altered)",
            )
        sources.append(Source(id=sid, name=sname, data=data, kind=kind, sha256=digest))  # type: ignore[arg-type]
    videos = {}
    for rid, vname, size, digest, member in parsed.videos:
        data = _read_member(zf, members, member)
        used.add(member)
        _check_bytes(member, data, size, digest)
        videos[rid] = Video(name=vname, data=data, sha256=digest)

    lspec = parsed.learned_arrays or learned_arrays(parsed.kind)
    series = run_arrays(parsed.kind)
    names = [learned_member(k) for k in lspec] if parsed.learned else []
    names += [run_member(k) for k in series] if parsed.run else []
    arrays = {m: _array(zf, members, m, used) for m in names}
    _check_arrays(arrays, parsed)
    learned = run = None
    # A file from before ``inputs`` (module docstring): its results were saved with its sources.
    own = Session(sources=sources).inputs_fingerprint()
    if parsed.learned is not None:
        lp, report, linputs = parsed.learned
        got = {k: arrays[learned_member(k)] for k in lspec}
        plan: Plan | ArmPlan = (
            plan_from_report(got, report) if parsed.kind == "arm" else Plan(**got)
        )
        learned = LearnedResult(
            params=lp, plan=plan, report=report, inputs=own if linputs is None else linputs
        )
    if parsed.run is not None:
        rp, summary, rinputs = parsed.run
        series = {k: arrays[run_member(k)] for k in run_arrays(parsed.kind)}
        run = RunResult(
            params=rp, summary=summary, series=series, inputs=own if rinputs is None else rinputs
        )

    unknown = sorted(set(members) - used)
    if unknown:
        _fail(unknown[0], "unknown member (not named in session.json)")
    return Session(
        name=parsed.name,
        sources=sources,
        params=parsed.params,
        learned=learned,
        run=run,
        created=parsed.created,
        modified=parsed.modified,
        studio_version=parsed.studio_version,
        notes=parsed.notes,
        videos=videos,
        kind=parsed.kind,
    )


def _check_bytes(member: str, data: bytes, size: int, digest: str) -> None:
    if len(data) != size:
        _fail(member, f"size mismatch: {len(data)} bytes, session.json says {size}")
    actual = hashlib.sha256(data).hexdigest()
    if actual != digest:
        _fail(
            member,
            f"sha256 mismatch: the bytes hash to {actual[:12]}..., session.json "
            f"says {digest[:12]}... (the file was altered)",
        )


#: What a session may teach (``Session.kind``).
SESSION_KINDS: tuple[str, ...] = ("mobile", "arm")


def _one_of(choices: tuple[str, ...]) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        return None if v in choices else f"expected one of {', '.join(choices)}"

    return check


def _any(v: Any) -> str | None:
    return None


def _object(v: Any) -> str | None:
    return None if isinstance(v, dict) else "expected an object"


def _list(limit: int) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        if not isinstance(v, list) or len(v) > limit:
            return f"expected a list of at most {limit} items"
        return None

    return check


def _array_names(f: _Fields, expected: dict[str, str]) -> None:
    f.get(
        "arrays",
        lambda v: None if v == expected else f"expected {_short(expected)}",
    )


def _source_entries(entries: list[Any]) -> list[tuple[str, str, str, int, str, str]]:
    out = []
    seen: set[str] = set()
    members = {MANIFEST}
    for i, entry in enumerate(entries):
        f = _Fields(entry, f"sources[{i}]")
        f.only("id", "name", "kind", "size", "sha256", "member")
        sid = f.get("id", lambda v: None if isinstance(v, str) else "expected a string")
        try:
            check_id(sid, "recording id")
        except ConfigError as exc:
            _fail(MANIFEST, str(exc), f.name("id"))
        if sid in seen:
            _fail(MANIFEST, f"recording id {sid!r} appears twice", f.name("id"))
        seen.add(sid)
        sname = f.get("name", _text(empty=False))
        if "/" in sname or "\\" in sname or sname in (".", ".."):
            _fail(
                MANIFEST,
                f"expected a file name without folders, got {_short(sname)}",
                f.name("name"),
            )
        kind = f.get("kind", lambda v: None if v in _KINDS else f"expected one of {_KINDS}")
        size = f.get(
            "size",
            lambda v: (
                None
                if isinstance(v, int) and not isinstance(v, bool) and v >= 0
                else "expected a size in bytes"
            ),
        )
        digest = f.get(
            "sha256",
            lambda v: (
                None
                if isinstance(v, str) and len(v) == 64 and all(c in "0123456789abcdef" for c in v)
                else "expected 64 lower-case hex digits"
            ),
        )
        member = f.get("member", _text(300, empty=False))
        if member.startswith(("learned/", "run/")):
            _fail(MANIFEST, "a source cannot live among the results", f.name("member"))
        if member in members:
            _fail(MANIFEST, f"member {member!r} is named twice", f.name("member"))
        members.add(member)
        out.append((sid, sname, kind, size, digest, member))
    return out


def _size(v: Any) -> str | None:
    if isinstance(v, int) and not isinstance(v, bool) and v >= 0:
        return None
    return "expected a size in bytes"


def _sha256(v: Any) -> str | None:
    if isinstance(v, str) and len(v) == 64 and all(c in "0123456789abcdef" for c in v):
        return None
    return "expected 64 lower-case hex digits"


def _inputs(v: Any) -> str | None:
    if v == "" or _sha256(v) is None:
        return None
    return "expected 64 lower-case hex digits (or an empty string: unknown)"


def _video_entries(
    entries: Any, sources: list[tuple[str, str, str, int, str, str]]
) -> list[tuple[str, str, int, str, str]]:
    """The checked ``videos`` entries: one per recording of ``sources``, in their order."""
    check = _list(MAX_SOURCES)(entries)
    if check:
        _fail(MANIFEST, f"{check}, got {_short(entries)}", "videos")
    kinds = {sid: kind for sid, _, kind, _, _, _ in sources}
    order = [sid for sid, *_ in sources]
    out = []
    for i, entry in enumerate(entries):
        f = _Fields(entry, f"videos[{i}]")
        f.only("recording", "name", "size", "sha256", "member")
        rid = f.get("recording", lambda v: None if isinstance(v, str) else "expected a string")
        if kinds.get(rid) != "recording":
            what = "a demonstration table" if rid in kinds else "no source of that id"
            _fail(
                MANIFEST,
                f"expected the id of a recording of the session, got {_short(rid)} ({what})",
                f.name("recording"),
            )
        if out and order.index(rid) <= order.index(out[-1][0]):
            _fail(
                MANIFEST,
                f"recording {rid!r} listed out of the order of sources, or twice",
                f.name("recording"),
            )
        vname = f.get("name", _text(empty=False))
        if "/" in vname or "\\" in vname or not vname.lower().endswith(VIDEO_EXTENSIONS):
            _fail(
                MANIFEST,
                f"expected a video file name ending in {', '.join(VIDEO_EXTENSIONS)} without "
                f"folders, got {_short(vname)}",
                f.name("name"),
            )
        size = f.get("size", _size)
        digest = f.get("sha256", _sha256)
        member = video_member(rid)
        f.get("member", lambda v, want=member: None if v == want else f"expected {want!r}")
        out.append((rid, vname, size, digest, member))
    return out


def _array(
    zf: zipfile.ZipFile, members: dict[str, zipfile.ZipInfo], member: str, used: set[str]
) -> np.ndarray:
    raw = _read_member(zf, members, member)
    used.add(member)
    _check_npy_header(member, raw)
    try:
        arr = np.load(io.BytesIO(raw), allow_pickle=False)
    except (ValueError, OSError, EOFError, TypeError, SyntaxError) as exc:
        _fail(member, f"not a readable .npy array ({_one_line(exc)})")
    if not isinstance(arr, np.ndarray):
        _fail(member, "not a .npy array")
    if arr.dtype != np.dtype("<f8"):
        _fail(member, f"dtype {arr.dtype.str}, expected float64 ('<f8')")
    return np.ascontiguousarray(arr)


def _check_npy_header(member: str, raw: bytes) -> None:
    """The .npy header describes exactly the bytes that follow it (before numpy allocates)."""
    if not raw.startswith(b"\x93NUMPY"):
        _fail(member, "not a .npy array")
    f = io.BytesIO(raw)
    try:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            _fail(member, f".npy format version {version} is not supported (1.0 or 2.0)")
    except (ValueError, OSError, EOFError, TypeError, SyntaxError) as exc:
        _fail(member, f"not a readable .npy array ({_one_line(exc)})")
    if dtype != np.dtype("<f8"):
        _fail(member, f"dtype {dtype.str}, expected float64 ('<f8')")
    want = math.prod(shape) * dtype.itemsize
    if len(raw) - f.tell() != want:
        _fail(
            member,
            f"the header says shape {shape} ({want} bytes) but {len(raw) - f.tell()} bytes follow",
        )


def _shape_text(shape: tuple[int | str, ...]) -> str:
    inner = ", ".join(str(d) for d in shape)
    return f"({inner},)" if len(shape) == 1 else f"({inner})"


def _check_arrays(arrays: dict[str, np.ndarray], parsed: _Parsed) -> None:
    """Shapes and finiteness of the result arrays (on load and before a save)."""
    lspec = parsed.learned_arrays or learned_arrays(parsed.kind)
    rspec = dict.fromkeys(run_arrays(parsed.kind), ("K",))
    for on, member_of, names, sizes, finite in (
        (parsed.learned is not None, learned_member, lspec, "M", tuple(lspec)),
        (parsed.run is not None, run_member, rspec, "K", _finite_run(parsed.kind)),
    ):
        if not on:
            continue
        t = arrays[member_of("t")]
        if t.ndim != 1 or t.shape[0] < 1:
            _fail(member_of("t"), f"shape {t.shape}, expected ({sizes},) with {sizes} >= 1")
        n = t.shape[0]
        for k, shape in names.items():
            member = member_of(k)
            arr = arrays[member]
            # "P" (the PCA's components) is free from 1 to 7
            p = arr.shape[0] if arr.ndim and 1 <= arr.shape[0] <= 7 else -1
            if arr.shape != tuple(n if d == sizes else p if d == "P" else d for d in shape):
                _fail(
                    member,
                    f"shape {arr.shape}, expected {_shape_text(shape)}"
                    + (f" with {sizes} = {n} (the length of t)" if sizes in shape else ""),
                )
            if k in finite and not np.all(np.isfinite(arr)):
                _fail(member, "non-finite values (NaN or inf)")


# ---------------------------------------------------------------------------------------------
# Schema 1 (before namespaced parameters)
# ---------------------------------------------------------------------------------------------

#: Schema 1's flat parameter names → (namespace, field) of schema 2.
V1_PARAMETERS: dict[str, tuple[str, str]] = {
    "body": ("recording", "body"),
    "bvh_unit": ("recording", "bvh_unit"),
    "sensor_height_m": ("floor", "sensor_height_m"),
    "tilt_deg": ("floor", "tilt_deg"),
    "mode": ("floor", "mode"),
    "n_components": ("skill", "n_components"),
    "stiffness": ("skill", "stiffness"),
    "damping": ("skill", "damping"),
    "scaling": ("skill", "scaling"),
    "reg": ("skill", "reg"),
    "start_xy": ("plan", "start_xy"),
    "goal_xy": ("plan", "goal_xy"),
    "speed_m_s": ("plan", "speed_m_s"),
    "scenario": ("run", "scenario"),
    "compensator": ("run", "compensator"),
    "offset_start": ("run", "offset_start"),
    # Schema 1 kept one ``seed``. Its flat name map gave the name to the last record that had
    # it, the run's, so a schema-1 seed was always the run's noise seed and the skill's EM seed
    # could not be set (it was always 0, today's default): the seed goes to run.seed.
    "seed": ("run", "seed"),
}
#: Schema 1 names whose values are handled specially (or dropped: ``format``, ``path``).
V1_SPECIAL = ("boundaries", "workspace", "format", "path")
#: Renamed choices: schema-1 value → schema-2 value.
V1_VALUES: dict[str, dict[Any, Any]] = {
    "scaling": {"seed": "paper"},
    "scenario": {"seed": "drift"},
}


def migrate_v1(manifest: dict[str, Any], *, name: str = MANIFEST) -> dict[str, Any]:
    """A schema-1 manifest as a schema-2 one (pure; the members stay where they were).

    Schema 1 held one recording (``"recording": {"name", "size", "sha256", "member"}``) and its
    ``"parameters"`` as one flat object with the old pipeline names (:data:`V1_PARAMETERS`):
    ``scaling`` ``"seed"`` becomes ``"paper"``, ``scenario`` ``"seed"`` becomes ``"drift"``,
    ``boundaries`` (pairs, or null) is keyed by the recording's id, ``workspace`` (``{scale,
    rotation_rad, offset_xy}``, or null) becomes the ``demos.workspace_*`` fields, a ``null``
    ``stiffness`` (the core's default) today's default, ``seed`` the run's seed (see the note in
    :data:`V1_PARAMETERS`). ``format`` and ``path`` are dropped (readers detect the format; the
    recording is embedded). Schema 1 saved no results.
    """
    try:
        return _migrate_v1(manifest)
    except _ProblemError as bad:
        raise _error(name, bad) from None


def _migrate_v1(manifest: dict[str, Any]) -> dict[str, Any]:
    top = _Fields(manifest, "")
    top.only(
        "format",
        "schema_version",
        "name",
        "created",
        "modified",
        "studio_version",
        "recording",
        "parameters",
    )
    rec = _Fields(top.get("recording", lambda v: None), "recording")
    rec.only("name", "size", "sha256", "member")
    rec_name = rec.get("name", _text(empty=False))
    from studio.pipeline import id_from_name

    rid = id_from_name(rec_name)
    flat = _Fields(top.get("parameters", lambda v: None), "parameters")
    nested: dict[str, dict[str, Any]] = {}
    origin: dict[str, str] = {}  # schema-2 name → schema-1 name, to name the field in errors
    for key, value in flat.obj.items():
        if key in V1_PARAMETERS:
            ns, field = V1_PARAMETERS[key]
            value = V1_VALUES.get(key, {}).get(value, value) if isinstance(value, str) else value
            if key == "stiffness" and value is None:
                continue  # "the core's default": today's default
            nested.setdefault(ns, {})[field] = value
            origin[f"{ns}.{field}"] = key
        elif key == "boundaries":
            if value is not None:
                nested.setdefault("demos", {})["boundaries"] = {rid: value}
                origin["demos.boundaries"] = key
        elif key == "workspace":
            if value is not None:
                ws = _Fields(value, "parameters.workspace")
                ws.only("scale", "rotation_rad", "offset_xy")
                demos = nested.setdefault("demos", {})
                if "scale" in ws.obj:
                    demos["workspace_scale"] = ws.obj["scale"]
                    origin["demos.workspace_scale"] = "workspace.scale"
                if "rotation_rad" in ws.obj:
                    rot = ws.obj["rotation_rad"]
                    ok = isinstance(rot, int | float) and not isinstance(rot, bool)
                    demos["workspace_rotation_deg"] = math.degrees(rot) if ok else rot
                    origin["demos.workspace_rotation_deg"] = "workspace.rotation_rad"
                if "offset_xy" in ws.obj:
                    demos["workspace_offset_xy"] = ws.obj["offset_xy"]
                    origin["demos.workspace_offset_xy"] = "workspace.offset_xy"
        elif key not in V1_SPECIAL:
            _fail(MANIFEST, "unknown schema-1 parameter", f"parameters.{key}")
    try:
        params = validate_params(nested)
    except ConfigError as exc:
        field = exc.field or ""
        old = next((o for n, o in origin.items() if field == n or field.startswith(n + ".")), None)
        reason = str(exc).removeprefix(f"{exc.field}: ") if exc.field else str(exc)
        _fail(
            MANIFEST,
            f"{reason} (schema 1; today {field})",
            f"parameters.{old}" if old else "parameters",
        )
    return {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "name": top.get("name", _text()),
        "created": top.get("created", _timestamp),
        "modified": top.get("modified", _timestamp),
        "studio_version": top.get("studio_version", _text(64)),
        "notes": {},
        "params": params.model_dump(mode="json"),
        "sources": [
            {
                "id": rid,
                "name": rec_name,
                "kind": "recording",
                "size": rec.get("size", lambda v: None),
                "sha256": rec.get("sha256", lambda v: None),
                "member": rec.get("member", _text(300, empty=False)),
            }
        ],
        "results": {"learned": None, "run": None},
    }
