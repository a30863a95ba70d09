"""Gaussian mixture regression (Li et al. 2021, eq. 14–22; the arm paper, eq. 3–4).

Li et al. 2021 is the mobile-robot paper: J. Li, J. Wang, S. Wang and C. Yang, "Human–robot
skill transmission for mobile robot via learning by demonstration", Neural Computing and
Applications (2021), doi:10.1007/s00521-021-06449-x (equation numbers are its own). The arm paper
is Ogenyi, Ju and Liu, "An Intuitive Robot Learning from Human Demonstration" (a Kinect-taught
7-joint Sawyer arm: PCA, then GMM/GMR over time; venue not given in the project's notes).

Split every component over input dims i and output dims o. For a query x:

    μ̂_k(x) = μ_o,k + Σ_oi,k Σ_ii,k⁻¹ (x − μ_i,k)                      (conditional mean, eq. 17)
    Σ̂_k    = Σ_oo,k − Σ_oi,k Σ_ii,k⁻¹ Σ_io,k                          (Schur complement)
    h_k(x) = π_k N(x; μ_i,k, Σ_ii,k) / Σ_j π_j N(x; μ_i,j, Σ_ii,j)     (weights, eq. 20)
    μ̂(x)   = Σ_k h_k μ̂_k(x)

and the output covariance is, by default ("exact"), the moment-matched covariance of the
conditional mixture,

    Σ̂(x) = Σ_k h_k (Σ̂_k + μ̂_k μ̂_kᵀ) − μ̂ μ̂ᵀ = Σ_k h_k (Σ̂_k + (μ̂_k − μ̂)(μ̂_k − μ̂)ᵀ),

evaluated in the second (cancellation-free) form; ``covariance="paper"`` gives the papers'
Σ_k h_k² Σ̂_k, which ignores the spread between components.

Numerical trick: the weights are a softmax of log π_k + log N(x; ·), max-subtracted, so a query
arbitrarily far from the data still gets finite weights (the component whose input marginal
explains it best, in Mahalanobis terms, takes it) instead of 0/0.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from studio.errors import ConfigError, DataError
from studio.learn.gmm import _LOG_2PI, FloatArray, GaussianMixture, _dims

CovarianceMode = Literal["exact", "paper"]


def gmr(
    model: GaussianMixture,
    x: ArrayLike,
    *,
    in_dims: Sequence[int],
    out_dims: Sequence[int],
    covariance: CovarianceMode = "exact",
) -> tuple[FloatArray, FloatArray]:
    """Conditional mean and covariance of ``out_dims`` given ``in_dims`` = x (Li et al. 2021,
    eq. 14–22).

    Vectorised over queries and components; the per-component regression matrices Σ_oi Σ_ii⁻¹ and
    Schur complements are computed once per call (Cholesky of Σ_ii), then broadcast.

    Parameters
    ----------
    model : GaussianMixture
        Any mixture, fitted here or built from parameters.
    x : array_like, shape (N, len(in_dims))
        Query points; shape (N,) is accepted when there is one input dim.
    in_dims, out_dims : sequence of int
        Disjoint, non-empty index lists into the model's dimensions, any order.
    covariance : {"exact", "paper"}
        Output covariance: moment-matched (default) or the papers' Σ h_k² Σ̂_k.

    Returns
    -------
    mean : ndarray, shape (N, len(out_dims))
    cov : ndarray, shape (N, len(out_dims), len(out_dims))

    Raises
    ------
    ConfigError
        Bad dims or covariance mode.
    DataError
        ``x`` of the wrong shape or not finite.
    """
    if not isinstance(model, GaussianMixture):
        raise ConfigError(f"model must be a GaussianMixture, got {type(model).__name__}")
    D = model.n_dims
    ii = _dims(in_dims, D, "in_dims")
    oo = _dims(out_dims, D, "out_dims")
    if set(ii) & set(oo):
        raise ConfigError(f"in_dims {ii} and out_dims {oo} overlap")
    if covariance not in ("exact", "paper"):
        raise ConfigError(f"covariance must be 'exact' or 'paper', got {covariance!r}")
    xq = np.asarray(x, dtype=np.float64)
    if xq.ndim == 0:
        xq = xq.reshape(1, 1)
    if xq.ndim == 1 and len(ii) == 1:
        xq = xq[:, None]
    if xq.ndim != 2 or xq.shape[1] != len(ii):
        raise DataError(f"x must have shape (N, {len(ii)}), got {np.shape(x)}")
    if not np.all(np.isfinite(xq)):
        raise DataError("x contains NaN or infinite values")

    # Work in the model's scaled coordinates (columns divided by their largest std).
    scale = model._scale
    s_i, s_o = scale[ii], scale[oo]
    mu = model.means / scale
    S = model.covariances / np.outer(scale, scale)
    S_ii = S[:, ii][:, :, ii]
    S_oi = S[:, oo][:, :, ii]
    S_oo = S[:, oo][:, :, oo]
    mu_i, mu_o = mu[:, ii], mu[:, oo]
    n_in = len(ii)

    L = np.linalg.cholesky(S_ii)  # (K, I, I); PD since the full covariance is
    Linv = np.linalg.inv(L)
    S_ii_inv = np.swapaxes(Linv, 1, 2) @ Linv
    A = S_oi @ S_ii_inv  # (K, O, I)
    schur = S_oo - A @ np.swapaxes(S_oi, 1, 2)
    schur = 0.5 * (schur + np.swapaxes(schur, 1, 2))
    log_det = 2.0 * np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), axis=1)

    xs = xq / s_i
    d = xs[None, :, :] - mu_i[:, None, :]  # (K, N, I)
    y = d @ np.swapaxes(Linv, 1, 2)
    with np.errstate(divide="ignore"):
        logw = np.log(model.priors)[:, None] - 0.5 * (
            np.einsum("kni,kni->kn", y, y) + (log_det + n_in * _LOG_2PI)[:, None]
        )
    logw -= logw.max(axis=0, keepdims=True)
    h = np.exp(logw)
    h /= h.sum(axis=0, keepdims=True)  # (K, N)

    mu_hat = mu_o[:, None, :] + d @ np.swapaxes(A, 1, 2)  # (K, N, O)
    mean = np.einsum("kn,kno->no", h, mu_hat)
    K, n_out = A.shape[0], A.shape[1]
    if covariance == "exact":
        cov = (h.T @ schur.reshape(K, n_out * n_out)).reshape(-1, n_out, n_out)
        dev = np.swapaxes(mu_hat - mean[None], 0, 1)  # (N, K, O)
        hd = dev * h.T[:, :, None]
        cov += np.swapaxes(hd, 1, 2) @ dev
    else:
        cov = ((h.T**2) @ schur.reshape(K, n_out * n_out)).reshape(-1, n_out, n_out)
    return mean * s_o, cov * np.outer(s_o, s_o)
