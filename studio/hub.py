"""The hub: the session store, one worker per open session, and the change events.

Every face (REST API, browser studio, scripts in-process) goes through one :class:`Hub`::

    hub = Hub("~/.local/share/lfd-studio")
    view = hub.create_session(example="c_shape")           # the session's published snapshot
    sid = view["id"]
    sub = hub.subscribe(sid)                                # first event: {"type": "snapshot"}
    hub.patch_params(sid, {"skill.n_components": 4}).result()
    learned = hub.learn(sid).result()                       # the learned path with its band
    job = hub.track(sid)                                    # a Job; progress arrives as events
    hub.wait_job(job.id)

Thread model
    Each open session has one worker thread that owns its :class:`~studio.session.Session` and
    its :class:`~studio.pipeline.Pipeline` (which is not thread-safe). Every operation that
    touches them is a request queued to that worker; the methods here return a
    :class:`concurrent.futures.Future` (or a :class:`Job`) at once, except those that only read
    the published snapshot. Errors a caller can know at once (an unknown id, a refused
    parameter patch) are raised at once; the others come out of the future.

Latest wins
    A newer request of the same kind supersedes an older one still waiting: learn and
    model-selection requests coalesce (the older waiters get the newer result, which carries
    the parameters it was computed with); a new track request supersedes a queued one and
    cancels a running one (between two control steps), which ends as ``"superseded"``.

A change while a job runs (one rule, documented in ``docs/api.md``)
    A change of the session's inputs (parameters, recordings, demonstration selection or
    boundaries) that actually changes something supersedes every track job requested before
    it, queued or running: the running run is cancelled at its next control step and ends
    ``"superseded"``, then the change applies. A job therefore always runs with one set of
    parameters, recorded in ``Job.params``; nothing restarts it on its own.

Automatic learning
    With ``auto_learn`` (the default), a change that affects learning queues a (coalesced)
    learn request, so every face sees the new learned path without asking; a failure is an
    event (``learn_failed``), not an error.

Snapshots and events
    After every change the worker updates the session's published snapshot (a JSON-ready dict,
    encoded once per part) and publishes an event ``{"type", "session", "seq", ...}`` to the
    subscribers. Reading the snapshot never waits for the worker. Subscriptions have bounded
    queues: a slow subscriber loses its oldest events and then reads one
    ``{"type": "lagged", "dropped": n}`` marker (then re-read the snapshot).

Arm sessions
    A session of kind ``"arm"`` (right-arm gestures onto a simulated Sawyer) goes through the
    same requests: :meth:`Hub.learn` learns its shown gesture (automatic learning too), its
    snapshot's ``"learned"`` and ``"demos"`` are the arm views (joint trajectory with its band
    and PCA plane; one demonstration per source, vision or kinesthetic), :meth:`Hub.track` is
    its reproduction (a job of kind ``"reproduce"``), and :meth:`Hub.arm_frames`,
    :meth:`Hub.add_kinesthetic` and :meth:`Hub.correct` serve the studio's Arm mode.
    :meth:`Hub.start_stream` sends its joints over UDP (a job of kind ``"stream"`` on a thread
    of its own, so the worker stays free; at most one per session; loopback only unless the
    hub is given ``stream_hosts``); cancelling the job stops it.

Videos
    A recording may have its colour video (``add_video``; embedded in the session file).
    Frames with the skeleton drawn on them (``video_image``, ``video_frame``) are decoded in
    the caller's thread, not by the worker (a running track job does not hold them up), from
    the published frozen copy of the session: a few decoders stay open (least recently used
    closed first), each behind its own lock.

Saving
    Every change that matters is saved to ``<store>/<id>.zip`` with
    :func:`studio.sessionfile.save_session` (atomic) by one saver thread, from a frozen copy of
    the session, at most ``save_delay_s`` after the change (bursts coalesce; a newer state
    replaces an unsaved older one, never a saved one with an older one). :meth:`Hub.close`
    and :meth:`Hub.flush` write everything pending.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import logging
import math
import os
import secrets
import threading
import time
import zipfile
import zlib
from collections import OrderedDict, deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future
from pathlib import Path
from typing import Any, Literal

import numpy as np

from studio.errors import (
    ConfigError,
    ControlError,
    DataError,
    InputFileError,
    RecordingFormatError,
    RecordingTooLargeError,
    RunCancelled,
    StudioError,
)
from studio.pipeline import Params, Plan, apply_patch, check_id, guess_kind
from studio.pipeline.core import clean_name, jsonable
from studio.pipeline.trajectory import parse_trajectory
from studio.session import (
    RUN_SERIES,
    VIDEO_EXTENSIONS,
    LearnedResult,
    Session,
    Video,
    check_demo_refs,
    now_iso,
)
from studio.sessionfile import MAX_SESSION_BYTES, SessionFileError, SessionFileTooLargeError
from studio.skeleton.readers import DEFAULT_MAX_BYTES, detect_format

log = logging.getLogger("studio.hub")

__all__ = [
    "JOB_KINDS",
    "JOB_STATUSES",
    "ConflictError",
    "Hub",
    "Job",
    "NotFoundError",
    "Subscription",
    "UnsupportedFormatError",
    "UploadTooLargeError",
    "default_store",
]

#: The streamed columns of a run that progress events carry (``samples``), each a list.
PROGRESS_SERIES: tuple[str, ...] = RUN_SERIES
#: Job statuses; the last four are final.
#: Seconds a change must rest after its preview (skill.n_components "auto",
#: :meth:`Session.preview_learn`) before the automatic choice of K starts: a newer change in
#: that time supersedes it at no cost.
PREVIEW_REST_S = 0.3

JOB_STATUSES: tuple[str, ...] = ("queued", "running", "done", "failed", "cancelled", "superseded")
JobStatus = Literal["queued", "running", "done", "failed", "cancelled", "superseded"]
_FINAL = frozenset(JOB_STATUSES[2:])
#: Job kinds: a mobile session's tracked run, an arm session's reproduction, a UDP stream.
JOB_KINDS: tuple[str, ...] = ("track", "reproduce", "stream")
JobKind = Literal["track", "reproduce", "stream"]
#: Finished jobs kept for ``GET /api/jobs/{id}`` (oldest forgotten first).
MAX_FINISHED_JOBS = 1000
#: Control steps between two progress events of a track job.
CHUNK_STEPS = 50
#: Videos kept open for frames (each a decoder and its recording), least recently used closed.
MAX_OPEN_VIDEOS = 4
#: The largest upload by default (a recording, table or session file as sent; ``--max-upload-mb``).
DEFAULT_MAX_UPLOAD_BYTES = 200 * 2**20
#: What a gzip recording or table may decompress to (the readers' own limit).
MAX_DECOMPRESSED_BYTES = DEFAULT_MAX_BYTES
#: What a session file may inflate to, all members together (also the store's own limit).
MAX_SESSION_INFLATED_BYTES = MAX_SESSION_BYTES
#: The longest UDP stream one request may ask for [s].
MAX_STREAM_S = 3600.0
#: Seconds between two ``"stream"`` progress events (at most 10 a second).
STREAM_EVENT_S = 0.1
#: The most samples a kinesthetic demonstration may have.
MAX_JOINT_SAMPLES = 100_000


def default_store() -> Path:
    """``$XDG_DATA_HOME/lfd-studio``, else ``~/.local/share/lfd-studio``."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base).expanduser() / "lfd-studio"


class NotFoundError(StudioError):
    """An unknown session, recording or job id (the API answers 404)."""

    def __init__(self, message: str, *, field: str | None = None) -> None:
        self.field = field
        super().__init__(message)


class ConflictError(StudioError):
    """An operation that conflicts with the current state (the API answers 409)."""

    def __init__(self, message: str, *, field: str | None = None) -> None:
        self.field = field
        super().__init__(message)


class UnsupportedFormatError(InputFileError):
    """An upload whose format is unknown or cannot be detected (the API answers 415)."""


class UploadTooLargeError(RecordingTooLargeError):
    """An upload (or what it decompresses to) over the limit (the API answers 413)."""


class DamagedEntryError(ConflictError):
    """A store entry that does not load (the API answers 409; DELETE still removes it)."""


def human_bytes(n: int) -> str:
    """A size for messages: ``200 MiB``, ``1 GiB``, ``64 KiB``, ``1000 bytes``."""
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.4g} {unit}"
    return f"{n} bytes"


#: (error class, code), most specific first; the API maps each code to its HTTP status.
ERROR_CODES: tuple[tuple[type[BaseException], str], ...] = (
    (NotFoundError, "not_found"),
    (ConflictError, "conflict"),
    (RecordingTooLargeError, "too_large"),
    (SessionFileTooLargeError, "too_large"),
    (UnsupportedFormatError, "unsupported_format"),
    (InputFileError, "unreadable_file"),
    (ConfigError, "invalid"),
    (DataError, "unusable_data"),
    (ControlError, "control_failed"),
    (RunCancelled, "cancelled"),
)

# -- JSON helpers --------------------------------------------------------------------------------


def dumps(value: Any) -> bytes:
    """Compact JSON bytes of JSON-ready data (NaN refused: :func:`jsonable` first)."""
    return json.dumps(value, separators=(",", ":"), allow_nan=False).encode()


def _floats(a: np.ndarray) -> list[Any]:
    """An array as lists of floats, non-finite values as None."""
    arr = np.asarray(a, dtype=np.float64)
    if np.isfinite(arr).all():
        return arr.tolist()  # type: ignore[no-any-return]  # the common case, without a walk
    return jsonable(arr)  # type: ignore[no-any-return]


def error_code(exc: BaseException) -> str:
    """The stable code of an error (the API's ``error.code``; see :data:`ERROR_CODES`)."""
    for cls, code in ERROR_CODES:
        if isinstance(exc, cls):
            return code
    return "invalid" if isinstance(exc, StudioError) else "internal"


def error_info(exc: BaseException) -> dict[str, Any]:
    """``{"code", "message", "field"}`` of an error (what a job or an event reports)."""
    return {
        "code": error_code(exc),
        "message": " ".join(str(exc).split())[:2000] or type(exc).__name__,
        "field": getattr(exc, "field", None),
    }


def _now() -> float:
    return time.time()


def _iso(t: float | None) -> str | None:
    if t is None:
        return None
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(t)) + f".{int(t % 1 * 1000):03d}Z"


# -- jobs ----------------------------------------------------------------------------------------


