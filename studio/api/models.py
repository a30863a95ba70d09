"""Request and response models of the REST API (the OpenAPI schema is generated from these).

Parameters are :class:`studio.pipeline.params.Params` itself, so their ranges, choices and
descriptions reach ``/openapi.json`` from the one place they are declared.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic_core import PydanticCustomError

from studio.hub import JOB_KINDS, JOB_STATUSES, MAX_JOINT_SAMPLES, MAX_STREAM_S
from studio.pipeline.params import NAMESPACES, Params, Span

__all__ = [
    "PATCH_SCHEMA",
    "ArmDemoView",
    "ArmDemosView",
    "ArmFramesView",
    "ArmLearnedView",
    "ArmPcaView",
    "ArmRunView",
    "CorrectRequest",
    "CreateSession",
    "DemoView",
    "DemosUpdate",
    "DemosView",
    "ErrorDetail",
    "ErrorResponse",
    "Example",
    "Health",
    "JobView",
    "Keyframe",
    "KinestheticRequest",
    "LearnedView",
    "ModelSelectionView",
    "RecordingAdded",
    "RecordingVideo",
    "RecordingView",
    "RunView",
    "SessionSummary",
    "SessionView",
    "StreamRequest",
    "VideoView",
]

Id = Annotated[str, Field(max_length=64)]


class _Out(BaseModel):
    # Responses may carry keys added later (the learning report grows); requests may not.
    model_config = ConfigDict(extra="allow")


class ErrorDetail(BaseModel):
    """What went wrong: a stable ``code``, a one-line ``message`` and the ``field`` if any."""

    code: str = Field(description="not_found, conflict, too_large, unsupported_format, "
                      "unreadable_file, invalid, unusable_data, unauthorized, ...")  # fmt: skip
    message: str
    field: str | None = Field(None, description="the parameter, body field or form field")


class ErrorResponse(BaseModel):
    """Every error's body: ``{"error": {"code", "message", "field"}}``."""

    error: ErrorDetail


class Health(BaseModel):
    status: Literal["ok"] = "ok"
    version: str
    auth: bool = Field(description="whether requests need a bearer token")


class Example(BaseModel):
    name: str
    description: str


class SessionSummary(BaseModel):
    id: str
    name: str | None
    created: str | None
    modified: str | None
    recordings: int = Field(ge=0)
    open: bool = Field(description="whether its worker is running (else it is only on disk)")


class CreateSession(BaseModel):
    """A new session: empty, or a copy of a shipped example (``GET /api/examples``)."""

    model_config = ConfigDict(extra="forbid")

    example: str | None = Field(None, max_length=64, description="an example's name")
    name: str | None = Field(
        None,
        min_length=1,
        max_length=200,
        # The schema keeps the rule; the validator words the refusal for people.
        json_schema_extra={"pattern": r"^[^\x00-\x1f]*\S[^\x00-\x1f]*$"},
    )

    @field_validator("name")
    @classmethod
    def _readable_name(cls, v: str | None) -> str | None:
        if v is None:
            return v
        if any(ord(c) < 32 for c in v):
            raise PydanticCustomError("control_characters", "no control characters (CR, LF, tab)")
        if not v.strip():
            raise PydanticCustomError("blank", "not only white space")
        return v


class RecordingVideo(BaseModel):
    """The recording's colour video as the session holds it (``GET .../video`` says more)."""

    name: str
    size: int = Field(ge=0, description="bytes")
    sha256: str


class RecordingView(BaseModel):
    id: str
    name: str
    kind: Literal["recording", "trajectory", "joints"] = Field(
        description="a recording, a floor-path table, or an arm session's joint table (a "
        "kinesthetic demonstration)"
    )
    size: int = Field(ge=0, description="bytes")
    sha256: str
    video: RecordingVideo | None = Field(None, description="its colour video, if it has one")


class VideoView(BaseModel):
    """A recording's colour video: the file, its frames and where they lie on the clock.

    Frame ``k`` is shown from recording time ``start_s + k / fps`` (``start_s``: the
    recording's first time stamp); ``overlay`` says whether the recording has 2-D joints to
    draw (NTU and Kinectron store them, in pixels of a ``color_size`` image).
    """

    recording: str
    name: str
    size: int = Field(ge=0, description="bytes")
    sha256: str
    container: Literal["avi", "mp4", "mkv"]
    codec: str = Field(description="the FourCC OpenCV reports (MJPG, FMP4, H264, ...)")
    n_frames: int = Field(ge=1)
    fps: float = Field(gt=0)
    width: int = Field(ge=1, description="px")
    height: int = Field(ge=1, description="px")
    duration_s: float = Field(description="n_frames / fps")
    start_s: float = Field(description="recording time of the first frame (s)")
    end_s: float = Field(description="recording time the last frame ends (s)")
    overlay: bool = Field(description="whether the recording has colour-image joint coordinates")
    color_size: tuple[int, int] | None = Field(
        None, description="(width, height) px of the colour image the joints refer to"
    )


