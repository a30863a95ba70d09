"""The one entry point the faces call: stages, caching, invalidation.

A :class:`Pipeline` holds one take (one recording file in which a person walks a path several
times) and the parameters of every stage::

    read ─► clean ─► floor ─► ground track ─► segments ─► demonstrations ─► skill ─► plan ─► run

Each stage is a pure function of its upstream results and its own parameters. Its result is
cached under a key made of its parameters and the keys of the stages it depends on, so changing
a parameter recomputes only that stage and what lies downstream of it: moving the DMP stiffness
re-plans and re-runs but does not re-read, re-clean or refit the floor; changing the scenario only
re-runs. ``Pipeline.computed`` counts the computations of each stage (tests read it).

The module-level functions (:func:`inspect_file`, :func:`track_file`, :func:`run_session`) are
what ``studio inspect``, ``studio track`` and ``studio run`` call.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from studio import control, learn, skeleton
from studio.errors import ConfigError, DataError, StudioError

T = TypeVar("T")

#: The embedded default session: synthetic walks of a straight line and of a C-shape.
DEFAULT_SESSION = Path(__file__).resolve().parents[1] / "sessions" / "default"

STAGES: tuple[str, ...] = (
    "read", "clean", "floor", "track", "segments", "demonstrations", "skill", "plan", "run",
)  # fmt: skip

#: Files in a session folder that are not recordings.
_NOT_RECORDINGS = {".md", ".txt", ".csv", ".py", ".glb"}


# ---------------------------------------------------------------------------------------------
# Parameters, one frozen (hashable) record per stage group
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RecordingParams:
    """Which file, and how to read and clean it."""

    path: str
    format: str | None = None
    body: str | None = None  #: the demonstrator's body id; None: largest motion (NTU rule)
    bvh_unit: str = "auto"  #: BVH files only: "m", "cm", "mm", "inch" or "auto"


@dataclass(frozen=True)
class FloorParams:
    """Fallback sensor pose when the feet do not spread enough for a floor fit."""

    sensor_height_m: float | None = None
    tilt_deg: float | None = None
    mode: str = "auto"  #: "auto" | "fit" | "given"


@dataclass(frozen=True)
class DemoParams:
    """Segmentation overrides and the floor→workspace transform.

    ``boundaries``: explicit ``((start_s, end_s), ...)`` of the demonstrations, or None for the
    automatic split. ``workspace``: a :class:`~studio.skeleton.WorkspaceTransform` as a dict, or
    None for "the mean start of the demonstrations at the workspace origin, no rotation, scale 1".
    """

    boundaries: tuple[tuple[float, float], ...] | None = None
    workspace: tuple[tuple[str, Any], ...] | None = None


@dataclass(frozen=True)
class SkillParams:
    """The DMP+GMR skill (seed 1): GMM components, DMP gains, forcing-term scaling."""

    n_components: int = 6
    stiffness: float | None = None  #: None: the learning core's default Gᵖ
    damping: float | None = None  #: None: critically damped, 2 sqrt(stiffness)
    scaling: str = "invariant"
    reg: float = 1e-6
    seed: int = 0


@dataclass(frozen=True)
class PlanParams:
    """Where the learned path goes (workspace metres) and how fast the robot drives it."""

    start_xy: tuple[float, float] | None = None  #: None: the demonstrations' mean start
    goal_xy: tuple[float, float] | None = None  #: None: the demonstrations' mean goal
    speed_m_s: float = 0.4


@dataclass(frozen=True)
class RunParams:
    """The tracked run: scenario, compensator, offset start, noise seed."""

    scenario: str = "field"
    compensator: str = "dob"
    offset_start: bool = False
    seed: int = 0


@dataclass(frozen=True)
class Plan:
    """The learned path in the workspace, with its GMR band.

    ``path`` (M, 2) metres; ``covariance`` (M, 2, 2) m²; ``t`` (M,) seconds of the DMP rollout.
    """

    t: np.ndarray
    path: np.ndarray
    covariance: np.ndarray
    start: np.ndarray
    goal: np.ndarray

    @property
    def length_m(self) -> float:
        return skeleton.polyline_length(self.path)


@dataclass(frozen=True)
class Demonstrations:
    """The demonstrations of a take, in the workspace frame.

    ``tracks``: ``[(times (n,), xy (n, 2)), ...]``; ``workspace``: the transform used.
    """

    tracks: tuple[tuple[np.ndarray, np.ndarray], ...]
    workspace: skeleton.WorkspaceTransform
    segments: tuple[skeleton.Segment, ...]


# ---------------------------------------------------------------------------------------------
# The pipeline
# ---------------------------------------------------------------------------------------------


@dataclass
class Pipeline:
    """One take's stages with caching; see the module docstring.

    Change parameters with :meth:`update`; read results with the stage methods. Every result is
    computed on first demand and cached until a parameter it depends on changes.
    """

    recording_params: RecordingParams
    floor_params: FloorParams = field(default_factory=FloorParams)
    demo_params: DemoParams = field(default_factory=DemoParams)
    skill_params: SkillParams = field(default_factory=SkillParams)
    plan_params: PlanParams = field(default_factory=PlanParams)
    run_params: RunParams = field(default_factory=RunParams)
    computed: Counter[str] = field(default_factory=Counter)
    seconds: dict[str, float] = field(default_factory=dict)
    _cache: dict[str, tuple[Hashable, Any]] = field(default_factory=dict, repr=False)

    @classmethod
    def for_file(cls, path: str | Path, **params: Any) -> Pipeline:
        """A pipeline on one recording file; ``params`` as for :meth:`update`."""
        pipe = cls(RecordingParams(path=str(path)))
        if params:
            pipe.update(**params)
        return pipe

    def update(self, **changes: Any) -> None:
        """Change parameters by field name, e.g. ``update(n_components=4, scenario="seed")``.

        Each name belongs to exactly one parameter record; an unknown name or a bad value raises
        :class:`ConfigError`. Cached results stay valid unless they depend on what changed.
        """
        records = {
            "recording_params": self.recording_params,
            "floor_params": self.floor_params,
            "demo_params": self.demo_params,
            "skill_params": self.skill_params,
            "plan_params": self.plan_params,
            "run_params": self.run_params,
        }
        owners = {f.name: attr for attr, rec in records.items() for f in dataclasses.fields(rec)}
        grouped: dict[str, dict[str, Any]] = {}
        for name, value in changes.items():
            if name not in owners:
                raise ConfigError(f"unknown pipeline parameter {name!r}; known: {sorted(owners)}")
            grouped.setdefault(owners[name], {})[name] = _freeze(value)
        try:
            updated = {attr: dataclasses.replace(records[attr], **v) for attr, v in grouped.items()}
        except TypeError as exc:  # a dataclass refusing the value itself
            raise ConfigError(f"bad pipeline parameter: {exc}") from None
        # Validate the new records as a whole before keeping any of them: a refused update
        # leaves the pipeline exactly as it was.
        _validate({**records, **updated})
        for attr, rec in updated.items():
            setattr(self, attr, rec)

    # -- the cache ------------------------------------------------------------------------------

    def _stage(self, name: str, key: Hashable, compute: Callable[[], T]) -> T:
        hit = self._cache.get(name)
        if hit is not None and hit[0] == key:
            return hit[1]  # type: ignore[no-any-return]
        t0 = time.perf_counter()
        value = compute()
        self.seconds[name] = time.perf_counter() - t0
        self.computed[name] += 1
        self._cache[name] = (key, value)
        return value

    def _key(self, name: str) -> Hashable:
        """The cache key of a stage: its own parameters and those of everything upstream."""
        chain: dict[str, tuple[Hashable, ...]] = {
            "read": (
                self.recording_params.path,
                self.recording_params.format,
                self.recording_params.bvh_unit,
                _file_stamp(self.recording_params.path),
            ),
            "clean": (self.recording_params.body,),
            "floor": (self.floor_params,),
            "track": (),
            "segments": (self.demo_params.boundaries,),
            "demonstrations": (self.demo_params.workspace,),
            "skill": (self.skill_params,),
            "plan": (self.plan_params,),
            "run": (self.run_params,),
        }
        upto = STAGES[: STAGES.index(name) + 1]
        return tuple(chain[s] for s in upto)

    # -- the stages -----------------------------------------------------------------------------

    def recording(self) -> skeleton.Recording:
        p = self.recording_params
        return self._stage(
            "read",
            self._key("read"),
            lambda: skeleton.read_recording(p.path, format=p.format, bvh_unit=p.bvh_unit),
        )

    def cleaned(self) -> tuple[skeleton.Skeleton, skeleton.CleaningReport]:
        def compute() -> tuple[skeleton.Skeleton, skeleton.CleaningReport]:
            opts = skeleton.CleanOptions(body=self.recording_params.body)
            return skeleton.clean_recording(self.recording(), opts)

        return self._stage("clean", self._key("clean"), compute)

    def floor(self) -> skeleton.FloorFit:
        p = self.floor_params
        return self._stage(
            "floor",
            self._key("floor"),
            lambda: skeleton.fit_floor(
                self.cleaned()[0],
                sensor_height_m=p.sensor_height_m,
                tilt_deg=p.tilt_deg,
                mode=p.mode,  # type: ignore[arg-type]
            ),
        )

    def ground_track(self) -> skeleton.GroundTrack:
        def compute() -> skeleton.GroundTrack:
            tr = skeleton.ground_track(self.cleaned()[0], self.floor())
            if not tr.valid.any():
                raise DataError(f"{self.recording_params.path}: no frame with a centre of gravity")
            return tr

        return self._stage("track", self._key("track"), compute)

    def segments(self) -> tuple[tuple[skeleton.Segment, ...], tuple[skeleton.Segment, ...]]:
        """``(segments, demonstrations)``: every labelled span, and the walks used as demos."""

        def compute() -> tuple[tuple[skeleton.Segment, ...], tuple[skeleton.Segment, ...]]:
            b = self.demo_params.boundaries
            _, _, segs, demos = skeleton.segment_take(
                self.cleaned()[0],
                self.floor(),
                self.ground_track(),
                boundaries=[tuple(x) for x in b] if b is not None else None,  # type: ignore[misc]
            )
            return segs, demos

        return self._stage("segments", self._key("segments"), compute)

    def demonstrations(self) -> Demonstrations:
        def compute() -> Demonstrations:
            _, demo_segments = self.segments()
            if not demo_segments:
                raise DataError(
                    f"{self.recording_params.path}: no demonstration found (no walk between "
                    "standing or turning phases); give the boundaries explicitly"
                )
            floor_tracks = skeleton.demonstration_tracks(self.ground_track(), demo_segments)
            if self.demo_params.workspace is not None:
                ws = skeleton.WorkspaceTransform.from_dict(dict(self.demo_params.workspace))
            else:
                start = np.mean([xy[0] for _, xy in floor_tracks], axis=0)
                ws = skeleton.WorkspaceTransform(1.0, 0.0, (-float(start[0]), -float(start[1])))
            tracks = tuple((t.copy(), ws.apply(xy)) for t, xy in floor_tracks)
            return Demonstrations(tracks=tracks, workspace=ws, segments=demo_segments)

        return self._stage("demonstrations", self._key("demonstrations"), compute)

    def skill(self) -> learn.DmpGmrSkill:
        def compute() -> learn.DmpGmrSkill:
            p = self.skill_params
            demos = self.demonstrations()
            return learn.fit_dmp_gmr(
                [xy for _, xy in demos.tracks],
                p.n_components,
                times=[t for t, _ in demos.tracks],
                **({"stiffness": p.stiffness} if p.stiffness is not None else {}),
                damping=p.damping,
                scaling=p.scaling,  # type: ignore[arg-type]
                reg=p.reg,
                seed=p.seed,
            )

        return self._stage("skill", self._key("skill"), compute)

    def plan(self) -> Plan:
        def compute() -> Plan:
            p = self.plan_params
            sk = self.skill()
            start = np.asarray(p.start_xy, float) if p.start_xy is not None else sk.start
            goal = np.asarray(p.goal_xy, float) if p.goal_xy is not None else sk.goal
            r = sk.rollout(start=start, goal=goal)
            return Plan(t=r.t, path=r.position, covariance=r.covariance, start=start, goal=goal)

        return self._stage("plan", self._key("plan"), compute)

    def run(self) -> control.TrackResult:
        def compute() -> control.TrackResult:
            p = self.run_params
            return control.track(
                self.plan().path,
                scenario=p.scenario,
                compensator=p.compensator,
                offset_start=p.offset_start,
                seed=p.seed,
                speed=self.plan_params.speed_m_s,
            )

        return self._stage("run", self._key("run"), compute)

    # -- reporting ------------------------------------------------------------------------------

    def report(self) -> dict[str, Any]:
        """Every stage's findings as one JSON-ready dictionary (computes what is missing)."""
        rec = self.recording()
        skel, cleaning = self.cleaned()
        fl = self.floor()
        tr = self.ground_track()
        segs, _ = self.segments()
        demos = self.demonstrations()
        sk = self.skill()
        plan = self.plan()
        run = self.run()
        band = np.sqrt(np.maximum(np.linalg.eigvalsh(plan.covariance)[:, -1], 0.0))
        return {
            "file": self.recording_params.path,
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
            "ground_track": {"length_m": tr.length_m},
            "segments": [
                {"start_s": s.start_s, "end_s": s.end_s, "activity": s.activity} for s in segs
            ],
            "demonstrations": [
                {
                    "start_s": float(t[0]),
                    "end_s": float(t[-1]),
                    "length_m": skeleton.polyline_length(xy),
                }
                for t, xy in demos.tracks
            ],
            "workspace": demos.workspace.to_dict(),
            "skill": {
                "n_components": int(sk.gmm.priors.shape[0]),
                "stiffness": sk.stiffness,
                "damping": sk.damping,
                "scaling": sk.scaling,
                "duration_s": sk.duration,
            },
            "plan": {
                "start_xy": [float(v) for v in plan.start],
                "goal_xy": [float(v) for v in plan.goal],
                "length_m": plan.length_m,
                "band_max_m": float(band.max()),
            },
            "run": {
                "scenario": self.run_params.scenario,
                "compensator": self.run_params.compensator,
                # max_from_path_m: how far the robot strayed from the learned path itself (the
                # lateral figures are against the reference smoothed to its turning limits).
                **run.summary(),
            },
            "seconds": {s: self.seconds[s] for s in STAGES if s in self.seconds},
        }


