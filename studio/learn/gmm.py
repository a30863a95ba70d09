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

import functools
import math
import threading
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
_EPS = float(np.finfo(np.float64).eps)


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
        if abs(w.sum() - 1.0) > 4.0 * K * _EPS:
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

    @classmethod
    def _from_fit(
        cls,
        priors: FloatArray,
        means: FloatArray,
        covariances: FloatArray,
        n_iter: int,
        converged: bool,
        history: list[float],
    ) -> GaussianMixture:
        """The model :func:`fit_gmm` found: the constructor's arithmetic without its checks.

        The fit's arrays are finite, of matching shapes, with positive priors and exactly
        symmetric covariances, so the checks (a quarter of a small fit's fixed cost) are
        skipped; the derived arrays (normalised priors, scale, Cholesky factors) are computed
        exactly as ``__init__`` computes them, so that the model equals
        ``GaussianMixture(**model.as_arrays())`` bit for bit. Falls back on ``__init__`` (and its
        errors) if a factorisation fails.
        """
        K = priors.shape[0]
        w = priors
        if abs(w.sum() - 1.0) > 4.0 * K * _EPS:
            w = w / w.sum()
        S = covariances
        # the values __init__ computes (np.outer(a, b) is a[:, None] * b), without the wrappers
        scale = np.sqrt(np.maximum.reduce(S.diagonal(0, 1, 2), axis=0))
        try:
            L = np.linalg.cholesky(S / (scale[:, None] * scale))
        except np.linalg.LinAlgError:
            return cls(
                priors=priors,
                means=means,
                covariances=covariances,
                n_iter=n_iter,
                converged=converged,
                log_likelihood_history=history,
            )
        hist = np.array(history, dtype=np.float64)
        for a in (w, means, S, hist, scale, L):
            a.setflags(write=False)
        self = cls.__new__(cls)
        self._priors = w
        self._means = means
        self._covs = S
        self._scale = scale
        self._L = L
        self._n_iter = int(n_iter)
        self._converged = bool(converged)
        self._history = hist
        return self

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
def _kmeans_data(Z: FloatArray) -> FloatArray:
    """[zᵀ; 1; ‖z‖²] of the (standardised) data, shape (D + 2, N), rows contiguous.

    Every squared distance the k-means start needs is one product with it:
    ‖z_m − z_n‖² = [−2 z_m, ‖z_m‖², 1] · [z_n; 1; ‖z_n‖²] (k-means++ candidates, data points),
    ‖c − z_n‖² − ‖z_n‖² = [−2c, ‖c‖²] · [z_n; 1] (Lloyd's centres: its first D + 1 rows), and the
    transpose of those rows, [z, 1], turns a one-hot assignment into centroid sums and counts.
    :class:`_Features` builds its monomials in the same buffer, so the fit gets it for free.
    """
    N, D = Z.shape
    B = np.empty((D + 2, N))
    B[:D] = Z.T
    B[D] = 1.0
    np.einsum("dn,dn->n", B[:D], B[:D], out=B[D + 1])
    return B


