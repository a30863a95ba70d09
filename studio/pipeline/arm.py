"""The arm chain: a recording's right arm → Sawyer joint angles, valid frames only.

The one place where human arm angles become Sawyer joints (the system of the arm paper:
Ogenyi, Ju and Liu, "An Intuitive Robot Learning from Human Demonstration"; venue not
given in the project's notes). Two mappings:

``direct`` (the default, the arm paper's): each anatomical angle of :mod:`studio.skeleton.arm`
drives the Sawyer joint about the same axis. The robot stands where the demonstrator stands, facing
the same way (its base x forward, z up = the trunk frame). At q = 0 Sawyer's arm is straight along
its base x with the joint axes z, y, x, y, x, y, x (j0…j6), so that, joint by joint:

======  ======================  ==========================================================
joint   from                    why
======  ======================  ==========================================================
j0      az                      base yaw: the upper arm's azimuth about z (0 = forward)
j1      π/2 − el                shoulder pitch: Rz(q0)·Ry(q1)·x̂ = û, so el = π/2 (arm
                                horizontal) is q1 = 0, raised (el → π) is q1 → −π/2
j2      roll                    upper-arm roll about û; at q2 = 0 the elbow bends toward
                                the zero-roll direction r₀, as the human roll's zero
j3      −flexion                the elbow bends toward +ẑ′ = r₀ for q3 < 0 (Ry(q)x̂ turns
                                toward −ẑ for q > 0)
j4      twist                   forearm roll about f̂, same sense
j5      −wrist flexion          the wrist bends toward r₀'s side for q5 < 0, as j3
j6      hand roll               the flange's roll about ĥ; its zero is the robot's own
======  ======================  ==========================================================

With these, the robot's joint axes lie along the human's segments: the j2 axis along the upper
arm, j4 along the forearm, j6 along the hand (tested). The robot's posture is not the human's
exactly: Sawyer's links have lateral offsets a human arm lacks (the arm paper says so).

``ik``: the hand position relative to the shoulder, scaled from the human's arm length to
Sawyer's (0.400 + 0.400 + 0.1345 m shoulder to flange), placed relative to Sawyer's shoulder
(the j1 axis) and solved by damped least squares with the human elbow's swivel resolving the
redundancy (:meth:`~studio.robot.sawyer.SawyerModel.ik`), warm-started from the previous frame.
It reproduces where the hand goes rather than how each joint turns; it costs an IK per frame and
fails (the frame dropped as ``ik_failed``) where the scaled target is out of reach.

Validity (the arm paper's "only valid resolved joint angles"): the skeleton's reasons
(:data:`studio.skeleton.arm.REASONS`), then ``joint_limit`` (a q outside Sawyer's limits),
``velocity`` (the step from the previous valid frame faster than Sawyer's velocity limits) and
``ik_failed``. Invalid frames are dropped; the valid ones keep their time stamps.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from studio.errors import ConfigError, DataError, InputFileError, StudioError
from studio.robot.sawyer import SawyerModel, load_sawyer, swivel_from_points
from studio.skeleton.arm import REASONS as SKELETON_REASONS
from studio.skeleton.arm import ArmAngles, ArmOptions, arm_angles
from studio.skeleton.model import BodyTrack

if TYPE_CHECKING:
    from studio.pipeline.core import Source
    from studio.pipeline.params import Params
    from studio.pipeline.walk import Pipeline

Mapping = Literal["direct", "ik"]
MAPPINGS: tuple[str, ...] = ("direct", "ik")
#: Every reason a frame is dropped, in the order they are checked.
REASONS: tuple[str, ...] = (*SKELETON_REASONS, "ik_failed", "joint_limit", "velocity")
#: Sawyer's shoulder (j1 axis) to flange, straight [m]: upper arm 0.400, forearm 0.400, wrist
#: to flange 0.1345 (the notes).
SAWYER_REACH_M = 0.400 + 0.400 + 0.1345


@dataclass(frozen=True)
class ArmDemonstration:
    """One recording's arm motion as Sawyer joint angles, valid frames only.

    ``t`` (n,) s and ``q`` (n, 7) rad of the valid frames; ``frames`` the frames considered;
    ``reason`` (frames,) str per frame ("" kept); ``mapping`` the mapping used (``"joints"``
    for a kinesthetic joint table); ``angles`` the skeleton's anatomical angles (all frames;
    None for a joint table).
    """

    t: np.ndarray
    q: np.ndarray
    frames: int
    reason: np.ndarray
    mapping: str
    angles: ArmAngles | None = field(repr=False)
    #: Every frame's time (frames,) s and mapped q (frames, 7) rad, NaN where the frame has no
    #: mapping (no arm, or the IK not solved); a dropped frame keeps the q it mapped to (the
    #: browser's scrubbing poses the arm on every frame; ``reason`` says which count).
    frame_t: np.ndarray | None = field(repr=False, default=None)
    frame_q: np.ndarray | None = field(repr=False, default=None)

    @property
    def dropped(self) -> dict[str, int]:
        """Frames dropped, counted by reason (summing to ``frames − len(t)``)."""
        out = {}
        for r in REASONS:
            n = int(np.count_nonzero(self.reason == r))
            if n:
                out[r] = n
        return out

    @property
    def valid_fraction(self) -> float:
        return len(self.t) / self.frames if self.frames else 0.0


def sawyer_from_angles(angles: np.ndarray) -> np.ndarray:
    """The ``direct`` mapping: (…, 7) anatomical angles → (…, 7) Sawyer q [rad] (table above)."""
    a = np.asarray(angles, dtype=np.float64)
    az, el, roll, flex, twist, wrist, hand_roll = np.moveaxis(a, -1, 0)
    return np.stack([az, np.pi / 2 - el, roll, -flex, twist, -wrist, hand_roll], axis=-1)


def _sawyer_shoulder(model: SawyerModel) -> np.ndarray:
    """Sawyer's shoulder point (the j1 frame's origin at q = 0) in its base frame [m]."""
    return np.asarray(model.forward(np.zeros(7))[1, :3, 3], dtype=np.float64)


def sawyer_by_ik(
    angles: ArmAngles,
    model: SawyerModel,
    *,
    frames: Sequence[int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The ``ik`` mapping: (T, 7) q and (T,) converged, for the frames asked (default: all).

    The hand (HandTip) relative to the shoulder in the trunk frame, scaled by Sawyer's reach over
    the human's arm length (upper arm + forearm + hand of the frame), is the flange's target
    relative to Sawyer's shoulder; the human's elbow swivel is pursued in the null space.
    """
    v = angles.vectors  # u, f, h, thumb in the trunk frame
    T = len(v)
    q = np.full((T, 7), np.nan)
    ok = np.zeros(T, dtype=bool)
    shoulder = _sawyer_shoulder(model)
    prev = np.asarray(model.neutral, dtype=np.float64)
    todo = range(T) if frames is None else frames
    for k in todo:
        u, f, h = v[k, 0], v[k, 1], v[k, 2]
        length = np.linalg.norm(u) + np.linalg.norm(f) + np.linalg.norm(h)
        if not (np.isfinite(length) and length > 0):
            continue
        hand = (u + f + h) * (SAWYER_REACH_M / length)
        swivel = float(swivel_from_points(np.zeros(3), u, u + f))
        res = model.ik(shoulder + hand, prev, swivel=swivel, restarts=2)
        if res.converged:
            q[k], ok[k] = res.q, True
            prev = res.q
    return q, ok


