"""Gaussian mixture models with full covariances, fitted by EM (Li et al. 2021, eq. 9–13).

Li et al. 2021 is the mobile-robot paper: J. Li, J. Wang, S. Wang and C. Yang, "Human–robot
skill transmission for mobile robot via learning by demonstration", Neural Computing and
Applications (2021), doi:10.1007/s00521-021-06449-x (equation numbers are its own). Its eq. 9–13
define the mixture (priors, means, covariances, the Gaussian density). The E- and M-steps are the
standard EM from a k-means start, as in section 3.3 of the arm paper, Ogenyi, Ju and Liu, "An
Intuitive Robot Learning from Human Demonstration" (venue not given in the project's notes). No
equation number of Li et al. 2021 is cited for the E- and M-step updates (they were labelled
eq. 12 and 13 before, wrongly).

The density is

    p(x) = Σ_k π_k N(x; μ_k, Σ_k),   N(x; μ, Σ) = exp(−½ (x − μ)ᵀ Σ⁻¹ (x − μ)) / √((2π)^D |Σ|)

(Li et al.'s eq. 11 normaliser √(8π³|Ξ|) is the D = 3 case). Everything is computed in the log
domain: log N uses a Cholesky factor L (Σ = L Lᵀ), log|Σ| = 2 Σ log L_ii and the Mahalanobis term is
‖L⁻¹(x − μ)‖²; responsibilities are normalised with a max-subtracted log-sum-exp,

    log Σ_k exp(a_k) = m + log Σ_k exp(a_k − m),   m = max_k a_k,

so the largest term is exp(0) = 1 and nothing underflows however far a point lies. Columns are
rescaled before any factorisation (EM works on standardised data; a given model factorises
D⁻¹ΣD⁻¹ with D = diag(√max_k Σ_k,jj)), so a column in micrometres next to one in kilometres costs no
precision. Results are always reported in the caller's units.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from studio.errors import ConfigError, DataError, RunCancelled

FloatArray = NDArray[np.float64]
InitMethod = Literal["kmeans", "random"]

_LOG_2PI = math.log(2.0 * math.pi)
#: Smallest variance (in standardised units, i.e. relative to each column's variance) that EM
#: lets a covariance have, whatever ``reg`` is: keeps every Cholesky factor well defined.
_VAR_FLOOR = 1e-10
#: A component whose total responsibility falls below this many points is "empty" and restarted.
_EMPTY = 1e-8
_LLOYD_MAX_ITER = 100
#: Responsibility exponents (log γ less the point's largest) are floored here; see fit_gmm.
_EXP_FLOOR = -600.0
#: Lloyd stops when the centres move less than this × the mean column variance (scikit-learn's).
_LLOYD_TOL = 1e-4


def as_matrix(X: ArrayLike, name: str = "X") -> FloatArray:
    """``X`` as a finite float64 array of shape (N, D), N ≥ 1, D ≥ 1; :class:`DataError` if not."""
    try:
        A = np.array(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{name} is not a numeric array: {exc}") from None
    if A.ndim != 2 or A.shape[0] < 1 or A.shape[1] < 1:
        raise DataError(f"{name} must have shape (N, D) with N, D >= 1, got {A.shape}")
    if not np.all(np.isfinite(A)):
        raise DataError(f"{name} contains NaN or infinite values")
    return A


def logsumexp_rows(a: FloatArray) -> FloatArray:
    """log Σ_k exp(a[n, k]) for each row n of ``a`` (N, K), max-subtracted (never over/underflows).

    Rows that are entirely −inf give −inf.
    """
    m = np.max(a, axis=1, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(a - m), axis=1)) + m[:, 0]
    return out


def _cholesky(covs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Cholesky factors of a stack (K, D, D); a factor that fails gets a growing diagonal jitter.

    Returns ``(L, covs_used)``; ``covs_used`` differs from ``covs`` only where jitter was needed.
    Raises :class:`DataError` if a covariance cannot be made positive definite.
    """
    try:
        return np.linalg.cholesky(covs), covs
    except np.linalg.LinAlgError:
        pass
    covs = covs.copy()
    L = np.empty_like(covs)
    eye = np.eye(covs.shape[-1])
    for k in range(covs.shape[0]):
        c = covs[k]
        jitter = _VAR_FLOOR * max(float(np.mean(np.abs(np.diag(c)))), 1.0)
        for _ in range(12):
            try:
                L[k] = np.linalg.cholesky(c)
                covs[k] = c
                break
            except np.linalg.LinAlgError:
                c = covs[k] + jitter * eye
                jitter *= 10.0
        else:
            raise DataError(f"covariance of component {k} is not positive definite")
    return L, covs


