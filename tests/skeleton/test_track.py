"""Ground track accuracy and the floor -> workspace transform."""

from __future__ import annotations

import json
import math
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studio.errors import ConfigError, DataError
from studio.skeleton.readers import read_recording
from studio.skeleton.segment import Analysis, analyse_recording
from studio.skeleton.synth import GroundTruth, c_shape_path, straight_line_path, synthesize
from studio.skeleton.track import WorkspaceTransform


@cache
def case(shape: str, seed: int) -> tuple[Analysis, GroundTruth]:
    path = straight_line_path() if shape == "line" else c_shape_path()
    rec, truth = synthesize(path, n_walks=3, seed=seed, timestamp_jitter_s=0.004 * (seed % 2))
    return analyse_recording(rec), truth


def rms_to_truth(times: np.ndarray, xy: np.ndarray, truth: GroundTruth) -> float:
    ref = np.column_stack([np.interp(times, truth.times, truth.cog_xy[:, k]) for k in range(2)])
    return float(np.sqrt(np.nanmean(np.sum((xy - ref) ** 2, axis=1))))


@pytest.mark.parametrize("shape", ["line", "c"])
@pytest.mark.parametrize("seed", [0, 1, 5])
def test_ground_track_is_within_3_cm_rms_of_the_walked_cog_path(shape: str, seed: int) -> None:
    an, truth = case(shape, seed)
    assert rms_to_truth(an.track.times, an.track.xy, truth) < 0.03
    for (t, xy), (a, b) in zip(an.demonstration_tracks(), truth.walks, strict=True):
        assert rms_to_truth(t, xy, truth) < 0.03
        assert t[0] == pytest.approx(a, abs=0.3) and t[-1] == pytest.approx(b, abs=0.3)
        # The walk ends where the path ends (the CoG stops over the last footprints).
        assert np.linalg.norm(xy[-1] - truth.path[-1]) < 0.15


def test_real_bvh_walk_gives_a_15_m_ground_track(real) -> None:
    an = analyse_recording(read_recording(real.bvh))
    assert an.track.valid.all()
    assert 14.0 < an.track.length_m < 16.0
    assert (an.track.method <= 1).all()  # no pelvis fallback: the table had what it needed


@settings(max_examples=40, deadline=None)
@given(
    scale=st.floats(0.05, 20),
    rot=st.floats(-10, 10),
    off=st.tuples(st.floats(-100, 100), st.floats(-100, 100)),
    pts=st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=1, max_size=20),
)
def test_workspace_transform_round_trips(
    scale: float, rot: float, off: tuple[float, float], pts: list
) -> None:
    w = WorkspaceTransform(scale, rot, off)
    xy = np.array(pts)
    q = w.apply(xy)
    assert np.allclose(w.inverse(q), xy, atol=1e-8 * max(1.0, scale, 1 / scale) * 100)
    assert np.allclose(w.inverted().apply(q), xy, atol=1e-6)
    again = WorkspaceTransform.from_dict(json.loads(json.dumps(w.to_dict())))
    assert again == w
    # Distances scale by s, angles are kept.
    if len(pts) >= 2:
        d0 = np.linalg.norm(xy[1] - xy[0])
        assert np.linalg.norm(q[1] - q[0]) == pytest.approx(scale * d0, rel=1e-9, abs=1e-9)


def test_workspace_transform_checks_its_values() -> None:
    w = WorkspaceTransform(2.0, math.pi / 2, (1.0, 0.0))
    assert np.allclose(w.apply([1.0, 0.0]), [1.0, 2.0])
    with pytest.raises(ConfigError, match="scale"):
        WorkspaceTransform(0.0)
    with pytest.raises(ConfigError, match="unknown key"):
        WorkspaceTransform.from_dict({"scale": 1, "shear": 2})
    with pytest.raises(ConfigError, match="bad values"):
        WorkspaceTransform.from_dict({"offset_xy": "north"})
    with pytest.raises(DataError, match=r"\(\.\.\., 2\)"):
        w.apply(np.zeros((3, 3)))


def test_fit_box_puts_a_track_inside_the_workspace() -> None:
    an, _ = case("c", 0)
    (_t, xy), *_ = an.demonstration_tracks()
    box = (0.0, -0.5, 1.0, 0.5)
    w = WorkspaceTransform.fit_box(xy, box, margin=0.05)
    q = w.apply(xy)
    assert (q[:, 0] >= -1e-9).all() and (q[:, 0] <= 1.0 + 1e-9).all()
    assert (q[:, 1] >= -0.5 - 1e-9).all() and (q[:, 1] <= 0.5 + 1e-9).all()
    assert w.scale < 1.0
