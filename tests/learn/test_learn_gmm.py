"""GMM by EM: closed forms, recovery, monotonicity, scikit-learn agreement, degeneracy."""

from __future__ import annotations

import numpy as np
import pytest

from studio.errors import ConfigError, DataError
from studio.learn import GaussianMixture, fit_gmm


def _two_blobs(n: int = 600, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    means = np.array([[-2.0, 0.0], [3.0, 1.0]])
    covs = np.array([[[1.0, 0.6], [0.6, 0.8]], [[0.5, -0.2], [-0.2, 0.3]]])
    X = np.concatenate([rng.multivariate_normal(means[k], covs[k], size=n // 2) for k in range(2)])
    return X, means, covs


def test_recovers_known_means_and_covariances() -> None:
    X, means, covs = _two_blobs(4000)
    m = fit_gmm(X, 2, seed=3)
    assert m.converged
    np.testing.assert_allclose(m.priors, [0.5, 0.5], atol=0.02)
    np.testing.assert_allclose(m.means, means, atol=0.06)
    np.testing.assert_allclose(m.covariances, covs, atol=0.08)


def test_single_component_is_the_sample_gaussian() -> None:
    X, _, _ = _two_blobs(300)
    m = fit_gmm(X, 1, reg=0.0)
    np.testing.assert_allclose(m.means[0], X.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(m.covariances[0], np.cov(X.T, bias=True), atol=1e-10)
    # closed-form log-likelihood of a Gaussian at its ML estimate: −½(D(1 + ln 2π) + ln|Σ|)
    D = X.shape[1]
    expected = -0.5 * (D * (1 + np.log(2 * np.pi)) + np.linalg.slogdet(m.covariances[0])[1])
    # (the 1e-10 relative variance floor shifts it by ~D·1e-10/2)
    assert m.log_likelihood(X) == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("data", ["blobs", "c_shape"])
@pytest.mark.parametrize("init", ["kmeans", "random"])
def test_log_likelihood_never_decreases(init: str, data: str) -> None:
    """EM's guarantee holds for the plain likelihood with ``reg = 0``.

    (A positive ``reg`` adds a variance the likelihood does not know about, so the plain
    log-likelihood may dip by ~1e-7 per iteration on trajectory data; that is expected.)
    """
    if data == "blobs":
        X, _, _ = _two_blobs(500, seed=7)
        X = np.column_stack([X, np.sin(X[:, 0])])
    else:
        from studio.bench.learn import c_shape_demos

        demos = c_shape_demos()
        t = np.linspace(0.0, 1.0, demos[0].shape[0])
        X = np.vstack([np.column_stack([t, d]) for d in demos])
    m = fit_gmm(X, 5, init=init, reg=0.0, tol=1e-10, max_iter=300, seed=2)  # type: ignore[arg-type]
    h = m.log_likelihood_history
    assert h.shape == (m.n_iter + 1,)
    assert np.all(np.diff(h) >= -1e-10)
    assert m.log_likelihood(X) == pytest.approx(h[-1], abs=1e-9)


def test_components_sorted_and_reproducible() -> None:
    X, _, _ = _two_blobs()
    a, b = fit_gmm(X, 4, seed=5), fit_gmm(X, 4, seed=5)
    assert np.all(np.diff(a.means[:, 0]) >= 0)
    np.testing.assert_array_equal(a.means, b.means)
    np.testing.assert_array_equal(a.covariances, b.covariances)


def test_agrees_with_scikit_learn_at_the_optimum() -> None:
    import sklearn.mixture as sk  # in the test extra: the reference we agree with

    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, 200)
    X = np.concatenate(
        [
            np.column_stack([2 * s, (1 + 0.1 * rng.standard_normal()) * np.sin(np.pi * s), 2 * s])
            + 0.01 * rng.standard_normal((200, 3))
            for _ in range(5)
        ]
    )
    init = fit_gmm(X, 6, max_iter=0)
    ours = fit_gmm(X, 6, tol=1e-12, max_iter=3000)
    ref = sk.GaussianMixture(
        6,
        tol=1e-12,
        max_iter=3000,
        reg_covar=1e-6,
        weights_init=init.priors,
        means_init=init.means,
        precisions_init=np.linalg.inv(init.covariances),
    ).fit(X)
    order = np.argsort(ref.means_[:, 0])
    assert ours.log_likelihood(X) == pytest.approx(ref.score(X), abs=1e-8)
    np.testing.assert_allclose(ours.means, ref.means_[order], atol=1e-6)
    np.testing.assert_allclose(ours.covariances, ref.covariances_[order], atol=1e-7)
    np.testing.assert_allclose(ours.priors, ref.weights_[order], atol=1e-7)
    assert ours.bic(X) == pytest.approx(ref.bic(X), rel=1e-8)
    assert ours.aic(X) == pytest.approx(ref.aic(X), rel=1e-8)


def test_far_points_and_scaled_columns_stay_finite_and_right() -> None:
    X, _, _ = _two_blobs()
    m = fit_gmm(X, 2)
    far = np.array([[1e8, -1e8], [1e3, 0.0]])
    ll = m.score_samples(far)
    assert np.all(np.isfinite(ll))
    r = m.responsibilities(far)
    assert np.all(np.isfinite(r))
    np.testing.assert_allclose(r.sum(axis=1), 1.0)
    # a column scaled by 1e4: same fit, log-likelihood shifted by −ln 1e4 exactly
    scale = np.array([1e4, 1.0])
    ms = fit_gmm(X * scale, 2, reg=1e-6 * 1e-8)
    np.testing.assert_allclose(ms.means, m.means * scale, rtol=1e-6, atol=1e-6)
    assert ms.log_likelihood(X * scale) == pytest.approx(
        m.log_likelihood(X) - np.log(1e4), abs=1e-6
    )
    tiny = fit_gmm(X / scale * 1e-4, 2, reg=0.0)
    assert np.all(np.isfinite(tiny.covariances))


def test_duplicates_and_too_few_distinct_points() -> None:
    X = np.repeat(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), 20, axis=0)
    m = fit_gmm(X, 3)
    assert np.all(np.isfinite(m.covariances))
    assert np.isfinite(m.log_likelihood(X))
    np.testing.assert_allclose(np.sort(m.priors), [1 / 3] * 3, atol=1e-9)
    with pytest.raises(DataError, match="3 distinct rows"):
        fit_gmm(X, 4)
    with pytest.raises(DataError, match="distinct rows"):
        fit_gmm(X, 4, init="random")
    m1 = fit_gmm(np.ones((10, 2)), 1)
    assert np.all(np.isfinite(m1.covariances))


def test_empty_component_is_restarted() -> None:
    from studio.learn.gmm import _Features

    rng = np.random.default_rng(0)
    Z = rng.standard_normal((50, 2))
    f = _Features(Z)
    resp = np.zeros((3, 50))
    resp[0, :25] = 1.0
    resp[1, 25:] = 1.0  # component 2 owns nothing
    ll = rng.standard_normal(50)
    priors, means, covs = f.m_step(resp, np.full(2, 1e-6), ll)
    assert np.all(np.isfinite(means)) and np.all(np.isfinite(covs))
    np.testing.assert_allclose(means[2], Z[np.argmin(ll)])
    assert priors[2] > 0 and priors.sum() == pytest.approx(1.0)
    np.linalg.cholesky(covs)


def test_model_from_parameters_and_validation() -> None:
    m = GaussianMixture(priors=[2, 2], means=[[0.0], [1.0]], covariances=[[[1.0]], [[2.0]]])
    np.testing.assert_allclose(m.priors, [0.5, 0.5])
    assert m.n_iter == 0 and not m.converged and m.n_parameters == 1 + 2 + 2
    x = np.array([[0.3]])
    expected = np.log(
        0.5 * np.exp(-0.5 * 0.09) / np.sqrt(2 * np.pi)
        + 0.5 * np.exp(-0.5 * 0.49 / 2) / np.sqrt(4 * np.pi)
    )
    assert m.score_samples(x)[0] == pytest.approx(expected, abs=1e-14)
    with pytest.raises(DataError):
        GaussianMixture(priors=[1.0], means=[[0.0, 0.0]], covariances=[[[1.0, 2.0], [2.0, 1.0]]])
    with pytest.raises(DataError):
        GaussianMixture(priors=[-1.0, 2.0], means=[[0.0], [1.0]], covariances=[[[1.0]], [[1.0]]])
    with pytest.raises(DataError):
        fit_gmm(np.array([[np.nan, 1.0]]), 1)
    with pytest.raises(ConfigError):
        fit_gmm(np.zeros((5, 1)), 0)
    with pytest.raises(ConfigError):
        fit_gmm(np.arange(5.0)[:, None], 2, init="bogus")  # type: ignore[arg-type]
    samples = m.sample(20000, seed=1)
    assert samples.shape == (20000, 1)
    assert samples.mean() == pytest.approx(0.5, abs=0.03)
    d = m.as_arrays()
    assert GaussianMixture(**d).score_samples(x)[0] == pytest.approx(expected)


def test_a_cancelled_fit_stops_between_iterations() -> None:
    from studio.errors import RunCancelled

    X = np.random.default_rng(0).normal(size=(300, 2))
    asked: list[int] = []

    def after_three() -> bool:
        asked.append(1)
        return len(asked) > 3

    with pytest.raises(RunCancelled, match="after 3 EM iterations"):
        fit_gmm(X, 3, cancel=after_three, tol=1e-12)
    never = fit_gmm(X, 3, cancel=lambda: False)
    plain = fit_gmm(X, 3)
    np.testing.assert_array_equal(never.means, plain.means)


def test_kmeans_init_is_lloyd_converged_and_best_of_its_starts() -> None:
    """Each start ends at a Lloyd fixed point; the lowest-inertia start is used (issue 10 §5)."""
    from studio.learn.gmm import _kmeans_plus_plus, _lloyd

    rng = np.random.default_rng(4)
    Z = np.concatenate([rng.normal(c, 0.6, size=(150, 3)) for c in rng.normal(0, 3, (7, 3))])
    centres = _kmeans_plus_plus(Z, 7, 5, np.random.default_rng(0))
    assert centres.shape == (5, 7, 3)
    onehot, inertia = _lloyd(Z, centres, 0.0)  # exact rule: stop only at a fixed point
    assert onehot.shape == (5, 7, Z.shape[0]) and np.all(onehot.sum(axis=1) == 1.0)
    labels = onehot.argmax(axis=1)
    for s in range(5):
        c = np.stack([Z[labels[s] == k].mean(axis=0) for k in range(7)])
        d2 = ((Z[:, None, :] - c[None]) ** 2).sum(axis=2)
        np.testing.assert_array_equal(np.argmin(d2, axis=1), labels[s])  # a fixed point
        assert inertia[s] == pytest.approx(d2[np.arange(Z.shape[0]), labels[s]].sum())
    # the initial assignment is the start of lowest inertia
    from studio.learn.gmm import _initial_assignment

    chosen = _initial_assignment(Z, 7, np.random.default_rng(0), "kmeans", 5, 1.0)
    best = _lloyd(Z, _kmeans_plus_plus(Z, 7, 5, np.random.default_rng(0)), 1e-4)
    np.testing.assert_array_equal(chosen, best[0][np.argmin(best[1])])
    assert np.ptp(best[1]) > 0  # the starts differ, so choosing matters
    with pytest.raises(ConfigError, match="n_init"):
        fit_gmm(Z, 3, n_init=0)


def test_each_lloyd_start_runs_as_if_alone() -> None:
    """A start that has converged leaves the batch: its result does not depend on the others.

    Before, every start kept iterating until the slowest had converged, so a start's labels
    depended on which starts ran beside it (and the batch paid the slowest start's iterations).
    """
    from studio.learn.gmm import _kmeans_plus_plus, _lloyd

    rng = np.random.default_rng(3)
    Z = np.concatenate([rng.normal(c, 0.8, size=(120, 2)) for c in rng.normal(0, 2, (6, 2))])
    centres = _kmeans_plus_plus(Z, 6, 4, np.random.default_rng(3))
    onehot, inertia = _lloyd(Z, centres, 1e-4)
    for s in range(4):
        alone, alone_inertia = _lloyd(Z, centres[s : s + 1], 1e-4)
        np.testing.assert_array_equal(alone[0], onehot[s])
        assert alone_inertia[0] == pytest.approx(inertia[s], rel=1e-12)


def _lloyd_one_start(Z: np.ndarray, c: np.ndarray, thresh: float) -> tuple[np.ndarray, float]:
    """Plain Lloyd, one start, one step at a time (the rules of scikit-learn's): the reference."""
    N, K = Z.shape[0], c.shape[0]
    z2 = np.einsum("nd,nd->n", Z, Z)
    for _ in range(100):
        d2 = np.einsum("kd,kd->k", c, c)[None, :] - 2.0 * Z @ c.T
        labels = d2.argmin(axis=1)
        counts = np.bincount(labels, minlength=K)
        served = d2[np.arange(N), labels] + z2  # each point's squared distance to its centre
        for k in np.flatnonzero(counts == 0):  # an empty cluster takes the worst-served point
            far = int(np.argmax(served))
            labels[far], served[far] = k, -np.inf
        new = np.array(
            [Z[labels == k].mean(axis=0) if np.any(labels == k) else c[k] for k in range(K)]
        )
        shift, c = float(np.sum((new - c) ** 2)), new
        if shift <= thresh:
            break
    d2 = np.einsum("kd,kd->k", c, c)[None, :] - 2.0 * Z @ c.T
    labels = d2.argmin(axis=1)
    return labels, float(np.sum(d2[np.arange(N), labels] + z2))


@pytest.mark.parametrize("thresh", [0.0, 1e-4, 1e-2, -1.0])  # -1: the 100-iteration cap
def test_batched_lloyd_is_plain_lloyd(thresh: float) -> None:
    """The batched Lloyd (starts leaving the batch, the last pass skipped at a fixed point) gives
    each start plain Lloyd's labels and inertia, ties and empty clusters included."""
    from studio.learn.gmm import _kmeans_plus_plus, _lloyd

    rng = np.random.default_rng(11)
    Z = np.concatenate([rng.normal(c, 0.7, size=(90, 3)) for c in rng.normal(0, 2.5, (5, 3))])
    centres = _kmeans_plus_plus(Z, 5, 4, np.random.default_rng(2))
    # a start with two equal centres: every point nearest to them is a tie, and one of them
    # ends empty (argmin gives ties to the first), so it takes the worst-served point
    tied = np.stack([Z[0], Z[0], Z[40], Z[200], Z[300]])[None]
    # a start whose centres sit together on one side: clusters empty at the first assignment
    crowded = (Z[:1] + 1e-3 * np.arange(5)[:, None])[None]
    starts = np.concatenate([centres, tied, crowded])
    onehot, inertia = _lloyd(Z, starts, thresh)
    for s in range(starts.shape[0]):
        labels, ref_inertia = _lloyd_one_start(Z, starts[s], thresh)
        np.testing.assert_array_equal(onehot[s].argmax(axis=0), labels)
        assert onehot[s].sum(axis=0).tolist() == [1.0] * Z.shape[0]  # one-hot, ties broken
        assert inertia[s] == pytest.approx(ref_inertia, rel=1e-10)


def test_kmeans_plus_plus_is_the_greedy_rule_per_start() -> None:
    """The side-by-side draw (one cumulative sum over all starts) picks, for each start, the
    centres the greedy k-means++ rule picks from the same random numbers."""
    from studio.learn.gmm import _kmeans_plus_plus

    rng = np.random.default_rng(5)
    Z = np.concatenate([rng.normal(c, 0.5, size=(70, 2)) for c in rng.normal(0, 3, (6, 2))])
    N, K, S = Z.shape[0], 6, 3
    T = 2 + int(np.log(K))
    got = _kmeans_plus_plus(Z, K, S, np.random.default_rng(9))
    draws = np.random.default_rng(9)
    first = draws.integers(N, size=S)
    u = draws.random((K - 1, S, T))
    for s in range(S):
        idx = [int(first[s])]
        d2 = np.sum((Z - Z[idx[0]]) ** 2, axis=1)
        for k in range(1, K):
            cum = np.cumsum(d2)
            cand = np.minimum(np.searchsorted(cum, u[k - 1, s] * cum[-1], side="right"), N - 1)
            cand_d2 = np.minimum(np.sum((Z[cand][:, None, :] - Z[None]) ** 2, axis=2), d2)
            best = int(np.argmin(cand_d2.sum(axis=1)))
            idx.append(int(cand[best]))
            d2 = cand_d2[best]
        np.testing.assert_array_equal(got[s], Z[idx])


def test_the_fitted_model_is_the_model_its_arrays_make() -> None:
    """fit_gmm builds its result without the constructor's checks; the arrays it derives (scale,
    Cholesky factors, priors) are the constructor's own, bit for bit, and read-only."""
    rng = np.random.default_rng(2)
    X = np.concatenate([rng.normal(c, [0.3, 40.0, 1e-3], size=(80, 3)) for c in (0.0, 2.0, 5.0)])
    for k in (1, 3, 5):
        m = fit_gmm(X, k, seed=k)
        rebuilt = GaussianMixture(
            **m.as_arrays(),
            n_iter=m.n_iter,
            converged=m.converged,
            log_likelihood_history=m.log_likelihood_history,
        )
        for name in ("_priors", "_means", "_covs", "_scale", "_L", "_history"):
            np.testing.assert_array_equal(getattr(m, name), getattr(rebuilt, name))
            assert not getattr(m, name).flags.writeable
        np.testing.assert_array_equal(m.covariances, np.swapaxes(m.covariances, 1, 2))
        np.testing.assert_array_equal(m.score_samples(X), rebuilt.score_samples(X))


def test_floored_e_step_is_plain_em_on_far_apart_clusters() -> None:
    """One EM step of the fit equals one plain EM step from the public responsibilities.

    The fit floors the exponents of exp(log γ − max) at −600 for speed (numpy's exp is 10–20×
    slower below ≈ −708); on clusters 1,000 standard deviations apart, where most exponents are
    far below that, the step must still be plain EM's.
    """
    rng = np.random.default_rng(5)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    X = np.concatenate([rng.normal(c, 0.01, size=(100, 2)) for c in centres])
    X = np.concatenate([X, rng.normal(5.0, 2.0, size=(30, 2))])  # a few points in between
    m0 = fit_gmm(X, 3, max_iter=0, seed=1)
    a = m0._weighted_log_densities(X)
    assert (a - a.max(axis=1, keepdims=True)).min() < -1000.0  # the floor is in play
    m1 = fit_gmm(X, 3, max_iter=1, tol=1e-300, seed=1)
    assert m1.n_iter == 1
    g = m0.responsibilities(X)  # unfloored: exact zeros where the exponent underflows
    Nk = g.sum(axis=0)
    means = (g.T @ X) / Nk[:, None]
    d = X[None, :, :] - means[:, None, :]
    covs = np.einsum("nk,kni,knj->kij", g, d, d) / Nk[:, None, None] + 1e-6 * np.eye(2)
    order = np.argsort(means[:, 0], kind="stable")
    np.testing.assert_allclose(m1.priors, Nk[order] / Nk.sum(), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(m1.means, means[order], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(m1.covariances, covs[order], rtol=1e-7, atol=1e-12)


def test_augmented_e_step_is_the_direct_log_density() -> None:
    """The E-step from the augmented moments' inverse equals log π_k N(z; μ_k, Σ_k) evaluated
    directly (differences z − μ, one triangular solve), on well and badly conditioned
    components alike, and the M-step's moments are the weighted means and covariances."""
    from studio.learn.gmm import _Features

    rng = np.random.default_rng(4)
    Z = rng.standard_normal((300, 3))
    Z[:100, 2] = 0.5 * Z[:100, 0] + 1e-4 * Z[:100, 2]  # a nearly flat group
    Z -= Z.mean(axis=0)
    Z /= Z.std(axis=0)
    resp = rng.random((4, 300))
    resp[0, 100:] = 1e-9  # component 0 has the flat group alone: a near-singular covariance
    resp[1:, :100] = 1e-9
    resp /= resp.sum(axis=0)
    reg = np.full(3, 1e-6)
    f = _Features(Z)
    f.prepare(4, reg)
    Nk, means, M = f.moments(resp, None)
    covs = f.covariances(means, M)
    np.testing.assert_allclose(Nk, resp.sum(axis=1), rtol=1e-13)
    np.testing.assert_allclose(means, resp @ Z / Nk[:, None], rtol=1e-12, atol=1e-14)
    d = Z[None] - means[:, None]
    direct = np.einsum("kn,kni,knj->kij", resp, d, d) / Nk[:, None, None] + np.diag(reg)
    np.testing.assert_allclose(covs, direct, rtol=1e-9, atol=1e-13)
    assert np.linalg.cond(covs[0]) > 1e6
    a = f.e_step(Nk, M)
    assert f.jittered is None  # no jitter needed
    model = GaussianMixture(priors=Nk / 300, means=means, covariances=covs)
    direct = model._weighted_log_densities(Z).T
    # the expanded quadratic form rounds at ~eps × cond(Σ) relative to the term itself (a far
    # point's −5e6 nats under the flat component), the same as the features' form always did
    err = np.abs(a - direct) / np.maximum(1.0, np.abs(direct))
    assert err[0].max() < 1e-9 and err[1:].max() < 1e-13


def test_an_empty_component_in_the_loop_is_restarted_with_weights_summing_to_n() -> None:
    from studio.learn.gmm import _Features

    rng = np.random.default_rng(0)
    Z = rng.standard_normal((50, 2))
    f = _Features(Z)
    f.prepare(3, np.full(2, 1e-6))
    resp = np.zeros((3, 50))
    resp[0, :25] = 1.0
    resp[1, 25:] = 1.0  # component 2 owns nothing
    ll = rng.standard_normal(50)
    Nk, means, M = f.moments(resp, lambda: ll)
    np.testing.assert_allclose(means[2], Z[np.argmin(ll)])
    assert Nk.sum() == pytest.approx(50.0) and Nk[2] > 0
    a = f.e_step(Nk, M)
    assert np.all(np.isfinite(a))


def test_an_integer_seed_is_the_default_rng_stream() -> None:
    """Seeding restores a cached generator state: the fit is the one from default_rng(seed)."""
    X, _, _ = _two_blobs(200, seed=3)
    for seed in (0, 7, 7, 2**40):
        a = fit_gmm(X, 3, seed=seed)
        b = fit_gmm(X, 3, seed=np.random.default_rng(seed))
        np.testing.assert_array_equal(a.means, b.means)
        np.testing.assert_array_equal(a.log_likelihood_history, b.log_likelihood_history)


def test_e_step_falls_back_on_a_jittered_covariance_when_m_does_not_factorise() -> None:
    """The E-step factorises the augmented moments M = [[1, μᵀ], [μ, Σ + μμᵀ]] itself; when M
    does not factorise (a Schur complement Σ that is not positive definite), Σ is formed,
    jittered until it factorises and used, and :meth:`covariances` reports that Σ."""
    from studio.learn.gmm import _Features

    rng = np.random.default_rng(8)
    Z = rng.standard_normal((200, 2))
    Z -= Z.mean(axis=0)
    Z /= Z.std(axis=0)
    f = _Features(Z)
    f.prepare(2, np.zeros(2))
    resp = rng.random((2, 200))
    resp /= resp.sum(axis=0)
    Nk, means, M = f.moments(resp, None)
    good = f.covariances(means, M).copy()
    bad = np.diag([1.0, -1e-7])  # component 1: a negative variance, so M[1] has no factor
    M[1, 1:, 1:] = bad + np.outer(means[1], means[1])
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(M)
    a = f.e_step(Nk, M)
    used = f.jittered
    assert used is not None and f.covariances(means, M) is used
    np.linalg.cholesky(used)  # positive definite now
    np.testing.assert_allclose(used[0], good[0], rtol=1e-12)  # the other component as it was
    assert np.abs(used[1] - bad).max() < 1e-5  # a small jitter on the diagonal
    model = GaussianMixture(priors=Nk / 200, means=means, covariances=used)
    direct = model._weighted_log_densities(Z).T
    err = np.abs(a - direct) / np.maximum(1.0, np.abs(direct))
    assert np.all(np.isfinite(a)) and err.max() < 1e-8


def test_a_float64_matrix_is_checked_as_any_input() -> None:
    """A float64 matrix skips the conversion (it is copied straight into the features), not
    the checks: NaN and infinities (also +inf and −inf in one column) are refused first, as
    for any other input, before the parameters are looked at."""
    X = np.random.default_rng(1).standard_normal((40, 3))
    for bad in ([(3, 1, np.nan)], [(0, 0, np.inf)], [(2, 2, np.inf), (5, 2, -np.inf)]):
        Y = X.copy()
        for i, j, v in bad:
            Y[i, j] = v
        for data in (Y, Y.tolist(), Y[:, ::-1]):
            with pytest.raises(DataError, match="NaN or infinite"):
                fit_gmm(data, 0)  # the data's error, not n_components'
    strided = np.asfortranarray(X)[::2]
    a, b = fit_gmm(strided, 2, seed=3), fit_gmm(strided.tolist(), 2, seed=3)
    np.testing.assert_array_equal(a.means, b.means)
    np.testing.assert_array_equal(a.log_likelihood_history, b.log_likelihood_history)


def test_em_factorises_the_augmented_moments_not_a_formed_covariance(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Each E-step factorises M = E[uuᵀ] itself (one LAPACK call gives L_M); the covariance is
    formed (and factorised by ``_cholesky``) only when M does not factorise, and once for the
    model: no iteration pays for forming Σ in numpy."""
    import studio.learn.gmm as gmm

    calls: list[int] = []
    real = gmm._cholesky
    monkeypatch.setattr(gmm, "_cholesky", lambda c: calls.append(1) or real(c))
    X, _, _ = _two_blobs(300, seed=2)
    m = fit_gmm(X, 3, seed=0)
    assert m.n_iter > 3 and calls == []
    assert m.log_likelihood(X) == pytest.approx(m.log_likelihood_history[-1], abs=1e-12)