@dataclasses.dataclass
class Job:
    """A tracked run of one session, run by its worker.

    ``status`` goes ``queued → running → done | failed | cancelled | superseded`` (or from
    ``queued`` straight to ``cancelled`` / ``superseded``); ``progress`` 0..1; ``params`` the
    parameters it ran with (set when it starts; None while queued); ``result`` the run's summary
    (the keys of ``studio track --json`` plus scenario and compensator) when done; ``error``
    ``{"code", "message", "field"}`` when it failed or was stopped.
    """

    id: str
    session: str
    #: ``track`` (a mobile session's run), ``reproduce`` (an arm session's), ``stream`` (UDP).
    kind: JobKind = "track"
    status: JobStatus = "queued"
    progress: float = 0.0
    step: int = 0
    total: int = 0
    params: Params | None = None
    result: dict[str, Any] | None = None
    error: dict[str, Any] | None = None
    superseded_by: str | None = None
    created: float = dataclasses.field(default_factory=_now)
    started: float | None = None
    finished: float | None = None
    _cancel: threading.Event = dataclasses.field(default_factory=threading.Event, repr=False)
    _reason: str = dataclasses.field(default="cancelled", repr=False)
    _done: threading.Event = dataclasses.field(default_factory=threading.Event, repr=False)

    @property
    def final(self) -> bool:
        return self.status in _FINAL

    def view(self) -> dict[str, Any]:
        """The job as JSON-ready data (``JobView`` of the API)."""
        return {
            "id": self.id,
            "session": self.session,
            "kind": self.kind,
            "status": self.status,
            "progress": self.progress,
            "step": self.step,
            "total": self.total,
            "params": None if self.params is None else self.params.model_dump(mode="json"),
            "result": self.result,
            "error": self.error,
            "superseded_by": self.superseded_by,
            "created": _iso(self.created),
            "started": _iso(self.started),
            "finished": _iso(self.finished),
        }

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the job is final; False on timeout."""
        return self._done.wait(timeout)


# -- subscriptions -------------------------------------------------------------------------------


class Subscription:
    """A bounded queue of one session's events (or every session's, ``session_id=None``).

    Thread-safe; read it from any thread with :meth:`get` (or iterate) and from asyncio with
    :meth:`aget` (or ``async for``). When full, the oldest event is dropped and the next read
    returns ``{"type": "lagged", "session", "dropped": n}`` first. After :meth:`close` (or the
    session's deletion, or the hub's close) reads return what is left, then None.
    """

    def __init__(self, hub: Hub, session_id: str | None, maxsize: int) -> None:
        self.hub = hub
        self.session_id = session_id
        self.maxsize = max(1, int(maxsize))
        self.closed_reason: str | None = None
        self._items: deque[dict[str, Any]] = deque()
        self._dropped = 0
        self._cv = threading.Condition()
        self._aloop: asyncio.AbstractEventLoop | None = None
        self._aevent: asyncio.Event | None = None

    @property
    def closed(self) -> bool:
        return self.closed_reason is not None

    def _put(self, event: dict[str, Any]) -> None:
        with self._cv:
            if self.closed_reason is not None:
                return
            if len(self._items) >= self.maxsize:
                self._items.popleft()
                self._dropped += 1
            self._items.append(event)
            self._cv.notify_all()
            self._wake()

    def _wake(self) -> None:
        # Called with _cv held: an asyncio reader waits on an asyncio.Event of its own loop.
        if self._aloop is not None and self._aevent is not None:
            with contextlib.suppress(RuntimeError):  # the loop has closed
                self._aloop.call_soon_threadsafe(self._aevent.set)

    def _pop(self) -> dict[str, Any] | None:
        if self._dropped:
            n, self._dropped = self._dropped, 0
            return {"type": "lagged", "session": self.session_id, "seq": None, "dropped": n}
        return self._items.popleft() if self._items else None

    def get(self, timeout: float | None = None) -> dict[str, Any] | None:
        """The next event; None after ``timeout`` seconds or once closed and drained."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cv:
            while True:
                item = self._pop()
                if item is not None or self.closed_reason is not None:
                    return item
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return None
                self._cv.wait(left)

    def get_nowait(self) -> dict[str, Any] | None:
        with self._cv:
            return self._pop()

    async def aget(self, timeout: float | None = None) -> dict[str, Any] | None:
        """:meth:`get` for asyncio: never blocks the loop."""
        loop = asyncio.get_running_loop()
        deadline = None if timeout is None else loop.time() + timeout
        while True:
            with self._cv:
                item = self._pop()
                if item is not None or self.closed_reason is not None:
                    return item
                if self._aloop is not loop or self._aevent is None:
                    self._aloop, self._aevent = loop, asyncio.Event()
                event = self._aevent
                event.clear()
            left = None if deadline is None else deadline - loop.time()
            if left is not None and left <= 0:
                return None
            try:
                await asyncio.wait_for(event.wait(), left)
            except TimeoutError:
                return None

    def close(self, reason: str = "closed") -> None:
        """Stop receiving; readers get what is queued, then None."""
        self.hub._unsubscribe(self)
        with self._cv:
            if self.closed_reason is None:
                self.closed_reason = reason
            self._cv.notify_all()
            self._wake()

    def __iter__(self) -> Iterator[dict[str, Any]]:
        while (item := self.get()) is not None:
            yield item

    def __aiter__(self) -> Subscription:
        return self

    async def __anext__(self) -> dict[str, Any]:
        item = await self.aget()
        if item is None:
            raise StopAsyncIteration
        return item

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- the published snapshot ----------------------------------------------------------------------

#: Keys of a session's snapshot, in the order of its JSON.
SNAPSHOT_KEYS: tuple[str, ...] = (
    "id", "name", "kind", "created", "modified", "studio_version", "seq", "saved", "params",
    "recordings", "demos", "learned", "run", "job", "stream",
)  # fmt: skip


class _Snapshot:
    """A session's published state: JSON-ready parts, each encoded once when it changes."""

    def __init__(self) -> None:
        self.values: dict[str, Any] = {}
        self.encoded: dict[str, bytes] = {}

    def set(self, key: str, value: Any) -> None:
        self.values[key] = value
        self.encoded[key] = dumps(value)

    def to_json(self) -> bytes:
        parts = (b'"' + k.encode() + b'":' + self.encoded[k] for k in SNAPSHOT_KEYS)
        return b"{" + b",".join(parts) + b"}"

    def to_dict(self) -> dict[str, Any]:
        return {k: self.values[k] for k in SNAPSHOT_KEYS}


# -- requests and the worker ---------------------------------------------------------------------


@dataclasses.dataclass
class _Request:
    kind: str  # "edit", "read", "learn", "selection", "track", "close"
    fn: Callable[[], Any] | None
    future: Future[Any]
    job: Job | None = None
    changes_inputs: bool = False
    #: Set when a newer change supersedes this request while it runs (learning asks it).
    cancel: threading.Event = dataclasses.field(default_factory=threading.Event)


