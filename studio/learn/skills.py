"""Skills learnt from several demonstrations: DMP+GMR and GMM/GMR over time.

DMP+GMR is the skill of the mobile-robot paper, J. Li, J. Wang, S. Wang and C. Yang,
"Human–robot skill transmission for mobile robot via learning by demonstration", Neural
Computing and Applications (2021), doi:10.1007/s00521-021-06449-x ("Li et al. 2021"); GMM/GMR
over time (with PCA) is the arm paper's, Ogenyi, Ju and Liu, "An Intuitive Robot Learning from
Human Demonstration" (the Kinect-taught Sawyer arm; venue not given in the project's notes).

Interpretation: Li et al.'s eq. 8 fits the GMM to the demonstrations' (time, position) data; here
it is fitted to [phase, forcing] rows, so that GMR regresses the DMP's nonlinear forcing term, as
the project's notes read the paper's scheme (see "Interpretations of the paper" in
``docs/learning.md``).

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

Goal-reaching term (default): a correction δF(s) = Σ_j c_j φ_j(s) acting over the last 20 % of
the movement makes the path end at rest on the goal at the last sample time ≤ τ, with zero
total forcing after it (:func:`studio.learn.dmp.reach_goal`); ``reach_goal=False`` gives the plain
DMP, which with α_v = 2 arrives 1–5 cm short at τ.

Band (default): the demonstrations' spread about the path. Demo i's raw samples, mapped into the
reference frame by the same S_i as its forcing term, deviate from the reference rollout C_ref by
e_i(s). A GMM over [s, e] that shares the forcing GMM's components in s (so the same gating
h_k(s)) has its e-block fitted in closed form (one M-step, responsibilities fixed): per component
a line ê_k(s) = a_k + b_k (s − μ_s,k) and a residual covariance Σ_e,k. The band of a rollout to
C₀, g is

    Σ(t) = S [Σ_k h_k(s) (Σ_e,k + ê_k(s) ê_k(s)ᵀ)] Sᵀ,  s = clip(t/τ, 0, 1),  S = S(d_ref → g − C₀),

the GMR second moment of e about the path (an offset between demos and path is part of the
band). The former band (``band="forcing"``) propagated the GMR forcing covariance as one coherent
deviation through the double integrator; because that covariance holds the demos' acceleration
noise, it came out 3–6× wider than the demos' spread. See ``docs/learning.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from studio.errors import ConfigError, DataError
from studio.learn.dmp import (
    DEFAULT_ALPHA,
    DEFAULT_GOAL_WINDOW,
    DEFAULT_SMOOTHING,
    DEFAULT_STIFFNESS,
    EndMode,
    Gate,
    Rollout,
    Scaling,
    _check_gains,
    _point,
    _time_grid,
    as_demo,
    demo_derivatives,
    frame_weight,
    integrate,
    reach,
    run_transformation_system,
    similarity,
)
from studio.learn.dmp import gate as gate_fn
from studio.learn.gmm import FloatArray, GaussianMixture, InitMethod, fit_gmm
from studio.learn.gmr import CovarianceMode, gmr
from studio.learn.pca import PCA, fit_pca
from studio.learn.select import ModelSelection, select_n_components

NComponents = int | Literal["auto"]
BandMode = Literal["demos", "forcing"]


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


# ---------------------------------------------------------------------- serialisation
ArrayDict = dict[str, np.ndarray | float | str]
_FORMAT_VERSION = 1.0


def _field(d: dict[str, object], key: str, *, kind: str) -> object:
    if not isinstance(d, dict):
        raise DataError(f"{kind}: expected a dict of arrays, got {type(d).__name__}")
    if key not in d:
        raise DataError(f"{kind} field {key!r} is missing")
    return d[key]


def _array(
    d: dict[str, object], key: str, *, kind: str, ndim: int, shape: tuple[int | None, ...] = ()
) -> FloatArray:
    """A finite float array from ``d[key]`` with ``ndim`` axes (``shape``: None = any)."""
    raw = _field(d, key, kind=kind)
    try:
        a = np.array(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{kind} field {key!r} is not a numeric array") from None
    want = shape or (None,) * ndim
    if a.ndim != ndim or any(w is not None and w != n for w, n in zip(want, a.shape, strict=True)):
        wanted = "(" + ", ".join("n" if w is None else str(w) for w in want) + ")"
        raise DataError(f"{kind} field {key!r} must have shape {wanted}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DataError(f"{kind} field {key!r} contains NaN or infinite values")
    return a


def _scalar(d: dict[str, object], key: str, *, kind: str, positive: bool = True) -> float:
    a = _array(d, key, kind=kind, ndim=0)
    if positive and not a > 0:
        raise DataError(f"{kind} field {key!r} must be > 0, got {float(a)}")
    return float(a)


def _choice(d: dict[str, object], key: str, options: tuple[str, ...], *, kind: str) -> str:
    v = _field(d, key, kind=kind)
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v.item()
    if not isinstance(v, str) or v not in options:
        raise DataError(f"{kind} field {key!r} must be one of {options}, got {v!r}")
    return v


def _check_psd(C: FloatArray, key: str, kind: str) -> None:
    if not np.allclose(C, np.swapaxes(C, -1, -2), rtol=0.0, atol=1e-12 * max(1.0, np.abs(C).max())):
        raise DataError(f"{kind} field {key!r} is not symmetric")
    w = np.linalg.eigvalsh(C)
    if np.any(w < -1e-10 * max(1.0, float(np.abs(w).max()))):
        raise DataError(f"{kind} field {key!r} is not positive semi-definite")


def _gmm_arrays(model: GaussianMixture, prefix: str) -> ArrayDict:
    return {
        f"{prefix}priors": np.array(model.priors),
        f"{prefix}means": np.array(model.means),
        f"{prefix}covariances": np.array(model.covariances),
        f"{prefix}n_iter": float(model.n_iter),
        f"{prefix}converged": float(model.converged),
        f"{prefix}log_likelihood_history": np.array(model.log_likelihood_history),
    }


def _gmm_from(d: dict[str, object], prefix: str, kind: str) -> GaussianMixture:
    means = _array(d, f"{prefix}means", kind=kind, ndim=2)
    K, D = means.shape
    priors = _array(d, f"{prefix}priors", kind=kind, ndim=1, shape=(K,))
    if np.any(priors < 0) or priors.sum() <= 0:
        raise DataError(f"{kind} field {prefix + 'priors'!r} must be non-negative, not all zero")
    covs = _array(d, f"{prefix}covariances", kind=kind, ndim=3, shape=(K, D, D))
    _check_psd(covs, f"{prefix}covariances", kind)
    hist = _array(d, f"{prefix}log_likelihood_history", kind=kind, ndim=1)
    try:
        return GaussianMixture(
            priors=priors,
            means=means,
            covariances=covs,
            n_iter=int(_scalar(d, f"{prefix}n_iter", kind=kind, positive=False)),
            converged=bool(_scalar(d, f"{prefix}converged", kind=kind, positive=False)),
            log_likelihood_history=hist,
        )
    except DataError as exc:
        raise DataError(f"{kind} field {prefix + 'covariances'!r}: {exc}") from None


def _rows_arrays(parts: tuple[FloatArray, ...], prefix: str) -> ArrayDict:
    return {
        f"{prefix}rows": np.concatenate(parts, axis=0),
        f"{prefix}lengths": np.array([p.shape[0] for p in parts], dtype=np.int64),
    }


def _rows_from(d: dict[str, object], prefix: str, n_cols: int, kind: str) -> tuple[FloatArray, ...]:
    rows = _array(d, f"{prefix}rows", kind=kind, ndim=2, shape=(None, n_cols))
    lengths = _array(d, f"{prefix}lengths", kind=kind, ndim=1)
    if np.any(lengths < 1) or np.any(lengths != np.round(lengths)) or lengths.sum() != len(rows):
        raise DataError(
            f"{kind} field {prefix + 'lengths'!r} must be positive integers summing to "
            f"{len(rows)} (the rows)"
        )
    cuts = np.cumsum(lengths.astype(np.int64))[:-1]
    return tuple(np.split(rows, cuts, axis=0))


def _selection_arrays(sel: ModelSelection | None) -> ArrayDict:
    if sel is None:
        return {}
    out: ArrayDict = {
        "selection.candidates": np.array(sel.candidates, dtype=np.int64),
        "selection.bic": np.array(sel.bic),
        "selection.aic": np.array(sel.aic),
        "selection.best": float(sel.best),
        "selection.method": str(sel.method),
    }
    for name in ("heldout", "heldout_se", "heldout_folds"):
        value = getattr(sel, name)
        if value is not None:
            out[f"selection.{name}"] = np.array(value)
    return out


def _selection_from(d: dict[str, object], kind: str) -> ModelSelection | None:
    if "selection.candidates" not in d:
        return None
    cand = _array(d, "selection.candidates", kind=kind, ndim=1)
    C = cand.shape[0]
    opt = {}
    for name, ndim in (("heldout", 1), ("heldout_se", 1), ("heldout_folds", 2)):
        key = f"selection.{name}"
        opt[name] = (
            _array(d, key, kind=kind, ndim=ndim, shape=(C,) + (None,) * (ndim - 1))
            if key in d
            else None
        )
    return ModelSelection(
        candidates=cand.astype(np.int64),
        bic=_array(d, "selection.bic", kind=kind, ndim=1, shape=(C,)),
        aic=_array(d, "selection.aic", kind=kind, ndim=1, shape=(C,)),
        heldout=opt["heldout"],
        heldout_se=opt["heldout_se"],
        heldout_folds=opt["heldout_folds"],
        best=int(_scalar(d, "selection.best", kind=kind)),
        method=_choice(d, "selection.method", ("heldout", "bic", "aic"), kind=kind),
    )


def _check_format(d: dict[str, object], kind: str) -> None:
    fmt = _choice(d, "format", (kind,), kind=kind)
    version = _scalar(d, "version", kind=kind)
    if version != _FORMAT_VERSION:
        raise DataError(f"{fmt} field 'version' must be {_FORMAT_VERSION}, got {version}")


@dataclass(frozen=True)
class DmpGmrSkill:
    """A DMP whose forcing term is a GMR over the phase, learnt from several demos (Li et al. 2021).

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
    scaling : {"invariant", "paper", "none"}
    covariance : {"exact", "paper"}
        GMR output covariance used for the band.
    training_data : tuple of ndarray, each (n_i, D + 1)
        The pooled [s, f] rows per demonstration (e.g. for :func:`select_n_components`).
    band_lines : ndarray, shape (K, 2, D)
        Band model, per component k: the line ê_k(s) = a_k + b_k (s − μ_s,k) of the demos'
        deviation e from the reference path (rows a_k, b_k; units, units per unit s).
    band_covariances : ndarray, shape (K, D, D)
        Band model: the residual covariance Σ_e,k about that line (units²).
    selection : ModelSelection or None
        The K-selection curves when ``n_components="auto"``.
    gate : {"sigmoid", "exponential"}
        The canonical system's gate on the forcing term (:func:`studio.learn.dmp.gate`).
    ends_at_rest : bool
        Whether the demonstrations end at rest (mean final speed below 10 % of their mean peak
        speed): the default rollout then ends at rest on the goal, else it arrives on the goal
        moving as the demonstrations do.
    extent : float
        The demonstrations' mean reach (largest distance from their start; units), which decides
        the frame of the shape-keeping scaling (:func:`studio.learn.dmp.frame_weight`); 0: the
        start→goal frame always.
    start_velocity : ndarray, shape (D,) or None
        The demonstrations' mean initial velocity in the reference frame, units per second of
        the mean duration (the default rollout starts with it, mapped by S: a walk that starts
        already moving is not restarted from rest); None: zero.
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
    band_lines: FloatArray
    band_covariances: FloatArray
    selection: ModelSelection | None = None
    gate: Gate = "exponential"
    ends_at_rest: bool = True
    extent: float = 0.0
    start_velocity: FloatArray | None = None

    @property
    def n_dims(self) -> int:
        """D."""
        return int(self.start.shape[0])

    @property
    def frame_weight(self) -> float:
        """λ of the shape-keeping scaling for this skill's start→goal vector (0: world frame)."""
        if self.scaling != "invariant":
            return 1.0
        return frame_weight(self.goal - self.start, self.extent)

    def to_arrays(self) -> ArrayDict:
        """The fitted skill as plain arrays, floats and strings (no pickle; :meth:`from_arrays`).

        Keys: ``format`` ("DmpGmrSkill"), ``version``, ``gmm.priors`` (K,), ``gmm.means``
        (K, D + 1), ``gmm.covariances`` (K, D + 1, D + 1), ``gmm.n_iter``, ``gmm.converged``,
        ``gmm.log_likelihood_history`` (n,), ``start``/``goal`` (D,), ``duration``, ``dt``
        (seconds), ``stiffness``, ``damping``, ``alpha``, ``scaling``, ``covariance``,
        ``band_lines`` (K, 2, D), ``band_covariances`` (K, D, D), ``training.rows``
        (Σn_i, D + 1) with ``training.lengths`` (n,), and ``selection.*`` when K was chosen by
        ``"auto"``. Every value is a copy; ``np.savez(path, **skill.to_arrays())`` stores it.
        """
        out: ArrayDict = {"format": "DmpGmrSkill", "version": _FORMAT_VERSION}
        out.update(_gmm_arrays(self.gmm, "gmm."))
        out.update(
            {
                "start": np.array(self.start),
                "goal": np.array(self.goal),
                "duration": float(self.duration),
                "dt": float(self.dt),
                "stiffness": float(self.stiffness),
                "damping": float(self.damping),
                "alpha": float(self.alpha),
                "scaling": str(self.scaling),
                "covariance": str(self.covariance),
                "band_lines": np.array(self.band_lines),
                "band_covariances": np.array(self.band_covariances),
                "gate": str(self.gate),
                "ends_at_rest": float(self.ends_at_rest),
                "extent": float(self.extent),
                "start_velocity": np.zeros(self.n_dims)
                if self.start_velocity is None
                else np.array(self.start_velocity),
            }
        )
        out.update(_rows_arrays(self.training_data, "training."))
        out.update(_selection_arrays(self.selection))
        return out

    @classmethod
    def from_arrays(cls, d: dict[str, object]) -> DmpGmrSkill:
        """Rebuild a skill from :meth:`to_arrays` output (exact round trip), validating it.

        Also accepts what ``np.load`` gives back for an ``.npz`` (0-d arrays for the floats and
        strings). Raises :class:`DataError` naming the field on a missing key, a wrong shape, a
        non-finite value, a covariance that is not symmetric positive (semi-)definite, a bad
        option string or a non-positive duration, sample period or gain.
        """
        kind = "DmpGmrSkill"
        _check_format(d, kind)
        gmm = _gmm_from(d, "gmm.", kind)
        K, D = gmm.n_components, gmm.n_dims - 1
        if D < 1:
            raise DataError(f"{kind} field 'gmm.means' must have at least 2 columns [s, f]")
        lines = _array(d, "band_lines", kind=kind, ndim=3, shape=(K, 2, D))
        bcov = _array(d, "band_covariances", kind=kind, ndim=3, shape=(K, D, D))
        _check_psd(bcov, "band_covariances", kind)
        return cls(
            gmm=gmm,
            start=_array(d, "start", kind=kind, ndim=1, shape=(D,)),
            goal=_array(d, "goal", kind=kind, ndim=1, shape=(D,)),
            duration=_scalar(d, "duration", kind=kind),
            dt=_scalar(d, "dt", kind=kind),
            stiffness=_scalar(d, "stiffness", kind=kind),
            damping=_scalar(d, "damping", kind=kind),
            alpha=_scalar(d, "alpha", kind=kind),
            scaling=_choice(d, "scaling", ("invariant", "paper", "none"), kind=kind),  # type: ignore[arg-type]
            covariance=_choice(d, "covariance", ("exact", "paper"), kind=kind),  # type: ignore[arg-type]
            training_data=_rows_from(d, "training.", D + 1, kind),
            band_lines=lines,
            band_covariances=bcov,
            selection=_selection_from(d, kind),
            # absent in skills stored before the gate existed: their behaviour
            gate=_choice(d, "gate", ("sigmoid", "exponential"), kind=kind)  # type: ignore[arg-type]
            if "gate" in d
            else "exponential",
            ends_at_rest=bool(_scalar(d, "ends_at_rest", kind=kind, positive=False))
            if "ends_at_rest" in d
            else True,
            extent=_scalar(d, "extent", kind=kind, positive=False) if "extent" in d else 0.0,
            start_velocity=_array(d, "start_velocity", kind=kind, ndim=1, shape=(D,))
            if "start_velocity" in d
            else None,
        )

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

    def gating(self, s: ArrayLike) -> FloatArray:
        """GMR weights h_k(s) of the forcing GMM's components at normalised times s (M,): (M, K)."""
        x = np.asarray(s, dtype=np.float64).reshape(-1, 1)
        return self.gmm.marginal([0]).responsibilities(x)

    def demo_second_moment(self, s: ArrayLike) -> FloatArray:
        """E[e eᵀ | s] of the demos' deviation e from the path, reference frame: (M, D, D).

        GMR of the band model: Σ_k h_k(s) (Σ_e,k + ê_k(s) ê_k(s)ᵀ), ê_k(s) = a_k + b_k (s − μ_s,k)
        (:attr:`band_lines`, :attr:`band_covariances`); units² of the demonstrations.
        """
        sq = np.clip(np.asarray(s, dtype=np.float64).reshape(-1), 0.0, 1.0)
        h = self.gating(sq)  # (M, K)
        ds = sq[:, None] - self.gmm.means[None, :, 0]
        e = self.band_lines[None, :, 0, :] + ds[:, :, None] * self.band_lines[None, :, 1, :]
        K, D = self.band_covariances.shape[0], self.n_dims
        out = (h @ self.band_covariances.reshape(K, D * D)).reshape(-1, D, D)
        he = e * h[:, :, None]
        return out + np.swapaxes(he, 1, 2) @ e

    def rollout(
        self,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        tau: float | None = None,
        dt: float | None = None,
        *,
        t_end: float | None = None,
        start_velocity: ArrayLike | None = None,
        band: bool | BandMode = True,
        reach_goal: bool | EndMode = True,
        goal_window: float = DEFAULT_GOAL_WINDOW,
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
            Ċ(0), units per second; default the demonstrations' (:attr:`start_velocity`, mapped
            by S and scaled to τ; zero for demonstrations that start at rest).
        band : bool or {"demos", "forcing"}
            ``True`` / ``"demos"`` (default): ``covariance`` is the between-demonstration
            covariance of the path, S Σ_demo(t) Sᵀ (module docstring). ``"forcing"``: the former
            band, the GMR forcing covariance propagated as one coherent deviation (it includes
            the demos' acceleration noise and is 3–6× wider than their spread; kept for
            comparison). ``False``: no band (``covariance`` is None).
        reach_goal : bool or {"rest", "position"}
            Add the goal-reaching correction (:func:`studio.learn.dmp.reach_goal`) so the path
            is on ``goal`` at the last sample time ≤ τ; the forcing is zero after it.
            ``"rest"``: at rest there, and it stays there; ``"position"``: arriving with the
            velocity the learned forcing gives (the path of a demonstration that ends walking).
            ``True`` (default): ``"rest"`` if the demonstrations end at rest
            (:attr:`ends_at_rest`), else ``"position"``. ``False``: the plain DMP, whose GMR
            forcing is held at its s = 1 value past τ and fades with the gate (the path then
            ends off the goal at τ).
        goal_window : float
            Fraction of the movement (its end) over which the goal-reaching correction acts.

        Returns
        -------
        Rollout
            ``path`` (M, D), ``covariance`` (M, D, D) units², ``t`` (M,) seconds, velocities,
            accelerations, ``force`` (M, D) and ``force_covariance`` (M, D, D) of the GMR forcing.
        """
        D = self.n_dims
        C0 = _point(start, self.start, "start")
        g = _point(goal, self.goal, "goal")
        tau_ = self.duration if tau is None else float(tau)
        dt_ = self.dt if dt is None else float(dt)
        if band not in (True, False, "demos", "forcing"):
            raise ConfigError(f"band must be a bool, 'demos' or 'forcing', got {band!r}")
        if reach_goal not in (True, False, "rest", "position"):
            raise ConfigError(
                f"reach_goal must be a bool, 'rest' or 'position', got {reach_goal!r}"
            )
        end: EndMode = (
            ("rest" if self.ends_at_rest else "position") if reach_goal is True else reach_goal  # type: ignore[assignment]
        )
        if not (math.isfinite(goal_window) and 0 < goal_window <= 1):
            raise ConfigError(f"goal_window must be a fraction in (0, 1], got {goal_window}")
        t_out, h = _time_grid(tau_, dt_, t_end)
        n_out = t_out.shape[0]
        m = math.floor(tau_ / dt_ + 1e-9)  # last sample at or before τ
        m_goal = m if (reach_goal and m >= 3) else None
        n = max(n_out, m + 1) if m_goal is not None else n_out
        t = np.arange(n) * dt_
        s = t / tau_
        v = gate_fn(s, self.gate, self.alpha)
        S = similarity(self.goal - self.start, g - C0, self.scaling, weight=self.frame_weight)
        if start_velocity is None and self.start_velocity is not None:
            v0 = (S @ self.start_velocity) * (self.duration / tau_)
        else:
            v0 = _point(start_velocity, np.zeros(D), "start_velocity")
        # no extrapolation past the demonstrated phase: beyond s = 1 the GMR is held at its
        # s = 1 value (as the DMP's normalised basis does) and v fades the forcing out; with
        # the goal-reaching correction the forcing is zero after sample m instead
        sc = np.clip(s, 0.0, 1.0)
        f_mean, f_cov = self.forcing(sc)
        F = v[:, None] * (f_mean @ S.T)
        kw = {"stiffness": self.stiffness, "damping": self.damping, "h": h}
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
            reach_goal_at=m_goal,
            goal_window=goal_window,
            end=end,
        )
        cut = slice(0, n_out)
        if band is False:
            return Rollout(
                t=r.t[cut],
                position=r.position[cut],
                velocity=r.velocity[cut],
                acceleration=r.acceleration[cut],
                force=r.force[cut],
            )
        F_cov = (v**2)[:, None, None] * (S @ f_cov @ S.T)
        if band == "forcing":
            G, _ = integrate(_sqrtm_psd(F_cov), np.zeros((D, D)), np.zeros((D, D)), **kw)
            cov = G @ np.swapaxes(G, 1, 2)
        else:
            cov = S @ self.demo_second_moment(sc) @ S.T
        return Rollout(
            t=r.t[cut],
            position=r.position[cut],
            velocity=r.velocity[cut],
            acceleration=r.acceleration[cut],
            force=r.force[cut],
            covariance=cov[cut],
            force_covariance=F_cov[cut],
        )


def polyline_distance(a: ArrayLike, b: ArrayLike) -> float:
    """Symmetric Hausdorff distance between two polylines (M, D) and (P, D), units of the paths.

    The larger of: the farthest any vertex of ``a`` lies from the polyline ``b`` (segments, not
    just vertices), and the farthest any vertex of ``b`` lies from ``a``. Both directions count:
    a path that cuts a loop's turn has all its points near the demonstration, but not the
    demonstration's points near it. Exact (:func:`point_polyline_distances`).
    """
    A = np.asarray(a, dtype=np.float64)
    B = np.asarray(b, dtype=np.float64)
    return max(
        float(point_polyline_distances(A, B).max()), float(point_polyline_distances(B, A).max())
    )


def point_polyline_distances(points: ArrayLike, line: ArrayLike) -> FloatArray:
    """Each point's (n, D) distance to the polyline ``line`` (m, D): (n,), exact.

    The nearest vertex, at distance d_v, bounds the answer; a segment of length L whose
    midpoint lies farther than d_v + L/2 cannot come nearer (every point of it is within L/2 of
    the midpoint), so only segments with midpoints within d_v + L_max/2 are measured (k-d trees
    over the vertices and the midpoints), each as min_u ‖p − (q_k + u·(q_k+1 − q_k))‖, u ∈ [0, 1].
    """
    from scipy.spatial import cKDTree

    P = np.asarray(points, dtype=np.float64)
    Q = np.asarray(line, dtype=np.float64)
    if Q.shape[0] == 1:
        return np.linalg.norm(P - Q[0], axis=1)
    d_vertex, _ = cKDTree(Q).query(P)
    q0, seg = Q[:-1], np.diff(Q, axis=0)
    length = np.sqrt(np.einsum("kd,kd->k", seg, seg))
    near = cKDTree(q0 + 0.5 * seg).query_ball_point(P, d_vertex + 0.5 * length.max() + 1e-12)
    counts = np.fromiter((len(c) for c in near), dtype=np.intp, count=len(near))
    if counts.sum() == 0:
        return d_vertex
    i = np.repeat(np.arange(len(P)), counts)
    k = np.fromiter((j for c in near for j in c), dtype=np.intp, count=int(counts.sum()))
    rel = P[i] - q0[k]
    u = np.clip(np.einsum("nd,nd->n", rel, seg[k]) / np.maximum(length[k] ** 2, 1e-300), 0.0, 1.0)
    d = np.linalg.norm(rel - u[:, None] * seg[k], axis=1)
    best = d_vertex.copy()
    np.minimum.at(best, i, d)
    return best


def on_normalised_time(demo: ArrayLike, times: ArrayLike, s: ArrayLike) -> FloatArray:
    """A demonstration (n, D) at times (n,) linearly interpolated at the normalised times
    s = (t − t₀)/(t_end − t₀) ∈ [0, 1] given (M,): shape (M, D)."""
    y = np.asarray(demo, dtype=np.float64)
    tt = np.asarray(times, dtype=np.float64)
    u = (tt - tt[0]) / (tt[-1] - tt[0])
    s = np.asarray(s, dtype=np.float64)
    return np.column_stack([np.interp(s, u, y[:, j]) for j in range(y.shape[1])])


def mean_demonstration(
    demos: Sequence[ArrayLike], times: Sequence[ArrayLike], n_samples: int = 500
) -> FloatArray:
    """The demonstrations' mean at equal normalised time s = (t − t₀)/T_i, shape (n_samples, D).

    Each demonstration (n_i, D) with its times (n_i,) is linearly interpolated on s ∈ [0, 1]
    (:func:`on_normalised_time`); one demonstration gives itself (resampled).
    """
    s = np.linspace(0.0, 1.0, int(n_samples))
    return np.mean([on_normalised_time(d, t, s) for d, t in zip(demos, times, strict=True)], axis=0)


#: K tried for one demonstration with ``n_components="auto"`` (in this order, smallest first).
SINGLE_DEMO_CANDIDATES = (4, 6, 8, 10, 12, 15, 20, 25, 30)


def _single_demo_k(
    fit: Callable[[int], DmpGmrSkill],
    demo: FloatArray,
    candidates: Sequence[int],
    tol: float,
    budget_s: float,
) -> tuple[DmpGmrSkill, list[tuple[int, float]]]:
    """The smallest K whose default rollout reproduces the one demonstration within ``tol``.

    With one demonstration there is no second one to hold out, and the likelihood of its own
    samples only grows with K; what K must buy is the reproduction of the demonstration, so
    the rule is the smallest K (in ``candidates`` order) whose path is within ``tol``
    (:func:`polyline_distance`) of it; if none is within ``budget_s`` seconds, the best seen.
    Returns the skill and the (K, distance) pairs tried.
    """
    import time

    t0 = time.perf_counter()
    tried: list[tuple[int, float]] = []
    best: tuple[float, DmpGmrSkill] | None = None
    for k in candidates:
        if k > demo.shape[0]:
            break
        skill = fit(int(k))
        err = polyline_distance(skill.rollout(band=False).path, demo)
        tried.append((int(k), err))
        if best is None or err < best[0]:
            best = (err, skill)
        if err <= tol or time.perf_counter() - t0 > budget_s:
            break
    if best is None:
        raise DataError(f"the demonstration has {demo.shape[0]} samples, too few for any K")
    return (skill if tried[-1][1] <= tol else best[1]), tried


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
    cancel: Callable[[], bool] | None = None,
    gate: Gate = "sigmoid",
    reproduction_tol: float | None = None,
    auto_budget_s: float = 2.0,
    forcing: Literal["gmr", "basis"] = "gmr",
    n_basis: int = 30,
    ridge: float = 1e-8,
) -> DmpGmrSkill:
    """Learn a DMP+GMR skill from several demonstrations (Li et al. 2021; module docstring).

    Parameters
    ----------
    demos : sequence of array_like, each (n_i, D)
        Demonstrations, e.g. floor paths in metres (D = 2); n_i ≥ 3, lengths may differ.
    n_components : int or "auto"
        K for the GMM over [s, f]; "auto" picks it by leave-one-demo-out held-out likelihood
        (:func:`select_n_components` over ``candidates``; needs ≥ 2 demos).
    dt : float or None
        Common sample period in seconds (uniform clock). One of ``dt`` and ``times`` is
        required: with both None the fit raises :class:`~studio.errors.ConfigError`
        (``times`` wins when both are given).
    times : sequence of array_like, each (n_i,), or None
        Per-demo time stamps in seconds, strictly increasing (instead of ``dt``).
    stiffness, damping, alpha : float
        DMP gains Gᵖ, Gᵛ (default 2√Gᵖ, critical) and phase decay α_v.
    scaling : {"invariant", "paper", "none"}
        Forcing-term generalisation (:mod:`studio.learn.dmp`).
    smoothing : float
        Savitzky–Golay window for each demo's derivatives, as a fraction of its duration (0 =
        plain finite differences; :func:`studio.learn.dmp.demo_derivatives`).
    covariance : {"exact", "paper"}
        GMR output covariance for the band.
    candidates : iterable of int
        K values tried when ``n_components="auto"``.
    seed, reg, tol, max_iter, init
        EM settings (:func:`studio.learn.fit_gmm`).
    cancel : callable, optional
        Asked before every EM iteration (of the choice of K too); True stops the fit with
        :class:`~studio.errors.RunCancelled`.
    gate : {"sigmoid", "exponential"}
        The canonical system's gate on the forcing term (:func:`studio.learn.dmp.gate`):
        Kulvicius et al.'s sigmoid (default) keeps the forcing term's authority to the end;
        the exponential phase v = exp(−α_v s) of Li et al. is the paper's.
    reproduction_tol : float, optional
        One demonstration with ``n_components="auto"``: K is the smallest of
        :data:`SINGLE_DEMO_CANDIDATES` whose path is within this distance (units of the demo) of
        the demonstration (:func:`_single_demo_k`); default 0.1 % of its length (1.5 cm on a
        15 m walk).
    auto_budget_s : float
        Time budget of that search, seconds (the best K seen when it runs out).
    forcing : {"gmr", "basis"}
        ``"gmr"``: the forcing term is a GMR over a GMM fitted by EM (Li et al. 2021).
        ``"basis"``: the classic DMP forcing term (Ijspeert et al. 2013), ``n_basis`` normalised
        Gaussian basis functions of normalised time with weights by ridge regression on all
        demonstrations' targets; stored as the equivalent mixture (:func:`_basis_mixture`), so
        rollout, band and serialisation are those of the GMR skill. ``n_components`` is then
        ignored. :func:`fit_dmp_skill` is this with a DMP's arguments.
    n_basis : int
        Basis functions for ``forcing="basis"`` (≥ 1).
    ridge : float
        Relative ridge λ ≥ 0 for ``forcing="basis"`` (as :func:`studio.learn.fit_dmp`).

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
    if covariance not in ("exact", "paper"):
        raise ConfigError(f"covariance must be 'exact' or 'paper', got {covariance!r}")
    if not (math.isfinite(smoothing) and 0 <= smoothing <= 1):
        raise ConfigError(f"smoothing must be a fraction in [0, 1], got {smoothing}")
    if gate not in ("sigmoid", "exponential"):
        raise ConfigError(f"gate must be 'sigmoid' or 'exponential', got {gate!r}")
    if forcing not in ("gmr", "basis"):
        raise ConfigError(f"forcing must be 'gmr' or 'basis', got {forcing!r}")
    if forcing == "basis" and (
        isinstance(n_basis, bool) or not isinstance(n_basis, int | np.integer) or n_basis < 1
    ):
        raise ConfigError(f"n_basis must be an integer >= 1, got {n_basis!r}")
    if not (math.isfinite(ridge) and ridge >= 0):
        raise ConfigError(f"ridge must be >= 0, got {ridge}")
    if forcing == "gmr" and n_components == "auto" and len(data) == 1:
        t1, y1 = data[0]
        length = float(np.sum(np.linalg.norm(np.diff(y1, axis=0), axis=1)))
        tol_ = 1e-3 * length if reproduction_tol is None else float(reproduction_tol)

        def fit_k(k: int) -> DmpGmrSkill:
            return fit_dmp_gmr(
                [y1],
                k,
                times=[t1],
                stiffness=Gp,
                damping=Gv,
                alpha=alpha,
                scaling=scaling,
                smoothing=smoothing,
                covariance=covariance,
                seed=seed,
                reg=reg,
                tol=tol,
                max_iter=max_iter,
                init=init,
                cancel=cancel,
                gate=gate,
            )

        return _single_demo_k(fit_k, y1, SINGLE_DEMO_CANDIDATES, tol_, auto_budget_s)[0]
    # each demo's derivatives once: the forcing targets (as forcing_targets), the start
    # velocity and the end speed all come from them
    derivs = [demo_derivatives(t, y, smoothing=smoothing) for t, y in data]
    targets = [(s, ddc - Gp * (c[-1] - c) + Gv * dc, c) for s, c, dc, ddc in derivs]
    starts = np.array([c[0] for _, _, c in targets])
    goals = np.array([c[-1] for _, _, c in targets])
    d_ref = (goals - starts).mean(axis=0)
    reaches = np.array([reach(c) for _, _, c in targets])
    # each demo's own frame weight: a loop demo (goal near its start) is only translated
    weights = [
        frame_weight(d_i, r_i) if scaling == "invariant" else 1.0
        for d_i, r_i in zip(goals - starts, reaches, strict=True)
    ]
    speeds = [np.linalg.norm(dc, axis=1) for _, _, dc, _ in derivs]
    ends_at_rest = bool(np.mean([v[-1] for v in speeds]) < 0.1 * np.mean([v.max() for v in speeds]))
    parts, v_starts = [], []
    for (s, F, _), dv, d_i, w_i in zip(targets, derivs, goals - starts, weights, strict=True):
        S_i = similarity(d_i, d_ref, scaling, weight=w_i)
        f = (F @ S_i.T) / gate_fn(s, gate, alpha)[:, None]
        parts.append(np.column_stack([s, f]))
        v_starts.append(S_i @ dv[2][0])  # per unit s
    kw: dict[str, object] = {"seed": seed, "reg": reg, "tol": tol, "max_iter": max_iter}
    kw["init"] = init
    kw["cancel"] = cancel
    if forcing == "basis":
        model, selection = _basis_mixture(parts, int(n_basis), ridge, reg), None
    else:
        model, selection = _fit_mixture(parts, n_components, candidates, kw)
    D = starts.shape[1]
    start_ref = starts.mean(axis=0)
    band_demos = []
    for (t, y), (_, _, c), d_i, w_i in zip(data, targets, goals - starts, weights, strict=True):
        S_i = similarity(d_i, d_ref, scaling, weight=w_i)
        s_raw = (t - t[0]) / (t[-1] - t[0])
        band_demos.append((s_raw, start_ref + (y - c[0]) @ S_i.T, c[0]))
    skill = DmpGmrSkill(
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
        band_lines=np.zeros((model.n_components, 2, D)),
        band_covariances=np.zeros((model.n_components, D, D)),
        selection=selection,
        gate=gate,
        ends_at_rest=ends_at_rest,
        extent=float(reaches.mean()),
        start_velocity=np.mean(v_starts, axis=0) / float(np.mean([t[-1] - t[0] for t, _ in data])),
    )
    lines, covs = _band_model(skill, band_demos, reg)
    return dataclasses.replace(skill, band_lines=lines, band_covariances=covs)


