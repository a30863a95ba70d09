"""Human-movement recognition: frames labelled walking / standing / turning, takes split into walks.

Per-frame features (floor frame, uniform clock):

* CoG speed ``v = |d xy / dt|``, averaged over ``feature_window_s`` (0.5 s, about one stride of
  slow walking, so the ±2 cm stride sway does not modulate it);
* heading rate ``ω = dψ/dt`` of the facing direction ``ψ`` from the hip and shoulder lines,
  ``forward = lateral × z`` with
  ``lateral = (HipLeft - HipRight) + (ShoulderLeft - ShoulderRight)``;
* foot alternation: the signed distance of the left ankle ahead of the right along the facing
  direction, whose sign changes (with a ±``step_hysteresis_m`` dead band) count steps.

Labels, with hysteresis: *walking* from ``v > walk_on_m_s`` (0.30 m/s) until ``v < walk_off_m_s``
(0.15 m/s). Healthy adults walk at 0.8 to 1.5 m/s and even slow walking exceeds 0.4 m/s, while
postural sway, arm gestures and a squat move the CoG horizontally by well under 0.1 m/s. Not
walking: *turning* when ``|ω| > turn_rad_s`` (0.6 rad/s ≈ 35°/s; an about-turn on the spot takes
1 to 2 s, i.e. 1.5 to 3 rad/s, while a standing person's heading drifts by < 0.2 rad/s), else
*standing*. Runs shorter than their minimum duration are absorbed by a neighbour; a walk is
extended at both ends over the ramp-up/slow-down frames above ``rest_m_s``; a "walk" that covers
less than ``min_walk_m`` or has fewer than ``min_steps`` steps (one foot taking the lead, counted
with a ±8 cm dead band, well below the 25 to 40 cm lead of a walking step) becomes standing.

Demonstrations are the walk segments. When the operator walks back to the start between
demonstrations, those return walks go the other way: with ``returns="skip"`` the walks whose
displacement points against the direction most walks take along the walking axis (on a tie, the
first walk's) are left out (:func:`return_walks`). ``boundaries=[(start_s, end_s), ...]``
overrides all of this.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.ndimage import uniform_filter1d

from studio.errors import ConfigError, DataError
from studio.skeleton.clean import CleaningReport, CleanOptions, Skeleton, clean_recording, true_runs
from studio.skeleton.cog import Sex
from studio.skeleton.floor import FloorFit, FloorOptions, fit_floor
from studio.skeleton.model import JOINT_INDEX, Recording
from studio.skeleton.track import GroundTrack, ground_track, polyline_length

Activity = Literal["walking", "standing", "turning", "absent"]
#: Walks that end closer than this to where they started (m) are loops: neither way, so kept.
MIN_RETURN_DISPLACEMENT_M = 0.3
ACTIVITIES: tuple[str, ...] = ("walking", "standing", "turning", "absent")


@dataclass(frozen=True)
class SegmentOptions:
    """Thresholds of the activity labelling (see the module docstring for the reasons)."""

    walk_on_m_s: float = 0.30
    walk_off_m_s: float = 0.15
    rest_m_s: float = 0.06
    turn_rad_s: float = 0.6
    feature_window_s: float = 0.5
    min_walk_s: float = 1.0
    min_other_s: float = 0.4
    min_walk_m: float = 0.5
    min_steps: int = 2
    step_hysteresis_m: float = 0.08
    returns: Literal["skip", "keep"] = "skip"

    def __post_init__(self) -> None:
        if not 0 < self.walk_off_m_s < self.walk_on_m_s:
            raise ConfigError(
                "need 0 < walk_off_m_s < walk_on_m_s, "
                f"got {self.walk_off_m_s} and {self.walk_on_m_s}"
            )
        for name in ("rest_m_s", "turn_rad_s", "feature_window_s", "min_walk_s", "min_other_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"segment option {name} must be > 0, got {getattr(self, name)}")
        if self.returns not in ("skip", "keep"):
            raise ConfigError(f"returns must be 'skip' or 'keep', got {self.returns!r}")


@dataclass(frozen=True)
class Segment:
    """A stretch of one activity, in seconds on the recording's clock."""

    start_s: float
    end_s: float
    activity: str
    distance_m: float = 0.0
    steps: int = 0

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def as_dict(self) -> dict[str, object]:
        return {"start_s": self.start_s, "end_s": self.end_s, "activity": self.activity}


