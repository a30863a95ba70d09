"""DMP+GMR and GMM/GMR-over-time skills, K selection, PCA."""

from __future__ import annotations

import numpy as np
import pytest

from studio.bench.learn import c_shape_demos
from studio.errors import ConfigError, DataError
from studio.learn import (
    fit_dmp_gmr,
    fit_pca,
    fit_trajectory_gmr,
    select_n_components,
)
from studio.learn.dmp import similarity

DT = 0.01


@pytest.fixture(scope="module")
def demos() -> list[np.ndarray]:
    return c_shape_demos(5, 200, seed=0)


def test_dmp_gmr_generalises_the_demos(demos: list[np.ndarray]) -> None:
    skill = fit_dmp_gmr(demos, 6, dt=DT)
    assert skill.gmm.n_dims == 3 and skill.gmm.n_components == 6
    r = skill.rollout(start=(0.0, 0.0), goal=(0.0, 2.0), tau=1.99, dt=DT)
    assert r.path.shape == (200, 2) and r.covariance is not None
    assert r.covariance.shape == (200, 2, 2) and r.t.shape == (200,)
    mean_demo = np.mean(demos, axis=0)
    assert np.max(np.abs(r.path - mean_demo)) < 0.03
    std = r.std()
    # the band is the demos' spread about the path: ~the 5 mm jitter at the start, where the
    # mapped demos coincide (the former forcing-propagated band was exactly 0 there)
    assert np.all(std[0] < 0.01)
    assert std[100, 0] > 0.01  # the bulge is uncertain
    assert np.all(np.linalg.eigvalsh(r.covariance) > -1e-12)
    # the band covers the spread of the demos at mid-movement (x)
    spread = np.std([d[100, 0] for d in demos])
    assert std[100, 0] > 0.5 * spread


def test_dmp_gmr_goal_change_is_a_similarity(demos: list[np.ndarray]) -> None:
    skill = fit_dmp_gmr(demos, 6, dt=DT)
    base = skill.rollout()
    start, goal = np.array([1.0, -1.0]), np.array([4.0, 1.0])
    r = skill.rollout(start=start, goal=goal, tau=2 * skill.duration, dt=2 * skill.dt)
    S = similarity(skill.goal - skill.start, goal - start, "invariant")
    np.testing.assert_allclose(r.path, start + (base.path - skill.start) @ S.T, atol=1e-9)
    np.testing.assert_allclose(r.covariance, S @ base.covariance @ S.T, atol=1e-12)


def test_dmp_gmr_per_demo_times_and_lengths(demos: list[np.ndarray]) -> None:
    short = [d[::2] for d in demos[:3]]
    times = [np.arange(d.shape[0]) * 2 * DT for d in short]
    uneven = [demos[3], demos[4][:150]]
    t_uneven = [np.arange(200) * DT, np.cumsum(np.full(150, 0.0133)) - 0.0133]
    skill = fit_dmp_gmr(short + uneven, 4, times=times + t_uneven)
    r = skill.rollout(dt=0.05)
    assert np.all(np.isfinite(r.path)) and np.all(np.isfinite(r.covariance))
    with pytest.raises(DataError):
        fit_dmp_gmr(demos, 4, times=times)
    with pytest.raises(ConfigError):
        fit_dmp_gmr(demos, 4)
    with pytest.raises(DataError):
        fit_dmp_gmr(np.zeros((10, 2)), 2, dt=DT)  # type: ignore[arg-type]


def test_dmp_gmr_auto_k(demos: list[np.ndarray]) -> None:
    skill = fit_dmp_gmr(demos, "auto", dt=DT, candidates=range(2, 8))
    sel = skill.selection
    assert sel is not None and sel.heldout is not None
    assert skill.gmm.n_components == sel.best
    assert sel.candidates.tolist() == list(range(2, 8))


