"""An arm session end to end: gestures, selection, learning, reproduction, kinesthetic
correction (issue 9 §4, §5; docs/arm.md)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from studio.errors import ConfigError, InputFileError
from studio.examples import load_example
from studio.pipeline.arm import (
    ARM_RUN_SERIES,
    ArmPlan,
    arm_demos_view,
    arm_frames,
    arm_plan,
    arm_report,
    arm_trajectory,
    corrected_trajectory,
    default_gesture,
    joint_table_bytes,
    raised_cosine,
)
from studio.robot.sawyer import load_sawyer
from studio.session import Session

MODEL = load_sawyer()


def _take(k: int, *, amp: float = 0.6, n: int = 90, duration: float = 4.0) -> tuple:  # type: ignore[type-arg]
    """A smooth joint-space gesture (rest → pose → rest), a little different per take ``k``."""
    t = np.linspace(0.0, duration * (1 + 0.05 * k), n)
    s = np.sin(np.pi * t / t[-1]) ** 2
    rest = np.array([0.0, -0.5, 0.0, 1.0, 0.0, 0.5, 0.0])
    pose = rest + amp * np.array([1.0, -0.5, 0.3, -0.4, 0.2, 0.3, 0.1]) * (1 + 0.03 * k)
    return t, rest + s[:, None] * (pose - rest)


def _joints_session(gestures: tuple[str, ...] = ("wave", "reach"), takes: int = 3) -> Session:
    s = Session(name="joints", kind="arm")
    for gi, g in enumerate(gestures):
        for k in range(takes):
            t, q = _take(k, amp=0.4 + 0.3 * gi)
            s.add_source(f"{g}_{k + 1}.csv", joint_table_bytes(t, q), kind="joints")
    return s


@pytest.fixture(scope="module")
def shipped() -> tuple[Session, dict]:  # type: ignore[type-arg]
    s = load_example("arm_gestures")
    return s, dict(vars(s))


@pytest.fixture
def example(shipped: tuple[Session, dict]) -> Session:  # type: ignore[type-arg]
    """The shipped example as it was loaded; its pipeline (and so its cache of read and mapped
    recordings) is kept from test to test, which the stage keys make safe."""
    s, fields = shipped
    for k, v in fields.items():
        if k != "_pipeline":
            setattr(s, k, list(v) if k == "sources" else v)
    return s


# -- gestures and selection ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("rid", "gesture"),
    [("right_1", "right"), ("up_kin_2", "up"), ("forward-take3", "forward"), ("wave3", "wave"),
     ("up_t2", "up"), ("right", "right"), ("take1", "take1"), ("7", "7"), ("desk3", "desk")],
)  # fmt: skip
def test_the_default_gesture_is_the_id_without_its_take(rid: str, gesture: str) -> None:
    assert default_gesture(rid) == gesture


def test_gestures_group_by_id_and_by_override() -> None:
    s = _joints_session()
    view = arm_demos_view(s.pipeline)
    assert [d["id"] for d in view] == [f"{g}_{k}/0" for g in ("wave", "reach") for k in (1, 2, 3)]
    assert {d["origin"] for d in view} == {"kinesthetic"}
    assert [d["gesture"] for d in view] == ["wave"] * 3 + ["reach"] * 3
    assert all(d["selected"] and d["valid_fraction"] == 1.0 and not d["dropped"] for d in view)
    assert len(view[0]["t"]) == view[0]["frames"] == 90 and len(view[0]["q"][0]) == 7
    assert s.learn().plan.gesture == "wave"  # the first gesture in source order
    s.update_params({"arm.groups": {"reach_3": "wave"}})
    lr = s.learn()
    assert lr.plan.demo_ids == ("wave_1/0", "wave_2/0", "wave_3/0", "reach_3/0")
    assert lr.report["gestures"] == ["wave", "reach"]
    s.update_params({"arm.gesture": "reach"})
    assert s.learn().plan.demo_ids == ("reach_1/0", "reach_2/0")


def test_a_gesture_no_recording_has_is_refused() -> None:
    s = _joints_session()
    with pytest.raises(ConfigError) as info:
        s.update_params({"arm.gesture": "jump"})
    assert info.value.field == "arm.gesture" and "wave, reach" in str(info.value)
    with pytest.raises(ConfigError) as info:
        s.update_params({"arm.groups": {"nope": "wave"}})
    assert info.value.field == "arm.groups"
    assert s.params.arm.gesture is None and not s.params.arm.groups  # nothing applied


def test_excluded_demonstrations_are_left_out_and_the_plan_is_cached() -> None:
    s = _joints_session()
    pipe = s.pipeline
    a = arm_plan(pipe)
    assert arm_plan(pipe) is a and pipe.computed["arm_plan"] == 1
    s.update_params({"demos.excluded": ["wave_2/0"]})
    b = arm_plan(s.pipeline)
    assert b.demo_ids == ("wave_1/0", "wave_3/0") and pipe.computed["arm_plan"] == 2
    assert [d["selected"] for d in arm_demos_view(pipe)][:3] == [True, False, True]
    # showing another gesture and back learns nothing again; nor does scrubbing
    s.update_params({"arm.gesture": "reach"})
    arm_plan(s.pipeline)
    s.update_params({"arm.gesture": "wave"})
    assert arm_plan(s.pipeline) is b and pipe.computed["arm_plan"] == 3
    assert pipe.computed["arm_demo"] == 6
    s.update_params({"demos.excluded": ["wave_1/0", "wave_2/0", "wave_3/0"]})
    with pytest.raises(ConfigError, match="all its demonstrations are deselected"):
        s.learn()


def test_removing_the_last_recording_of_the_shown_gesture_resets_it() -> None:
    s = _joints_session(takes=1)
    s.update_params({"arm.gesture": "reach", "arm.groups": {"reach_1": "reach"}})
    s.remove_source("reach_1")
    assert s.params.arm.gesture is None and s.params.arm.groups == {}


# -- learning and reproduction ------------------------------------------------------------------


def test_learn_and_reproduce_round_trip_within_the_limits(example: Session) -> None:
    lr = example.learn()
    plan = lr.plan
    assert isinstance(plan, ArmPlan) and plan.gesture == "right"
    assert plan.demo_ids == ("right_1/0", "right_2/0", "right_3/0")
    m = len(plan.t)
    assert plan.q.shape == plan.mean.shape == plan.band.shape == (m, 7)
    assert plan.covariance.shape == (m, 7, 7) and plan.pca_components.shape == (2, 7)
    np.testing.assert_allclose(
        plan.band, 2 * np.sqrt(np.maximum(np.diagonal(plan.covariance, 0, 1, 2), 0))
    )
    assert plan.n_components in (3, 4, 5) and plan.pca_variance_kept > 0.9
    report = lr.report
    for key in ("kind", "gesture", "gestures", "n_components", "n_components_requested",
                "pca_variance_kept", "rms_joint_error_rad", "ee_error_cm", "duration_s",
                "demos"):  # fmt: skip
        assert key in report, key
    assert (
        report["gestures"] == ["right", "forward", "up"] and len(report["rms_joint_error_rad"]) == 7
    )
    assert example.learned_is_current()
    run = example.reproduce()
    assert set(run.series) == set(ARM_RUN_SERIES)
    q = np.column_stack([run.series[f"q{i}"] for i in range(7)])
    assert np.all(MODEL.within_limits(q))
    steps = np.abs(np.diff(q, axis=0)) / np.diff(run.series["t"])[:, None]
    assert np.all(steps <= MODEL.velocity_limits + 1e-9)
    assert run.summary["within_limits"] and 0 < run.summary["max_velocity_fraction"] <= 1
    ee = MODEL.forward(q)[:, -1, :3, 3]
    np.testing.assert_allclose(ee[:, 2], run.series["ee_z"])
    assert example.run_is_current()
    # the learned trajectory is close to the demonstrations (takes differ by ~6° per angle)
    assert max(report["rms_joint_error_rad"]) < np.radians(15) and report["ee_error_cm"] < 25
    # arm parameters count for an arm session's learning, run parameters never
    example.update_params({"run.seed": 3})
    assert example.learned_is_current()
    example.update_params({"arm.n_components": 4})
    assert not example.learned_is_current()


def test_an_arm_session_has_no_tracked_run(example: Session) -> None:
    with pytest.raises(ConfigError, match="reproduce"):
        example.track()
    with pytest.raises(ConfigError, match="only an arm session"):
        Session().reproduce()


def test_learning_a_gesture_again_is_fast(example: Session) -> None:
    example.learn()  # reads and maps the recordings once
    pipe = example.pipeline
    before = dict(pipe.computed)
    spent = []
    for k in (3, 4, 5, "auto"):
        example.update_params({"arm.n_components": k})
        t0 = time.perf_counter()
        example.learn()
        spent.append(time.perf_counter() - t0)
    # re-learning reads, cleans and maps nothing again: only the GMM is fitted
    for stage in ("read", "clean", "arm_demo"):
        assert pipe.computed[stage] == before.get(stage, 0), stage
    # ~10-60 ms each on an idle core (docs/arm.md); generous here, the test machine is shared
    assert max(spent) < 1.0, spent


def test_frames_for_scrubbing(example: Session) -> None:
    pipe = example.pipeline
    f = arm_frames(pipe, "up_2")
    T = len(f["t"])
    assert f["q"].shape == (T, 7) and len(f["reason"]) == T
    view = {d["recording"]: d for d in arm_demos_view(pipe)}["up_2"]
    assert view["frames"] == T and sum(r == "" for r in f["reason"]) == view["valid"]
    assert sum(view["dropped"].values()) == T - view["valid"]
    valid = np.array([r == "" for r in f["reason"]])
    np.testing.assert_array_equal(f["q"][valid], np.array(view["q"]))
    example.update_params({"arm.seed": 4, "arm.n_components": 3})
    assert arm_frames(pipe, "up_2") is f  # cached: learning does not touch the frames


def test_studio_runs_report_every_gesture(example: Session) -> None:
    example.update_params({"demos.excluded": ["up_1/0", "up_2/0", "up_3/0"]})
    a = arm_report(example.pipeline)
    assert a["gesture"] == "right" and [g["gesture"] for g in a["gestures"]] == [
        "right", "forward", "up"
    ]  # fmt: skip
    right, forward, up = a["gestures"]
    assert right["rms_joint_error_rad"] == a["rms_joint_error_rad"]
    assert forward["demos"] == ["forward_1/0", "forward_2/0", "forward_3/0"]
    assert "deselected" in up["error"]
    assert sum(a["dropped"].values()) == round(a["frames"] * (1 - a["valid_fraction"]))
    t, q = arm_trajectory(example.pipeline)
    assert q.shape == (len(t), 7) and np.all(MODEL.within_limits(q))


# -- kinesthetic demonstrations and correction --------------------------------------------------


def test_add_kinesthetic_then_learn_pools_it() -> None:
    s = _joints_session(gestures=("wave",), takes=2)
    s.sources = [s.sources[0]]  # one take of the gesture (ids wave_1)
    before = s.learn().plan
    t, q = _take(5)
    src = s.add_kinesthetic(t, q)
    assert src.kind == "joints" and src.name == "wave_kin_1.csv" and src.id == "wave_kin_1"
    assert s.params.arm.groups == {"wave_kin_1": "wave"}
    assert not s.learned_is_current()
    after = s.learn().plan
    assert after.demo_ids == ("wave_1/0", "wave_kin_1/0")
    assert not np.allclose(after.mean, before.mean)
    other = s.add_kinesthetic(t, q, gesture="new one")
    assert other.id == "new_one_kin_1" and s.params.arm.groups[other.id] == "new one"
    with pytest.raises(InputFileError, match="increase strictly"):
        s.add_kinesthetic([0.0, 0.0], [[0.0] * 7] * 2)
    with pytest.raises(ConfigError, match="only an arm session"):
        Session().add_kinesthetic(t, q)
    with pytest.raises(ConfigError, match="belongs to an arm session"):
        Session().add_source("k.csv", joint_table_bytes(t, q), kind="joints")
    assert len(s.sources) == 3


def test_the_window_is_a_raised_cosine() -> None:
    np.testing.assert_allclose(raised_cosine(np.array([-1.5, -1, -0.5, 0, 0.5, 1, 2])),
                               [0, 0, 0.5, 1, 0.5, 0, 0], atol=1e-15)  # fmt: skip


def test_corrected_trajectory_properties() -> None:
    t, q = _take(0, n=200)
    limited = MODEL.limit_trajectory(q, t)
    np.testing.assert_array_equal(corrected_trajectory(t, q, []), limited)  # identity
    k = 100
    pose = q[k] + np.array([0.1, -0.1, 0.05, 0.1, -0.05, 0.1, 0.2])
    out = corrected_trajectory(t, q, [(t[k], pose)], width_s=0.8)
    np.testing.assert_allclose(out[k], pose, atol=1e-12)  # the pose set, at its time
    far = np.abs(t - t[k]) >= 0.8
    np.testing.assert_array_equal(out[far & (t < t[k])], q[far & (t < t[k])])  # untouched
    # after the window it rejoins the trajectory (rate limits may only lag, not move, it)
    np.testing.assert_allclose(out[far & (t > t[k])], q[far & (t > t[k])], atol=1e-12)
    # two keyframes closer than the window: both poses are still hit
    k2 = k + 10
    pose2 = q[k2] - 0.05
    both = corrected_trajectory(t, q, [(t[k], pose), (t[k2], pose2)])
    np.testing.assert_allclose(both[[k, k2]], [pose, pose2], atol=1e-9)
    # a pose beyond the limits is clipped into them; a jump is rate-limited
    wild = corrected_trajectory(t, q, [(t[k], MODEL.upper + 1.0)], width_s=0.05)
    assert np.all(MODEL.within_limits(wild))
    steps = np.abs(np.diff(wild, axis=0)) / np.diff(t)[:, None]
    assert np.all(steps <= MODEL.velocity_limits + 1e-9)
    with pytest.raises(ConfigError, match="outside the trajectory"):
        corrected_trajectory(t, q, [(t[-1] + 1, pose)])
    with pytest.raises(ConfigError, match="7 finite angles"):
        corrected_trajectory(t, q, [(t[k], pose[:6])])


def test_a_correction_recorded_as_kinesthetic_is_learned_from(example: Session) -> None:
    plan = example.learn().plan
    k = len(plan.t) // 2
    pose = plan.q[k] + 0.05
    corrected = corrected_trajectory(plan.t, plan.q, [(plan.t[k], pose)])
    src = example.add_kinesthetic(plan.t, corrected)
    assert src.id == "right_kin_1"
    assert example.learn().plan.demo_ids[-1] == "right_kin_1/0"
    assert load_example("arm_gestures").sources == example.sources[:-1]


def test_a_kinesthetic_demonstration_too_short_to_learn_is_refused() -> None:
    """Under 10 samples it would sit selected and be left out of every learning: refused."""
    s = Session(name="short", kind="arm")
    t = np.linspace(0.0, 1.0, 9)
    q = np.tile(np.array([0.0, -0.5, 0.0, 1.0, 0.0, 0.5, 0.0]), (9, 1))
    with pytest.raises(InputFileError, match="at least 10 samples") as info:
        s.add_kinesthetic(t, q, gesture="wave")
    assert info.value.field == "t" and not s.sources
    with pytest.raises(InputFileError, match="at least 10 samples"):
        s.add_source("short.csv", joint_table_bytes(t, q), kind="joints")
    assert not s.sources
    s.add_kinesthetic(np.linspace(0.0, 1.0, 10), np.tile(q[0], (10, 1)), gesture="wave")
    assert len(s.sources) == 1


def test_keyframes_a_hair_apart_are_refused() -> None:
    t = np.linspace(0.0, 4.0, 200)
    q = np.tile(np.array([0.0, -0.5, 0.0, 1.0, 0.0, 0.5, 0.0]), (200, 1))
    a, b = q[0] + 0.05, q[0] - 0.05
    with pytest.raises(ConfigError, match="apart") as info:
        corrected_trajectory(t, q, [(1.0, a), (1.0 + 1e-9, b)])
    assert info.value.field == "keyframes"
    # the same time: the later keyframe replaces the earlier, and is reached (within limits)
    out = corrected_trajectory(t, q, [(2.0, a), (2.0, b)])
    k = int(np.argmin(np.abs(t - 2.0)))
    np.testing.assert_allclose(out[k], b, atol=2e-3)


def test_a_doubtful_gesture_says_why() -> None:
    """The real Kinectron take (a person waving both arms): 8 % of its frames valid, and a mean
    faster than Sawyer can follow; the learning report warns of both, the example of neither."""
    from pathlib import Path

    real = Path(__file__).resolve().parents[2] / "sessions" / "real"
    rec = real / "kinectron_kinect_v2_recorded_skeleton.json.gz"
    s = Session(name="wave", kind="arm")
    s.add_source(rec.name, rec.read_bytes())
    warnings = s.learn().report["warnings"]
    assert len(warnings) == 2
    assert "% of its frames valid" in warnings[0] and "velocity 2" in warnings[0]
    assert "faster than Sawyer's velocity limits" in warnings[1]
    good = load_example("arm_gestures")
    assert good.learn().report["warnings"] == []