class DemoView(BaseModel):
    id: str = Field(description="RECORDING_ID/INDEX")
    recording: str
    index: int = Field(ge=0)
    start_s: float
    end_s: float
    length_m: float
    selected: bool
    trimmed: dict[str, Any] | None = Field(
        None,
        description="what trimming cut off the walk's ends (start_s, end_s, start_m, end_m, "
        "note, goal_heading_deg); null for a table or spans given by hand",
    )


class DemosView(BaseModel):
    """The demonstrations found in every recording, their selection, and the overrides."""

    demos: list[DemoView]
    errors: dict[str, str] = Field(description="recording id -> why it gave no demonstration")
    boundaries: dict[str, list[tuple[float, float]]]
    excluded: list[str]


class DemosUpdate(BaseModel):
    """``PUT .../demos``: the selection (``selected`` or ``excluded``) and/or the boundaries.

    ``boundaries`` replaces the whole map (recording id -> ``[[start_s, end_s], ...]``, seconds
    on the recording's clock; a recording without an entry is split automatically). Selection
    ids are checked against the demonstrations found with the new boundaries. A field left out
    is left as it is.
    """

    model_config = ConfigDict(extra="forbid")

    selected: list[Annotated[str, Field(max_length=80)]] | None = Field(
        None, max_length=1000, description="the demonstration ids to learn from; others excluded"
    )
    excluded: list[Annotated[str, Field(max_length=80)]] | None = Field(
        None, max_length=1000, description="the demonstration ids left out; others selected"
    )
    boundaries: dict[Id, Annotated[list[Span], Field(max_length=200)]] | None = None


class RecordingAdded(BaseModel):
    recording: RecordingView
    demos: DemosView | ArmDemosView


class SkillReport(_Out):
    method: str
    n_components: int = Field(description="K used (chosen when requested auto)")
    n_components_requested: int | Literal["auto"]
    stiffness: float
    damping: float
    phase_decay: float
    scaling: str
    duration_s: float
    demonstrations: list[str]


class PlanReport(_Out):
    start_xy: tuple[float, float]
    goal_xy: tuple[float, float]
    length_m: float
    band_max_m: float
    samples: int


class ComponentsView(_Out):
    """The skill's GMM components on the floor along the learned path."""

    means: list[tuple[float, float]] = Field(description="(K, 2) m, workspace frame")
    covariances: list[tuple[tuple[float, float], tuple[float, float]]] = Field(
        description="(K, 2, 2) m²"
    )


class LearnedView(_Out):
    """The learned path with its band, and the parameters it was learned with."""

    params: Params
    stale: bool = Field(description="the session's parameters changed since (learning ones)")
    provisional: bool = Field(
        False,
        description='a preview while skill.n_components "auto" chooses K again: the skill '
        "at the K chosen last, for these parameters; the final view follows",
    )
    skill: SkillReport
    plan: PlanReport
    workspace: dict[str, Any]
    t: list[float] = Field(description="(M,) s along the DMP rollout")
    path: list[tuple[float, float]] = Field(description="(M, 2) m, workspace frame")
    band_m: list[float] = Field(description="(M,) 1-sigma half-width of the GMR band, m")
    components: ComponentsView | None = Field(
        None, description="the GMM components as ellipses on the floor; null when stale"
    )


class RunView(_Out):
    params: Params
    stale: bool
    summary: dict[str, Any] = Field(description="the keys of `studio track --json`")
    samples: int


# -- arm sessions ---------------------------------------------------------------------------------

#: A finite number (JSON has no NaN; Python's reader takes ``NaN`` and ``Infinity``: refused).
Finite = Annotated[float, Field(allow_inf_nan=False)]
#: Seven joint angles, right_j0..right_j6 [rad].
Joints = Annotated[list[Finite], Field(min_length=7, max_length=7)]
#: Seven joint angles or null (a frame that cannot be mapped).
JointsOrNull = Annotated[list[float | None], Field(min_length=7, max_length=7)]


