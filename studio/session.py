"""The session: everything an operator teaches one skill with, and its one-file format.

A :class:`Session` holds its sources (recordings and demonstration tables, embedded as bytes so
the file is self-contained), every parameter (:class:`~studio.pipeline.params.Params`, which
includes the demonstration selection and boundary overrides), and the latest results (learned
path and band, tracked run and metrics) with the parameters that produced them. Its
:class:`~studio.pipeline.Pipeline` is built from those on demand and is not saved: results are
recomputed from the inputs, and the saved results are what was last shown.

A result is *current* when it was made from the session's sources as they are
(:meth:`Session.inputs_fingerprint`, kept in the result's ``inputs``) and with its parameters
(learning: all but ``run.*``; a run: all): :meth:`Session.learned_is_current` and
:meth:`Session.run_is_current` are the one rule every face (hub, API, CLI, report) asks. A result
that is no longer current is kept (it is what was last shown) but is *stale*: nothing takes it
for the current one, and it is saved with the fingerprint it was made from.

A recording may come with its colour video (:class:`Video`, in ``videos`` by recording id),
embedded as the file's bytes too; :mod:`studio.video` reads it and draws the skeleton on it.

The file format lives in :mod:`studio.sessionfile` (``save_session``, ``load_session``).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from studio import __version__
from studio.control import TrackProgress, TrackResult
from studio.pipeline import Params, Pipeline, Plan, Source, apply_patch
from studio.pipeline.arm import ArmPlan
from studio.pipeline.core import check_id
from studio.pipeline.params import ArmParams, FloorParams, PlanParams, RunParams, SkillParams

#: File name endings of the colour videos a recording may come with.
VIDEO_EXTENSIONS: tuple[str, ...] = (".avi", ".mp4", ".mkv")


def now_iso() -> str:
    """The current UTC time, ISO 8601 with seconds (``2026-12-15T09:30:00Z``)."""
    return dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")


@dataclass
class LearnedResult:
    """The latest learned path: the plan's arrays and the learning report.

    ``plan``: a mobile session's :class:`~studio.pipeline.Plan` (floor path and band), or an
    arm session's :class:`~studio.pipeline.arm.ArmPlan` (the shown gesture's joint trajectory).
    ``inputs``: :meth:`Session.inputs_fingerprint` of the sources it was learned from (``""``:
    unknown, never current).
    """

    params: Params
    plan: Plan | ArmPlan
    report: dict[str, Any]
    inputs: str = ""


@dataclass
class RunResult:
    """The latest tracked run: the metrics and the time series worth keeping.

    ``series``: name → (K,) arrays (``t``, ``x``, ``y``, ``heading``, ``ref_x``, ``ref_y``,
    ``x_err``, ``y_err``, ``heading_err``, ``lateral``, ``v_cmd``, ``delta_cmd``, ``step_s``);
    for an arm session's reproduction :data:`~studio.pipeline.arm.ARM_RUN_SERIES` (``t``,
    ``q0``..``q6`` rad, the flange's ``ee_x``, ``ee_y``, ``ee_z`` m).
    ``inputs``: as for :class:`LearnedResult`.
    """

    params: Params
    summary: dict[str, Any]
    series: dict[str, np.ndarray]
    inputs: str = ""


@dataclass(frozen=True)
class Video:
    """A recording's colour video: the file's name (no folders) and bytes, as given."""

    name: str
    data: bytes = field(repr=False)
    sha256: str

    @property
    def size(self) -> int:
        return len(self.data)

    @classmethod
    def from_bytes(cls, name: str, data: bytes) -> Video:
        return cls(name=name, data=bytes(data), sha256=hashlib.sha256(data).hexdigest())


@dataclass
class Session:
    """One skill's recordings, parameters and latest results (module docstring).

    ``videos`` maps a recording's id to its colour video (recordings only, at most one each).
    ``kind`` is what the session teaches: ``"mobile"`` (walks, the BIT-6NAZA chain of
    :mod:`studio.pipeline.walk`) or ``"arm"`` (right-arm gestures, the Sawyer chain of
    :mod:`studio.pipeline.arm`).
    """

    name: str = "untitled"
    sources: list[Source] = field(default_factory=list)
    #: ``"mobile"`` (walks → BIT-6NAZA) or ``"arm"`` (right-arm gestures → Sawyer).
    kind: str = "mobile"
    params: Params = field(default_factory=Params)
    learned: LearnedResult | None = None
    run: RunResult | None = None
    created: str = field(default_factory=now_iso)
    modified: str = field(default_factory=now_iso)
    studio_version: str = __version__
    notes: dict[str, str] = field(default_factory=dict)
    videos: dict[str, Video] = field(default_factory=dict)
    _pipeline: Pipeline | None = field(default=None, repr=False, compare=False)

    @property
    def pipeline(self) -> Pipeline:
        """The session's pipeline, kept in step with its sources and parameters."""
        if self._pipeline is None:
            self._pipeline = Pipeline(self.sources, self.params)
        pipe = self._pipeline
        if pipe.sources != tuple(self.sources):
            # Only what changed: the stages of the sources that stay keep their cache.
            wanted = {s.id: s for s in self.sources}
            for s in pipe.sources:
                if wanted.get(s.id) != s:
                    pipe.remove_source(s.id)
            have = {s.id for s in pipe.sources}
            for s in self.sources:
                if s.id not in have:
                    pipe.add_source(s)
            pipe.reorder([s.id for s in self.sources])
        pipe.params = self.params
        return pipe

    def touch(self) -> None:
        self.modified = now_iso()

    def source(self, source_id: str) -> Source:
        check_id(source_id, "recording id")
        for s in self.sources:
            if s.id == source_id:
                return s
        from studio.errors import ConfigError

        raise ConfigError(f"no recording {source_id!r} in this session", field="recording id")

    def add_source(self, name: str, data: bytes, *, kind: str | None = None) -> Source:
        """Embed a file; its id is made from its name (unique in the session).

        ``kind="joints"`` (an arm session's kinesthetic demonstration) is checked as a joint
        table first (:func:`~studio.pipeline.arm.read_joint_table`).
        """
        if kind == "joints":
            from studio.pipeline.arm import check_learnable_length, read_joint_table

            if self.kind != "arm":
                from studio.errors import ConfigError

                raise ConfigError(
                    f"{name}: a joint table (kinesthetic demonstration) belongs to an arm "
                    f"session; this one is {self.kind}",
                    field="kind",
                )
            check_learnable_length(name, read_joint_table(name, data)[0])
        src = Source.from_bytes(
            name,
            data,
            kind=kind,
            taken={s.id for s in self.sources},  # type: ignore[arg-type]
        )
        self.sources.append(src)
        self.touch()
        return src

    def remove_source(self, source_id: str) -> Source:
        src = self.source(source_id)
        self.sources.remove(src)
        self.videos.pop(src.id, None)
        # Its selection, boundaries and gesture go with it; a gesture shown that has no
        # recording left falls back to the first.
        demos, arm = self.params.demos, self.params.arm
        patch: dict[str, Any] = {
            "demos.boundaries": {k: v for k, v in demos.boundaries.items() if k != src.id},
            "demos.excluded": [d for d in demos.excluded if not d.startswith(src.id + "/")],
            "arm.groups": {k: v for k, v in arm.groups.items() if k != src.id},
        }
        new = apply_patch(self.params, patch)
        if arm.gesture is not None:
            from studio.pipeline.arm import gesture_names

            if arm.gesture not in gesture_names(new, [s.id for s in self.sources]):
                new = apply_patch(new, {"arm.gesture": None})
        self.params = new
        self.touch()
        return src

    def set_video(self, source_id: str, name: str, data: bytes, *, check: bool = True) -> Video:
        """Embed ``data`` as the colour video of recording ``source_id`` (replacing any).

        ``name`` is the video's file name (folders are dropped); it must end in .avi, .mp4 or
        .mkv. With ``check`` the video is opened and its first and last frames decoded first
        (:func:`studio.video.probe_video`: :class:`~studio.errors.VideoError` when it does not
        open or is over a limit). :class:`~studio.errors.ConfigError` for an unknown id or a
        demonstration table.
        """
        from studio.errors import ConfigError, VideoError

        src = self.source(source_id)
        if src.kind != "recording":
            raise ConfigError(
                f"{src.name} is a demonstration table; only a recording has a video",
                field="recording id",
            )
        base = str(name).replace("\\", "/").rsplit("/", 1)[-1]
        if not base.lower().endswith(VIDEO_EXTENSIONS):
            raise VideoError(base or "<video>", "expected a video ending in .avi, .mp4 or .mkv")
        if check:
            from studio.video import probe_video

            probe_video(data, base)
        video = Video.from_bytes(base, data)
        self.videos[src.id] = video
        self.touch()
        return video

    def remove_video(self, source_id: str) -> Video | None:
        """Drop the recording's video; the video, or None when it had none."""
        check_id(source_id, "recording id")
        video = self.videos.pop(source_id, None)
        if video is not None:
            self.touch()
        return video

    def update_params(self, patch: dict[str, Any]) -> Params:
        """Apply a validated partial change; nothing changes if it is refused.

        Besides the parameters' own validation, the demonstrations they name must be this
        session's, and an arm session's ``arm.gesture`` one of its gestures
        (:func:`check_demo_refs`).
        """
        new = apply_patch(self.params, patch)
        check_demo_refs(new, [s.id for s in self.sources])
        if new != self.params:
            self.params = new
            self.touch()
        return new

    # -- whether the results are current (the one rule every face uses) ------------------------

    def inputs_fingerprint(self) -> str:
        """SHA-256 (hex) over each source's ``(id, kind, sha256)``, in order.

        Each source adds the line ``f"{id}\\0{kind}\\0{sha256}\\n"`` (UTF-8). What the results
        depend on besides the parameters: adding, removing, replacing or reordering a source
        changes it; a display name or a video does not.
        """
        h = hashlib.sha256()
        for src in self.sources:
            h.update(f"{src.id}\0{src.kind}\0{src.sha256}\n".encode())
        return h.hexdigest()

    def learned_is_current(self) -> bool:
        """Whether ``learned`` was made from these sources with these learning parameters.

        Learning depends on every parameter but the run's (``run.*``); a mobile session's not on
        ``arm.*``, an arm session's not on ``floor``, ``skill`` or ``plan``
        (:func:`learn_params`).
        """
        lr = self.learned
        return (
            lr is not None
            and learn_params(lr.params, self.kind) == learn_params(self.params, self.kind)
            and lr.inputs == self.inputs_fingerprint()
        )

    def run_is_current(self) -> bool:
        """Whether ``run`` was made from these sources with exactly these parameters."""
        r = self.run
        return r is not None and r.params == self.params and r.inputs == self.inputs_fingerprint()

    # -- computing through the pipeline (every face calls these) --------------------------------

    def learn(self, *, cancel: Callable[[], bool] | None = None) -> LearnedResult:
        """Learn the skill and plan the path for the current parameters; kept as ``learned``.

        ``cancel`` is asked between EM iterations; True raises
        :class:`~studio.errors.RunCancelled` and ``learned`` stays as it was.

        An arm session learns its shown gesture (``arm.gesture``, or the first) from its
        selected demonstrations, vision and kinesthetic pooled: ``plan`` is an
        :class:`~studio.pipeline.arm.ArmPlan`, ``report``
        :func:`~studio.pipeline.arm.arm_learning_report` (``cancel`` is not asked: learning a
        gesture takes tens of milliseconds).
        """
        pipe = self.pipeline
        inputs = self.inputs_fingerprint()
        if self.kind == "arm":
            from studio.pipeline.arm import arm_learning_report, arm_plan

            plan = arm_plan(pipe)
            self.learned = LearnedResult(
                params=self.params, plan=plan, report=arm_learning_report(pipe, plan), inputs=inputs
            )
            return self.learned
        report = pipe.learning_report(cancel=cancel)
        self.learned = LearnedResult(
            params=self.params, plan=pipe.plan(), report=report, inputs=inputs
        )
        return self.learned

    def preview_learn(self) -> tuple[LearnedResult, tuple[Any, Any] | None] | None:
        """A quick look at what :meth:`learn` is about to give, or None when there is none.

        On a mobile session whose ``skill.n_components`` is ``"auto"`` (DMP+GMR or GMM/GMR over
        time), learning fits every candidate K on held-out demonstrations first: a few hundred
        milliseconds. The preview is the one fit at the K the last learned result had (the
        rule's choice then, or the operator's), for the current parameters: the result
        :meth:`learn` gives when the rule keeps that K (:meth:`Pipeline.preview`). Returned
        with the floor ellipses (means (K, 2), covariances (K, 2, 2), or None); ``learned``
        is not changed. None when the session is not such a session, has no earlier result of
        the same method, or the full result is computed already (then learning is quick).
        """
        lr = self.learned
        p = self.params.skill
        if self.kind != "mobile" or lr is None or p.n_components != "auto":
            return None
        if p.method == "dmp" or lr.params.skill.method != p.method:
            return None
        k = (lr.report.get("skill") or {}).get("n_components")
        if not isinstance(k, int) or isinstance(k, bool) or k < 1:
            return None
        pipe = self.pipeline
        if pipe.skill_is_cached():
            return None
        report, plan, ellipses = pipe.preview(k)
        learned = LearnedResult(
            params=self.params, plan=plan, report=report, inputs=self.inputs_fingerprint()
        )
        return learned, ellipses

    def track_steps(
        self, *, cancel: Callable[[], bool] | None = None, chunk_steps: int = 50
    ) -> Iterator[TrackProgress]:
        """Stream the tracked run (learning first if needed); the last item ends in ``run``.

        Cancelled (``cancel()`` true between steps): :class:`~studio.errors.RunCancelled`
        is raised and ``run`` keeps the previous result. An arm session has no tracked run:
        :class:`~studio.errors.ConfigError` (use :meth:`reproduce`).
        """
        self._not_arm("track")
        if not self.learned_is_current():
            self.learn()
        inputs = self.inputs_fingerprint()
        for progress in self.pipeline.run_steps(cancel=cancel, chunk_steps=chunk_steps):
            if progress.result is not None:
                self.run = RunResult(
                    params=self.params,
                    summary=self.pipeline.run_summary(progress.result),
                    series=run_series(progress.result),
                    inputs=inputs,
                )
            yield progress

    def track(self, *, cancel: Callable[[], bool] | None = None) -> RunResult:
        """The whole tracked run at once; see :meth:`track_steps`."""
        self._not_arm("track")
        for _ in self.track_steps(cancel=cancel, chunk_steps=1 << 30):
            pass
        assert self.run is not None
        return self.run

    def _not_arm(self, what: str) -> None:
        if self.kind == "arm":
            from studio.errors import ConfigError

            raise ConfigError(
                f"{what}: session {self.name!r} is an arm session, which has no tracked run of "
                "the mobile robot; reproduce it (Session.reproduce: the simulated Sawyer plays "
                "the learned gesture)"
            )

    # -- arm sessions -------------------------------------------------------------------------

    def _arm_only(self, what: str) -> None:
        if self.kind != "arm":
            from studio.errors import ConfigError

            raise ConfigError(
                f"{what}: session {self.name!r} is a {self.kind} session; only an arm session "
                "has it"
            )

    def reproduce(self) -> RunResult:
        """The simulated Sawyer plays the learned gesture (learning it first if the learned
        result is not current); kept as ``run``: summary and series of
        :func:`~studio.pipeline.arm.reproduce_plan`. Arm sessions only."""
        from studio.pipeline.arm import reproduce_plan

        self._arm_only("reproduce")
        if not self.learned_is_current():
            self.learn()
        assert self.learned is not None and isinstance(self.learned.plan, ArmPlan)
        summary, series = reproduce_plan(self.learned.plan)
        self.run = RunResult(
            params=self.params, summary=summary, series=series, inputs=self.inputs_fingerprint()
        )
        return self.run

    def add_kinesthetic(
        self,
        t: Any,
        q: Any,
        *,
        gesture: str | None = None,
        name: str | None = None,
    ) -> Source:
        """Embed a kinesthetic demonstration: ``t`` (n,) s, ``q`` (n, 7) rad, checked as a joint
        table is (:func:`~studio.pipeline.arm.read_joint_table`: t strictly increasing, >= 10
        rows, inside Sawyer's joint limits), as a ``"joints"`` source named ``name`` (default
        ``"<gesture>_kin_<n>.csv"``), of ``gesture`` (default: the shown gesture; a new name
        makes a new gesture), set in ``arm.groups``. Arm sessions only. Returns the source."""
        from studio.errors import ConfigError
        from studio.pipeline.arm import (
            check_joint_trajectory,
            check_learnable_length,
            joint_table_bytes,
            shown_gesture,
        )
        from studio.pipeline.core import id_from_name

        self._arm_only("add_kinesthetic")
        ids = [s.id for s in self.sources]
        g = gesture if gesture is not None else shown_gesture(self.params, ids)
        if g is None:
            raise ConfigError(
                "add_kinesthetic: the session has no gesture yet; name one", field="gesture"
            )
        # the gesture's name checked as the parameter is, before anything is embedded
        apply_patch(self.params, {"arm.gesture": g})
        if name is None:  # the first <gesture>_kin_<n> whose id is free
            n = 1
            while id_from_name(f"{g}_kin_{n}.csv") in ids:
                n += 1
            name = f"{g}_kin_{n}.csv"
        label = str(name)
        tt, qq = check_joint_trajectory(t, q, label)
        check_learnable_length(label, tt)
        src = Source.from_bytes(label, joint_table_bytes(tt, qq), kind="joints", taken=set(ids))
        new = apply_patch(self.params, {"arm.groups": {**self.params.arm.groups, src.id: g}})
        self.sources.append(src)
        self.params = new
        self.touch()
        return src

    def equals(self, other: Session) -> bool:
        """Same inputs, parameters and results, arrays bit for bit (timestamps included)."""
        from studio.sessionfile import session_manifest

        return session_manifest(self) == session_manifest(other) and _arrays_equal(self, other)


