"""Dynamic time warping: aligning demonstrations of different timing before learning them.

H. Sakoe and S. Chiba, "Dynamic programming algorithm optimization for spoken word
recognition", IEEE Transactions on Acoustics, Speech, and Signal Processing 26(1), 43–49 (1978):
the symmetric form (their P = 0) with the adjustment window ("Sakoe–Chiba band"). For sequences
a (n, D) and b (m, D) with the local distance d(i, j) = ‖a_i − b_j‖,

    g(i, j) = min( g(i−1, j) + d(i, j),  g(i−1, j−1) + 2 d(i, j),  g(i, j−1) + d(i, j) ),
    g(0, 0) = 2 d(0, 0),   D(a, b) = g(n−1, m−1) / (n + m)

(the diagonal step counts twice, so every path from (0, 0) to (n−1, m−1) has the same total
weight n + m and the normalised distance does not favour one warping over another), over the
cells inside the band |j − i·(m−1)/(n−1)| ≤ r (the diagonal of the rectangle, so sequences of
different lengths keep their ends matched; r at least the slope, so the band stays connected).

Vectorised row by row: with m_j = min(g(i−1, j), g(i−1, j−1) + d(i, j)) the row's recursion
g(i, j) = d(i, j) + min(m_j, g(i, j−1)) unrolls to g(i, j) = S_j + min_{k ≤ j} (m_k − S_{k−1}),
S_j = Σ_{l ≤ j} d(i, l): a prefix sum and a running minimum (``np.minimum.accumulate``), no
Python loop over columns. The path is read back from g in at most n + m steps.

:func:`align` puts several demonstrations on one phase: each is warped onto a reference, the
medoid (the demonstration with the least summed DTW distance to the others), then optionally
refined DBA-style (F. Petitjean, A. Ketterlin and P. Gançarski, "A global averaging method for
dynamic time warping, with applications to clustering", Pattern Recognition 44(3), 678–693,
2011): the reference becomes the mean of the demonstrations aligned to it and they are aligned
again. Arrays only; this module imports nothing from the studio but :mod:`studio.errors`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from studio.errors import ConfigError, DataError

FloatArray = np.ndarray


@dataclass(frozen=True)
class DtwResult:
    """One alignment of a (n, D) with b (m, D).

    ``distance`` the normalised distance g(n−1, m−1)/(n + m) (units of the samples; for joint
    angles rad); ``cost`` g(n−1, m−1) unnormalised; ``path`` (P, 2) int, the matched index pairs
    (i into a, j into b) from (0, 0) to (n−1, m−1), each step +1 in i, j or both.
    """

    distance: float
    cost: float
    path: np.ndarray


def _sequence(x: ArrayLike, name: str) -> FloatArray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise DataError(f"{name} must be a non-empty (n, D) array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DataError(f"{name} contains NaN or infinite values")
    return a


def band_limits(n: int, m: int, band: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The Sakoe–Chiba band: per row i of n, the columns [lo_i, hi_i) of m inside it.

    ``band`` is r as a fraction of the longer sequence (None or ≥ 1: no band); the band is
    |j − i·(m−1)/(n−1)| ≤ r, widened to at least the slope max(m/n, 1) so that it stays
    connected for the three steps.
    """
    if band is not None and not (band > 0 and math.isfinite(band)):
        raise ConfigError(f"DTW band must be a positive fraction or None, got {band}")
    i = np.arange(n)
    if band is None or band >= 1 or n == 1 or m == 1:
        return np.zeros(n, dtype=np.intp), np.full(n, m, dtype=np.intp)
    centre = i * ((m - 1) / (n - 1))
    r = max(band * max(n, m), (m - 1) / (n - 1), 1.0)
    lo = np.clip(np.ceil(centre - r - 1e-9), 0, m - 1).astype(np.intp)
    hi = np.clip(np.floor(centre + r + 1e-9) + 1, 1, m).astype(np.intp)
    lo[0], hi[-1] = 0, m
    return lo, hi


