"""The pipeline: the whole chain on the default session, and caching that recomputes only what
a change invalidates."""

from __future__ import annotations

import numpy as np
import pytest

from studio import pipeline
from studio.errors import ConfigError
from studio.pipeline import DEFAULT_SESSION, Pipeline


@pytest.fixture(scope="module")
def straight() -> Pipeline:
    pipe = Pipeline.for_file(DEFAULT_SESSION / "straight_line.skeleton", scenario="seed")
    pipe.run()
    return pipe


def test_default_session_holds_the_two_takes() -> None:
    names = [p.name for p in pipeline.session_recordings(DEFAULT_SESSION)]
    assert any(n.startswith("straight_line") for n in names)
    assert any(n.startswith("c_shape") for n in names)


def test_straight_line_chain_finds_five_walks_and_tracks_the_learned_path(straight) -> None:
    demos = straight.demonstrations()
    assert len(demos.tracks) == 5
    plan = straight.plan()
    # The learned path goes from the mean start to the mean goal of the walks ...
    starts = np.array([xy[0] for _, xy in demos.tracks])
    goals = np.array([xy[-1] for _, xy in demos.tracks])
    np.testing.assert_allclose(plan.path[0], starts.mean(axis=0), atol=0.02)
    np.testing.assert_allclose(plan.path[-1], goals.mean(axis=0), atol=0.05)
    # ... and stays close to the straight segment between them (the walks were straight).
    d = goals.mean(axis=0) - starts.mean(axis=0)
    n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    lateral = (plan.path - starts.mean(axis=0)) @ n
    assert np.abs(lateral).max() < 0.10
    summary = straight.run().summary()
    assert summary["max_lateral_m"] < 0.01
    assert summary["constraint_violations"] == 0


def test_changing_a_dmp_gain_refits_only_downstream(straight) -> None:
    before = dict(straight.computed)
    straight.update(stiffness=64.0)
    straight.run()
    after = straight.computed
    for stage in ("read", "clean", "floor", "track", "segments", "demonstrations"):
        assert after[stage] == before[stage], stage
    for stage in ("skill", "plan", "run"):
        assert after[stage] == before[stage] + 1, stage


def test_changing_the_scenario_only_reruns(straight) -> None:
    before = dict(straight.computed)
    straight.update(scenario="nominal")
    straight.run()
    changed = {s for s in pipeline.STAGES if straight.computed[s] != before.get(s, 0)}
    assert changed == {"run"}


def test_same_parameters_hit_the_cache(straight) -> None:
    before = dict(straight.computed)
    straight.update(scenario=straight.run_params.scenario)
    straight.run()
    assert dict(straight.computed) == before


def test_moving_the_goal_replans_to_the_new_goal(straight) -> None:
    straight.update(goal_xy=(2.5, 1.0))
    plan = straight.plan()
    np.testing.assert_allclose(plan.path[-1], (2.5, 1.0), atol=0.05)


@pytest.mark.parametrize(
    ("name", "value"),
    [("n_components", 0), ("stiffness", -1.0), ("speed_m_s", 5.0), ("scenario", "moon")],
)
def test_bad_parameters_are_refused_with_a_clear_error(name, value) -> None:
    pipe = Pipeline.for_file(DEFAULT_SESSION / "straight_line.skeleton")
    with pytest.raises(ConfigError, match=name.split("_")[0]):
        pipe.update(**{name: value})


def test_unknown_parameter_is_refused() -> None:
    pipe = Pipeline.for_file(DEFAULT_SESSION / "straight_line.skeleton")
    with pytest.raises(ConfigError, match="unknown pipeline parameter"):
        pipe.update(stifness=3.0)


@pytest.mark.parametrize(
    "change",
    [
        {"goal_xy": (float("nan"), 0.0)},
        {"goal_xy": (1.0,)},
        {"stiffness": "stiff"},
        {"seed": -1},
        {"offset_start": "yes"},
        {"reg": -1.0},
        {"boundaries": [(3.0, 1.0)]},
        {"workspace": {"scale": -1.0}},
        {"sensor_height_m": 40.0},
    ],
)
def test_refused_update_leaves_the_pipeline_unchanged(change) -> None:
    pipe = Pipeline.for_file(DEFAULT_SESSION / "straight_line.skeleton")
    before = (pipe.skill_params, pipe.plan_params, pipe.run_params, pipe.demo_params)
    with pytest.raises(ConfigError):
        pipe.update(n_components=4, **change)  # a good change together with a bad one
    assert (pipe.skill_params, pipe.plan_params, pipe.run_params, pipe.demo_params) == before
    pipe.update(n_components=4)  # and the pipeline still takes good changes
    assert pipe.skill_params.n_components == 4


def test_a_recording_changed_on_disk_is_read_again(tmp_path) -> None:
    import os
    import shutil

    f = tmp_path / "take.skeleton"
    shutil.copy(DEFAULT_SESSION / "straight_line.skeleton", f)
    pipe = Pipeline.for_file(f)
    pipe.recording()
    pipe.recording()
    assert pipe.computed["read"] == 1
    os.utime(f, ns=(f.stat().st_atime_ns, f.stat().st_mtime_ns + 10**9))
    pipe.recording()
    assert pipe.computed["read"] == 2
