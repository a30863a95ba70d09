"""Skills learnt from several demonstrations: DMP+GMR (seed 1) and GMM/GMR over time (seed 2).

DMP+GMR. Every demonstration i (n_i, D) is put on its own normalised time s = (t − t₀)/T_i ∈
[0, 1] (no resampling: derivatives are taken on the demo's own clock and scaled by T_i). Its
target forcing term F_i(s) = C'' − Gᵖ(g_i − C) + Gᵛ C' (as in :func:`studio.learn.fit_dmp`) is
mapped into one reference frame, f = S(d_i → d_ref) F_i / v(s), with d_i the demo's start→goal
vector, d_ref the mean of them and S the forcing-term generalisation (see
:mod:`studio.learn.dmp`), and divided by the phase v = exp(−α_v s) because the rollout multiplies
it back (which makes the forcing vanish and the system settle on the goal). A GMM is fitted to the
pooled rows [s, f] (K components, by EM), and GMR gives f̂(s) and its covariance Σ_f(s). A rollout
to a new start C₀ and goal g integrates the DMP with F(s) = v S(d_ref → g − C₀) f̂(s).

The GMM's input column is the phase expressed as normalised time, s = −ln(v)/α_v (a monotone
reparameterisation of v): demonstration samples are uniform in s, whereas in v they crowd
towards 0, which would spend components on the end of the movement.

Band: the position covariance is that of the rollout when the forcing deviates coherently within
its GMR covariance, δF(s) = v S Σ_f(s)^½ ξ with one ξ ~ N(0, I) for the whole movement. The DMP is
linear, so δC(t) = G(t) ξ with G obtained by running the same exact integrator on Σ_F^½, and
Cov C(t) = G Gᵀ. It is zero at the start (fixed) and returns towards zero at the goal (attracting),
and it does not depend on dt. (Treating the forcing as independent from sample to sample instead
would shrink the band with dt and is not used.)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from studio.errors import ConfigError, DataError
from studio.learn.dmp import (
    DEFAULT_ALPHA,
    DEFAULT_SMOOTHING,
    DEFAULT_STIFFNESS,
    Rollout,
    Scaling,
    _check_gains,
    _point,
    _time_grid,
    as_demo,
    forcing_targets,
    integrate,
    phase,
    run_transformation_system,
    similarity,
)
from studio.learn.gmm import FloatArray, GaussianMixture, InitMethod, fit_gmm
from studio.learn.gmr import CovarianceMode, gmr
from studio.learn.pca import PCA, fit_pca
from studio.learn.select import ModelSelection, select_n_components

NComponents = int | Literal["auto"]


def _demos(
    demos: Sequence[ArrayLike], dt: float | None, times: Sequence[ArrayLike] | None
) -> list[tuple[FloatArray, FloatArray]]:
    if isinstance(demos, np.ndarray) and demos.ndim == 2:
        raise DataError("demos must be a list of (n_i, D) arrays, got one array")
    try:
        demo_list = list(demos)
    except TypeError:
        raise DataError("demos must be a list of (n_i, D) arrays") from None
    if not demo_list:
        raise DataError("no demonstrations given")
    if times is not None:
        time_list = list(times)
        if len(time_list) != len(demo_list):
            raise DataError(f"{len(time_list)} time arrays for {len(demo_list)} demonstrations")
    else:
        time_list = [None] * len(demo_list)
    out = [
        as_demo(d, dt=dt, t=t, name=f"demo {i}")
        for i, (d, t) in enumerate(zip(demo_list, time_list, strict=True))
    ]
    if len({y.shape[1] for _, y in out}) != 1:
        raise DataError("all demonstrations must have the same number of columns")
    return out


def _fit_mixture(
    parts: list[FloatArray],
    n_components: NComponents,
    candidates: Iterable[int],
    kw: dict[str, object],
) -> tuple[GaussianMixture, ModelSelection | None]:
    X = np.concatenate(parts, axis=0)
    selection = None
    if isinstance(n_components, str):
        if n_components != "auto":
            raise ConfigError(f"n_components must be an integer or 'auto', got {n_components!r}")
        selection = select_n_components(parts, candidates, method="heldout", **kw)  # type: ignore[arg-type]
        n_components = selection.best
    return fit_gmm(X, n_components, **kw), selection  # type: ignore[arg-type]


def _sqrtm_psd(C: FloatArray) -> FloatArray:
    """Symmetric square roots of a stack of PSD matrices (M, D, D)."""
    w, V = np.linalg.eigh(C)
    return (V * np.sqrt(np.maximum(w, 0.0))[:, None, :]) @ np.swapaxes(V, 1, 2)


@dataclass(frozen=True)
class DmpGmrSkill:
    """A DMP whose forcing term is a GMR over the phase, learnt from several demos (seed 1).

    Attributes
    ----------
    gmm : GaussianMixture
        Over [s, f_1 … f_D] (D + 1 dims), s normalised time, f the phase-divided forcing term in
        the reference frame.
    start, goal : ndarray, shape (D,)
        Mean start and goal of the demonstrations (rollout defaults; d_ref = goal − start).
    duration : float
        Mean demonstration duration, seconds (default τ).
    dt : float
        Mean demonstration sample period, seconds (default rollout step).
    stiffness, damping, alpha : float
        Gᵖ, Gᵛ, α_v (dimensionless; see :mod:`studio.learn.dmp`).
    scaling : {"invariant", "seed", "none"}
    covariance : {"exact", "seed"}
        GMR output covariance used for the band.
    training_data : tuple of ndarray, each (n_i, D + 1)
        The pooled [s, f] rows per demonstration (e.g. for :func:`select_n_components`).
    selection : ModelSelection or None
        The K-selection curves when ``n_components="auto"``.
    """

    gmm: GaussianMixture
    start: FloatArray
    goal: FloatArray
    duration: float
    dt: float
    stiffness: float
    damping: float
    alpha: float
    scaling: Scaling
    covariance: CovarianceMode
    training_data: tuple[FloatArray, ...]
    selection: ModelSelection | None = None

    @property
    def n_dims(self) -> int:
        """D."""
        return int(self.start.shape[0])

    def forcing(self, s: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """GMR of the reference-frame f at normalised times s (M,): mean (M, D), cov (M, D, D)."""
        dims = list(range(1, self.n_dims + 1))
        return gmr(
            self.gmm,
            np.asarray(s, dtype=np.float64).reshape(-1, 1),
            in_dims=[0],
            out_dims=dims,
            covariance=self.covariance,
        )

    def rollout(
        self,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        tau: float | None = None,
        dt: float | None = None,
        *,
        t_end: float | None = None,
        start_velocity: ArrayLike | None = None,
        band: bool = True,
    ) -> Rollout:
        """One generalised path from ``start`` to ``goal`` in ``tau`` seconds, with its band.

        Parameters
        ----------
        start, goal : array_like, shape (D,), optional
            C₀ and g (metres for floor paths); default the demonstrations' mean.
        tau : float, optional
            Duration τ in seconds; default the mean demonstration duration.
        dt : float, optional
            Output sample period in seconds; default the demonstrations' mean.
        t_end : float, optional
            Last sample time, seconds (may exceed τ); default τ.
        start_velocity : array_like, shape (D,), optional
            Ċ(0), units per second; default zero.
        band : bool
            Compute ``covariance`` (position, (M, D, D)) and ``force_covariance``.

        Returns
        -------
        Rollout
            ``path`` (M, D), ``covariance`` (M, D, D), ``t`` (M,), velocities, accelerations.
        """
        D = self.n_dims
        C0 = _point(start, self.start, "start")
        g = _point(goal, self.goal, "goal")
        v0 = _point(start_velocity, np.zeros(D), "start_velocity")
        tau_ = self.duration if tau is None else float(tau)
        t, h = _time_grid(tau_, self.dt if dt is None else float(dt), t_end)
        s = t / tau_
        v = phase(s, self.alpha)
        S = similarity(self.goal - self.start, g - C0, self.scaling)
        # no extrapolation past the demonstrated phase: beyond s = 1 the GMR is held at its
        # s = 1 value (as the DMP's normalised basis does) and v alone fades the forcing out
        f_mean, f_cov = self.forcing(np.clip(s, 0.0, 1.0))
        F = v[:, None] * (f_mean @ S.T)
        r = run_transformation_system(
            F,
            t,
            h,
            start=C0,
            goal=g,
            start_velocity=v0,
            tau=tau_,
            stiffness=self.stiffness,
            damping=self.damping,
        )
        if not band:
            return r
        F_cov = (v**2)[:, None, None] * (S @ f_cov @ S.T)
        G, _ = integrate(
            _sqrtm_psd(F_cov),
            np.zeros((D, D)),
            np.zeros((D, D)),
            stiffness=self.stiffness,
            damping=self.damping,
            h=h,
            velocity=False,
        )
        cov = G @ np.swapaxes(G, 1, 2)
        return Rollout(
            t=r.t,
            position=r.position,
            velocity=r.velocity,
            acceleration=r.acceleration,
            force=r.force,
            covariance=cov,
            force_covariance=F_cov,
        )


def fit_dmp_gmr(
    demos: Sequence[ArrayLike],
    n_components: NComponents = 6,
    *,
    dt: float | None = None,
    times: Sequence[ArrayLike] | None = None,
    stiffness: float = DEFAULT_STIFFNESS,
    damping: float | None = None,
    alpha: float = DEFAULT_ALPHA,
    scaling: Scaling = "invariant",
    smoothing: float = DEFAULT_SMOOTHING,
    covariance: CovarianceMode = "exact",
    candidates: Iterable[int] = range(1, 11),
    seed: int = 0,
    reg: float = 1e-6,
    tol: float = 1e-4,
    max_iter: int = 200,
    init: InitMethod = "kmeans",
) -> DmpGmrSkill:
    """Learn a DMP+GMR skill from several demonstrations (seed 1; module docstring).

    Parameters
    ----------
    demos : sequence of array_like, each (n_i, D)
        Demonstrations, e.g. floor paths in metres (D = 2); n_i ≥ 3, lengths may differ.
    n_components : int or "auto"
        K for the GMM over [s, f]; "auto" picks it by leave-one-demo-out held-out likelihood
        (:func:`select_n_components` over ``candidates``; needs ≥ 2 demos).
    dt : float, optional
        Common sample period in seconds (uniform clock); or give ``times``.
    times : sequence of array_like, each (n_i,), optional
        Per-demo time stamps in seconds, strictly increasing.
    stiffness, damping, alpha : float
        DMP gains Gᵖ, Gᵛ (default 2√Gᵖ, critical) and phase decay α_v.
    scaling : {"invariant", "seed", "none"}
        Forcing-term generalisation (:mod:`studio.learn.dmp`).
    smoothing : float
        Savitzky–Golay window for each demo's derivatives, as a fraction of its duration (0 =
        plain finite differences; :func:`studio.learn.dmp.demo_derivatives`).
    covariance : {"exact", "seed"}
        GMR output covariance for the band.
    candidates : iterable of int
        K values tried when ``n_components="auto"``.
    seed, reg, tol, max_iter, init
        EM settings (:func:`studio.learn.fit_gmm`).

    Returns
    -------
    DmpGmrSkill

    Examples
    --------
    >>> skill = fit_dmp_gmr(demos, 6, dt=0.01)                      # doctest: +SKIP
    >>> r = skill.rollout(start=(0.0, 0.0), goal=(0.5, 2.5), tau=4.0, dt=0.02)  # doctest: +SKIP
    >>> r.path.shape, r.covariance.shape                            # doctest: +SKIP
    ((201, 2), (201, 2, 2))
    """
    data = _demos(demos, dt, times)
    Gp, Gv = _check_gains(stiffness, damping, alpha)
    if covariance not in ("exact", "seed"):
        raise ConfigError(f"covariance must be 'exact' or 'seed', got {covariance!r}")
    if not (math.isfinite(smoothing) and 0 <= smoothing <= 1):
        raise ConfigError(f"smoothing must be a fraction in [0, 1], got {smoothing}")
    targets = [
        forcing_targets(t, y, stiffness=Gp, damping=Gv, smoothing=smoothing) for t, y in data
    ]
    starts = np.array([c[0] for _, _, c in targets])
    goals = np.array([c[-1] for _, _, c in targets])
    d_ref = (goals - starts).mean(axis=0)
    parts = []
    for (s, F, _), d_i in zip(targets, goals - starts, strict=True):
        S_i = similarity(d_i, d_ref, scaling)
        f = (F @ S_i.T) / phase(s, alpha)[:, None]
        parts.append(np.column_stack([s, f]))
    kw: dict[str, object] = {"seed": seed, "reg": reg, "tol": tol, "max_iter": max_iter}
    kw["init"] = init
    model, selection = _fit_mixture(parts, n_components, candidates, kw)
    return DmpGmrSkill(
        gmm=model,
        start=starts.mean(axis=0),
        goal=goals.mean(axis=0),
        duration=float(np.mean([t[-1] - t[0] for t, _ in data])),
        dt=float(np.mean(np.concatenate([np.diff(t) for t, _ in data]))),
        stiffness=Gp,
        damping=Gv,
        alpha=float(alpha),
        scaling=scaling,
        covariance=covariance,
        training_data=tuple(parts),
        selection=selection,
    )


@dataclass(frozen=True)
class TrajectoryGmr:
    """GMM over [time, position] and GMR over time (seed 2): a mean trajectory with its tube.

    Attributes
    ----------
    gmm : GaussianMixture
        Over [s, z_1 … z_q]: s normalised time in [0, 1] (or seconds if not normalised), z the
        positions or their PCA scores.
    pca : PCA or None
        The projection applied before learning, if any.
    duration : float
        Mean demonstration duration, seconds.
    normalised_time : bool
        Whether the GMM's time column is s = t/T_i (True) or seconds from each demo's start.
    covariance : {"exact", "seed"}
    training_data : tuple of ndarray, each (n_i, 1 + q)
    selection : ModelSelection or None
    """

    gmm: GaussianMixture
    pca: PCA | None
    duration: float
    normalised_time: bool
    covariance: CovarianceMode
    training_data: tuple[FloatArray, ...]
    selection: ModelSelection | None = None

    def predict(self, time: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Mean (M, D) and covariance (M, D, D) at the GMM's time values ``time`` (M,).

        With PCA the covariance is back-projected, W Σ_z Wᵀ (rank q).
        """
        q = self.gmm.n_dims - 1
        mean, cov = gmr(
            self.gmm,
            np.asarray(time, dtype=np.float64).reshape(-1, 1),
            in_dims=[0],
            out_dims=list(range(1, q + 1)),
            covariance=self.covariance,
        )
        if self.pca is None:
            return mean, cov
        return self.pca.inverse_transform(mean), self.pca.inverse_covariance(cov)

    def trajectory(self, n_samples: int = 200) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(t, mean, cov)`` on ``n_samples`` evenly spaced times over the mean duration.

        ``t`` (M,) is in seconds; mean (M, D); cov (M, D, D).
        """
        if n_samples < 2:
            raise ConfigError(f"n_samples must be >= 2, got {n_samples}")
        t = np.linspace(0.0, self.duration, int(n_samples))
        x = t / self.duration if self.normalised_time else t
        mean, cov = self.predict(x)
        return t, mean, cov


def fit_trajectory_gmr(
    demos: Sequence[ArrayLike],
    n_components: NComponents = 5,
    *,
    dt: float | None = None,
    times: Sequence[ArrayLike] | None = None,
    pca: int | float | None = None,
    normalise_time: bool = True,
    covariance: CovarianceMode = "exact",
    candidates: Iterable[int] = range(1, 11),
    seed: int = 0,
    reg: float = 1e-6,
    tol: float = 1e-4,
    max_iter: int = 200,
    init: InitMethod = "kmeans",
) -> TrajectoryGmr:
    """Learn a GMM over [time, position] and return the GMR trajectory model (seed 2).

    Parameters
    ----------
    demos : sequence of array_like, each (n_i, D)
        Demonstrations: 2-D floor paths (metres) or 7-D joint angles (radians), any D ≥ 1.
    n_components : int or "auto"
        K (seed 2 uses 3 to 5); "auto" as in :func:`fit_dmp_gmr`.
    dt, times
        Clock: common sample period (s) or per-demo time stamps (s).
    pca : int, float or None
        Reduce the positions by PCA first: q components, or the variance fraction to keep;
        predictions are projected back.
    normalise_time : bool
        Use s = (t − t₀)/T_i ∈ [0, 1] per demo (aligns demos of different durations) instead of
        seconds.
    covariance : {"exact", "seed"}
    candidates, seed, reg, tol, max_iter, init
        As in :func:`fit_dmp_gmr`.

    Returns
    -------
    TrajectoryGmr
    """
    data = _demos(demos, dt, times)
    if covariance not in ("exact", "seed"):
        raise ConfigError(f"covariance must be 'exact' or 'seed', got {covariance!r}")
    projection = None
    if pca is not None:
        projection = fit_pca(np.concatenate([y for _, y in data], axis=0), pca)
    parts = []
    for t, y in data:
        tt = (t - t[0]) / (t[-1] - t[0]) if normalise_time else t - t[0]
        z = projection.transform(y) if projection is not None else y
        parts.append(np.column_stack([tt, z]))
    kw: dict[str, object] = {"seed": seed, "reg": reg, "tol": tol, "max_iter": max_iter}
    kw["init"] = init
    model, selection = _fit_mixture(parts, n_components, candidates, kw)
    duration = float(np.mean([t[-1] - t[0] for t, _ in data]))
    if not math.isfinite(duration) or duration <= 0:
        raise DataError("demonstrations must have a positive duration")
    return TrajectoryGmr(
        gmm=model,
        pca=projection,
        duration=duration,
        normalised_time=bool(normalise_time),
        covariance=covariance,
        training_data=tuple(parts),
        selection=selection,
    )