class _Worker:
    """The one thread that owns a session and its pipeline (module docstring)."""

    def __init__(self, hub: Hub, sid: str, session: Session) -> None:
        self.hub = hub
        self.sid = sid
        self.session = session
        self.queue: deque[_Request] = deque()
        self.cv = threading.Condition()
        self.current: _Request | None = None
        self.closing = False
        # Published state, guarded by ``lock`` (with the subscriber list and seq).
        self.lock = threading.Lock()
        self.seq = 0
        self.snapshot = _Snapshot()
        self.subscribers: list[Subscription] = []
        self.last_job: Job | None = None
        #: The session's UDP stream (an arm session's; at most one at a time) and its thread.
        self.stream_job: Job | None = None
        self.stream_thread: threading.Thread | None = None
        self.frozen: Session = _freeze(session)
        self.saved = True
        self._demos_key: Any = None
        self._components: tuple[Plan | None, dict[str, Any] | None] = (None, None)
        self._pca: tuple[Any, Any, dict[str, Any] | None] = (None, None, None)
        self._refresh_all()
        self.thread = threading.Thread(target=self._loop, name=f"studio-session-{sid}", daemon=True)
        self.thread.start()

    # -- queueing (any thread) ------------------------------------------------------------------

    def submit(self, req: _Request) -> Future[Any]:
        superseded: list[_Request] = []
        with self.cv:
            if self.closing:
                raise NotFoundError(f"session {self.sid!r} is closed", field="session_id")
            if req.kind in ("learn", "selection"):
                for old in [r for r in self.queue if r.kind == req.kind]:
                    self.queue.remove(old)
                    _chain(req.future, old.future)
            if req.kind == "track" or req.changes_inputs:
                # A newer track request, or a change of inputs, supersedes every track job
                # requested before it (queued: at once; running: at its next control step).
                for old in [r for r in self.queue if r.kind == "track"]:
                    self.queue.remove(old)
                    superseded.append(old)
                cur = self.current
                if cur is not None and cur.kind == "track" and cur.job is not None:
                    cur.job._reason = "superseded"
                    cur.job.superseded_by = req.job.id if req.job is not None else None
                    cur.job._cancel.set()
            if req.changes_inputs and self.current is not None and self.current.kind == "learn":
                # Learning for parameters about to change is superseded too: it stops at its
                # next EM iteration and is queued again behind this change (see _loop).
                self.current.cancel.set()
            self.queue.append(req)
            self.cv.notify()
        for old in superseded:
            assert old.job is not None
            old.job.superseded_by = req.job.id if req.job is not None else None
            self._end_job(old.job, "superseded", error=_stopped_error("superseded", req))
            old.future.set_result(old.job)
        return req.future

    def cancel_job(self, job: Job) -> bool:
        """Cancel a queued or running job; False if it had already ended."""
        with self.cv:
            if job.final:
                return False
            queued = next((r for r in self.queue if r.job is job), None)
            if queued is not None:
                self.queue.remove(queued)
            else:
                job._reason = "cancelled"
                job._cancel.set()
                return True
        self._end_job(job, "cancelled", error=_stopped_error("cancelled", None))
        queued.future.set_result(job)
        return True

    def pending_edits(self) -> bool:
        with self.cv:
            return any(r.kind == "edit" for r in self.queue) or (
                self.current is not None and self.current.kind == "edit"
            )

    def close(self) -> None:
        """Stop after the current request; queued jobs end cancelled, the running one is stopped."""
        with self.cv:
            if self.closing:
                return
            self.closing = True
            dropped = list(self.queue)
            self.queue.clear()
            cur = self.current
            if cur is not None and cur.job is not None:
                cur.job._reason = "cancelled"
                cur.job._cancel.set()
            if self.stream_job is not None and not self.stream_job.final:
                self.stream_job._reason = "cancelled"
                self.stream_job._cancel.set()  # its thread ends it at the next sample
            self.queue.append(_Request("close", None, Future()))
            self.cv.notify()
        for r in dropped:
            if r.job is not None:
                self._end_job(r.job, "cancelled", error=_stopped_error("cancelled", None))
            if not r.future.done():
                r.future.set_exception(NotFoundError(f"session {self.sid!r} was closed"))

    # -- the loop (worker thread) ---------------------------------------------------------------

    def _loop(self) -> None:
        while True:
            with self.cv:
                while not self.queue:
                    self.cv.wait()
                req = self.queue.popleft()
                self.current = req
            if req.kind == "close":
                req.future.set_result(None)
                with self.cv:
                    self.current = None
                return
            try:
                if req.kind == "track":
                    assert req.job is not None
                    self._run_job(req.job)
                    result: Any = req.job
                else:
                    assert req.fn is not None
                    result = req.fn()
            except BaseException as exc:  # handed to the caller through the future
                superseded = isinstance(exc, RunCancelled) and req.kind == "learn"
                if superseded and self._requeue_learn(req):  # learn again after the change
                    continue
                if not isinstance(exc, StudioError):
                    log.exception("session %s: %s request failed", self.sid, req.kind)
                with self.cv:
                    self.current = None
                if not req.future.done():
                    req.future.set_exception(exc)
                continue
            with self.cv:
                self.current = None
            if not req.future.done():
                req.future.set_result(result)

    # -- operations (worker thread) -------------------------------------------------------------

    def changed(self, *, inputs: bool = True) -> None:
        """Re-publish what a change touched, save it, and queue automatic learning."""
        s = self.session
        if inputs:
            self._refresh_demos()
        self.frozen = _freeze(s)
        self.saved = False
        with self.lock:
            self._set_meta()
            self.snapshot.set("params", s.params.model_dump(mode="json"))
            self._set_results()
        self.hub._saver.put(self.sid, self.frozen, self.hub._path(self.sid), self._on_saved)
        if inputs and self.hub.auto_learn and s.sources and not s.learned_is_current():
            with self.cv:
                # A learn request already queued runs after this change: it will do.
                queued = any(r.kind == "learn" for r in self.queue)
            if not queued:
                self.submit(_Request("learn", self._auto_learn, Future()))

    def _auto_learn(self) -> dict[str, Any] | None:
        try:
            return self.learn()
        except RunCancelled:
            raise  # superseded: queued again behind the change (_loop)
        except StudioError:
            return None  # already published as a learn_failed event

    def _requeue_learn(self, req: _Request) -> bool:
        """Queue a superseded learn request again, or merge it into one already queued."""
        with self.cv:
            if self.closing:
                return False
            req.cancel.clear()
            queued = next((r for r in self.queue if r.kind == "learn"), None)
            if queued is not None:
                _chain(queued.future, req.future)
            else:
                self.queue.append(req)
            self.current = None
        return True

    def learn(self) -> dict[str, Any]:
        """Learn (if not current) and publish; the learned view. Both kinds of session: an arm
        session's learning is :meth:`Session.learn` too (GMM/GMR over the joint angles)."""
        s = self.session
        fresh = s.learned_is_current()
        cur = self.current
        cancel = cur.cancel.is_set if cur is not None and cur.kind == "learn" else None
        try:
            if not fresh:
                self._preview(cancel)
                s.learn(cancel=cancel)
        except RunCancelled:
            raise
        except StudioError as exc:
            with self.lock:  # a preview shown before the failure is not the session's result
                self.snapshot.set("learned", self._learned_view())
            self.publish("learn_failed", error=error_info(exc))
            raise
        view = self._learned_view()
        assert view is not None
        if not fresh:
            self.changed(inputs=False)
            self.publish("learned", learned=view)
        return view

    def _preview(self, cancel: Callable[[], bool] | None) -> None:
        """Publish :meth:`Session.preview_learn` (the skill at the K chosen last, while
        ``"auto"`` chooses again) as a ``"learned"`` event whose view says ``provisional``.

        Not saved and not kept as the session's result: the snapshot shows it until the full
        result, its failure or the next change replaces it. A failure here is left to the full
        learning to report; a newer change waiting stops the learning before the long part.
        """
        try:
            got = self.session.preview_learn()
        except StudioError:
            return
        except Exception:  # a preview is only a head start: never let it stop the learning
            log.exception("session %s: the preview failed", self.sid)
            return
        if got is None:
            return
        learned, ellipses = got
        components = None
        if ellipses is not None:
            components = {"means": _floats(ellipses[0]), "covariances": _floats(ellipses[1])}
        view = self._learned_view(learned, components=components)
        with self.lock:
            self.snapshot.set("learned", view)
        self.publish("learned", learned=view)
        # The rule's many fits start once the change has rested PREVIEW_REST_S: while the
        # operator drags a slider each step costs the one fit, and the browser keeps the CPU.
        with self.cv:
            self.cv.wait_for(
                lambda: bool(self.queue) or (cancel is not None and cancel()),
                timeout=PREVIEW_REST_S,
            )
        if cancel is not None and cancel():
            raise RunCancelled("learning superseded by a newer change after its preview")

    def model_selection(self) -> dict[str, Any]:
        if self.session.kind == "arm":
            raise ConflictError(
                f"session {self.sid} is an arm session: its K is chosen among 3..5 when "
                "learning (arm.n_components auto; the learned view's n_components)",
                field="session_id",
            )
        return self.session.pipeline.selection_report()

    def _run_job(self, job: Job) -> None:
        s = self.session
        if job._cancel.is_set():
            self._end_job(job, job._reason, error=_stopped_error(job._reason, None))
            return
        job.status, job.started, job.params = "running", _now(), s.params
        self._publish_job(job)
        if job.kind == "reproduce":
            self._run_reproduce(job)
            return
        try:
            if not s.learned_is_current():
                self.learn()
            last = 0.0
            for progress in s.track_steps(cancel=job._cancel.is_set, chunk_steps=CHUNK_STEPS):
                job.step, job.total = progress.step, progress.total
                job.progress = progress.fraction if progress.result is None else 1.0
                new = progress.new
                now = time.monotonic()
                self.publish(
                    "progress",
                    job=job.id,
                    step=progress.step,
                    total=progress.total,
                    t=float(progress.t),
                    progress=job.progress,
                    start=progress.start,
                    samples={k: _floats(new[k]) for k in PROGRESS_SERIES if k in new},
                )
                if now - last > 0.25 or progress.result is not None:
                    last = now
                    with self.lock:
                        self.snapshot.set("job", job.view())
        except Exception as exc:
            self._end_failed(job, exc)
            return
        assert s.run is not None
        job.result = jsonable(s.run.summary)
        self.changed(inputs=False)
        self.publish("run", run=self._run_view())
        self._end_job(job, "done")

    def _run_reproduce(self, job: Job) -> None:
        """An arm session's reproduction: the simulated Sawyer plays the learned trajectory
        (:meth:`Session.reproduce`, learning first if needed), published as ``"run"``.

        One step: it is stopped (cancelled, superseded) only before it starts playing.
        """
        s = self.session
        try:
            if not s.learned_is_current():
                self.learn()
            if job._cancel.is_set():
                raise RunCancelled(f"{job._reason} before the reproduction started")
            run = s.reproduce()
        except Exception as exc:
            self._end_failed(job, exc)
            return
        n = len(run.series.get("t", ()))
        job.step = job.total = n
        job.progress = 1.0
        job.result = jsonable(run.summary)
        self.changed(inputs=False)
        self.publish("run", run=self._run_view())
        self._end_job(job, "done")

    # -- arm sessions (worker thread) -----------------------------------------------------------

    def add_kinesthetic(self, t: np.ndarray, q: np.ndarray, gesture: str | None) -> dict[str, Any]:
        """Embed a kinesthetic demonstration (:meth:`Session.add_kinesthetic`), publish, and
        return its view from the new demos snapshot."""
        s = self.session
        before = s.params
        src = s.add_kinesthetic(t, q, gesture=gesture)
        self.recordings_changed(added=src.id)
        if s.params != before:  # its gesture (arm.groups)
            self.publish(
                "params",
                params=s.params.model_dump(mode="json"),
                changed=_changed_names(before, s.params),
            )
        demos = self.snapshot.values["demos"]
        view = next((d for d in demos["demos"] if d.get("recording") == src.id), None)
        if view is None:
            raise DataError(
                f"{src.name}: added, but it gives no demonstration "
                f"({demos['errors'].get(src.id, 'no reason given')})"
            )
        return view  # type: ignore[no-any-return]

    def begin_stream(self, job: Job, spec: _StreamSpec) -> None:
        """Make the stream's trajectory here (learning first if needed), then send it from a
        thread of its own: the worker stays free for edits while it plays."""
        from studio.pipeline import arm as arm_chain
        from studio.robot.udp import resample

        s = self.session
        if job._cancel.is_set():
            self._end_job(job, job._reason, error=_stopped_error(job._reason, None))
            return
        job.status, job.started, job.params = "running", _now(), s.params
        try:
            if spec.source == "learned":
                if not s.learned_is_current():
                    self.learn()
                assert s.learned is not None
                t = np.asarray(s.learned.plan.t, dtype=np.float64)
                q = np.asarray(s.learned.plan.q, dtype=np.float64)
            else:
                rid = spec.recording or (s.sources[0].id if s.sources else None)
                if rid is None or rid not in {x.id for x in s.sources}:
                    raise NotFoundError(f"no recording {rid!r} in the session", field="recording")
                f = arm_chain.arm_frames(s.pipeline, rid)
                ok = np.asarray([not r for r in f["reason"]], dtype=bool)
                t = np.asarray(f["t"], dtype=np.float64)[ok]
                q = np.asarray(f["q"], dtype=np.float64).reshape(-1, 7)[ok]
                if len(t) < 2:
                    raise DataError(f"recording {rid}: fewer than 2 valid arm frames to stream")
                t = t - t[0]
            length = float(t[-1] - t[0])
            if spec.duration_s is None and length > MAX_STREAM_S:
                raise ConfigError(
                    f"duration_s: the trajectory lasts {length:.4g} s, longer than a stream "
                    f"may ({MAX_STREAM_S:g} s); give duration_s",
                    field="duration_s",
                )
            job.total = len(resample(t, q, spec.rate_hz, spec.duration_s)[0])
        except Exception as exc:  # the job ends whatever happened
            if not isinstance(exc, StudioError):
                log.exception("session %s: stream %s could not start", self.sid, job.id)
            self._end_job(job, "failed", error=error_info(exc))
            return
        self._publish_job(job)
        self.stream_thread = threading.Thread(
            target=self._stream, args=(job, spec, t, q), name=f"studio-stream-{job.id}", daemon=True
        )
        self.stream_thread.start()

    def _stream(self, job: Job, spec: _StreamSpec, t: np.ndarray, q: np.ndarray) -> None:
        """The stream's thread: :func:`studio.robot.udp.stream` with progress events."""
        from studio.robot.sawyer import load_sawyer
        from studio.robot.udp import stream

        last = [-1.0]
        period = 1.0 / spec.rate_hz

        def on_sample(k: int) -> None:
            job.step = k + 1
            job.progress = min(1.0, (k + 1) / job.total) if job.total else 1.0
            now = time.monotonic()
            if now - last[0] >= STREAM_EVENT_S or k + 1 == job.total:
                last[0] = now
                self.publish("stream", job=job.id, sent=k + 1, seq=k, t=round(k * period, 6))
                with self.lock:
                    if self.stream_job is job:
                        self.snapshot.set("stream", job.view())

        try:
            model = load_sawyer()
            report = stream(
                t,
                q,
                address=spec.address,
                names=model.joint_names,
                lower=model.lower,
                upper=model.upper,
                velocity=model.velocity_limits,
                rate_hz=spec.rate_hz,
                duration_s=spec.duration_s,
                stop=job._cancel,
                on_sample=on_sample,
            )
        except OSError as exc:
            host, port = spec.address
            message = f"sending to {host}:{port} failed ({exc.strerror or type(exc).__name__})"
            self._end_job(job, "failed", error={"code": "stream_failed", "message": message,
                                                "field": "host"})  # fmt: skip
            return
        except Exception as exc:
            self._end_failed(job, exc)
            return
        job.result = {
            **report.as_dict(),
            "host": spec.address[0],
            "port": spec.address[1],
            "source": spec.source,
        }
        if report.stopped:
            self._end_job(job, job._reason, error=_stopped_error(job._reason, None))
        else:
            self._end_job(job, "done")

    def _end_failed(self, job: Job, exc: Exception) -> None:
        """End ``job`` for the exception it stopped with (call it in the ``except`` block, so an
        unexpected one is logged with its traceback): cancelled or superseded (its reason), a
        StudioError (failed, with its message), anything else (failed, logged)."""
        if isinstance(exc, RunCancelled):
            self._end_job(job, job._reason, error={**error_info(exc), "code": job._reason})
            return
        if not isinstance(exc, StudioError):
            log.exception("session %s: job %s failed", self.sid, job.id)
        self._end_job(job, "failed", error=error_info(exc))

    def _end_job(self, job: Job, status: str, *, error: dict[str, Any] | None = None) -> None:
        if job.final:
            return
        job.status = status  # type: ignore[assignment]
        job.error = error
        job.finished = _now()
        self.hub._job_finished(job)
        self._publish_job(job)
        job._done.set()

    def _publish_job(self, job: Job) -> None:
        if job.kind == "stream":  # the snapshot's "stream"; "job" stays the latest run's
            view = job.view()
            with self.lock:
                if self.stream_job is job:
                    self.snapshot.set("stream", view)
            self.publish("job", job=view)
            return
        if self.last_job is None or job.created >= self.last_job.created or job is self.last_job:
            self.last_job = job
        view = job.view()
        with self.lock:
            if self.last_job is job:
                self.snapshot.set("job", view)
        self.publish("job", job=view)

    # -- what an edit publishes (worker thread) --------------------------------------------------

    def params_changed(self, before: Params) -> None:
        """The parameters changed from ``before``: re-publish, save, and say which changed."""
        self.changed()
        params = self.session.params
        self.publish(
            "params", params=params.model_dump(mode="json"), changed=_changed_names(before, params)
        )
        if self.session.kind == "arm" and (
            (before.arm.mapping, before.arm.groups, before.demos, before.recording, before.floor)
            != (params.arm.mapping, params.arm.groups, params.demos, params.recording, params.floor)
        ):
            # an arm demonstration's joints, gesture or selection changed with them
            self.publish("demos", **self.snapshot.values["demos"])

    def recordings_changed(self, **what: str) -> None:
        """A recording came or went (``added=`` / ``removed=`` its id): both lists anew."""
        self.changed()
        self.publish("recordings", recordings=self.snapshot.values["recordings"], **what)
        self.publish("demos", **self.snapshot.values["demos"])

    def video_changed(self, rid: str, view: dict[str, Any] | None) -> None:
        """Recording ``rid``'s video is now ``view`` (None: removed); no demonstration changed."""
        recordings = self._recording_views()
        with self.lock:
            self.snapshot.set("recordings", recordings)
        self.changed(inputs=False)
        self.hub._drop_videos(self.sid, rid)
        self.publish("video", recording=rid, video=view)
        self.publish("recordings", recordings=self.snapshot.values["recordings"], updated=rid)

    # -- publishing -----------------------------------------------------------------------------

    def publish(self, kind: str, **data: Any) -> None:
        with self.lock:
            self.seq += 1
            self.snapshot.set("seq", self.seq)
            event = {"type": kind, "session": self.sid, "seq": self.seq, **data}
            for sub in self.subscribers:
                sub._put(event)
            self.hub._publish_global(event)

    def subscribe(self, sub: Subscription, *, snapshot: bool) -> None:
        with self.lock:
            if snapshot:
                state = self.snapshot.to_dict()
                sub._put({"type": "snapshot", "session": self.sid, "seq": self.seq, "state": state})
            self.subscribers.append(sub)

    def _on_saved(self, ok: bool, error: BaseException | None) -> None:
        # Saver thread: the frozen copy it wrote may be older than the newest one.
        if ok:
            with self.lock:
                current = self.hub._saver.is_pending(self.sid)
                self.saved = not current
                self.snapshot.set("saved", self.saved)
            self.publish("saved", saved=self.saved)
        else:
            # Named by the session's id: an OSError's text holds the server's paths.
            why = error or OSError("save failed")
            if isinstance(why, OSError):
                message = f"saving session {self.sid} failed ({why.strerror or type(why).__name__})"
                info = {"code": "save_failed", "message": message, "field": None}
            else:
                info = error_info(why)
            self.publish("save_failed", error=info)

    # -- snapshot parts (worker thread, or construction) ----------------------------------------

    def _refresh_all(self) -> None:
        self._refresh_demos()
        with self.lock:
            self.snapshot.set("id", self.sid)
            self.snapshot.set("seq", self.seq)
            self.snapshot.set("job", None)
            self.snapshot.set("stream", None)
            self._set_meta()  # and "saved"
            self.snapshot.set("params", self.session.params.model_dump(mode="json"))
            self._set_results()

    def _set_meta(self) -> None:
        s = self.session
        self.snapshot.set("name", s.name)
        self.snapshot.set("kind", s.kind)
        self.snapshot.set("created", s.created)
        self.snapshot.set("modified", s.modified)
        self.snapshot.set("studio_version", s.studio_version)
        self.snapshot.set("saved", self.saved)

    def _set_results(self) -> None:
        self.snapshot.set("learned", self._learned_view())
        self.snapshot.set("run", self._run_view())

    def _refresh_demos(self) -> None:
        s = self.session
        p = s.params
        # What the demonstrations depend on: a skill or run change leaves them as they are.
        key = (tuple((x.id, x.sha256) for x in s.sources), p.recording, p.floor, p.demos)
        if s.kind == "arm":
            key = (*key, p.arm)
        if key == self._demos_key:
            return
        self._demos_key = key
        if s.kind == "arm":
            demos = self._arm_demos()
        else:
            cands, errors = s.pipeline.candidates_with_reasons()
            demos = {
                "demos": [jsonable(c.as_dict()) for c in cands],
                "errors": errors,
                "boundaries": jsonable(s.params.demos.boundaries),
                "excluded": list(s.params.demos.excluded),
            }
        recordings = self._recording_views()
        with self.lock:  # both at once: a reader never sees one without the other
            self.snapshot.set("recordings", recordings)
            self.snapshot.set("demos", demos)

    def _arm_demos(self) -> dict[str, Any]:
        """An arm session's demonstrations view: one per source (``arm_demos_view``), with the
        valid frames' ``t`` and ``q``; ``errors`` recording id → why it gave none (as for a
        mobile session)."""
        from studio.pipeline import arm as arm_chain

        s = self.session
        errors: dict[str, str] = {}
        demos = jsonable(arm_chain.arm_demos_view(s.pipeline, errors=errors))
        errors = {k: " ".join(str(v).split())[:2000] for k, v in errors.items()}
        return {
            "demos": demos,
            "errors": errors,
            "boundaries": {},  # an arm source is one demonstration: nothing to split
            "excluded": list(s.params.demos.excluded),
        }

    def _recording_views(self) -> list[dict[str, Any]]:
        s = self.session
        return [_recording_view(src, s.videos.get(src.id)) for src in s.sources]

    def _learned_view(
        self,
        preview: LearnedResult | None = None,
        *,
        components: dict[str, Any] | None = None,
    ) -> dict[str, Any] | None:
        """The session's learned result as JSON, or ``preview`` (:meth:`_preview`: then
        ``provisional`` is true and ``components`` are the preview's)."""
        s = self.session
        learned = preview or s.learned
        if learned is None:
            return None
        if s.kind == "arm":
            return self._arm_learned_view()
        plan = learned.plan
        # The components only for the skill that learnt this result (the pipeline has it
        # cached): a stale one would fit the new skill here, which the next learning does.
        current = preview is not None or s.learned_is_current()
        if preview is None and current:
            components = self._components_view(plan)
        return {
            "params": learned.params.model_dump(mode="json"),
            "stale": not current,
            "provisional": preview is not None,
            **jsonable(learned.report),
            "t": _floats(plan.t),
            "path": _floats(plan.path),
            "band_m": _floats(plan.band_m),
            "components": components if current else None,
        }

    def _components_view(self, plan: Plan) -> dict[str, Any] | None:
        """The GMM components as floor ellipses along ``plan`` (for the learned view), cached
        per plan: the snapshot asks for it at every change."""
        if self._components[0] is plan:
            return self._components[1]
        try:
            means, covs = self.session.pipeline.component_ellipses(plan)
            view: dict[str, Any] | None = {"means": _floats(means), "covariances": _floats(covs)}
        except StudioError:
            view = None
        self._components = (plan, view)
        return view

    def _arm_learned_view(self) -> dict[str, Any]:
        """The learned view of an arm session: the report, the played trajectory ``q`` (M, 7),
        the GMR ``mean`` (M, 7) and its ``band`` (M, 7) = 2σ per joint [rad], and the PCA
        plane (the demonstrations and the mean projected on it) when learnt after PCA."""
        s = self.session
        assert s.learned is not None
        plan = s.learned.plan
        report = jsonable(s.learned.report)
        return {
            "kind": "arm",
            "params": s.learned.params.model_dump(mode="json"),
            "stale": not s.learned_is_current(),
            "provisional": False,
            **report,
            "gesture": plan.gesture,
            "gestures": report.get("gestures", [plan.gesture]),
            "demos": list(plan.demo_ids),
            "t": _floats(plan.t),
            "q": _floats(plan.q),
            "mean": _floats(plan.mean),
            "band": _floats(plan.band),
            "pca": self._pca_view(plan),
        }

    def _pca_view(self, plan: Any) -> dict[str, Any] | None:
        """The PCA plane of an arm plan: ``mean`` (7,), ``components`` (P, 7), each
        demonstration learnt from as (n, P) points ``(q − mean) Cᵀ`` in ``demo_ids`` order, and
        the GMR mean's ``path`` (M, P); None without PCA. Cached per plan and demos view."""
        if plan.pca_components is None or plan.pca_mean is None:
            return None
        demos = self.snapshot.values.get("demos") or {}
        if self._pca[0] is plan and self._pca[1] is demos:
            return self._pca[2]
        mean = np.asarray(plan.pca_mean, dtype=np.float64)
        comps = np.asarray(plan.pca_components, dtype=np.float64)
        by_id = {d.get("id"): d for d in demos.get("demos", ())}
        points = []
        for did in plan.demo_ids:
            q = by_id.get(did, {}).get("q") or []
            q = np.asarray(q, dtype=np.float64).reshape(-1, mean.shape[0])
            points.append(_floats((q - mean) @ comps.T))
        view = {
            "mean": _floats(mean),
            "components": _floats(comps),
            "demo_ids": list(plan.demo_ids),
            "demos": points,
            "path": _floats((np.asarray(plan.mean) - mean) @ comps.T),
        }
        self._pca = (plan, demos, view)
        return view

    def _run_view(self) -> dict[str, Any] | None:
        s = self.session
        if s.run is None:
            return None
        if s.kind == "arm":
            return self._arm_run_view()
        return {
            "params": s.run.params.model_dump(mode="json"),
            "stale": not s.run_is_current(),
            "summary": jsonable(s.run.summary),
            "samples": len(s.run.series.get("t", ())),
        }

    def _arm_run_view(self) -> dict[str, Any]:
        """An arm session's run (the reproduction): summary and the whole series (small):
        ``t`` (K,) s, ``q`` (K, 7) rad, ``ee`` (K, 3) m the flange in Sawyer's base frame."""
        s = self.session
        assert s.run is not None
        series = s.run.series
        t = np.asarray(series.get("t", ()), dtype=np.float64)
        q = np.column_stack([series[f"q{j}"] for j in range(7)]) if len(t) else np.zeros((0, 7))
        ee = (
            np.column_stack([series[k] for k in ("ee_x", "ee_y", "ee_z")])
            if len(t)
            else np.zeros((0, 3))
        )
        return {
            "kind": "arm",
            "params": s.run.params.model_dump(mode="json"),
            "stale": not s.run_is_current(),
            "summary": jsonable(s.run.summary),
            "samples": len(t),
            "t": _floats(t),
            "q": _floats(q),
            "ee": _floats(ee),
        }


