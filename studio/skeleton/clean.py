"""Cleaning a :class:`~studio.skeleton.model.Recording` into one body on a uniform clock.

The steps, in the order :func:`clean_recording` runs them, each recorded in the
:class:`CleaningReport` with what it changed (nothing is dropped silently):

1. **stitch** — bodies whose tracks do not overlap in time are chained into one person when the
   SpineBase at the start of the later one lies within a velocity gate of the end of the earlier
   one (Kinect hands out a new tracking id after every loss of track).
2. **choose** — the demonstrator is the chain with the largest summed temporal variance of x, y
   and z over its joints (the NTU RGB+D rule: furniture "ghost" bodies barely move), unless the
   caller names a body id.
3. **confidence** — MISSING joints are gaps; INFERRED joints are gaps too unless
   ``inferred_as_gap=False`` (Kinect infers occluded hands and feet with errors of several cm).
4. **spikes** — a Hampel filter (running median ± k scaled MADs, with a floor in metres) turns
   isolated outliers into gaps.
5. **resample** — linear interpolation by time stamp onto ``t0 + k / rate_hz``; a gap between two
   good samples no longer than ``max_gap_s`` is filled, a longer one (and the edges before the
   first/after the last good sample) is flagged and left NaN.
6. **smooth** — a Savitzky–Golay filter on each contiguous run (see :func:`savgol_runs` for why
   this filter).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.signal import savgol_filter

from studio.errors import ConfigError, DataError
from studio.skeleton.model import (
    JOINT_INDEX,
    JOINT_NAMES,
    N_JOINTS,
    BodyTrack,
    Confidence,
    Recording,
    Source,
)

_SPINE_BASE = JOINT_INDEX["SpineBase"]

#: Scale factor from a median absolute deviation to a Gaussian standard deviation.
MAD_TO_SIGMA = 1.4826
#: Hard cap on the frames of the uniform clock (2**22: 38.8 h at 30 Hz); the readers already
#: refuse recordings spanning more than 24 h.
MAX_CLOCK_FRAMES = 2**22
#: The uniform clock may hold at most this many times the input frames (plus a margin for short
#: recordings): more means the time stamps are mostly one enormous gap, i.e. corrupt.
MAX_CLOCK_RATIO = 20
#: Tolerance (s) for comparing a clock time with an input time stamp. Times are compared
#: relative to the first stamp, so it need only cover the rounding of stamps stored as epoch
#: seconds (2.4e-7 s at 1.7e9 s) or converted from ms/µs.
TIME_TOL_S = 1e-6


@dataclass(frozen=True)
class CleanOptions:
    """Parameters of :func:`clean_recording` (SI units).

    Attributes
    ----------
    body
        Tracking id of the demonstrator; ``None`` picks the chain with the largest variance.
        With stitching on, the whole chain that contains this id is used.
    stitch
        Chain bodies across id changes.
    stitch_max_gap_s
        Longest time between the end of one id and the start of the next that may be stitched.
    stitch_max_speed_m_s
        Velocity gate: the SpineBase may have moved at most ``speed * gap + stitch_tolerance_m``.
        3 m/s is a brisk walk to a jog; a re-acquired person cannot be faster.
    stitch_tolerance_m
        Added to the gate for jitter and the different joint fits of a new track.
    inferred_as_gap
        Treat INFERRED joints as gaps (default) or keep them as data.
    inferred_in_long_gaps
        Where a gap is too long to fill but INFERRED samples exist, use them rather than NaN
        (a joint that a reader derives, such as BVH's SpineShoulder, is always INFERRED).
    max_gap_s
        Gaps up to this long are interpolated, longer ones flagged and left NaN. 0.5 s is about
        one gait step: linear interpolation of a joint over it errs by a few cm at most.
    spike_window
        Hampel window in samples (odd). 7 samples at 30 Hz is 0.23 s, shorter than any deliberate
        movement reversal, so the running median follows real motion.
    spike_k
        Hampel threshold in scaled MADs.
    spike_min_m
        Floor of the Hampel threshold: on a still person the MAD is 1 mm, and 3 MADs would flag
        ordinary jitter; real spikes are 44 to 67 mm, so 30 mm separates the two.
    smooth_window_s
        Savitzky–Golay window length (seconds); 0 disables smoothing.
    smooth_polyorder
        Savitzky–Golay polynomial order.
    rate_hz
        Output clock rate.
    """

    body: str | None = None
    stitch: bool = True
    stitch_max_gap_s: float = 1.5
    stitch_max_speed_m_s: float = 3.0
    stitch_tolerance_m: float = 0.25
    inferred_as_gap: bool = True
    inferred_in_long_gaps: bool = True
    max_gap_s: float = 0.5
    spike_window: int = 7
    spike_k: float = 3.0
    spike_min_m: float = 0.03
    smooth_window_s: float = 0.3
    smooth_polyorder: int = 2
    rate_hz: float = 30.0

    def __post_init__(self) -> None:
        positive = {
            "stitch_max_speed_m_s": self.stitch_max_speed_m_s,
            "spike_k": self.spike_k,
            "rate_hz": self.rate_hz,
        }
        for name, value in positive.items():
            if not np.isfinite(value) or value <= 0:
                raise ConfigError(f"clean option {name} must be > 0, got {value}")
        non_negative = {
            "stitch_max_gap_s": self.stitch_max_gap_s,
            "stitch_tolerance_m": self.stitch_tolerance_m,
            "max_gap_s": self.max_gap_s,
            "spike_min_m": self.spike_min_m,
            "smooth_window_s": self.smooth_window_s,
        }
        for name, value in non_negative.items():
            if not np.isfinite(value) or value < 0:
                raise ConfigError(f"clean option {name} must be >= 0, got {value}")
        if self.spike_window < 3 or self.spike_window % 2 == 0:
            raise ConfigError(
                f"clean option spike_window must be odd and >= 3, got {self.spike_window}"
            )
        if not 0 <= self.smooth_polyorder <= 5:
            raise ConfigError(
                f"clean option smooth_polyorder must be 0..5, got {self.smooth_polyorder}"
            )


@dataclass(frozen=True)
class LongGap:
    """A flagged gap: ``joint`` had no usable data from ``start_s`` to ``end_s`` (inclusive)."""

    joint: str
    start_s: float
    end_s: float

    def as_dict(self) -> dict[str, object]:
        return {"joint": self.joint, "start_s": self.start_s, "end_s": self.end_s}


@dataclass(frozen=True)
class CleaningStep:
    """One step of the cleaning and what it changed (``counts`` are plain numbers)."""

    name: str
    summary: str
    counts: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "summary": self.summary, "counts": dict(self.counts)}


@dataclass(frozen=True)
class CleaningReport:
    """What :func:`clean_recording` did, step by step.

    Attributes
    ----------
    steps
        The steps in order (stitch, choose, confidence, spikes, resample, smooth).
    body_ids
        Ids of the bodies that make up the chosen demonstrator, in time order.
    chains
        Every chain found (tuples of ids); chains with more than one id were merged.
    long_gaps
        Every flagged gap on the output clock.
    """

    steps: tuple[CleaningStep, ...]
    body_ids: tuple[str, ...]
    chains: tuple[tuple[str, ...], ...]
    long_gaps: tuple[LongGap, ...]

    def step(self, name: str) -> CleaningStep:
        """The step called ``name``; ``KeyError`` otherwise."""
        for s in self.steps:
            if s.name == name:
                return s
        raise KeyError(f"no cleaning step {name!r}; steps are {[s.name for s in self.steps]}")

    @property
    def bodies_merged(self) -> int:
        """Number of ids joined onto another id (sum over chains of ``len(chain) - 1``)."""
        return sum(len(c) - 1 for c in self.chains)

    @property
    def spikes_removed(self) -> int:
        return int(self.step("spikes").counts["samples"])

    @property
    def samples_interpolated(self) -> int:
        """Output joint samples filled by interpolation across a short gap."""
        return int(self.step("resample").counts["samples_filled"])

    @property
    def frames_interpolated(self) -> int:
        """Output frames in which at least one joint was filled."""
        return int(self.step("resample").counts["frames_filled"])

    def as_dict(self) -> dict[str, object]:
        return {
            "steps": [s.as_dict() for s in self.steps],
            "body_ids": list(self.body_ids),
            "chains": [list(c) for c in self.chains],
            "long_gaps": [g.as_dict() for g in self.long_gaps],
        }

    def format(self) -> str:
        """One line per step, human-readable."""
        return "\n".join(f"{s.name}: {s.summary}" for s in self.steps)


@dataclass(frozen=True)
class Skeleton:
    """One cleaned body on a uniform clock, in the recording's sensor frame.

    Attributes
    ----------
    times
        ``(T,)`` float64 seconds, uniform at ``rate_hz``.
    positions
        ``(T, 25, 3)`` float64 metres; NaN inside flagged (long) gaps.
    confidence
        ``(T, 25)`` uint8 :class:`Confidence`: the nearest input sample's state on data, INFERRED
        where a short gap was filled, MISSING in long gaps.
    gap_mask
        ``(T, 25)`` bool, True where the input had no usable sample (filled or not).
    long_gap_mask
        ``(T, 25)`` bool, True where the gap was too long to fill (positions are NaN there).
    rate_hz
        Clock rate.
    body_ids
        The input ids this body was stitched from.
    source
        Provenance of the recording.
    """

    times: np.ndarray
    positions: np.ndarray
    confidence: np.ndarray
    gap_mask: np.ndarray
    long_gap_mask: np.ndarray
    rate_hz: float
    body_ids: tuple[str, ...] = ()
    source: Source | None = None

    def __post_init__(self) -> None:
        t = self.times.shape[0]
        if self.times.ndim != 1 or self.positions.shape != (t, N_JOINTS, 3):
            raise DataError(
                f"skeleton positions must be (T, {N_JOINTS}, 3), got {self.positions.shape}"
            )
        for name in ("confidence", "gap_mask", "long_gap_mask"):
            if getattr(self, name).shape != (t, N_JOINTS):
                raise DataError(
                    f"skeleton {name} must be ({t}, {N_JOINTS}), got {getattr(self, name).shape}"
                )

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.times[-1] - self.times[0]) if self.n_frames > 1 else 0.0

    @property
    def filled_mask(self) -> np.ndarray:
        """``(T, 25)`` bool: samples filled by interpolation."""
        return self.gap_mask & ~self.long_gap_mask

    def joint(self, name: str) -> np.ndarray:
        """``(T, 3)`` positions of the joint called ``name``."""
        if name not in JOINT_INDEX:
            raise ConfigError(f"unknown joint {name!r}; joints are {list(JOINT_NAMES)}")
        return self.positions[:, JOINT_INDEX[name]]


# ---------------------------------------------------------------------------------------------
# Body choice and stitching
# ---------------------------------------------------------------------------------------------


def _anchor(body: BodyTrack) -> np.ndarray:
    """``(T, 3)`` SpineBase, or the mean of the finite joints where SpineBase is missing."""
    anchor = body.positions[:, _SPINE_BASE].copy()
    bad = ~np.isfinite(anchor).all(axis=1)
    if bad.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            anchor[bad] = np.nanmean(body.positions[bad], axis=1)
    return anchor


def stitch_chains(
    recording: Recording,
    *,
    max_gap_s: float = 1.5,
    max_speed_m_s: float = 3.0,
    tolerance_m: float = 0.25,
) -> list[list[int]]:
    """Group the recording's bodies into chains of one person each.

    Bodies are taken in order of first appearance. A body B joins the chain C whose last frame
    ends before B's first frame, within ``max_gap_s``, and whose SpineBase ``p_C`` at its end is
    nearest to B's first SpineBase ``p_B``, provided the velocity gate holds::

        |p_B - p_C| <= max_speed_m_s * (t_B - t_C) + tolerance_m

    Bodies that overlap a chain in time are never joined to it (two people at once).

    Returns
    -------
    list of list of int
        Indices into ``recording.bodies``, each chain in time order.
    """
    times = recording.times
    spans: list[tuple[int, int, int]] = []  # (first, last, index)
    for i, body in enumerate(recording.bodies):
        present = np.flatnonzero(body.present)
        if present.size:
            spans.append((int(present[0]), int(present[-1]), i))
    spans.sort()
    anchors = [_anchor(b) for b in recording.bodies]
    chains: list[list[int]] = []
    chain_end: list[int] = []  # last frame of each chain
    for first, last, i in spans:
        best, best_dist = -1, np.inf
        start_point = anchors[i][first]
        for c, end in enumerate(chain_end):
            if end >= first:
                continue
            gap = float(times[first] - times[end])
            if gap > max_gap_s:
                continue
            end_point = anchors[chains[c][-1]][end]
            dist = float(np.linalg.norm(start_point - end_point))
            if not np.isfinite(dist) or dist > max_speed_m_s * gap + tolerance_m:
                continue
            if dist < best_dist:
                best, best_dist = c, dist
        if best >= 0:
            chains[best].append(i)
            chain_end[best] = last
        else:
            chains.append([i])
            chain_end.append(last)
    return chains


def _merge(recording: Recording, chain: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """``(T, 25, 3)`` positions and ``(T, 25)`` confidence of a chain (bodies do not overlap)."""
    t = recording.n_frames
    pos = np.full((t, N_JOINTS, 3), np.nan)
    conf = np.zeros((t, N_JOINTS), dtype=np.uint8)
    for i in chain:
        body = recording.bodies[i]
        present = body.present
        pos[present] = body.positions[present]
        conf[present] = body.confidence[present]
    return pos, conf


def motion_variance(positions: np.ndarray) -> float:
    """NTU RGB+D's main-actor score: summed temporal variance of x, y and z over all joints.

    .. math:: s = \\sum_{j} \\sum_{a \\in \\{x,y,z\\}} \\operatorname{Var}_t\\, p_{t,j,a}

    Parameters
    ----------
    positions
        ``(T, 25, 3)`` metres, NaN where absent.

    Returns
    -------
    float
        m²; 0 for a body seen in fewer than two frames.
    """
    finite = np.isfinite(positions)
    counts = finite.sum(axis=0)
    if counts.max(initial=0) < 2:
        return 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        var = np.nanvar(positions, axis=0)
    return float(np.nansum(np.where(counts >= 2, var, 0.0)))


# ---------------------------------------------------------------------------------------------
# Numerical steps (pure functions on arrays)
# ---------------------------------------------------------------------------------------------


def hampel_spikes(
    positions: np.ndarray, *, window: int = 7, k: float = 3.0, min_m: float = 0.03
) -> np.ndarray:
    """Spike mask of a 3-D Hampel filter on the residual from a running median, along time.

    With ``m_t`` the coordinate-wise median of the ``window`` samples centred on ``t`` (NaN
    ignored), the residual ``r_t = |p_t - m_t|`` and its local scale
    ``S_t = 1.4826 · median_{u in window(t)} r_u`` (where the ends cut a window short, the
    median is taken of its samples moved to t along their median velocity, so that it does not
    lag a moving joint)::

        spike  <=>  r_t > max(k · S_t, min_m)

    Scaling by the MAD of the *residuals* rather than of the raw values matters for moving
    joints: a walking foot covers 4 cm a frame, so the raw values spread over 25 cm in a window
    and a plain Hampel filter would miss a 6 cm spike, while the running median of a straight
    run leaves residuals of jitter size. Curved fast motion (a waving hand) raises the residuals
    and with them the threshold; the floor ``min_m`` keeps jitter on a still joint unflagged.

    Parameters
    ----------
    positions
        ``(T, J, 3)`` metres, NaN for gaps.
    window, k, min_m
        Window length in samples (odd), threshold in scaled MADs, threshold floor in metres.

    Returns
    -------
    numpy.ndarray
        ``(T, J)`` bool, True on spikes (never on NaN samples).
    """
    t = positions.shape[0]
    if t < 3:
        return np.zeros(positions.shape[:2], dtype=bool)
    w = min(window, t if t % 2 else t - 1)
    half = w // 2
    padded = np.pad(positions, ((half, half), (0, 0), (0, 0)), constant_values=np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(sliding_window_view(padded, w, axis=0), axis=-1)  # (T, J, 3)
        # The first and last ``half`` windows are cut short by the ends, so their plain median
        # lags a moving joint by up to half a window (at 1 m/s, 33 mm a frame: a false spike at
        # the end of a walk). There each sample is first moved to t along the window's median
        # velocity (median of its frame-to-frame steps): p_u + (t − u)·v, whose median is the
        # position on a straight run, and a spike (one sample, two steps) moves neither.
        for row in sorted({*range(min(half, t)), *range(max(t - half, 0), t)}):
            lo, hi = max(0, row - half), min(t, row + half + 1)
            win = positions[lo:hi]
            v = np.nan_to_num(np.nanmedian(np.diff(win, axis=0), axis=0)) if hi - lo > 1 else 0.0
            moved = win + (row - np.arange(lo, hi))[:, None, None] * v
            med[row] = np.nanmedian(moved, axis=0)
        resid = np.linalg.norm(positions - med, axis=-1)  # (T, J)
        rpad = np.pad(resid, ((half, half), (0, 0)), constant_values=np.nan)
        scale = MAD_TO_SIGMA * np.nanmedian(sliding_window_view(rpad, w, axis=0), axis=-1)
    thr = np.maximum(k * np.nan_to_num(scale, nan=0.0), min_m)
    return np.isfinite(resid) & (resid > thr)


@dataclass(frozen=True)
class Resampled:
    """Result of :func:`resample_joints` (shapes for T output samples and J joints)."""

    times: np.ndarray  #: (T,) uniform clock, seconds
    positions: np.ndarray  #: (T, J, 3), NaN in long gaps
    gap_mask: np.ndarray  #: (T, J) sample lies in an input gap
    long_gap_mask: np.ndarray  #: (T, J) gap too long to fill
    nearest: np.ndarray  #: (T,) index of the nearest input frame


def clock_frames(times: np.ndarray, rate_hz: float) -> float:
    """Number of samples of :func:`uniform_clock` (a float: may be huge or not finite)."""
    span = float(times[-1] - times[0])
    return float(np.floor((span + TIME_TOL_S) * rate_hz)) + 1.0


def uniform_clock(
    times: np.ndarray, rate_hz: float, *, max_frames: int = MAX_CLOCK_FRAMES
) -> np.ndarray:
    """``t_k = t_0 + k / rate_hz`` for every ``k`` with ``t_k <= t_end`` (``(T,)`` seconds).

    ``t_end`` is taken with a tolerance of :data:`TIME_TOL_S`, so the count does not depend on
    the size of ``t_0`` (epoch seconds round the span).

    Raises
    ------
    DataError
        When the clock would have more than ``max_frames`` samples (or the span is not finite).
    """
    n = clock_frames(times, rate_hz)
    if not n <= max_frames:
        raise DataError(
            f"a {rate_hz:g} Hz clock over {float(times[-1] - times[0]):.6g} s would have "
            f"{n:.6g} frames; the limit is {max_frames} (corrupt time stamps?)"
        )
    return times[0] + np.arange(int(n)) / rate_hz


def resample_joints(
    times: np.ndarray,
    positions: np.ndarray,
    usable: np.ndarray,
    *,
    rate_hz: float = 30.0,
    max_gap_s: float = 0.5,
) -> Resampled:
    """Resample joints onto a uniform clock by linear interpolation in time, filling short gaps.

    For an output time ``t`` between the usable input samples ``(t_a, p_a)`` and ``(t_b, p_b)``::

        p(t) = p_a + (t - t_a) / (t_b - t_a) · (p_b - p_a)

    The bracket is a *gap* when it skips unusable input frames or when ``t_b - t_a`` exceeds
    ``max(2.5 / rate_hz, 2.5 · median input step)`` (frames the recorder never wrote). A gap with
    ``t_b - t_a <= max_gap_s`` is filled, a longer one is flagged and left NaN, and so are output
    times before the first or after the last usable sample (no extrapolation).

    Parameters
    ----------
    times
        ``(N,)`` input seconds, strictly increasing.
    positions
        ``(N, J, 3)`` metres.
    usable
        ``(N, J)`` bool, samples to trust.
    rate_hz, max_gap_s
        Output rate (Hz) and the longest gap to fill (s).
    """
    out_t = uniform_clock(times, rate_hz)
    # Work on times relative to the first stamp with an absolute tolerance: with epoch seconds
    # a relative tolerance would be hours wide.
    rel = times - times[0]
    out_rel = np.arange(out_t.shape[0]) / rate_hz
    n_out, n_j = out_t.shape[0], positions.shape[1]
    out = np.full((n_out, n_j, 3), np.nan)
    gap = np.zeros((n_out, n_j), dtype=bool)
    long_gap = np.zeros((n_out, n_j), dtype=bool)
    steps = np.diff(times)
    median_step = float(np.median(steps)) if steps.size else 1.0 / rate_hz
    dropout_s = max(2.5 / rate_hz, 2.5 * median_step)
    frame_idx = np.arange(times.shape[0])
    for j in range(n_j):
        ok = usable[:, j]
        if not ok.any():
            gap[:, j] = long_gap[:, j] = True
            continue
        tv, pv, iv = rel[ok], positions[ok, j], frame_idx[ok]
        for a in range(3):
            out[:, j, a] = np.interp(out_rel, tv, pv[:, a])
        hi = np.clip(np.searchsorted(tv, out_rel, side="left"), 1, max(tv.size - 1, 1))
        lo = hi - 1
        if tv.size == 1:
            exact = np.abs(out_rel - tv[0]) <= TIME_TOL_S
            gap[~exact, j] = long_gap[~exact, j] = True
            out[~exact, j] = np.nan
            continue
        span = tv[hi] - tv[lo]
        skipped = (iv[hi] - iv[lo]) > 1
        on_sample = (np.abs(out_rel - tv[lo]) <= TIME_TOL_S) | (
            np.abs(out_rel - tv[hi]) <= TIME_TOL_S
        )
        is_gap = (skipped | (span > dropout_s)) & ~on_sample
        outside = (out_rel < tv[0] - TIME_TOL_S) | (out_rel > tv[-1] + TIME_TOL_S)
        is_long = (is_gap & (span > max_gap_s)) | outside
        gap[:, j] = is_gap | outside
        long_gap[:, j] = is_long
    out[long_gap] = np.nan
    nearest = np.clip(np.searchsorted(rel, out_rel), 0, rel.shape[0] - 1)
    left = np.clip(nearest - 1, 0, None)
    use_left = np.abs(rel[left] - out_rel) <= np.abs(rel[nearest] - out_rel)
    nearest = np.where(use_left, left, nearest)
    return Resampled(out_t, out, gap, long_gap, nearest)


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open ``[start, stop)`` runs of True in a 1-D bool array."""
    padded = np.concatenate(([False], mask, [False]))
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def savgol_runs(positions: np.ndarray, *, window: int, polyorder: int = 2) -> np.ndarray:
    """Savitzky–Golay smoothing of every contiguous finite run of each joint.

    Savitzky & Golay (1964, Anal. Chem. 36:1627) fit a polynomial of order ``polyorder`` by least
    squares to each window of ``window`` samples and keep its value at the centre, i.e. a fixed
    FIR filter ``y_t = Σ_k c_k x_{t+k}``. Why this filter here: it is zero-phase, so a walking
    track is not delayed (a causal One-Euro or Kalman filter lags the CoG by its time constant,
    which biases the ground track along the walking direction), and it keeps the curvature of
    turns better than a moving average of the same width. With ``polyorder=2`` its -3 dB cut-off
    is about ``(n+1) / (3.2 M - 4.6) · f_s / 2`` (Schafer 2011, IEEE SPM 28(4):111), for
    ``M = (window-1)/2``: 9 samples at 30 Hz give about 5.5 Hz, above the 1.5 to 2.5 Hz of gait,
    below Kinect's frame-to-frame jitter. Runs shorter than the window use the largest odd window
    that fits; runs too short for any are left as they are.

    Parameters
    ----------
    positions
        ``(T, J, 3)`` on a uniform clock, NaN in gaps.
    window, polyorder
        Window length in samples (odd) and polynomial order.

    Returns
    -------
    numpy.ndarray
        ``(T, J, 3)`` smoothed copy.
    """
    out = positions.copy()
    finite = np.isfinite(positions).all(axis=2)
    for j in range(positions.shape[1]):
        for a, b in true_runs(finite[:, j]):
            n = b - a
            w = min(window, n if n % 2 else n - 1)
            if w <= polyorder:
                continue
            out[a:b, j] = savgol_filter(positions[a:b, j], w, polyorder, axis=0, mode="interp")
    return out


def _long_gaps(times: np.ndarray, long_gap: np.ndarray) -> tuple[LongGap, ...]:
    gaps = []
    for j in range(long_gap.shape[1]):
        for a, b in true_runs(long_gap[:, j]):
            gaps.append(LongGap(JOINT_NAMES[j], float(times[a]), float(times[b - 1])))
    gaps.sort(key=lambda g: (g.start_s, g.joint))
    return tuple(gaps)


# ---------------------------------------------------------------------------------------------
# The whole cleaning
# ---------------------------------------------------------------------------------------------


def clean_recording(
    recording: Recording, options: CleanOptions | None = None, **overrides: object
) -> tuple[Skeleton, CleaningReport]:
    """Clean a recording into one body on a uniform clock (steps in the module docstring).

    Parameters
    ----------
    recording
        Any reader's output.
    options
        :class:`CleanOptions`; keyword ``overrides`` replace single fields
        (``clean_recording(rec, body="72057594037928243")``).

    Returns
    -------
    (Skeleton, CleaningReport)

    Raises
    ------
    DataError
        No body, too few frames, the chosen body never appears, or a uniform clock that would
        exceed :data:`MAX_CLOCK_RATIO` × the input frames (+100) or :data:`MAX_CLOCK_FRAMES`
        (a huge gap in the time stamps). Messages name ``recording.source.file``.
    ConfigError
        An option is out of range, or ``body`` names no body of the recording.
    """
    opts = options or CleanOptions()
    if overrides:
        try:
            opts = CleanOptions(**{**opts.__dict__, **overrides})
        except TypeError as exc:
            raise ConfigError(f"unknown clean option: {exc}") from None
    name = recording.source.file
    if recording.n_frames < 2:
        raise DataError(f"recording {name} has {recording.n_frames} frame(s); need 2")
    times = np.asarray(recording.times, dtype=np.float64)
    if not np.isfinite(times).all() or (np.diff(times) <= 0).any():
        raise DataError(f"recording {name}: times must be finite and strictly increasing")
    n_clock = clock_frames(times, opts.rate_hz)
    limit = min(MAX_CLOCK_FRAMES, MAX_CLOCK_RATIO * recording.n_frames + 100)
    if not n_clock <= limit:
        k = int(np.argmax(np.diff(times)))
        raise DataError(
            f"recording {name}: {recording.n_frames} frames over "
            f"{float(times[-1] - times[0]):.6g} s would become {n_clock:.6g} frames at "
            f"{opts.rate_hz:g} Hz, more than {limit} ({MAX_CLOCK_RATIO}× the input, at most "
            f"{MAX_CLOCK_FRAMES}); the largest gap is {float(times[k + 1] - times[k]):.6g} s "
            f"after t = {float(times[k]):.6g} s (corrupt time stamps? otherwise split the "
            "recording or lower rate_hz)"
        )
    if n_clock < 2:
        raise DataError(
            f"recording {name}: {recording.n_frames} frames within "
            f"{float(times[-1] - times[0]):.6g} s, less than one frame at {opts.rate_hz:g} Hz"
        )
    bodies = [b for b in recording.bodies if b.present.any()]
    if not bodies:
        raise DataError(f"recording {name} has no body in any frame")
    steps: list[CleaningStep] = []
    ids = [b.body_id for b in recording.bodies]

    # 1. stitch
    if opts.stitch:
        chains = stitch_chains(
            recording,
            max_gap_s=opts.stitch_max_gap_s,
            max_speed_m_s=opts.stitch_max_speed_m_s,
            tolerance_m=opts.stitch_tolerance_m,
        )
    else:
        chains = [[i] for i, b in enumerate(recording.bodies) if b.present.any()]
    merged = [c for c in chains if len(c) > 1]
    steps.append(
        CleaningStep(
            "stitch",
            f"{len(bodies)} bodies in {len(chains)} chains; {sum(len(c) - 1 for c in merged)} "
            f"id changes stitched"
            + (": " + "; ".join("+".join(ids[i] for i in c) for c in merged) if merged else ""),
            {
                "bodies": len(bodies),
                "chains": len(chains),
                "merged": sum(len(c) - 1 for c in merged),
            },
        )
    )

    # 2. choose
    scores = [motion_variance(_merge(recording, c)[0]) for c in chains]
    if opts.body is not None:
        picked = [k for k, c in enumerate(chains) if any(ids[i] == opts.body for i in c)]
        if not picked:
            raise ConfigError(f"no body {opts.body!r} in the recording; bodies are {ids}")
        chosen = picked[0]
        how = f"body {opts.body} chosen by the caller"
    else:
        chosen = int(np.argmax(scores))
        how = "largest summed x, y, z variance (NTU rule)"
    chain = chains[chosen]
    pos, conf = _merge(recording, chain)
    steps.append(
        CleaningStep(
            "choose",
            f"demonstrator {'+'.join(ids[i] for i in chain)} ({how}; variance "
            f"{scores[chosen]:.3f} m²); {len(chains) - 1} other chain(s) ignored",
            {"chains_ignored": len(chains) - 1, "variance_m2": scores[chosen]},
        )
    )

    # 3. confidence -> gaps
    present = np.isfinite(pos).all(axis=2)
    usable = present & (conf >= Confidence.TRACKED)
    if not opts.inferred_as_gap:
        usable |= present & (conf == Confidence.INFERRED)
    n_frames_body = int(present.any(axis=1).sum())
    n_inferred = int((present & (conf == Confidence.INFERRED)).sum())
    body_frames = present.any(axis=1)[:, None]
    n_missing = int((body_frames & (~present | (conf == Confidence.MISSING))).sum())
    steps.append(
        CleaningStep(
            "confidence",
            f"{n_inferred} inferred joint samples "
            f"{'treated as gaps' if opts.inferred_as_gap else 'kept'}"
            f", {n_missing} missing; {recording.n_frames - n_frames_body} of "
            f"{recording.n_frames} frames without the body",
            {
                "inferred": n_inferred,
                "inferred_as_gap": int(opts.inferred_as_gap),
                "missing": n_missing,
                "frames_without_body": recording.n_frames - n_frames_body,
            },
        )
    )

    # 4. spikes (on every sample with a value and a state above MISSING)
    candidates = present & (conf >= Confidence.INFERRED)
    masked = np.where(candidates[..., None], pos, np.nan)
    spikes = hampel_spikes(masked, window=opts.spike_window, k=opts.spike_k, min_m=opts.spike_min_m)
    usable &= ~spikes
    inferred_ok = candidates & (conf == Confidence.INFERRED) & ~spikes & ~usable
    per_joint = spikes.sum(axis=0)
    worst = ", ".join(
        f"{JOINT_NAMES[j]} {per_joint[j]}" for j in np.argsort(-per_joint)[:3] if per_joint[j]
    )
    steps.append(
        CleaningStep(
            "spikes",
            f"{int(spikes.sum())} spike samples removed (Hampel, window {opts.spike_window}, "
            f"k {opts.spike_k}, floor {opts.spike_min_m * 1000:.0f} mm)"
            + (f": {worst}" if worst else ""),
            {"samples": int(spikes.sum()), "frames": int(spikes.any(axis=1).sum())},
        )
    )
    if not usable.any():
        raise DataError(f"recording {name}: no usable joint sample after cleaning")

    # 5. resample + gaps
    res = resample_joints(
        recording.times, pos, usable, rate_hz=opts.rate_hz, max_gap_s=opts.max_gap_s
    )
    positions, long_gap = res.positions, res.long_gap_mask
    kept_inferred = np.zeros_like(long_gap)
    if opts.inferred_in_long_gaps and inferred_ok.any() and long_gap.any():
        alt = resample_joints(
            recording.times,
            pos,
            usable | inferred_ok,
            rate_hz=opts.rate_hz,
            max_gap_s=opts.max_gap_s,
        )
        kept_inferred = long_gap & ~alt.long_gap_mask
        positions = np.where(kept_inferred[..., None], alt.positions, positions)
        long_gap = long_gap & ~kept_inferred
    filled = res.gap_mask & ~long_gap
    gaps = _long_gaps(res.times, long_gap)
    steps.append(
        CleaningStep(
            "resample",
            f"{recording.n_frames} frames -> {res.times.shape[0]} at {opts.rate_hz:g} Hz; "
            f"{int(filled.sum())} joint samples in {int(filled.any(axis=1).sum())} frames "
            f"interpolated (gaps <= {opts.max_gap_s:g} s), {int(kept_inferred.sum())} of them "
            f"from INFERRED samples inside longer gaps; {len(gaps)} longer gaps flagged "
            f"({int(long_gap.sum())} samples left NaN)",
            {
                "frames_in": recording.n_frames,
                "frames_out": int(res.times.shape[0]),
                "samples_filled": int(filled.sum()),
                "frames_filled": int(filled.any(axis=1).sum()),
                "samples_from_inferred": int(kept_inferred.sum()),
                "long_gaps": len(gaps),
                "samples_long_gap": int(long_gap.sum()),
            },
        )
    )

    # 6. smooth
    window = round(opts.smooth_window_s * opts.rate_hz)
    window += 1 - window % 2
    if opts.smooth_window_s > 0 and window > opts.smooth_polyorder + 1:
        out = savgol_runs(positions, window=window, polyorder=opts.smooth_polyorder)
        summary = (
            f"Savitzky–Golay, {window} samples ({window / opts.rate_hz:.2f} s), "
            f"order {opts.smooth_polyorder}"
        )
        change = np.nanmax(np.linalg.norm(out - positions, axis=-1), initial=0.0)
    else:
        out, window, change = positions, 0, 0.0
        summary = "off"
    steps.append(
        CleaningStep(
            "smooth",
            summary + (f"; largest change {change * 1000:.0f} mm" if window else ""),
            {"window": window, "max_change_m": float(change)},
        )
    )

    confidence = conf[res.nearest].copy()
    confidence[filled] = Confidence.INFERRED
    confidence[long_gap] = Confidence.MISSING
    skeleton = Skeleton(
        times=res.times,
        positions=out,
        confidence=confidence,
        gap_mask=res.gap_mask,
        long_gap_mask=long_gap,
        rate_hz=float(opts.rate_hz),
        body_ids=tuple(ids[i] for i in chain),
        source=recording.source,
    )
    report = CleaningReport(
        steps=tuple(steps),
        body_ids=skeleton.body_ids,
        chains=tuple(tuple(ids[i] for i in c) for c in chains),
        long_gaps=gaps,
    )
    return skeleton, report
