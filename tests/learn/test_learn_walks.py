"""Learned paths that stay with walks people make: loops, walks that end moving (issue 11 §2)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from studio.learn import fit_dmp_gmr, mean_demonstration, polyline_distance
from studio.learn.dmp import frame_weight, gate, similarity
from studio.learn.skills import point_polyline_distances

DT = 1 / 30
REAL_BVH = Path(__file__).parents[2] / "sessions/real/pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh.gz"


def _loop_walk(seed: int = 0, *, noise: float = 0.005, cut: float = 0.92) -> np.ndarray:
    """A 1.2 m-lobed figure-eight walked at ~1.3 m/s from rest, the recording cut mid-walk.

    The walk starts at rest at the origin and is cut at ``cut`` of the loop, near its start,
    while still walking (as a recording that stops before the person does).
    """
    rng = np.random.default_rng(seed)
    n = 300
    u = np.linspace(0.0, 1.0, n)
    ramp = np.minimum(u / 0.15, 1.0) ** 2 * (3 - 2 * np.minimum(u / 0.15, 1.0))  # start at rest
    phase = np.cumsum(ramp)
    phase = cut * 2 * np.pi * phase / phase[-1]
    amp = 1.2 * (1.0 + 0.03 * rng.standard_normal())
    xy = amp * np.column_stack([np.sin(phase), np.sin(phase) * np.cos(phase)])
    return xy + noise * rng.standard_normal(xy.shape)


def test_a_walk_that_ends_moving_is_reproduced_to_its_end() -> None:
    demo = _loop_walk()
    t = np.arange(len(demo)) * DT
    skill = fit_dmp_gmr([demo], "auto", times=[t])
    assert not skill.ends_at_rest
    path = skill.rollout().path
    assert polyline_distance(path, demo) < 0.02
    assert np.linalg.norm(path[-1] - skill.goal) < 1e-6
    # the former end, at rest on the goal, bends the last part: what the fix removes
    rest = skill.rollout(reach_goal="rest").path
    assert polyline_distance(rest, demo) > 3 * polyline_distance(path, demo)


def test_several_loop_walks_stay_within_their_spread() -> None:
    demos = [_loop_walk(seed, noise=0.01) for seed in range(4)]
    times = [np.arange(len(d)) * DT for d in demos]
    skill = fit_dmp_gmr(demos, "auto", times=times)
    path = skill.rollout().path
    mean = mean_demonstration(demos, times)
    spread = max(polyline_distance(d, mean) for d in demos)
    assert polyline_distance(path, mean) < spread


@pytest.mark.parametrize("g", ["sigmoid", "exponential"])
def test_gates(g: str) -> None:
    s = np.linspace(0.0, 1.0, 101)
    w = gate(s, g, 2.0)  # type: ignore[arg-type]
    if g == "sigmoid":
        assert w.min() > 0.99  # full authority to the end of the movement
        assert gate(np.array([1.3, 50.0]), "sigmoid", 2.0).max() < 1e-4
    else:
        np.testing.assert_allclose(w, np.exp(-2.0 * s))


def test_the_scaling_frame_of_a_loop_is_the_world_frame() -> None:
    demo = _loop_walk(noise=0.0, cut=0.99)
    t = np.arange(len(demo)) * DT
    skill = fit_dmp_gmr([demo], 12, times=[t])
    assert skill.frame_weight == 0.0  # goal within 20 % of the reach: translation only
    base = skill.rollout().path
    # a goal moved 0.3 m: the loop keeps its size and orientation, the spring only carries it
    # over to the new goal (never more than the goal's move); in the start-goal frame the
    # forcing would be rotated by ~80° and scaled ×4
    step = np.array([0.3, 0.0])
    moved = skill.rollout(goal=skill.goal + step).path
    assert np.max(np.linalg.norm(moved - base, axis=1)) <= 0.3 + 1e-9
    d = skill.goal - skill.start
    full = similarity(d, d + step, "invariant")
    assert np.linalg.norm(full - np.eye(2)) > 2.0
    shifted = skill.rollout(start=skill.start + 1.0, goal=skill.goal + 1.0).path
    np.testing.assert_allclose(shifted, base + 1.0, atol=1e-9)


def test_frame_weight_and_partial_similarity() -> None:
    assert frame_weight([2.0, 0.0], 2.0) == 1.0  # a straight walk: start-goal frame
    assert frame_weight([0.1, 0.0], 2.0) == 0.0  # a loop back to the start: world frame
    mid = frame_weight([0.7, 0.0], 2.0)
    assert 0.0 < mid < 1.0
    a, b = np.array([1.0, 0.0]), np.array([0.0, 2.0])  # 90° and ×2
    np.testing.assert_allclose(
        similarity(a, b, "invariant", weight=1.0), [[0, -2], [2, 0]], atol=1e-12
    )
    np.testing.assert_allclose(similarity(a, b, "invariant", weight=0.0), np.eye(2))
    half = similarity(a, b, "invariant", weight=0.5)
    c = np.sqrt(2.0) * np.cos(np.pi / 4)
    np.testing.assert_allclose(half, [[c, -c], [c, c]], atol=1e-12)  # 45° and ×√2
    anti = similarity(a, -a, "invariant", weight=0.5)  # half of a half-turn
    np.testing.assert_allclose(np.abs(anti), np.array([[0, 1], [1, 0]]), atol=1e-12)


def test_polyline_distance_counts_both_ways() -> None:
    line = np.array([[0.0, 0.0], [2.0, 0.0]])
    assert polyline_distance(line, np.array([[0.0, 0.0], [1.0, 0.0]])) == pytest.approx(1.0)
    assert polyline_distance(np.array([[1.0, 0.5]]), line) == pytest.approx(np.hypot(1.0, 0.5))
    # a path cutting a corner: near the corner demo everywhere, yet the corner is far from it
    corner = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    cut = np.array([[0.0, 0.0], [1.0, 1.0]])
    assert polyline_distance(cut, corner) == pytest.approx(np.sqrt(0.5))


def test_the_real_walk_is_reproduced_within_3_cm() -> None:
    """sessions/real's 15 m BVH loop, one demonstration, default parameters (K auto)."""
    from studio.pipeline import Pipeline

    pipe = Pipeline.for_file(REAL_BVH)
    report = pipe.learning_report()
    [(_, demo)] = pipe.demonstrations().tracks
    assert polyline_distance(pipe.plan().path, demo) < 0.03
    assert report["plan"]["max_from_mean_demo_m"] < 0.03
    assert report["skill"]["scaling_frame"] == "world"