def _log_gauss(Z: FloatArray, means: FloatArray, L: FloatArray) -> FloatArray:
    """log N(z_n; μ_k, L_k L_kᵀ) for all n, k: shape (N, K). Vectorised over both."""
    D = Z.shape[1]
    Linv = np.linalg.inv(L)  # (K, D, D), lower triangular
    # y_kn = L_k⁻¹ (z_n − μ_k); computed as z_n L_k⁻ᵀ − μ_k L_k⁻ᵀ to avoid a (K, N, D) difference
    Pt = np.swapaxes(Linv, 1, 2)
    Y = Z @ Pt - (means[:, None, :] @ Pt)  # (K, N, D)
    maha = np.einsum("knd,knd->kn", Y, Y)
    log_det = 2.0 * np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), axis=1)  # (K,)
    return (-0.5 * (maha + (log_det + D * _LOG_2PI)[:, None])).T


class GaussianMixture:
    """A Gaussian mixture p(x) = Σ_k π_k N(x; μ_k, Σ_k), full covariances (Li et al., eq. 9–11).

    Build one with :func:`fit_gmm`, or directly from given parameters (so that
    :func:`studio.learn.gmr` runs on a model fitted elsewhere). Instances are immutable; their
    arrays are read-only.

    Parameters
    ----------
    priors : array_like, shape (K,)
        Mixing weights π_k ≥ 0; normalised to sum to 1 (left as given when they already do, to
        rounding, so that a stored model is rebuilt bit for bit).
    means : array_like, shape (K, D)
        Component means μ_k.
    covariances : array_like, shape (K, D, D)
        Component covariances Σ_k, symmetric positive definite (symmetrised on entry).
    n_iter : int
        EM iterations (M-steps after initialisation) that produced the model; 0 if given.
    converged : bool
        Whether EM stopped on ``tol`` rather than ``max_iter``.
    log_likelihood_history : array_like, shape (n_iter + 1,)
        Mean log-likelihood per sample (nats) of the training data after initialisation and after
        each M-step; the last entry is the returned model's.

    Raises
    ------
    DataError
        On inconsistent shapes, non-finite values, negative priors or a covariance that is not
        positive definite.
    """

    def __init__(
        self,
        *,
        priors: ArrayLike,
        means: ArrayLike,
        covariances: ArrayLike,
        n_iter: int = 0,
        converged: bool = False,
        log_likelihood_history: ArrayLike = (),
    ) -> None:
        mu = as_matrix(means, "means")
        K, D = mu.shape
        w = np.array(priors, dtype=np.float64).reshape(-1)
        S = np.array(covariances, dtype=np.float64)
        if w.shape != (K,):
            raise DataError(f"priors must have shape ({K},), got {w.shape}")
        if S.shape != (K, D, D):
            raise DataError(f"covariances must have shape ({K}, {D}, {D}), got {S.shape}")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(S))):
            raise DataError("priors and covariances must be finite")
        if np.any(w < 0) or w.sum() <= 0:
            raise DataError("priors must be non-negative and not all zero")
        if abs(w.sum() - 1.0) > 4.0 * K * np.finfo(np.float64).eps:
            w = w / w.sum()  # priors that already sum to 1 (to rounding) are kept bit for bit
        S = 0.5 * (S + np.swapaxes(S, 1, 2))
        diag = np.diagonal(S, axis1=1, axis2=2)
        if np.any(diag <= 0):
            raise DataError("covariances must have positive diagonals")
        scale = np.sqrt(diag.max(axis=0))
        S_scaled = S / np.outer(scale, scale)
        try:
            L = np.linalg.cholesky(S_scaled)
        except np.linalg.LinAlgError:
            bad = [k for k in range(K) if not _is_pd(S_scaled[k])]
            raise DataError(f"covariance of component {bad[0]} is not positive definite") from None
        hist = np.array(log_likelihood_history, dtype=np.float64).reshape(-1)
        for a in (w, mu, S, hist, scale, L):
            a.setflags(write=False)
        self._priors = w
        self._means = mu
        self._covs = S
        self._scale = scale
        self._L = L  # Cholesky factors of the scaled covariances
        self._n_iter = int(n_iter)
        self._converged = bool(converged)
        self._history = hist

    # ------------------------------------------------------------------ attributes
    @property
    def priors(self) -> FloatArray:
        """Mixing weights π, shape (K,)."""
        return self._priors

    @property
    def means(self) -> FloatArray:
        """Component means μ, shape (K, D)."""
        return self._means

    @property
    def covariances(self) -> FloatArray:
        """Component covariances Σ, shape (K, D, D)."""
        return self._covs

    @property
    def n_components(self) -> int:
        """K."""
        return int(self._means.shape[0])

    @property
    def n_dims(self) -> int:
        """D."""
        return int(self._means.shape[1])

    @property
    def n_iter(self) -> int:
        """EM iterations (M-steps after the initial one); 0 for a model built from parameters."""
        return self._n_iter

    @property
    def converged(self) -> bool:
        """True if EM stopped because the mean log-likelihood changed by less than ``tol``."""
        return self._converged

    @property
    def log_likelihood_history(self) -> FloatArray:
        """Mean training log-likelihood per sample after init and each M-step, shape (n_iter+1,)."""
        return self._history

    @property
    def n_parameters(self) -> int:
        """Free parameters: (K − 1) + K·D + K·D(D + 1)/2."""
        K, D = self.n_components, self.n_dims
        return (K - 1) + K * D + K * D * (D + 1) // 2

    # ------------------------------------------------------------------ densities
    def _check(self, X: ArrayLike) -> FloatArray:
        A = as_matrix(np.atleast_2d(np.asarray(X, dtype=np.float64)), "X")
        if A.shape[1] != self.n_dims:
            raise DataError(f"X must have {self.n_dims} columns, got {A.shape[1]}")
        return A

    def _weighted_log_densities(self, X: FloatArray) -> FloatArray:
        """log π_k + log N(x_n; μ_k, Σ_k), shape (N, K)."""
        Z = X / self._scale
        logp = _log_gauss(Z, self._means / self._scale, self._L)
        with np.errstate(divide="ignore"):
            return logp + np.log(self._priors) - np.sum(np.log(self._scale))

    def score_samples(self, X: ArrayLike) -> FloatArray:
        """Log density log p(x_n) of each row, shape (N,); finite for any finite x."""
        return logsumexp_rows(self._weighted_log_densities(self._check(X)))

    def log_likelihood(self, X: ArrayLike) -> float:
        """Mean log-likelihood per sample, (1/N) Σ_n log p(x_n), in nats."""
        return float(np.mean(self.score_samples(X)))

    def responsibilities(self, X: ArrayLike) -> FloatArray:
        """E-step posterior γ_nk = π_k N(x_n; k) / Σ_j π_j N(x_n; j), shape (N, K)."""
        a = self._weighted_log_densities(self._check(X))
        return np.exp(a - logsumexp_rows(a)[:, None])

    def bic(self, X: ArrayLike) -> float:
        """Bayesian information criterion −2 N·LL + p ln N (lower is better)."""
        A = self._check(X)
        return -2.0 * A.shape[0] * self.log_likelihood(A) + self.n_parameters * math.log(A.shape[0])

    def aic(self, X: ArrayLike) -> float:
        """Akaike information criterion −2 N·LL + 2p (lower is better)."""
        A = self._check(X)
        return -2.0 * A.shape[0] * self.log_likelihood(A) + 2.0 * self.n_parameters

    # ------------------------------------------------------------------ algebra
    def marginal(self, dims: Sequence[int]) -> GaussianMixture:
        """The mixture of the marginals over ``dims`` (same priors): a model over len(dims) dims."""
        idx = _dims(dims, self.n_dims, "dims")
        return GaussianMixture(
            priors=self._priors,
            means=self._means[:, idx],
            covariances=self._covs[:, idx][:, :, idx],
        )

    def sample(self, n: int, *, seed: int | np.random.Generator = 0) -> FloatArray:
        """``n`` independent draws, shape (n, D)."""
        rng = np.random.default_rng(seed)
        counts = rng.multinomial(int(n), self._priors)
        L = self._L * self._scale[None, :, None]  # Cholesky factor of Σ_k
        parts = [
            self._means[k] + rng.standard_normal((c, self.n_dims)) @ L[k].T
            for k, c in enumerate(counts)
        ]
        out = np.concatenate(parts, axis=0)
        return out[rng.permutation(out.shape[0])]

    def as_arrays(self) -> dict[str, FloatArray]:
        """The parameters as plain arrays (for ``.npy`` files); inverse ``GaussianMixture(**d)``."""
        return {
            "priors": np.array(self._priors),
            "means": np.array(self._means),
            "covariances": np.array(self._covs),
        }

    def __repr__(self) -> str:
        return (
            f"GaussianMixture(n_components={self.n_components}, n_dims={self.n_dims}, "
            f"n_iter={self._n_iter}, converged={self._converged})"
        )


