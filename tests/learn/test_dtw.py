"""DTW (Sakoe and Chiba 1978): the row-vectorised recursion against the textbook double loop,
the band, the path, warps recovered, and aligning several demonstrations onto one phase."""

from __future__ import annotations

import time

import numpy as np
import pytest

from studio.errors import ConfigError, DataError
from studio.learn import align
from studio.learn.dtw import band_limits, dtw, medoid, warping_map


def _naive(a: np.ndarray, b: np.ndarray, band: float | None) -> float:
    """The symmetric recursion cell by cell (diagonal step weight 2), inside the same band."""
    n, m = len(a), len(b)
    lo, hi = band_limits(n, m, band)
    g = np.full((n, m), np.inf)
    for i in range(n):
        for j in range(lo[i], hi[i]):
            d = float(np.linalg.norm(a[i] - b[j]))
            if i == 0 and j == 0:
                g[i, j] = 2 * d
                continue
            c = []
            if i > 0:
                c.append(g[i - 1, j] + d)
            if j > 0:
                c.append(g[i, j - 1] + d)
            if i > 0 and j > 0:
                c.append(g[i - 1, j - 1] + 2 * d)
            g[i, j] = min(c)
    return float(g[-1, -1])


def _path_cost(a: np.ndarray, b: np.ndarray, path: np.ndarray) -> float:
    d = np.linalg.norm(a[path[:, 0]] - b[path[:, 1]], axis=1)
    steps = np.diff(path, axis=0).sum(axis=1)
    return float(2 * d[0] + np.sum(np.where(steps == 2, 2, 1) * d[1:]))


@pytest.mark.parametrize("band", [None, 0.1, 0.3])
def test_the_row_vectorised_recursion_is_the_textbook_one(band: float | None) -> None:
    rng = np.random.default_rng(1)
    for _ in range(12):
        n, m = (int(x) for x in rng.integers(1, 30, 2))
        a, b = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
        res = dtw(a, b, band=band)
        expected = _naive(a, b, band)
        assert res.cost == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert res.distance == pytest.approx(expected / (n + m))
        # the path: (0, 0) to (n-1, m-1), steps of +1 in i, j or both, inside the band, and its
        # weighted cost is the optimum
        p = res.path
        assert tuple(p[0]) == (0, 0) and tuple(p[-1]) == (n - 1, m - 1)
        steps = np.diff(p, axis=0)
        assert np.all((steps >= 0) & (steps <= 1)) and np.all(steps.sum(axis=1) >= 1)
        lo, hi = band_limits(n, m, band)
        assert np.all((p[:, 1] >= lo[p[:, 0]]) & (p[:, 1] < hi[p[:, 0]]))
        assert _path_cost(a, b, p) == pytest.approx(res.cost, rel=1e-12, abs=1e-12)


def test_identical_sequences_match_on_the_diagonal_at_zero_distance() -> None:
    a = np.sin(np.linspace(0, 6, 50))[:, None] * [1.0, 2.0]
    res = dtw(a, a)
    assert res.distance == 0.0
    np.testing.assert_array_equal(res.path, np.column_stack([np.arange(50), np.arange(50)]))


def test_a_time_warped_copy_is_recovered() -> None:
    # b(u) = a(w(u)) with a smooth monotone warp w: the path maps b's samples back onto w
    s = np.linspace(0.0, 1.0, 200)
    curve = np.column_stack([np.sin(2 * np.pi * s), np.cos(3 * np.pi * s), s**2])
    u = np.linspace(0.0, 1.0, 260)
    w = u + 0.08 * np.sin(2 * np.pi * u)  # ahead by up to 8 %, then behind; dw/du >= 0.5
    b = np.column_stack([np.interp(w, s, curve[:, j]) for j in range(3)])
    res = dtw(b, curve, band=0.2)
    mapped = warping_map(res.path, len(u)) / (len(s) - 1)  # b's samples → a's normalised time
    assert np.max(np.abs(mapped - w)) < 0.02
    assert res.distance < 0.01
    # against the same copy on normalised time the samples differ by far more
    on_u = np.column_stack([np.interp(u, s, c) for c in curve.T])
    assert np.mean(np.linalg.norm(b - on_u, axis=1)) > 0.05


