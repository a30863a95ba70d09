"""Learning an arm gesture (issue 9 §5): DTW time-warping, the ends, K, the honest metrics."""

from __future__ import annotations

import time

import numpy as np
import pytest

from studio.errors import ConfigError
from studio.pipeline.arm import (
    ArmDemonstration,
    arm_learning_report,
    arm_metrics,
    arm_plan,
    end_pose,
    fit_phase_gmm,
    joint_table_bytes,
    learn_arm,
    plan_from_report,
    sawyer_from_angles,
)
from studio.pipeline.params import ArmParams
from studio.robot.sawyer import load_sawyer
from studio.session import Session
from studio.skeleton.synth_arm import GESTURES, REST

MODEL = load_sawyer()


def _min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2)


def _take(
    gesture: str, seed: int, rest: float, reach: float, hold: float, end: float
) -> ArmDemonstration:
    """Rest, a minimum-jerk reach, a hold, the return, a rest [s] at 30 Hz, as Sawyer joints;
    the pose varies by 4° per angle and the rest by 2° (as synth_arm, without the skeleton);
    ``reach`` scales the reach whose fastest joint peaks at 0.9 rad/s (Sawyer's shoulder turns
    at 1.33 rad/s: a demonstration for the robot is shown slowly)."""
    rng = np.random.default_rng(seed)
    pose = np.radians(np.asarray(GESTURES[gesture]) + rng.normal(0, 4.0, 7))
    rest_pose = np.radians(np.asarray(REST) + rng.normal(0, 2.0, 7))
    reach *= max(1.5, 1.875 * float(np.max(np.abs(pose - rest_pose))) / 0.9)
    spans = [rest, reach, hold, reach, end]
    edges = np.cumsum([0.0, *spans])
    t = np.arange(0.0, edges[-1], 1 / 30)
    s = _min_jerk((t - edges[1]) / spans[1]) - _min_jerk((t - edges[3]) / spans[3])
    angles = rest_pose + s[:, None] * (pose - rest_pose)
    q = sawyer_from_angles(angles) + np.radians(0.3) * rng.standard_normal((len(t), 7))
    return ArmDemonstration(
        t=t, q=q, frames=len(t), reason=np.full(len(t), ""), mapping="direct", angles=None
    )


def _takes(gesture: str = "right") -> list[ArmDemonstration]:
    """Three takes whose rest and hold phases last very differently (0.3–1.5 s)."""
    return [
        _take(gesture, 1, rest=0.3, reach=0.9, hold=0.4, end=1.2),
        _take(gesture, 2, rest=1.5, reach=1.1, hold=1.4, end=0.4),
        _take(gesture, 3, rest=0.8, reach=1.0, hold=0.8, end=0.8),
    ]


def test_dtw_keeps_the_trajectory_with_takes_of_different_timing() -> None:
    demos = _takes()
    dtw = learn_arm(demos, time_warp="dtw", model=MODEL)
    norm = learn_arm(demos, time_warp="normalised", model=MODEL)
    assert dtw.time_warp == "dtw" and norm.time_warp == "normalised"
    # the demonstrations agree once aligned: their spread (the floor) is the pose's variation
    # only, and the learned trajectory is within a degree of it on every joint
    assert np.all(dtw.rms_joint_error_rad <= dtw.rms_joint_spread_rad + np.radians(1.0))
    assert dtw.ee_error_cm < dtw.ee_spread_cm + 2.0
    # on normalised time the same takes are misaligned: a much larger spread, and a mean that
    # is far from each take (a blurred reach)
    assert norm.rms_joint_spread_rad.max() > 2 * dtw.rms_joint_spread_rad.max()
    assert norm.rms_joint_error_rad.max() > 2 * dtw.rms_joint_error_rad.max()
    # the reproduction lasts the mean duration and stays within Sawyer's limits
    T = np.mean([d.t[-1] - d.t[0] for d in demos])
    assert dtw.t[0] == 0.0 and dtw.t[-1] == pytest.approx(T)
    assert np.all(MODEL.within_limits(dtw.q))
    steps = np.abs(np.diff(dtw.q, axis=0)) / np.diff(dtw.t)[:, None]
    assert np.all(steps <= MODEL.velocity_limits + 1e-9)


@pytest.mark.parametrize("gesture", ["right", "up"])
def test_the_ends_stay_at_the_demonstrations_start_and_end(gesture: str) -> None:
    demos = _takes(gesture)
    skill = learn_arm(demos, model=MODEL)
    # five phases (rest, reach, hold, return, rest): the held-out reconstruction error takes 5
    assert skill.n_components == 5
    assert np.degrees(skill.start_error_rad).max() < 1.5  # measured 0.3–0.4°
    assert np.degrees(skill.end_error_rad).max() < 1.5
    # without the reflection at the ends the GMR's within-component line overshoots there
    # (measured with K = 4: 12.8° → 8.3° for right, 26° → 18° for up)
    bare = learn_arm(demos, model=MODEL, n_components=4, reflect=0.0)
    kept = learn_arm(demos, model=MODEL, n_components=4)
    worst = [max(np.degrees(s.start_error_rad).max(), np.degrees(s.end_error_rad).max())
             for s in (bare, kept)]  # fmt: skip
    assert worst[1] < worst[0] - 3.0