def arm_demonstration(
    track: BodyTrack,
    t: np.ndarray,
    *,
    mapping: Mapping = "direct",
    model: SawyerModel | None = None,
    options: ArmOptions | None = None,
) -> ArmDemonstration:
    """A body's right-arm motion as Sawyer joint angles, invalid frames dropped (see above)."""
    if mapping not in MAPPINGS:
        raise ConfigError(f"arm mapping: expected one of {', '.join(MAPPINGS)}, got {mapping!r}")
    m = model or load_sawyer()
    angles = arm_angles(track, t, options)
    reason = angles.reason.copy()
    if mapping == "direct":
        q = sawyer_from_angles(angles.angles)
    else:
        q, ok = sawyer_by_ik(angles, m, frames=np.flatnonzero(reason == ""))
        reason[(reason == "") & ~ok] = "ik_failed"
    inside = np.all((q >= m.lower) & (q <= m.upper), axis=1)
    reason[(reason == "") & ~inside] = "joint_limit"
    # the step from the previous valid frame within the velocity limits
    times = np.asarray(t, dtype=np.float64)
    vmax = np.asarray(m.velocity_limits, dtype=np.float64)
    last = -1
    for k in np.flatnonzero(reason == ""):
        if last >= 0:
            dt = times[k] - times[last]
            if not (dt > 0 and np.all(np.abs(q[k] - q[last]) <= vmax * dt)):
                reason[k] = "velocity"
                continue
        last = k
    keep = reason == ""
    frame_q = np.where(np.isfinite(q).all(axis=1, keepdims=True), q, np.nan)
    return ArmDemonstration(
        t=times[keep],
        q=q[keep],
        frames=len(times),
        reason=reason,
        mapping=mapping,
        angles=angles,
        frame_t=times,
        frame_q=frame_q,
    )


# -- learning and reproduction ------------------------------------------------------------------

#: K the arm's GMM may have when chosen by model selection (the arm paper's 3 to 5).
ARM_K_CANDIDATES: tuple[int, ...] = (3, 4, 5)
#: How the demonstrations are put on one time axis before learning (``arm.time_warp``).
TIME_WARPS: tuple[str, ...] = ("dtw", "normalised")
#: The arm's Sakoe–Chiba band, a fraction of the longer demonstration: the takes' rest, reach
#: and hold phases differ by up to about a second in seven (:mod:`studio.skeleton.synth_arm`).
ARM_DTW_BAND = 0.2
#: DBA refinements of the medoid reference (Petitjean et al. 2011), :func:`studio.learn.dtw.align`.
ARM_DTW_ITERATIONS = 1
#: The phase width mirrored at each end for fitting (:func:`_reflect_ends`): without it the
#: GMR's within-component regression extrapolates at s = 0 and 1 (up to 5° with K = 5, 10–30°
#: with K = 3 or 4 on the example's gestures); 0.03 (the first and last ~0.2 s) halves the
#: error at the ends at K = 5 and costs nothing elsewhere, 0.1 fixes K = 4's ends but blurs
#: the reach (docs/arm.md).
ARM_END_REFLECT = 0.03


@dataclass(frozen=True)
class ArmSkill:
    """The generalised joint trajectory of a set of arm demonstrations.

    ``t`` (M,) s over the demonstrations' mean duration; ``q`` (M, 7) rad the GMR mean, made
    feasible for Sawyer (clipped, rate-limited: what the arm plays); ``mean`` (M, 7) the GMR
    mean as learnt; ``covariance`` (M, 7, 7) rad² (rank 2 after PCA to 2-D); ``n_components``
    the K used; ``pca_variance_kept`` the fraction of the joint-angle variance the PCA keeps
    (1.0 without PCA); ``time_warp`` how the demonstrations were put on one phase.

    Metrics (:func:`arm_metrics`), against each demonstration on the phase it was learnt on
    (``dtw``: its DTW alignment to the reference; ``normalised``: its normalised time):
    ``rms_joint_error_rad`` (7,) and ``ee_error_cm`` (mean flange distance); the same for the
    demonstrations' own pointwise mean, ``rms_joint_spread_rad`` (7,) and ``ee_spread_cm``: the
    demonstrations' spread, the floor no single trajectory can beat on that alignment;
    ``start_error_rad`` / ``end_error_rad`` (7,): |q(0) − mean start|, |q(T) − mean end|.
    """

    t: np.ndarray
    q: np.ndarray
    mean: np.ndarray
    covariance: np.ndarray
    n_components: int
    pca_variance_kept: float
    rms_joint_error_rad: np.ndarray
    ee_error_cm: float
    model: object = field(repr=False, default=None)
    time_warp: str = "normalised"
    rms_joint_spread_rad: np.ndarray | None = None
    ee_spread_cm: float | None = None
    start_error_rad: np.ndarray | None = None
    end_error_rad: np.ndarray | None = None


def _reflect_ends(part: np.ndarray, width: float) -> np.ndarray:
    """Rows [s, z] (n, 1 + q) with the rows within ``width`` of each end mirrored about it
    (s → −s near 0, s → 2 − s near 1): the reflection method for boundary bias. A component
    at an end then sees data on both sides, its regression slope there is ~0, and the GMR mean
    at s = 0 and 1 is the local mean instead of a line extrapolated from inside (a gesture
    starts and ends at rest). Only for fitting: metrics use the rows themselves."""
    if width <= 0:
        return part
    s = part[:, 0]
    lo = part[(s > 0) & (s <= width)].copy()
    lo[:, 0] = -lo[:, 0]
    hi = part[(s < 1) & (s >= 1 - width)].copy()
    hi[:, 0] = 2.0 - hi[:, 0]
    return np.concatenate([lo[::-1], part, hi[::-1]], axis=0)


def fit_phase_gmm(
    X: np.ndarray, k: int, *, reg: float = 1e-6, tol: float = 1e-4, max_iter: int = 200
) -> Any:
    """A GMM over rows [s, z] (N, 1 + q) by EM from a time-based start (Calinon's pbdlib
    ``init_GMM_timeBased``): the rows split into ``k`` consecutive bins of s (equal counts, so
    none is empty where frames were dropped), each bin's mean and covariance (+ ``reg``·I) a
    component's start. Deterministic, and the components stay
    ordered along the phase: a k-means start on [s, q] in 7-D groups the rest at the start
    with the rest at the end (the same pose, s only one column of eight), and the GMR then
    mixes the two. EM as :func:`studio.learn.fit_gmm` (Li et al. 2021, eq. 9–13), stopping when
    the mean log-likelihood gains less than ``tol``."""
    from studio.learn import GaussianMixture

    N, D = X.shape
    label = np.empty(N, dtype=np.intp)
    label[np.argsort(X[:, 0], kind="stable")] = np.arange(N) * k // N  # k bins of N/k rows
    R = np.zeros((k, N))  # responsibilities, components first
    R[label, np.arange(N)] = 1.0
    eye = reg * np.eye(D)
    const = -0.5 * D * math.log(2.0 * math.pi)
    prev = -np.inf
    converged = False
    n_iter = 0
    for n_iter in range(1, max(1, max_iter) + 1):  # noqa: B007 (n_iter is reported)
        # M-step
        Nk = np.maximum(R.sum(axis=1), 1e-9)
        mu = (R @ X) / Nk[:, None]
        Xc = X[None, :, :] - mu[:, None, :]  # (k, N, D)
        cov = (np.swapaxes(Xc * R[:, :, None], 1, 2) @ Xc) / Nk[:, None, None] + eye
        priors = Nk / Nk.sum()
        # E-step: log π_k N(x_n; μ_k, Σ_k) by Cholesky, then a max-subtracted softmax
        L = np.linalg.cholesky(cov)
        Y = np.linalg.solve(L, np.swapaxes(Xc, 1, 2))  # (k, D, N): L⁻¹ (x − μ)
        half_logdet = np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
        logp = np.log(priors)[:, None] + const - half_logdet[:, None] - 0.5 * np.sum(Y * Y, axis=1)
        top = logp.max(axis=0)
        w = np.exp(logp - top)
        total = w.sum(axis=0)
        ll = float(np.mean(top + np.log(total)))
        R = w / total
        if ll - prev < tol:
            converged = True
            break
        prev = ll
    return GaussianMixture(
        priors=priors, means=mu, covariances=cov, n_iter=n_iter, converged=converged
    )


