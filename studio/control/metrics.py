"""Tracking metrics: signed lateral distance to the path, heading error, summaries."""

from __future__ import annotations

import numpy as np


def wrap(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [−π, π)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def lateral_to_path(
    xy: np.ndarray,
    path_xy: np.ndarray,
    path_s: np.ndarray,
    s_hint: np.ndarray,
    *,
    window_m: float = 1.5,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance of points to a polyline, searched near a hint of arc length.

    Parameters
    ----------
    xy
        Shape (K, 2), points [m].
    path_xy, path_s
        Shapes (M, 2), (M,): the polyline and its arc length [m].
    s_hint
        Shape (K,), arc length near which each point's foot is searched [m] (the reference's
        progress); a window keeps a C-shape's far side from being taken as the nearest.
    window_m
        Half-width of the search window [m]: 1.5 m lets a controller fall 1.5 m behind the time
        reference and still be measured against the right stretch of a C-shape of radius
        1.5 m (whose other side is 4.7 m of arc away).

    Returns
    -------
    lateral
        Shape (K,), signed distance [m], positive to the left of the direction of travel.
    tangent_heading
        Shape (K,), heading of the path at the foot point [rad].
    s_foot
        Shape (K,), arc length of the foot point [m].
    """
    seg_a = path_xy[:-1]
    seg_d = np.diff(path_xy, axis=0)
    seg_len2 = np.maximum(np.einsum("ij,ij->i", seg_d, seg_d), 1e-18)
    seg_heading = np.arctan2(seg_d[:, 1], seg_d[:, 0])
    ds = float(np.median(np.diff(path_s)))
    w = int(np.ceil(window_m / ds))
    idx = np.clip(np.searchsorted(path_s, s_hint) - 1, 0, seg_a.shape[0] - 1)
    offs = np.arange(-w, w + 1)
    lat = np.empty(xy.shape[0])
    th = np.empty(xy.shape[0])
    sf = np.empty(xy.shape[0])
    chunk = 512
    for c0 in range(0, xy.shape[0], chunk):
        c1 = min(c0 + chunk, xy.shape[0])
        cand = np.clip(idx[c0:c1, None] + offs[None, :], 0, seg_a.shape[0] - 1)
        a = seg_a[cand]
        d = seg_d[cand]
        rel = xy[c0:c1, None, :] - a
        u = np.clip(np.einsum("kjc,kjc->kj", rel, d) / seg_len2[cand], 0.0, 1.0)
        foot = a + u[..., None] * d
        dist2 = np.sum((xy[c0:c1, None, :] - foot) ** 2, axis=-1)
        j = np.argmin(dist2, axis=1)
        r = np.arange(c1 - c0)
        best = cand[r, j]
        rel_b = rel[r, j]
        d_b = d[r, j]
        cross = d_b[:, 0] * rel_b[:, 1] - d_b[:, 1] * rel_b[:, 0]
        lat[c0:c1] = np.sign(cross) * np.sqrt(dist2[r, j])
        th[c0:c1] = seg_heading[best]
        sf[c0:c1] = path_s[best] + u[r, j] * np.sqrt(seg_len2[best])
    return lat, th, sf


def recovery_time(t: np.ndarray, lateral: np.ndarray, *, tol: float = 0.01) -> float:
    """First time after which |lateral| stays below ``tol`` [s] (inf if it never does)."""
    bad = np.flatnonzero(np.abs(lateral) >= tol)
    if bad.size == 0:
        return 0.0
    if bad[-1] == lateral.shape[0] - 1:
        return float("inf")
    return float(t[bad[-1] + 1])


def overshoot(lateral: np.ndarray) -> float:
    """Largest lateral error on the far side of the path after the first crossing [m].

    The side is that of the initial error; 0 when the path is never crossed.
    """
    side = np.sign(lateral[0]) if lateral[0] != 0 else 1.0
    crossed = np.flatnonzero(np.sign(lateral) == -side)
    if crossed.size == 0:
        return 0.0
    return float(np.max(-side * lateral[crossed[0] :]).clip(min=0.0))


def sign_changes(a: np.ndarray, *, deadband: float = 0.0) -> int:
    """Number of sign changes of ``a`` ignoring values within ±deadband (oscillation count)."""
    s = np.sign(np.where(np.abs(a) > deadband, a, 0.0))
    s = s[s != 0]
    return int(np.count_nonzero(np.diff(s)))
