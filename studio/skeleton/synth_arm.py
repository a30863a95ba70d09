"""A synthetic demonstrator of right-arm gestures, in Kinect v2 format, with its true angles.

The arm paper's system (Ogenyi, Ju and Liu, "An Intuitive Robot Learning from Human
Demonstration") teaches three gestures, each shown three times: the right arm raised toward the
right, toward the robot (forward, at the sensor), and pointing upward. Here a person stands facing
a tilted Kinect and performs one gesture per take: rest, a minimum-jerk reach to the gesture's
pose, a hold, and back to rest. Every take differs (the pose by a few degrees, the timing, the
stance, the sensor); the arm's seven angles are known exactly (:mod:`studio.skeleton.arm`, whose
:func:`~studio.skeleton.arm.pose_arm` builds the arm), and the real artefacts are added in camera
space: depth-dependent jitter, runs of INFERRED thumbs and hand tips with an offset (Kinect tracks
them badly), a few INFERRED elbows, and short dropouts with no body. Everything is drawn from one
``numpy.random.Generator`` seeded by ``seed``.

``python -m studio.skeleton.synth_arm --out DIR`` writes the nine takes (NTU RGB+D text, which
keeps the inferred joints; ``--format kinectron`` for Kinectron JSON) with
their truth (``.truth.npz``: ``t``, ``angles`` (T, 7) rad, ``tracked`` (T,) bool) beside.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from studio.errors import ConfigError
from studio.skeleton.arm import ANGLE_NAMES, pose_arm, trunk_frame
from studio.skeleton.floor import floor_frame, normal_from_tilt
from studio.skeleton.model import JOINT_INDEX as J
from studio.skeleton.model import N_JOINTS, BodyTrack, Confidence, Recording, Source
from studio.skeleton.synth import body_joints

#: The gestures: (azimuth, elevation, upper-arm roll, elbow flexion, forearm twist, wrist
#: flexion, hand roll) in degrees at the gesture's pose (see :data:`ANGLE_NAMES`).
GESTURES: dict[str, tuple[float, ...]] = {
    "right": (-90.0, 80.0, 0.0, 20.0, 0.0, 15.0, 0.0),
    "forward": (-10.0, 85.0, -20.0, 15.0, 10.0, 15.0, 0.0),
    "up": (-30.0, 155.0, 0.0, 12.0, 0.0, 12.0, 0.0),
}
#: The arm at rest, hanging at the side (degrees).
REST: tuple[float, ...] = (-20.0, 12.0, 0.0, 25.0, 0.0, 15.0, 0.0)
ARM_JOINTS = (
    "ShoulderRight",
    "ElbowRight",
    "WristRight",
    "HandRight",
    "HandTipRight",
    "ThumbRight",
)


@dataclass(frozen=True)
class GestureTruth:
    """What a take really was: ``angles`` (T, 7) rad at ``t`` (T,) s; ``tracked`` (T,) bool the
    frames where every joint the angles need is tracked (so a reader can tell artefacts from
    errors); the sensor's height [m] and tilt [deg]; the gesture's name and pose (7,) rad."""

    gesture: str
    t: np.ndarray
    angles: np.ndarray
    tracked: np.ndarray
    pose: np.ndarray
    sensor_height_m: float
    tilt_deg: float


def _min_jerk(u: np.ndarray) -> np.ndarray:
    """10u³ − 15u⁴ + 6u⁵ on [0, 1] (Flash and Hogan 1985): a reach's smooth time course."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2)