def _phase_gmm_select(
    parts: list[np.ndarray],
    candidates: Sequence[int],
    back: Any,
    targets: list[np.ndarray],
    kw: dict[str, Any],
    reflect: float = 0.0,
) -> tuple[int, np.ndarray]:
    """K from ``candidates`` by leave-one-demonstration-out reconstruction error.

    For each K and each demonstration i: the GMM fitted on the others' rows [s, z], its GMR
    mean at i's phase, back-projected (``back``: z → q), against i's own joints ``targets[i]``;
    the score is the RMS over folds, joints and samples (rad); the K with the lowest is chosen
    (the first on a tie). One demonstration: its own reconstruction. Returns (K, scores (C,)).
    Why not the held-out log-likelihood of :func:`studio.learn.select_n_components`: with
    three demonstrations it rewards the covariances as much as the mean, is flat, and its
    one-standard-error rule then takes K = 3, too few for a rest–reach–hold–return–rest
    gesture (the GMR's within-component line then misses the ends by 10–30°).
    """
    from studio import learn

    N = len(parts)
    scores = np.empty(len(candidates))
    for c, k in enumerate(candidates):
        sq, n = 0.0, 0
        for i in range(N):
            train = [p for j, p in enumerate(parts) if j != i] or parts
            X = np.concatenate([_reflect_ends(p, reflect) for p in train], axis=0)
            if np.unique(X, axis=0).shape[0] < k:
                sq, n = np.inf, 1
                break
            gmm = fit_phase_gmm(X, k, **kw)
            z, _ = learn.gmr(gmm, parts[i][:, :1], in_dims=[0], out_dims=list(range(1, gmm.n_dims)))
            err = back(z) - targets[i]
            sq += float(np.sum(err**2))
            n += err.size
        scores[c] = math.sqrt(sq / n)
    return int(candidates[int(np.argmin(scores))]), scores


def learn_arm(
    demos: Sequence[ArmDemonstration],
    *,
    n_components: int | Literal["auto"] = "auto",
    pca: int | None = 2,
    n_samples: int = 200,
    seed: int = 0,
    model: SawyerModel | None = None,
    time_warp: str = "dtw",
    band: float | None = ARM_DTW_BAND,
    dtw_iterations: int = ARM_DTW_ITERATIONS,
    reflect: float = ARM_END_REFLECT,
) -> ArmSkill:
    """GMM/GMR over [s, q₁…q₇] (the arm paper: after PCA from 7-D to 2-D, projected back).

    The phase s ∈ [0, 1] (``time_warp``):

    - ``"dtw"`` (default): every demonstration warped onto one reference by dynamic time
      warping (:func:`studio.learn.dtw.align`: Sakoe and Chiba 1978, band ``band``; the medoid,
      refined ``dtw_iterations`` times DBA-style), s the reference's normalised clock; so
      rest, reach and hold phases of different lengths are learnt together, and the
      reproduction plays the gesture at the medoid's pace stretched to the mean duration;
    - ``"normalised"``: each demonstration on its own normalised time s = (t − t₀)/(t_end − t₀)
      (aligned by their start and end only).

    The GMM is fitted on the rows [s, z] with ``reflect`` of the phase mirrored at each end
    (:func:`_reflect_ends`: zero slope at the ends, so the start and end poses are not
    extrapolated). The trajectory is the GMR mean at M = ``n_samples`` even s, at
    t = s · mean duration. K from :data:`ARM_K_CANDIDATES` when ``"auto"``, by
    leave-one-demonstration-out reconstruction error (:func:`_phase_gmm_select`).
    Metrics: :class:`ArmSkill`, :func:`arm_metrics`.
    """
    from studio import learn
    from studio.learn.dtw import align

    m = model or load_sawyer()
    usable = [d for d in demos if _usable(d)]
    if not usable:
        raise ConfigError(
            "arm learning needs at least one demonstration with 10 valid frames or more; "
            f"the {len(demos)} given have {[len(d.t) for d in demos]}"
        )
    if isinstance(n_components, int) and not 1 <= n_components <= 15:
        raise ConfigError(f"arm n_components: expected 1..15 or auto, got {n_components}")
    if n_components != "auto" and not isinstance(n_components, int):
        raise ConfigError(f"arm n_components: expected 1..15 or auto, got {n_components!r}")
    if time_warp not in TIME_WARPS:
        raise ConfigError(
            f"arm time_warp: expected one of {', '.join(TIME_WARPS)}, got {time_warp!r}",
            field="arm.time_warp",
        )
    if time_warp == "dtw":
        al = align(
            [d.q for d in usable], [d.t for d in usable], band=band, iterations=dtw_iterations
        )
        phases = [al.phase] * len(usable)
        ys = [np.asarray(a) for a in al.aligned]
        duration = al.mean_duration
    else:
        phases = [(d.t - d.t[0]) / (d.t[-1] - d.t[0]) for d in usable]
        ys = [d.q for d in usable]
        duration = float(np.mean([d.t[-1] - d.t[0] for d in usable]))
    projection = None if pca is None else learn.fit_pca(np.concatenate(ys, axis=0), pca)
    zs = ys if projection is None else [projection.transform(y) for y in ys]
    parts = [np.column_stack([s, z]) for s, z in zip(phases, zs, strict=True)]

    def back(z: np.ndarray) -> np.ndarray:
        return z if projection is None else projection.inverse_transform(z)

    # EM from a time-based start (fit_phase_gmm): deterministic, so ``seed`` changes nothing
    kw: dict[str, Any] = {"reg": 1e-6, "tol": 1e-4, "max_iter": 200}
    if n_components == "auto":
        k, _scores = _phase_gmm_select(parts, ARM_K_CANDIDATES, back, ys, kw, reflect)
    else:
        k = int(n_components)
    X = np.concatenate([_reflect_ends(p, reflect) for p in parts], axis=0)
    if np.unique(X, axis=0).shape[0] < k:
        raise ConfigError(f"arm n_components: {k} components need {k} distinct samples or more")
    fit = learn.TrajectoryGmr(
        gmm=fit_phase_gmm(X, k, **kw),
        pca=projection,
        duration=duration,
        normalised_time=True,
        covariance="exact",
        training_data=tuple(parts),
    )
    s = np.linspace(0.0, 1.0, n_samples)
    t = s * duration
    mean, cov = fit.predict(s)
    q = m.limit_trajectory(mean, t)
    met = arm_metrics(t, q, [d.t for d in usable], [d.q for d in usable], phases, ys, model=m)
    kept = 1.0 if projection is None else float(np.sum(projection.explained_variance_ratio))
    return ArmSkill(
        t=t,
        q=q,
        mean=mean,
        covariance=cov,
        n_components=k,
        pca_variance_kept=kept,
        rms_joint_error_rad=met["rms_joint_error_rad"],
        ee_error_cm=met["ee_error_cm"],
        model=fit,
        time_warp=time_warp,
        rms_joint_spread_rad=met["rms_joint_spread_rad"],
        ee_spread_cm=met["ee_spread_cm"],
        start_error_rad=met["start_error_rad"],
        end_error_rad=met["end_error_rad"],
    )


#: The window at each end of a demonstration whose median is its start / end pose [s]: the
#: first valid frames carry the skeleton's start-up transient (the held azimuth of a hanging
#: arm settles over a few frames), which one sample would take for the pose.
END_WINDOW_S = 0.2


def end_pose(t: np.ndarray, q: np.ndarray, which: Literal["start", "end"]) -> np.ndarray:
    """A demonstration's start or end pose (7,) rad: the per-joint median of its samples within
    :data:`END_WINDOW_S` of its first (``"start"``) or last (``"end"``) time stamp."""
    near = t - t[0] <= END_WINDOW_S if which == "start" else t[-1] - t <= END_WINDOW_S
    return np.median(q[near], axis=0)