def dtw(a: ArrayLike, b: ArrayLike, *, band: float | None = 0.2) -> DtwResult:
    """Align a (n, D) with b (m, D) (module docstring: Sakoe and Chiba 1978, symmetric, band).

    ``band``: the Sakoe–Chiba window as a fraction of the longer length (None: unconstrained).
    Time O(n·w) with w the band's width; memory O(n·m) for g.
    """
    A, B = _sequence(a, "a"), _sequence(b, "b")
    if A.shape[1] != B.shape[1]:
        raise DataError(
            f"a and b must have the same number of columns, got {A.shape[1]}, {B.shape[1]}"
        )
    n, m = A.shape[0], B.shape[0]
    lo, hi = band_limits(n, m, band)
    width = int(np.max(hi - lo))
    # the local distances inside the band, (n, width), computed a block of rows at a time
    dist = np.empty((n, width))
    offs = np.arange(width)
    block = max(1, 2_000_000 // max(1, width * A.shape[1]))
    for r0 in range(0, n, block):
        r1 = min(n, r0 + block)
        cols = np.minimum(lo[r0:r1, None] + offs, m - 1)
        diff = B[cols] - A[r0:r1, None, :]
        dist[r0:r1] = np.sqrt(np.einsum("rwd,rwd->rw", diff, diff))
    # G[i, j + 1] = g(i, j); G[:, 0] = inf (no column −1); cells outside the band stay inf
    G = np.full((n, m + 1), np.inf)
    prev = np.full(m + 1, np.inf)
    for i in range(n):
        j0, j1 = int(lo[i]), int(hi[i])
        d = dist[i, : j1 - j0]
        diag = prev[j0:j1] + d
        if i == 0:  # g(0, 0) = 2 d(0, 0): a diagonal step from a virtual g(−1, −1) = 0
            diag[0] = d[0]
        S = np.cumsum(d)
        v = np.minimum(prev[j0 + 1 : j1 + 1], diag) - (S - d)  # m_j − S_{j−1}
        np.minimum.accumulate(v, out=v)
        G[i, j0 + 1 : j1 + 1] = S + v
        prev = G[i]
    cost = float(G[n - 1, m])
    if not math.isfinite(cost):  # cannot happen with a connected band; a guard, not a path
        raise DataError("DTW found no path inside the band")
    # read the path back from (n−1, m−1): the predecessor the recursion minimised over
    path = [(n - 1, m - 1)]
    i, j = n - 1, m - 1
    while i > 0 or j > 0:
        if i == 0:
            j -= 1
        elif j == 0:
            i -= 1
        else:
            dij = dist[i, j - lo[i]]
            diag, up, left = G[i - 1, j] + dij, G[i - 1, j + 1], G[i, j]
            if diag <= up and diag <= left:
                i, j = i - 1, j - 1
            elif up <= left:
                i -= 1
            else:
                j -= 1
        path.append((i, j))
    return DtwResult(distance=cost / (n + m), cost=cost, path=np.array(path[::-1], dtype=np.intp))


def warping_map(path: ArrayLike, n: int) -> FloatArray:
    """For each index i = 0…n−1 of the first sequence, the mean index of the second matched to
    it on ``path`` (P, 2): a non-decreasing (n,) map; its ends are the path's ends (0 at 0 and
    m−1 at n−1: the boundary condition matches first with first and last with last, where a
    mean would put the last of a longer final rest before the end)."""
    p = np.asarray(path, dtype=np.intp)
    counts = np.bincount(p[:, 0], minlength=n)
    if p.shape[0] == 0 or np.any(counts == 0):
        raise DataError("the path must visit every index of the first sequence")
    out = np.bincount(p[:, 0], weights=p[:, 1].astype(np.float64), minlength=n) / counts
    out[0], out[-1] = float(p[:, 1].min()), float(p[:, 1].max())
    return out


def _at(y: FloatArray, index: FloatArray) -> FloatArray:
    """y (m, D) linearly interpolated at fractional indices (L,): (L, D)."""
    k = np.clip(np.floor(index).astype(np.intp), 0, len(y) - 1)
    k1 = np.minimum(k + 1, len(y) - 1)
    w = (index - k)[:, None]
    return (1.0 - w) * y[k] + w * y[k1]


@dataclass(frozen=True)
class Alignment:
    """Demonstrations put on one phase by DTW (:func:`align`).

    ``reference`` (L, D) the sequence they were aligned to (the medoid, or its DBA refinement);
    ``medoid`` the index of the demonstration chosen first; ``phase`` (L,) the common phase
    ∈ [0, 1], 0 and 1 at the ends (:func:`align`'s ``phase``); ``maps`` one (L,) fractional index
    per demonstration (where it is at each reference sample); ``aligned`` one (L, D) per
    demonstration (itself at its map, linearly interpolated); ``times`` one (L,) per
    demonstration (its time since its start at its map, s); ``durations`` (N,) s;
    ``distances`` (N,) each one's normalised DTW distance to the final reference.
    """

    reference: FloatArray
    medoid: int
    phase: FloatArray
    maps: tuple[FloatArray, ...]
    aligned: tuple[FloatArray, ...]
    times: tuple[FloatArray, ...]
    durations: FloatArray
    distances: FloatArray

    @property
    def mean_duration(self) -> float:
        return float(np.mean(self.durations))


def medoid(
    demos: Sequence[ArrayLike], *, band: float | None = 0.2
) -> tuple[int, FloatArray, dict[tuple[int, int], DtwResult]]:
    """The demonstration with the least summed DTW distance to the others, the (N, N)
    symmetric matrix of normalised distances, and each pair's result keyed (i, j), i < j."""
    seqs = [_sequence(d, f"demo {k}") for k, d in enumerate(demos)]
    N = len(seqs)
    dist = np.zeros((N, N))
    pairs: dict[tuple[int, int], DtwResult] = {}
    for i in range(N):
        for j in range(i + 1, N):
            res = pairs[i, j] = dtw(seqs[i], seqs[j], band=band)
            dist[i, j] = dist[j, i] = res.distance
    return int(np.argmin(dist.sum(axis=1))), dist, pairs


def align(
    demos: Sequence[ArrayLike],
    times: Sequence[ArrayLike] | None = None,
    *,
    band: float | None = 0.2,
    iterations: int = 1,
    phase: Literal["reference", "mean"] = "reference",
) -> Alignment:
    """Warp every demonstration (n_i, D) onto one reference (module docstring).

    ``times``: each demonstration's time stamps (n_i,) s (default: sample indices); they need not
    be even (dropped frames). ``iterations``: DBA refinements after the medoid (0: the medoid
    itself is the reference). One demonstration is its own alignment. ``phase``:

    - ``"reference"`` (default): the reference's own clock, s_j = (t_k0[j] − t_k0[0]) / T_k0
      (the medoid's time stamps; a DBA average keeps the medoid's grid): strictly increasing,
      and t = s · mean duration plays the motion at the medoid's pace stretched to the mean
      duration;
    - ``"mean"``: s_j = mean_i τ_i(j) / mean_i T_i, the demonstrations' mean time at each
      reference sample. It averages the tempo, but the many-to-one stretches DTW makes where
      a motion is slow (a minimum-jerk reach starts like a rest) shorten the mean reach below
      every demonstration's, and the reproduction can then be too fast for the robot.
    """
    seqs = [_sequence(d, f"demo {k}") for k, d in enumerate(demos)]
    if not seqs:
        raise DataError("align needs at least one demonstration")
    if len({s.shape[1] for s in seqs}) != 1:
        raise DataError("all demonstrations must have the same number of columns")
    if phase not in ("reference", "mean"):
        raise ConfigError(f"DTW phase must be 'reference' or 'mean', got {phase!r}")
    if iterations < 0:
        raise ConfigError(f"DTW iterations must be >= 0, got {iterations}")
    if times is None:
        ts = [np.arange(len(s), dtype=np.float64) for s in seqs]
    else:
        ts = [np.asarray(t, dtype=np.float64).reshape(-1) for t in times]
        if len(ts) != len(seqs):
            raise DataError(f"got {len(seqs)} demonstrations but {len(ts)} time arrays")
    for k, (s, t) in enumerate(zip(seqs, ts, strict=True)):
        if t.shape != (len(s),) or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise DataError(f"demo {k}: times must be ({len(s)},) finite and strictly increasing")
    k0, _, pairs = medoid(seqs, band=band) if len(seqs) > 2 else (0, None, {})
    ref = seqs[k0]
    L = len(ref)
    for it in range(iterations + 1):
        maps = []
        dists = []
        for k, s in enumerate(seqs):
            if it == 0 and k == k0:
                maps.append(np.arange(L, dtype=np.float64))
                dists.append(0.0)
                continue
            if it == 0 and (min(k, k0), max(k, k0)) in pairs:  # the medoid's pairs, reused
                res = pairs[min(k, k0), max(k, k0)]
                path = res.path if k0 < k else res.path[:, ::-1]
            else:
                res = dtw(ref, s, band=band)
                path = res.path
            maps.append(warping_map(path, L))
            dists.append(res.distance)
        aligned = [_at(s, mp) for s, mp in zip(seqs, maps, strict=True)]
        if it < iterations:
            ref = np.mean(aligned, axis=0)  # DBA: each reference sample the mean of its matches
    tau = [np.interp(mp, np.arange(len(t)), t - t[0]) for mp, t in zip(maps, ts, strict=True)]
    durations = np.array([t[-1] - t[0] for t in ts])
    mean_T = float(np.mean(durations))
    if phase == "mean":
        s = np.mean(tau, axis=0) / mean_T if mean_T > 0 else np.linspace(0.0, 1.0, L)
    else:  # the reference's clock: the medoid's time stamps (a DBA average keeps its grid)
        s = (ts[k0] - ts[k0][0]) / (durations[k0] if durations[k0] > 0 else 1.0)
    s = np.clip(s, 0.0, 1.0)
    s[0], s[-1] = 0.0, 1.0
    return Alignment(
        reference=np.asarray(ref, dtype=np.float64),
        medoid=k0,
        phase=s,
        maps=tuple(maps),
        aligned=tuple(aligned),
        times=tuple(tau),
        durations=durations,
        distances=np.asarray(dists, dtype=np.float64),
    )