class ArmDemoView(_Out):
    """One demonstration of an arm session: a source (``RID/0``) with its valid frames."""

    id: str = Field(description="RECORDING_ID/0 (each source is one demonstration)")
    recording: str
    origin: Literal["vision", "kinesthetic"]
    gesture: str
    selected: bool
    frames: int = Field(ge=0, description="frames considered")
    valid: int = Field(ge=0, description="frames kept")
    valid_fraction: float = Field(ge=0.0, le=1.0)
    dropped: dict[str, int] = Field(description="frames dropped by reason (tracking, limits...)")
    t: list[float] = Field(description="(n,) s of the valid frames")
    q: list[Joints] = Field(description="(n, 7) rad, right_j0..right_j6")


class ArmDemosView(BaseModel):
    """An arm session's demonstrations (``demos`` of its snapshot)."""

    demos: list[ArmDemoView]
    errors: dict[str, str] = Field(description="recording id -> why it gave no demonstration")
    boundaries: dict[str, Any] = Field(description="always empty: a source is one demonstration")
    excluded: list[str]


class ArmPcaView(_Out):
    """The PCA plane the GMM was learnt in: demonstrations and the mean projected on it."""

    mean: list[float] = Field(description="(7,) rad, the joint angles' mean")
    components: list[list[float]] = Field(description="(P, 7) the principal directions")
    demo_ids: list[str]
    demos: list[list[list[float]]] = Field(description="per demonstration (n, P) points")
    path: list[list[float]] = Field(description="(M, P) the GMR mean in the plane")


class ArmLearnedView(_Out):
    """An arm session's learned gesture: the generalised joint trajectory with its band."""

    kind: Literal["arm"]
    params: Params
    stale: bool
    gesture: str
    gestures: list[str]
    n_components: int
    pca_variance_kept: float
    rms_joint_error_rad: list[float] = Field(description="(7,) per joint, against the demos")
    ee_error_cm: float = Field(description="mean flange distance to the demonstrations")
    duration_s: float
    demos: list[str] = Field(description="the demonstration ids learnt from")
    t: list[float] = Field(description="(M,) s")
    q: list[list[float]] = Field(description="(M, 7) rad: what the arm plays (within limits)")
    mean: list[list[float]] = Field(description="(M, 7) rad: the GMR mean as learnt")
    band: list[list[float]] = Field(description="(M, 7) rad: 2 sigma per joint")
    pca: ArmPcaView | None = Field(description="null when learnt in full 7-D")


class ArmRunView(_Out):
    """An arm session's reproduction on the simulated Sawyer, with its whole series."""

    kind: Literal["arm"]
    params: Params
    stale: bool
    summary: dict[str, Any] = Field(
        description="gesture, duration_s, samples, within_limits, max_velocity_fraction, "
        "rms_joint_error_rad, ee_error_cm"
    )
    samples: int = Field(ge=0)
    t: list[float] = Field(description="(K,) s")
    q: list[list[float]] = Field(description="(K, 7) rad")
    ee: list[list[float]] = Field(description="(K, 3) m, the flange in Sawyer's base frame")


class ArmFramesView(BaseModel):
    """Every frame of an arm session's recording as Sawyer joints (for scrubbing)."""

    recording: str
    frames: int = Field(ge=0)
    valid: int = Field(ge=0)
    t: list[float] = Field(description="(T,) s on the recording's clock")
    q: list[JointsOrNull] = Field(description="(T, 7) rad; null where the frame does not map")
    reason: list[str] = Field(description='(T,) why each frame is dropped; "" kept')


class KinestheticRequest(BaseModel):
    """``POST .../arm/kinesthetic``: a joint trajectory recorded by moving the arm."""

    model_config = ConfigDict(extra="forbid")

    t: list[Finite] = Field(
        min_length=2, max_length=MAX_JOINT_SAMPLES, description="(n,) s, strictly increasing"
    )
    q: list[Joints] = Field(
        min_length=2,
        max_length=MAX_JOINT_SAMPLES,
        description="(n, 7) rad, right_j0..right_j6, inside Sawyer's limits",
    )
    gesture: str | None = Field(
        None, min_length=1, max_length=64, description="its gesture (default: the one shown)"
    )

    @field_validator("q")
    @classmethod
    def _one_per_time(cls, v: list[list[float]], info: Any) -> list[list[float]]:
        t = info.data.get("t")
        if t is not None and len(t) != len(v):
            raise PydanticCustomError(
                "length_mismatch",
                "one row of 7 angles per time: {n} times, {m} rows",
                {"n": len(t), "m": len(v)},
            )
        return v