def gesture_angles(
    gesture: str, rng: np.random.Generator, rate_hz: float = 30.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A take's time course: ``t`` (T,) s, ``angles`` (T, 7) rad, and the pose reached (7,) rad.

    Rest 0.6–1.0 s; a reach whose fastest joint peaks at 0.75–1.05 rad/s (a demonstration for
    a robot is shown slowly: Sawyer's shoulder turns at 1.3 rad/s; a minimum-jerk reach of Δ in
    T peaks at 1.875 Δ / T), at least 1.5 s; a hold 0.5–1.0 s; the return like the reach; rest
    0.5–0.8 s; the pose
    varies by 6° (1σ) per angle, the rest by 3°; a slight tremor (0.3°) all along.
    """
    if gesture not in GESTURES:
        raise ConfigError(f"gesture: expected one of {', '.join(GESTURES)}, got {gesture!r}")
    pose = np.radians(np.asarray(GESTURES[gesture]) + rng.normal(0.0, 6.0, 7))
    rest = np.radians(np.asarray(REST) + rng.normal(0.0, 3.0, 7))
    rest[1] = max(rest[1], np.radians(5.0))
    travel = float(np.max(np.abs(pose - rest)))

    def reach() -> float:
        return max(1.5, 1.875 * travel / rng.uniform(0.75, 1.05))

    spans = [rng.uniform(0.6, 1.0), reach(), rng.uniform(0.5, 1.0), reach(), rng.uniform(0.5, 0.8)]
    edges = np.cumsum([0.0, *spans])
    t = np.arange(0.0, edges[-1], 1.0 / rate_hz)
    up = _min_jerk((t - edges[1]) / spans[1])
    down = _min_jerk((t - edges[3]) / spans[3])
    s = up - down  # 0 at rest, 1 at the pose
    angles = rest + s[:, None] * (pose - rest)
    angles = angles + np.radians(0.3) * np.sin(
        2 * np.pi * rng.uniform(3.0, 6.0, 7) * t[:, None] + rng.uniform(0, 6.3, 7)
    )
    return t, angles, pose


def synthesize_gesture(
    gesture: str,
    *,
    seed: int = 0,
    rate_hz: float = 30.0,
    artefacts: bool = True,
    sensor_height_m: float | None = None,
    tilt_deg: float | None = None,
    name: str | None = None,
) -> tuple[Recording, GestureTruth]:
    """One take of ``gesture`` (one of :data:`GESTURES`) by a person facing the Kinect."""
    rng = np.random.default_rng(seed)
    t, angles, pose = gesture_angles(gesture, rng, rate_hz)
    n = len(t)
    stature = float(rng.uniform(1.60, 1.90))
    h_cam = float(rng.uniform(0.8, 1.2) if sensor_height_m is None else sensor_height_m)
    tilt = float(rng.uniform(5.0, 12.0) if tilt_deg is None else tilt_deg)
    distance = float(rng.uniform(2.2, 2.8))
    facing = math.pi + float(rng.normal(0.0, 0.15))  # toward the sensor, give or take 9°
    pelvis = np.array([distance, float(rng.normal(0.0, 0.15))])
    lat = np.array([-math.sin(facing), math.cos(facing)])
    fwd = np.array([math.cos(facing), math.sin(facing)])
    prints = [pelvis + 0.11 * lat - 0.02 * fwd, pelvis - 0.11 * lat - 0.02 * fwd]
    sway = 0.004 * np.column_stack(
        [np.sin(2 * np.pi * 0.25 * t + rng.uniform(0, 6.3)), np.sin(2 * np.pi * 0.2 * t)]
    )
    state = {
        "pelvis": pelvis + sway,
        "bob": np.zeros(n),
        "heading": np.full(n, facing),
        "foot_l": np.column_stack([np.tile(prints[0], (n, 1)), np.zeros(n)]),
        "foot_r": np.column_stack([np.tile(prints[1], (n, 1)), np.zeros(n)]),
        "fh_l": np.full(n, facing),
        "fh_r": np.full(n, facing),
        "arm": np.zeros((n, 2)),
        "lean": np.full(n, float(rng.uniform(0.0, 0.05))),
    }
    floor_joints = body_joints(state, stature)
    # The right arm from its angles, in the body's own trunk frame (floor frame).
    R, _, _ = trunk_frame(floor_joints)
    lengths = (0.186 * stature, 0.146 * stature, 0.095 * stature, 0.03 * stature)
    arm = pose_arm(angles, lengths=lengths)  # (T, 6, 3) in the trunk frame, from the shoulder
    shoulder = floor_joints[:, J["ShoulderRight"]]
    for k, joint in enumerate(ARM_JOINTS):
        floor_joints[:, J[joint]] = shoulder + np.einsum("tij,tj->ti", R, arm[:, k])

    rot, trans = floor_frame(normal_from_tilt(tilt), h_cam)
    cam = (floor_joints - trans) @ rot  # p_c = Rᵀ (p_f − t)
    conf = np.full((n, N_JOINTS), int(Confidence.TRACKED), dtype=np.uint8)
    present = np.ones(n, dtype=bool)
    if artefacts:
        depth = np.maximum(cam[..., 2], 0.5)
        cam = cam + rng.normal(size=cam.shape) * (0.003 * (depth / 2.5) ** 2)[..., None]
        for joint, runs, offset in (("ThumbRight", 4, 0.03), ("HandTipRight", 3, 0.025)):
            for _ in range(runs):
                a = int(rng.integers(0, max(n - 10, 1)))
                b = min(n, a + int(rng.integers(5, 25)))
                conf[a:b, J[joint]] = Confidence.INFERRED
                cam[a:b, J[joint]] += rng.normal(0.0, offset, 3)
        if rng.random() < 0.7:  # the elbow, occluded for a moment
            a = int(rng.integers(0, max(n - 6, 1)))
            conf[a : a + int(rng.integers(2, 6)), J["ElbowRight"]] = Confidence.INFERRED
        for _ in range(int(rng.integers(0, 3))):  # a frame or three with no body
            a = int(rng.integers(1, n - 4))
            present[a : a + int(rng.integers(1, 4))] = False
    cam = np.round(cam, 4)
    positions = np.where(present[:, None, None], cam, np.nan)
    conf[~present] = Confidence.MISSING
    required = [J[j] for j in ("SpineBase", "SpineShoulder", "ShoulderLeft", *ARM_JOINTS[:3])]
    tracked = present & (conf[:, required] == Confidence.TRACKED).all(axis=1)
    body_id = str(int(rng.integers(72057594037927936, 72057594037999999)))
    label = name or f"{gesture} seed={seed}"
    recording = Recording(
        times=t,
        bodies=(BodyTrack(body_id, positions, conf),),
        source=Source(
            path=f"<arm gesture {label}>",
            format="synthetic",
            notes=(
                f"synthetic arm demonstrator: gesture {gesture}, seed {seed}, sensor "
                f"{h_cam:.3f} m, tilt {tilt:.2f}°, stature {stature:.2f} m",
            ),
        ),
        metadata={"generator": "studio.skeleton.synth_arm", "seed": str(seed), "gesture": gesture},
    )
    truth = GestureTruth(gesture, t, angles, tracked, pose, h_cam, tilt)
    return recording, truth


def write_gestures(
    out: str | Path,
    *,
    takes: int = 3,
    gestures: Sequence[str] = tuple(GESTURES),
    seed: int = 0,
    fmt: str = "kinectron",
) -> list[Path]:
    """Write ``takes`` takes of each gesture with its truth beside (``GESTURE_K.truth.npz``);
    returns the recordings' paths. ``fmt``: ``"kinectron"`` (``GESTURE_K.json.gz``; Kinectron
    JSON has no per-joint state, so the inferred thumbs and hand tips read back as tracked) or
    ``"ntu"`` (``GESTURE_K.skeleton``, NTU RGB+D text, which keeps them, as the example session
    does)."""
    from studio.skeleton.readers import write_kinectron
    from studio.skeleton.readers.ntu import dumps_ntu

    if fmt not in ("kinectron", "ntu"):
        raise ConfigError(f"format: expected kinectron or ntu, got {fmt!r}", field="format")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for gi, gesture in enumerate(gestures):
        for k in range(takes):
            rec, truth = synthesize_gesture(gesture, seed=seed + 100 * gi + k)
            if fmt == "ntu":
                path = out / f"{gesture}_{k + 1}.skeleton"
                path.write_bytes(dumps_ntu(rec))
            else:
                path = write_kinectron(out / f"{gesture}_{k + 1}.json.gz", rec)
            np.savez(
                out / f"{gesture}_{k + 1}.truth.npz",
                t=truth.t,
                angles=truth.angles,
                tracked=truth.tracked,
                names=np.array(ANGLE_NAMES),
            )
            paths.append(path)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="folder to write the takes into")
    parser.add_argument("--takes", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--format",
        choices=("ntu", "kinectron"),
        default="ntu",
        help="NTU RGB+D text (default: keeps the inferred joints) or Kinectron JSON (does not)",
    )
    args = parser.parse_args(argv)
    for p in write_gestures(args.out, takes=args.takes, seed=args.seed, fmt=args.format):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