@dataclass(frozen=True)
class Features:
    """Per-frame features ``(T,)``: CoG speed (m/s), heading (rad), heading rate (rad/s), left
    ankle ahead of the right along the heading (m)."""

    speed: np.ndarray
    heading: np.ndarray
    heading_rate: np.ndarray
    foot_lead: np.ndarray


def _nan_smooth(x: np.ndarray, size: int) -> np.ndarray:
    """Moving average of ``size`` samples that ignores NaN (NaN where the input is NaN)."""
    if size <= 1:
        return x.copy()
    ok = np.isfinite(x)
    num = uniform_filter1d(np.where(ok, x, 0.0), size, mode="nearest")
    den = uniform_filter1d(ok.astype(float), size, mode="nearest")
    out = np.where(den > 0, num / np.maximum(den, 1e-12), np.nan)
    out[~ok] = np.nan
    return out


def frame_features(
    skeleton: Skeleton, floor: FloorFit, track: GroundTrack, *, window_s: float = 0.5
) -> Features:
    """Speed, heading, heading rate and foot lead per frame (equations in the module docstring)."""
    t = track.times
    n = t.shape[0]
    size = max(1, round(window_s * skeleton.rate_hz))
    if n < 2:
        nan = np.full(n, np.nan)
        return Features(nan, nan, nan, nan)
    vel = np.gradient(track.xy, t, axis=0)
    speed = _nan_smooth(np.linalg.norm(vel, axis=1), size)
    pf = floor.to_floor(skeleton.positions)
    lat = (pf[:, JOINT_INDEX["HipLeft"]] - pf[:, JOINT_INDEX["HipRight"]]) + (
        pf[:, JOINT_INDEX["ShoulderLeft"]] - pf[:, JOINT_INDEX["ShoulderRight"]]
    )
    fwd = np.column_stack([lat[:, 1], -lat[:, 0]])  # lateral × z, horizontal part
    heading = np.arctan2(fwd[:, 1], fwd[:, 0])
    ok = np.isfinite(heading)
    unwrapped = np.full(n, np.nan)
    if ok.sum() >= 2:
        unwrapped[ok] = np.unwrap(heading[ok])
        rate = np.full(n, np.nan)
        rate[ok] = np.gradient(unwrapped[ok], t[ok])
    else:
        rate = np.full(n, np.nan)
    rate = _nan_smooth(rate, size)
    ankle_d = pf[:, JOINT_INDEX["AnkleLeft"], :2] - pf[:, JOINT_INDEX["AnkleRight"], :2]
    unit = np.column_stack([np.cos(heading), np.sin(heading)])
    lead = np.einsum("ij,ij->i", ankle_d, unit)
    return Features(speed=speed, heading=unwrapped, heading_rate=rate, foot_lead=lead)


def count_steps(lead: np.ndarray, *, hysteresis_m: float = 0.08) -> int:
    """Steps: how often one foot takes the lead, i.e. ``lead`` ``(n,)`` enters ``> +h`` or
    ``< -h`` (``h = hysteresis_m``) from the other side or from the dead band at the start."""
    state, steps = 0, 0
    for v in lead[np.isfinite(lead)]:
        s = 1 if v > hysteresis_m else (-1 if v < -hysteresis_m else 0)
        if s and s != state:
            steps += 1
            state = s
    return steps


