"""The demonstrator's right arm as seven anatomical angles, by the vector approach.

The arm paper (Ogenyi, Ju and Liu, "An Intuitive Robot Learning from Human Demonstration";
venue not given in the project's notes) computes the arm's joint angles from the Kinect joints
by vectors between them. This module does that for the right arm and knows no
robot: mapping the angles onto a robot's joints is the pipeline's arm chain.

Trunk frame (right-handed, per frame): z up = SpineShoulder − SpineBase; y to the person's left =
ShoulderLeft − ShoulderRight made orthogonal to z; x forward = y × z (out of the chest). The arm's
vectors, in that frame: upper arm u = Elbow − Shoulder, forearm f = Wrist − Elbow, hand
h = HandTip − Wrist, thumb t = Thumb − Hand. The angles (radians):

=================  ==========================================================================
shoulder_azimuth   az = atan2(u_y, u_x): the direction the upper arm is raised toward, about z
                   (0 forward, −π/2 to the right side, π/2 across the chest)
shoulder_elevation el = arccos(−u_z / |u|): 0 hanging down, π/2 horizontal, π straight up
upper_arm_roll     the plane of u and f about u: the angle, about û, from the zero-roll
                   direction r₀ = R_z(az)·R_y(−el)·x̂ (where a forearm flexed forward points when
                   the arm is raised without rotation) to f's part perpendicular to u
elbow_flexion      the angle between u and f (0 straight)
forearm_twist      the plane of f and h against the plane of u and f: the angle, about f̂, from
                   n₁ = u × f to n₂ = f × h
wrist_flexion      the angle between f and h
hand_roll          the thumb about h: the angle, about ĥ, from n₂ to t's part perpendicular to h
=================  ==========================================================================

Where an angle is not observable it is held, so that the arm stays where it is seen. With the
arm hanging or pointing straight up the azimuth is undefined (at el = 0 only az + roll is): it
follows its measurement with a gain w = smoothstep((ε − e₀)/(e₁ − e₀)), ε = min(el, π − el),
(e₀, e₁) = ``elevation_band`` (w = 1 above e₁: measured; 0 below e₀: held),
az ← wrap(az + w·wrap(az_measured − az)), and the roll, measured from that azimuth's r₀, carries
the rest of the rotation (the elbow then lies within |u|·sin e₁·lag of where it is seen).
Likewise the twist with the wrist nearly straight (``wrist_band``; the hand roll carries it) and
the roll with the elbow nearly straight (``elbow_band``, where it barely moves the forearm). With
the thumb or the hand tip not tracked (Kinect tracks them badly), the angles they give are held
at their last valid values (a neutral 0 before the first). Every angle lies in (−π, π].

Validity per frame (the arm paper's "only valid resolved joint angles"; the robot's limits are
checked by the pipeline): every required joint tracked (not inferred), the vectors longer than
their floors, shoulder, elbow and wrist not collinear (elbow flexion at least
``min_elbow_flexion``: the upper-arm roll is undefined on a straight arm), every angle finite.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from studio.skeleton.model import JOINT_INDEX, BodyTrack, Confidence

#: The seven angles, in order (columns of :attr:`ArmAngles.angles`).
ANGLE_NAMES: tuple[str, ...] = (
    "shoulder_azimuth",
    "shoulder_elevation",
    "upper_arm_roll",
    "elbow_flexion",
    "forearm_twist",
    "wrist_flexion",
    "hand_roll",
)
#: Why a frame is not valid (the codes of :attr:`ArmAngles.reason`).
REASONS: tuple[str, ...] = ("untracked", "short_vector", "collinear", "not_finite")


@dataclass(frozen=True)
class ArmOptions:
    """What the angles need and where they stop being observable.

    ``required``: joints that must be tracked (not inferred) in a valid frame. ``held``: joints
    whose angles are held while they are not tracked (hand tip: wrist flexion and forearm twist;
    thumb: hand roll). Floors in metres and radians.
    """

    required: tuple[str, ...] = (
        "SpineBase",
        "SpineShoulder",
        "ShoulderLeft",
        "ShoulderRight",
        "ElbowRight",
        "WristRight",
    )
    held: tuple[str, ...] = ("HandTipRight", "ThumbRight", "HandRight")
    min_segment_m: float = 0.10  # upper arm and forearm (adults: about 0.3 and 0.25 m)
    min_hand_m: float = 0.02
    min_trunk_m: float = 0.10  # SpineBase–SpineShoulder and the shoulder width
    min_elbow_flexion: float = float(np.radians(3.0))
    elevation_band: tuple[float, float] = (float(np.radians(5.0)), float(np.radians(20.0)))
    wrist_band: tuple[float, float] = (float(np.radians(4.0)), float(np.radians(12.0)))
    elbow_band: tuple[float, float] = (float(np.radians(3.0)), float(np.radians(10.0)))
    min_thumb_m: float = 0.01


@dataclass(frozen=True)
class ArmAngles:
    """The right arm's angles over a recording.

    ``t`` (T,) s; ``angles`` (T, 7) rad in :data:`ANGLE_NAMES` order (NaN where a frame has no
    arm at all); ``valid`` (T,) bool; ``reason`` (T,) str: "" for a valid frame, else the first
    of :data:`REASONS` that fails; ``held`` (T, 7) bool: the angle was held, not measured;
    ``trunk`` (T, 3, 3): the trunk frame's axes (columns x, y, z) in the recording's frame;
    ``vectors`` (T, 4, 3) m: u, f, h, t in the trunk frame.
    """

    t: np.ndarray
    angles: np.ndarray
    valid: np.ndarray
    reason: np.ndarray
    held: np.ndarray
    trunk: np.ndarray
    vectors: np.ndarray
    options: ArmOptions = field(default_factory=ArmOptions)

    @property
    def dropped(self) -> dict[str, int]:
        """Frames not valid, counted by reason (the counts sum to the frames dropped)."""
        return {
            r: int(np.count_nonzero(self.reason == r)) for r in REASONS if (self.reason == r).any()
        }


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``v / |v|`` along the last axis (NaN where |v| = 0) and |v|."""
    n = np.linalg.norm(v, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n[..., None], n


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(…,) the angle between vectors, atan2(|a × b|, a·b): exact near 0 and π too."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.einsum("...i,...i", a, b))


def _signed_angle(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(…,) the angle from a to b about the unit ``axis`` (a, b perpendicular to it)."""
    return np.arctan2(np.einsum("...i,...i", np.cross(a, b), axis), np.einsum("...i,...i", a, b))


def _rotate(v: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: ``v`` turned by ``angle`` about the unit ``axis`` (broadcast over frames)."""
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    k = axis
    return v * c + np.cross(k, v) * s + k * np.einsum("...i,...i", k, v)[..., None] * (1 - c)


def _hold(
    values: np.ndarray, ok: np.ndarray, neutral: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """``values`` where ``ok``, else the last ok value before (``neutral`` before the first);
    and where it was held."""
    idx = np.where(ok, np.arange(len(values)), -1)
    np.maximum.accumulate(idx, out=idx)
    out = np.where(idx >= 0, values[np.maximum(idx, 0)], neutral)
    return out, ~ok


def _wrap(a: np.ndarray | float) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _gain(x: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """smoothstep((x − lo)/(hi − lo)): 0 below the band, 1 above it (NaN → 0)."""
    lo, hi = band
    u = np.clip((np.nan_to_num(x, nan=lo) - lo) / (hi - lo), 0.0, 1.0)
    return u * u * (3 - 2 * u)


def _follow(measured: np.ndarray, gain: np.ndarray, neutral: float = 0.0) -> np.ndarray:
    """An angle in (−π, π] that follows its measurement by ``gain`` per frame, the short way
    round: a_k = wrap(a_{k−1} + g_k · wrap(m_k − a_{k−1})) (a_{−1} = ``neutral``; NaN
    measurements hold)."""
    out = np.empty(len(measured))
    a = neutral
    for k, (m, g) in enumerate(zip(measured, gain, strict=True)):
        if np.isfinite(m) and g > 0:
            a = float(_wrap(a + g * float(_wrap(m - a))))
        out[k] = a
    return out


def zero_roll_direction(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """(…, 3) r₀ = R_z(az)·R_y(−el)·x̂ in the trunk frame: where the forearm of an arm raised
    to (az, el) without rotation points when flexed (perpendicular to the upper arm)."""
    ca, sa, ce, se = np.cos(azimuth), np.sin(azimuth), np.cos(elevation), np.sin(elevation)
    return np.stack([ca * ce, sa * ce, se], axis=-1)


def upper_arm_direction(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """(…, 3) û = R_z(az)·R_y(−el)·(−ẑ) in the trunk frame."""
    ca, sa, ce, se = np.cos(azimuth), np.sin(azimuth), np.cos(elevation), np.sin(elevation)
    return np.stack([ca * se, sa * se, -ce], axis=-1)


def trunk_frame(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, 3, 3) trunk axes (columns x forward, y left, z up) from (T, 25, 3) joints, and the
    trunk's and shoulders' lengths (T,) m."""
    j = JOINT_INDEX
    up, trunk_len = _unit(positions[:, j["SpineShoulder"]] - positions[:, j["SpineBase"]])
    across = positions[:, j["ShoulderLeft"]] - positions[:, j["ShoulderRight"]]
    width = np.linalg.norm(across, axis=-1)
    left, _ = _unit(across - up * np.einsum("ti,ti->t", across, up)[:, None])
    forward = np.cross(left, up)
    return np.stack([forward, left, up], axis=-1), trunk_len, width


def arm_angles(track: BodyTrack, t: np.ndarray, options: ArmOptions | None = None) -> ArmAngles:
    """The right arm's seven angles and their validity per frame (see the module docstring).

    ``track``: a body with (T, 25, 3) joints [m] and their confidence; ``t`` (T,) s.
    """
    o = options or ArmOptions()
    j = JOINT_INDEX
    p = np.asarray(track.positions, dtype=np.float64)
    conf = np.asarray(track.confidence)
    T = len(p)
    R, trunk_len, width = trunk_frame(p)

    def local(v: np.ndarray) -> np.ndarray:  # sensor frame → trunk frame: Rᵀ v
        return np.einsum("tji,tj->ti", R, v)

    S, E, W = p[:, j["ShoulderRight"]], p[:, j["ElbowRight"]], p[:, j["WristRight"]]
    u = local(E - S)
    f = local(W - E)
    h = local(p[:, j["HandTipRight"]] - W)
    th = local(p[:, j["ThumbRight"]] - p[:, j["HandRight"]])
    uh, lu = _unit(u)
    fh, lf = _unit(f)
    hh, lh = _unit(h)

    with np.errstate(invalid="ignore"):
        elevation = np.arccos(np.clip(-uh[:, 2], -1.0, 1.0))
        az_raw = np.arctan2(uh[:, 1], uh[:, 0])
        # the azimuth is undefined hanging down (el = 0) and pointing straight up (el = π)
        g_az = _gain(np.minimum(elevation, np.pi - elevation), o.elevation_band)
        azimuth = _follow(az_raw, g_az)
        az_held = g_az < 1.0
        r0 = zero_roll_direction(azimuth, elevation)
        f_perp, _ = _unit(f - uh * np.einsum("ti,ti->t", f, uh)[:, None])
        flexion = _angle_between(u, f)
        g_roll = _gain(flexion, o.elbow_band)
        roll = _follow(_signed_angle(r0, f_perp, uh), g_roll)

        tip_ok = conf[:, j["HandTipRight"]] == Confidence.TRACKED
        wrist_raw = _angle_between(f, h)
        wrist_ok = tip_ok & np.isfinite(wrist_raw) & (lh >= o.min_hand_m)
        wrist, wrist_held = _hold(wrist_raw, wrist_ok)
        n1, _ = _unit(np.cross(u, f))
        n2_raw, _ = _unit(np.cross(f, h))
        twist_raw = _signed_angle(n1, n2_raw, fh)
        g_twist = np.where(wrist_ok, _gain(wrist_raw, o.wrist_band), 0.0)
        twist = _follow(twist_raw, g_twist)
        twist_held = g_twist < 1.0
        twist_ok = g_twist > 0
        # The reference of the hand roll: the f–h plane's normal, of the twist in use (held
        # with a straight wrist, so that the roll carries the rotation there).
        n2 = _rotate(n1, fh, twist)
        axis = np.where(twist_ok[:, None], hh, fh)  # a straight wrist: h ≈ f
        t_perp, lt = _unit(th - axis * np.einsum("ti,ti->t", th, axis)[:, None])
        roll_raw = _signed_angle(n2, t_perp, axis)
        thumb_ok = (
            (conf[:, j["ThumbRight"]] == Confidence.TRACKED)
            & (conf[:, j["HandRight"]] == Confidence.TRACKED)
            & (lt >= o.min_thumb_m)
            & np.isfinite(roll_raw)
        )
        hand_roll, roll_held = _hold(roll_raw, thumb_ok)

    angles = np.stack([azimuth, elevation, roll, flexion, twist, wrist, hand_roll], axis=1)
    held = np.zeros((T, 7), dtype=bool)
    held[:, 0], held[:, 2], held[:, 4] = az_held, g_roll < 1.0, twist_held
    held[:, 5], held[:, 6] = wrist_held, roll_held

    reason = np.full(T, "", dtype=object)
    required = [j[name] for name in o.required]
    untracked = (conf[:, required] != Confidence.TRACKED).any(axis=1)
    short = (
        ~(lu >= o.min_segment_m)
        | ~(lf >= o.min_segment_m)
        | ~(trunk_len >= o.min_trunk_m)
        | ~(width >= o.min_trunk_m)
    )
    collinear = ~(flexion >= o.min_elbow_flexion)
    not_finite = ~np.isfinite(angles).all(axis=1)
    for code, bad in zip(REASONS, (untracked, short, collinear, not_finite), strict=True):
        reason[(reason == "") & bad] = code
    vectors = np.stack([u, f, h, th], axis=1)
    return ArmAngles(
        t=np.asarray(t, dtype=np.float64),
        angles=angles,
        valid=reason == "",
        reason=reason,
        held=held,
        trunk=R,
        vectors=vectors,
        options=o,
    )


def pose_arm(
    angles: np.ndarray,
    *,
    lengths: tuple[float, float, float, float] = (0.30, 0.26, 0.18, 0.06),
) -> np.ndarray:
    """The arm's joints in the trunk frame from its angles: the inverse of :func:`arm_angles`.

    ``angles`` (…, 7) rad; ``lengths`` upper arm, forearm, wrist to hand tip, thumb [m].
    Returns (…, 6, 3) m, relative to the shoulder: Shoulder, Elbow, Wrist, Hand, HandTip, Thumb
    (the hand halfway to the tip, the thumb from the hand). Used by the synthetic demonstrator
    and the tests (angles known exactly).
    """
    a = np.asarray(angles, dtype=np.float64)
    az, el, roll, flex, twist, wrist, hand_roll = np.moveaxis(a, -1, 0)
    lu, lf, lh, lt = lengths
    uh = upper_arm_direction(az, el)
    r = _rotate(zero_roll_direction(az, el), uh, roll)
    fh = np.cos(flex)[..., None] * uh + np.sin(flex)[..., None] * r
    n1, _ = _unit(np.cross(uh, fh))
    d = _rotate(np.cross(n1, fh), fh, twist)  # f × d is n1 turned by the twist: n₂
    hh = np.cos(wrist)[..., None] * fh + np.sin(wrist)[..., None] * d
    n2, _ = _unit(np.cross(fh, hh))
    thumb = _rotate(n2, hh, hand_roll)
    S = np.zeros_like(uh)
    E = S + lu * uh
    W = E + lf * fh
    H = W + 0.5 * lh * hh
    tip = W + lh * hh
    th = H + lt * thumb + 0.3 * lt * hh
    return np.stack([S, E, W, H, tip, th], axis=-2)