@dataclasses.dataclass(frozen=True)
class _StreamSpec:
    """What :meth:`Hub.start_stream` was asked for (checked)."""

    address: tuple[str, int]
    rate_hz: float
    duration_s: float | None
    source: str
    recording: str | None


def _chain(src: Future[Any], dst: Future[Any]) -> None:
    """Resolve ``dst`` with whatever ``src`` resolves to."""

    def copy(f: Future[Any]) -> None:
        if dst.done():
            return
        exc = f.exception()
        if exc is not None:
            dst.set_exception(exc)
        else:
            dst.set_result(f.result())

    src.add_done_callback(copy)


def _stopped_error(reason: str, by: _Request | None) -> dict[str, Any]:
    if reason == "superseded":
        what = "a newer track request" if by is not None and by.kind == "track" else "a change"
        return {"code": "superseded", "message": f"superseded by {what}", "field": None}
    return {"code": "cancelled", "message": "cancelled on request", "field": None}


def _freeze(s: Session) -> Session:
    """A shallow copy that shares the immutable parts (saving and downloads read it)."""
    return _scratch(s, _pipeline=None)


def _scratch(s: Session, **changes: Any) -> Session:
    """A copy whose results may be replaced without touching ``s``; it shares ``s``'s pipeline
    (and so its cache), so use it on the worker's thread only."""
    return dataclasses.replace(
        s, sources=list(s.sources), notes=dict(s.notes), videos=dict(s.videos), **changes
    )


def _recording_view(src: Any, video: Video | None = None) -> dict[str, Any]:
    return {
        "id": src.id,
        "name": src.name,
        "kind": src.kind,
        "size": src.size,
        "sha256": src.sha256,
        "video": None
        if video is None
        else {"name": video.name, "size": video.size, "sha256": video.sha256},
    }


def _video_view(rid: str, video: Video, info: Any, recording: Any | None) -> dict[str, Any]:
    """What ``GET .../video`` answers: the file, its frames, and its place on the clock."""
    has_color = recording is not None and any(b.color_xy is not None for b in recording.bodies)
    start = float(recording.times[0]) if recording is not None and recording.n_frames else 0.0
    return {
        "recording": rid,
        "name": video.name,
        "size": video.size,
        "sha256": video.sha256,
        "container": info.container,
        "codec": info.codec,
        "n_frames": info.n_frames,
        "fps": info.fps,
        "width": info.width,
        "height": info.height,
        "duration_s": info.duration_s,
        "start_s": start,
        "end_s": start + info.duration_s,
        "overlay": bool(has_color),
        "color_size": list(recording.color_size)
        if recording is not None and recording.color_size is not None
        else None,
    }


class _VideoEntry:
    """One open video with its recording, for frames outside the worker (``Hub.video_image``)."""

    def __init__(self, video: Video, src: Any, bvh_unit: str) -> None:
        self.video, self.src, self.bvh_unit = video, src, bvh_unit
        self.lock = threading.Lock()
        self.track: Any = None
        self.closed = False

    def open(self) -> Any:
        """The :class:`~studio.video.VideoTrack` (opened on first use; call with ``lock``)."""
        if self.track is None:
            from studio.skeleton.readers import parse_recording
            from studio.video import VideoTrack, open_video

            reader = open_video(self.video.data, self.video.name)
            try:
                recording = parse_recording(
                    self.src.data, name=self.src.path or self.src.name, bvh_unit=self.bvh_unit
                )
            except StudioError:
                recording = None  # checked when it was added: frames without a skeleton then
            self.track = VideoTrack(reader, recording)
        return self.track

    def close(self) -> None:
        with self.lock:
            self.closed = True
            if self.track is not None:
                self.track.video.close()
                self.track = None


# -- the saver -----------------------------------------------------------------------------------