def _is_pd(c: FloatArray) -> bool:
    try:
        np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        return False
    return True


def _dims(dims: Sequence[int], D: int, name: str) -> list[int]:
    try:
        idx = [int(d) for d in dims]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a sequence of integers") from None
    if not idx:
        raise ConfigError(f"{name} must not be empty")
    if len(set(idx)) != len(idx):
        raise ConfigError(f"{name} has repeated dimensions: {idx}")
    if any(d < 0 or d >= D for d in idx):
        raise ConfigError(f"{name} {idx} out of range for a {D}-dimensional model")
    return idx


# ---------------------------------------------------------------------- initialisation
def _kmeans_plus_plus(Z: FloatArray, K: int, n_starts: int, rng: np.random.Generator) -> FloatArray:
    """Greedy k-means++ initial centres for ``n_starts`` independent starts, shape (S, K, D).

    Arthur & Vassilvitskii, "k-means++: the advantages of careful seeding" (2007), greedy form
    as in scikit-learn: each new centre is the best (lowest potential) of 2 + ln K candidates
    drawn with probability ∝ D²(x). The starts are drawn side by side (one array operation per
    centre for all of them), so S starts cost little more than one.

    Raises :class:`DataError` when the data has fewer than K distinct rows (the D² potential
    reaches zero before K centres are placed).
    """
    N, D = Z.shape
    S = n_starts
    T = 2 + int(math.log(K))
    z2 = np.einsum("nd,nd->n", Z, Z)
    Zm = np.empty((D + 1, N))  # [−2 zᵀ; 1]: [c, ‖c‖²] · [−2z; 1] + ‖z‖² = ‖z − c‖²
    np.multiply(Z.T, -2.0, out=Zm[:-1])
    Zm[-1] = 1.0
    rows = np.arange(S)
    centres = np.empty((S, K, D))
    centres[:, 0] = Z[rng.integers(N, size=S)]
    d2 = _sq_dist(centres[:, 0], Zm, z2)  # (S, N)
    offset = rows[:, None] * N
    for k in range(1, K):
        cum = np.cumsum(d2, axis=1)
        pot = cum[:, -1:]
        if pot.min() <= 0.0:
            raise DataError(f"X has {k} distinct rows, fewer than n_components={K}")
        # one searchsorted for all starts: row s's normalised cumulative sum is shifted to [s, s+1]
        cum /= pot
        cum += rows[:, None]
        u = rng.random((S, T)) + rows[:, None]
        cand = np.searchsorted(cum.ravel(), u, side="right")
        cand = np.clip(cand - offset, 0, N - 1)  # (S, T) row indices into Z
        C = Z[cand]  # (S, T, D)
        d2_cand = _sq_dist(C.reshape(S * T, D), Zm, z2).reshape(S, T, N)
        np.minimum(d2_cand, d2[:, None, :], out=d2_cand)
        best = np.argmin(d2_cand.sum(axis=2), axis=1)
        centres[:, k] = C[rows, best]
        d2 = d2_cand[rows, best]
    return centres