def _absorb_short(labels: np.ndarray, min_len: dict[str, int]) -> np.ndarray:
    """Relabel runs shorter than their minimum as the longer neighbouring run, shortest first.

    Ties go to the earlier run, and between two neighbours of equal length to the left one. A
    relabelled run merges with its neighbours of the new label, and the merged run is judged
    again. A heap of the short runs and a linked list of all runs make this
    ``O(T + R log R)`` for ``R`` runs (a scan per absorbed run was ``O(R T)``).
    """
    n = labels.size
    if n == 0:
        return labels.copy()
    change = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    start = [0, *change.tolist()]
    end = [*change.tolist(), n]
    label = [labels[a] for a in start]
    r = len(start)
    prev = list(range(-1, r - 1))
    nxt = [*range(1, r), -1]
    alive = [True] * r
    count = r

    def short(k: int) -> bool:
        return end[k] - start[k] < min_len.get(label[k], 1)

    heap = [(end[k] - start[k], start[k], k) for k in range(r) if short(k)]
    heapq.heapify(heap)
    while heap and count > 1:
        length, a, k = heapq.heappop(heap)
        if not alive[k] or start[k] != a or end[k] - start[k] != length:
            continue  # stale: the run was merged or has grown since
        left, right = prev[k], nxt[k]
        if right < 0 or (left >= 0 and end[left] - start[left] >= end[right] - start[right]):
            new = label[left]
        else:
            new = label[right]
        label[k] = new
        for other in (left, right):
            if other >= 0 and label[other] == new:
                # Merge ``other`` into ``k``.
                start[k], end[k] = min(start[k], start[other]), max(end[k], end[other])
                alive[other] = False
                count -= 1
                if other == left:
                    prev[k] = prev[other]
                    if prev[k] >= 0:
                        nxt[prev[k]] = k
                else:
                    nxt[k] = nxt[other]
                    if nxt[k] >= 0:
                        prev[nxt[k]] = k
        if short(k):
            heapq.heappush(heap, (end[k] - start[k], start[k], k))
    lab = labels.copy()
    for k in range(r):
        if alive[k]:
            lab[start[k] : end[k]] = label[k]
    return lab


def label_frames(
    times: np.ndarray, features: Features, options: SegmentOptions | None = None
) -> np.ndarray:
    """Activity per frame, ``(T,)`` array of str (see the module docstring for the rules)."""
    opts = options or SegmentOptions()
    n = times.shape[0]
    rate = 1.0 / float(np.median(np.diff(times))) if n > 1 else 30.0
    speed, omega = features.speed, features.heading_rate
    labels = np.empty(n, dtype=object)
    walking = False
    for i in range(n):
        v = speed[i]
        if not np.isfinite(v):
            labels[i] = "absent"
            walking = False
            continue
        walking = v > opts.walk_off_m_s if walking else v > opts.walk_on_m_s
        if walking:
            labels[i] = "walking"
        elif np.isfinite(omega[i]) and abs(omega[i]) > opts.turn_rad_s:
            labels[i] = "turning"
        else:
            labels[i] = "standing"
    min_len = {
        "walking": round(opts.min_walk_s * rate),
        "standing": round(opts.min_other_s * rate),
        "turning": round(opts.min_other_s * rate),
        "absent": 1,
    }
    labels = _absorb_short(labels, min_len)
    # Extend walks over their ramps: slow frames next to a walk still belong to it.
    for a, b in true_runs(labels == "walking"):
        i = a - 1
        while i >= 0 and labels[i] == "standing" and speed[i] > opts.rest_m_s:
            labels[i] = "walking"
            i -= 1
        i = b
        while i < n and labels[i] == "standing" and speed[i] > opts.rest_m_s:
            labels[i] = "walking"
            i += 1
    return labels


def segments_from_labels(
    times: np.ndarray,
    labels: np.ndarray,
    track: GroundTrack | None = None,
    features: Features | None = None,
    options: SegmentOptions | None = None,
) -> tuple[Segment, ...]:
    """Runs of equal labels as :class:`Segment` s; too short walks (distance, steps) -> standing."""
    opts = options or SegmentOptions()
    lab = labels.copy()
    if track is not None:
        for a, b in true_runs(lab == "walking"):
            xy = track.xy[a:b]
            dist = polyline_length(xy)
            steps = (
                count_steps(features.foot_lead[a:b], hysteresis_m=opts.step_hysteresis_m)
                if features
                else opts.min_steps
            )
            if dist < opts.min_walk_m or steps < opts.min_steps:
                lab[a:b] = "standing"
    out = []
    start = 0
    for i in range(1, lab.size + 1):
        if i == lab.size or lab[i] != lab[start]:
            dist, steps = 0.0, 0
            if track is not None:
                xy = track.xy[start:i]
                dist = polyline_length(xy)
            if features is not None:
                steps = count_steps(
                    features.foot_lead[start:i], hysteresis_m=opts.step_hysteresis_m
                )
            out.append(
                Segment(float(times[start]), float(times[i - 1]), str(lab[start]), dist, steps)
            )
            start = i
    return tuple(out)