def _kmeans_plus_plus(
    Z: FloatArray, K: int, n_starts: int, rng: np.random.Generator, B: FloatArray | None = None
) -> FloatArray:
    """Greedy k-means++ initial centres for ``n_starts`` independent starts, shape (S, K, D).

    Arthur & Vassilvitskii, "k-means++: the advantages of careful seeding" (2007), greedy form
    as in scikit-learn: each new centre is the best (lowest potential) of 2 + ln K candidates
    drawn with probability ∝ D²(x). The starts are drawn side by side (one array operation per
    centre for all of them), so S starts cost little more than one. ``B`` is
    :func:`_kmeans_data` of ``Z`` (built here when not given).

    Per centre: one cumulative sum over all starts' D² (flattened, so it increases across the
    starts and one ``searchsorted`` draws every start's candidates), then one product
    [−2 z, ‖z‖², 1]_cand · B for the candidates' squared distances to every point.

    Raises :class:`DataError` when the data has fewer than K distinct rows (the D² potential
    reaches zero before K centres are placed).
    """
    N, D = Z.shape
    S = n_starts
    T = 2 + int(math.log(K))
    if B is None:
        B = _kmeans_data(Z)
    At = np.empty((D + 2, N))  # column n: [−2 z_n; ‖z_n‖²; 1], built from contiguous rows
    np.multiply(B[:D], -2.0, out=At[:D])
    At[D] = B[D + 1]
    At[D + 1] = 1.0
    rows = np.arange(S)
    offset = rows[:, None] * N
    last = offset + (N - 1)  # each start's last flat index
    pick = rows * T  # + the best candidate: its row in the (S T, N) candidates' distances
    idx = np.empty((S, K), dtype=np.intp)  # the chosen rows of Z
    idx[:, 0] = rng.integers(N, size=S)
    # all the uniform draws at once: the same stream, in the same order, as one draw per centre
    u = rng.random((K - 1, S, T))
    d2 = At.take(idx[:, 0], axis=1).T @ B  # (S, N)
    np.maximum(d2, 0.0, out=d2)  # rounding: the squared distance of a point to itself
    lo = np.zeros((S, 1))
    for k in range(1, K):
        cum = d2.cumsum()  # (S N,): start s's weights are cum[sN : (s+1)N] − cum[sN − 1]
        hi = cum[N - 1 :: N, None]
        lo[1:] = hi[:-1]
        pot = hi - lo
        if min(pot.ravel().tolist()) <= 0.0:  # (S numbers)
            raise DataError(f"X has {k} distinct rows, fewer than n_components={K}")
        cand = cum.searchsorted(u[k - 1] * pot + lo, side="right")
        np.minimum(cand, last, out=cand)  # a draw that rounds up to the end of its start
        cand -= offset  # (S, T) rows of Z
        cand = cand.ravel()
        d2_cand = At.take(cand, axis=1).T @ B  # (S T, N)
        d2_3 = d2_cand.reshape(S, T, N)
        np.minimum(d2_3, d2[:, None, :], out=d2_3)
        best = np.add.reduce(d2_3, 2).argmin(1) + pick
        idx[:, k] = cand.take(best)
        d2 = d2_cand.take(best, axis=0)
        np.maximum(d2, 0.0, out=d2)
    return Z[idx]