def _sq_dist(C: FloatArray, Zm: FloatArray, z2: FloatArray) -> FloatArray:
    """‖z_n − c_m‖² (M, N), clipped at 0 (rounding), by one product with ``Zm`` = [−2 zᵀ; 1]."""
    M, D = C.shape
    aug = np.empty((M, D + 1))
    aug[:, :-1] = C
    aug[:, -1] = np.einsum("md,md->m", C, C)
    out = aug @ Zm
    out += z2
    return np.maximum(out, 0.0, out=out)


def _lloyd(
    Z: FloatArray, centres: FloatArray, thresh: float
) -> tuple[NDArray[np.intp], FloatArray]:
    """Lloyd's k-means from ``centres`` (S, K, D), all S starts side by side, to convergence.

    A start stops when its centres moved by at most ``thresh`` in total squared distance
    (scikit-learn's rule, with 1e-4 × the mean column variance; an assignment that no longer
    changes moves them by exactly 0), or after 100 iterations; a stopped start leaves the batch,
    so one slow start does not make the others pay for its iterations. The labels are those of
    the final centres. An empty cluster takes the point its start serves worst, as in
    scikit-learn. Returns ``(labels (S, N), inertia (S,))``, the inertia being
    Σ_n ‖z_n − c_label(n)‖².

    Each iteration is a handful of whole-array operations on the starts still running: the
    squared distances (less the common ‖z‖²) come from one matrix product of [c, ‖c‖²] with
    [−2z; 1]; the
    assignment is the indicator d2 == min_k d2 (a fast reduction, where argmin over a short axis
    is slow in numpy), which is also the one-hot matrix whose product with [z, 1] gives the
    centroid sums and the counts. A tie (a point equidistant to two centres) would count twice,
    which the counts show; it is resolved by argmin.
    """
    S, K, D = centres.shape
    N = Z.shape[0]
    Z1 = np.empty((N, D + 1))
    Z1[:, :-1] = Z
    Z1[:, -1] = 1.0
    Zm = np.empty((D + 1, N))  # [−2 zᵀ; 1]: [c, ‖c‖²] · [−2z; 1] = ‖c‖² − 2 c·z
    np.multiply(Z.T, -2.0, out=Zm[:-1])
    Zm[-1] = 1.0
    z2 = np.einsum("nd,nd->n", Z, Z)
    aug = np.empty((S, K, D + 1))  # the running starts' centres, each with its ‖c‖²
    aug[:, :, :-1] = centres
    run = np.arange(S)  # the starts still iterating
    cur = aug
    for _ in range(_LLOYD_MAX_ITER):
        d2, onehot, sums = _assign(cur, Zm, Z1)
        counts = sums[:, :, -1:]
        if counts.min() == 0.0:
            onehot = _fill_empty(d2 + z2, onehot, counts[:, :, 0])
            sums = onehot @ Z1
            counts = sums[:, :, -1:]
            if counts.min() == 0.0:
                # a cluster can still be empty when duplicates leave fewer distinct points than
                # K: it keeps its centre
                sums = np.where(counts > 0, sums, cur)
                counts = np.maximum(counts, 1.0)
        # the new centres, in place of the sums; the last column becomes 1 (overwritten later)
        sums /= counts
        step = sums[:, :, :-1] - cur[:, :, :-1]
        shift = np.einsum("skd,skd->s", step, step)
        done = shift <= thresh
        n_done = np.count_nonzero(done)
        if n_done == run.size:
            aug[run] = sums
            break
        if n_done:
            aug[run[done]] = sums[done]
            run, cur = run[~done], sums[~done]
        else:
            cur = sums
    else:
        aug[run] = cur
    d2, onehot, _ = _assign(aug, Zm, Z1)
    labels = (np.arange(K, dtype=np.float64) @ onehot).astype(np.intp)  # exact: one-hot rows
    inertia = np.sum(d2.min(axis=1), axis=1) + np.sum(z2)
    return labels, inertia