def test_classic_dmp_skill_is_the_basis_regression() -> None:
    """skill.method = dmp: the mixture's GMR mean is exactly Σ h_i(s) w_i (Ijspeert et al.)."""
    from studio.learn import fit_dmp_skill
    from studio.learn.skills import _basis_mixture

    demo = _loop_walk(noise=0.0)
    t = np.arange(len(demo)) * DT
    skill = fit_dmp_skill([demo], 40, times=[t])
    assert skill.gmm.n_components == 40
    assert polyline_distance(skill.rollout().path, demo) < 0.02
    rng = np.random.default_rng(1)
    s = np.sort(rng.random(300))
    f = np.column_stack([np.sin(6 * s), s**2])
    model = _basis_mixture([np.column_stack([s, f])], 12, 1e-8, 1e-6)
    c = np.linspace(0.0, 1.0, 12)
    H = np.exp(-((s[:, None] - c) ** 2) / (2 * (1 / 11) ** 2))
    H /= H.sum(axis=1, keepdims=True)
    W = model.means[:, 1:]
    mean, _ = dataclasses.replace(skill, gmm=model).forcing(s)  # the skill's GMR of it
    np.testing.assert_allclose(mean, H @ W, atol=1e-10)
    np.testing.assert_allclose(H @ W, f, atol=0.02)


@pytest.mark.parametrize("method", ["dmp", "gmr_time"])
def test_the_pipeline_plans_with_each_method(method: str) -> None:
    from studio.pipeline import DEFAULT_SESSION, Pipeline

    pipe = Pipeline.for_file(
        DEFAULT_SESSION / "straight_line.skeleton",
        {"skill.method": method, "skill.n_components": 8},
    )
    report = pipe.learning_report()
    assert report["skill"]["method"] == method
    assert report["plan"]["max_from_mean_demo_m"] < 0.05
    goal = pipe.skill().goal + np.array([0.3, -0.2])
    pipe.update({"plan.goal_xy": [float(goal[0]), float(goal[1])]})
    plan = pipe.plan()
    np.testing.assert_allclose(plan.path[-1], goal, atol=1e-3)
    assert pipe.component_weights().shape[1] == pipe.skill().gmm.n_components


def test_a_skill_stored_before_the_gate_loads_with_its_old_behaviour() -> None:
    from studio.learn import DmpGmrSkill

    demo = _loop_walk()
    skill = fit_dmp_gmr([demo], 8, times=[np.arange(len(demo)) * DT], gate="exponential")
    d = skill.to_arrays()
    for key in ("gate", "ends_at_rest", "extent", "start_velocity"):
        del d[key]
    old = DmpGmrSkill.from_arrays(d)
    assert old.gate == "exponential" and old.ends_at_rest and old.extent == 0.0
    assert old.start_velocity is None and old.frame_weight == 1.0
    back = DmpGmrSkill.from_arrays(skill.to_arrays())
    np.testing.assert_array_equal(back.rollout().path, skill.rollout().path)


def _brute_point_polyline(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Every point against every segment: the reference for the pruned search."""
    if len(Q) == 1:
        return np.linalg.norm(P - Q[0], axis=1)
    q0, seg = Q[:-1], np.diff(Q, axis=0)
    L2 = np.maximum(np.sum(seg * seg, axis=1), 1e-300)
    u = np.clip(np.einsum("nkd,kd->nk", P[:, None] - q0[None], seg) / L2, 0, 1)
    return np.sqrt(np.sum((P[:, None] - q0[None] - u[..., None] * seg[None]) ** 2, axis=2).min(1))


def test_point_to_polyline_distances_are_exact() -> None:
    rng = np.random.default_rng(7)
    for trial in range(300):
        D, n, m = int(rng.integers(1, 4)), int(rng.integers(1, 60)), int(rng.integers(1, 60))
        P = rng.normal(size=(n, D)) * rng.uniform(0.01, 5)
        Q = np.cumsum(rng.normal(size=(m, D)) * rng.uniform(0.001, 2), axis=0)
        if trial % 7 == 0 and m > 6:
            Q[3:6] = Q[3]  # a standing pause: zero-length segments
        if trial % 11 == 0:
            Q[:] = Q[0]  # all in one place
        np.testing.assert_allclose(
            point_polyline_distances(P, Q), _brute_point_polyline(P, Q), rtol=0, atol=1e-12
        )
    # one long segment beside many short ones: the long one is nearest
    short = np.column_stack([np.linspace(10, 11, 50), np.ones(50)])
    Q = np.vstack([np.array([[0.0, 0.0], [10.0, 0.0]]), short])
    assert point_polyline_distances(np.array([[5.0, 0.3]]), Q)[0] == pytest.approx(0.3)