class Keyframe(BaseModel):
    """A pose the operator set on the paused reproduction."""

    model_config = ConfigDict(extra="forbid")

    t: Finite = Field(description="s, on the learned trajectory's clock")
    q: Joints = Field(description="(7,) rad")


class CorrectRequest(BaseModel):
    """``POST .../arm/correct``: the learned trajectory bent through the keyframes."""

    model_config = ConfigDict(extra="forbid")

    keyframes: list[Keyframe] = Field(min_length=1, max_length=1000)
    width_s: Finite = Field(
        0.8, gt=0.0, le=60.0, description="half-width of each keyframe's raised-cosine window"
    )


class StreamRequest(BaseModel):
    """``POST .../stream``: the joint angles over UDP, one JSON datagram per sample."""

    model_config = ConfigDict(extra="forbid")

    host: str = Field(
        "127.0.0.1",
        min_length=1,
        max_length=253,
        description="loopback unless the server allows more (--stream-to)",
    )
    port: int = Field(9000, ge=1, le=65535)
    rate_hz: Finite = Field(100.0, ge=1.0, le=1000.0, description="datagrams per second")
    duration_s: Finite | None = Field(
        None,
        ge=0.0,
        le=MAX_STREAM_S,
        description="how long to send (the last sample held); default the trajectory's length",
    )
    source: Literal["learned", "recording"] = Field(
        "learned", description="the learned trajectory, or a recording's valid frames"
    )
    recording: str | None = Field(
        None, max_length=64, description="the recording (source recording; default the first)"
    )


class JobView(BaseModel):
    """A job: a tracked run (``POST .../track``), an arm session's reproduction
    (``POST .../run``) or a UDP stream (``POST .../stream``; ``result`` its report)."""

    id: str
    session: str
    kind: Literal[tuple(JOB_KINDS)]  # type: ignore[valid-type]
    status: Literal[tuple(JOB_STATUSES)]  # type: ignore[valid-type]
    progress: float = Field(ge=0.0, le=1.0)
    step: int = Field(ge=0)
    total: int = Field(ge=0)
    params: Params | None = Field(description="the parameters it ran with (null while queued)")
    result: dict[str, Any] | None = Field(description="the run's metrics when done")
    error: ErrorDetail | None
    superseded_by: str | None
    created: str
    started: str | None
    finished: str | None


class SessionView(BaseModel):
    """``GET /api/sessions/{id}``: the session's published state."""

    id: str
    name: str
    kind: Literal["mobile", "arm"] = Field(
        "mobile", description="what the session teaches: walks to BIT-6NAZA, or arm gestures"
    )
    created: str
    modified: str
    studio_version: str
    seq: int = Field(ge=0, description="the last event published for the session")
    saved: bool = Field(description="whether this state is in the store")
    params: Params
    recordings: list[RecordingView]
    demos: DemosView | ArmDemosView = Field(description="ArmDemosView for an arm session")
    learned: LearnedView | ArmLearnedView | None = Field(
        description="ArmLearnedView for an arm session"
    )
    run: RunView | ArmRunView | None
    job: JobView | None = Field(description="the latest track (or reproduce) job")
    stream: JobView | None = Field(
        None, description="the latest UDP stream job of an arm session (POST .../stream)"
    )


class ModelSelectionView(BaseModel):
    """BIC/AIC on the fit to all data and the held-out log-likelihood, over K."""

    candidates: list[int]
    bic: list[float | None]
    aic: list[float | None]
    heldout: list[float | None] | None = Field(description="mean held-out log-lik. per sample")
    heldout_se: list[float | None] | None
    best: int = Field(description="K the selection rule picks")
    method: str
    chosen: int = Field(description="K the skill uses now")
    requested: int | Literal["auto"]


#: The body of ``PATCH .../params``: any part of :class:`Params` (nested), or dotted names.
PATCH_SCHEMA: dict[str, Any] = {
    "type": "object",
    "description": 'A partial change of the parameters, nested ({"skill": {"n_components": '
    '4}}) or dotted ({"skill.n_components": 4}); validated as a whole: a refused patch '
    "changes nothing.",
    "properties": {
        ns: {"$ref": f"#/components/schemas/{Params.model_fields[ns].annotation.__name__}"}  # type: ignore[union-attr]
        for ns in NAMESPACES
    },
    "patternProperties": {rf"^({'|'.join(NAMESPACES)})\.[a-z_]+$": {}},
    "additionalProperties": False,
}