def _lloyd(
    Z: FloatArray, centres: FloatArray, thresh: float, B: FloatArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """Lloyd's k-means from ``centres`` (S, K, D), all S starts side by side, to convergence.

    A start stops when its centres moved by at most ``thresh`` in total squared distance
    (scikit-learn's rule, with 1e-4 × the mean column variance; an assignment that no longer
    changes moves them by exactly 0), or after 100 iterations; a stopped start leaves the batch,
    so one slow start does not make the others pay for its iterations. The labels are those of
    the final centres. An empty cluster takes the point its start serves worst, as in
    scikit-learn. ``B`` is :func:`_kmeans_data` of ``Z`` (built here when not given). Returns
    ``(onehot (S, K, N), inertia (S,))``: each start's final assignment as indicator rows
    (labels: ``onehot.argmax(axis=1)``) and Σ_n ‖z_n − c_label(n)‖². A start that stops at a
    fixed point (no centre moved) already has its final assignment; only one that stopped on
    the tolerance needs the extra nearest-centre pass to its final centres.

    Each iteration is a handful of whole-array operations on the starts still running (about
    10, at 1–4 µs each for N ≈ 1000: numpy's per-call cost is most of it): the squared
    distances (less the common ‖z‖²) come from one matrix product of [c, ‖c‖²] with [−2z; 1];
    the assignment is the indicator d2 == min_k d2 (a fast reduction, where argmin over a short
    axis is slow in numpy), written straight into a float array: the one-hot matrix whose
    product with [z, 1] gives the centroid sums and the counts. A tie (a point equidistant to
    two centres) would count twice, which the counts' total shows; it is then resolved by
    argmin. An empty cluster needs no check of its own: its centre comes out as 0/0 = NaN, and
    so does its start's shift (numpy's warnings are off for it), which then takes the repair.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        return _lloyd_batch(Z, centres, thresh, B)


def _lloyd_batch(
    Z: FloatArray, centres: FloatArray, thresh: float, B: FloatArray | None
) -> tuple[FloatArray, FloatArray]:
    """:func:`_lloyd`, under its error state."""
    S, K, D = centres.shape
    N = Z.shape[0]
    if B is None:
        B = _kmeans_data(Z)
    Z1 = B[: D + 1].T  # [z, 1] (N, D + 1): a transposed view, which BLAS takes as it is
    Zm = np.empty((D + 1, N))  # [−2 zᵀ; 1]: [c, ‖c‖²] · [−2z; 1] = ‖c‖² − 2 c·z
    np.multiply(B[:D], -2.0, out=Zm[:D])
    Zm[D] = 1.0
    aug_buf, G_buf = np.empty((S * K, D + 1)), np.empty((S * K, D + 1))
    aug = aug_buf  # the running starts' [c, ‖c‖²], start-major: the first R K rows of aug_buf
    aug[:, :D] = centres.reshape(S * K, D)
    np.einsum("md,md->m", aug[:, :D], aug[:, :D], out=aug[:, D])
    onehot_out = np.empty((S, K, N))
    inertia = np.empty(S)
    final = np.empty((S, K, D + 1))  # the final centres of the starts that need one more pass
    again = []  # those starts: stopped on the tolerance (or the cap), not at a fixed point
    # work buffers, with their views for R running starts (R changes at most S − 1 times)
    d2_buf, oh_buf = np.empty((S * K, N)), np.empty((S * K, N))
    near_buf = np.empty((S, 1, N))
    run = np.arange(S)  # the starts still iterating
    R = 0
    # the loop's functions as locals, called with positional arguments (cheaper for numpy)
    matmul, divide, equal, min_reduce, add_reduce = (
        np.matmul,
        np.divide,
        np.equal,
        np.minimum.reduce,
        np.add.reduce,
    )
    for _ in range(_LLOYD_MAX_ITER):
        if run.size != R:
            R = run.size
            d2, onehot = d2_buf[: R * K], oh_buf[: R * K]
            d2_3, onehot_3, nearest = d2.reshape(R, K, N), onehot.reshape(R, K, N), near_buf[:R]
            n_points = R * N
            # the new centres' views in both buffers: they swap roles every iteration
            G = G_buf[: R * K]
            c, cnt, c2 = G[:, :D], G[:, D:], G[:, D]
            other = aug_buf[: R * K]
            c_o, cnt_o, c2_o = other[:, :D], other[:, D:], other[:, D]
        matmul(aug, Zm, d2)  # ‖c‖² − 2 c·z
        min_reduce(d2_3, 1, None, nearest, True)
        equal(d2_3, nearest, onehot_3)
        matmul(onehot, Z1, G)  # centroid sums, then counts
        fixed = True  # the assignment is onehot (no tie to break, no cluster to refill)
        for attempt in range(2):
            if attempt or add_reduce(cnt, None) != n_points:  # a tie, or (below) empty
                G[...] = _repair(d2_3, Z1, B[D + 1], aug)
                fixed = False
            divide(c, cnt, c)  # the new centres (an empty cluster's: 0/0 = NaN)
            step = c - c_o  # c_o: the current centres, aug[:, :D]
            if R == 1:  # the usual end: one slow start left; a dot product is cheaper than einsum
                shift = [float(np.vdot(step, step))]
            else:
                # per start Σ_kd step², as R dot products (a batched product beats einsum here)
                shift = matmul(step.reshape(R, 1, K * D), step.reshape(R, K * D, 1))
                shift = shift.ravel().tolist()
            total_shift = sum(shift)
            if total_shift == total_shift or not fixed:  # no NaN: no empty cluster
                break
        np.einsum("md,md->m", c, c, out=c2)
        if min(shift) > thresh:
            # the new centres become the current ones; the views move to the other buffer
            aug, aug_buf, G_buf = G, G_buf, aug_buf
            G, c, cnt, c2, other, c_o, cnt_o, c2_o = other, c_o, cnt_o, c2_o, G, c, cnt, c2
            continue
        done = [sh <= thresh for sh in shift]
        G3 = G.reshape(R, K, D + 1)
        for r in np.flatnonzero(done):
            s = int(run[r])
            if shift[r] == 0.0 and fixed:
                # a fixed point: these centres are the last ones, this assignment is final
                onehot_out[s] = onehot_3[r]
                inertia[s] = np.sum(nearest[r])
            else:
                final[s] = G3[r]
                again.append(s)
        if all(done):
            break
        keep = np.logical_not(done)
        run = run[keep]
        aug = aug_buf[: run.size * K]
        aug[...] = G3[keep].reshape(-1, D + 1)
        R = 0
    else:
        final[run] = aug.reshape(-1, K, D + 1)
        again += run.tolist()
    if again:  # the assignment to the final centres (scikit-learn's last E-step)
        d2 = (final[again].reshape(-1, D + 1) @ Zm).reshape(-1, K, N)
        nearest = np.minimum.reduce(d2, axis=1, keepdims=True)
        oh = np.equal(d2, nearest).astype(np.float64)
        if np.add.reduce(oh, axis=None) != d2.shape[0] * N:  # a tie: argmin decides
            oh = _one_hot(np.argmin(d2, axis=1), K)
        onehot_out[again] = oh
        inertia[again] = np.add.reduce(nearest, axis=2)[:, 0]
    inertia += np.add.reduce(B[D + 1])
    return onehot_out, inertia


def _one_hot(labels: NDArray[np.intp], K: int) -> FloatArray:
    """Indicator rows of ``labels`` (S, N): shape (S, K, N)."""
    onehot = np.zeros((labels.shape[0], K, labels.shape[1]))
    np.put_along_axis(onehot, labels[:, None, :], 1.0, axis=1)
    return onehot


def _repair(d2: FloatArray, Z1: FloatArray, z2: FloatArray, aug: FloatArray) -> FloatArray:
    """Centroid sums and counts (S K, D + 1) after a tie or an empty cluster (rare).

    ``d2`` (S, K, N) are the squared distances less ‖z‖², ``aug`` the centres as [c, ‖c‖²].
    Ties are broken by argmin; each empty cluster of each start takes the point its current
    centre serves worst (scikit-learn's rule); a cluster still empty (fewer distinct points than
    K) keeps its centre (sums c, count 1).
    """
    S, K, N = d2.shape
    onehot = _one_hot(np.argmin(d2, axis=1), K)
    counts = onehot.sum(axis=2)
    if counts.min() == 0.0:
        onehot = _fill_empty(d2 + z2, onehot, counts)
    G = onehot.reshape(S * K, N) @ Z1
    empty = G[:, -1] == 0.0
    if empty.any():
        G[empty, :-1] = aug[empty, :-1]
        G[empty, -1] = 1.0
    return G


def _fill_empty(dist2: FloatArray, onehot: FloatArray, counts: FloatArray) -> FloatArray:
    """Give each empty cluster of each start the point its current centre serves worst.

    ``dist2`` (S, K, N) are the squared distances from every centre to every point; ``onehot``
    (S, K, N) is changed in place and returned.
    """
    for s in np.flatnonzero(np.any(counts == 0, axis=1)):
        served = np.sum(dist2[s] * onehot[s], axis=0)  # each point's distance to its centre
        for k in np.flatnonzero(counts[s] == 0):
            far = int(np.argmax(served))
            onehot[s, :, far] = 0.0
            onehot[s, k, far] = 1.0
            served[far] = -np.inf
    return onehot


def _initial_assignment(
    Z: FloatArray,
    K: int,
    rng: np.random.Generator,
    init: InitMethod,
    n_init: int,
    var_z: float,
    B: FloatArray | None = None,
) -> FloatArray:
    """Hard initial assignment as one-hot rows (K, N); ``var_z`` is the mean column variance of Z.

    ``B`` is :func:`_kmeans_data` of ``Z`` (built here when not given).
    """
    if init == "kmeans":
        if B is None:
            B = _kmeans_data(Z)
        centres = _kmeans_plus_plus(Z, K, n_init, rng, B)
        onehot, inertia = _lloyd(Z, centres, _LLOYD_TOL * var_z, B)
        return onehot[int(np.argmin(inertia))]
    # "random": K distinct data points as centres, one nearest-centre assignment
    uniq = np.unique(Z, axis=0)
    if uniq.shape[0] < K:
        raise DataError(f"X has {uniq.shape[0]} distinct rows, fewer than n_components={K}")
    centres = uniq[rng.choice(uniq.shape[0], size=K, replace=False)]
    d2 = np.einsum("kd,kd->k", centres, centres)[:, None] - 2.0 * centres @ Z.T
    return _one_hot(np.argmin(d2, axis=0)[None, :], K)[0]


_SEEDED = threading.local()  # per thread: a PCG64, its Generator, the states of the seeds seen


def _generator(seed: int | np.random.Generator) -> np.random.Generator:
    """``np.random.default_rng(seed)``: the same stream, without re-seeding for a known seed.

    Seeding a PCG64 hashes the seed (SeedSequence), ~7 µs, more than a small fit's Lloyd
    iteration; restoring a state is ~1 µs. The generator is its thread's one, on its thread's
    bit generator (a Generator keeps no state of its own: the bit generator's state, restored
    here in full, is the stream), so it is only for use inside one call (the next call in the
    same thread resets it).
    """
    if type(seed) is not int or seed < 0:
        return np.random.default_rng(seed)
    cache = getattr(_SEEDED, "cache", None)
    if cache is None:
        bit_gen = np.random.PCG64(0)
        cache = _SEEDED.cache = (bit_gen, np.random.Generator(bit_gen), {})
    bit_gen, gen, states = cache
    state = states.get(seed)
    if state is None:
        if len(states) >= 64:
            states.clear()
        state = states[seed] = np.random.PCG64(seed).state
    bit_gen.state = state
    return gen


# ---------------------------------------------------------------------- EM
@functools.lru_cache(maxsize=32)
def _monomial_tables(D: int) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
    """Index tables of the D(D + 1)/2 monomials z_i z_j (i ≤ j), built once per D (read-only).

    ``upper``: flat (row-major) positions of the upper triangle in a D × D matrix; ``sym``: for
    each of the D² entries (i, j) the position of z_min(i,j) z_max(i,j) among the monomials;
    ``quad``: −½ × (1 on the diagonal, 2 off it), since
    zᵀPz = Σ_i P_ii z_i² + 2 Σ_{i<j} P_ij z_i z_j.
    """
    iu, ju = np.triu_indices(D)
    n_q = iu.size
    sym = np.empty((D, D), dtype=np.intp)
    sym[iu, ju] = np.arange(n_q)
    sym[ju, iu] = np.arange(n_q)
    out = (iu * D + ju, sym.ravel(), np.where(iu == ju, -0.5, -1.0))
    for t in out:
        t.setflags(write=False)
    return out


@functools.lru_cache(maxsize=32)
def _augmented_tables(
    D: int,
) -> tuple[NDArray[np.intp], FloatArray, FloatArray, NDArray[np.intp]]:
    """Tables of :meth:`_Features.prepare` for D dimensions, built once per D (read-only).

    ``pos``: for each feature [z_i z_j (i ≤ j), z_i, 1] its position in the flattened
    (D + 1) × (D + 1) matrix M⁻¹ (u = [1; z], so z_i z_j ↔ (i + 1, j + 1), z_j ↔ (0, j + 1),
    1 ↔ (0, 0)); ``coef``: −½ for the squares and the constant, −1 for the cross terms (the
    upper triangle stands for both); ``signs``: [1, −1 (D times), 1]; ``aug``: the inverse
    gather, for each entry of the flattened M = E[u uᵀ] its feature's position.
    """
    iu, ju = np.triu_indices(D)
    n_q = iu.size
    E = D + 1
    pos = np.concatenate([(iu + 1) * E + ju + 1, np.arange(1, E), [0]])
    coef = np.where(np.concatenate([iu == ju, np.zeros(D, dtype=bool), [True]]), -0.5, -1.0)
    signs = np.concatenate([[1.0], -np.ones(D), [1.0]])
    assert pos.shape == (n_q + E,)
    aug = np.empty(E * E, dtype=np.intp)
    aug[pos] = np.arange(n_q + E)  # the upper triangle and the first row
    aug[(ju + 1) * E + iu + 1] = np.arange(n_q)  # the lower triangle
    aug[np.arange(1, E) * E] = np.arange(n_q, n_q + D)  # the first column
    out = (pos, coef, signs, aug)
    for t in out:
        t.setflags(write=False)
    return out


class _Features:
    """Per-sample monomials [z_i z_j (i ≤ j), z_i, 1] of the (standardised) data, shape (N, F).

    Both EM steps reduce to one matrix product with them: the M-step's weighted moments are
    γᵀ[zzᵀ, z, 1], and the E-step's Mahalanobis terms are quadratic forms
    zᵀPz − 2zᵀPμ + μᵀPμ (P = Σ⁻¹), i.e. linear in these features. In standardised coordinates
    the cancellation in the expanded forms costs at most ~1e-12 relative to the variances.

    Stored as ``Qt`` (F, N), rows contiguous, built one row block per i (D products); ``Q`` is
    its transpose (a view: BLAS takes it as a transposed operand, no copy). One more row,
    ‖z‖², follows in the same buffer, so that its last D + 2 rows are the k-means start's
    [zᵀ; 1; ‖z‖²] (:func:`_kmeans_data`), ``kmeans``, at no cost.
    """

    def __init__(self, Z: FloatArray | None, *, buf: FloatArray | None = None) -> None:
        """From the (N, D) data ``Z``, or from ``buf``, a :meth:`buffer` whose z rows hold it."""
        if buf is None:
            assert Z is not None
            buf = self.buffer(*Z.shape)
            buf[-Z.shape[1] - 2 : -2] = Z.T  # first: the products then read contiguous rows
        D = (math.isqrt(8 * buf.shape[0] - 7) - 3) // 2  # buf has (D² + 3D + 4) / 2 rows
        self.D = D
        self.upper, self.sym, self.quad = _monomial_tables(D)
        n_q = self.upper.size
        self.n_q = n_q
        z = buf[n_q : n_q + D]
        row = 0
        for i in range(D):
            np.multiply(z[i:], z[i], out=buf[row : row + D - i])
            row += D - i
        buf[-2] = 1.0
        np.einsum("dn,dn->n", z, z, out=buf[-1])  # as _kmeans_data computes it
        self.Qt = buf[:-1]
        self.Q = self.Qt.T
        self.kmeans = buf[n_q:]
        self.const = -0.5 * D * _LOG_2PI

    @staticmethod
    def buffer(N: int, D: int) -> FloatArray:
        """An empty feature buffer for N samples of D columns: rows [−D − 2 : −2] take zᵀ."""
        return np.empty((D * (D + 1) // 2 + D + 2, N))

    def prepare(self, K: int, reg_z: FloatArray) -> None:
        """Tables and work buffers for EM with K components, ``reg_z`` added to each variance.

        The E-step's coefficients come from the augmented second moments (Bishop, "Pattern
        Recognition and Machine Learning", 2006, the partitioned inverse of section 2.3.1)

            M_k = E_k[u uᵀ] = [[1, μ_kᵀ], [μ_k, Σ_k + μ_k μ_kᵀ]],   u = [1; z],

        whose Cholesky factor is L_M = [[1, 0], [μ, L]] (L the factor of Σ, the Schur complement
        of the 1) and whose inverse M⁻¹ = L_M⁻ᵀ L_M⁻¹ = [[1 + μᵀPμ, −μᵀP], [−Pμ, P]] (P = Σ⁻¹)
        holds every coefficient of the quadratic form, since

            uᵀ M⁻¹ u = (z − μ)ᵀ P (z − μ) + 1,

        and log|M| = log|Σ|. So one iteration is about twenty-five whole-array calls whatever K
        and D are, with no per-component work: the moments' product and one gather straight into
        the (K, D + 1, D + 1) stack of M (reg added), one Cholesky factorisation of M (which is
        L_M: its first column is [1; μ] exactly, its Schur complement Σ = E[zzᵀ] + reg − μμᵀ is
        formed inside LAPACK), one inverse and one product of L_M, one gather of the
        coefficients, one product with the features for all log-densities, and the log-sum-exp.
        Σ itself is formed only for the model (:meth:`covariances`). Factorising M rather than a
        Σ formed in numpy saves four whole-array calls an iteration (the outer product, its
        subtraction, the two copies into L_M: ~2.5 µs at K = 3, D = 2) and changes only the
        rounding of the Schur complement: on the 72 data sets of
        ``studio.bench.learn.em_family_cases`` every fit takes the same iterations as with the
        explicit Σ and ends within 1e-12 nats/sample; at reg = 0 on nearly singular components
        both forms deviate from exact monotonicity at the same rounding level (docs/learning.md,
        round 4). Should the factorisation of M fail, Σ is formed and factorised with
        :func:`_cholesky`'s jitter.
        """
        D = self.D
        E = D + 1
        N = self.Qt.shape[1]
        F = self.n_q + E
        self.pos, self.coef, self.signs, self.aug_pos = _augmented_tables(D)
        self.reg_z = reg_z
        self.N = N
        self.mom = np.empty((K, F))
        self.momn = np.empty((K, F))
        self.W = np.empty((K, F))
        self.Minv_flat = np.empty((K, E * E))
        self.Minv = self.Minv_flat.reshape(K, E, E)
        self.KE = (K, E)
        self.M_flat = np.empty((K, E * E))  # the augmented moments M, rows flattened
        self.M = self.M_flat.reshape(K, E, E)
        self.reg_aug = np.zeros(E * E)  # diag(0, reg_z), flattened
        self.reg_aug[E + 1 :: E + 1] = reg_z
        self.jittered: FloatArray | None = None  # Σ as jittered by the last E-step, if it was
        # fixed views into the buffers (an iteration then slices nothing)
        self.Nk, self.Nk_col = self.mom[:, -1], self.mom[:, -1:]
        self.means = self.momn[:, self.n_q : -1]
        self.W_last = self.W[:, -1]
        # [log N_k, log L_ii (i = 1..D), ½ − ½D log 2π − log N] · [1, −1, …, −1, 1] is the
        # constant of log π_k N(z; μ_k, Σ_k) beyond −½((z − μ)ᵀP(z − μ)); ½ undoes uᵀM⁻¹u's 1
        self.logd = np.empty((K, E + 1))
        self.logd[:, E] = 0.5 + self.const - math.log(N)
        self.logd_head, self.logd_0 = self.logd[:, :E], self.logd[:, 0]
        self.a = np.empty((K, N))
        # the points' largest log-density m_n and log Σ_k exp(a_kn − m_n), as the rows of one
        # array: the log-likelihood, their total sum, is then one reduction
        self.m_lt = np.empty((2, N))
        self.m, self.log_total = self.m_lt
        self.total = np.empty(N)

    def moments(
        self, resp: FloatArray, point_ll: Callable[[], FloatArray] | None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """M-step into :meth:`prepare`'s buffers: ``(N_k (K,), μ (K, D), M (K, D + 1, D + 1))``.

        M_k = [[1, μ_kᵀ], [μ_k, E_k[zzᵀ] + diag(reg_z)]] holds the covariance
        Σ_k = E_k[zzᵀ] − μ_kμ_kᵀ + diag(reg_z) as its Schur complement (:meth:`prepare`,
        :meth:`covariances`). An empty component (total responsibility below ``_EMPTY`` points)
        takes :meth:`m_step`'s restart (``point_ll`` gives the points' log-likelihoods); N_k are
        then rescaled to sum to N, so that N_k / N are the priors. The arrays are overwritten by
        the next call.
        """
        mom = np.matmul(resp, self.Q, self.mom)  # (K, F): Σ γ z_i z_j, Σ γ z_i, Σ γ
        Nk = self.Nk
        if min(Nk.tolist()) < _EMPTY:  # (K numbers: a Python min is cheaper than a reduction)
            assert point_ll is not None  # the first M-step is a hard assignment of all K
            priors, means, covs = self.m_step(resp, self.reg_z, point_ll())
            M = self.M
            M[:, 0, 0] = 1.0
            M[:, 0, 1:] = M[:, 1:, 0] = means
            np.add(covs, means[:, :, None] * means[:, None, :], out=M[:, 1:, 1:])
            return priors * self.N, means, M
        # (positional arguments throughout the loop: numpy parses keywords at some cost)
        momn = np.divide(mom, self.Nk_col, self.momn)
        M_flat = np.take(momn, self.aug_pos, 1, self.M_flat, "clip")  # M[0, 0] = N_k/N_k = 1
        np.add(M_flat, self.reg_aug, M_flat)
        return Nk, self.means, self.M

    def covariances(self, means: FloatArray, M: FloatArray) -> FloatArray:
        """Σ_k = M_k[1:, 1:] − μ_kμ_kᵀ (reg included), or the jittered Σ the last E-step used."""
        if self.jittered is not None:
            return self.jittered
        return M[:, 1:, 1:] - means[:, :, None] * means[:, None, :]

    def e_step(self, Nk: FloatArray, M: FloatArray) -> FloatArray:
        """log π_k + log N(z_n; μ_k, Σ_k), shape (K, N), from :meth:`moments`' M (K, E, E).

        ``Nk`` are the components' weights in points (π_k = N_k / N). The result is a buffer
        overwritten by the next call. If M does not factorise, Σ is formed and factorised with
        :func:`_cholesky`'s growing jitter; the Σ so used is kept in ``jittered`` (else None).
        """
        K, E = self.KE
        self.jittered = None
        try:
            L_aug = np.linalg.cholesky(M)  # [[1, 0], [μ, L]]
        except np.linalg.LinAlgError:
            means = M[:, 1:, 0]
            self.jittered = self.covariances(means, M)
            L, self.jittered = _cholesky(self.jittered)
            L_aug = np.zeros_like(M)
            L_aug[:, 0, 0] = 1.0
            L_aug[:, 1:, 0] = means
            L_aug[:, 1:, 1:] = L
        Linv = np.linalg.inv(L_aug)  # lower triangular
        np.matmul(Linv.transpose(0, 2, 1), Linv, self.Minv)
        W = np.take(self.Minv_flat, self.pos, 1, self.W, "clip")
        np.multiply(W, self.coef, W)
        np.log(L_aug.reshape(K, E * E)[:, :: E + 1], self.logd_head)  # [1, diag L]
        np.log(Nk, self.logd_0)
        np.add(self.W_last, np.matmul(self.logd, self.signs), self.W_last)
        return np.matmul(W, self.Qt, self.a)

    def m_step(
        self, resp: FloatArray, reg_z: FloatArray, point_ll: FloatArray | None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """M-step (standard EM, module docstring), ``reg_z`` added to every covariance diagonal.

        A component with total responsibility below ``_EMPTY`` points is restarted at the data
        point the current mixture explains worst (lowest log-likelihood), with the average
        covariance of the others and the weight of one point.
        """
        D = self.D
        n_q = self.n_q
        mom = resp @ self.Q  # (K, F): Σ γ z_i z_j, Σ γ z_i, Σ γ
        K = mom.shape[0]
        Nk = mom[:, -1].copy()
        empty = Nk.min() < _EMPTY
        mom /= (np.maximum(Nk, _EMPTY) if empty else Nk)[:, None]
        means = mom[:, n_q:-1]
        covs = mom[:, self.sym].reshape(K, D, D)  # E[z zᵀ] per component
        covs -= means[:, :, None] * means[:, None, :]
        covs.reshape(K, D * D)[:, :: D + 1] += reg_z
        if empty:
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
    checked = not (type(X) is np.ndarray and X.dtype == np.float64 and X.ndim == 2 and X.size)
    if checked:  # anything but a plain float64 matrix: converted and checked in full now
        X = as_matrix(X)
    N, D = X.shape
    # columns as contiguous rows (D, N), standardised in place in the features' buffer: the
    # reductions over the samples are then pairwise sums along memory (an axis-0 reduction of
    # a narrow (N, D) array runs D elements at a time)
    buf = _Features.buffer(N, D)
    Zt = buf[-D - 2 : -2]
    Zt[...] = X.T
    with np.errstate(invalid="ignore"):  # (+inf and −inf in one column: NaN, refused below)
        centre = np.add.reduce(Zt, axis=1) / N  # X.mean(axis=0), without its Python layers
    centre_l = centre.tolist()
    if not checked and not all(map(math.isfinite, centre_l)):  # a NaN or an inf shows here
        as_matrix(X)  # raises, naming it (else the sums overflowed and the fit goes on as ever)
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

    Zt -= centre[:, None]
    ss = np.einsum("dn,dn->d", Zt, Zt)
    # the per-column scalars in Python (D numbers: numpy's per-call cost would be most of it)
    raw_sd = [math.sqrt(v / N) for v in ss.tolist()]
    # a column is constant when its spread is at rounding level (the std of n equal floats
    # is not always exactly 0); it is left unscaled, so its variance floor is absolute
    sd_l = [
        r if r > 1e-12 * abs(c) + 1e-300 else 1.0 for r, c in zip(raw_sd, centre_l, strict=True)
    ]
    sd = np.array(sd_l)
    Zt /= sd[:, None]
    Z = Zt.T  # (N, D), a view
    reg_z = np.array([max(reg / (v * v), _VAR_FLOOR) for v in sd_l])
    log_sd = math.fsum(math.log(v) for v in sd_l)
    rng = _generator(seed)

    feats = _Features(None, buf=buf)
    # the mean column variance of Z: 1, but for the constant columns
    var_z = math.fsum((r / v) ** 2 for r, v in zip(raw_sd, sd_l, strict=True)) / D
    resp = _initial_assignment(Z, K, rng, init, n_init, var_z, feats.kmeans)
    feats.prepare(K, reg_z)
    a, m, total, log_total, m_lt = feats.a, feats.m, feats.total, feats.log_total, feats.m_lt

    def point_ll() -> FloatArray:  # log p(z_n) at the last E-step (for an empty component)
        return log_total + m

    Nk, means, M = feats.moments(resp, None)  # the hard assignment's moments

    history: list[float] = []
    converged = False
    n_iter = 0
    ll = math.nan
    e_step, moments = feats.e_step, feats.moments
    max_reduce, add_reduce = np.maximum.reduce, np.add.reduce
    while True:
        if cancel is not None and cancel():
            raise RunCancelled(f"learning cancelled after {n_iter} EM iterations (K = {K})")
        e_step(Nk, M)
        # max-subtracted log-sum-exp in place, exp(a − m) becoming the responsibilities
        max_reduce(a, 0, None, m)
        np.subtract(a, m, a)
        # floor the exponent: exp of a value below ≈ −708 gives a subnormal or 0 and takes
        # numpy's slow path (10–20× slower); e^−600 ≈ 1e-261 next to the point's largest term,
        # 1, changes no sum in float64, and stays normal in the M-step's products
        np.maximum(a, _EXP_FLOOR, out=a)
        np.exp(a, a)
        add_reduce(a, 0, None, total)
        np.log(total, log_total)
        ll_prev, ll = ll, float(add_reduce(m_lt, None)) / N - log_sd  # Σ_n (m_n + lse_n)
        history.append(ll)
        if abs(ll - ll_prev) < tol:  # (never true for the first: ll_prev is NaN)
            converged = True
            break
        if n_iter >= max_iter:
            break
        np.divide(a, total, a)
        Nk, means, M = moments(a, point_ll)
        n_iter += 1
    covs = feats.covariances(means, M)

    priors = Nk / N
    order = np.argsort(means[:, 0], kind="stable")  # sd[0] > 0: the order in the caller's units
    return GaussianMixture._from_fit(
        priors[order],
        means[order] * sd + centre,
        covs[order] * (sd[:, None] * sd),
        n_iter,
        converged,
        history,
    )