def arm_metrics(
    t: np.ndarray,
    q: np.ndarray,
    demo_t: Sequence[np.ndarray],
    demo_q: Sequence[np.ndarray],
    phases: Sequence[np.ndarray],
    aligned: Sequence[np.ndarray],
    *,
    model: SawyerModel | None = None,
) -> dict[str, Any]:
    """A learned trajectory ``q`` (M, 7) at ``t`` (M,) against its demonstrations.

    ``aligned[i]`` (n_i, 7) is demonstration i on the phase ``phases[i]`` (n_i,) ∈ [0, 1] it was
    learnt on (its DTW-aligned samples, or its own samples on normalised time); ``q`` is taken
    at s = (t − t₀)/T there. Returns ``rms_joint_error_rad`` (7,): RMS over every demonstration
    and sample of q(s) − q_i(s); ``ee_error_cm``: the mean flange distance, same pairs;
    ``rms_joint_spread_rad`` (7,) and ``ee_spread_cm``: the same for the demonstrations' own
    pointwise mean (on a common grid: the aligned samples for DTW, 200 even s for normalised
    time): their spread about it, the floor any single trajectory has on that alignment;
    ``start_error_rad``, ``end_error_rad`` (7,): |q(t₀) − mean_i start_i| and
    |q(t_end) − mean_i end_i| with each demonstration's own start and end pose
    (:func:`end_pose`, on its own time stamps, not warped).
    """
    m = model or load_sawyer()
    s = (t - t[0]) / (t[-1] - t[0])
    at = [np.column_stack([np.interp(p, s, q[:, j]) for j in range(7)]) for p in phases]
    err = np.concatenate([y - r for y, r in zip(aligned, at, strict=True)], axis=0)
    flange = m.forward(np.concatenate(at, axis=0))[:, -1, :3, 3]
    demo_flange = m.forward(np.concatenate(aligned, axis=0))[:, -1, :3, 3]
    same = all(p is phases[0] for p in phases) or all(
        p.shape == phases[0].shape and np.array_equal(p, phases[0]) for p in phases
    )
    if same:
        grid = np.stack(aligned)  # (N, L, 7): one phase for all
    else:
        g = np.linspace(0.0, 1.0, 200)
        grid = np.stack(
            [
                np.column_stack([np.interp(g, p, y[:, j]) for j in range(7)])
                for p, y in zip(phases, aligned, strict=True)
            ]
        )
    centre = grid.mean(axis=0)
    spread = grid - centre
    N, L = grid.shape[:2]
    f_grid = m.forward(grid.reshape(-1, 7))[:, -1, :3, 3].reshape(N, L, 3)
    f_centre = m.forward(centre)[:, -1, :3, 3]
    start = np.mean([end_pose(td, qd, "start") for td, qd in zip(demo_t, demo_q, strict=True)], 0)
    end = np.mean([end_pose(td, qd, "end") for td, qd in zip(demo_t, demo_q, strict=True)], 0)
    return {
        "rms_joint_error_rad": np.sqrt(np.mean(err**2, axis=0)),
        "ee_error_cm": float(100.0 * np.mean(np.linalg.norm(demo_flange - flange, axis=1))),
        "rms_joint_spread_rad": np.sqrt(np.mean(spread.reshape(-1, 7) ** 2, axis=0)),
        "ee_spread_cm": float(100.0 * np.mean(np.linalg.norm(f_grid - f_centre, axis=2))),
        "start_error_rad": np.abs(q[0] - start),
        "end_error_rad": np.abs(q[-1] - end),
    }


# -- kinesthetic demonstrations: joint tables -----------------------------------------------------

#: Sawyer's joints in table and datagram order.
JOINT_NAMES: tuple[str, ...] = tuple(f"right_j{i}" for i in range(7))
#: The header of a joint table (a kinesthetic demonstration): seconds, then radians.
JOINT_TABLE_HEADER: tuple[str, ...] = ("t", *JOINT_NAMES)
#: Most rows a joint table may have (an hour at 30 Hz is 108 000).
MAX_JOINT_ROWS = 200_000
#: The fewest valid frames a demonstration needs to be learnt from (a joint table needs as many
#: rows).
MIN_LEARN_FRAMES = 10