def learn_params(p: Params, kind: str = "mobile") -> Params:
    """The parameters learning depends on, the others set to their defaults: never the run's;
    a mobile session's not the arm chain's; an arm session's not the floor, skill or plan
    (those belong to the mobile chain)."""
    if kind == "arm":
        return p.model_copy(
            update={
                "run": RunParams(),
                "floor": FloorParams(),
                "skill": SkillParams(),
                "plan": PlanParams(),
            }
        )
    return p.model_copy(update={"run": RunParams(), "arm": ArmParams()})


#: A demonstration's index in its id ``RECORDING_ID/INDEX``: a non-negative integer.
_DEMO_INDEX = re.compile(r"^(0|[1-9][0-9]{0,8})$")


def check_demo_refs(params: Params, recording_ids: Iterable[str]) -> None:
    """Refuse demonstration references to recordings that are not there.

    ``demos.boundaries`` keys must be ids of ``recording_ids``; each ``demos.excluded`` entry
    must be ``RECORDING_ID/INDEX`` with an id of ``recording_ids`` and INDEX an integer >= 0.
    Raises :class:`~studio.errors.ConfigError` (field ``demos.boundaries`` or
    ``demos.excluded``) naming the first offender and the recordings there are. The arm
    chain's ``arm.groups`` keys must be ids of ``recording_ids`` and ``arm.gesture`` (when
    set) a gesture of them (:func:`~studio.pipeline.arm.check_gesture`: field ``arm.groups``
    or ``arm.gesture``).
    """
    from studio.errors import ConfigError
    from studio.pipeline.arm import check_gesture

    ids = list(recording_ids)
    known = set(ids)
    there = ", ".join(ids[:20]) or "none"
    for rid in params.demos.boundaries:
        if rid not in known:
            raise ConfigError(
                f"demos.boundaries: no recording {rid[:64]!r} in this session (recordings: "
                f"{there})",
                field="demos.boundaries",
            )
    for i, did in enumerate(params.demos.excluded):
        rid, sep, index = did.rpartition("/")
        if not sep or not _DEMO_INDEX.match(index):
            raise ConfigError(
                f"demos.excluded[{i}]: {did[:80]!r} is not a demonstration id; expected "
                "RECORDING_ID/INDEX (INDEX an integer >= 0)",
                field="demos.excluded",
            )
        if rid not in known:
            raise ConfigError(
                f"demos.excluded[{i}]: {did[:80]!r} names no recording of this session "
                f"(recordings: {there})",
                field="demos.excluded",
            )
    check_gesture(params, ids)


