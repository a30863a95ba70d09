"""The readers on the three real recordings of ``sessions/real`` (see its SOURCES.md)."""

from __future__ import annotations

import gzip
import hashlib
import re
import shutil
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from studio.skeleton.model import JOINT_INDEX, Confidence, Recording
from studio.skeleton.readers import read_recording

J = JOINT_INDEX


def _git_blob(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\x00" % len(data) + data).hexdigest()


@pytest.fixture(scope="module")
def kinectron(real: SimpleNamespace) -> Recording:
    return read_recording(real.kinectron)


@pytest.fixture(scope="module")
def azure(real: SimpleNamespace) -> Recording:
    return read_recording(real.azure)


@pytest.fixture(scope="module")
def walk(real: SimpleNamespace) -> Recording:
    return read_recording(real.bvh)


def test_copies_are_unchanged(real: SimpleNamespace) -> None:
    """Each shipped file still hashes to the git blob of its source (SOURCES.md)."""
    table = real.sources.read_text(encoding="utf-8")
    for path in (real.kinectron, real.azure, real.bvh):
        blob = _git_blob(gzip.decompress(path.read_bytes()))
        row = next(line for line in table.splitlines() if path.name in line)
        assert blob in row, path.name
    licenses = sorted(p.name for p in (real.sources.parent / "licenses").iterdir())
    assert licenses == [
        "LICENSE.PyMO.txt",
        "LICENSE.PyMoCapViewer.txt",
        "LICENSE.kinectron.txt",
    ]


def test_kinectron_real(kinectron: Recording, real: SimpleNamespace) -> None:
    rec = kinectron
    assert rec.source.format == "kinectron"
    assert rec.source.sha256 == hashlib.sha256(real.kinectron.read_bytes()).hexdigest()
    assert rec.n_frames == 286  # 286 records, one body, all time stamps distinct
    assert rec.duration_s == pytest.approx(9.6, abs=0.01)
    gaps_ms = np.diff(rec.times) * 1000
    assert gaps_ms.min() == pytest.approx(1, abs=1e-6)
    assert gaps_ms.max() == pytest.approx(167, abs=1e-6)
    assert np.median(gaps_ms) == pytest.approx(33, abs=1)
    (body,) = rec.bodies
    assert body.body_id == "72057594037928243"  # a 64-bit id kept exactly
    assert (body.confidence == Confidence.TRACKED).all()  # no state in the format
    pos = body.positions
    assert np.isfinite(pos).all()
    assert 2.0 < np.median(pos[:, J["SpineBase"], 2]) < 2.4  # about 2.2 m from the sensor
    # Kinect v2 axes: head above the spine base, right shoulder at +x (facing the sensor).
    assert np.median(pos[:, J["Head"], 1] - pos[:, J["SpineBase"], 1]) > 0.5
    assert np.median(pos[:, J["ShoulderRight"], 0] - pos[:, J["ShoulderLeft"], 0]) > 0.2
    assert rec.metadata["record_startime_ms"] == "1518026639637"


def test_azure_csv_real(azure: Recording) -> None:
    rec = azure
    assert rec.source.format == "k4abt_csv"
    assert rec.n_frames == 1105
    assert rec.duration_s == pytest.approx(36.8, abs=0.01)
    assert np.median(np.diff(rec.times)) == pytest.approx(1 / 30, abs=1e-3)
    (body,) = rec.bodies
    assert body.body_id == "1"
    pos = body.positions
    assert np.isfinite(pos).all()
    # Millimetres became metres: the person is 1.3 to 2.7 m from the camera.
    assert pos[..., 2].min() > 1.0 and pos[..., 2].max() < 3.0
    # About 12 squats: the pelvis moves about 0.41 m vertically (y is up after the rotation).
    assert np.ptp(pos[:, J["SpineBase"], 1]) == pytest.approx(0.41, abs=0.01)
    assert np.median(pos[:, J["Head"], 1] - pos[:, J["SpineBase"], 1]) > 0.3
    assert np.median(pos[:, J["ShoulderRight"], 0] - pos[:, J["ShoulderLeft"], 0]) > 0.2
    counts = np.bincount(body.confidence.ravel(), minlength=3)
    assert counts[Confidence.TRACKED] > 0.9 * body.confidence.size
    assert counts[Confidence.INFERRED] > 0 and counts[Confidence.MISSING] > 0


def test_bvh_walk_real(walk: Recording) -> None:
    rec = walk
    assert rec.source.format == "bvh"
    assert rec.n_frames == 1064
    assert rec.metadata["bvh_unit"] == "inch"  # auto: the figure is about 61 units tall
    assert float(rec.metadata["frame_time_s"]) == pytest.approx(1 / 120, rel=1e-3)
    assert rec.duration_s == pytest.approx(1063 * 0.008333, abs=1e-9)
    (body,) = rec.bodies
    root = body.positions[:, J["SpineBase"]]
    path_m = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1).sum()
    assert path_m / 0.0254 == pytest.approx(590, rel=0.02)  # about 590 inches, 15 m
    assert path_m == pytest.approx(15.0, abs=0.3)
    assert 0.8 < np.median(root[:, 1]) < 1.0  # hips about 0.9 m above the floor (y up)
    assert (body.confidence[:, J["Neck"]] == Confidence.MISSING).all()
    assert np.isnan(body.positions[:, J["Neck"]]).all()
    assert (body.confidence[:, J["SpineShoulder"]] == Confidence.INFERRED).all()
    assert (body.confidence[:, J["KneeLeft"]] == Confidence.TRACKED).all()


def test_bvh_units_scale(real: SimpleNamespace, walk: Recording) -> None:
    cm = read_recording(real.bvh, bvh_unit="cm")
    np.testing.assert_allclose(
        cm.bodies[0].positions * 2.54, walk.bodies[0].positions, rtol=1e-12, atol=1e-12
    )


def test_detection_ignores_the_name(real: SimpleNamespace, tmp_path: Path) -> None:
    for src, fmt in ((real.kinectron, "kinectron"), (real.azure, "k4abt_csv"), (real.bvh, "bvh")):
        plain = tmp_path / f"{fmt}.dat"
        plain.write_bytes(gzip.decompress(src.read_bytes()))
        misnamed = tmp_path / f"{fmt}.txt"
        shutil.copyfile(src, misnamed)  # still gzip inside
        assert read_recording(plain).source.format == fmt
        assert read_recording(misnamed).source.format == fmt


def test_read_times(real: SimpleNamespace) -> None:
    """The Kinectron file reads well under 0.3 s (best of 3, to ride out a busy machine)."""
    for path, limit in ((real.kinectron, 0.3), (real.azure, 0.5), (real.bvh, 0.5)):
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            read_recording(path)
            best = min(best, time.perf_counter() - start)
        assert best < limit, f"{path.name}: {best:.3f} s"


def test_notes_say_what_was_converted(azure: Recording, walk: Recording) -> None:
    assert any("180°" in n for n in azure.source.notes)
    assert any(re.search(r"unit inch \(auto", n) for n in walk.source.notes)
    assert "SpineBase=Hips" in walk.metadata["joint_map"]