def _basis_mixture(
    parts: list[FloatArray], n_basis: int, ridge: float, reg: float
) -> GaussianMixture:
    """The classic DMP forcing term f(s) = Σ_i h_i(s) w_i as a mixture over [s, f].

    Ijspeert, Nakanishi, Hoffmann, Pastor and Schaal, "Dynamical movement primitives: learning
    attractor models for motor behaviors", Neural Computation 25(2) (2013): N Gaussian basis
    functions ψ_i(s) = exp(−(s − c_i)²/(2σ²)), centres equally spaced on s ∈ [0, 1], σ their
    spacing, normalised h_i = ψ_i / Σ_j ψ_j; weights by ridge regression on the pooled rows
    [s, f] of all demonstrations, min Σ_n ‖h(s_n)ᵀW − f_n‖² + λ‖W‖², λ = ridge · tr(HᵀH)/N.
    (Here the basis lives in normalised time, not in the phase: with the gate dividing the
    targets the two are the same model, and time spacing is what equally spaced phase centres
    approximate.)

    GMR over a mixture with equal priors, means [c_i, w_i], covariances blockdiag(σ², Σ_i) gives
    exactly Σ_i h_i(s) w_i (the gating h_i ∝ N(s; c_i, σ²) is the normalised basis, and with
    Σ_sf = 0 each component's conditional mean is the constant w_i); Σ_i, the residual
    covariance weighted by h_i (+ reg·I), gives the GMR its forcing covariance.
    """
    X = np.concatenate(parts, axis=0)
    s, F = X[:, 0], X[:, 1:]
    D = F.shape[1]
    if n_basis == 1:
        c, sigma2 = np.array([0.5]), 1.0
    else:
        c = np.linspace(0.0, 1.0, n_basis)
        sigma2 = (1.0 / (n_basis - 1)) ** 2
    a = -((s[:, None] - c[None, :]) ** 2) / (2.0 * sigma2)
    H = np.exp(a - a.max(axis=1, keepdims=True))
    H /= H.sum(axis=1, keepdims=True)
    G = H.T @ H
    lam = ridge * np.trace(G) / G.shape[0]
    W = np.linalg.solve(G + max(lam, 1e-12 * np.trace(G) / G.shape[0]) * np.eye(n_basis), H.T @ F)
    r = F - H @ W
    wsum = np.maximum(H.sum(axis=0), 1e-300)
    Sig = np.einsum("ni,nd,ne->ide", H, r, r) / wsum[:, None, None] + reg * np.eye(D)
    covs = np.zeros((n_basis, D + 1, D + 1))
    covs[:, 0, 0] = sigma2
    covs[:, 1:, 1:] = 0.5 * (Sig + np.swapaxes(Sig, 1, 2))
    # a basis function with no data near it keeps its weight's covariance defined
    covs[:, 1:, 1:] += 1e-12 * max(float(np.mean(np.var(F, axis=0))), 1e-300) * np.eye(D)
    return GaussianMixture(
        priors=np.full(n_basis, 1.0 / n_basis),
        means=np.column_stack([c, W]),
        covariances=covs,
    )