class _Saver:
    """One thread that writes sessions, newest state first, at most ``delay`` after a change."""

    #: Seconds before a failed write (disk full, permissions) is tried again.
    RETRY_S = 5.0

    def __init__(self, delay: float) -> None:
        self.delay = delay
        self.cv = threading.Condition()
        self.pending: dict[str, tuple[float, Session, Path, Callable[..., None]]] = {}
        self.writing: str | None = None
        self.write_lock = threading.Lock()
        self.dropped: set[str] = set()
        self.stopped = False
        self.thread = threading.Thread(target=self._loop, name="studio-saver", daemon=True)
        self.thread.start()

    def put(
        self, sid: str, s: Session, path: Path, done: Callable[..., None], *, now: bool = False
    ) -> None:
        with self.cv:
            if sid in self.dropped:
                return  # deleted: a late change must not bring the file back
            old = self.pending.get(sid)
            due = time.monotonic() + (0.0 if now else self.delay)
            if old is not None:
                due = min(due, old[0])  # never postpone a pending save: bursts coalesce
            self.pending[sid] = (due, s, path, done)
            self.cv.notify_all()

    def is_pending(self, sid: str) -> bool:
        with self.cv:
            return sid in self.pending

    def drop(self, sid: str) -> None:
        """Forget a session's pending save and wait out one being written."""
        with self.cv:
            self.pending.pop(sid, None)
            self.dropped.add(sid)
        with self.write_lock:
            pass

    def flush(self, timeout: float | None = None) -> bool:
        deadline = None if timeout is None else time.monotonic() + timeout
        with self.cv:
            for sid, (_, s, path, done) in list(self.pending.items()):
                self.pending[sid] = (0.0, s, path, done)
            self.cv.notify_all()
            while self.pending or self.writing is not None:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self.cv.wait(left if left is not None else 0.5)
        return True

    def stop(self) -> None:
        self.flush(timeout=30.0)
        with self.cv:
            self.stopped = True
            self.cv.notify_all()
        self.thread.join(timeout=5.0)

    def _loop(self) -> None:
        while True:
            with self.cv:
                while True:
                    if self.stopped:
                        return
                    if self.pending:
                        sid, (due, _, _, _) = min(self.pending.items(), key=lambda kv: kv[1][0])
                        left = due - time.monotonic()
                        if left <= 0:
                            break
                        self.cv.wait(left)
                    else:
                        self.cv.wait()
                _, s, path, done = self.pending.pop(sid)
                self.writing = sid
                # Taken before the condition is released: drop() waits for this write.
                self.write_lock.acquire()
            ok, error = True, None
            try:
                from studio.sessionfile import save_session

                save_session(s, path)
            except Exception as exc:  # disk full, permissions: reported as an event
                log.error("saving session %s to %s failed: %s", sid, path, exc)
                ok, error = False, exc
            finally:
                self.write_lock.release()
                with self.cv:
                    self.writing = None
                    if not ok and isinstance(error, OSError) and sid not in self.pending:
                        # The previous file is intact (atomic save); try this state again
                        # later unless a newer one comes first.
                        retry = time.monotonic() + self.RETRY_S
                        if sid not in self.dropped:
                            self.pending[sid] = (retry, s, path, done)
                    self.cv.notify_all()
            try:
                done(ok, error)
            except Exception:
                log.exception("after saving session %s", sid)


# -- the hub -------------------------------------------------------------------------------------