def read_joint_table(name: str, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """A kinesthetic demonstration's CSV: ``t`` (n,) s and ``q`` (n, 7) rad.

    The header is ``t,right_j0,...,right_j6`` (spaces around a field, a UTF-8 byte-order mark,
    CRLF and blank lines are allowed); ``t`` increases strictly, there are at least 2 rows,
    every value is a finite number and every q lies inside Sawyer's joint limits. Anything else
    raises :class:`~studio.errors.InputFileError` naming ``name``, the line and the field.
    """
    if not isinstance(data, bytes | bytearray):
        raise InputFileError(name, f"expected the file's bytes, got {type(data).__name__}")
    try:
        text = bytes(data).decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputFileError(name, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    header = ",".join(JOINT_TABLE_HEADER)
    rows: list[tuple[int, list[str]]] = [
        (k, [c.strip() for c in line.split(",")])
        for k, line in enumerate(text.splitlines(), start=1)
        if line.strip()
    ]
    if not rows:
        raise InputFileError(name, f"empty; expected a joint table with the header {header}")
    line, got = rows[0]
    if got != list(JOINT_TABLE_HEADER):
        shown = ",".join(got)
        raise InputFileError(
            name,
            f"expected the header {header} (s, rad), got {shown[:80]!r}",
            line=line,
            field=next(
                (h for h, g in zip(JOINT_TABLE_HEADER, got, strict=False) if h != g),
                JOINT_TABLE_HEADER[min(len(got), len(JOINT_TABLE_HEADER) - 1)],
            ),
        )
    body = rows[1:]
    if len(body) > MAX_JOINT_ROWS:
        raise InputFileError(name, f"{len(body)} rows, more than the {MAX_JOINT_ROWS} allowed")
    if len(body) < 2:
        raise InputFileError(
            name, f"expected at least 2 rows of samples, got {len(body)}", line=rows[-1][0]
        )
    model = load_sawyer()
    lo, hi = model.lower, model.upper
    values = np.empty((len(body), 8))
    for r, (line, cells) in enumerate(body):
        if len(cells) != 8:
            raise InputFileError(name, f"expected 8 fields, got {len(cells)}", line=line)
        for c, cell in enumerate(cells):
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
                what = f"expected a number, got {cell[:40]!r}"
            else:
                what = f"expected a finite number, got {cell[:40]!r}"
            if not math.isfinite(v):
                raise InputFileError(name, what, line=line, field=JOINT_TABLE_HEADER[c])
            values[r, c] = v
        if r and not values[r, 0] > values[r - 1, 0]:
            raise InputFileError(
                name,
                f"t must increase strictly: {float(values[r, 0])!r} s after "
                f"{float(values[r - 1, 0])!r} s",
                line=line,
                field="t",
            )
        outside = np.flatnonzero((values[r, 1:] < lo) | (values[r, 1:] > hi))
        if outside.size:
            j = int(outside[0])
            raise InputFileError(
                name,
                f"{float(values[r, 1 + j])!r} rad is outside Sawyer's limits "
                f"[{lo[j]:.4f}, {hi[j]:.4f}] rad",
                line=line,
                field=JOINT_NAMES[j],
            )
    return values[:, 0].copy(), values[:, 1:].copy()


def check_learnable_length(name: str, t: np.ndarray) -> None:
    """Refuse a kinesthetic demonstration too short to be learnt from (fewer than
    :data:`MIN_LEARN_FRAMES` samples): it would sit in the session, selected, and be left out of
    every learning without a word."""
    if len(t) < MIN_LEARN_FRAMES:
        raise InputFileError(
            name,
            f"expected at least {MIN_LEARN_FRAMES} samples (learning needs {MIN_LEARN_FRAMES} "
            f"frames of a demonstration), got {len(t)}",
            field="t",
        )


def looks_like_joint_table(data: bytes) -> bool:
    """Whether ``data`` starts with a joint table's header (``t,right_j0,...``; a file given
    to ``studio import --kind arm`` is then a kinesthetic demonstration)."""
    head = bytes(data[:200]).lstrip(b"\xef\xbb\xbf").lstrip()
    first = head.split(b"\n", 1)[0].decode("ascii", "replace")
    return [c.strip() for c in first.split(",")] == list(JOINT_TABLE_HEADER)


def joint_table_bytes(t: np.ndarray, q: np.ndarray) -> bytes:
    """``t`` (n,) s and ``q`` (n, 7) rad as a joint table (:func:`read_joint_table` reads it
    back exactly: every float is written as its shortest repr)."""
    tt = np.asarray(t, dtype=np.float64)
    qq = np.asarray(q, dtype=np.float64)
    if tt.ndim != 1 or qq.shape != (tt.shape[0], 7):
        raise DataError(f"a joint table needs t (n,) and q (n, 7), got {tt.shape} and {qq.shape}")
    lines = [",".join(JOINT_TABLE_HEADER)]
    lines += [",".join(repr(float(v)) for v in (ti, *qi)) for ti, qi in zip(tt, qq, strict=True)]
    return ("\n".join(lines) + "\n").encode("ascii")


def check_joint_trajectory(
    t: Any, q: Any, name: str = "kinesthetic demonstration"
) -> tuple[np.ndarray, np.ndarray]:
    """``t`` (n,) s and ``q`` (n, 7) rad from plain data, checked as a joint table is
    (:func:`read_joint_table`; the errors name the row as its line, the header being line 1)."""
    try:
        tt = np.asarray(t, dtype=np.float64)
        qq = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputFileError(name, f"expected numbers: t (n,) s and q (n, 7) rad ({exc})") from None
    if tt.ndim != 1 or qq.ndim != 2 or qq.shape != (tt.shape[0], 7):
        raise InputFileError(
            name, f"expected t (n,) s and q (n, 7) rad, got shapes {tt.shape} and {qq.shape}"
        )
    return read_joint_table(name, joint_table_bytes(tt, qq))


def joint_demonstration(name: str, data: bytes) -> ArmDemonstration:
    """A joint table as an arm demonstration: every row valid (it is the robot's own pose)."""
    t, q = read_joint_table(name, data)
    return ArmDemonstration(
        t=t,
        q=q,
        frames=len(t),
        reason=np.full(len(t), "", dtype="<U16"),
        mapping="joints",
        angles=None,
        frame_t=t,
        frame_q=q,
    )


# -- an arm session: demonstrations, gestures ---------------------------------------------------

#: A take marker at the end of a recording id (``right_1``, ``up-take2``, ``forward_kin_3``,
#: ``up_t2``, ``wave3``): stripped to give the recording's default gesture. A one-letter ``t``
#: or ``k`` counts only after a separator, so ``right_1`` is ``right``, not ``righ``.
TAKE_MARKER = re.compile(r"(?i)(?:[ _-]*(?:take|kin)|[ _-]+[tk])?[ _-]*\d+$")
#: A source's kind → its demonstration's origin.
ORIGINS: dict[str, str] = {"recording": "vision", "joints": "kinesthetic"}


def default_gesture(recording_id: str) -> str:
    """The gesture of a recording without an ``arm.groups`` entry: its id without a trailing
    take marker (``right_1`` → ``right``, ``up_kin_2`` → ``up``; nothing left → the id)."""
    return TAKE_MARKER.sub("", recording_id) or recording_id


def gesture_of(params: Params, recording_id: str) -> str:
    """A recording's gesture: ``arm.groups`` if it names it, else :func:`default_gesture`."""
    return params.arm.groups.get(recording_id) or default_gesture(recording_id)


def gesture_names(params: Params, recording_ids: Iterable[str]) -> list[str]:
    """The gestures of the recordings, each once, in the order of their first recording."""
    out: list[str] = []
    for rid in recording_ids:
        g = gesture_of(params, rid)
        if g not in out:
            out.append(g)
    return out


def shown_gesture(params: Params, recording_ids: Iterable[str]) -> str | None:
    """``arm.gesture``, or the first gesture (None without recordings)."""
    if params.arm.gesture is not None:
        return params.arm.gesture
    names = gesture_names(params, recording_ids)
    return names[0] if names else None


def check_gesture(params: Params, recording_ids: Iterable[str]) -> None:
    """Refuse an ``arm.gesture`` no recording has and ``arm.groups`` keys that are no
    recording of the session (:class:`ConfigError`, field ``arm.gesture`` / ``arm.groups``)."""
    ids = list(recording_ids)
    there = ", ".join(ids[:20]) or "none"
    for rid in params.arm.groups:
        if rid not in ids:
            raise ConfigError(
                f"arm.groups: no recording {rid[:64]!r} in this session (recordings: {there})",
                field="arm.groups",
            )
    g = params.arm.gesture
    if g is not None:
        names = gesture_names(params, ids)
        if g not in names:
            raise ConfigError(
                f"arm.gesture: no recording of gesture {g!r} in this session (gestures: "
                f"{', '.join(names[:20]) or 'none'})",
                field="arm.gesture",
            )


def demo_id(recording_id: str) -> str:
    """An arm session's demonstration id: each source is one demonstration, ``RID/0``."""
    return f"{recording_id}/0"


def _demo_key(pipe: Pipeline, src: Source) -> tuple[Any, ...]:
    if src.kind == "joints":
        return (src.sha256, src.kind)
    return (pipe._key("clean", src), pipe.params.arm.mapping)


def arm_demo(pipe: Pipeline, recording_id: str) -> ArmDemonstration:
    """One source of ``pipe`` as an arm demonstration (cached as stage ``arm_demo`` per source,
    under its clean key and ``arm.mapping``): a recording's demonstrator, cleaned as every
    recording is (:meth:`Pipeline.cleaned`), mapped onto Sawyer; a joint table as it is."""
    src = pipe._source(recording_id)
    if src.kind == "trajectory":
        raise ConfigError(
            f"{src.name}: an arm session takes recordings and joint tables, not demonstration "
            "tables (a table holds floor paths)"
        )

    def compute() -> ArmDemonstration:
        if src.kind == "joints":
            return joint_demonstration(src.path or src.name, src.data)
        sk, _ = pipe.cleaned(src.id)
        body = BodyTrack("+".join(sk.body_ids) or "body", sk.positions, sk.confidence)
        return arm_demonstration(body, sk.times, mapping=pipe.params.arm.mapping)

    return pipe.cache.get("arm_demo", _demo_key(pipe, src), compute, part=src.id)


def arm_demonstrations(pipe: Pipeline) -> list[tuple[str, ArmDemonstration]]:
    """Every source of ``pipe`` as an arm demonstration: ``[(recording id, demo)]``
    (:func:`arm_demo`; a file that does not read raises)."""
    return [(src.id, arm_demo(pipe, src.id)) for src in pipe.sources]


def arm_frames(pipe: Pipeline, recording_id: str) -> dict[str, Any]:
    """Every frame of a source, for scrubbing: ``{"t": (T,) s, "q": (T, 7) rad, NaN where the
    frame cannot be mapped, "reason": [str] * T ("" valid)}`` (numpy arrays, the reasons a
    list). A joint table gives its rows, all valid. A frame dropped for its joint limits or its
    speed keeps the q it mapped to. Cached with the demonstration (per source, arm params)."""
    d = arm_demo(pipe, recording_id)
    src = pipe._source(recording_id)

    def compute() -> dict[str, Any]:
        assert d.frame_t is not None and d.frame_q is not None
        return {
            "t": d.frame_t,
            "q": d.frame_q,
            "reason": [str(r) for r in d.reason],
        }

    return pipe.cache.get("arm_frames", _demo_key(pipe, src), compute, part=src.id)


def arm_demos_view(pipe: Pipeline, *, errors: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """Each source as the faces list it (JSON-ready): ``{"id": "RID/0", "recording",
    "origin": "vision" | "kinesthetic", "gesture", "selected", "frames", "valid",
    "valid_fraction", "dropped": {reason: n}, "t": [valid s], "q": [[7] per valid frame]}``.

    With ``errors`` a source that does not read is left out and its message kept there under
    its id; without, it raises.
    """
    p = pipe.params
    out = []
    for src in pipe.sources:
        try:
            d = arm_demo(pipe, src.id)
        except StudioError as exc:
            if errors is None:
                raise
            errors[src.id] = str(exc)
            continue
        did = demo_id(src.id)
        out.append(
            {
                "id": did,
                "recording": src.id,
                "origin": ORIGINS.get(src.kind, src.kind),
                "gesture": gesture_of(p, src.id),
                "selected": did not in p.demos.excluded,
                "frames": d.frames,
                "valid": len(d.t),
                "valid_fraction": d.valid_fraction,
                "dropped": d.dropped,
                # a selected demonstration that learning still leaves out says why
                "left_out": None
                if _usable(d)
                else f"fewer than {MIN_LEARN_FRAMES} valid frames ({len(d.t)}): left out of "
                "learning",
                "t": d.t.tolist(),
                "q": d.q.tolist(),
            }
        )
    return out


# -- learning a gesture -------------------------------------------------------------------------


@dataclass(frozen=True)
class ArmPlan:
    """The learned gesture: what the simulated Sawyer plays, with its band and metrics.

    ``gesture`` its name; ``demo_ids`` the demonstrations it was learned from (``RID/0``);
    ``t`` (M,) s; ``q`` (M, 7) rad the GMR mean made feasible (clipped, rate-limited);
    ``mean`` (M, 7) rad the GMR mean as learnt; ``covariance`` (M, 7, 7) rad²; ``band`` (M, 7)
    rad = 2·sqrt(diag covariance) (the ±2σ band as drawn); ``pca_mean`` (7,) and
    ``pca_components`` (P, 7) the projection (None in full 7-D); ``n_components`` the K used;
    ``pca_variance_kept`` (1.0 in 7-D); ``rms_joint_error_rad`` (7,) and ``ee_error_cm``
    against each demonstration on the phase it was learnt on (:func:`arm_metrics`).
    """

    gesture: str
    demo_ids: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    mean: np.ndarray
    covariance: np.ndarray
    band: np.ndarray
    pca_mean: np.ndarray | None
    pca_components: np.ndarray | None
    n_components: int
    pca_variance_kept: float
    rms_joint_error_rad: np.ndarray
    ee_error_cm: float
    #: How the demonstrations were put on one phase (``arm.time_warp``), and the metrics of
    #: :func:`arm_metrics` beyond the two above (None in a plan saved before they existed).
    time_warp: str = "normalised"
    rms_joint_spread_rad: np.ndarray | None = None
    ee_spread_cm: float | None = None
    start_error_rad: np.ndarray | None = None
    end_error_rad: np.ndarray | None = None

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


def _usable(d: ArmDemonstration) -> bool:
    """Whether :func:`learn_arm` learns from ``d``: :data:`MIN_LEARN_FRAMES` valid frames or more
    over a positive time."""
    return len(d.t) >= MIN_LEARN_FRAMES and bool(d.t[-1] > d.t[0])


def gesture_demos(pipe: Pipeline, gesture: str) -> list[str]:
    """The recording ids of a gesture, in source order (selected or not)."""
    return [s.id for s in pipe.sources if gesture_of(pipe.params, s.id) == gesture]


def arm_plan(pipe: Pipeline, gesture: str | None = None) -> ArmPlan:
    """The learned trajectory of ``gesture`` (default: the shown one, ``arm.gesture`` or the
    first) from its selected demonstrations, vision and kinesthetic pooled, by the session's
    ``arm`` parameters (:func:`learn_arm`). Cached per gesture (stage ``arm_plan``) under the
    demonstrations' keys, their selection and ``arm.n_components``, ``pca``, ``seed``: scrubbing
    and re-showing a gesture learns nothing again."""
    p = pipe.params
    ids = [s.id for s in pipe.sources]
    g = gesture if gesture is not None else shown_gesture(p, ids)
    if g is None:
        raise ConfigError("the arm session has no recordings to learn from", field="arm.gesture")
    members = gesture_demos(pipe, g)
    if not members:
        raise ConfigError(
            f"arm.gesture: no recording of gesture {g!r} in this session (gestures: "
            f"{', '.join(gesture_names(p, ids)) or 'none'})",
            field="arm.gesture",
        )
    selected = [rid for rid in members if demo_id(rid) not in p.demos.excluded]
    if not selected:
        raise ConfigError(
            f"gesture {g!r}: all its demonstrations are deselected "
            f"({', '.join(demo_id(r) for r in members)}); remove one from demos.excluded",
            field="demos.excluded",
        )
    srcs = [pipe._source(rid) for rid in selected]
    key = (
        g,
        tuple((s.id, _demo_key(pipe, s)) for s in srcs),
        p.arm.n_components,
        p.arm.pca,
        p.arm.seed,
        p.arm.time_warp,
    )

    def compute() -> ArmPlan:
        demos = [(s.id, arm_demo(pipe, s.id)) for s in srcs]
        used = [(rid, d) for rid, d in demos if _usable(d)]
        if not used:
            raise ConfigError(
                f"gesture {g!r}: no demonstration with 10 valid frames or more (valid frames: "
                + ", ".join(f"{rid} {len(d.t)}" for rid, d in demos)
                + ")",
                field="arm.gesture",
            )
        skill = learn_arm(
            [d for _, d in used],
            n_components=p.arm.n_components,
            pca=p.arm.pca,
            seed=p.arm.seed,
            time_warp=p.arm.time_warp,
        )
        fit = skill.model
        proj = getattr(fit, "pca", None)
        diag = np.diagonal(skill.covariance, axis1=1, axis2=2)
        return ArmPlan(
            gesture=g,
            demo_ids=tuple(demo_id(rid) for rid, _ in used),
            t=skill.t,
            q=skill.q,
            mean=skill.mean,
            covariance=skill.covariance,
            band=2.0 * np.sqrt(np.maximum(diag, 0.0)),
            pca_mean=None if proj is None else np.asarray(proj.mean, dtype=np.float64),
            pca_components=None if proj is None else np.asarray(proj.components, np.float64),
            n_components=skill.n_components,
            pca_variance_kept=skill.pca_variance_kept,
            rms_joint_error_rad=skill.rms_joint_error_rad,
            ee_error_cm=skill.ee_error_cm,
            time_warp=skill.time_warp,
            rms_joint_spread_rad=skill.rms_joint_spread_rad,
            ee_spread_cm=skill.ee_spread_cm,
            start_error_rad=skill.start_error_rad,
            end_error_rad=skill.end_error_rad,
        )

    return pipe.cache.get("arm_plan", key, compute, part=f"gesture:{g}")


def arm_learning_report(pipe: Pipeline, plan: ArmPlan | None = None) -> dict[str, Any]:
    """The learning report of an arm session (``Session.learn``'s ``report``): ``kind``
    ``"arm"``, the ``gesture`` learned and every gesture's name (``gestures``), ``mapping``,
    ``n_components`` (used) and ``n_components_requested``, ``pca`` (asked: 2, or null for 7-D),
    ``pca_variance_kept``, ``rms_joint_error_rad`` (7 floats), ``ee_error_cm``, ``duration_s``,
    ``samples``, ``demos`` (the ids learned from), ``joints`` (the joint names), and
    :func:`_extra_metrics`' ``time_warp``, ``rms_joint_spread_rad``, ``ee_spread_cm``,
    ``start_error_rad``, ``end_error_rad``."""
    plan = plan if plan is not None else arm_plan(pipe)
    p = pipe.params.arm
    return {
        "kind": "arm",
        "gesture": plan.gesture,
        "gestures": gesture_names(pipe.params, [s.id for s in pipe.sources]),
        "mapping": p.mapping,
        "n_components": plan.n_components,
        "n_components_requested": p.n_components,
        "pca": p.pca,
        "pca_variance_kept": plan.pca_variance_kept,
        "rms_joint_error_rad": [float(x) for x in plan.rms_joint_error_rad],
        "ee_error_cm": plan.ee_error_cm,
        "duration_s": plan.duration_s,
        "samples": len(plan.t),
        "demos": list(plan.demo_ids),
        "joints": list(JOINT_NAMES),
        **_extra_metrics(plan),
        "warnings": arm_warnings(pipe, plan),
    }


#: How far the played trajectory may leave the GMR mean before the report warns [rad] (5°).
PLAYBACK_WARN_RAD = math.radians(5.0)
#: Below this fraction of valid frames a demonstration is worth a warning.
VALID_WARN_FRACTION = 0.5


def arm_warnings(pipe: Pipeline, plan: ArmPlan) -> list[str]:
    """What makes a learned gesture doubtful, one line each (none: ``[]``): a demonstration that
    keeps under half its frames, and a GMR mean faster than Sawyer can follow (the played,
    rate-limited trajectory leaves it by more than 5°)."""
    out = []
    for did in plan.demo_ids:
        rid = did.rpartition("/")[0]
        d = arm_demo(pipe, rid)
        if d.frames and d.valid_fraction < VALID_WARN_FRACTION:
            out.append(
                f"{did} keeps only {100 * d.valid_fraction:.0f} % of its frames valid "
                f"({len(d.t)} of {d.frames}; dropped: "
                + ", ".join(f"{r} {n}" for r, n in d.dropped.items())
                + "): the gesture is learnt from what is left"
            )
    gap = np.abs(np.asarray(plan.q) - np.asarray(plan.mean))  # (M, 7)
    if gap.size and float(gap.max()) > PLAYBACK_WARN_RAD:
        j = int(np.argmax(gap.max(axis=0)))
        out.append(
            f"the learned mean moves faster than Sawyer's velocity limits (or past its joint "
            f"limits): the arm plays it up to {math.degrees(float(gap.max())):.0f}° away "
            f"({JOINT_NAMES[j]})"
        )
    return out


def _extra_metrics(plan: ArmPlan) -> dict[str, Any]:
    """The report's keys for :func:`arm_metrics` beyond ``rms_joint_error_rad`` and
    ``ee_error_cm``: ``time_warp``, ``rms_joint_spread_rad`` (7 floats), ``ee_spread_cm``,
    ``start_error_rad``, ``end_error_rad`` (7 floats each); those a plan lacks are left out."""
    out: dict[str, Any] = {"time_warp": plan.time_warp}
    for name in ("rms_joint_spread_rad", "start_error_rad", "end_error_rad"):
        v = getattr(plan, name)
        if v is not None:
            out[name] = [float(x) for x in v]
    if plan.ee_spread_cm is not None:
        out["ee_spread_cm"] = float(plan.ee_spread_cm)
    return out


def _floats(report: dict[str, Any], key: str) -> np.ndarray | None:
    v = report.get(key)
    return None if v is None else np.asarray(v, dtype=np.float64)


def plan_from_report(arrays: dict[str, np.ndarray], report: dict[str, Any]) -> ArmPlan:
    """An :class:`ArmPlan` from its saved arrays (``t``, ``q``, ``mean``, ``covariance``,
    ``band``, optionally ``pca_mean`` and ``pca_components``) and its learning report (the
    session file's way back)."""
    return ArmPlan(
        gesture=str(report["gesture"]),
        demo_ids=tuple(str(d) for d in report["demos"]),
        t=arrays["t"],
        q=arrays["q"],
        mean=arrays["mean"],
        covariance=arrays["covariance"],
        band=arrays["band"],
        pca_mean=arrays.get("pca_mean"),
        pca_components=arrays.get("pca_components"),
        n_components=int(report["n_components"]),
        pca_variance_kept=float(report["pca_variance_kept"]),
        rms_joint_error_rad=np.asarray(report["rms_joint_error_rad"], dtype=np.float64),
        ee_error_cm=float(report["ee_error_cm"]),
        time_warp=str(report.get("time_warp", "normalised")),
        rms_joint_spread_rad=_floats(report, "rms_joint_spread_rad"),
        ee_spread_cm=None if report.get("ee_spread_cm") is None else float(report["ee_spread_cm"]),
        start_error_rad=_floats(report, "start_error_rad"),
        end_error_rad=_floats(report, "end_error_rad"),
    )


#: The series of an arm reproduction kept in a session (each float64 (K,)).
ARM_RUN_SERIES: tuple[str, ...] = ("t", *(f"q{i}" for i in range(7)), "ee_x", "ee_y", "ee_z")


def reproduce_plan(
    plan: ArmPlan, model: SawyerModel | None = None
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The simulated Sawyer playing ``plan.q`` at ``plan.t``: ``(summary, series)``.

    ``series``: :data:`ARM_RUN_SERIES` (t s, q0..q6 rad, the flange's ee_x, ee_y, ee_z m in the
    base frame by forward kinematics); ``summary``: ``kind`` ``"arm"``, ``gesture``,
    ``duration_s``, ``samples``, ``within_limits`` (every sample inside the joint limits and
    every step inside the velocity limits), ``max_velocity_fraction`` (max |dq/dt| / limit),
    ``rms_joint_error_rad`` and ``ee_error_cm`` (the plan's).
    """
    m = model or load_sawyer()
    t = np.asarray(plan.t, dtype=np.float64)
    q = np.asarray(plan.q, dtype=np.float64)
    ee = m.forward(q)[:, -1, :3, 3]
    vel = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    frac = float(np.max(vel / m.velocity_limits)) if len(t) > 1 else 0.0
    inside = bool(np.all(m.within_limits(q))) and frac <= 1.0 + 1e-9
    series = {"t": t}
    for i in range(7):
        series[f"q{i}"] = np.ascontiguousarray(q[:, i])
    for i, axis in enumerate("xyz"):
        series[f"ee_{axis}"] = np.ascontiguousarray(ee[:, i])
    summary = {
        "kind": "arm",
        "gesture": plan.gesture,
        "duration_s": plan.duration_s,
        "samples": len(t),
        "within_limits": inside,
        "max_velocity_fraction": frac,
        "rms_joint_error_rad": [float(x) for x in plan.rms_joint_error_rad],
        "ee_error_cm": float(plan.ee_error_cm),
    }
    return summary, {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in series.items()}


# -- kinesthetic correction ---------------------------------------------------------------------


def raised_cosine(u: np.ndarray) -> np.ndarray:
    """w(u) = (1 + cos πu)/2 for |u| < 1, else 0: 1 at 0, falling smoothly to 0 at ±1."""
    u = np.asarray(u, dtype=np.float64)
    return np.where(np.abs(u) < 1.0, 0.5 * (1.0 + np.cos(np.pi * u)), 0.0)


#: The closest two keyframes of a correction may be [s].
MIN_KEYFRAME_GAP_S = 0.01


def corrected_trajectory(
    t: np.ndarray,
    q: np.ndarray,
    keyframes: Sequence[tuple[float, Any]],
    *,
    width_s: float = 0.8,
    model: SawyerModel | None = None,
) -> np.ndarray:
    """The kinesthetic correction of a joint trajectory (what the studio records as a
    kinesthetic demonstration): ``(T, 7)`` rad.

    ``t`` (T,) s and ``q`` (T, 7) rad the trajectory played; ``keyframes`` ``[(t_k, q_k (7,))]``
    the poses the operator set at times t_k. Returns

        q'(t) = q(t) + Σ_k w((t − t_k)/width_s) · d_k,

    w the raised cosine (:func:`raised_cosine`), then clipped and rate-limited into Sawyer's
    limits (:meth:`SawyerModel.limit_trajectory`). With keyframes at least ``width_s`` apart
    d_k = q_k − q(t_k), the blend of each keyframe alone; closer ones overlap, and the d_k
    solve Σ_j w((t_k − t_j)/width_s) d_j = q_k − q(t_k), so q' still passes through every
    pose set (before the limits). Two keyframes at one time: the later in the list wins.
    Nothing changes farther than ``width_s`` from every keyframe.
    """
    m = model or load_sawyer()
    tt = np.asarray(t, dtype=np.float64)
    qq = np.asarray(q, dtype=np.float64)
    if tt.ndim != 1 or qq.shape != (len(tt), 7) or len(tt) < 2:
        raise DataError(
            f"a correction needs t (T,) and q (T, 7), T >= 2; got {tt.shape}, {qq.shape}"
        )
    if not (isinstance(width_s, int | float) and math.isfinite(width_s) and width_s > 0):
        raise ConfigError(
            f"width_s: expected a positive number of seconds, got {width_s!r}", field="width_s"
        )
    byt: dict[float, np.ndarray] = {}
    for i, kf in enumerate(keyframes):
        try:
            tk, qk = kf
            tk = float(tk)
            qk = np.asarray(qk, dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError(
                f"keyframes[{i}]: expected (t, q) with q 7 angles in rad", field="keyframes"
            ) from None
        if qk.shape != (7,) or not np.all(np.isfinite(qk)) or not math.isfinite(tk):
            raise ConfigError(
                f"keyframes[{i}]: expected a finite time and 7 finite angles, got q of shape "
                f"{qk.shape}",
                field="keyframes",
            )
        if not tt[0] <= tk <= tt[-1]:
            raise ConfigError(
                f"keyframes[{i}]: t = {tk:g} s is outside the trajectory [{tt[0]:g}, {tt[-1]:g}] s",
                field="keyframes",
            )
        byt[tk] = qk
    out = qq.copy()
    if byt:
        tks = np.array(sorted(byt))
        # two poses a hair apart would ask for a step no window can make (the blend's system
        # turns singular): refused; a keyframe at the very same time replaces the earlier one
        close = np.flatnonzero(np.diff(tks) < MIN_KEYFRAME_GAP_S)
        if close.size:
            a, b = tks[close[0]], tks[close[0] + 1]
            raise ConfigError(
                f"keyframes at t = {a:g} s and {b:g} s are {b - a:.3g} s apart; keep keyframes "
                f"at least {MIN_KEYFRAME_GAP_S:g} s apart (one at the same time replaces the "
                "other)",
                field="keyframes",
            )
        target = np.stack([byt[x] for x in tks])  # (K, 7)
        at = np.column_stack([np.interp(tks, tt, qq[:, j]) for j in range(7)])
        W = raised_cosine((tks[:, None] - tks[None, :]) / width_s)  # (K, K), 1 on the diagonal
        d = np.linalg.lstsq(W, target - at, rcond=None)[0]
        out = out + raised_cosine((tt[:, None] - tks[None, :]) / width_s) @ d
    return m.limit_trajectory(out, tt)


# -- studio run and studio stream on an arm session ---------------------------------------------


def _metrics(plan: ArmPlan) -> dict[str, Any]:
    return {
        "gesture": plan.gesture,
        "demos": list(plan.demo_ids),
        "n_components": plan.n_components,
        "pca_variance_kept": plan.pca_variance_kept,
        "rms_joint_error_rad": [float(x) for x in plan.rms_joint_error_rad],
        "ee_error_cm": plan.ee_error_cm,
        "duration_s": plan.duration_s,
    }


def arm_report(pipe: Pipeline) -> dict[str, Any]:
    """The ``arm`` section of ``studio run`` on an arm session: ``frames``, ``valid_fraction``,
    ``dropped`` (counts by reason, summing to the frames dropped) over every source; the shown
    gesture's (``gesture``) learned ``rms_joint_error_rad`` (per joint), ``ee_error_cm``,
    ``pca_variance_kept``, ``n_components`` (and requested), ``duration_s``, ``time_warp`` and
    the takes' own spread (``rms_joint_spread_rad``, ``ee_spread_cm``: the floor no single
    trajectory beats); ``gestures``: each
    gesture's metrics (``gesture``, ``demos``, ``n_components``, ``pca_variance_kept``,
    ``rms_joint_error_rad``, ``ee_error_cm``, ``duration_s``; or ``error`` where it cannot be
    learned); ``recordings``: per source its demonstration id, origin, gesture, selection,
    frames, valid fraction and drops."""
    p = pipe.params
    demos = arm_demonstrations(pipe)
    frames = sum(d.frames for _, d in demos)
    kept = sum(len(d.t) for _, d in demos)
    dropped: dict[str, int] = {}
    for _, d in demos:
        for r, n in d.dropped.items():
            dropped[r] = dropped.get(r, 0) + n
    plan = arm_plan(pipe)
    gestures = []
    for g in gesture_names(p, [rid for rid, _ in demos]):
        try:
            gestures.append(_metrics(arm_plan(pipe, g)))
        except ConfigError as exc:
            gestures.append({"gesture": g, "demos": [], "error": str(exc)})
    src_kind = {s.id: s.kind for s in pipe.sources}
    return {
        "mapping": p.arm.mapping,
        "frames": frames,
        "valid_fraction": kept / frames if frames else 0.0,
        "dropped": dropped,
        "gesture": plan.gesture,
        "demos": list(plan.demo_ids),
        "n_components": plan.n_components,
        "n_components_requested": p.arm.n_components,
        "pca_variance_kept": plan.pca_variance_kept,
        "rms_joint_error_rad": [float(x) for x in plan.rms_joint_error_rad],
        "ee_error_cm": plan.ee_error_cm,
        "time_warp": plan.time_warp,
        "rms_joint_spread_rad": [float(x) for x in plan.rms_joint_spread_rad],
        "ee_spread_cm": plan.ee_spread_cm,
        "duration_s": plan.duration_s,
        "warnings": arm_warnings(pipe, plan),
        "joints": list(JOINT_NAMES),
        "gestures": gestures,
        "recordings": [
            {
                "id": rid,
                "demo": demo_id(rid),
                "origin": ORIGINS.get(src_kind[rid], src_kind[rid]),
                "gesture": gesture_of(p, rid),
                "selected": demo_id(rid) not in p.demos.excluded,
                "frames": d.frames,
                "valid_fraction": d.valid_fraction,
                "dropped": d.dropped,
            }
            for rid, d in demos
        ],
    }


def arm_trajectory(
    pipe: Pipeline,
    *,
    source: Literal["learned", "recording"] = "learned",
    recording: str | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """What ``studio stream`` sends: ``t`` (n,) s and ``q`` (n, 7) rad.

    ``learned``: the shown gesture's generalised joint trajectory (feasible for Sawyer,
    :func:`arm_plan`); ``recording``: one source's valid arm frames as they were shown (the
    arm paper's Kinect PC streamed them live), ``recording`` naming it (default: the first).
    """
    if source == "learned":
        plan = arm_plan(pipe)
        return plan.t, plan.q
    if source != "recording":
        raise ConfigError(f"--source: expected learned or recording, got {source!r}")
    ids = [s.id for s in pipe.sources]
    rid = recording or next(iter(ids), None)
    if rid not in ids:
        raise ConfigError(
            f"--recording: no recording {rid!r} in the session; it has {', '.join(ids) or 'none'}"
        )
    d = arm_demo(pipe, rid)
    if len(d.t) < 2:
        raise ConfigError(f"recording {rid}: fewer than 2 valid arm frames ({d.dropped})")
    return d.t - d.t[0], d.q