def test_the_band_constrains_the_warp() -> None:
    # a 30 % shift cannot be followed inside a 10 % band: the banded cost is higher
    s = np.linspace(0.0, 1.0, 100)
    a = np.exp(-(((s - 0.3) / 0.05) ** 2))[:, None]
    b = np.exp(-(((s - 0.6) / 0.05) ** 2))[:, None]
    free, banded = dtw(a, b, band=None), dtw(a, b, band=0.1)
    assert free.distance < 0.01 < banded.distance
    for n, m in [(5, 40), (40, 5), (17, 17), (1, 9), (9, 1)]:  # always a connected band
        lo, hi = band_limits(n, m, 0.05)
        assert lo[0] == 0 and hi[-1] == m and np.all(lo < hi)
        assert np.all(lo[1:] <= hi[:-1]) and np.all(np.diff(lo) >= 0)
        dtw(np.zeros((n, 1)), np.ones((m, 1)), band=0.05)


def test_bad_input_is_refused_in_one_line() -> None:
    with pytest.raises(DataError, match="same number of columns"):
        dtw(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(DataError, match="NaN"):
        dtw(np.array([[0.0], [np.nan]]), np.zeros((3, 1)))
    with pytest.raises(ConfigError, match="band"):
        dtw(np.zeros((3, 1)), np.zeros((3, 1)), band=-0.1)
    with pytest.raises(DataError, match="strictly increasing"):
        align([np.zeros((3, 1)), np.zeros((3, 1))], [np.array([0.0, 1.0, 1.0]), np.arange(3.0)])
    with pytest.raises(ConfigError, match="iterations"):
        align([np.zeros((3, 1))], iterations=-1)


def _take(rng: np.random.Generator, rest0: float, reach: float, hold: float) -> tuple:
    """A rest, a reach, a hold, a return, a rest: phases of the given lengths [s], at 30 Hz."""
    spans = [rest0, reach, hold, reach, 0.6]
    edges = np.cumsum([0.0, *spans])
    t = np.arange(0.0, edges[-1], 1 / 30)

    def mj(x: np.ndarray) -> np.ndarray:
        x = np.clip(x, 0, 1)
        return x**3 * (10 - 15 * x + 6 * x**2)

    s = mj((t - edges[1]) / spans[1]) - mj((t - edges[3]) / spans[3])
    pose = np.array([1.0, -0.5, 0.3])
    q = s[:, None] * pose + rng.normal(0, 0.005, (len(t), 3))
    return t, q


def test_align_puts_takes_of_different_timing_on_one_phase() -> None:
    rng = np.random.default_rng(0)
    takes = [_take(rng, 0.4, 1.5, 0.4), _take(rng, 1.4, 1.8, 1.2), _take(rng, 0.8, 1.6, 0.7)]
    al = align([q for _, q in takes], [t for t, _ in takes], band=0.2, iterations=1)
    L = len(takes[al.medoid][0])  # the reference is the medoid, refined
    assert al.phase.shape == (L,) and al.phase[0] == 0.0 and al.phase[-1] == 1.0
    assert np.all(np.diff(al.phase) >= 0)
    assert al.mean_duration == pytest.approx(np.mean([t[-1] - t[0] for t, _ in takes]))
    assert all(a.shape == (L, 3) for a in al.aligned)
    # aligned, the takes agree to their noise; on normalised time they do not
    aligned_spread = np.sqrt(np.mean((np.stack(al.aligned) - np.mean(al.aligned, 0)) ** 2))
    g = np.linspace(0, 1, L)
    on_s = np.stack(
        [
            np.column_stack([np.interp(g, (t - t[0]) / (t[-1] - t[0]), c) for c in q.T])
            for t, q in takes
        ]
    )
    # (noise 0.005 per sample; measured 0.004 aligned, 0.066 on normalised time)
    assert aligned_spread < 0.01 and np.sqrt(np.mean((on_s - on_s.mean(0)) ** 2)) > 0.04
    # each take's aligned time runs from 0 to its own duration, monotone
    for tau, (t, _) in zip(al.times, takes, strict=True):
        assert (
            tau[0] == 0.0 and tau[-1] == pytest.approx(t[-1] - t[0]) and np.all(np.diff(tau) >= 0)
        )
    # one demonstration is its own alignment
    one = align([takes[0][1]], [takes[0][0]])
    np.testing.assert_array_equal(one.aligned[0], takes[0][1])
    k, dist, _ = medoid([q for _, q in takes])
    assert k == al.medoid == int(np.argmin(dist.sum(axis=1)))
    assert np.allclose(dist, dist.T) and np.all(np.diag(dist) == 0)


def test_dtw_of_two_arm_takes_is_fast() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(300, 7)), rng.normal(size=(330, 7))
    dtw(a, b)
    t0 = time.perf_counter()
    for _ in range(3):
        dtw(a, b, band=0.2)
    # ~5 ms on the shared 2-core box; generous for its load
    assert (time.perf_counter() - t0) / 3 < 0.1