class Hub:
    """The session store and its workers (module docstring).

    Parameters
    ----------
    store_dir
        The folder of session files (``<id>.zip``); created if missing. Default
        :func:`default_store`.
    save_delay_s
        How long after a change its state is written at most (bursts coalesce).
    auto_learn
        Re-learn after every change that affects learning (module docstring).
    max_upload_bytes
        The largest upload (recording, table or session file) :meth:`add_recording` and
        :meth:`import_session` take.
    max_decompressed_bytes
        What a gzip upload may decompress to (:data:`MAX_DECOMPRESSED_BYTES` by default).
    max_session_bytes
        What an imported session file may inflate to (:data:`MAX_SESSION_INFLATED_BYTES`).
    stream_hosts
        Destinations besides loopback an arm session's UDP stream may go to, each
        ``"HOST[:PORT]"`` (without a port: any port of that host); ``studio serve`` and
        ``studio api`` take them as ``--stream-to``. By default loopback only.
    """

    def __init__(
        self,
        store_dir: str | os.PathLike[str] | None = None,
        *,
        save_delay_s: float = 0.1,
        auto_learn: bool = True,
        max_upload_bytes: int = DEFAULT_MAX_UPLOAD_BYTES,
        max_decompressed_bytes: int = MAX_DECOMPRESSED_BYTES,
        max_session_bytes: int = MAX_SESSION_INFLATED_BYTES,
        stream_hosts: Sequence[str] = (),
    ) -> None:
        self.stream_hosts = parse_stream_hosts(stream_hosts)
        self.store_dir = Path(store_dir if store_dir is not None else default_store()).expanduser()
        try:
            self.store_dir.mkdir(parents=True, exist_ok=True, mode=0o700)
        except OSError as exc:
            raise ConfigError(
                f"{self.store_dir}: cannot use as the session store ({exc.strerror or exc})",
                field="store",
            ) from None
        if not self.store_dir.is_dir():
            raise ConfigError(f"{self.store_dir}: not a folder", field="store")
        self.store_dir = self.store_dir.resolve()
        self.auto_learn = auto_learn
        self.max_upload_bytes = int(max_upload_bytes)
        self.max_decompressed_bytes = int(max_decompressed_bytes)
        self.max_session_bytes = int(max_session_bytes)
        self._lock = threading.RLock()
        self._workers: dict[str, _Worker] = {}
        self._opening: dict[str, threading.Event] = {}
        self._deleting: set[str] = set()
        self._jobs: dict[str, Job] = {}
        self._finished: deque[str] = deque()
        self._global_subs: list[Subscription] = []
        self._global_lock = threading.Lock()
        self._saver = _Saver(save_delay_s)
        self._closed = False
        self._videos: OrderedDict[tuple[str, ...], _VideoEntry] = OrderedDict()
        self._video_lock = threading.Lock()

    # -- the store ------------------------------------------------------------------------------

    def _path(self, sid: str) -> Path:
        check_id(sid, "session id")
        path = self.store_dir / f"{sid}.zip"
        # check_id already forbids separators and "..": this is the belt to those braces.
        if path.parent != self.store_dir:
            raise NotFoundError(f"no session {sid!r}", field="session_id")
        return path

    def _stored_ids(self) -> list[str]:
        out = []
        for p in self.store_dir.glob("*.zip"):
            sid = p.name[:-4]
            try:
                check_id(sid, "session id")
            except ConfigError:
                continue
            if p.is_file():
                out.append(sid)
        return sorted(out)

    def _new_id(self) -> str:
        while True:
            sid = secrets.token_hex(6)
            if (
                sid not in self._workers
                and sid not in self._opening
                and not (self.store_dir / f"{sid}.zip").exists()
            ):
                return check_id(sid, "session id")

    def _worker(self, sid: str) -> _Worker:
        """The open session's worker, opening it from the store when needed."""
        if not isinstance(sid, str):
            raise NotFoundError("no such session", field="session_id")
        try:
            check_id(sid, "session id")
        except ConfigError:
            raise NotFoundError(f"no session {sid[:80]!r}", field="session_id") from None
        while True:
            with self._lock:
                if self._closed:
                    raise ConflictError("the hub is closed")
                w = self._workers.get(sid)
                if w is not None:
                    return w
                if sid in self._deleting:
                    raise NotFoundError(f"no session {sid!r}", field="session_id")
                opening = self._opening.get(sid)
                if opening is None:
                    opening = self._opening[sid] = threading.Event()
                    break
            opening.wait()
        try:
            path = self._path(sid)
            if not path.is_file():
                raise NotFoundError(f"no session {sid!r}", field="session_id")
            session = self._load_entry(sid, path)
            w = _Worker(self, sid, session)
            with self._lock:
                self._workers[sid] = w
            return w
        finally:
            with self._lock:
                self._opening.pop(sid, None)
            opening.set()

    def _load_entry(self, sid: str, path: Path) -> Session:
        """The stored session ``sid``; messages name it by id, never by the server's path."""
        from studio.sessionfile import session_from_bytes

        try:
            size = path.stat().st_size
            if size > MAX_SESSION_BYTES:
                raise DamagedEntryError(
                    f"session {sid!r} cannot be opened: its stored file holds "
                    f"{human_bytes(size)}, over the {human_bytes(MAX_SESSION_BYTES)} limit; "
                    "DELETE it to remove it",
                    field="session_id",
                )
            data = path.read_bytes()
        except FileNotFoundError:
            raise NotFoundError(f"no session {sid!r}", field="session_id") from None
        except OSError as exc:
            raise DamagedEntryError(
                f"session {sid!r} cannot be opened: its stored file cannot be read "
                f"({exc.strerror or type(exc).__name__}); DELETE it to remove it",
                field="session_id",
            ) from None
        try:
            return session_from_bytes(data, f"{sid}.zip", max_bytes=MAX_SESSION_BYTES)
        except StudioError as exc:
            reason = exc.reason if isinstance(exc, InputFileError) else str(exc)
            raise DamagedEntryError(
                f"session {sid!r} cannot be opened: its stored file is damaged ({reason}); "
                "DELETE it to remove it",
                field="session_id",
            ) from None

    def _add(self, session: Session) -> dict[str, Any]:
        with self._lock:
            if self._closed:
                raise ConflictError("the hub is closed")
            sid = self._new_id()
            self._opening[sid] = threading.Event()  # reserves the id while the worker starts
        try:
            w = _Worker(self, sid, session)  # computes the demos: outside the hub's lock
            with self._lock:
                self._workers[sid] = w
        finally:
            with self._lock:
                self._opening.pop(sid).set()
        w.saved = False
        self._saver.put(sid, w.frozen, self._path(sid), w._on_saved, now=True)
        w.publish("created", name=session.name)
        if self.auto_learn and session.sources and session.learned is None:
            w.submit(_Request("learn", w._auto_learn, Future()))
        return self.session(sid)

    def is_open(self, sid: str) -> bool:
        """Whether the session's worker runs (else the first use loads it from the store)."""
        with self._lock:
            return sid in self._workers

    def open(self, sid: str) -> None:
        """Load a stored session and start its worker (done on first use anyway)."""
        self._worker(sid)

    def list_sessions(self) -> list[dict[str, Any]]:
        """Every stored or open session: ``{id, name, created, modified, recordings, open}``."""
        with self._lock:
            open_ = dict(self._workers)
        out = []
        for sid in sorted(set(open_) | set(self._stored_ids())):
            w = open_.get(sid)
            if w is not None:
                with w.lock:
                    v = w.snapshot.values
                    out.append({
                        "id": sid, "name": v["name"], "created": v["created"],
                        "modified": v["modified"], "recordings": len(v["recordings"]),
                        "open": True,
                    })  # fmt: skip
            else:
                out.append({"id": sid, **_peek(self._path(sid)), "open": False})
        return out

    def create_session(
        self, *, example: str | None = None, name: str | None = None
    ) -> dict[str, Any]:
        """A new session, empty or a copy of a shipped example; its snapshot."""
        if example is not None:
            from studio.examples import example_names, load_example

            names = list(example_names())
            if example not in names:
                raise ConfigError(
                    f"example: unknown example {example!r}; expected one of {', '.join(names)}",
                    field="example",
                )
            try:
                session = load_example(example)
            except SessionFileError as exc:  # named by the example, not the server's path
                raise DamagedEntryError(
                    f"example {example!r} cannot be opened: {exc.reason}", field="example"
                ) from None
            # A new session: its own times, not the example file's fixed ones.
            session.created = session.modified = now_iso()
        else:
            session = Session()
        if name is not None:
            session.name = _check_name(name)
        return self._add(session)

    def import_session(self, data: bytes, name: str = "upload.zip") -> dict[str, Any]:
        """A new session from a session file's bytes (validated); its snapshot."""
        name = _safe_name(name)
        _check_size(name, data, self.max_upload_bytes)
        if data[:4] not in (b"PK\x03\x04", b"PK\x05\x06"):
            raise UnsupportedFormatError(name, "not a session file (a zip)")
        from studio.sessionfile import session_from_bytes

        # Inflating is bounded by the session limit (a bomb: SessionFileTooLargeError, 413).
        session = session_from_bytes(data, name, max_bytes=max(self.max_session_bytes, len(data)))
        return self._add(session)

    def delete_session(self, sid: str) -> None:
        """Stop the session's worker (its jobs end cancelled) and remove its file.

        A store entry that does not load (damaged) is removed all the same.
        """
        try:
            w = self._worker(sid)
        except DamagedEntryError:
            self._delete_damaged(sid)
            return
        with self._lock:
            if self._workers.pop(sid, None) is None:
                raise NotFoundError(f"no session {sid!r}", field="session_id")
            self._deleting.add(sid)
        try:
            w.close()
            w.thread.join(timeout=30.0)
            if w.stream_thread is not None:
                w.stream_thread.join(timeout=5.0)
            self._saver.drop(sid)
            self._drop_videos(sid)
            with contextlib.suppress(FileNotFoundError):
                self._path(sid).unlink()
        finally:
            with self._lock:
                self._deleting.discard(sid)
        w.publish("deleted")
        with w.lock:
            subs = list(w.subscribers)
        for sub in subs:
            sub.close("deleted")

    def _delete_damaged(self, sid: str) -> None:
        with self._lock:
            if sid in self._workers or sid in self._deleting or sid in self._opening:
                raise ConflictError(f"session {sid!r} is busy; try again", field="session_id")
            self._deleting.add(sid)
        try:
            self._saver.drop(sid)
            try:
                self._path(sid).unlink()
            except FileNotFoundError:
                raise NotFoundError(f"no session {sid!r}", field="session_id") from None
            except OSError as exc:
                raise ConflictError(
                    f"session {sid!r}: its stored file cannot be removed "
                    f"({exc.strerror or type(exc).__name__})",
                    field="session_id",
                ) from None
        finally:
            with self._lock:
                self._deleting.discard(sid)
        log.info("deleted the damaged store entry %s", sid)

    def session(self, sid: str) -> dict[str, Any]:
        """The session's published snapshot (``SNAPSHOT_KEYS``); never waits for the worker."""
        w = self._worker(sid)
        with w.lock:
            return w.snapshot.to_dict()

    def session_json(self, sid: str) -> bytes:
        """:meth:`session` as JSON bytes (encoded once per change)."""
        w = self._worker(sid)
        with w.lock:
            return w.snapshot.to_json()

    def part(self, sid: str, key: str) -> Any:
        """One part of the snapshot (``"params"``, ``"recordings"``, ``"demos"``, ...)."""
        w = self._worker(sid)
        with w.lock:
            return w.snapshot.values[key]

    def session_file(self, sid: str) -> bytes:
        """The session file's bytes for the current state (not waiting for the worker)."""
        from studio.sessionfile import session_to_bytes

        return bytes(session_to_bytes(self._worker(sid).frozen))

    def export_csv(self, sid: str) -> Future[bytes]:
        """The zip of CSV files of :func:`studio.report.export_zip` (what ``studio export`` writes).

        Made on the session's worker: results that are missing or not current are computed
        first, for the export only (the session, its snapshot and its file keep what they
        had). Errors from the future (no demonstration: :class:`DataError`).
        """
        w = self._worker(sid)

        def run() -> bytes:
            from studio.report import export_zip

            return export_zip(_scratch(w.session))

        return w.submit(_Request("read", run, Future()))

    # -- edits ----------------------------------------------------------------------------------

    def _edit(self, sid: str, fn: Callable[[_Worker], Any], *, changes: bool = True) -> Future[Any]:
        w = self._worker(sid)
        return w.submit(_Request("edit", lambda: fn(w), Future(), changes_inputs=changes))

    def patch_params(self, sid: str, patch: dict[str, Any]) -> Future[dict[str, Any]]:
        """Apply a partial parameter change (validated as a whole); the new parameters' JSON.

        A refused patch raises :class:`ConfigError` at once and changes nothing.
        """
        w = self._worker(sid)
        with w.lock:
            current = Params.model_validate(w.snapshot.values["params"])
            rids = [r["id"] for r in w.snapshot.values["recordings"]]
        new = apply_patch(current, patch)  # raises at once when refused
        if not w.pending_edits():  # else the worker checks, once the edits before it are done
            check_demo_refs(new, rids)

        def run(w: _Worker) -> dict[str, Any]:
            s = w.session
            before = s.params
            s.update_params(patch)
            if s.params != before:
                w.params_changed(before)
            return s.params.model_dump(mode="json")

        return self._edit(sid, run, changes=new != current)

    def set_demos(
        self,
        sid: str,
        *,
        selected: list[str] | None = None,
        excluded: list[str] | None = None,
        boundaries: dict[str, Any] | None = None,
    ) -> Future[dict[str, Any]]:
        """Set the selection (``selected`` or ``excluded`` ids) and/or replace the boundaries.

        Ids are checked against the demonstrations found with the new boundaries; an unknown
        one is a :class:`ConfigError` naming it, and then nothing changes.
        """
        if selected is not None and excluded is not None:
            raise ConfigError("give selected or excluded, not both", field="selected")

        def run(w: _Worker) -> dict[str, Any]:
            s = w.session
            before = s.params
            patch: dict[str, Any] = {}
            rids = {src.id for src in s.sources}
            if boundaries is not None and s.kind == "arm" and boundaries:
                raise ConfigError(
                    "boundaries: an arm session's source is one demonstration (RID/0); there "
                    "is nothing to split",
                    field="boundaries",
                )
            if boundaries is not None and s.kind != "arm":
                for rid in boundaries:
                    if rid not in rids:
                        raise ConfigError(
                            f"boundaries.{str(rid)[:64]}: no recording of that id in the session",
                            field=f"boundaries.{str(rid)[:64]}",
                        )
                patch["demos.boundaries"] = boundaries
            try:
                trial = apply_patch(s.params, patch) if patch else s.params
            except ConfigError as exc:  # named as the body of PUT .../demos names it
                field = (exc.field or "boundaries").replace("demos.boundaries", "boundaries")
                raise ConfigError(
                    str(exc).replace("demos.boundaries", "boundaries"), field=field
                ) from None
            if selected is not None or excluded is not None:
                if s.kind == "arm":
                    from studio.pipeline.arm import demo_id

                    ids = [demo_id(x.id) for x in s.sources]
                else:
                    ids = s.pipeline.candidate_ids(trial)
                wanted = selected if selected is not None else excluded
                name = "selected" if selected is not None else "excluded"
                for i, d in enumerate(wanted or []):
                    if d not in ids:
                        raise ConfigError(
                            f"{name}[{i}]: no demonstration {str(d)[:80]!r}; the session has "
                            f"{', '.join(ids[:20]) or 'none'}",
                            field=f"{name}[{i}]",
                        )
                out = [d for d in ids if d not in set(selected)] if selected is not None else []
                patch["demos.excluded"] = out if selected is not None else list(excluded or [])
            if patch:
                s.update_params(patch)
            if s.params != before:
                w.params_changed(before)  # an arm session's publishes "demos" itself
                if s.kind != "arm":
                    w.publish("demos", **w.snapshot.values["demos"])
            return w.snapshot.values["demos"]

        return self._edit(sid, run)

    def add_recording(self, sid: str, name: str, data: bytes) -> Future[dict[str, Any]]:
        """Embed an upload (a recording of any format, gzip too, or an x,y[,t] table; in an
        arm session a joints table ``t,right_j0,...,right_j6``: a kinesthetic demonstration).

        Raises at once: :class:`UploadTooLargeError` (over the limit, or decompressing past
        it), :class:`UnsupportedFormatError` (undetectable format). From the future: the
        reader's :class:`InputFileError` when it does not parse (nothing is added). Result:
        ``{"recording": {...}, "demos": {...}}``.
        """
        name = _safe_name(name)
        self._worker(sid)
        kind = _check_upload(name, data, self.max_upload_bytes, self.max_decompressed_bytes)

        def run(w: _Worker) -> dict[str, Any]:
            s = w.session
            # An arm session's table is a joints table (a kinesthetic demonstration): checked
            # by add_source; a floor-path table is refused there with the joints header's name.
            src = s.add_source(
                name, data, kind="joints" if s.kind == "arm" and kind != "recording" else kind
            )
            try:
                if src.kind == "recording":
                    s.pipeline.recording(src.id)
                elif src.kind == "trajectory":
                    parse_trajectory(src.data, src.name)
            except StudioError:
                s.sources.remove(src)
                s.pipeline  # noqa: B018  (re-syncs the pipeline's sources)
                raise
            w.recordings_changed(added=src.id)
            return {"recording": _recording_view(src), "demos": w.snapshot.values["demos"]}

        return self._edit(sid, run)

    def remove_recording(self, sid: str, rid: str) -> Future[dict[str, Any]]:
        """Remove a recording (with its boundaries and selection); the demos view."""
        self._known_recording(sid, rid)

        def run(w: _Worker) -> dict[str, Any]:
            s = w.session
            if rid not in {src.id for src in s.sources}:
                raise NotFoundError(f"no recording {rid!r} in the session", field="recording_id")
            s.remove_source(rid)
            self._drop_videos(sid, rid)
            w.recordings_changed(removed=rid)
            return w.snapshot.values["demos"]

        return self._edit(sid, run)

    # -- videos ---------------------------------------------------------------------------------

    def _known_recording(self, sid: str, rid: Any) -> _Worker:
        """The session's worker, after checking that ``rid`` names one of its sources."""
        w = self._worker(sid)
        try:
            check_id(rid, "recording id")
        except ConfigError:
            raise NotFoundError(f"no recording {str(rid)[:80]!r}", field="recording_id") from None
        with w.lock:
            known = {r["id"] for r in w.snapshot.values["recordings"]}
        if rid not in known and not w.pending_edits():
            raise NotFoundError(f"no recording {rid!r} in session {sid!r}", field="recording_id")
        return w

    def add_video(self, sid: str, rid: str, name: str, data: bytes) -> Future[dict[str, Any]]:
        """Embed ``data`` as the colour video of recording ``rid`` (replacing any).

        Checked at once, in the caller's thread: :class:`NotFoundError` (unknown session or
        recording), :class:`UnsupportedFormatError` (a name not ending in .avi, .mp4 or .mkv),
        :class:`UploadTooLargeError` (over the upload limit, or the session file would pass
        its own), :class:`~studio.errors.VideoError` (does not open, or its first or last
        frame does not decode). From the future: :class:`ConflictError` for a demonstration
        table. Result: the video view (:meth:`video_info`). The video changes no
        demonstration, so it neither re-learns nor stops a run.
        """
        from studio.sessionfile import MAX_MANIFEST_BYTES, MAX_SESSION_BYTES
        from studio.video import probe_video

        name = _safe_name(name)
        w = self._known_recording(sid, rid)
        if not name.lower().endswith(VIDEO_EXTENSIONS):
            raise UnsupportedFormatError(
                name, f"expected a video ending in {', '.join(VIDEO_EXTENSIONS)}"
            )
        if len(data) > self.max_upload_bytes:
            raise UploadTooLargeError(
                name, f"{len(data)} bytes; the limit is {self.max_upload_bytes} bytes"
            )
        with w.lock:
            frozen = w.frozen
        held = sum(x.size for x in frozen.sources) + sum(
            v.size for k, v in frozen.videos.items() if k != rid
        )
        room = MAX_SESSION_BYTES - MAX_MANIFEST_BYTES - held
        if len(data) > room:
            raise UploadTooLargeError(
                name,
                f"{len(data)} bytes; the session holds {held} bytes already and a session "
                f"file may hold {MAX_SESSION_BYTES}",
            )
        info = probe_video(data, name, max_bytes=self.max_upload_bytes)

        def run(w: _Worker) -> dict[str, Any]:
            s = w.session
            src = next((x for x in s.sources if x.id == rid), None)
            if src is None:
                raise NotFoundError(f"no recording {rid!r} in the session", field="recording_id")
            if src.kind != "recording":
                raise ConflictError(
                    f"{src.name} is a demonstration table; only a recording has a video",
                    field="recording_id",
                )
            video = s.set_video(rid, name, data, check=False)
            try:
                recording = s.pipeline.recording(rid)
            except StudioError:
                recording = None
            view = _video_view(rid, video, info, recording)
            w.video_changed(rid, view)
            return view

        return self._edit(sid, run, changes=False)

    def remove_video(self, sid: str, rid: str) -> Future[None]:
        """Drop the recording's video; :class:`NotFoundError` (from the future) if it has none."""
        self._known_recording(sid, rid)

        def run(w: _Worker) -> None:
            if w.session.videos.get(rid) is None:
                raise NotFoundError(f"recording {rid!r} has no video", field="recording_id")
            w.session.remove_video(rid)
            w.video_changed(rid, None)

        return self._edit(sid, run, changes=False)

    def _video_entry(self, sid: str, rid: Any) -> _VideoEntry:
        w = self._known_recording(sid, rid)
        with w.lock:
            frozen = w.frozen
        src = next((x for x in frozen.sources if x.id == rid), None)
        if src is None:
            raise NotFoundError(f"no recording {rid!r} in session {sid!r}", field="recording_id")
        video = frozen.videos.get(rid)
        if video is None:
            raise NotFoundError(f"recording {rid!r} has no video", field="recording_id")
        bvh_unit = frozen.params.recording.bvh_unit
        key = (sid, rid, video.sha256, src.sha256, bvh_unit)
        evicted = []
        with self._video_lock:
            entry = self._videos.get(key)
            if entry is None:
                entry = self._videos[key] = _VideoEntry(video, src, bvh_unit)
                while len(self._videos) > MAX_OPEN_VIDEOS:
                    evicted.append(self._videos.popitem(last=False)[1])
            else:
                self._videos.move_to_end(key)
        for old in evicted:
            old.close()
        return entry

    def _drop_videos(self, sid: str | None, rid: str | None = None) -> None:
        """Close the open videos of a session (one recording's, or every session's)."""
        with self._video_lock:
            keys = [
                k
                for k in self._videos
                if sid is None or (k[0] == sid and (rid is None or k[1] == rid))
            ]
            dropped = [self._videos.pop(k) for k in keys]
        for entry in dropped:
            entry.close()

    def _with_track(self, sid: str, rid: str, fn: Callable[[_VideoEntry, Any], Any]) -> Any:
        for _ in range(5):
            entry = self._video_entry(sid, rid)
            with entry.lock:
                if not entry.closed:  # else closed meanwhile (evicted, replaced): again
                    return fn(entry, entry.open())
        raise ConflictError(f"the video of {rid!r} keeps changing; try again")

    def video_info(self, sid: str, rid: str) -> dict[str, Any]:
        """The recording's video: file, frames (``n_frames``, ``fps``, ``width``, ``height``,
        ``duration_s``), where it lies on the recording's clock (``start_s``, ``end_s``) and
        whether the recording has 2-D joints to draw (``overlay``, ``color_size``).

        :class:`NotFoundError` when the session, the recording or its video does not exist.
        """

        def view(entry: _VideoEntry, track: Any) -> dict[str, Any]:
            return _video_view(rid, entry.video, track.video.info, track.recording)

        return self._with_track(sid, rid, view)  # type: ignore[no-any-return]

    def video_image(
        self,
        sid: str,
        rid: str,
        t_s: float,
        *,
        body: str | None = None,
        max_width: int | None = None,
    ) -> np.ndarray:
        """The video frame at recording time ``t_s`` with the skeleton drawn on it.

        ``(H, W, 3)`` uint8 RGB (a new array). Every body seen at that time is drawn, or only
        ``body``; ``max_width`` scales a wider frame down first. Thread-safe; decoded in the
        caller's thread. :class:`~studio.errors.ConfigError` (field ``t``, ``body`` or
        ``width``) for a time outside the video or a bad value; :class:`NotFoundError` as for
        :meth:`video_info`; :class:`~studio.errors.VideoError` for a frame that does not decode.
        """
        if isinstance(t_s, bool) or not isinstance(t_s, int | float) or not math.isfinite(t_s):
            raise ConfigError(f"t: expected a finite number of seconds, got {t_s!r:.40}", field="t")
        if max_width is not None and (
            isinstance(max_width, bool)
            or not isinstance(max_width, int)
            or not 16 <= max_width <= 8192
        ):
            raise ConfigError(
                f"width: expected 16 to 8192 px, got {max_width!r:.40}", field="width"
            )
        return self._with_track(  # type: ignore[no-any-return]
            sid, rid, lambda _, track: track.render(float(t_s), body=body, max_width=max_width)
        )

    def video_frame(
        self,
        sid: str,
        rid: str,
        t_s: float,
        *,
        body: str | None = None,
        max_width: int | None = None,
        quality: int = 85,
    ) -> bytes:
        """:meth:`video_image` as JPEG bytes (what ``GET .../video/frame`` answers)."""
        from studio.video import encode_jpeg

        return encode_jpeg(self.video_image(sid, rid, t_s, body=body, max_width=max_width), quality)

    def rename(self, sid: str, name: str) -> Future[dict[str, Any]]:
        name = _check_name(name)

        def run(w: _Worker) -> dict[str, Any]:
            w.session.name = name
            w.session.touch()
            w.changed(inputs=False)
            w.publish("renamed", name=name)
            return {"name": name}

        return self._edit(sid, run, changes=False)

    # -- computing ------------------------------------------------------------------------------

    def learn(self, sid: str) -> Future[dict[str, Any]]:
        """The learned path for the current parameters (coalesced; computed only if stale).

        Result: the learned view (``params``, ``stale``, ``skill``, ``plan``, ``workspace``,
        ``t``, ``path`` (M, 2), ``band_m``). Errors (no demonstration, ...) from the future.
        """
        w = self._worker(sid)
        with w.lock:
            view = w.snapshot.values["learned"]
        if (
            view is not None
            and not view["stale"]
            and not view.get("provisional")
            and not w.pending_edits()
        ):
            f: Future[dict[str, Any]] = Future()
            f.set_result(view)
            return f
        return w.submit(_Request("learn", w.learn, Future()))

    def model_selection(self, sid: str) -> Future[dict[str, Any]]:
        """BIC/AIC and held-out curves over K (``candidates``, ``bic``, ``aic``, ``heldout``...)."""
        w = self._worker(sid)
        return w.submit(_Request("selection", w.model_selection, Future()))

    def call(self, sid: str, fn: Callable[[Session], Any]) -> Future[Any]:
        """Run ``fn(session)`` on the session's worker (read-only use: the browser's scene)."""
        w = self._worker(sid)
        return w.submit(_Request("read", lambda: fn(w.session), Future()))

    def track(self, sid: str) -> Job:
        """Queue a tracked run; supersedes the session's earlier track jobs (latest wins).

        On an arm session the job (kind ``"reproduce"``) is the reproduction: the simulated
        Sawyer plays the learned joint trajectory (learning first if needed); it publishes
        ``"run"`` with the arm run view (``kind``, ``summary``, ``samples``, ``t``, ``q``, ``ee``).

        :class:`DataError` at once when the published state shows no selected demonstration
        (and no edit is waiting that could change that): there is nothing to learn from.
        """
        w = self._worker(sid)
        kind: JobKind = "reproduce" if w.session.kind == "arm" else "track"
        with w.lock:
            demos = w.snapshot.values["demos"]["demos"]
        if not any(d.get("selected") for d in demos) and not w.pending_edits():
            raise DataError(
                "no demonstration selected: nothing to learn from (add a recording, or select "
                "demonstrations with PUT .../demos)"
            )
        with self._lock:
            jid = secrets.token_hex(6)
            while jid in self._jobs:
                jid = secrets.token_hex(6)
            job = Job(id=jid, session=sid, kind=kind)
            self._jobs[jid] = job
        w.last_job = job
        view = job.view()
        with w.lock:
            w.snapshot.set("job", view)
        w.publish("job", job=view)
        try:
            w.submit(_Request("track", None, Future(), job=job))
        except StudioError:
            w._end_job(job, "cancelled", error=_stopped_error("cancelled", None))
            raise
        return job

    # -- arm sessions ---------------------------------------------------------------------------

    def arm_frames(self, sid: str, rid: str) -> Future[dict[str, Any]]:
        """Every frame of an arm session's recording as Sawyer joint angles, for scrubbing.

        Result: ``{"recording", "frames", "valid", "t": (T,) s, "q": (T, 7) rad with null
        where the frame cannot be mapped, "reason": [str]*T ("" valid)}`` (JSON lists).
        :class:`NotFoundError` for an unknown recording; :class:`ConflictError` on a mobile
        session.
        """
        w = self._known_recording(sid, rid)

        def run() -> dict[str, Any]:
            from studio.pipeline import arm as arm_chain

            s = w.session
            _arm_only(s, sid)
            if rid not in {x.id for x in s.sources}:
                raise NotFoundError(
                    f"no recording {rid!r} in session {sid!r}", field="recording_id"
                )
            f = arm_chain.arm_frames(s.pipeline, rid)
            reason = [str(r) for r in f["reason"]]
            return {
                "recording": rid,
                "frames": len(reason),
                "valid": sum(1 for r in reason if not r),
                "t": _floats(f["t"]),
                "q": _floats(np.asarray(f["q"], dtype=np.float64).reshape(-1, 7)),
                "reason": reason,
            }

        return w.submit(_Request("read", run, Future()))

    def add_kinesthetic(
        self, sid: str, t: Any, q: Any, gesture: str | None = None
    ) -> Future[dict[str, Any]]:
        """Add a kinesthetic demonstration to an arm session: a joint trajectory ``q`` (n, 7)
        rad at ``t`` (n,) s (:meth:`Session.add_kinesthetic`: embedded as a joints table, of
        ``gesture``, default the gesture shown). Result: the new demonstration's view (an entry
        of the ``demos`` snapshot). Shapes and finiteness are checked at once
        (:class:`ConfigError` field ``t`` or ``q``); the limits by the session, from the future.
        """
        self._worker(sid)  # an unknown session is 404 before anything else
        tt, qq = _joint_trajectory(t, q)
        if gesture is not None:
            gesture = _check_gesture(gesture)

        def run(w: _Worker) -> dict[str, Any]:
            s = w.session
            _arm_only(s, sid)
            return w.add_kinesthetic(tt, qq, gesture)

        return self._edit(sid, run)

    def correct(
        self, sid: str, keyframes: Sequence[tuple[float, Any]], width_s: float = 0.8
    ) -> Future[dict[str, Any]]:
        """The kinesthetic correction: the learned trajectory posed at ``keyframes``
        (``[(t_k s, q_k (7,) rad)]``, :func:`~studio.pipeline.arm.corrected_trajectory` with a
        raised-cosine window of half-width ``width_s``), added as a kinesthetic demonstration
        of the learned gesture (learning first if needed). Result: the new demonstration's view.
        """
        self._worker(sid)
        keys = _keyframes(keyframes)
        if (
            isinstance(width_s, bool)
            or not isinstance(width_s, int | float)
            or not (math.isfinite(width_s) and 0 < width_s <= 60)
        ):
            raise ConfigError(
                f"width_s: expected 0 < s <= 60, got {width_s!r:.40}", field="width_s"
            )

        def run(w: _Worker) -> dict[str, Any]:
            from studio.pipeline import arm as arm_chain

            s = w.session
            _arm_only(s, sid)
            if not s.learned_is_current():
                w.learn()
            assert s.learned is not None
            plan = s.learned.plan
            t0, t1 = float(plan.t[0]), float(plan.t[-1])
            for i, (tk, _) in enumerate(keys):
                if not t0 <= tk <= t1:
                    raise ConfigError(
                        f"keyframes[{i}].t: {tk:g} s is outside the learned trajectory "
                        f"({t0:g} to {t1:g} s)",
                        field=f"keyframes[{i}].t",
                    )
            q = arm_chain.corrected_trajectory(plan.t, plan.q, keys, width_s=float(width_s))
            return w.add_kinesthetic(np.asarray(plan.t), np.asarray(q), plan.gesture)

        return self._edit(sid, run)

    def start_stream(
        self,
        sid: str,
        *,
        host: str = "127.0.0.1",
        port: int = 9000,
        rate_hz: float = 100.0,
        duration_s: float | None = None,
        source: str = "learned",
        recording: str | None = None,
    ) -> Job:
        """Stream an arm session's joints over UDP to a robot bridge: a job of kind ``"stream"``.

        What ``studio stream`` sends (:func:`studio.robot.udp.stream`): one JSON datagram per
        sample at ``rate_hz``, the learned trajectory (``source="learned"``, learning first if
        needed) or a recording's valid frames (``"recording"``, ``recording`` naming it,
        default the first), played once and its last sample held until ``duration_s``
        (default: the trajectory's length). Publishes ``"stream"`` events ``{"job", "sent",
        "seq", "t"}`` at most 10 a second, and the job's events; the job's ``result`` is the
        stream's report. :meth:`cancel_job` (or :meth:`stop_stream`) stops it.

        Refused at once: a destination that is not loopback and not in ``stream_hosts``
        (:class:`ConfigError` field ``host``), a bad port, rate, duration or source (field
        named), a mobile session or a second stream of the session (:class:`ConflictError`).
        """
        from studio.robot.udp import MAX_RATE_HZ

        self._worker(sid)  # an unknown session is 404 before anything else
        host = self._check_stream_host(host, port)
        if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
            raise ConfigError(f"port: expected 1 to 65535, got {port!r:.40}", field="port")
        if (
            isinstance(rate_hz, bool)
            or not isinstance(rate_hz, int | float)
            or not (math.isfinite(rate_hz) and 1 <= rate_hz <= MAX_RATE_HZ)
        ):
            raise ConfigError(
                f"rate_hz: expected 1 to {MAX_RATE_HZ:g} Hz, got {rate_hz!r:.40}", field="rate_hz"
            )
        if duration_s is not None and (
            isinstance(duration_s, bool)
            or not isinstance(duration_s, int | float)
            or not (math.isfinite(duration_s) and 0 <= duration_s <= MAX_STREAM_S)
        ):
            raise ConfigError(
                f"duration_s: expected 0 to {MAX_STREAM_S:g} s, got {duration_s!r:.40}",
                field="duration_s",
            )
        if source not in ("learned", "recording"):
            raise ConfigError(
                f"source: expected learned or recording, got {source!r:.40}", field="source"
            )
        if recording is not None:
            self._known_recording(sid, recording)
        w = self._worker(sid)
        if w.session.kind != "arm":
            raise ConflictError(
                f"session {sid} is a {w.session.kind} session: the UDP stream sends an arm "
                "session's joint angles",
                field="session_id",
            )
        with self._lock:
            old = w.stream_job
            if old is not None and not old.final:
                raise ConflictError(
                    f"session {sid} is streaming already (job {old.id}); stop it first "
                    "(DELETE .../stream)",
                    field="stream",
                )
            jid = secrets.token_hex(6)
            while jid in self._jobs:
                jid = secrets.token_hex(6)
            job = Job(id=jid, session=sid, kind="stream")
            self._jobs[jid] = job
            w.stream_job = job
        w._publish_job(job)
        spec = _StreamSpec(
            address=(host, int(port)),
            rate_hz=float(rate_hz),
            duration_s=None if duration_s is None else float(duration_s),
            source=source,
            recording=recording,
        )
        try:
            w.submit(_Request("stream", lambda: w.begin_stream(job, spec), Future(), job=job))
        except StudioError:
            w._end_job(job, "cancelled", error=_stopped_error("cancelled", None))
            raise
        return job

    def stop_stream(self, sid: str, timeout: float = 5.0) -> Job:
        """Stop the session's running stream (:meth:`cancel_job` of it) and wait until it has
        stopped; :class:`ConflictError` when none runs."""
        w = self._worker(sid)
        job = w.stream_job
        if job is None or job.final:
            raise ConflictError(f"session {sid} is not streaming", field="stream")
        self.cancel_job(job.id)
        job.wait(timeout)
        return job

    def _check_stream_host(self, host: Any, port: Any) -> str:
        """The stream's destination host if allowed: loopback, or one of ``stream_hosts``."""
        if not isinstance(host, str) or not host.strip() or len(host) > 253:
            raise ConfigError("host: expected a host name or address", field="host")
        h = host.strip().strip("[]")
        if _is_loopback(h):
            return h
        for allowed, allowed_port in self.stream_hosts:
            if h.lower() == allowed.lower() and allowed_port in (None, port):
                return h
        raise ConfigError(
            f"host: {h[:80]} is not loopback; the stream goes to loopback only unless the "
            f"server was started with --stream-to {h[:80]}[:PORT]",
            field="host",
        )

    def job(self, job_id: str) -> Job:
        if not isinstance(job_id, str):
            raise NotFoundError("no such job", field="job_id")
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            raise NotFoundError(f"no job {job_id[:80]!r}", field="job_id")
        return job

    def cancel_job(self, job_id: str) -> Job:
        """Cancel a queued or running job (it ends ``cancelled``); ConflictError if it ended."""
        job = self.job(job_id)
        with self._lock:
            w = self._workers.get(job.session)
        if w is None or not w.cancel_job(job):
            raise ConflictError(f"job {job_id!r} has already ended ({job.status})", field="job_id")
        return job

    def wait_job(self, job_id: str, timeout: float | None = None) -> Job:
        job = self.job(job_id)
        job.wait(timeout)
        return job

    def _job_finished(self, job: Job) -> None:
        with self._lock:
            self._finished.append(job.id)
            while len(self._finished) > MAX_FINISHED_JOBS:
                self._jobs.pop(self._finished.popleft(), None)

    # -- events ---------------------------------------------------------------------------------

    def subscribe(
        self, session_id: str | None = None, *, maxsize: int = 1000, snapshot: bool = True
    ) -> Subscription:
        """A subscription to one session's events (first a ``snapshot`` event), or to all.

        For every session (``session_id=None``) the first event is
        ``{"type": "sessions", "sessions": [...]}`` when ``snapshot``.
        """
        if session_id is None:
            sub = Subscription(self, None, maxsize)
            if snapshot:
                sub._put({"type": "sessions", "session": None, "seq": None,
                          "sessions": self.list_sessions()})  # fmt: skip
            with self._global_lock:
                self._global_subs.append(sub)
            return sub
        w = self._worker(session_id)
        sub = Subscription(self, session_id, maxsize)
        w.subscribe(sub, snapshot=snapshot)
        return sub

    def _unsubscribe(self, sub: Subscription) -> None:
        if sub.session_id is None:
            with self._global_lock:
                if sub in self._global_subs:
                    self._global_subs.remove(sub)
            return
        with self._lock:
            w = self._workers.get(sub.session_id)
        if w is not None:
            with w.lock:
                if sub in w.subscribers:
                    w.subscribers.remove(sub)

    def _publish_global(self, event: dict[str, Any]) -> None:
        with self._global_lock:
            subs = list(self._global_subs)
        for sub in subs:
            sub._put(event)

    # -- lifetime -------------------------------------------------------------------------------

    def flush(self, timeout: float | None = None) -> bool:
        """Wait until every pending change is saved; False on timeout."""
        return self._saver.flush(timeout)

    def close(self) -> None:
        """Stop every worker (running jobs end cancelled), save what is pending, end streams."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            workers = list(self._workers.values())
        for w in workers:
            w.close()
        for w in workers:
            w.thread.join(timeout=30.0)
            if w.stream_thread is not None:  # stopped by close(): at its next sample
                w.stream_thread.join(timeout=5.0)
        self._saver.stop()
        self._drop_videos(None)
        self._close_subscriptions(workers, "shutdown")

    def close_streams(self, reason: str = "shutdown") -> None:
        """End every subscription (a server shutting down), leaving the sessions open."""
        with self._lock:
            workers = list(self._workers.values())
        self._close_subscriptions(workers, reason)

    def _close_subscriptions(self, workers: list[_Worker], reason: str) -> None:
        """Close the subscriptions to ``workers``' sessions and to every session."""
        subs: list[Subscription] = []
        for w in workers:
            with w.lock:
                subs += w.subscribers
        with self._global_lock:
            subs += self._global_subs
        for sub in subs:
            sub.close(reason)

    def __enter__(self) -> Hub:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- helpers -------------------------------------------------------------------------------------