def test_trajectory_gmr_2d_and_7d_with_pca(demos: list[np.ndarray]) -> None:
    model = fit_trajectory_gmr(demos, 5, dt=DT)
    _, mean, cov = model.trajectory(200)
    assert mean.shape == (200, 2) and cov.shape == (200, 2, 2)
    assert np.max(np.abs(mean - np.mean(demos, axis=0))) < 0.05
    # 7 joint angles that live on a 2-D subspace plus tiny noise
    rng = np.random.default_rng(2)
    W = np.linalg.qr(rng.standard_normal((7, 2)))[0].T  # (2, 7)
    base = np.array([0.1, -0.5, 0.3, 1.2, 0.0, -0.2, 0.4])
    joints = [base + d @ W + 1e-3 * rng.standard_normal((200, 7)) for d in demos]
    m7 = fit_trajectory_gmr(joints, 5, dt=DT, pca=2)
    assert m7.pca is not None and m7.pca.n_components == 2
    assert m7.pca.explained_variance_ratio.sum() > 0.999
    _, mean7, cov7 = m7.trajectory(50)
    assert mean7.shape == (50, 7) and cov7.shape == (50, 7, 7)
    s200, s50 = np.linspace(0, 1, 200), np.linspace(0, 1, 50)
    mean_xy = np.mean(demos, axis=0)
    truth = base + np.column_stack([np.interp(s50, s200, mean_xy[:, j]) for j in range(2)]) @ W
    assert np.max(np.abs(mean7 - truth)) < 0.05
    m_frac = fit_trajectory_gmr(joints, 3, dt=DT, pca=0.99)
    assert m_frac.pca is not None and m_frac.pca.n_components == 2


def test_select_k_bic_keeps_falling_heldout_does_not(demos: list[np.ndarray]) -> None:
    rows = [np.column_stack([np.arange(200) * DT, d]) for d in demos]
    sel = select_n_components(rows, range(1, 11))
    assert sel.candidates.tolist() == list(range(1, 11))
    assert int(sel.candidates[np.argmin(sel.bic)]) >= 8  # plain BIC: "more is better"
    assert sel.heldout is not None and sel.heldout_se is not None
    assert sel.heldout_folds is not None and sel.heldout_folds.shape == (10, 5)
    assert 2 <= sel.best <= 8
    j = sel.best - 1
    assert sel.heldout[j] >= sel.heldout.max() - sel.heldout_se[int(np.argmax(sel.heldout))]
    by_bic = select_n_components(np.concatenate(rows), range(1, 5), method="bic")
    assert by_bic.heldout is None and by_bic.best == 4
    cv = select_n_components(np.concatenate(rows), range(1, 4), n_folds=3)
    assert cv.heldout_folds is not None and cv.heldout_folds.shape == (3, 3)
    with pytest.raises(ConfigError):
        select_n_components(rows, method="cv")  # type: ignore[arg-type]


def test_pca_round_trip() -> None:
    rng = np.random.default_rng(0)
    Z = rng.standard_normal((300, 2)) * [3.0, 1.0]
    W = np.linalg.qr(rng.standard_normal((5, 2)))[0].T
    X = Z @ W + 2.0
    p = fit_pca(X, 2)
    np.testing.assert_allclose(p.inverse_transform(p.transform(X)), X, atol=1e-10)
    np.testing.assert_allclose(p.components @ p.components.T, np.eye(2), atol=1e-12)
    cov = np.tile(np.eye(2), (4, 1, 1))
    assert p.inverse_covariance(cov).shape == (4, 5, 5)
    assert fit_pca(X, 0.5).n_components == 1
    with pytest.raises(ConfigError):
        fit_pca(X, 6)


def test_dmp_gmr_settles_on_the_goal(demos: list[np.ndarray]) -> None:
    skill = fit_dmp_gmr(demos, 6, dt=DT)
    for goal in [(0.0, 2.0), (2.0, 0.0), (1.5, 2.5)]:
        r = skill.rollout(start=(0.0, 0.0), goal=goal, t_end=4 * skill.duration)
        assert np.linalg.norm(r.path[-1] - goal) < 1e-3
        at_tau = r.path[np.searchsorted(r.t, skill.duration)]
        assert np.linalg.norm(at_tau - goal) < 0.03  # still arriving at t = τ (α_v = 2)