def fit_dmp_skill(
    demos: Sequence[ArrayLike],
    n_basis: int = 30,
    *,
    dt: float | None = None,
    times: Sequence[ArrayLike] | None = None,
    stiffness: float = DEFAULT_STIFFNESS,
    damping: float | None = None,
    alpha: float = DEFAULT_ALPHA,
    scaling: Scaling = "invariant",
    smoothing: float = DEFAULT_SMOOTHING,
    gate: Gate = "sigmoid",
    ridge: float = 1e-8,
    reg: float = 1e-6,
) -> DmpGmrSkill:
    """A classic DMP (Ijspeert et al. 2013) from one or more demonstrations, ``n_basis`` basis
    functions; the same skill object as :func:`fit_dmp_gmr` (``forcing="basis"``), so it rolls
    out to a new start and goal, with the band of the demonstrations, in the same way."""
    return fit_dmp_gmr(
        demos,
        1,
        dt=dt,
        times=times,
        stiffness=stiffness,
        damping=damping,
        alpha=alpha,
        scaling=scaling,
        smoothing=smoothing,
        gate=gate,
        reg=reg,
        forcing="basis",
        n_basis=n_basis,
        ridge=ridge,
    )


def _band_model(
    skill: DmpGmrSkill, demos: list[tuple[FloatArray, FloatArray, FloatArray]], reg: float
) -> tuple[FloatArray, FloatArray]:
    """Fit the band model (lines (K, 2, D), covariances (K, D, D)) on the demos' deviations.

    ``demos``: per demo (s (n_i,), raw points (n_i, D) mapped into the reference frame,
    smoothed start (D,)). The deviation e = y − C_ref(s), C_ref the default rollout from the
    skill's start to its goal (sampled at 1/1000 of τ and linearly interpolated at each s). For
    component k, with responsibilities h_k(s_n) of the forcing GMM (fixed: no EM), the line
    minimises Σ_n h_nk ‖e_n − a − b (s_n − μ_s,k)‖² and Σ_e,k = Σ_n h_nk r_n r_nᵀ / Σ_n h_nk
    + reg·I, r_n the residual: the e-block of a GMM over [s, e] whose components in s are the
    forcing GMM's, fitted by one M-step.
    """
    ref = skill.rollout(tau=1.0, dt=1e-3, band=False)
    rows_s, rows_e = [], []
    for s, y, _ in demos:
        path = np.column_stack([np.interp(s, ref.t, ref.position[:, j]) for j in range(y.shape[1])])
        rows_s.append(s)
        rows_e.append(y - path)
    s = np.concatenate(rows_s)
    e = np.concatenate(rows_e)
    h = skill.gating(s)  # (N, K)
    x = s[:, None] - skill.gmm.means[None, :, 0]
    s0, s1, s2 = h.sum(0), (h * x).sum(0), (h * x * x).sum(0)
    y0, y1 = h.T @ e, (h * x).T @ e  # (K, D)
    det = s0 * s2 - s1 * s1
    ok = det > 1e-12 * np.maximum(s0 * s2, 1e-300)
    a = np.where(
        ok[:, None], (s2[:, None] * y0 - s1[:, None] * y1) / np.where(ok, det, 1)[:, None], 0
    )
    b = np.where(
        ok[:, None], (s0[:, None] * y1 - s1[:, None] * y0) / np.where(ok, det, 1)[:, None], 0
    )
    a = np.where(ok[:, None], a, y0 / np.maximum(s0, 1e-300)[:, None])
    r = e[:, None, :] - a[None] - x[:, :, None] * b[None]  # (N, K, D)
    hr = r * h[:, :, None]
    cov = np.einsum("nkd,nke->kde", hr, r) / np.maximum(s0, 1e-300)[:, None, None]
    cov += reg * np.eye(e.shape[1])
    return np.stack([a, b], axis=1), 0.5 * (cov + np.swapaxes(cov, 1, 2))