def parse_stream_hosts(entries: Sequence[str]) -> tuple[tuple[str, int | None], ...]:
    """``["192.168.1.20:9000", "robot.local", "[fe80::1]:9000"]`` → ``((host, port | None),
    ...)``: the destinations besides loopback a stream may go to (``--stream-to``)."""
    out: list[tuple[str, int | None]] = []
    if isinstance(entries, str):
        entries = [entries]
    for entry in entries:
        text = str(entry).strip()
        if text.startswith("["):
            host, _, rest = text[1:].partition("]")
            port_text = rest[1:] if rest.startswith(":") else ("" if not rest else None)
        elif text.count(":") == 1:
            host, _, port_text = text.partition(":")
        else:
            host, port_text = text, ""
        if (
            not host
            or port_text is None
            or (port_text and (not port_text.isdigit() or not 1 <= int(port_text) <= 65535))
        ):
            raise ConfigError(
                f"--stream-to {text[:80]!r}: expected HOST or HOST:PORT (PORT 1 to 65535)",
                field="stream_to",
            )
        out.append((host, int(port_text) if port_text else None))
    return tuple(out)


def _is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    import ipaddress

    h = host.strip().strip("[]").lower()
    if h in ("localhost", "localhost.localdomain", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def _arm_only(s: Session, sid: str) -> None:
    if s.kind != "arm":
        raise ConflictError(
            f"session {sid} is a {s.kind} session: this is for arm sessions (joint angles)",
            field="session_id",
        )


def _joint_trajectory(t: Any, q: Any) -> tuple[np.ndarray, np.ndarray]:
    """``t`` (n,) s and ``q`` (n, 7) rad as float arrays, n from 2 to 100 000, finite."""
    try:
        tt = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError("t: expected a list of numbers (s)", field="t") from None
    try:
        qq = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError("q: expected a list of 7 angles per sample (rad)", field="q") from None
    if tt.ndim != 1 or not 2 <= len(tt) <= MAX_JOINT_SAMPLES:
        raise ConfigError(
            f"t: expected 2 to {MAX_JOINT_SAMPLES} times, got shape {tt.shape}", field="t"
        )
    if qq.shape != (len(tt), 7):
        raise ConfigError(
            f"q: expected {len(tt)} rows of 7 angles (one per time), got shape {qq.shape}",
            field="q",
        )
    if not np.isfinite(tt).all():
        raise ConfigError("t: every time must be finite", field="t")
    if tt[-1] - tt[0] > MAX_STREAM_S:
        raise ConfigError(
            f"t: the demonstration lasts {tt[-1] - tt[0]:.4g} s; at most {MAX_STREAM_S:g} s",
            field="t",
        )
    if not np.isfinite(qq).all():
        raise ConfigError("q: every angle must be finite", field="q")
    return tt, qq


def _keyframes(keyframes: Any) -> list[tuple[float, np.ndarray]]:
    """``[(t_k, q_k)]`` checked: 1 to 1000 keyframes, t finite, q 7 finite angles."""
    if not isinstance(keyframes, list | tuple) or not 1 <= len(keyframes) <= 1000:
        raise ConfigError("keyframes: expected 1 to 1000 (t, q) poses", field="keyframes")
    out = []
    for i, k in enumerate(keyframes):
        try:
            tk, qk = k
            tk = float(tk)
            qk = np.asarray(qk, dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError(
                f"keyframes[{i}]: expected (t, q) with q 7 angles", field=f"keyframes[{i}]"
            ) from None
        if not math.isfinite(tk):
            raise ConfigError(f"keyframes[{i}].t: not finite", field=f"keyframes[{i}].t")
        if qk.shape != (7,) or not np.isfinite(qk).all():
            raise ConfigError(
                f"keyframes[{i}].q: expected 7 finite angles (rad)", field=f"keyframes[{i}].q"
            )
        out.append((tk, qk))
    return out


def _check_gesture(gesture: Any) -> str:
    if not isinstance(gesture, str) or not gesture.strip() or len(gesture) > 64:
        raise ConfigError("gesture: expected a gesture name (1-64 characters)", field="gesture")
    return gesture.strip()


def _changed_names(a: Params, b: Params) -> list[str]:
    da, db = a.model_dump(mode="json"), b.model_dump(mode="json")
    return [f"{ns}.{k}" for ns in db for k in db[ns] if da[ns].get(k) != db[ns][k]]


def _check_name(name: Any) -> str:
    if not isinstance(name, str) or not name.strip() or len(name) > 200:
        raise ConfigError("name: expected 1-200 characters", field="name")
    if any(ord(c) < 32 for c in name):
        raise ConfigError("name: no control characters (CR, LF, tab)", field="name")
    return name.strip()


def _safe_name(name: Any) -> str:
    """A file name from outside, for messages and ids only (it never names a file here).

    :func:`~studio.pipeline.core.clean_name`: the last path part, printable, at most 200
    characters with its suffixes (``.csv.gz``) kept.
    """
    return clean_name(str(name or "upload"))


def _check_size(name: str, data: bytes, limit: int) -> None:
    if len(data) > limit:
        raise UploadTooLargeError(
            name, f"{human_bytes(len(data))}; the limit is {human_bytes(limit)}"
        )


def _check_upload(
    name: str, data: bytes, limit: int, inflated_limit: int
) -> Literal["recording", "trajectory"]:
    """The upload's kind, or the error it deserves (too large, undetectable)."""
    _check_size(name, data, limit)
    if data[:2] == b"\x1f\x8b":
        _gunzip_bounded(name, data, inflated_limit)
    kind: Literal["recording", "trajectory"] = guess_kind(name, data)
    if kind == "recording":  # else named as a table and looks like one, or parses as one
        try:
            detect_format(data, name)
        except RecordingFormatError as exc:
            if guess_kind(name) == "recording":  # no reader knows it, and it is no table
                raise UnsupportedFormatError(name, exc.reason, line=exc.line) from None
            kind = "trajectory"  # named as a table: its reader names the line that is wrong
    return kind


def _gunzip_bounded(name: str, data: bytes, limit: int) -> None:
    """Refuse a gzip upload that decompresses past ``limit`` (a bomb), reading in chunks."""
    total, rest = 0, data
    try:
        while rest:
            dec = zlib.decompressobj(wbits=31)
            buf = rest
            while buf:
                chunk = dec.decompress(buf, 1 << 20)
                total += len(chunk)
                if total > limit:
                    raise UploadTooLargeError(
                        name, f"decompresses to more than {human_bytes(limit)}, the limit"
                    )
                buf = dec.unconsumed_tail
                if dec.eof:
                    break
            if not dec.eof:
                return  # truncated: the reader says so
            rest = dec.unused_data
            if rest.strip(b"\x00") == b"" or rest[:2] != b"\x1f\x8b":
                return
    except zlib.error:
        return  # corrupt: the reader says so


def _peek(path: Path) -> dict[str, Any]:
    """Name and times of a stored session without loading it (``session.json``)."""
    out: dict[str, Any] = {"name": None, "created": None, "modified": None, "recordings": 0}
    try:
        with zipfile.ZipFile(path) as zf:
            info = zf.getinfo("session.json")
            if info.file_size > 16 * 2**20:
                return out
            meta = json.loads(zf.read(info))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return out
    if isinstance(meta, dict):
        for key in ("name", "created", "modified"):
            if isinstance(meta.get(key), str):
                out[key] = meta[key]
        for key in ("sources", "recordings"):
            if isinstance(meta.get(key), list):
                out["recordings"] = len(meta[key])
    return out
