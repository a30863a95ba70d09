"""Learning core: GMM by EM, GMR, DMPs and the two skills of the two papers; arrays only.

The papers: the mobile-robot paper, J. Li, J. Wang, S. Wang and C. Yang, "Human–robot skill
transmission for mobile robot via learning by demonstration", Neural Computing and Applications
(2021), doi:10.1007/s00521-021-06449-x ("Li et al. 2021": DMP + GMM/GMR of a walked path), and
the arm paper, Ogenyi, Ju and Liu, "An Intuitive Robot Learning from Human Demonstration" (a
Kinect-taught 7-joint Sawyer arm: PCA, then GMM/GMR over time; venue not given in the project
notes). The modules cite their equation numbers. ``scaling="paper"`` and ``covariance="paper"``
select the papers' own forms where the default differs (see ``docs/learning.md``).

Public API (stable)::

    fit_gmm(X, n_components, *, seed=0, reg=1e-6, tol=1e-4, max_iter=200, init="kmeans")
        -> GaussianMixture
    GaussianMixture(priors=..., means=..., covariances=...)
    gmr(model, x, *, in_dims, out_dims, covariance="exact") -> (mean (N, O), cov (N, O, O))
    fit_dmp(demo, *, dt | t, n_basis, stiffness, damping, alpha, scaling) -> DMP
    DMP.rollout(start, goal, tau, dt, *, t_end, start_velocity) -> Rollout
    fit_dmp_gmr(demos, n_components, *, dt | times, stiffness, ...) -> DmpGmrSkill
    DmpGmrSkill.rollout(start, goal, tau, dt, ...) -> Rollout (path, covariance, ...)
    DmpGmrSkill.to_arrays() -> dict;  DmpGmrSkill.from_arrays(d) -> DmpGmrSkill
    fit_dmp_skill(demos, n_basis, *, dt | times, ...) -> DmpGmrSkill   (classic DMP)
    fit_trajectory_gmr(demos, n_components, *, dt | times, pca, ...) -> TrajectoryGmr
    TrajectoryGmr.predict(time) / .rollout(start, goal, tau, dt) -> Rollout
    TrajectoryGmr.to_arrays() -> dict;  TrajectoryGmr.from_arrays(d) -> TrajectoryGmr
    polyline_distance(a, b) -> float;  mean_demonstration(demos, times) -> (n, D);
    on_normalised_time(demo, times, s) -> (M, D)
    select_n_components(data, candidates, *, method="heldout", ...) -> ModelSelection
    fit_pca(X, n_components) -> PCA
    align(demos, times, *, band, iterations, phase) -> Alignment (phase, aligned, maps, ...);
    studio.learn.dtw.dtw(a, b, *, band) -> DtwResult (distance, cost, path)
    (Sakoe and Chiba 1978; the module is not shadowed by the function)

This package imports nothing from the rest of the studio except :mod:`studio.errors`.
See ``docs/learning.md`` for the formulation and every pinned choice.
"""

from studio.learn.dmp import DMP, Rollout, fit_dmp
from studio.learn.dtw import Alignment, DtwResult, align
from studio.learn.gmm import GaussianMixture, fit_gmm
from studio.learn.gmr import gmr
from studio.learn.pca import PCA, fit_pca
from studio.learn.select import ModelSelection, select_n_components
from studio.learn.skills import (
    DmpGmrSkill,
    TrajectoryGmr,
    fit_dmp_gmr,
    fit_dmp_skill,
    fit_trajectory_gmr,
    mean_demonstration,
    on_normalised_time,
    polyline_distance,
)

__all__ = [
    "DMP",
    "PCA",
    "Alignment",
    "DmpGmrSkill",
    "DtwResult",
    "GaussianMixture",
    "ModelSelection",
    "Rollout",
    "TrajectoryGmr",
    "align",
    "fit_dmp",
    "fit_dmp_gmr",
    "fit_dmp_skill",
    "fit_gmm",
    "fit_pca",
    "fit_trajectory_gmr",
    "gmr",
    "mean_demonstration",
    "on_normalised_time",
    "polyline_distance",
    "select_n_components",
]
