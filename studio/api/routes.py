"""The endpoints (``docs/api.md``): thin translations between HTTP and :class:`~studio.hub.Hub`.

Nothing here computes: reads come from the session's published snapshot (never waiting for its
worker), changes and computations are requests to the worker awaited without blocking the event
loop, and work that may take a while outside the worker (opening a stored session, building a
file, checking an upload) runs in the thread pool.
"""

from __future__ import annotations

import asyncio
import json
import re
from collections.abc import Callable
from concurrent.futures import Future
from typing import Annotated, Any

from fastapi import APIRouter, File, Path, Query, Request, Response, UploadFile
from fastapi.responses import JSONResponse, StreamingResponse
from starlette.concurrency import run_in_threadpool

from studio import __version__
from studio.api.models import (
    PATCH_SCHEMA,
    ArmDemosView,
    ArmDemoView,
    ArmFramesView,
    ArmLearnedView,
    CorrectRequest,
    CreateSession,
    DemosUpdate,
    DemosView,
    ErrorResponse,
    Example,
    Health,
    JobView,
    KinestheticRequest,
    LearnedView,
    ModelSelectionView,
    RecordingAdded,
    RecordingView,
    SessionSummary,
    SessionView,
    StreamRequest,
    VideoView,
)
from studio.api.sse import Streams, event_stream
from studio.errors import ConfigError
from studio.hub import Hub
from studio.pipeline.params import Params

_DESCRIPTIONS = {
    400: "The body is malformed (not the multipart or JSON it should be).",
    401: "A token is configured and the request does not carry it.",
    403: "The request comes from another site's page (its Origin is not allowed).",
    404: "Unknown session, recording or job id (or no such endpoint).",
    409: "The operation conflicts with the session's state (e.g. nothing to learn from).",
    413: "The body (upload) is over the limit, or an upload decompresses past its limit.",
    415: "The upload's format is unknown or cannot be detected.",
    421: "On loopback, the Host header does not name loopback (a DNS-rebinding guard).",
    422: "Invalid values, or a file that does not parse (the reader's one-line message).",
}


def _accepted(job: Any) -> JSONResponse:
    """202 Accepted: the job's view, and where to follow it."""
    return JSONResponse(job.view(), status_code=202, headers={"Location": f"/api/jobs/{job.id}"})


def _errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    return {
        c: {"model": ErrorResponse, "description": _DESCRIPTIONS[c]}
        for c in sorted({401, 403, 421, 422, *codes})
    }


SessionId = Annotated[str, Path(description="a session id (GET /api/sessions)")]
RecordingId = Annotated[str, Path(description="a recording id (GET .../recordings)")]
_ZIP = {"application/zip": {"schema": {"type": "string", "format": "binary"}}}
_JPEG = {"image/jpeg": {"schema": {"type": "string", "format": "binary"}}}
_FILE_NAME = re.compile(r"[^A-Za-z0-9_.-]+")


def _zip_download(data: bytes, session_name: str, suffix: str) -> Response:
    """A zip download named after the session (only safe characters in the file name)."""
    stem = _FILE_NAME.sub("_", session_name).strip("._-")[:80] or "session"
    return Response(
        data,
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="{stem}{suffix}"'},
    )


async def _wait(future: Future[Any]) -> Any:
    return await asyncio.wrap_future(future)


async def _queued(submit: Callable[..., Future[Any]], *args: Any) -> Any:
    """The result of a hub request whose at-once checks may take a while (an upload's)."""
    return await _wait(await run_in_threadpool(submit, *args))