def split_demonstrations(
    segments: tuple[Segment, ...] | list[Segment],
    track: GroundTrack,
    *,
    boundaries: list[tuple[float, float]] | None = None,
    returns: Literal["skip", "keep"] = "skip",
) -> tuple[Segment, ...]:
    """The demonstrations of a take: its walks, without the walks back (or the given boundaries).

    Parameters
    ----------
    segments
        From :func:`segments_from_labels`.
    track
        The ground track (for displacements).
    boundaries
        Operator override: ``[(start_s, end_s), ...]`` used as they are (checked against the
        recording's time range).
    returns
        ``"skip"``: leave out the walks :func:`return_walks` classifies as returns (against the
        direction most walks take along the walking axis); ``"keep"``: every walk.
    """
    t0, t1 = float(track.times[0]), float(track.times[-1])
    if boundaries is not None:
        out = []
        for k, (a, b) in enumerate(boundaries):
            if not (np.isfinite(a) and np.isfinite(b) and a < b):
                raise ConfigError(f"demonstration {k}: need start < end, got ({a}, {b})")
            if a < t0 - 1e-6 or b > t1 + 1e-6:
                raise ConfigError(
                    f"demonstration {k}: ({a}, {b}) s outside the recording {t0:.2f}..{t1:.2f} s"
                )
            _, xy = track.between(a, b)
            dist = polyline_length(xy)
            out.append(Segment(float(a), float(b), "walking", dist))
        return tuple(out)
    walks = [s for s in segments if s.activity == "walking"]
    if returns == "keep" or len(walks) < 2:
        return tuple(walks)
    disp = []
    for s in walks:
        _, xy = track.between(s.start_s, s.end_s)
        disp.append(xy[-1] - xy[0] if len(xy) > 1 else np.zeros(2))
    keep = return_walks(np.array(disp)) == 0
    return tuple(s for s, k in zip(walks, keep, strict=True) if k)


def return_walks(
    displacements: np.ndarray, *, min_m: float = MIN_RETURN_DISPLACEMENT_M
) -> np.ndarray:
    """Classify walks as demonstrations (0) or returns (1) by their displacements ``(n, 2)``.

    The walks that go somewhere (``|d_i| >= min_m``) define the walking axis ``a``, the
    principal eigenvector of ``Σ u_i u_iᵀ`` with ``u_i = d_i / |d_i|`` (sign-free, so walks
    there and back both align with it). Each such walk points with (``u_i · a > 0``) or against
    the axis; the direction taken by more walks is the demonstrated one, and on a tie the
    direction of the first walk. Walks in the other direction are returns. Walks shorter than
    ``min_m`` from start to end (closed loops) and walks across the axis (``|u_i · a| < 0.5``,
    i.e. more than 60° off it) cannot be told apart and count as demonstrations.

    Unlike the sign of the net displacement, this does not depend on how many returns the take
    holds: a take cut right after a return (there, back, there, back) has a net displacement of
    zero but still two demonstrations.
    """
    d = np.asarray(displacements, dtype=float).reshape(-1, 2)
    out = np.zeros(d.shape[0], dtype=int)
    norms = np.linalg.norm(d, axis=1)
    moving = np.flatnonzero(np.isfinite(norms) & (norms >= min_m))
    if moving.size < 2:
        return out
    u = d[moving] / norms[moving, None]
    _, vecs = np.linalg.eigh(u.T @ u)
    axis = vecs[:, -1]
    along = u @ axis
    sign = np.where(along >= 0.5, 1, np.where(along <= -0.5, -1, 0))
    n_pos, n_neg = int((sign > 0).sum()), int((sign < 0).sum())
    if n_pos == n_neg:
        first = sign[np.flatnonzero(sign)[0]] if (sign != 0).any() else 1
        dominant = int(first)
    else:
        dominant = 1 if n_pos > n_neg else -1
    out[moving[sign == -dominant]] = 1
    return out