def test_seven_d_learning_keeps_its_components_along_the_phase() -> None:
    # in 7-D a k-means start groups the rest before the gesture with the rest after it (the same
    # pose); the time-based start keeps the components ordered along the phase
    demos = _takes("up")
    skill = learn_arm(demos, pca=None, n_components=5, model=MODEL)
    means_s = skill.model.gmm.means[:, 0]
    assert np.all(np.diff(means_s) > 0.08)
    # within 3° of the floor (measured 2.3° over it on j1; a k-means start: 16–30° over)
    assert np.all(skill.rms_joint_error_rad <= skill.rms_joint_spread_rad + np.radians(3.0))
    # deterministic: the same data give the same mixture
    X = np.concatenate(skill.model.training_data)
    a, b = fit_phase_gmm(X, 5), fit_phase_gmm(X, 5)
    np.testing.assert_array_equal(a.means, b.means)
    assert a.converged


def test_the_metric_is_against_each_demonstration_and_the_spread_is_its_floor() -> None:
    rng = np.random.default_rng(0)
    g = np.linspace(0.0, 1.0, 120)
    base = np.column_stack([np.sin(np.pi * g) * (k + 1) * 0.2 for k in range(7)])
    aligned = [base + rng.normal(0, 0.03, base.shape) for _ in range(3)]
    t = g * 5.0
    mean = np.mean(aligned, axis=0)
    times = [t, t, t]
    m = arm_metrics(t, mean, times, aligned, [g, g, g], aligned, model=MODEL)
    # the pointwise mean's error is the spread itself (the spread is computed as exactly that)
    np.testing.assert_allclose(m["rms_joint_error_rad"], m["rms_joint_spread_rad"], rtol=1e-12)
    assert m["ee_error_cm"] == pytest.approx(m["ee_spread_cm"], rel=1e-9)
    # and no other trajectory beats it on any joint
    other = arm_metrics(t, mean + 0.02 * np.sin(7 * g)[:, None], times, aligned, [g] * 3, aligned)
    assert np.all(other["rms_joint_error_rad"] > m["rms_joint_spread_rad"])
    # the error is taken per demonstration, not against their mean: with one demonstration
    # shifted by 0.1 rad the error of the mean grows by the RMS of the shift spread over three
    shifted = [aligned[0] + 0.1, aligned[1], aligned[2]]
    s = arm_metrics(t, mean, times, shifted, [g] * 3, shifted)
    assert np.all(s["rms_joint_error_rad"] > m["rms_joint_error_rad"] + 0.03)
    # start and end against the demonstrations' own start and end poses (each the median of
    # its first / last 0.2 s, on its own clock), averaged
    start = np.mean([end_pose(t, y, "start") for y in aligned], axis=0)
    end = np.mean([end_pose(t, y, "end") for y in aligned], axis=0)
    np.testing.assert_allclose(m["start_error_rad"], np.abs(mean[0] - start), rtol=1e-12)
    np.testing.assert_allclose(m["end_error_rad"], np.abs(mean[-1] - end), rtol=1e-12)
    near = t <= 0.2
    np.testing.assert_array_equal(end_pose(t, aligned[0], "start"), np.median(aligned[0][near], 0))


def test_time_warp_is_a_parameter_of_the_session() -> None:
    assert ArmParams().time_warp == "dtw"
    s = Session(name="warp", kind="arm")
    for k, d in enumerate(_takes()):
        s.add_source(f"right_{k + 1}.csv", joint_table_bytes(d.t, d.q), kind="joints")
    dtw = s.learn()
    assert dtw.plan.time_warp == "dtw" and dtw.report["time_warp"] == "dtw"
    for key in ("rms_joint_spread_rad", "start_error_rad", "end_error_rad"):
        assert len(dtw.report[key]) == 7
    assert dtw.report["ee_spread_cm"] > 0
    s.update_params({"arm.time_warp": "normalised"})
    assert not s.learned_is_current()
    norm = s.learn()
    assert norm.plan.time_warp == "normalised"
    assert not np.allclose(norm.plan.q, dtw.plan.q)
    assert norm.plan.rms_joint_error_rad.max() > dtw.plan.rms_joint_error_rad.max()
    # the saved form (report + arrays) gives the plan back with its metrics
    arrays = {k: getattr(norm.plan, k) for k in ("t", "q", "mean", "covariance", "band")}
    back = plan_from_report(arrays, arm_learning_report(s.pipeline, norm.plan))
    assert back.time_warp == "normalised"
    np.testing.assert_array_equal(back.rms_joint_spread_rad, norm.plan.rms_joint_spread_rad)
    np.testing.assert_array_equal(back.end_error_rad, norm.plan.end_error_rad)
    with pytest.raises(ConfigError):
        s.update_params({"arm.time_warp": "stretch"})
    with pytest.raises(ConfigError, match="time_warp"):
        learn_arm(_takes(), time_warp="stretch")
    assert arm_plan(s.pipeline) is norm.plan or np.array_equal(arm_plan(s.pipeline).q, norm.plan.q)


def test_learning_one_gesture_is_fast() -> None:
    demos = _takes("up")  # ~9 s takes at 30 Hz; K auto fits 3 × 3 held-out mixtures and one more
    learn_arm(demos, model=MODEL)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        learn_arm(demos, model=MODEL)
        times.append(time.perf_counter() - t0)
    assert float(np.median(times)) < 0.3
