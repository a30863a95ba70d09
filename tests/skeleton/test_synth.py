"""The synthetic demonstrator: determinism, range, artefacts, files and the defaults."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from studio.errors import ConfigError
from studio.skeleton.model import Confidence
from studio.skeleton.readers import read_recording, write_kinectron, write_ntu
from studio.skeleton.segment import analyse_recording
from studio.skeleton.synth import (
    DEFAULTS,
    KINECT_RANGE_M,
    c_shape_path,
    check_in_view,
    straight_line_path,
    synthesize,
    write_defaults,
)

DEFAULT = Path(__file__).resolve().parents[2] / "sessions" / "default"


def test_same_seed_same_recording_other_seed_other_recording() -> None:
    a, ta = synthesize(c_shape_path(), n_walks=2, seed=3)
    b, tb = synthesize(c_shape_path(), n_walks=2, seed=3)
    c, _ = synthesize(c_shape_path(), n_walks=2, seed=4)
    assert [x.body_id for x in a.bodies] == [x.body_id for x in b.bodies]
    for x, y in zip(a.bodies, b.bodies, strict=True):
        np.testing.assert_array_equal(x.positions, y.positions)
        np.testing.assert_array_equal(x.confidence, y.confidence)
    assert ta.walks == tb.walks and ta.sensor_height_m == tb.sensor_height_m
    assert a.n_frames != c.n_frames or not np.array_equal(
        a.bodies[0].positions, c.bodies[0].positions, equal_nan=True
    )


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_camera_pose_walks_and_range(seed: int) -> None:
    rec, truth = synthesize(straight_line_path(), n_walks=5, seed=seed)
    assert 0.8 <= truth.sensor_height_m <= 1.2 and 8.0 <= truth.tilt_deg <= 15.0
    assert len(truth.walks) == 5 and len(truth.returns) == 4
    person = [
        b for b in rec.bodies if b.body_id != (rec.bodies[-1].body_id if truth.ghost else None)
    ]
    z = np.concatenate([b.positions[..., 2][np.isfinite(b.positions[..., 2])] for b in person])
    assert KINECT_RANGE_M[0] < z.min() and z.max() < KINECT_RANGE_M[1]
    # Walks differ from one another.
    durations = [b - a for a, b in truth.walks]
    assert np.std(durations) > 0.05
    # The truth's CoG ends each walk near the path's end.
    for _t, xy in truth.walk_tracks():
        assert np.linalg.norm(xy[-1] - truth.path[-1]) < 0.1
        assert np.linalg.norm(xy[0] - truth.path[0]) < 0.1


def test_artefacts_are_there_and_can_be_switched_off() -> None:
    rec, truth = synthesize(c_shape_path(), n_walks=3, seed=8, ghost=True)
    conf = np.concatenate([b.confidence[b.present] for b in rec.bodies[:-1]])
    frac_inferred = (conf == Confidence.INFERRED).mean()
    assert 0.005 < frac_inferred < 0.12
    assert (conf == Confidence.MISSING).any()
    assert truth.ghost and len(rec.bodies) == truth.id_changes + 2
    present = np.any([b.present for b in rec.bodies[:-1]], axis=0)
    assert (~present).sum() >= 6  # dropouts keep their frames
    clean, _ = synthesize(c_shape_path(), n_walks=3, seed=8, artefacts=False)
    assert len(clean.bodies) == 1 and (clean.bodies[0].confidence == Confidence.TRACKED).all()
    assert clean.bodies[0].present.all()


def test_paths_outside_the_view_are_refused() -> None:
    with pytest.raises(ConfigError, match="depth"):
        synthesize([[1.0, 0.0], [6.0, 0.0]])
    with pytest.raises(ConfigError, match="field of view"):
        check_in_view(np.array([[2.0, -2.0], [2.0, 2.0]]))
    with pytest.raises(ConfigError, match="path must be"):
        synthesize([[2.0, 0.0]])
    # A callable path works.
    rec, truth = synthesize(
        lambda u: np.column_stack([2.0 + 1.5 * u, 0.3 * np.sin(3 * u)]), n_walks=1, seed=1
    )
    assert truth.path.shape == (201, 2) and rec.n_frames > 60


def test_written_ntu_and_kinectron_files_read_back_and_segment(tmp_path: Path) -> None:
    rec, truth = synthesize(straight_line_path(), n_walks=2, seed=9)
    ntu = write_ntu(tmp_path / "w.skeleton", rec)
    kin = write_kinectron(tmp_path / "w.json.gz", rec)
    for path in (ntu, kin):
        back = read_recording(path)
        assert back.n_frames >= rec.n_frames - 20
        an = analyse_recording(back)
        assert len(an.demonstrations) == 2
        assert abs(an.floor.height_m - truth.sensor_height_m) < 0.02


def test_default_recordings_are_remade_byte_identically(tmp_path: Path) -> None:
    written = write_defaults(tmp_path)
    assert [p.name for p in written] == list(DEFAULTS)
    for p in written:
        shipped = DEFAULT / p.name
        assert shipped.stat().st_size < 3_000_000
        assert (
            hashlib.sha256(p.read_bytes()).hexdigest()
            == hashlib.sha256(shipped.read_bytes()).hexdigest()
        )