@dataclass(frozen=True)
class TrajectoryGmr:
    """GMM over [time, position] and GMR over time (the arm paper): a mean trajectory with its tube.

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
    covariance : {"exact", "paper"}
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

    def to_arrays(self) -> ArrayDict:
        """The model as plain arrays, floats and strings (no pickle); see :meth:`from_arrays`.

        Keys: ``format`` ("TrajectoryGmr"), ``version``, ``gmm.*`` (as for
        :meth:`DmpGmrSkill.to_arrays`, over [s, z_1 … z_q]), ``duration`` (s),
        ``normalised_time`` (1.0/0.0), ``covariance``, ``training.rows``/``training.lengths``,
        ``pca.mean`` (D,), ``pca.components`` (q, D), ``pca.explained_variance`` (q,),
        ``pca.explained_variance_ratio`` (q,) when a PCA was used, and ``selection.*``.
        """
        out: ArrayDict = {"format": "TrajectoryGmr", "version": _FORMAT_VERSION}
        out.update(_gmm_arrays(self.gmm, "gmm."))
        out["duration"] = float(self.duration)
        out["normalised_time"] = float(self.normalised_time)
        out["covariance"] = str(self.covariance)
        out.update(_rows_arrays(self.training_data, "training."))
        if self.pca is not None:
            out["pca.mean"] = np.array(self.pca.mean)
            out["pca.components"] = np.array(self.pca.components)
            out["pca.explained_variance"] = np.array(self.pca.explained_variance)
            out["pca.explained_variance_ratio"] = np.array(self.pca.explained_variance_ratio)
        out.update(_selection_arrays(self.selection))
        return out

    @classmethod
    def from_arrays(cls, d: dict[str, object]) -> TrajectoryGmr:
        """Rebuild from :meth:`to_arrays` output (exact round trip); :class:`DataError` naming
        the field on a missing key, wrong shape, non-finite value or bad covariance."""
        kind = "TrajectoryGmr"
        _check_format(d, kind)
        gmm = _gmm_from(d, "gmm.", kind)
        q = gmm.n_dims - 1
        if q < 1:
            raise DataError(f"{kind} field 'gmm.means' must have at least 2 columns [s, y]")
        pca = None
        if "pca.components" in d or "pca.mean" in d:
            W = _array(d, "pca.components", kind=kind, ndim=2, shape=(q, None))
            pca = PCA(
                mean=_array(d, "pca.mean", kind=kind, ndim=1, shape=(W.shape[1],)),
                components=W,
                explained_variance=_array(
                    d, "pca.explained_variance", kind=kind, ndim=1, shape=(q,)
                ),
                explained_variance_ratio=_array(
                    d, "pca.explained_variance_ratio", kind=kind, ndim=1, shape=(q,)
                ),
            )
        return cls(
            gmm=gmm,
            pca=pca,
            duration=_scalar(d, "duration", kind=kind),
            normalised_time=bool(_scalar(d, "normalised_time", kind=kind, positive=False)),
            covariance=_choice(d, "covariance", ("exact", "paper"), kind=kind),  # type: ignore[arg-type]
            training_data=_rows_from(d, "training.", q + 1, kind),
            selection=_selection_from(d, kind),
        )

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

    # -- the skill interface of DmpGmrSkill (what the pipeline plans with) ----------------------
    def _mean_at(self, s: ArrayLike) -> FloatArray:
        return self.predict(np.asarray(s, dtype=np.float64).reshape(-1))[0]

    @property
    def start(self) -> FloatArray:
        """The GMR mean at s = 0 (the demonstrations' typical start)."""
        return self._mean_at([0.0])[0]

    @property
    def goal(self) -> FloatArray:
        """The GMR mean at s = 1 (the demonstrations' typical end)."""
        return self._mean_at([1.0])[0]

    @property
    def dt(self) -> float:
        """The demonstrations' mean sample period, seconds."""
        n = np.mean([p.shape[0] for p in self.training_data])
        return float(self.duration / max(n - 1.0, 1.0))

    @property
    def extent(self) -> float:
        """The mean trajectory's reach (largest distance from its start)."""
        return reach(self._mean_at(np.linspace(0.0, 1.0, 201)))

    @property
    def frame_weight(self) -> float:
        """λ of the shape-keeping map (:func:`studio.learn.dmp.frame_weight`)."""
        return frame_weight(self.goal - self.start, self.extent)

    def gating(self, s: ArrayLike) -> FloatArray:
        """GMR weights h_k(s) of the components at normalised times s (M,): (M, K)."""
        x = np.asarray(s, dtype=np.float64).reshape(-1, 1)
        return self.gmm.marginal([0]).responsibilities(x)

    def rollout(
        self,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        tau: float | None = None,
        dt: float | None = None,
        *,
        t_end: float | None = None,
        band: bool = True,
        goal_window: float = DEFAULT_GOAL_WINDOW,
    ) -> Rollout:
        """The GMR mean trajectory carried to ``start`` and ``goal``, with its covariance.

        C(t) = C₀ + S (m(s) − m(0)) + σ(s) r, s = clip(t/τ, 0, 1): m the GMR mean, S the
        shape-keeping similarity S_λ(m(1) − m(0) → g − C₀) of the DMP+GMR skill (same frame
        rule: translation only for loops), r the residual between the goal and that path's last
        sample (small in the start→goal frame), blended in by a smoothstep σ over the last
        ``goal_window`` of the movement, so the path ends on g; covariance S Σ(s) Sᵀ.
        Velocities and accelerations are finite differences of the samples; ``force`` is zero
        (there is no dynamical system). Needs normalised time.
        """
        if not self.normalised_time:
            raise ConfigError("a rollout needs a model over normalised time (normalise_time=True)")
        m0, m1 = self.start, self.goal
        C0 = _point(start, m0, "start")
        g = _point(goal, m1, "goal")
        tau_ = self.duration if tau is None else float(tau)
        dt_ = self.dt if dt is None else float(dt)
        if not (math.isfinite(goal_window) and 0 < goal_window <= 1):
            raise ConfigError(f"goal_window must be a fraction in (0, 1], got {goal_window}")
        t, _ = _time_grid(tau_, dt_, t_end)
        s = np.clip(t / tau_, 0.0, 1.0)
        mean, cov = self.predict(s)
        S = similarity(m1 - m0, g - C0, "invariant", weight=self.frame_weight)
        path = C0 + (mean - m0) @ S.T
        # the residual at the last sample (at or before τ, or τ itself when t_end ≥ τ)
        r = g - path[-1]
        x = np.clip((s - (s[-1] - goal_window)) / goal_window, 0.0, 1.0)
        path = path + (x * x * (3.0 - 2.0 * x))[:, None] * r
        edge = 2 if len(t) >= 3 else 1
        vel = np.gradient(path, t, axis=0, edge_order=edge) if len(t) > 1 else np.zeros_like(path)
        acc = np.gradient(vel, t, axis=0, edge_order=edge) if len(t) > 1 else np.zeros_like(path)
        return Rollout(
            t=t,
            position=path,
            velocity=vel,
            acceleration=acc,
            force=np.zeros_like(path),
            covariance=(S @ cov @ S.T) if band else None,
        )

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
    """Learn a GMM over [time, position] and return the GMR trajectory model (the arm paper).

    Parameters
    ----------
    demos : sequence of array_like, each (n_i, D)
        Demonstrations: 2-D floor paths (metres) or 7-D joint angles (radians), any D ≥ 1.
    n_components : int or "auto"
        K (the arm paper uses 3 to 5); "auto" as in :func:`fit_dmp_gmr`.
    dt, times
        Clock: common sample period (s) or per-demo time stamps (s); one of them is required
        (both None raises :class:`~studio.errors.ConfigError`).
    pca : int, float or None
        Reduce the positions by PCA first: q components, or the variance fraction to keep;
        predictions are projected back.
    normalise_time : bool
        Use s = (t − t₀)/T_i ∈ [0, 1] per demo (aligns demos of different durations) instead of
        seconds.
    covariance : {"exact", "paper"}
    candidates, seed, reg, tol, max_iter, init
        As in :func:`fit_dmp_gmr`.

    Returns
    -------
    TrajectoryGmr
    """
    data = _demos(demos, dt, times)
    if covariance not in ("exact", "paper"):
        raise ConfigError(f"covariance must be 'exact' or 'paper', got {covariance!r}")
    if n_components == "auto" and len(data) == 1 and normalise_time:
        # one demonstration: the smallest K that reproduces it (as for fit_dmp_gmr)
        t1, y1 = data[0]
        tol_ = 1e-3 * float(np.sum(np.linalg.norm(np.diff(y1, axis=0), axis=1)))

        def fit_k(k: int) -> TrajectoryGmr:
            return fit_trajectory_gmr(
                [y1], k, times=[t1], pca=pca, covariance=covariance, seed=seed, reg=reg,
                tol=tol, max_iter=max_iter, init=init,
            )  # fmt: skip

        return _single_demo_k(fit_k, y1, SINGLE_DEMO_CANDIDATES, tol_, 2.0)[0]  # type: ignore[arg-type,return-value]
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
