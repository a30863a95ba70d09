"""The mobile-robot chain of one session, with stage caching.

Every source (recording file or demonstration table) has its own stages; the selected
demonstrations of all of them feed one skill::

    per recording:  read ─► clean ─► floor ─► track ─► segments ─┐
    per table:      table ───────────────────────────────────────┤
                                                                 ▼
                       candidates ─► demonstrations ─► skill ─► plan ─► run

Each stage is a pure function of its upstream results and its own parameter group, cached under
a key made of both (:class:`~studio.pipeline.core.StageCache`): moving the DMP stiffness refits
the skill and re-plans but never re-reads or re-cleans; changing the scenario only re-runs; a
``demos.excluded`` change re-learns without re-segmenting. ``computed`` counts each stage's
computations (tests read it). The run can stream: :meth:`Pipeline.run_steps` yields progress
and honours cancellation between steps.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from studio import control, learn, skeleton
from studio.errors import ConfigError, DataError, StudioError
from studio.pipeline import geometry
from studio.pipeline.core import Source, StageCache, check_id, jsonable
from studio.pipeline.params import Params, RunParams, apply_patch
from studio.pipeline.trajectory import parse_trajectory
from studio.skeleton import polyline_length

#: Stages of one recording, then of the session.
SOURCE_STAGES: tuple[str, ...] = ("read", "clean", "floor", "track", "segments")
SESSION_STAGES: tuple[str, ...] = ("demonstrations", "skill", "plan", "run")
STAGES: tuple[str, ...] = SOURCE_STAGES + SESSION_STAGES

#: Candidate K values for ``skill.n_components = "auto"`` (the allowed range).
AUTO_CANDIDATES = range(1, 11)


@dataclass(frozen=True)
class Candidate:
    """A demonstration found in a source (selected or not).

    ``id`` is ``"SOURCE_ID/INDEX"``; ``times`` (n,) s on the source's clock; ``xy`` (n, 2) m in
    the floor frame (a table's own frame).
    """

    id: str
    source_id: str
    index: int
    times: np.ndarray
    xy: np.ndarray
    selected: bool
    #: What trimming cut off the walk's ends (``Segment.trim_dict``); None for a table or a
    #: span the operator gave.
    trimmed: dict[str, Any] | None = None

    @property
    def start_s(self) -> float:
        return float(self.times[0])

    @property
    def end_s(self) -> float:
        return float(self.times[-1])

    @property
    def length_m(self) -> float:
        return polyline_length(self.xy)

    def as_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "recording": self.source_id,
            "index": self.index,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "length_m": self.length_m,
            "selected": self.selected,
            "trimmed": self.trimmed,
        }


@dataclass(frozen=True)
class Demonstrations:
    """The selected demonstrations in the workspace frame.

    ``tracks``: ``[(times (n,) s from 0, xy (n, 2) m), ...]``; ``ids`` their candidate ids.
    """

    ids: tuple[str, ...]
    tracks: tuple[tuple[np.ndarray, np.ndarray], ...]
    workspace: skeleton.WorkspaceTransform


@dataclass(frozen=True)
class Plan:
    """The learned path in the workspace, with its GMR band.

    ``path`` (M, 2) m; ``covariance`` (M, 2, 2) m²; ``t`` (M,) s of the DMP rollout.
    """

    t: np.ndarray
    path: np.ndarray
    covariance: np.ndarray
    start: np.ndarray
    goal: np.ndarray

    @property
    def length_m(self) -> float:
        return polyline_length(self.path)

    @property
    def band_m(self) -> np.ndarray:
        """(M,) the band's 1σ half-width: sqrt of the covariance's largest eigenvalue [m]."""
        return np.sqrt(np.maximum(np.linalg.eigvalsh(self.covariance)[:, -1], 0.0))


def mpc_config(run: RunParams) -> control.MPCConfig:
    """The MPC of the ``run`` parameters: horizons, and the weights on the path; the recovery
    weights keep their default ratio to them (at the defaults this is ``MPCConfig()``)."""
    base = control.MPCConfig()
    names = ("q_s", "q_y", "q_psi", "r_dv", "r_dk")
    gentle = control.Weights(**{n: getattr(run, n) for n in names})
    aggressive = control.Weights(
        **{
            n: getattr(base.aggressive, n) * (getattr(run, n) / getattr(base.gentle, n))
            for n in names
        }
    )
    return replace(
        base,
        horizon=run.horizon,
        control_horizon=run.control_horizon,
        gentle=gentle,
        aggressive=aggressive,
    )


class Pipeline:
    """The chain of one session over its sources; see the module docstring.

    Parameters are a :class:`~studio.pipeline.params.Params`; change them with :meth:`update`
    (validated as a whole: a refused change changes nothing). Results are computed on demand.
    Not thread-safe: one worker owns a pipeline (:mod:`studio.hub`).
    """

    def __init__(
        self,
        sources: Sequence[Source] = (),
        params: Params | None = None,
        *,
        given_path: np.ndarray | None = None,
    ) -> None:
        self.params = params or Params()
        self._sources: dict[str, Source] = {}
        for src in sources:
            self.add_source(src)
        self._given_path = None if given_path is None else np.asarray(given_path, float)
        self.cache = StageCache()

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def for_file(cls, path: str | Path, patch: dict[str, Any] | None = None) -> Pipeline:
        """A pipeline on one recording (or demonstration table) file."""
        pipe = cls([Source.from_path(path)])
        if patch:
            pipe.update(patch)
        return pipe

    @classmethod
    def for_path(cls, xy: np.ndarray, patch: dict[str, Any] | None = None) -> Pipeline:
        """A pipeline whose plan is given (``studio track --path``): only the run is computed.

        A path that reverses on itself (an out-and-back walk) is refused: the robot would have
        to drive the way back in reverse, which the simulation does not do.
        """
        cusps = control.find_cusps(np.asarray(xy, dtype=float))
        if cusps:
            s, x, y = cusps[0]
            raise ConfigError(
                f"the path reverses on itself at s = {s:.2f} m (x {x:.2f}, y {y:.2f} m), as an "
                "out-and-back walk does; the robot would drive the way back in reverse, which is "
                "not simulated: split the path there and track each part"
            )
        pipe = cls(given_path=xy)
        if patch:
            pipe.update(patch)
        return pipe

    @property
    def computed(self) -> Any:
        return self.cache.computed

    @property
    def seconds(self) -> dict[str, float]:
        return self.cache.seconds

    @property
    def sources(self) -> tuple[Source, ...]:
        return tuple(self._sources.values())

    def add_source(self, source: Source) -> None:
        if source.id in self._sources:
            raise ConfigError(f"recording id {source.id!r} is already in the session")
        self._sources[source.id] = source

    def remove_source(self, source_id: str) -> Source:
        src = self._source(source_id)
        del self._sources[src.id]
        self.cache.forget(src.id)
        return src

    def reorder(self, ids: Sequence[str]) -> None:
        """Put the sources in the order of ``ids`` (the same set of ids)."""
        if sorted(ids) != sorted(self._sources):
            raise ConfigError("reorder: the ids must be exactly the session's recordings")
        self._sources = {i: self._sources[i] for i in ids}

    def update(self, patch: dict[str, Any] | None = None, **dotted: Any) -> Params:
        """Apply a partial change (``{"skill.n_components": 4}`` or nested); the new params."""
        self.params = apply_patch(self.params, {**(patch or {}), **dotted})
        return self.params

    def refresh(self) -> None:
        """Read again every source that came from a file that has changed on disk."""
        for sid, src in list(self._sources.items()):
            if src.path is None:
                continue
            try:
                st = Path(src.path).stat()
            except OSError:
                continue
            if (st.st_size, st.st_mtime_ns) != src.stamp:
                self._sources[sid] = Source.from_path(src.path, id=sid, kind=src.kind)

    def _source(self, source_id: str | None) -> Source:
        if source_id is None:
            recs = [s for s in self._sources.values() if s.kind == "recording"]
            if len(recs) != 1:
                raise ConfigError(
                    f"the session has {len(recs)} recordings; name one "
                    f"({', '.join(s.id for s in recs) or 'none'})"
                )
            return recs[0]
        check_id(source_id, "recording id")
        try:
            return self._sources[source_id]
        except KeyError:
            raise ConfigError(f"no recording {source_id!r} in this session") from None

    # -- one recording's stages -----------------------------------------------------------------

    def _key(self, stage: str, src: Source) -> tuple[Any, ...]:
        p = self.params
        chain = {
            "read": (src.sha256, src.kind, p.recording.bvh_unit),
            "clean": (p.recording.body,),
            "floor": (p.floor.key(),),
            "track": (),
            "segments": (tuple(p.demos.boundaries.get(src.id, ())) or None, p.demos.trim),
        }
        return tuple(chain[s] for s in SOURCE_STAGES[: SOURCE_STAGES.index(stage) + 1])

    def recording(self, source_id: str | None = None) -> skeleton.Recording:
        """The recording as read (``read``)."""
        self.refresh()
        src = self._source(source_id)
        if src.kind != "recording":
            raise ConfigError(f"{src.name} is a demonstration table, not a recording")
        return self.cache.get(
            "read",
            self._key("read", src),
            lambda: skeleton.parse_recording(
                src.data, name=src.path or src.name, bvh_unit=self.params.recording.bvh_unit
            ),
            part=src.id,
        )

    def cleaned(
        self, source_id: str | None = None
    ) -> tuple[skeleton.Skeleton, skeleton.CleaningReport]:
        src = self._source(source_id)

        def compute() -> tuple[skeleton.Skeleton, skeleton.CleaningReport]:
            opts = skeleton.CleanOptions(body=self.params.recording.body)
            return skeleton.clean_recording(self.recording(src.id), opts)

        return self.cache.get("clean", self._key("clean", src), compute, part=src.id)

    def floor(self, source_id: str | None = None) -> skeleton.FloorFit:
        src = self._source(source_id)
        p = self.params.floor
        return self.cache.get(
            "floor",
            self._key("floor", src),
            lambda: skeleton.fit_floor(
                self.cleaned(src.id)[0],
                sensor_height_m=p.sensor_height_m,
                tilt_deg=p.tilt_deg,
                mode=p.mode,
                sensor_plane=skeleton.floor.sensor_floor_plane(self.recording(src.id).metadata),
            ),
            part=src.id,
        )

    def ground_track(self, source_id: str | None = None) -> skeleton.GroundTrack:
        src = self._source(source_id)

        def compute() -> skeleton.GroundTrack:
            tr = skeleton.ground_track(self.cleaned(src.id)[0], self.floor(src.id))
            if not tr.valid.any():
                raise DataError(f"{src.name}: no frame with a centre of gravity")
            return tr

        return self.cache.get("track", self._key("track", src), compute, part=src.id)

    def segments(
        self, source_id: str | None = None
    ) -> tuple[tuple[skeleton.Segment, ...], tuple[skeleton.Segment, ...]]:
        """``(segments, demonstrations)``: every labelled span, and the walks used as demos."""
        src = self._source(source_id)

        def compute() -> tuple[tuple[skeleton.Segment, ...], tuple[skeleton.Segment, ...]]:
            spans = self.params.demos.boundaries.get(src.id)
            _, _, segs, demos = skeleton.segment_take(
                self.cleaned(src.id)[0],
                self.floor(src.id),
                self.ground_track(src.id),
                options=skeleton.SegmentOptions(trim=self.params.demos.trim),
                boundaries=[tuple(s) for s in spans] if spans else None,  # type: ignore[misc]
            )
            return segs, demos

        return self.cache.get("segments", self._key("segments", src), compute, part=src.id)

    def inspect(self, source_id: str | None = None) -> dict[str, Any]:
        """``studio inspect``: the pipeline stopped after segmentation (``INSPECT_KEYS``)."""
        src = self._source(source_id)
        rec = self.recording(src.id)
        skel, report = self.cleaned(src.id)
        segs, demos = self.segments(src.id)
        analysis = skeleton.Analysis(
            skeleton=skel,
            report=report,
            floor=self.floor(src.id),
            track=self.ground_track(src.id),
            features=None,  # type: ignore[arg-type]  # summarise reads none of these
            labels=np.zeros(0),
            segments=segs,
            demonstrations=demos,
        )
        return skeleton.summarise(rec, analysis)

    def _table(self, src: Source) -> tuple[np.ndarray, np.ndarray]:
        return self.cache.get(
            "read", (src.sha256, src.kind), lambda: parse_trajectory(src.data, src.name),
            part=src.id,
        )  # fmt: skip

    # -- the session's stages -------------------------------------------------------------------

    def candidates(self, *, errors: dict[str, str] | None = None) -> tuple[Candidate, ...]:
        """Every demonstration found in every source, in source order, with its selection.

        A source whose chain fails contributes none; with ``errors`` given, its message is put
        there under its id (else the error is raised).
        """
        excluded = set(self.params.demos.excluded)
        out: list[Candidate] = []
        for src in self._sources.values():
            try:
                if src.kind == "trajectory":
                    found = [(*self._table(src), None)]
                else:
                    segs = self.segments(src.id)[1]
                    tracks = skeleton.demonstration_tracks(self.ground_track(src.id), segs)
                    given = bool(self.params.demos.boundaries.get(src.id))
                    found = [
                        (t, xy, None if given else seg.trim_dict())
                        for (t, xy), seg in zip(tracks, segs, strict=True)
                    ]
            except StudioError as exc:
                if errors is None:
                    raise
                errors[src.id] = str(exc)
                continue
            for i, (t, xy, trimmed) in enumerate(found):
                cid = f"{src.id}/{i}"
                out.append(Candidate(cid, src.id, i, t, xy, cid not in excluded, trimmed))
        return tuple(out)

    def demonstrations(self) -> Demonstrations:
        """The selected candidates in the workspace frame (``demonstrations``)."""
        p = self.params.demos

        def compute() -> Demonstrations:
            chosen = [c for c in self.candidates() if c.selected]
            if not chosen:
                raise DataError(
                    "no demonstration selected: the recordings hold none (no walk between "
                    "standing or turning phases; set demos.boundaries) or all are excluded"
                )
            if p.workspace_offset_xy is not None:
                offset = p.workspace_offset_xy
                ws = skeleton.WorkspaceTransform(p.workspace_scale, math.radians(
                    p.workspace_rotation_deg), (float(offset[0]), float(offset[1])))  # fmt: skip
            else:
                ws0 = skeleton.WorkspaceTransform(
                    p.workspace_scale, math.radians(p.workspace_rotation_deg), (0.0, 0.0)
                )
                start = np.mean([ws0.apply(c.xy)[0] for c in chosen], axis=0)
                ws = skeleton.WorkspaceTransform(
                    ws0.scale, ws0.rotation_rad, (-float(start[0]), -float(start[1]))
                )
            tracks = tuple((c.times - c.times[0], ws.apply(c.xy)) for c in chosen)
            return Demonstrations(tuple(c.id for c in chosen), tracks, ws)

        return self.cache.get("demonstrations", self._demos_key(), compute)

    def _skill_key(self) -> tuple[Any, ...]:
        return (self._demos_key(), self.params.skill.key())

    def _demos_key(self) -> tuple[Any, ...]:
        return (
            tuple((s.id, s.sha256) for s in self._sources.values()),
            self.params.recording.key(),
            self.params.floor.key(),
            self.params.demos.key(),
        )

    def skill(
        self, *, cancel: Callable[[], bool] | None = None
    ) -> learn.DmpGmrSkill | learn.TrajectoryGmr:
        """The skill learnt from the selected demonstrations (``skill``), by ``skill.method``:
        DMP+GMR (default), a classic DMP (a DmpGmrSkill whose mixture is the basis regression)
        or GMM/GMR over time (a TrajectoryGmr); all three plan with ``rollout(start, goal)``.

        ``cancel`` is asked between EM iterations while the skill is fitted; True stops the fit
        with :class:`~studio.errors.RunCancelled` and caches nothing.
        """

        def compute() -> learn.DmpGmrSkill | learn.TrajectoryGmr:
            p = self.params.skill
            demos = self.demonstrations()
            paths = [xy for _, xy in demos.tracks]
            times = [t for t, _ in demos.tracks]
            if p.method == "dmp":
                return learn.fit_dmp_skill(
                    paths,
                    p.n_basis,
                    times=times,
                    stiffness=p.stiffness,
                    damping=p.damping,
                    alpha=p.phase_decay,
                    scaling=p.scaling,  # type: ignore[arg-type]
                    gate=p.gate,  # type: ignore[arg-type]
                    reg=p.reg,
                )
            if p.method == "gmr_time":
                return learn.fit_trajectory_gmr(
                    paths,
                    p.n_components,
                    times=times,
                    covariance=p.covariance,  # type: ignore[arg-type]
                    candidates=AUTO_CANDIDATES,
                    reg=p.reg,
                    seed=p.seed,
                )
            # auto: held-out likelihood over K with two or more demonstrations; with one, the
            # smallest K that reproduces it (learn.fit_dmp_gmr)
            return learn.fit_dmp_gmr(
                [xy for _, xy in demos.tracks],
                p.n_components,
                times=[t for t, _ in demos.tracks],
                stiffness=p.stiffness,
                damping=p.damping,
                alpha=p.phase_decay,
                scaling=p.scaling,  # type: ignore[arg-type]
                covariance=p.covariance,  # type: ignore[arg-type]
                candidates=AUTO_CANDIDATES,
                reg=p.reg,
                seed=p.seed,
                cancel=cancel,
                gate=p.gate,  # type: ignore[arg-type]
            )

        return self.cache.get("skill", self._skill_key(), compute)

    def skill_is_cached(self) -> bool:
        """Whether the skill of the current parameters is computed already (asking is cheap)."""
        return self.cache.peek("skill", self._skill_key()) is not None

    def preview(
        self, n_components: int
    ) -> tuple[dict[str, Any], Plan, tuple[np.ndarray, np.ndarray] | None]:
        """The learning report, the plan and the floor ellipses (None when there are none) with
        the mixture's K held at ``n_components``, the parameters left as they are.

        With ``skill.n_components = "auto"`` the rule fits every candidate K on held-out
        demonstrations before the final fit; this is the one fit at the K it chose last, which
        is the final result whenever the rule keeps that K. The report's
        ``n_components_requested`` is the parameters' own (``"auto"``).
        """
        saved = self.params
        self.params = apply_patch(saved, {"skill.n_components": int(n_components)})
        try:
            report = self.learning_report()
            plan = self.plan()
            try:
                ellipses: tuple[np.ndarray, np.ndarray] | None = self.component_ellipses(plan)
            except StudioError:
                ellipses = None
        finally:
            self.params = saved
        report["skill"]["n_components_requested"] = saved.skill.n_components
        return report, plan, ellipses

    def model_selection(self) -> learn.ModelSelection:
        """BIC/AIC and held-out curves over K for the current demonstrations and skill settings."""

        def compute() -> learn.ModelSelection:
            sk = self.skill()
            if sk.selection is not None:
                return sk.selection
            if len(sk.training_data) < 2:
                raise DataError("model selection needs at least 2 demonstrations")
            p = self.params.skill
            return learn.select_n_components(
                list(sk.training_data), AUTO_CANDIDATES, seed=p.seed, reg=p.reg
            )

        return self.cache.get("selection", self._skill_key(), compute)

    def _plan_key(self) -> tuple[Any, ...]:
        if self._given_path is not None:
            return ("given", self._given_path.tobytes())
        return (self._skill_key(), self.params.plan.key())

    def plan(self) -> Plan:
        """The learned path to the goal with its band (``plan``)."""

        def compute() -> Plan:
            if self._given_path is not None:
                xy = self._given_path
                n = len(xy)
                return Plan(np.arange(n, dtype=float), xy, np.zeros((n, 2, 2)), xy[0], xy[-1])
            p = self.params.plan
            sk = self.skill()
            start = np.asarray(p.start_xy, float) if p.start_xy is not None else sk.start
            goal = np.asarray(p.goal_xy, float) if p.goal_xy is not None else sk.goal
            r = sk.rollout(start=start, goal=goal)
            return Plan(t=r.t, path=r.position, covariance=r.covariance, start=start, goal=goal)

        return self.cache.get("plan", self._plan_key(), compute)

    def _run_key(self) -> tuple[Any, ...]:
        return (self._plan_key(), self.params.plan.speed_m_s, self.params.run.key())

    def _run_kwargs(self) -> dict[str, Any]:
        p = self.params.run
        return {
            "scenario": p.scenario,
            "compensator": p.compensator,
            "offset_start": p.offset_start,
            "seed": p.seed,
            "speed": self.params.plan.speed_m_s,
            "mpc_config": mpc_config(p),
            "curvature_reserve": p.curvature_reserve,
            "disturbance_rad_s": p.disturbance_rad_s,
            "widen": p.widen,
        }

    def run(self) -> control.TrackResult:
        """The tracked run along the plan (``run``), computed in one go."""
        return self.cache.get(
            "run", self._run_key(), lambda: control.track(self.plan().path, **self._run_kwargs())
        )

    def cached_run(self) -> control.TrackResult | None:
        """The run for the current parameters if it is already computed, else None."""
        return self.cache.peek("run", self._run_key())

    def run_steps(
        self,
        *,
        cancel: Callable[[], bool] | None = None,
        chunk_steps: int = 50,
    ) -> Iterator[control.TrackProgress]:
        """Stream the run: progress after every ``chunk_steps`` control steps.

        The last item carries the :class:`~studio.control.TrackResult`, which is then cached as
        :meth:`run`'s result. ``cancel`` is checked between steps; a cancelled run raises
        :class:`~studio.errors.RunCancelled` and caches nothing.
        """
        key = self._run_key()
        done = self.cache.peek("run", key)
        path = self.plan().path
        if done is not None:
            yield control.TrackProgress.finished(done)
            return
        for progress in control.track_steps(
            path, cancel=cancel, chunk_steps=chunk_steps, **self._run_kwargs()
        ):
            if progress.result is not None:
                self.cache.put("run", key, progress.result)
            yield progress

    # -- what the faces draw ------------------------------------------------------------------

    def workspace(self) -> skeleton.WorkspaceTransform:
        """The transform the demonstrations are learnt in (identity when there are none)."""
        try:
            return self.demonstrations().workspace
        except StudioError:
            return skeleton.WorkspaceTransform()

    def sensor_pose(
        self, source_id: str | None = None, *, workspace: skeleton.WorkspaceTransform | None = None
    ) -> np.ndarray:
        """(4, 4) the Kinect's frame (x left, y up, z out of the lens) in the workspace.

        From the recording's floor fit; ``workspace`` when the caller already has
        :meth:`workspace` at hand.
        """
        fit = self.floor(source_id)
        ws = self.workspace() if workspace is None else workspace
        return geometry.sensor_pose_in_workspace(
            fit.rotation,
            fit.translation,
            scale=ws.scale,
            rotation_rad=ws.rotation_rad,
            offset_xy=ws.offset_xy,
        )

    def component_weights(self, plan: Plan | None = None) -> np.ndarray:
        """(M, K) the skill's GMR gating of each component along ``plan`` (default :meth:`plan`).

        The rollout's phase is its time over the skill's duration, clipped to [0, 1].
        """
        plan = self.plan() if plan is None else plan
        sk = self.skill()
        s = np.clip(np.asarray(plan.t, dtype=np.float64) / float(sk.duration), 0.0, 1.0)
        return np.array(sk.gating(s), dtype=np.float64)

    def component_ellipses(
        self, plan: Plan | None = None, *, weights: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The skill's components on the floor along ``plan``: means (K, 2) m, covs (K, 2, 2) m².

        See :func:`~studio.pipeline.geometry.floor_ellipses`; ``weights`` is
        :meth:`component_weights` when the caller already has it.
        """
        plan = self.plan() if plan is None else plan
        w = self.component_weights(plan) if weights is None else weights
        return geometry.floor_ellipses(plan.path, w, plan.covariance)

    # -- reporting ------------------------------------------------------------------------------

    def candidates_with_reasons(self) -> tuple[tuple[Candidate, ...], dict[str, str]]:
        """Every candidate, and for each source that gives none, why (a failed stage's error,
        or what segmentation found instead of a walk)."""
        errors: dict[str, str] = {}
        cands = self.candidates(errors=errors)
        found = {c.source_id for c in cands}
        for src in self._sources.values():
            if src.id not in found and src.id not in errors:
                errors[src.id] = self._why_no_demos(src)
        return cands, errors

    def demos_report(self) -> dict[str, Any]:
        """Candidates (with selection) as JSON, and the reason of each source that gives none."""
        cands, errors = self.candidates_with_reasons()
        return {"demos": [c.as_dict() for c in cands], "errors": errors}

    def candidate_ids(self, params: Params | None = None) -> list[str]:
        """The ids of the candidates found under ``params`` (default: the pipeline's own),
        computed on this pipeline's cache and leaving its parameters as they are."""
        saved = self.params
        self.params = params or saved
        try:
            return [c.id for c in self.candidates(errors={})]
        finally:
            self.params = saved

    def selection_report(self) -> dict[str, Any]:
        """:meth:`model_selection` as JSON, with the K in use (``chosen``) and the one asked for
        (``requested``: an integer or ``"auto"``)."""
        sel = self.model_selection()
        return {
            "candidates": [int(k) for k in sel.candidates],
            "bic": jsonable(sel.bic),
            "aic": jsonable(sel.aic),
            "heldout": jsonable(sel.heldout),
            "heldout_se": jsonable(sel.heldout_se),
            "best": int(sel.best),
            "method": str(sel.method),
            "chosen": int(self.skill().gmm.priors.shape[0]),
            "requested": self.params.skill.n_components,
        }

    def _why_no_demos(self, src: Source) -> str:
        segs, _ = self.segments(src.id)
        spent: dict[str, float] = {}
        for s in segs:
            spent[s.activity] = spent.get(s.activity, 0.0) + s.duration_s
        what = ", ".join(f"{a} {t:.1f} s" for a, t in sorted(spent.items())) or "nothing"
        return (
            f"{src.name}: no demonstration found: no walk between standing or turning phases "
            f"(found {what}); set demos.boundaries for {src.id} to give the spans"
        )

    def learning_report(self, *, cancel: Callable[[], bool] | None = None) -> dict[str, Any]:
        """The skill and learned path summary (computes them; ``cancel`` as for :meth:`skill`)."""
        sk = self.skill(cancel=cancel)
        plan = self.plan()
        demos = self.demonstrations()
        p = self.params.skill
        skill: dict[str, Any] = {
            "method": p.method,
            # K: the mixture's components (method dmp: its basis functions)
            "n_components": int(sk.gmm.priors.shape[0]),
            "n_components_requested": p.n_basis if p.method == "dmp" else p.n_components,
        }
        if isinstance(sk, learn.DmpGmrSkill):
            skill.update(
                stiffness=sk.stiffness,
                damping=sk.damping,
                phase_decay=sk.alpha,
                gate=sk.gate,
                scaling=sk.scaling,
            )
        else:  # gmr_time has no DMP: the settings as given, so the faces find every key
            skill.update(
                stiffness=p.stiffness,
                damping=p.damping if p.damping is not None else 2.0 * math.sqrt(p.stiffness),
                phase_decay=p.phase_decay,
                gate=p.gate,
                scaling="invariant",
            )
        # the frame of the shape-keeping scaling: start-goal, or world when the goal lies near
        # the start (loops, out-and-back walks), or a blend between
        skill["scaling_frame"] = _frame_name(sk.frame_weight)
        skill["duration_s"] = sk.duration
        skill["demonstrations"] = list(demos.ids)
        return {
            "skill": skill,
            "plan": {
                "start_xy": [float(v) for v in plan.start],
                "goal_xy": [float(v) for v in plan.goal],
                "length_m": plan.length_m,
                "band_max_m": float(plan.band_m.max()),
                "samples": len(plan.path),
                # the largest distance between the learned path and the demonstrations' mean
                # (at equal normalised time; the one demonstration itself), both ways
                "max_from_mean_demo_m": learn.polyline_distance(
                    plan.path,
                    learn.mean_demonstration(
                        [xy for _, xy in demos.tracks], [t for t, _ in demos.tracks]
                    )
                    if len(demos.tracks) > 1
                    else demos.tracks[0][1],
                ),
            },
            "workspace": demos.workspace.to_dict(),
        }

    def take_report(self, source_id: str | None = None) -> dict[str, Any]:
        """One recording through the whole chain (``studio run FOLDER``'s per-take object)."""
        src = self._source(source_id)
        rec = self.recording(src.id)
        skel, cleaning = self.cleaned(src.id)
        fl = self.floor(src.id)
        segs, _ = self.segments(src.id)
        learning = self.learning_report()
        run = self.run()
        return {
            "file": src.path or src.name,
            "format": rec.source.format,
            "frames": rec.n_frames,
            "duration_s": rec.duration_s,
            "bodies": len(rec.bodies),
            "cleaning": {
                "frames": skel.n_frames,
                "spikes_removed": cleaning.spikes_removed,
                "samples_interpolated": cleaning.samples_interpolated,
                "bodies_merged": cleaning.bodies_merged,
            },
            "floor": {
                "method": fl.method,
                "height_m": _num(fl.height_m),
                "tilt_deg": _num(fl.tilt_deg),
                "ok": bool(fl.ok),
            },
            # The smoothed track's length (jitter is no distance) and its walking part, as
            # ``inspect`` reports them; which body they describe.
            "body": (summary := self.inspect(src.id))["body"],
            "ground_track": {"length_m": summary["ground_track"]["length_m"]},
            "distance": summary["distance"],
            "segments": [s.as_dict() for s in segs],
            "demonstrations": [
                {"start_s": float(t[0]), "end_s": float(t[-1]), "length_m": polyline_length(xy)}
                for t, xy in self.demonstrations().tracks
            ],
            "workspace": learning["workspace"],
            "skill": learning["skill"],
            "plan": learning["plan"],
            "run": self.run_summary(run),
            "seconds": {s: self.seconds[s] for s in STAGES if s in self.seconds},
        }

    def run_summary(self, run: control.TrackResult | None = None) -> dict[str, Any]:
        """The run's metrics with the keys of ``studio track --json`` plus its settings."""
        run = run or self.run()
        p = self.params.run
        misses = run.misses(p.miss_lateral_m, p.miss_heading_deg)
        return {
            "scenario": self.params.run.scenario,
            "compensator": self.params.run.compensator,
            # against the run.miss_* thresholds (issue 11 §4): where the robot missed its
            # reference, so scripts and the faces can say FAILED
            "verdict": {
                "failed": bool(misses),
                "misses": misses,
                "limits": {"lateral_m": p.miss_lateral_m, "heading_deg": p.miss_heading_deg},
            },
            # max_from_path_m: how far the robot strayed from the learned path itself (the
            # lateral figures are against the reference smoothed to its turning limits).
            **run.summary(),
        }


def _frame_name(weight: float) -> str:
    """The shape-keeping scaling's frame, by its weight λ (learn.dmp.frame_weight)."""
    return "start-goal" if weight >= 1.0 else ("world" if weight <= 0.0 else "blend")


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None
