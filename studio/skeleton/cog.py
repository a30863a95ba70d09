"""Whole-body centre of gravity from Kinect v2 joints, segment by segment.

Table: de Leva P. (1996) "Adjustments to Zatsiorsky–Seluyanov's segment inertia parameters",
J. Biomech. 29(9):1223–1230, Table 4 (joint-centre endpoints). For each segment the mass is a
fraction of body mass and the centre of mass (CM) lies a fraction of the way from the proximal to
the distal endpoint. The whole-body CoG is the mass-weighted mean of the segment CMs::

    c_s = p_prox + λ_s (p_dist - p_prox),     CoG = Σ_s m_s c_s / Σ_s m_s

Mapping onto the 25 Kinect joints (approximations are marked):

========== ============================= ====== ======= ====== =======
segment    Kinect endpoints              mass ♂ CM ♂    mass ♀ CM ♀
========== ============================= ====== ======= ====== =======
head+neck  Head (CM at the joint) [1]    0.0694 —       0.0668 —
trunk      SpineShoulder → mid-hips [2]  0.4346 0.5138  0.4257 0.4964
upper arm  Shoulder → Elbow              0.0271 0.5772  0.0255 0.5754
forearm    Elbow → Wrist                 0.0162 0.4574  0.0138 0.4559
hand       Hand (CM at the joint) [3]    0.0061 —       0.0056 —
thigh      Hip → Knee                    0.1416 0.4095  0.1478 0.3612
shank      Knee → Ankle                  0.0433 0.4459  0.0481 0.4416
foot       Ankle → Foot, CM 0.5 [4]      0.0137 —       0.0129 —
========== ============================= ====== ======= ====== =======

[1] de Leva puts the head CM at 50.02 % (♀ 48.41 %) of vertex → C7; the vertex is not tracked
    and Kinect's Head joint sits near the middle of the head, i.e. near that point.
[2] Trunk C7 (cervicale) → mid-hip-joint-centres at 51.38 % (♀ 49.64 %); Kinect's SpineShoulder is
    the spine point at shoulder height, close to C7.
[3] Hand CM is at 79 % of wrist → 3rd metacarpal head; Kinect's Hand joint is on the palm, close.
[4] Foot CM is at 44.15 % of heel → toe tip; heel and toe tip are not tracked, and the
    ankle–Foot-joint midpoint lies near that point.
The fractions add up to 1.0000 (♂) and 0.9999 (♀).

Missing joints: a hand falls back to the wrist, the head to the neck, mid-hips to SpineBase, a
foot to the ankle and SpineShoulder to the neck or the mid-shoulder point; a segment with a
missing endpoint is left out and the masses renormalised
while at least ``min_mass_fraction`` of the body is present, and below that the CoG falls back to
the pelvis (SpineBase or mid-hips), whose horizontal position is within a few cm of the CoG in
upright stance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from studio.errors import ConfigError, DataError
from studio.skeleton.model import JOINT_INDEX, N_JOINTS

Sex = Literal["male", "female"]

#: Per-frame method codes of :class:`CogResult.method`.
COG_FULL, COG_PARTIAL, COG_PELVIS, COG_NONE = 0, 1, 2, 3


@dataclass(frozen=True)
class SegmentParameters:
    """One segment of the table: endpoints (joint names, ``"mid-hips"`` allowed), mass, CM."""

    name: str
    proximal: str
    distal: str
    mass_fraction: float
    com_fraction: float


def _table(sex: Sex) -> tuple[SegmentParameters, ...]:
    # (name, proximal, distal, mass ♂, CM ♂, mass ♀, CM ♀) — de Leva 1996, Table 4.
    rows = [
        ("head", "Head", "Head", 0.0694, 0.0, 0.0668, 0.0),
        ("trunk", "SpineShoulder", "mid-hips", 0.4346, 0.5138, 0.4257, 0.4964),
    ]
    for side in ("Left", "Right"):
        rows += [
            (
                f"upper_arm_{side.lower()}",
                f"Shoulder{side}",
                f"Elbow{side}",
                0.0271,
                0.5772,
                0.0255,
                0.5754,
            ),
            (
                f"forearm_{side.lower()}",
                f"Elbow{side}",
                f"Wrist{side}",
                0.0162,
                0.4574,
                0.0138,
                0.4559,
            ),
            (f"hand_{side.lower()}", f"Hand{side}", f"Hand{side}", 0.0061, 0.0, 0.0056, 0.0),
            (f"thigh_{side.lower()}", f"Hip{side}", f"Knee{side}", 0.1416, 0.4095, 0.1478, 0.3612),
            (
                f"shank_{side.lower()}",
                f"Knee{side}",
                f"Ankle{side}",
                0.0433,
                0.4459,
                0.0481,
                0.4416,
            ),
            (f"foot_{side.lower()}", f"Ankle{side}", f"Foot{side}", 0.0137, 0.5, 0.0129, 0.5),
        ]
    k = 3 if sex == "male" else 5
    return tuple(SegmentParameters(r[0], r[1], r[2], r[k], r[k + 1]) for r in rows)  # type: ignore[arg-type]


DE_LEVA_1996_MALE = _table("male")
DE_LEVA_1996_FEMALE = _table("female")

#: A joint that stands in for another when it is missing.
_FALLBACK = {
    "Head": "Neck",
    "HandLeft": "WristLeft",
    "HandRight": "WristRight",
    "FootLeft": "AnkleLeft",
    "FootRight": "AnkleRight",
}


@dataclass(frozen=True)
class CogResult:
    """Centre of gravity per frame.

    Attributes
    ----------
    points
        ``(T, 3)`` metres, same frame as the joints; NaN where nothing could be computed.
    method
        ``(T,)`` int8: 0 full table, 1 renormalised over the segments present, 2 pelvis
        fallback, 3 none.
    mass_fraction
        ``(T,)`` fraction of body mass whose segments were present.
    """

    points: np.ndarray
    method: np.ndarray
    mass_fraction: np.ndarray


def _first_finite(*candidates: np.ndarray) -> np.ndarray:
    out = candidates[0].copy()
    for c in candidates[1:]:
        bad = ~np.isfinite(out).all(axis=1)
        out[bad] = c[bad]
    return out


def _joint(positions: np.ndarray, name: str) -> np.ndarray:
    if name == "SpineShoulder":
        mid = 0.5 * (
            positions[:, JOINT_INDEX["ShoulderLeft"]] + positions[:, JOINT_INDEX["ShoulderRight"]]
        )
        return _first_finite(
            positions[:, JOINT_INDEX[name]], positions[:, JOINT_INDEX["Neck"]], mid
        )
    if name == "mid-hips":
        mid = 0.5 * (positions[:, JOINT_INDEX["HipLeft"]] + positions[:, JOINT_INDEX["HipRight"]])
        base = positions[:, JOINT_INDEX["SpineBase"]]
        return np.where(np.isfinite(mid).all(axis=1, keepdims=True), mid, base)
    p = positions[:, JOINT_INDEX[name]]
    if name in _FALLBACK:
        q = positions[:, JOINT_INDEX[_FALLBACK[name]]]
        p = np.where(np.isfinite(p).all(axis=1, keepdims=True), p, q)
    return p


def centre_of_gravity(
    positions: np.ndarray, *, sex: Sex = "male", min_mass_fraction: float = 0.85
) -> CogResult:
    """Segment-mass-weighted centre of gravity (equation and table in the module docstring).

    Parameters
    ----------
    positions
        ``(T, 25, 3)`` joint positions in metres (any frame), NaN where missing.
    sex
        Which column of de Leva's table.
    min_mass_fraction
        Below this fraction of body mass present, fall back to the pelvis. 0.85 tolerates both
        arms (9.9 %) or a shank and a foot (5.7 %) missing; a missing leg (19.9 %) falls back.

    Returns
    -------
    CogResult
    """
    if positions.ndim != 3 or positions.shape[1:] != (N_JOINTS, 3):
        raise DataError(f"positions must be (T, {N_JOINTS}, 3), got {positions.shape}")
    if sex not in ("male", "female"):
        raise ConfigError(f"sex must be 'male' or 'female', got {sex!r}")
    if not 0 < min_mass_fraction <= 1:
        raise ConfigError(f"min_mass_fraction must be in (0, 1], got {min_mass_fraction}")
    table = DE_LEVA_1996_MALE if sex == "male" else DE_LEVA_1996_FEMALE
    t = positions.shape[0]
    total = np.zeros((t, 3))
    mass = np.zeros(t)
    for seg in table:
        prox = _joint(positions, seg.proximal)
        dist = _joint(positions, seg.distal)
        cm = prox + seg.com_fraction * (dist - prox)
        ok = np.isfinite(cm).all(axis=1)
        total[ok] += seg.mass_fraction * cm[ok]
        mass[ok] += seg.mass_fraction
    points = np.full((t, 3), np.nan)
    method = np.full(t, COG_NONE, dtype=np.int8)
    full_mass = sum(s.mass_fraction for s in table)
    enough = mass >= min_mass_fraction * full_mass - 1e-12
    points[enough] = total[enough] / mass[enough, None]
    method[enough] = np.where(mass[enough] >= full_mass - 1e-9, COG_FULL, COG_PARTIAL)
    pelvis = _joint(positions, "mid-hips")
    fall = ~enough & np.isfinite(pelvis).all(axis=1)
    points[fall] = pelvis[fall]
    method[fall] = COG_PELVIS
    return CogResult(points=points, method=method, mass_fraction=mass / full_mass)