def _freeze(value: Any) -> Any:
    """Make a parameter value hashable (lists → tuples, dicts → sorted item tuples)."""
    if isinstance(value, dict):
        return tuple(sorted((k, _freeze(v)) for k, v in value.items()))
    if isinstance(value, list | tuple):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, np.ndarray):
        return tuple(_freeze(v) for v in value.tolist())
    return value


def _file_stamp(path: str) -> tuple[int, int] | None:
    """``(size, mtime_ns)`` of a file, so that a file changed on disk is read again."""
    try:
        st = Path(path).stat()
    except OSError:
        return None  # the read itself reports the missing file
    return (st.st_size, st.st_mtime_ns)


def _real(name: str, value: Any, lo: float, hi: float, *, optional: bool = False) -> None:
    """Refuse anything but a finite real number in ``[lo, hi]`` (``None`` if ``optional``)."""
    if value is None and optional:
        return
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not ok or not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(f"{name} must be a number from {lo:g} to {hi:g}, got {value!r}")


def _integer(name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{name} must be an integer from {lo} to {hi}, got {value!r}")


def _point(name: str, value: Any) -> None:
    """``None`` or two finite coordinates within 1 km (metres, workspace frame)."""
    if value is None:
        return
    if not isinstance(value, tuple) or len(value) != 2:
        raise ConfigError(f"{name} must be two numbers (x, y) in metres, got {value!r}")
    for v in value:
        _real(name, v, -1000.0, 1000.0)


def _validate(records: dict[str, Any]) -> None:
    """Check every parameter record; :class:`ConfigError` naming the first bad field."""
    rp: RecordingParams = records["recording_params"]
    if rp.body is not None and not isinstance(rp.body, str):
        raise ConfigError(f"body must be a body id string, got {rp.body!r}")
    _check_choice("bvh_unit", rp.bvh_unit, ("auto", "m", "cm", "mm", "inch"))
    fp: FloorParams = records["floor_params"]
    _real("sensor_height_m", fp.sensor_height_m, 0.05, 5.0, optional=True)
    _real("tilt_deg", fp.tilt_deg, -80.0, 80.0, optional=True)
    _check_choice("floor mode", fp.mode, ("auto", "fit", "given"))
    dp: DemoParams = records["demo_params"]
    if dp.boundaries is not None:
        for pair in dp.boundaries:
            if not (isinstance(pair, tuple) and len(pair) == 2):
                raise ConfigError(f"boundaries must be (start_s, end_s) pairs, got {pair!r}")
            _real("boundaries start_s", pair[0], 0.0, 1e6)
            _real("boundaries end_s", pair[1], 0.0, 1e6)
            if pair[1] <= pair[0]:
                raise ConfigError(f"boundaries: end_s must follow start_s, got {pair!r}")
    if dp.workspace is not None:
        skeleton.WorkspaceTransform.from_dict(dict(dp.workspace))
    sp: SkillParams = records["skill_params"]
    _integer("n_components", sp.n_components, 1, 50)
    _real("stiffness", sp.stiffness, 1e-3, 1e5, optional=True)
    _real("damping", sp.damping, 1e-3, 1e4, optional=True)
    _real("reg", sp.reg, 0.0, 1.0)
    _integer("skill seed", sp.seed, 0, 2**32 - 1)
    _check_choice("scaling", sp.scaling, ("invariant", "seed", "none"))
    pp: PlanParams = records["plan_params"]
    _point("start_xy", pp.start_xy)
    _point("goal_xy", pp.goal_xy)
    _real("speed_m_s", pp.speed_m_s, 0.05, 0.6)
    rn: RunParams = records["run_params"]
    _check_choice("scenario", rn.scenario, control.SCENARIOS)
    _check_choice("compensator", rn.compensator, control.COMPENSATORS)
    if not isinstance(rn.offset_start, bool):
        raise ConfigError(f"offset_start must be true or false, got {rn.offset_start!r}")
    _integer("seed", rn.seed, 0, 2**32 - 1)


def _check_choice(name: str, value: Any, options: Iterable[str]) -> None:
    if not isinstance(value, str) or value not in options:
        raise ConfigError(f"unknown {name} {value!r}; expected one of {', '.join(options)}")


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


# ---------------------------------------------------------------------------------------------
# What the command line calls
# ---------------------------------------------------------------------------------------------


def inspect_file(
    path: Path,
    *,
    body: str | None = None,
    sensor_height_m: float | None = None,
    tilt_deg: float | None = None,
    bvh_unit: str = "auto",
) -> dict[str, Any]:
    """``studio inspect``: the summary of one recording (keys in ``skeleton.INSPECT_KEYS``)."""
    return skeleton.inspect_recording(
        path, body=body, sensor_height_m=sensor_height_m, tilt_deg=tilt_deg, bvh_unit=bvh_unit
    )


def format_inspect(summary: dict[str, Any]) -> str:
    return skeleton.format_inspect(summary)


def track_file(
    path: Path,
    *,
    scenario: str = "nominal",
    compensator: str = "dob",
    offset_start: bool = False,
    seed: int = 0,
) -> dict[str, Any]:
    """``studio track``: track the path in a CSV file and return the run's summary."""
    _check_choice("scenario", scenario, control.SCENARIOS)
    _check_choice("compensator", compensator, control.COMPENSATORS)
    xy = control.load_path_csv(path)
    result = control.track(
        xy, scenario=scenario, compensator=compensator, offset_start=offset_start, seed=seed
    )
    return result.summary()


#: Above this departure of the reference from a given path, ``studio track`` warns (m).
DEPARTURE_WARNING_M = 0.01


def track_warnings(path: Path, summary: dict[str, Any]) -> list[str]:
    """One-line warnings about a tracked path the robot could not drive as given."""
    departure = summary["reference_departure_m"]
    if departure <= DEPARTURE_WARNING_M:
        return []
    return [
        f"{path}: the path turns tighter than the robot can; its reference departs from it by "
        f"up to {departure * 100:.1f} cm, and the robot stayed within "
        f"{summary['max_from_path_m'] * 100:.1f} cm of it"
    ]


def format_track(summary: dict[str, Any]) -> str:
    lines = [
        f"lateral error   RMS {summary['rms_lateral_m'] * 100:.3f} cm, "
        f"max {summary['max_lateral_m'] * 100:.3f} cm",
        f"heading error   RMS {summary['rms_heading_deg']:.3f} deg, "
        f"max {summary['max_heading_deg']:.3f} deg after 2 s, "
        f"{summary['max_heading_deg_all']:.3f} deg over the run",
        f"control step    median {summary['step_us_median']:.1f} us, "
        f"p99 {summary['step_us_p99']:.1f} us (solver {summary['solve_us_median']:.1f} us); "
        f"{summary['realtime_factor']:.0f}x real time",
        f"limits          {summary['infeasible_steps']} infeasible steps, "
        f"{summary['constraint_violations']} constraint violations, "
        f"{summary['duration_s']:.2f} s simulated",
    ]
    lines.append(
        f"path            the robot stayed within {summary['max_from_path_m'] * 100:.2f} cm of "
        f"the path given; its reference departs from it by up to "
        f"{summary['reference_departure_m'] * 100:.2f} cm (turning limits)"
    )
    if "recovery_s" in summary:
        recovery = summary["recovery_s"]
        lines.append(
            "offset start    "
            + (
                f"recovered under 1 cm in {recovery:.2f} s"
                if recovery is not None
                else "never stayed under 1 cm"
            )
            + f", overshoot {summary['overshoot_m'] * 100:.3f} cm"
        )
    return "\n".join(lines)


def session_recordings(folder: Path) -> list[Path]:
    """The recording files of a session folder, sorted by name."""
    if not folder.is_dir():
        raise ConfigError(f"{folder}: not a session folder")
    files = sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and not p.name.startswith(".") and p.suffix.lower() not in _NOT_RECORDINGS
    )
    if not files:
        raise ConfigError(f"{folder}: no recording in this session folder")
    return files