def _assign(
    aug: FloatArray, Zm: FloatArray, Z1: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Nearest-centre assignment of every point, for S starts at once.

    ``aug`` (S, K, D + 1) holds the centres in its first D columns; its last column is
    overwritten with ‖c‖². ``Zm`` is [−2 zᵀ; 1] (D + 1, N) and ``Z1`` is [z, 1] (N, D + 1).
    Returns the squared distances less ‖z‖² (S, K, N), the one-hot nearest-centre matrix
    (S, K, N) and its product with [z, 1] (S, K, D + 1): the centroid sums, then the counts.
    """
    S, K, D1 = aug.shape
    c = aug[:, :, :-1]
    aug[:, :, -1] = np.einsum("skd,skd->sk", c, c)
    d2 = (aug.reshape(S * K, D1) @ Zm).reshape(S, K, -1)
    onehot = np.equal(d2, d2.min(axis=1, keepdims=True)).astype(np.float64)
    sums = (onehot.reshape(S * K, -1) @ Z1).reshape(S, K, D1)
    if np.sum(sums[:, :, -1]) != S * d2.shape[2]:  # a point counted twice: a tie, break it
        labels = np.argmin(d2, axis=1)
        onehot = np.zeros_like(d2)
        np.put_along_axis(onehot, labels[:, None, :], 1.0, axis=1)
        sums = (onehot.reshape(S * K, -1) @ Z1).reshape(S, K, D1)
    return d2, onehot, sums


def _fill_empty(dist2: FloatArray, onehot: FloatArray, counts: FloatArray) -> FloatArray:
    """Give each empty cluster of each start the point its current centre serves worst.

    ``dist2`` (S, K, N) are the squared distances from every centre to every point.
    """
    onehot = onehot.copy()
    for s in np.flatnonzero(np.any(counts == 0, axis=1)):
        served = np.sum(dist2[s] * onehot[s], axis=0)  # each point's distance to its centre
        for k in np.flatnonzero(counts[s] == 0):
            far = int(np.argmax(served))
            onehot[s, :, far] = 0.0
            onehot[s, k, far] = 1.0
            served[far] = -np.inf
    return onehot


def _initial_labels(
    Z: FloatArray, K: int, rng: np.random.Generator, init: InitMethod, n_init: int, var_z: float
) -> NDArray[np.intp]:
    """Hard initial assignment (N,); ``var_z`` is the mean column variance of ``Z``."""
    if init == "kmeans":
        centres = _kmeans_plus_plus(Z, K, n_init, rng)
        labels, inertia = _lloyd(Z, centres, _LLOYD_TOL * var_z)
        return labels[int(np.argmin(inertia))]
    # "random": K distinct data points as centres, one nearest-centre assignment
    uniq = np.unique(Z, axis=0)
    if uniq.shape[0] < K:
        raise DataError(f"X has {uniq.shape[0]} distinct rows, fewer than n_components={K}")
    centres = uniq[rng.choice(uniq.shape[0], size=K, replace=False)]
    d2 = np.einsum("kd,kd->k", centres, centres)[:, None] - 2.0 * centres @ Z.T
    return np.argmin(d2, axis=0)


# ---------------------------------------------------------------------- EM
class _Features:
    """Per-sample monomials [z_i z_j (i ≤ j), z_i, 1] of the (standardised) data, shape (N, F).

    Both EM steps reduce to one matrix product with them: the M-step's weighted moments are
    γᵀ[zzᵀ, z, 1], and the E-step's Mahalanobis terms are quadratic forms
    zᵀPz − 2zᵀPμ + μᵀPμ (P = Σ⁻¹), i.e. linear in these features. In standardised coordinates
    the cancellation in the expanded forms costs at most ~1e-12 relative to the variances.

    Stored as ``Qt`` (F, N), rows contiguous, built one row block per i (D products); ``Q`` is
    its transpose (a view: BLAS takes it as a transposed operand, no copy).
    """

    def __init__(self, Z: FloatArray) -> None:
        N, D = Z.shape
        self.D = D
        self.iu, self.ju = np.triu_indices(D)
        n_q = self.iu.size
        Zt = Z.T
        self.Qt = np.empty((n_q + D + 1, N))
        row = 0
        for i in range(D):
            np.multiply(Zt[i:], Zt[i], out=self.Qt[row : row + D - i])
            row += D - i
        self.Qt[n_q:-1] = Zt
        self.Qt[-1] = 1.0
        self.Q = self.Qt.T
        # flat (row-major) positions of the upper triangle in a D × D matrix, and for each of
        # the D² entries (i, j) the position of z_min(i,j) z_max(i,j) among the monomials
        self.upper = self.iu * D + self.ju
        sym = np.empty((D, D), dtype=np.intp)
        sym[self.iu, self.ju] = np.arange(n_q)
        sym[self.ju, self.iu] = np.arange(n_q)
        self.sym = sym.ravel()
        # −½ × (1 on the diagonal, 2 off it): zᵀPz = Σ_i P_ii z_i² + 2 Σ_{i<j} P_ij z_i z_j
        self.quad = np.where(self.iu == self.ju, -0.5, -1.0)
        self.const = -0.5 * D * _LOG_2PI

    def log_weighted(self, priors: FloatArray, means: FloatArray, L: FloatArray) -> FloatArray:
        """log π_k + log N(z_n; μ_k, L_k L_kᵀ), shape (K, N) (N contiguous: fast reductions)."""
        K, D = means.shape
        n_q = self.iu.size
        Linv = np.linalg.inv(L)
        P = np.swapaxes(Linv, 1, 2) @ Linv  # Σ⁻¹, (K, D, D)
        Pmu = (P @ means[:, :, None])[:, :, 0]
        # −½ log|Σ| = −Σ_i log L_ii
        half_log_det = np.log(L.reshape(K, D * D)[:, :: D + 1]).sum(axis=1)
        W = np.empty((K, n_q + D + 1))
        np.multiply(P.reshape(K, D * D)[:, self.upper], self.quad, out=W[:, :n_q])
        W[:, n_q:-1] = Pmu
        # priors > 0 here: the M-step gives every component at least _EMPTY points' weight
        W[:, -1] = (
            np.log(priors) + self.const - half_log_det - 0.5 * np.einsum("ki,ki->k", means, Pmu)
        )
        return W @ self.Qt

    def m_step(
        self, resp: FloatArray, reg_z: FloatArray, point_ll: FloatArray | None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """M-step (standard EM, module docstring), ``reg_z`` added to every covariance diagonal.

        A component with total responsibility below ``_EMPTY`` points is restarted at the data
        point the current mixture explains worst (lowest log-likelihood), with the average
        covariance of the others and the weight of one point.
        """
        D = self.D
        n_q = self.iu.size
        mom = resp @ self.Q  # (K, F): Σ γ z_i z_j, Σ γ z_i, Σ γ
        K = mom.shape[0]
        Nk = mom[:, -1].copy()
        Nk_safe = np.maximum(Nk, _EMPTY)
        mom /= Nk_safe[:, None]
        means = mom[:, n_q:-1]
        covs = mom[:, self.sym].reshape(K, D, D)  # E[z zᵀ] per component
        covs -= means[:, :, None] * means[:, None, :]
        covs.reshape(K, D * D)[:, :: D + 1] += reg_z
        if Nk.min() < _EMPTY:
            dead = np.flatnonzero(Nk < _EMPTY)
            alive = np.setdiff1d(np.arange(K), dead)
            N = self.Qt.shape[1]
            order = np.argsort(point_ll) if point_ll is not None else np.arange(N)
            fallback = covs[alive].mean(axis=0) if alive.size else np.diag(1.0 + reg_z)
            for j, k in enumerate(dead):
                means[k] = self.Qt[n_q:-1, order[j % N]]
                covs[k] = fallback
                Nk[k] = 1.0
        return Nk / Nk.sum(), means, covs


def fit_gmm(
    X: ArrayLike,
    n_components: int,
    *,
    seed: int | np.random.Generator = 0,
    reg: float = 1e-6,
    tol: float = 1e-4,
    max_iter: int = 200,
    init: InitMethod = "kmeans",
    n_init: int = 3,
    cancel: Callable[[], bool] | None = None,
) -> GaussianMixture:
    """Fit a full-covariance Gaussian mixture by EM (the model: Li et al. 2021, eq. 9–13).

    E-step: γ_nk = π_k N(x_n; μ_k, Σ_k) / Σ_j π_j N(x_n; μ_j, Σ_j), in the log domain (module
    docstring). M-step: N_k = Σ_n γ_nk, π_k = N_k/N, μ_k = Σ_n γ_nk x_n / N_k,
    Σ_k = Σ_n γ_nk (x_n − μ_k)(x_n − μ_k)ᵀ / N_k + reg·I.

    EM runs on standardised columns (x − mean)/std and the result is mapped back; adding
    reg/std_j² there is exactly adding ``reg`` to the covariances in the caller's units, so the
    iterates are those of plain EM (up to rounding). A constant column (std ≤ 1e-12 × |mean|)
    is left unscaled.

    Parameters
    ----------
    X : array_like, shape (N, D)
        Training data, finite.
    n_components : int
        K ≥ 1; there must be at least K distinct rows in ``X``.
    seed : int or numpy.random.Generator
        Seeds the initialisation (the only random step).
    reg : float
        A variance (units of X²) added to the diagonal of every covariance in every M-step, ≥ 0.
        Independently, no variance falls below 1e-10 × that column's variance.
    tol : float
        Stop when the mean log-likelihood per sample changes by less than ``tol`` (nats) between
        iterations (the scikit-learn / pbdlib rule).
    max_iter : int
        At most this many M-steps after initialisation (≥ 0; 0 returns the initial model).
    init : {"kmeans", "random"}
        ``"kmeans"``: ``n_init`` greedy k-means++ starts, each refined by Lloyd iterations to
        convergence (labels fixed, or centres moving less than 1e-4 of the data's variance:
        scikit-learn's rule), on the standardised data; the start of lowest inertia (within-cluster
        sum of squares) gives the hard assignment, then one M-step. ``"random"``: K distinct rows
        as centres, nearest-centre hard assignment, one M-step.
    n_init : int
        k-means++ starts for ``init="kmeans"`` (≥ 1), run side by side, so a few cost little
        more than one (scikit-learn's GaussianMixture uses one k-means start).
    cancel : callable, optional
        Asked before every EM iteration; when it returns True the fit stops with
        :class:`~studio.errors.RunCancelled` (a newer request superseded it).

    Returns
    -------
    GaussianMixture
        Components sorted by the mean of the first dimension (stable), with ``n_iter``,
        ``converged`` and ``log_likelihood_history`` (mean per sample; last entry is this model's).

    Raises
    ------
    DataError
        If X is not a finite (N, D) array or has fewer than K distinct rows.
    ConfigError
        If a parameter is out of range.

    Notes
    -----
    A component that loses all its responsibility is restarted at the worst-explained point (the
    log-likelihood may dip at that iteration; the history shows it). Exact duplicates are fine:
    a component sitting on one repeated point keeps variance ``reg`` (or the floor).
    """
    X = as_matrix(X)
    N = X.shape[0]
    if isinstance(n_components, bool) or not isinstance(n_components, int | np.integer):
        raise ConfigError(f"n_components must be an integer, got {n_components!r}")
    K = int(n_components)
    if K < 1:
        raise ConfigError(f"n_components must be >= 1, got {K}")
    if not (math.isfinite(reg) and reg >= 0):
        raise ConfigError(f"reg must be a finite variance >= 0, got {reg}")
    if not (math.isfinite(tol) and tol > 0):
        raise ConfigError(f"tol must be > 0, got {tol}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 0:
        raise ConfigError(f"max_iter must be an integer >= 0, got {max_iter!r}")
    if init not in ("kmeans", "random"):
        raise ConfigError(f"init must be 'kmeans' or 'random', got {init!r}")
    if isinstance(n_init, bool) or not isinstance(n_init, int | np.integer) or n_init < 1:
        raise ConfigError(f"n_init must be an integer >= 1, got {n_init!r}")
    if K > N:
        raise DataError(f"X has {N} rows, fewer than n_components={K}")

    centre = X.mean(axis=0)
    Xc = X - centre
    raw_sd = np.sqrt(np.einsum("nd,nd->d", Xc, Xc) / N)
    # a column is constant when its spread is at rounding level (the std of n equal floats
    # is not always exactly 0); it is left unscaled, so its variance floor is absolute
    sd = np.where(raw_sd > 1e-12 * np.abs(centre) + 1e-300, raw_sd, 1.0)
    Z = Xc / sd
    reg_z = np.maximum(reg / sd**2, _VAR_FLOOR)
    log_sd = float(np.sum(np.log(sd)))
    rng = np.random.default_rng(seed)

    feats = _Features(Z)
    labels = _initial_labels(Z, K, rng, init, n_init, float(np.mean((raw_sd / sd) ** 2)))
    resp = np.zeros((K, N))
    resp[labels, np.arange(N)] = 1.0
    priors, means, covs = feats.m_step(resp, reg_z, None)

    history: list[float] = []
    converged = False
    n_iter = 0
    while True:
        if cancel is not None and cancel():
            raise RunCancelled(f"learning cancelled after {n_iter} EM iterations (K = {K})")
        L, covs = _cholesky(covs)
        a = feats.log_weighted(priors, means, L)
        # max-subtracted log-sum-exp in place, exp(a − m) becoming the responsibilities
        m = a.max(axis=0)
        a -= m
        # floor the exponent: exp of a value below ≈ −708 gives a subnormal or 0 and takes
        # numpy's slow path (10–20× slower); e^−600 ≈ 1e-261 next to the point's largest term,
        # 1, changes no sum in float64, and stays normal in the M-step's products
        np.maximum(a, _EXP_FLOOR, out=a)
        np.exp(a, out=a)
        total = a.sum(axis=0)
        lse = np.log(total)
        lse += m
        history.append(float(lse.sum()) / N - log_sd)
        if len(history) >= 2 and abs(history[-1] - history[-2]) < tol:
            converged = True
            break
        if n_iter >= max_iter:
            break
        a /= total
        priors, means, covs = feats.m_step(a, reg_z, lse)
        n_iter += 1

    order = np.argsort(means[:, 0] * sd[0] + centre[0], kind="stable")
    return GaussianMixture(
        priors=priors[order],
        means=means[order] * sd + centre,
        covariances=covs[order] * np.outer(sd, sd),
        n_iter=n_iter,
        converged=converged,
        log_likelihood_history=history,
    )