#: The time series of a run kept in a session, from :class:`~studio.control.TrackResult`.
RUN_SERIES: tuple[str, ...] = (
    "t", "x", "y", "heading", "ref_x", "ref_y", "ref_heading", "x_err", "y_err", "heading_err",
    "lateral", "v_cmd", "delta_cmd", "step_s",
)  # fmt: skip


def run_series(r: TrackResult) -> dict[str, np.ndarray]:
    """The :data:`RUN_SERIES` of a run, float64 (K,) each."""
    cols = {
        "t": r.t, "x": r.pose[:, 0], "y": r.pose[:, 1], "heading": r.pose[:, 2],
        "ref_x": r.ref[:, 0], "ref_y": r.ref[:, 1], "ref_heading": r.ref[:, 2],
        "x_err": r.x_err, "y_err": r.y_err, "heading_err": r.heading_err, "lateral": r.lateral,
        "v_cmd": r.v_cmd, "delta_cmd": r.delta_cmd, "step_s": r.step_s,
    }  # fmt: skip
    return {k: np.ascontiguousarray(cols[k], dtype=np.float64) for k in RUN_SERIES}


def _arrays_equal(a: Session, b: Session) -> bool:
    from studio.sessionfile import session_arrays

    xa, xb = session_arrays(a), session_arrays(b)
    return xa.keys() == xb.keys() and all(
        x.dtype == xb[k].dtype and x.shape == xb[k].shape and x.tobytes() == xb[k].tobytes()
        for k, x in xa.items()
    )
