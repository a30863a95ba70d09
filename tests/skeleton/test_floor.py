"""Floor: RANSAC fit on synthetic walks, the camera -> floor frame, fallbacks, real files."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studio.errors import ConfigError, DataError
from studio.skeleton.clean import Skeleton, clean_recording
from studio.skeleton.floor import (
    fit_floor,
    fit_plane_ransac,
    floor_frame,
    normal_from_tilt,
    tilt_roll_deg,
)
from studio.skeleton.readers import read_recording
from studio.skeleton.synth import GroundTruth, c_shape_path, straight_line_path, synthesize


@cache
def case(shape: str, seed: int) -> tuple[Skeleton, GroundTruth]:
    path = straight_line_path() if shape == "line" else c_shape_path()
    rec, truth = synthesize(path, n_walks=3, seed=seed)
    return clean_recording(rec)[0], truth


@pytest.mark.parametrize("shape", ["line", "c"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_fit_recovers_sensor_height_within_2_cm_and_tilt_within_1_degree(
    shape: str, seed: int
) -> None:
    skel, truth = case(shape, seed)
    fl = fit_floor(skel)
    assert fl.method == "fit" and fl.ok
    assert abs(fl.height_m - truth.sensor_height_m) < 0.02
    assert abs(fl.tilt_deg - truth.tilt_deg) < 1.0
    assert abs(fl.roll_deg - truth.roll_deg) < 1.0
    assert fl.inlier_fraction > 0.8 and fl.residual_m < 0.015
    assert fl.spread_m[0] > 1.0


def test_floor_frame_is_right_handed_with_x_along_the_optical_axis() -> None:
    n = normal_from_tilt(12.0, 2.0)
    rot, t = floor_frame(n, 1.1)
    assert np.allclose(rot @ rot.T, np.eye(3)) and np.linalg.det(rot) == pytest.approx(1.0)
    assert np.allclose(np.cross(rot[2], rot[0]), rot[1])  # y = z × x
    assert np.allclose(rot[2], n)
    assert rot[0] @ [0, 0, 1] > 0.9 and abs(rot[0] @ n) < 1e-12  # forward, horizontal
    assert np.allclose(t, [0, 0, 1.1])  # the sensor sits 1.1 m above the origin
    # Kinect camera +x is the sensor's left: it must map to floor +y.
    assert rot[1] @ [1, 0, 0] > 0.9
    assert tilt_roll_deg(n) == pytest.approx((12.0, 2.0))


@settings(max_examples=20, deadline=None)
@given(
    tilt=st.floats(-30, 30),
    roll=st.floats(-10, 10),
    height=st.floats(0.3, 2.0),
    seed=st.integers(0, 999),
)
def test_ransac_finds_a_plane_among_outliers(
    tilt: float, roll: float, height: float, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    n = normal_from_tilt(tilt, roll)
    rot, t = floor_frame(n, height)
    floor_pts = np.column_stack(
        [rng.uniform(1, 4, 300), rng.uniform(-1.5, 1.5, 300), rng.normal(0, 0.004, 300)]
    )
    outliers = np.column_stack(
        [rng.uniform(1, 4, 100), rng.uniform(-1.5, 1.5, 100), rng.uniform(0.05, 1.0, 100)]
    )
    cam = (np.vstack([floor_pts, outliers]) - t) @ rot
    normal, d, inl = fit_plane_ransac(cam, threshold_m=0.02, rng=np.random.default_rng(0))
    if normal @ n < 0:
        normal, d = -normal, -d
    assert np.degrees(np.arccos(min(1.0, normal @ n))) < 0.5
    assert d == pytest.approx(height, abs=0.005)
    assert inl[:300].mean() > 0.95 and inl[300:].mean() < 0.1


def standing(skel: Skeleton, truth: GroundTruth) -> Skeleton:
    """The skeleton cut to the first standing pause (before the first walk)."""
    n = int(truth.walks[0][0] * skel.rate_hz) - 5
    fields = ("times", "positions", "confidence", "gap_mask", "long_gap_mask")
    return dataclasses.replace(skel, **{f: getattr(skel, f)[:n] for f in fields})


def test_standing_still_falls_back_to_given_or_default() -> None:
    skel, truth = case("c", 0)
    still = standing(skel, truth)
    fl = fit_floor(still)
    assert fl.method == "default" and not fl.ok
    assert "fit refused: feet spread" in fl.note
    # The default estimate (trunk axis, feet) is rough but sane on a synthetic upright person.
    assert abs(fl.height_m - truth.sensor_height_m) < 0.1
    given = fit_floor(still, sensor_height_m=1.05, tilt_deg=10.0)
    assert given.method == "given" and given.ok
    assert given.height_m == pytest.approx(1.05) and given.tilt_deg == pytest.approx(10.0)
    half = fit_floor(still, tilt_deg=truth.tilt_deg)
    assert half.method == "given" and abs(half.height_m - truth.sensor_height_m) < 0.03
    with pytest.raises(DataError, match="floor fit refused"):
        fit_floor(still, mode="fit")
    with pytest.raises(ConfigError, match="needs sensor_height_m"):
        fit_floor(still, mode="given")
    with pytest.raises(ConfigError, match="tilt must be"):
        fit_floor(still, tilt_deg=95.0)
    # A walk with given values still prefers the fit in auto mode.
    assert fit_floor(skel, sensor_height_m=2.0, tilt_deg=0.0).method == "fit"
    assert fit_floor(skel, sensor_height_m=2.0, tilt_deg=0.0, mode="given").height_m == 2.0


def test_real_azure_squats_fit_from_the_planted_feet(real) -> None:
    skel, _ = clean_recording(read_recording(real.azure))
    fl = fit_floor(skel)
    assert fl.method == "fit" and fl.ok
    assert "from the CoG over the feet" in fl.note  # the trunk leans in squats
    assert 0.6 < fl.height_m < 1.2 and abs(fl.tilt_deg) < 15
    # The feet are on the floor and the head about 1.4 m or more above it.
    pf = fl.to_floor(skel.positions)
    assert np.nanmedian(pf[:, 15, 2]) == pytest.approx(0.02, abs=0.02)
    assert np.nanpercentile(pf[:, 3, 2], 90) > 1.4


def test_real_kinectron_standing_person_falls_back(real) -> None:
    skel, _ = clean_recording(read_recording(real.kinectron))
    fl = fit_floor(skel)
    assert fl.method == "default" and not fl.ok
    assert fit_floor(skel, sensor_height_m=1.0, tilt_deg=0.0).method == "given"


def test_real_bvh_walk_fits_the_floor_at_y_zero(real) -> None:
    skel, _ = clean_recording(read_recording(real.bvh))
    fl = fit_floor(skel)
    assert fl.method == "fit"
    assert np.allclose(fl.normal, [0, 1, 0], atol=0.01)  # BVH is y up
    assert abs(fl.height_m) < 0.1  # the capture origin is on the floor