def run_session(
    folder: Path | None = None,
    *,
    scenario: str = "field",
    compensator: str = "dob",
    n_components: int = 6,
    seed: int = 0,
) -> dict[str, Any]:
    """``studio run``: every take of a session through the whole chain.

    A take whose chain fails is reported with its error (one line) and the others go on; the
    command fails only when no take could be run.
    """
    folder = folder or DEFAULT_SESSION
    takes: list[dict[str, Any]] = []
    for path in session_recordings(folder):
        pipe = Pipeline.for_file(
            path, scenario=scenario, compensator=compensator, n_components=n_components, seed=seed
        )
        try:
            takes.append(pipe.report())
        except StudioError as exc:
            takes.append({"file": str(path), "error": str(exc)})
    if all("error" in t for t in takes):
        raise DataError(f"{folder}: no take could be run: {takes[0]['error']}")
    return {"session": str(folder), "takes": takes}


def format_run(report: dict[str, Any]) -> str:
    out = [f"session {report['session']}"]
    for take in report["takes"]:
        out.append("")
        out.append(f"== {Path(take['file']).name}")
        if "error" in take:
            out.append(f"   error: {take['error']}")
            continue
        fl, run, plan, sk = take["floor"], take["run"], take["plan"], take["skill"]
        demos = take["demonstrations"]
        height = f"{fl['height_m']:.3f} m" if fl["height_m"] is not None else "?"
        tilt = f"{fl['tilt_deg']:.1f} deg" if fl["tilt_deg"] is not None else "?"
        out += [
            f"   recording      {take['format']}, {take['frames']} frames, "
            f"{take['duration_s']:.1f} s, {take['bodies']} bodies",
            f"   cleaning       {take['cleaning']['spikes_removed']} spikes removed, "
            f"{take['cleaning']['samples_interpolated']} joint samples interpolated",
            f"   floor          {fl['method']}: sensor {height} high, tilted {tilt}"
            f"{'' if fl['ok'] else ' (NOT trustworthy)'}",
            f"   ground track   {take['ground_track']['length_m']:.2f} m walked",
            f"   demonstrations {len(demos)}: lengths "
            + ", ".join(f"{d['length_m']:.2f}" for d in demos)
            + " m",
            f"   skill          DMP+GMR, K = {sk['n_components']}, stiffness {sk['stiffness']:g},"
            f" {sk['scaling']} forcing term",
            f"   learned path   {plan['length_m']:.2f} m from ({plan['start_xy'][0]:.2f}, "
            f"{plan['start_xy'][1]:.2f}) to ({plan['goal_xy'][0]:.2f}, {plan['goal_xy'][1]:.2f}),"
            f" band up to {plan['band_max_m'] * 100:.1f} cm (1 sigma)",
            f"   tracked run    {run['scenario']} scenario, {run['compensator']} compensator: "
            f"lateral RMS {run['rms_lateral_m'] * 100:.2f} cm, max "
            f"{run['max_lateral_m'] * 100:.2f} cm; heading max {run['max_heading_deg']:.2f} deg; "
            f"step {run['step_us_median']:.0f} us, {run['realtime_factor']:.0f}x real time",
            f"                  robot at most {run['max_from_path_m'] * 100:.2f} cm from "
            "the learned path (the reference is smoothed to the robot's turning limits)",
            "   stage seconds  "
            + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in take["seconds"].items()),
        ]
    return "\n".join(out)