def make_router(hub: Hub, streams: Streams, *, keepalive_s: float = 15.0) -> APIRouter:
    """Every endpoint of the API over ``hub``."""
    r = APIRouter(prefix="/api")

    async def opened(sid: str) -> None:
        if not isinstance(sid, str) or not hub.is_open(sid):
            await run_in_threadpool(hub.open, sid)

    async def part(sid: str, key: str) -> Any:
        """A part of the session's published snapshot (never waits for its worker)."""
        await opened(sid)
        return hub.part(sid, key)

    # -- service --------------------------------------------------------------------------------

    @r.get("/health", response_model=Health, tags=["service"], summary="Liveness (no auth)")
    async def health(request: Request) -> dict[str, Any]:
        return {"status": "ok", "version": __version__, "auth": bool(request.app.state.token)}

    @r.get("/examples", response_model=list[Example], responses=_errors(), tags=["service"])
    async def examples() -> list[dict[str, str]]:
        """The shipped example sessions (``POST /api/sessions {"example": NAME}``)."""
        from studio.examples import EXAMPLES

        return [{"name": k, "description": v} for k, v in EXAMPLES.items()]

    # -- sessions -------------------------------------------------------------------------------

    @r.get("/sessions", response_model=list[SessionSummary], responses=_errors(), tags=["sessions"])
    async def list_sessions() -> list[dict[str, Any]]:
        return await run_in_threadpool(hub.list_sessions)

    @r.post(
        "/sessions",
        status_code=201,
        response_model=None,
        responses={201: {"model": SessionView}, **_errors(400, 413, 422)},
        tags=["sessions"],
    )
    async def create_session(body: CreateSession | None = None) -> Response:
        """A new session: empty, or from an example (``{"example": "c_shape"}``)."""
        body = body or CreateSession()
        view = await run_in_threadpool(
            lambda: hub.create_session(example=body.example, name=body.name)
        )
        return _created(view)

    @r.post(
        "/sessions/import",
        status_code=201,
        response_model=None,
        responses={201: {"model": SessionView}, **_errors(400, 413, 415, 422)},
        tags=["sessions"],
    )
    async def import_session(
        file: Annotated[UploadFile, File(description="a session file (.zip)")],
    ) -> Response:
        """A new session from a session file (``GET .../file`` of this or another server)."""
        data = await file.read()
        view = await run_in_threadpool(hub.import_session, data, file.filename or "upload.zip")
        return _created(view)

    def _created(view: dict[str, Any]) -> Response:
        sid = view["id"]
        body = hub.session_json(sid)
        return Response(
            body,
            status_code=201,
            media_type="application/json",
            headers={"Location": f"/api/sessions/{sid}"},
        )

    @r.get(
        "/sessions/{session_id}",
        response_model=None,
        responses={200: {"model": SessionView}, **_errors(404, 409)},
        tags=["sessions"],
    )
    async def get_session(session_id: SessionId) -> Response:
        """Parameters, recordings, demonstrations, the latest results and job."""
        await opened(session_id)
        return Response(hub.session_json(session_id), media_type="application/json")

    @r.delete(
        "/sessions/{session_id}", status_code=204, responses=_errors(404, 409), tags=["sessions"]
    )
    async def delete_session(session_id: SessionId) -> Response:
        """Delete the session (its jobs end cancelled, its file is removed).

        A stored session whose file is damaged (it answers 409 elsewhere) is removed too.
        """
        await run_in_threadpool(hub.delete_session, session_id)
        return Response(status_code=204)

    @r.get(
        "/sessions/{session_id}/events",
        response_class=StreamingResponse,
        responses={
            200: {
                "description": "text/event-stream: one JSON object per event (`data:` lines), "
                "`: keep-alive` comments in between; the first event is a snapshot",
                "content": {"text/event-stream": {"schema": {"type": "string"}}},
            },
            **_errors(404, 409),
        },
        tags=["sessions"],
    )
    async def events(session_id: SessionId) -> StreamingResponse:
        """Follow the session: every change as a Server-Sent Event (``curl -N``)."""
        await opened(session_id)
        sub = hub.subscribe(session_id)
        return StreamingResponse(
            event_stream(sub, streams, keepalive_s=keepalive_s),
            media_type="text/event-stream",
            headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
        )

    @r.get(
        "/sessions/{session_id}/file",
        response_class=Response,
        responses={200: {"content": _ZIP, "description": "the session file"}, **_errors(404, 409)},
        tags=["sessions"],
    )
    async def session_file(session_id: SessionId) -> Response:
        """The session file (a zip: ``session.json`` and ``.npy`` arrays)."""
        await opened(session_id)
        data = await run_in_threadpool(hub.session_file, session_id)
        return _zip_download(data, hub.part(session_id, "name"), ".zip")

    @r.get(
        "/sessions/{session_id}/export",
        response_class=Response,
        responses={
            200: {"content": _ZIP, "description": "a zip of CSV files"},
            **_errors(404, 409),
        },
        tags=["sessions"],
    )
    async def export(session_id: SessionId) -> Response:
        """CSV files: demonstrations, learned path with band, run, metrics (``studio export``).

        Results the session lacks, or holds for other inputs or parameters, are computed for
        the export first (the session keeps what it had); 409 with no demonstration.
        """
        await opened(session_id)
        data = await _wait(hub.export_csv(session_id))
        return _zip_download(data, hub.part(session_id, "name"), "-csv.zip")

    # -- recordings -----------------------------------------------------------------------------

    @r.post(
        "/sessions/{session_id}/recordings",
        status_code=201,
        response_model=RecordingAdded,
        responses=_errors(400, 404, 409, 413, 415, 422),
        tags=["recordings"],
    )
    async def add_recording(
        session_id: SessionId,
        file: Annotated[
            UploadFile,
            File(
                description="a recording (NTU, Kinectron, k4abt, BVH, native; .gz too) or a "
                "demonstration table (CSV x,y[,t])"
            ),
        ],
    ) -> dict[str, Any]:
        """Embed a recording; its demonstrations are found at once (or why there are none)."""
        await opened(session_id)
        data = await file.read()
        return await _queued(hub.add_recording, session_id, file.filename or "upload", data)

    @r.get(
        "/sessions/{session_id}/recordings",
        response_model=list[RecordingView],
        responses=_errors(404, 409),
        tags=["recordings"],
    )
    async def list_recordings(session_id: SessionId) -> Any:
        return await part(session_id, "recordings")

    @r.delete(
        "/sessions/{session_id}/recordings/{recording_id}",
        status_code=204,
        responses=_errors(404, 409),
        tags=["recordings"],
    )
    async def delete_recording(
        session_id: SessionId, recording_id: Annotated[str, Path()]
    ) -> Response:
        """Remove a recording with its boundaries and selection."""
        await opened(session_id)
        await _wait(hub.remove_recording(session_id, recording_id))
        return Response(status_code=204)

    # -- videos ---------------------------------------------------------------------------------

    @r.post(
        "/sessions/{session_id}/recordings/{recording_id}/video",
        status_code=201,
        response_model=VideoView,
        responses=_errors(400, 404, 409, 413, 415, 422),
        tags=["recordings"],
    )
    async def add_video(
        session_id: SessionId,
        recording_id: RecordingId,
        file: Annotated[
            UploadFile,
            File(description="the recording's colour video (.avi, .mp4 or .mkv)"),
        ],
    ) -> Any:
        """Embed the recording's colour video (replacing any); frames come from ``.../frame``.

        The video starts at the recording's first time stamp and runs at its own frame rate.
        """
        await opened(session_id)
        data = await file.read()
        return await _queued(
            hub.add_video, session_id, recording_id, file.filename or "upload", data
        )

    @r.get(
        "/sessions/{session_id}/recordings/{recording_id}/video",
        response_model=VideoView,
        responses=_errors(404, 409),
        tags=["recordings"],
    )
    async def get_video(session_id: SessionId, recording_id: RecordingId) -> Any:
        """The recording's video: frames, frame rate, size, and its span on the clock."""
        await opened(session_id)
        return await run_in_threadpool(hub.video_info, session_id, recording_id)

    @r.delete(
        "/sessions/{session_id}/recordings/{recording_id}/video",
        status_code=204,
        responses=_errors(404, 409),
        tags=["recordings"],
    )
    async def delete_video(session_id: SessionId, recording_id: RecordingId) -> Response:
        """Remove the recording's video (the recording stays)."""
        await opened(session_id)
        await _queued(hub.remove_video, session_id, recording_id)
        return Response(status_code=204)

    @r.get(
        "/sessions/{session_id}/recordings/{recording_id}/video/frame",
        response_class=Response,
        responses={
            200: {"content": _JPEG, "description": "the frame with the skeleton drawn on it"},
            **_errors(404, 409),
        },
        tags=["recordings"],
    )
    async def video_frame(
        session_id: SessionId,
        recording_id: RecordingId,
        t: Annotated[
            float,
            Query(
                allow_inf_nan=False,
                description="recording time in s (the clock of the recording's time stamps)",
            ),
        ],
        width: Annotated[
            int | None, Query(ge=16, le=8192, description="scale a wider frame down to this")
        ] = None,
        body: Annotated[
            str | None, Query(max_length=64, description="draw only this body (default: all)")
        ] = None,
    ) -> Response:
        """The video frame shown at time ``t`` (JPEG), with the 2-D skeleton drawn on it.

        Joints are coloured tracked (green), inferred (amber) or missing (red); each bone takes
        the colour of its less certain end. A recording without colour-image coordinates gives
        the plain frame.
        """
        await opened(session_id)
        data = await run_in_threadpool(
            lambda: hub.video_frame(session_id, recording_id, t, body=body, max_width=width)
        )
        return Response(data, media_type="image/jpeg", headers={"Cache-Control": "no-store"})

    # -- demonstrations -------------------------------------------------------------------------

    @r.get(
        "/sessions/{session_id}/demos",
        response_model=DemosView | ArmDemosView,
        responses=_errors(404, 409),
        tags=["demos"],
    )
    async def get_demos(session_id: SessionId) -> Any:
        return await part(session_id, "demos")

    @r.put(
        "/sessions/{session_id}/demos",
        response_model=DemosView | ArmDemosView,
        responses=_errors(400, 404, 409, 413, 422),
        tags=["demos"],
    )
    async def put_demos(session_id: SessionId, body: DemosUpdate) -> Any:
        """Select demonstrations and/or replace the boundaries (see the body's description)."""
        await opened(session_id)
        future = hub.set_demos(
            session_id,
            selected=body.selected,
            excluded=body.excluded,
            boundaries=None
            if body.boundaries is None
            else {k: [tuple(s) for s in v] for k, v in body.boundaries.items()},
        )
        return await _wait(future)

    # -- parameters -----------------------------------------------------------------------------

    @r.get(
        "/sessions/{session_id}/params",
        response_model=Params,
        responses=_errors(404, 409),
        tags=["params"],
    )
    async def get_params(session_id: SessionId) -> Any:
        return await part(session_id, "params")

    @r.patch(
        "/sessions/{session_id}/params",
        response_model=Params,
        responses=_errors(400, 404, 409, 413, 422),
        tags=["params"],
        openapi_extra={
            "requestBody": {
                "required": True,
                "content": {"application/json": {"schema": PATCH_SCHEMA}},
            }
        },
    )
    async def patch_params(session_id: SessionId, request: Request) -> Any:
        """Change some parameters (validated as a whole; a refused patch changes nothing).

        A change while a track job waits or runs supersedes it (``docs/api.md``).
        """
        await opened(session_id)
        raw = await request.body()
        try:
            patch = json.loads(raw)
        except (ValueError, UnicodeDecodeError):
            raise ConfigError("the body is not valid JSON") from None
        if not isinstance(patch, dict):
            raise ConfigError(
                f"the body must be an object of parameters, got {type(patch).__name__}"
            )
        return await _wait(hub.patch_params(session_id, patch))

    # -- learning and tracking ------------------------------------------------------------------

    @r.post(
        "/sessions/{session_id}/learn",
        response_model=LearnedView | ArmLearnedView,
        responses=_errors(404, 409, 422),
        tags=["learning"],
    )
    async def learn(session_id: SessionId) -> Any:
        """Learn the skill (if the parameters changed): summary, path and band.

        An arm session: the gesture's generalised joint trajectory (``t``, ``q``, ``mean``,
        ``band`` per joint) and its PCA plane (``ArmLearnedView``).
        """
        await opened(session_id)
        return await _wait(hub.learn(session_id))

    @r.get(
        "/sessions/{session_id}/model-selection",
        response_model=ModelSelectionView,
        responses=_errors(404, 409, 422),
        tags=["learning"],
    )
    async def model_selection(session_id: SessionId) -> Any:
        """BIC/AIC and held-out log-likelihood over K, the K picked and the K used."""
        await opened(session_id)
        return await _wait(hub.model_selection(session_id))

    @r.post(
        "/sessions/{session_id}/track",
        status_code=202,
        response_model=JobView,
        responses=_errors(404, 409),
        tags=["tracking"],
    )
    async def track(session_id: SessionId) -> JSONResponse:
        """Start a tracked run (a job; supersedes the session's earlier track jobs)."""
        await opened(session_id)
        job = hub.track(session_id)
        return _accepted(job)

    @r.post(
        "/sessions/{session_id}/run",
        status_code=202,
        response_model=JobView,
        responses=_errors(404, 409),
        tags=["tracking"],
    )
    async def run(session_id: SessionId) -> JSONResponse:
        """Run the learned skill: an arm session's reproduction on the simulated Sawyer (a job
        of kind ``reproduce``), a mobile session's tracked run (as ``POST .../track``)."""
        await opened(session_id)
        job = hub.track(session_id)
        return _accepted(job)

    # -- arm sessions ---------------------------------------------------------------------------

    @r.get(
        "/sessions/{session_id}/recordings/{recording_id}/arm",
        response_model=ArmFramesView,
        responses=_errors(404, 409),
        tags=["arm"],
    )
    async def arm_frames(session_id: SessionId, recording_id: RecordingId) -> Any:
        """Every frame of an arm session's recording as Sawyer joint angles, with why each
        dropped frame is dropped (for scrubbing); 409 on a mobile session."""
        await opened(session_id)
        return await _queued(hub.arm_frames, session_id, recording_id)

    @r.post(
        "/sessions/{session_id}/arm/kinesthetic",
        status_code=201,
        response_model=ArmDemoView,
        responses=_errors(400, 404, 409, 413, 422),
        tags=["arm"],
    )
    async def add_kinesthetic(session_id: SessionId, body: KinestheticRequest) -> Any:
        """Add a kinesthetic demonstration (a joint trajectory, embedded as a joints table);
        pooled with the vision ones for learning. 422 naming the field for a bad shape, a time
        that does not increase or an angle outside Sawyer's limits; 409 on a mobile session."""
        await opened(session_id)
        return await _queued(hub.add_kinesthetic, session_id, body.t, body.q, body.gesture)

    @r.post(
        "/sessions/{session_id}/arm/correct",
        status_code=201,
        response_model=ArmDemoView,
        responses=_errors(400, 404, 409, 413, 422),
        tags=["arm"],
    )
    async def correct(session_id: SessionId, body: CorrectRequest) -> Any:
        """The kinesthetic correction: the learned trajectory moved through the keyframes
        (each with a raised-cosine window of half-width ``width_s``), kept inside Sawyer's
        limits, added as a kinesthetic demonstration of the learned gesture."""
        await opened(session_id)
        keys = [(k.t, k.q) for k in body.keyframes]
        return await _queued(hub.correct, session_id, keys, body.width_s)

    @r.post(
        "/sessions/{session_id}/stream",
        status_code=202,
        response_model=JobView,
        responses=_errors(400, 404, 409, 413, 422),
        tags=["arm"],
    )
    async def start_stream(session_id: SessionId, body: StreamRequest | None = None) -> Any:
        """Stream the joint angles over UDP (one JSON datagram per sample, ``docs/arm.md``): a
        job of kind ``stream``; ``"stream"`` events carry the datagram count. Loopback only
        unless the server was started with ``--stream-to HOST[:PORT]`` (422 field ``host``);
        409 when the session streams already, and on a mobile session."""
        await opened(session_id)
        body = body or StreamRequest()
        job = await run_in_threadpool(
            lambda: hub.start_stream(
                session_id,
                host=body.host,
                port=body.port,
                rate_hz=body.rate_hz,
                duration_s=body.duration_s,
                source=body.source,
                recording=body.recording,
            )
        )
        return _accepted(job)

    @r.delete(
        "/sessions/{session_id}/stream",
        response_model=JobView,
        responses=_errors(404, 409),
        tags=["arm"],
    )
    async def stop_stream(session_id: SessionId) -> Any:
        """Stop the session's stream; answers once it has stopped (409 when none runs)."""
        await opened(session_id)
        job = await run_in_threadpool(hub.stop_stream, session_id)
        return job.view()

    @r.get("/jobs/{job_id}", response_model=JobView, responses=_errors(404), tags=["tracking"])
    async def get_job(job_id: Annotated[str, Path()]) -> Any:
        """Status, progress, then the metrics (the keys of ``studio track --json``)."""
        return hub.job(job_id).view()

    @r.delete(
        "/jobs/{job_id}", response_model=JobView, responses=_errors(404, 409), tags=["tracking"]
    )
    async def cancel_job(job_id: Annotated[str, Path()]) -> Any:
        """Cancel a queued or running job; answers once it has stopped (409 if it had ended)."""
        job = hub.cancel_job(job_id)
        await run_in_threadpool(job.wait, 30.0)
        return job.view()

    return r


__all__ = ["make_router"]