def demonstration_tracks(
    track: GroundTrack, demonstrations: tuple[Segment, ...] | list[Segment]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """``[(times (n,), xy (n, 2)), ...]`` floor-frame ground track of each demonstration.

    Frames without a CoG inside a demonstration are left out (they are flagged in the cleaning
    report); times keep their true values, so a gap shows as a longer time step.
    """
    return [track.between(s.start_s, s.end_s) for s in demonstrations]


# ---------------------------------------------------------------------------------------------
# The whole chain
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Analysis:
    """Every intermediate result from a recording to its demonstrations."""

    skeleton: Skeleton
    report: CleaningReport
    floor: FloorFit
    track: GroundTrack
    features: Features
    labels: np.ndarray
    segments: tuple[Segment, ...]
    demonstrations: tuple[Segment, ...]
    notes: tuple[str, ...] = field(default_factory=tuple)

    def demonstration_tracks(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[(times (n,), xy (n, 2)), ...]`` in the floor frame, one per demonstration."""
        return demonstration_tracks(self.track, self.demonstrations)


def segment_take(
    skeleton: Skeleton,
    floor: FloorFit,
    track: GroundTrack,
    *,
    options: SegmentOptions | None = None,
    boundaries: list[tuple[float, float]] | None = None,
) -> tuple[Features, np.ndarray, tuple[Segment, ...], tuple[Segment, ...]]:
    """Features, labels, segments and demonstrations of a cleaned take."""
    opts = options or SegmentOptions()
    feats = frame_features(skeleton, floor, track, window_s=opts.feature_window_s)
    labels = label_frames(track.times, feats, opts)
    segs = segments_from_labels(track.times, labels, track, feats, opts)
    demos = split_demonstrations(segs, track, boundaries=boundaries, returns=opts.returns)
    return feats, labels, segs, demos


def analyse_recording(
    recording: Recording,
    *,
    clean: CleanOptions | None = None,
    floor: FloorOptions | None = None,
    segment: SegmentOptions | None = None,
    body: str | None = None,
    sensor_height_m: float | None = None,
    tilt_deg: float | None = None,
    floor_mode: Literal["auto", "fit", "given"] = "auto",
    sex: Sex = "male",
    boundaries: list[tuple[float, float]] | None = None,
) -> Analysis:
    """Recording → cleaned skeleton → floor → ground track → segments → demonstrations.

    ``body`` overrides ``clean.body``; ``sensor_height_m``/``tilt_deg``/``floor_mode`` go to
    :func:`~studio.skeleton.floor.fit_floor`; ``boundaries`` to :func:`split_demonstrations`.
    """
    copts = clean or CleanOptions()
    if body is not None:
        copts = CleanOptions(**{**copts.__dict__, "body": body})
    skeleton, report = clean_recording(recording, copts)
    fl = fit_floor(
        skeleton, sensor_height_m=sensor_height_m, tilt_deg=tilt_deg, mode=floor_mode, options=floor
    )
    track = ground_track(skeleton, fl, sex=sex)
    if not track.valid.any():
        raise DataError(f"{recording.source.file}: no frame with a centre of gravity")
    feats, labels, segs, demos = segment_take(
        skeleton, fl, track, options=segment, boundaries=boundaries
    )
    return Analysis(skeleton, report, fl, track, feats, labels, segs, demos)


def demonstrations_from_file(
    path: str | Path, **kwargs: object
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Read a recording file and return its demonstrations ``[(times (n,), xy (n, 2)), ...]``.

    Floor frame, metres and seconds; keyword arguments as for :func:`analyse_recording`.
    """
    from studio.skeleton.readers import read_recording

    return analyse_recording(read_recording(path), **kwargs).demonstration_tracks()  # type: ignore[arg-type]
