"""The body model and the one in-memory recording type every reader produces.

Body model: Kinect v2's 25 joints in ``JointType`` order. Other skeletons (Azure Kinect's 32
joints, BVH hierarchies) are mapped onto it by their readers.

Frame convention for :class:`Recording` positions: metres, right-handed, the *sensor* frame of
Kinect v2 (x to the sensor's left, y up relative to the sensor's tilt, z out of the lens). Gravity
is not known at this stage; the floor fit (``studio.skeleton.floor``) finds it. Formats with a
world frame (BVH) keep theirs, converted to metres and right-handed with y up.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "SpineBase", "SpineMid", "Neck", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
    "SpineShoulder", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight",
)  # fmt: skip
N_JOINTS = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

#: Parent of each joint in the Kinect v2 tree (SpineBase is the root, parent -1).
JOINT_PARENTS: tuple[int, ...] = (
    -1, 0, 20, 2,
    20, 4, 5, 6,
    20, 8, 9, 10,
    0, 12, 13, 14,
    0, 16, 17, 18,
    1, 7, 6, 11, 10,
)  # fmt: skip

#: The 24 bones as (parent, child) index pairs, for drawing and bone-length checks.
BONES: tuple[tuple[int, int], ...] = tuple((p, c) for c, p in enumerate(JOINT_PARENTS) if p >= 0)


class Confidence(IntEnum):
    """Per-joint confidence on one scale for every format."""

    MISSING = 0  #: not tracked / out of range / no value in the file
    INFERRED = 1  #: inferred, occluded or low confidence
    TRACKED = 2  #: tracked (Kinect v2 Tracked, Azure MEDIUM or HIGH)


@dataclass(frozen=True)
class Source:
    """Where a recording came from.

    ``path``, ``format``, ``sha256`` and ``notes`` are the provenance of the original recording:
    ``format`` is a short name (``"ntu"``, ``"kinectron"``, ``"k4abt_json"``, ``"k4abt_csv"``,
    ``"bvh"``, ``"native"``); ``notes`` are human-readable lines about conversions the reader made
    (units, axis flips, joint mappings, dropped channels). A native zip stores and gives back
    this provenance unchanged, so for a recording read from a native file ``path`` is the file
    the zip was made from.

    ``read_from`` is the file this recording was actually read from (what messages name; see
    :attr:`file`), empty for a recording made in memory. It is not provenance: it is not part of
    equality and the native writer does not store it, so a native round trip gives back an equal
    ``Source``.
    """

    path: str
    format: str
    sha256: str = ""
    notes: tuple[str, ...] = ()
    read_from: str = field(default="", compare=False)

    @property
    def file(self) -> str:
        """The file to name in messages: ``read_from`` when known, else ``path``."""
        return self.read_from or self.path


@dataclass(frozen=True)
class BodyTrack:
    """One tracked body, aligned to its recording's time axis.

    Attributes
    ----------
    body_id
        The body/tracking id as a string (Kinect ids are 64-bit and must not become floats).
    positions
        ``(T, 25, 3)`` float64 metres; NaN in frames where the body is absent.
    confidence
        ``(T, 25)`` uint8 on the :class:`Confidence` scale; 0 where the body is absent.
    """

    body_id: str
    positions: np.ndarray
    confidence: np.ndarray

    def __post_init__(self) -> None:
        if self.positions.ndim != 3 or self.positions.shape[1:] != (N_JOINTS, 3):
            raise ValueError(f"positions must be (T, {N_JOINTS}, 3), got {self.positions.shape}")
        if self.confidence.shape != self.positions.shape[:2]:
            raise ValueError(
                f"confidence must be {self.positions.shape[:2]}, got {self.confidence.shape}"
            )

    @property
    def present(self) -> np.ndarray:
        """``(T,)`` bool: frames in which the body appears at all."""
        return np.isfinite(self.positions).all(axis=2).any(axis=1)


@dataclass(frozen=True)
class Recording:
    """A skeleton recording as every reader returns it.

    Attributes
    ----------
    times
        ``(T,)`` float64 seconds, strictly increasing (not necessarily uniform).
    bodies
        The bodies seen, each aligned to ``times``. A frame with no body keeps its time stamp.
    source
        Provenance: file, format, checksum, conversion notes.
    """

    times: np.ndarray
    bodies: tuple[BodyTrack, ...]
    source: Source
    metadata: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.times.ndim != 1:
            raise ValueError(f"times must be (T,), got {self.times.shape}")
        for body in self.bodies:
            if body.positions.shape[0] != self.times.shape[0]:
                raise ValueError(
                    f"body {body.body_id} has {body.positions.shape[0]} frames, "
                    f"recording has {self.times.shape[0]}"
                )

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.times[-1] - self.times[0]) if self.n_frames > 1 else 0.0

    def body(self, body_id: str) -> BodyTrack:
        """The body with this id; ``KeyError`` listing the ids present otherwise."""
        for b in self.bodies:
            if b.body_id == body_id:
                return b
        raise KeyError(f"no body {body_id!r}; bodies are {[b.body_id for b in self.bodies]}")
