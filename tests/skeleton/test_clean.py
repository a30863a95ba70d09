"""Cleaning: body choice, stitching, gaps, spikes, resampling and the report."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from studio.errors import ConfigError, DataError
from studio.skeleton.clean import (
    CleanOptions,
    clean_recording,
    hampel_spikes,
    resample_joints,
    stitch_chains,
)
from studio.skeleton.model import JOINT_INDEX, N_JOINTS, BodyTrack, Confidence, Recording, Source
from studio.skeleton.synth import straight_line_path, synthesize

RAW = CleanOptions(smooth_window_s=0.0)  # no smoothing: counts and values are exact


@cache
def walk(seed: int = 0, artefacts: bool = False, ghost: bool | None = None) -> Recording:
    return synthesize(straight_line_path(), n_walks=1, seed=seed, artefacts=artefacts, ghost=ghost)[
        0
    ]


def linear_recording(n: int = 90, *, rate: float = 30.0, velocity: float = 1.0) -> Recording:
    """One body translating at ``velocity`` m/s along camera x; every joint tracked."""
    t = np.arange(n) / rate
    base = np.linspace(0, 1, N_JOINTS)[:, None] * np.array([0.1, 1.0, 0.05]) + [0.0, -0.8, 2.5]
    pos = base[None] + (velocity * t)[:, None, None] * np.array([1.0, 0.0, 0.0])
    conf = np.full((n, N_JOINTS), Confidence.TRACKED, dtype=np.uint8)
    return Recording(t, (BodyTrack("1", pos, conf),), Source("<linear>", "synthetic"))


def with_body(rec: Recording, **changes: np.ndarray) -> Recording:
    body = dataclasses.replace(rec.bodies[0], **changes)
    return dataclasses.replace(rec, bodies=(body, *rec.bodies[1:]))


def test_demonstrator_is_the_moving_body_not_the_ghost() -> None:
    rec = walk(3, artefacts=True, ghost=True)
    skel, report = clean_recording(rec)
    ghost_id = rec.bodies[-1].body_id
    assert ghost_id not in skel.body_ids
    assert report.step("choose").counts["chains_ignored"] >= 1
    picked, rep2 = clean_recording(rec, body=ghost_id)
    assert picked.body_ids == (ghost_id,)
    assert "chosen by the caller" in rep2.step("choose").summary


def test_unknown_body_id_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="no body 'nobody'"):
        clean_recording(walk(), body="nobody")


def split(rec: Recording, at: int, *, gap: int = 3, jump_m: float = 0.0) -> Recording:
    """Cut body 0 into two ids at frame ``at`` with ``gap`` empty frames, moving the second part."""
    body = rec.bodies[0]
    a_pos, b_pos = body.positions.copy(), body.positions.copy()
    a_conf, b_conf = body.confidence.copy(), body.confidence.copy()
    a_pos[at:] = np.nan
    a_conf[at:] = 0
    b_pos[: at + gap] = np.nan
    b_conf[: at + gap] = 0
    b_pos[at + gap :] += [jump_m, 0.0, 0.0]
    return dataclasses.replace(
        rec, bodies=(BodyTrack("10", a_pos, a_conf), BodyTrack("20", b_pos, b_conf))
    )


def test_stitching_joins_an_id_change_within_the_velocity_gate() -> None:
    rec = split(linear_recording(), 40)
    assert stitch_chains(rec) == [[0, 1]]
    skel, report = clean_recording(rec, RAW)
    assert skel.body_ids == ("10", "20")
    assert report.bodies_merged == 1
    assert "10+20" in report.step("stitch").summary
    # The three empty frames (0.1 s) are filled, not flagged.
    assert not skel.long_gap_mask.any()
    assert report.step("confidence").counts["frames_without_body"] == 3


def test_stitching_refuses_a_jump_or_an_overlap() -> None:
    far = split(linear_recording(), 40, jump_m=2.0)  # 2 m in 0.13 s: 15 m/s
    assert stitch_chains(far) == [[0], [1]]
    rec = linear_recording()
    twin = BodyTrack("2", rec.bodies[0].positions + 0.01, rec.bodies[0].confidence)
    both = dataclasses.replace(rec, bodies=(rec.bodies[0], twin))
    assert stitch_chains(both) == [[0], [1]]
    _, report = clean_recording(both, stitch=False)
    assert report.bodies_merged == 0


def test_short_gaps_are_interpolated_and_long_ones_flagged() -> None:
    rec = linear_recording(120)
    conf = rec.bodies[0].confidence.copy()
    hand, foot = JOINT_INDEX["HandLeft"], JOINT_INDEX["FootRight"]
    conf[20:25, hand] = Confidence.MISSING  # 5 frames = 0.2 s: filled
    conf[50:80, foot] = Confidence.MISSING  # 30 frames = 1.0 s: flagged
    skel, report = clean_recording(with_body(rec, confidence=conf), RAW)
    truth = rec.bodies[0].positions
    assert np.allclose(skel.positions[20:25, hand], truth[20:25, hand], atol=1e-9)
    assert skel.filled_mask[20:25, hand].all()
    assert (skel.confidence[20:25, hand] == Confidence.INFERRED).all()
    assert np.isnan(skel.positions[50:80, foot]).all()
    assert skel.long_gap_mask[50:80, foot].all()
    assert report.samples_interpolated == 5
    assert report.frames_interpolated == 5
    (gap,) = report.long_gaps
    assert gap.joint == "FootRight"
    assert gap.start_s == pytest.approx(50 / 30) and gap.end_s == pytest.approx(79 / 30)
    assert report.step("resample").counts["samples_long_gap"] == 30


def test_inferred_joints_are_gaps_unless_kept() -> None:
    rec = linear_recording()
    conf = rec.bodies[0].confidence.copy()
    conf[30:33, JOINT_INDEX["WristRight"]] = Confidence.INFERRED
    pos = rec.bodies[0].positions.copy()
    pos[30:33, JOINT_INDEX["WristRight"]] += 0.05  # inferred joints are off by centimetres
    noisy = with_body(rec, confidence=conf, positions=pos)
    gap_skel, rep = clean_recording(noisy, RAW)
    assert rep.step("confidence").counts["inferred"] == 3
    assert rep.samples_interpolated == 3
    truth = rec.bodies[0].positions[30:33, JOINT_INDEX["WristRight"]]
    assert np.allclose(gap_skel.positions[30:33, JOINT_INDEX["WristRight"]], truth)
    kept, rep2 = clean_recording(
        noisy, dataclasses.replace(RAW, inferred_as_gap=False, spike_min_m=0.1)
    )
    assert rep2.samples_interpolated == 0
    assert np.allclose(kept.positions[30:33, JOINT_INDEX["WristRight"]], truth + 0.05)


def test_long_inferred_runs_fall_back_to_the_inferred_values() -> None:
    rec = linear_recording()
    conf = rec.bodies[0].confidence.copy()
    conf[:, JOINT_INDEX["SpineShoulder"]] = Confidence.INFERRED  # e.g. derived by a reader
    skel, rep = clean_recording(with_body(rec, confidence=conf), RAW)
    assert np.isfinite(skel.joint("SpineShoulder")).all()
    assert rep.step("resample").counts["samples_from_inferred"] == rec.n_frames
    strict, _ = clean_recording(with_body(rec, confidence=conf), RAW, inferred_in_long_gaps=False)
    assert np.isnan(strict.joint("SpineShoulder")).all()


def test_spikes_on_a_still_person_are_removed_and_jitter_is_kept() -> None:
    rng = np.random.default_rng(5)
    rec = linear_recording(300, velocity=0.0)
    pos = rec.bodies[0].positions + rng.normal(scale=0.002, size=rec.bodies[0].positions.shape)
    hits = [(40, 0), (90, 7), (150, 15), (150, 19), (220, 3)]
    for f, j in hits:
        pos[f, j] += rng.choice([-1, 1]) * np.array([0.0, 0.06, 0.0])
    skel, report = clean_recording(with_body(rec, positions=pos), RAW)
    assert report.spikes_removed == len(hits)
    assert report.step("spikes").counts["frames"] == 4
    for f, j in hits:
        assert abs(skel.positions[f, j, 1] - rec.bodies[0].positions[f, j, 1]) < 0.01


@settings(max_examples=25, deadline=None)
@given(
    velocity=st.floats(0.0, 3.0),
    direction=st.sampled_from([0, 1, 2]),
    seed=st.integers(0, 2**16),
)
@example(velocity=1.0, direction=2, seed=520)  # a walk's last frames: a cut-short window lagged
def test_hampel_keeps_straight_fast_motion_and_finds_spikes(
    velocity: float, direction: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    t = np.arange(60) / 30.0
    p = np.zeros((60, 1, 3))
    p[:, 0, direction] = velocity * t
    p += rng.normal(scale=0.003, size=p.shape)
    assert not hampel_spikes(p).any()
    k = int(rng.integers(5, 55))
    p[k, 0, (direction + 1) % 3] += 0.07
    assert hampel_spikes(p)[k, 0]


def test_resampling_irregular_time_stamps_onto_a_uniform_clock() -> None:
    rng = np.random.default_rng(2)
    times = np.cumsum(rng.uniform(0.02, 0.045, 100))
    times[50:] += 0.3  # the recorder wrote nothing for 0.3 s: a gap, filled (<= 0.5 s)
    pos = np.zeros((100, 1, 3))
    pos[:, 0, 0] = 2.0 * times
    res = resample_joints(times, pos, np.ones((100, 1), bool), rate_hz=30.0, max_gap_s=0.5)
    assert np.allclose(np.diff(res.times), 1 / 30)
    assert np.allclose(res.positions[:, 0, 0], 2.0 * res.times)
    in_gap = (res.times > times[49]) & (res.times < times[50])
    assert res.gap_mask[in_gap, 0].all() and not res.long_gap_mask.any()
    assert not res.gap_mask[~in_gap, 0].any()


def test_synthetic_artefacts_show_up_in_the_report() -> None:
    rec, truth = synthesize(straight_line_path(), n_walks=2, seed=4, ghost=True)
    skel, report = clean_recording(rec)
    assert report.bodies_merged == truth.id_changes
    assert report.step("confidence").counts["inferred"] > 0
    assert report.step("confidence").counts["frames_without_body"] > 0
    assert report.spikes_removed > 0
    assert any(g.joint.startswith("Hand") for g in report.long_gaps)  # the long hand occlusion
    assert [s.name for s in report.steps] == [
        "stitch",
        "choose",
        "confidence",
        "spikes",
        "resample",
        "smooth",
    ]
    assert report.as_dict()["body_ids"] == list(skel.body_ids)
    assert len(report.format().splitlines()) == 6


def test_bad_input_and_options() -> None:
    rec = linear_recording()
    empty = dataclasses.replace(
        rec,
        bodies=(
            BodyTrack(
                "1",
                np.full_like(rec.bodies[0].positions, np.nan),
                np.zeros_like(rec.bodies[0].confidence),
            ),
        ),
    )
    with pytest.raises(DataError, match="no body"):
        clean_recording(empty)
    with pytest.raises(ConfigError, match="spike_window"):
        CleanOptions(spike_window=4)
    with pytest.raises(ConfigError, match="rate_hz"):
        CleanOptions(rate_hz=0)
    with pytest.raises(ConfigError, match="unknown clean option"):
        clean_recording(rec, smoothing="yes")


# ----------------------------------------------------- review fixes: clock bounds, large clocks
def test_a_huge_gap_is_a_data_error_not_a_huge_allocation() -> None:
    rec = linear_recording(90)
    for jump in (1e4, 3.6e6, 1e300):  # 2.8 h, 1000 h, absurd
        times = rec.times.copy()
        times[-1] = jump
        with pytest.raises(DataError, match="largest gap") as info:
            clean_recording(dataclasses.replace(rec, times=times))
        assert "<linear>" in str(info.value)
    times = rec.times.copy()
    times[45:] += 1.0  # an ordinary 1 s pause is fine
    skel, _ = clean_recording(dataclasses.replace(rec, times=times))
    assert skel.n_frames == 90 + 30
    with pytest.raises(DataError, match="limit"):
        resample_joints(
            np.array([0.0, 1e9]), np.zeros((2, 1, 3)), np.ones((2, 1), dtype=bool), rate_hz=30.0
        )


def test_time_stamps_closer_than_one_clock_tick_are_a_data_error() -> None:
    rec = linear_recording(10)
    with pytest.raises(DataError, match="less than one frame"):
        clean_recording(dataclasses.replace(rec, times=np.arange(10) * 1e-9))


@cache
def _default_line() -> Recording:
    from studio.skeleton.readers import read_recording

    path = __import__("pathlib").Path(__file__).resolve().parents[2] / "sessions" / "default"
    return read_recording(path / "straight_line.skeleton")


@pytest.mark.parametrize("offset", [1e5, 1.7e9])
def test_cleaning_does_not_depend_on_the_clock_offset(offset: float) -> None:
    rec = _default_line()
    skel0, rep0 = clean_recording(rec)
    skel1, rep1 = clean_recording(dataclasses.replace(rec, times=rec.times + offset))
    assert rep0.step("resample").counts["samples_filled"] == 1503  # the file's dropouts
    # Same summaries and counts (the largest smoothing change to within the stamps' rounding).
    assert [(s.name, s.summary) for s in rep1.steps] == [(s.name, s.summary) for s in rep0.steps]
    for s0, s1 in zip(rep0.steps, rep1.steps, strict=True):
        assert s1.counts == pytest.approx(s0.counts, rel=1e-4), s0.name
    assert len(rep1.long_gaps) == len(rep0.long_gaps) == 1
    for g0, g1 in zip(rep0.long_gaps, rep1.long_gaps, strict=True):
        assert g0.joint == g1.joint
        assert g1.start_s - offset == pytest.approx(g0.start_s, abs=1e-6)
    assert skel1.n_frames == skel0.n_frames
    np.testing.assert_array_equal(skel1.gap_mask, skel0.gap_mask)
    np.testing.assert_allclose(skel1.positions, skel0.positions, atol=1e-5)
