"""From a floor path to a time-parameterised reference, and the benchmark C-shape.

A learned path is a noisy polyline. Differentiating it twice gives a curvature that wobbles, and
a wobbling curvature reference makes the steering chatter. So the path is resampled by arc
length, smoothed with a Gaussian kernel of width ``smooth_m`` (positions) and ``curvature_smooth_m``
(curvature), and only then differentiated. The ends are padded by *odd* reflection
(``2 p₀ − p_k``), which keeps a straight end straight (an even reflection would bend it).
A stretch tighter than the robot can turn is bent locally by the least offset that fits
(:func:`_bend_to_limits`), not by smoothing the whole path wider.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

from studio.errors import ControlError

try:
    import daqp as _daqp

    HAVE_DAQP = True
except ImportError:  # pragma: no cover - daqp is a dependency; OSQP then solves alone
    _daqp = None
    HAVE_DAQP = False


@dataclass(frozen=True)
class Departure:
    """A stretch where the reference leaves the input path, and why.

    Attributes
    ----------
    start_m, end_m
        Where, as arc length along the input path [m].
    max_m
        The largest distance of the reference geometry from the input path there [m].
    at_xy
        The input path's point nearest to where that largest distance is [m].
    turn
        ``"left"`` or ``"right"``: the sense of the input's tightest turn in the stretch
        (``"straight"``: a straight moved by the smoothing of a corner next to it; its radii are
        infinite).
    path_radius_m
        The input's tightest turning radius in the stretch [m].
    limit_radius_m
        The tightest radius the reference may use there [m]: the steering's limit less the
        share a heading-rate disturbance takes at that speed (:func:`curvature_limits`).
    steer_radius_m
        The same without the disturbance's share [m].
    drivable
        False where even the bent reference turns tighter than allowed: its curvature is clipped
        there and the robot cuts the turn.
    reason
        One line saying the above.
    """

    start_m: float
    end_m: float
    max_m: float
    at_xy: tuple[float, float]
    turn: str
    path_radius_m: float
    limit_radius_m: float
    steer_radius_m: float
    drivable: bool
    reason: str

    def as_dict(self) -> dict[str, object]:
        """JSON-ready fields (an infinite radius, a straight's, as None)."""

        def r(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "start_m": self.start_m, "end_m": self.end_m, "max_m": self.max_m,
            "at_xy": list(self.at_xy), "turn": self.turn, "path_radius_m": r(self.path_radius_m),
            "limit_radius_m": r(self.limit_radius_m), "steer_radius_m": r(self.steer_radius_m),
            "drivable": self.drivable, "reason": self.reason,
        }  # fmt: skip


@dataclass(frozen=True)
class Reference:
    """A reference sampled every control period.

    Attributes
    ----------
    t
        Shape (K,), time [s], ``t[k] = k T``.
    x, y, heading
        Shape (K,), reference pose [m, m, rad] (heading unwrapped).
    speed
        Shape (K,), reference speed v_r [m/s].
    curvature
        Shape (K,), path curvature κ_r [1/m].
    yaw_rate
        Shape (K,), ω_r = v_r κ_r [rad/s].
    s
        Shape (K,), arc length of the reference point [m].
    path_xy
        Shape (M, 2), the resampled, smoothed path geometry [m] (spacing ``ds``).
    path_s
        Shape (M,), its arc length [m].
    dt
        The period T [s].
    departures
        Where the reference departs from the input path by more than the tolerance, and why
        (:class:`Departure`), in order along the path.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    curvature: np.ndarray
    yaw_rate: np.ndarray
    s: np.ndarray
    path_xy: np.ndarray
    path_s: np.ndarray
    dt: float
    departures: tuple[Departure, ...] = ()

    @property
    def departure_m(self) -> float:
        """The largest departure of the reference geometry from the input path [m] (0: none)."""
        return max((d.max_m for d in self.departures), default=0.0)

    def __len__(self) -> int:
        return int(self.t.shape[0])


def _odd_pad(a: np.ndarray, n: int) -> np.ndarray:
    """Pad (M, ...) along axis 0 by odd reflection about both ends (keeps lines straight)."""
    n = min(n, a.shape[0] - 1)
    if n <= 0:
        return a
    head = 2 * a[0] - a[n:0:-1]
    tail = 2 * a[-1] - a[-2 : -n - 2 : -1]
    return np.concatenate([head, a, tail])


def _smooth(a: np.ndarray, sigma_samples: float) -> np.ndarray:
    if sigma_samples <= 0:
        return a
    n = math.ceil(4 * sigma_samples) + 1
    padded = _odd_pad(a, n)
    out = gaussian_filter1d(padded, sigma_samples, axis=0, mode="nearest")
    k = min(n, a.shape[0] - 1)
    return out[k : k + a.shape[0]]


def resample_path(path_xy: np.ndarray, ds: float) -> tuple[np.ndarray, np.ndarray]:
    """Resample a polyline at equal arc-length spacing.

    Parameters
    ----------
    path_xy
        Shape (N, 2) [m]; consecutive duplicates are dropped.
    ds
        Spacing [m].

    Returns
    -------
    xy, s
        Shapes (M, 2) and (M,): points every ``ds`` (the last one at the path's end).
    """
    p = np.asarray(path_xy, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
        raise ControlError(f"a path needs shape (N >= 2, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ControlError("the path contains NaN or infinite coordinates")
    seg = np.hypot(*np.diff(p, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-12])
    p = p[keep]
    seg = seg[seg > 1e-12]
    if p.shape[0] < 2:
        raise ControlError("the path has fewer than two distinct points")
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(cum[-1])
    if total < 2 * ds:
        raise ControlError(f"the path is too short ({total:.3f} m; at least {2 * ds:g} m needed)")
    s = np.arange(0.0, total, ds)
    if total - s[-1] > 1e-9:
        s = np.append(s, total)
    xy = np.column_stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])])
    return xy, s


def _densify(path_xy: np.ndarray, ds: float) -> np.ndarray:
    """A coarse polyline (points farther apart than 4 ``ds``) through a cubic spline.

    A learned path comes as a few hundred points (5 cm apart over a 15 m walk); resampled
    linearly, every vertex is a corner, and the 1 cm smoothing leaves a curvature ripple of
    ±0.1 1/m at 6 1/m/s that the heading error against the tangent shows as 0.9° even without
    any disturbance. A chord-length cubic spline through the same points has no corners
    (sagitta against the polyline c²/8R: 0.4 mm for 5.5 cm on 1 m). Dense inputs pass as they
    are (their noise is the smoothing's business).
    """
    p = np.asarray(path_xy, dtype=float)
    if p.ndim != 2 or p.shape[0] < 4 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
        return p
    seg = np.hypot(*np.diff(p, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-9])
    p, seg = p[keep], seg[seg > 1e-9]
    if p.shape[0] < 4 or float(np.median(seg)) <= 4 * ds:
        return p
    u = np.concatenate([[0.0], np.cumsum(seg)])
    spline = CubicSpline(u, p, axis=0, bc_type="natural")
    n = math.ceil(u[-1] / ds) + 1
    return np.asarray(spline(np.linspace(0.0, u[-1], n)))


def speed_profile(
    curvature: np.ndarray,
    ds: float,
    *,
    speed: float | np.ndarray,
    accel_max: float,
    lat_accel_max: float,
    v_start: float,
    v_end: float,
) -> np.ndarray:
    """Speed along the path [m/s], shape (M,): v ≤ speed, v²|κ| ≤ a_lat, |dv/dt| ≤ a_max.

    The classic two-pass profile: cap by the lateral-acceleration limit, then a forward pass
    (v_{i+1}² ≤ v_i² + 2 a ds) and a backward pass (the same from the end). ``speed`` is the
    cruise speed, or one per sample (M,).
    """
    cap = np.array(np.broadcast_to(np.asarray(speed, dtype=float), curvature.shape))
    with np.errstate(divide="ignore"):
        cap = np.minimum(cap, np.sqrt(lat_accel_max / np.maximum(np.abs(curvature), 1e-12)))
    # The passes in closed form: v_i² = min_{j ≤ i} (cap_j² + 2 a ds (i − j)), a running
    # minimum of cap_j² − 2 a ds j (numpy's minimum.accumulate) plus 2 a ds i; the backward
    # pass the same from the end. Equal to the two loops, 100× faster (the reference's band
    # asks for a profile several times per bending round).
    c2 = cap**2
    c2[0] = min(c2[0], v_start**2)
    step = 2 * accel_max * ds * np.arange(c2.shape[0])
    v2 = np.minimum.accumulate(c2 - step) + step
    v2[-1] = min(v2[-1], v_end**2)
    rev = v2[::-1]
    v2 = (np.minimum.accumulate(rev - step) + step)[::-1]
    return np.sqrt(np.maximum(v2, 0.0))


def _geometry(
    raw_xy: np.ndarray, s: np.ndarray, ds: float, smooth_m: float, curvature_smooth_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smoothed positions (M, 2), heading (M,) and curvature (M,) of a resampled path."""
    xy = _smooth(raw_xy, smooth_m / ds)
    d = np.gradient(xy, s, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    kappa = np.gradient(heading, s)
    # Odd reflection keeps an end straight but flips the sign of its curvature, so within a
    # few σ of each end the smoothed heading bends towards an inflection that is not there.
    # Continue the interior curvature to the ends instead (an osculating-circle extension),
    # and the heading with it.
    m = min(math.ceil(3 * smooth_m / ds) + 2, (s.shape[0] - 1) // 3)
    if m > 0:
        kappa[:m] = kappa[m]
        kappa[-m:] = kappa[-m - 1]
        heading[:m] = heading[m] - kappa[m] * (s[m] - s[:m])
        heading[-m:] = heading[-m - 1] + kappa[-m - 1] * (s[-m:] - s[-m - 1])
        # The positions there must follow the same circle: the odd-reflected smoothing
        # straightened them, and a reference whose heading disagrees with its own geometry by
        # a few degrees (5° at the start of the learned C) is a heading error the controller
        # can only "fix" by leaving the path. Integrate the heading outwards from the interior.
        xy = xy.copy()
        hs = np.diff(s)
        hm = 0.5 * (heading[1:] + heading[:-1])
        step = np.column_stack([np.cos(hm), np.sin(hm)]) * hs[:, None]
        xy[:m] = xy[m] - np.cumsum(step[:m][::-1], axis=0)[::-1]
        xy[-m:] = xy[-m - 1] + np.cumsum(step[-m:], axis=0)
    kappa = gaussian_filter1d(kappa, curvature_smooth_m / ds, mode="nearest")
    return xy, heading, kappa


def _heading_curvature(
    xy: np.ndarray, s: np.ndarray, ds: float, curvature_smooth_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Heading (M,) and curvature (M,) of an already smooth, equally spaced path."""
    d = np.gradient(xy, s, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    kappa = gaussian_filter1d(np.gradient(heading, s), curvature_smooth_m / ds, mode="nearest")
    return heading, kappa


def _solve_offset_qp(
    p_mat: sp.spmatrix,
    a_mat: sp.csr_matrix,
    lo: np.ndarray,
    hi: np.ndarray,
    n_eq: int,
    q: np.ndarray | None = None,
) -> np.ndarray | None:
    """min ½ xᵀPx + qᵀx s.t. lo ≤ Ax ≤ hi (the last ``n_eq`` rows equalities): DAQP, else OSQP.

    DAQP (dense, active set) solves these 200-knot problems exactly in milliseconds; OSQP at
    1e-9 stalls on them once a whole lobe's constraints are active (20,000 iterations).
    """
    q = np.zeros(p_mat.shape[0]) if q is None else np.asarray(q, dtype=float)
    if HAVE_DAQP:
        sense = np.zeros(a_mat.shape[0], dtype=np.int32)
        if n_eq:
            sense[-n_eq:] = 5
        x, _, flag, _ = _daqp.solve(
            np.ascontiguousarray(p_mat.toarray()), np.ascontiguousarray(q),
            np.ascontiguousarray(a_mat.toarray()), np.ascontiguousarray(hi),
            np.ascontiguousarray(lo), sense, iter_limit=20000,
        )  # fmt: skip
        if flag == 1 and np.all(np.isfinite(x)):
            return np.asarray(x)
    solver = osqp.OSQP()
    solver.setup(
        P=sp.triu(p_mat, format="csc"), q=q, A=a_mat.tocsc(), l=lo,
        u=hi, verbose=False, eps_abs=1e-9, eps_rel=1e-9, max_iter=20000, polishing=True,
    )  # fmt: skip
    res = solver.solve(raise_error=False)
    if res.info.status not in ("solved", "solved inaccurate") or not np.all(np.isfinite(res.x)):
        return None
    return np.asarray(res.x)


def _offset_qp(
    s: np.ndarray,
    kappa: np.ndarray,
    lo: float | np.ndarray,
    hi: float | np.ndarray,
    fixed_start: bool,
    fixed_end: bool,
    *,
    knot_m: float,
    rate_m: float,
    end_weight: float,
    end_m: float,
    kappa_rate: float | None = None,
    prior: np.ndarray | None = None,
    minimax: float = 0.0,
    max_knots: int = 200,
) -> np.ndarray | None:
    """The least lateral offset e(s) (on knots every ~``knot_m``) that brings κ into [lo, hi].

    Linearised curvature of the offset curve ``p + e n``: ``κ + e″ + κ² e``. Minimises
    ``Σ w e² + Σ (rate_m³ e‴)²`` (the second term keeps the new curvature's rate gentle; w
    grows by ``end_weight`` within ~``end_m`` of a free path end, where the robot starts and
    stops), subject to ``lo ≤ κ + e″ + κ² e ≤ hi`` at every interior knot, and ``e = e′ = 0``
    at a window edge inside the path (``fixed_start`` / ``fixed_end``). Returns e at ``s`` (a
    cubic spline through the knots: C² inside, C¹ onto the untouched path), or None when OSQP
    does not solve it. ``lo`` and ``hi`` are numbers or arrays at ``s`` (limits that depend on
    the speed there, see :func:`curvature_limits`).

    ``prior`` (at ``s``) is the offset E already applied by earlier rounds: the costs are then
    on the total offset E + e (the path's departure from the input), not on this round's step.
    ``minimax`` > 0 adds ``minimax · Σw · t²`` with ``|E + e| ≤ t`` at every knot: the largest
    departure is what is minimised (the least-squares terms only choose among the shapes with
    that largest departure). Least squares alone moves a lobe's far side by about twice the
    radius change and keeps its near side; the least largest departure moves the whole lobe
    by about the radius change.
    """
    length = float(s[-1] - s[0])
    # at most ~200 knots: a whole lobe (several metres) needs no centimetre knots, and OSQP
    # stalls on a long, finely knotted window (the e‴ term's conditioning grows as h⁻⁶)
    n = max(math.ceil(length / max(knot_m, length / max_knots)), 6)
    sc = np.linspace(float(s[0]), float(s[-1]), n + 1)
    h = sc[1] - sc[0]
    kc = np.interp(sc, s, kappa)
    lo_c = np.interp(sc, s, np.broadcast_to(lo, s.shape))[1:-1]
    hi_c = np.interp(sc, s, np.broadcast_to(hi, s.shape))[1:-1]
    m = n + 1
    one = np.ones(m)
    d2 = sp.diags([one[: m - 2], -2 * one[: m - 2], one[: m - 2]], [0, 1, 2], shape=(m - 2, m))
    d3 = sp.diags(
        [-one[: m - 3], 3 * one[: m - 3], -3 * one[: m - 3], one[: m - 3]],
        [0, 1, 2, 3],
        shape=(m - 3, m),
    )
    # rows scaled by h²: e_{i-1} − 2 e_i + e_{i+1} + h² κ_i² e_i ∈ h² [lo − κ_i, hi − κ_i]
    rows = [d2 + sp.diags(h**2 * kc[1:-1] ** 2, 1, shape=(m - 2, m))]
    lo_b = [h**2 * (lo_c - kc[1:-1])]
    hi_b = [h**2 * (hi_c - kc[1:-1])]
    if kappa_rate is not None and m > 3:
        # the new curvature's change between knots: Δc ≤ rate h (in the rows' h² scale)
        c_rows = rows[0].tocsr()
        dc = (c_rows[1:] - c_rows[:-1]).tocsr()
        dk = kc[2:-1] - kc[1:-2]
        rows.append(dc)
        lo_b.append(h**2 * (-kappa_rate * h - dk))
        hi_b.append(h**2 * (kappa_rate * h - dk))
        # and onto the untouched path at a pinned edge: c₁ − κ₁ = e₂/h² (e₀ = e₁ = 0)
        for row, fixed in ((0, fixed_start), (-1, fixed_end)):
            if fixed:
                lo_b[0][row] = max(lo_b[0][row], -kappa_rate * h**3)
                hi_b[0][row] = min(hi_b[0][row], kappa_rate * h**3)
    w = np.ones(m)
    if not fixed_start:
        w += end_weight * np.exp(-(sc - sc[0]) / end_m)
    if not fixed_end:
        w += end_weight * np.exp(-(sc[-1] - sc) / end_m)
    p_mat = sp.diags(w) + (d3.T @ d3) * (rate_m / h) ** 6
    e0 = np.zeros(m) if prior is None else np.interp(sc, s, prior)
    q = p_mat @ e0  # ½ (E + e)ᵀ P (E + e), less a constant
    n_var = m
    if minimax > 0:
        # one more variable, t ≥ |E + e| at every knot, weighted like the whole sum
        n_var = m + 1
        rows = [sp.hstack([r_, sp.csr_matrix((r_.shape[0], 1))], format="csr") for r_ in rows]
        eye, col = sp.eye(m, format="csr"), sp.csr_matrix(np.ones((m, 1)))
        rows += [sp.hstack([eye, -col], format="csr"), sp.hstack([eye, col], format="csr")]
        lo_b += [np.full(m, -1e20), -e0]
        hi_b += [-e0, np.full(m, 1e20)]
        p_mat = sp.block_diag([p_mat, sp.csr_matrix([[minimax * float(np.sum(w))]])])
        q = np.append(q, 0.0)
    # A window edge inside the path: e = e′ = 0 (two knots). A free path end: the total offset
    # is 0 there (the robot starts where it is and stops at the goal; least squares kept it
    # near, but the largest-departure term would move the goal as far as the lobe). Its slope
    # stays free: held too, a U-turn of 0.3 m departed by 94 cm, not 57 cm.
    pinned = [0, 1] if fixed_start else [0]
    pinned += [m - 2, m - 1] if fixed_end else [m - 1]
    value = np.zeros(len(pinned))
    if not fixed_start:
        value[0] = -e0[0]
    if not fixed_end:
        value[-1] = -e0[-1]
    if pinned:  # the equalities last (the solver's convention)
        rows.append(sp.csr_matrix((np.ones(len(pinned)), (range(len(pinned)), pinned)),
                                  shape=(len(pinned), n_var)))  # fmt: skip
        lo_b.append(value)
        hi_b.append(value.copy())
    n_eq = len(pinned)
    a_mat = sp.vstack(rows, format="csr")
    lo_v, hi_v = np.concatenate(lo_b), np.concatenate(hi_b)
    x = _solve_offset_qp(p_mat, a_mat, lo_v, hi_v, n_eq, q)
    if x is None:
        return None
    x = x[:m]
    bc = (
        (1, 0.0) if fixed_start else "not-a-knot",
        (1, 0.0) if fixed_end else "not-a-knot",
    )
    return np.asarray(CubicSpline(sc, x, bc_type=bc)(s))


def curvature_limits(
    v: np.ndarray,
    k_min: float,
    k_max: float,
    *,
    disturbance_rad_s: tuple[float, float] = (0.0, 0.0),
    speed_gain: float = 1.0,
    full_speed_mps: float = 0.0,
    cruise_mps: float = 0.4,
    reserve: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The curvature band (lo, hi) [1/m] a reference may use at speeds ``v`` (M,) [m/s].

    The plant turns at ``φ̇ = v κ_cmd + d`` (v its real speed, d the heading-rate disturbance),
    so to follow a path of curvature κ the steering must command ``κ_cmd = κ − d / v``. ``v``
    here is the reference's speed: the controller drives it (commanding v / ĝ with its estimate
    ĝ of the speed gain), so the gain does not enter the share; it caps the reference's top
    speed instead (``make_reference``'s ``turn_speed``). For every d in the range [d_lo, d_hi]
    ``κ_cmd`` must lie within the steering's [k_min, k_max]:

        lo = k_min + max(d_hi, 0) / v_e,    hi = k_max − max(−d_lo, 0) / v_e,

    with ``v_e = max(v, full_speed_mps)`` (below that speed the disturbance fades with the
    speed, so its curvature share stops growing; without a fade speed ``v_e`` is floored at
    half the cruise times ``speed_gain``, where the run is starting or stopping anyway).
    Slowing down makes the share *larger*: against a heading-rate disturbance a turn needs more
    steering, not less speed. ``k_min``/``k_max`` are the steering's limits; ``reserve`` is
    the share of them kept for the feedback where the disturbance's share is smaller. The two
    are not added: the disturbance's share is for its peak, and the feedback has its room while
    it is lower (on a right arc under ``field``, 1.2 m radius, 20 % short of the share, still
    gave 0.98 cm and 0.82°).
    """
    d_lo, d_hi = float(disturbance_rad_s[0]), float(disturbance_rad_s[1])
    floor = full_speed_mps if full_speed_mps > 0 else 0.5 * speed_gain * cruise_mps
    # (It was d / (g v), the speed gain counted twice: 11 % more margin than the disturbance
    # takes, a right lobe under ``field`` held at 1.17 m instead of 1.11 m.)
    ve = np.maximum(np.asarray(v, dtype=float), max(floor, 1e-3))
    lo = k_min + np.maximum(max(d_hi, 0.0) / ve, reserve * -k_min)
    hi = k_max - np.maximum(max(-d_lo, 0.0) / ve, reserve * k_max)
    return lo, hi


def _runs(mask: np.ndarray, gap: int) -> list[tuple[int, int]]:
    """Index ranges [a, b) of the True runs of ``mask``, runs closer than ``gap`` merged."""
    out: list[tuple[int, int]] = []
    idx = np.flatnonzero(mask)
    for i in idx:
        i = int(i)
        if out and i - out[-1][1] <= gap:
            out[-1] = (out[-1][0], i + 1)
        else:
            out.append((i, i + 1))
    return out


def _departures(
    raw_xy: np.ndarray,
    s_in: np.ndarray,
    kappa_in: np.ndarray,
    xy: np.ndarray,
    s: np.ndarray,
    geometry_kappa: np.ndarray,
    kappa: np.ndarray,
    band: tuple[np.ndarray, np.ndarray],
    steer: tuple[float, float],
    disturbance_rad_s: tuple[float, float],
    *,
    tol_m: float,
) -> tuple[Departure, ...]:
    """Stretches of the reference (xy, s) farther than ``tol_m`` from the input, or clipped."""
    from studio.control.metrics import distance_to_polyline, lateral_to_path

    dist = distance_to_polyline(xy, raw_xy)[0]
    # where along the input: the foot searched near the proportional arc length (the nearest
    # point would jump between lobes at a figure-eight's crossing)
    lo, hi = band
    clipped = np.abs(geometry_kappa - kappa) > 0.02 * np.maximum(hi - lo, 1e-9)
    out: list[Departure] = []
    ds = float(s[1] - s[0]) if s.shape[0] > 1 else 1.0
    runs = _runs((dist > tol_m) | clipped, math.ceil(0.1 / ds))
    if not runs:
        return ()
    idx = np.concatenate([np.arange(a, b) for a, b in runs])
    hint = s[idx] * (s_in[-1] / max(float(s[-1]), 1e-9))
    foot = np.zeros(s.shape[0], dtype=int)
    s_foot = lateral_to_path(xy[idx], raw_xy, s_in, hint, window_m=1.5)[2]
    foot[idx] = np.clip(np.searchsorted(s_in, s_foot), 0, s_in.shape[0] - 1)
    for a, b in runs:
        j = a + int(np.argmax(dist[a:b]))
        # the stretch's ends' feet (not min/max: a figure-eight's crossing is near both lobes)
        fa, fb = sorted((int(foot[a]), int(foot[b - 1])))
        # the input's tightest turn near the stretch (its own stretch, 0.2 m either side)
        pad = math.ceil(0.2 / ds)
        ka = kappa_in[max(fa - pad, 0) : fb + pad + 1]
        i_t = int(np.argmax(np.abs(ka)))
        k_t = float(ka[i_t])
        turn = "left" if k_t > 0 else "right"
        if abs(k_t) < 1e-6:  # a straight end moved by the smoothing of a corner next to it
            out.append(Departure(
                float(s_in[fa]), float(s_in[fb]), float(dist[a + int(np.argmax(dist[a:b]))]),
                (float(raw_xy[foot[a], 0]), float(raw_xy[foot[a], 1])), "straight", math.inf,
                math.inf, math.inf, True,
                f"the straight at s = {s_in[fa]:.2f}...{s_in[fb]:.2f} m is moved by up to "
                f"{float(np.max(dist[a:b])) * 100:.1f} cm (the smoothing of a turn next to it)",
            ))  # fmt: skip
            continue
        # the band's typical width over the stretch (it is narrower still where the robot
        # starts or stops, the disturbance's share growing as the speed falls)
        k_lim = float(np.median(hi[a:b])) if k_t > 0 else float(-np.median(lo[a:b]))
        k_steer = steer[1] if k_t > 0 else -steer[0]
        r_path = 1 / max(abs(k_t), 1e-9)
        r_lim = 1 / k_lim if k_lim > 1e-9 else math.inf
        r_steer = 1 / k_steer
        drivable = not bool(np.any(clipped[a:b]))
        # a left turn is squeezed by a disturbance turning right (d < 0), a right turn by one
        # turning left (d > 0)
        d_share = max(-disturbance_rad_s[0], 0.0) if k_t > 0 else max(disturbance_rad_s[1], 0.0)
        why = (
            f"the path turns {turn} on a {r_path:.2f} m radius at s = {s_in[fa]:.2f}..."
            f"{s_in[fb]:.2f} m; the reference may turn {turn} on no less than "
            + (f"{r_lim:.2f} m there" if math.isfinite(r_lim) else "an unbounded radius there")
        )
        if d_share > 0:
            why += (
                f" (its steering turns {r_steer:.2f} m; a heading-rate disturbance of up to "
                f"{d_share:.2f} rad/s turning it the other way takes the rest)"
            )
        if r_path >= r_lim - 1e-3 and drivable:
            why = (
                f"the reference is smoothed at s = {s_in[fa]:.2f}...{s_in[fb]:.2f} m "
                f"(tightest radius {r_path:.2f} m, limit {r_lim:.2f} m)"
            )
        why += f"; widened by up to {dist[j] * 100:.1f} cm"
        if not drivable:
            why += ", and still too tight there: the robot cuts the turn"
        at = (float(raw_xy[foot[j], 0]), float(raw_xy[foot[j], 1]))
        out.append(Departure(float(s_in[fa]), float(s_in[fb]), float(dist[j]), at, turn,
                             r_path, r_lim, r_steer, drivable, why))  # fmt: skip
    return tuple(out)


#: The faster cruise of ``turn_speed`` starts this far [m] (plus the ramp) before a stretch.
RAMP_M = 0.5
#: A stretch this many times tighter than allowed ...
FAR_TIGHTER = 8.0
#: ... and turning more than this [rad] is smoothed, not bent (a 90° corner, hook or U-turn;
#: a short hook of 25° is bent).
FAR_TURN_RAD = math.radians(45.0)
#: The largest |e κ| of one bending step (the linearised curvature's range).
EK_CAP = 0.3
#: The weight of the largest departure against the least-squares one (:func:`_offset_qp`).
MINIMAX = 20.0
#: The longest window two neighbours that cannot be bent apart are merged into [m].
MERGE_MAX_M = 6.0
#: The least reach of a bending window either side of its too-tight stretch [m].
REACH_MIN_M = 0.4
#: The most knots of one offset window, and as many again once the rounds stall (a 12 m
#: window at 200 knots has them 6 cm apart: too coarse for the end of a 0.7 m lobe).
MAX_KNOTS = 200
#: The length scale of the bend's smoothness term (Σ (RATE_M³ e‴)², :func:`_offset_qp`) [m].
RATE_M = 0.1
#: The bent curvature's largest rate [1/m²]: a jump of 2.25 1/m at a figure-eight's crossing
#: cost 1.5° of heading; bounded, 0.7°. At 10, a lobe's S-shaped entry met at the disturbance's
#: peak at 0.51 m/s cost up to 1.4°; 6 costs the real walk's bend 0.4 cm.
KAPPA_RATE = 6.0

Limits = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _bend_to_limits(
    xy: np.ndarray,
    s: np.ndarray,
    heading: np.ndarray,
    kappa: np.ndarray,
    ds: float,
    limits: Limits,
    curvature_smooth_m: float,
    *,
    max_offset_m: float,
    reach_m: float = 1.2,
    iterations: int = 16,
    margin: float = 0.99,
    kappa_rate: float | None = None,
    far_tighter: float = FAR_TIGHTER,
    minimax: float = MINIMAX,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Bend a smoothed path *locally*, as little as possible, until its curvature fits.

    ``limits(s, kappa)`` gives the allowed curvature band (lo, hi) at every sample (it may
    depend on the speed there, hence on κ). Around each too-tight stretch (plus half its length
    either side, within [:data:`REACH_MIN_M`, ``reach_m``], widened by ``reach_m`` and 3
    ``reach_m`` if that leaves too little room, and every stretch an earlier round moved) the
    path is offset along its normal by the e(s) of :func:`_offset_qp` that keeps the *total*
    offset's largest value least (``minimax``), with the band narrowed by ``1 − margin`` of its
    width and the path's free ends held where they are (the start and the goal); the offset
    curve is resampled, its heading and curvature recomputed and checked again (the curvature
    model is linear in e, so a few rounds converge; a step with |e κ| > 0.3, where the linear
    model is far off, is shortened to that; rounds that stall get twice the knots). Away from
    the windows the path is left as it was.

    Returns
    -------
    (xy, s, heading, kappa) or None
        None when not even a first bend could be found (a corner or U-turn far tighter than the
        robot); the path as far as it got when the bends stop converging or the accumulated
        offset reaches ``max_offset_m`` (the caller clips what is left).
    """
    moved = 0.0
    bent = False
    total = np.zeros(s.shape[0])  # the offset applied so far, at the current samples
    knots, last = MAX_KNOTS, math.inf
    turn0 = float(heading[-1] - heading[0])
    for _ in range(iterations):
        lo, hi = limits(s, kappa)
        bad = (kappa > hi) | (kappa < lo)
        excess = np.maximum(kappa - hi, lo - kappa)
        # a remainder under 1 % of the band is clipped by the caller (a few mrad of heading)
        worst = float(np.max(excess / (hi - lo)))
        if not np.any(bad) or (bent and worst < 0.01):
            return xy, s, heading, kappa
        if worst > 0.9 * last:  # stalled: finer knots (the QP is 4× dearer)
            knots = 2 * MAX_KNOTS
        last = worst
        narrow = 0.5 * (1.0 - margin) * np.maximum(hi - lo, 0.0)
        e = np.zeros(s.shape[0])
        failed = False
        # A stretch far tighter than allowed that also turns far (a corner, a 90° hook, a
        # U-turn) is left out: an offset along its normals loops around it. What is left of it
        # is clipped (and reported).
        over = np.maximum(kappa / np.maximum(hi, 1e-9), kappa / np.minimum(lo, -1e-9))
        # The windows: the too-tight stretches with half their length either side, within
        # [REACH_MIN_M, reach_m] (a hook needs little room, a lobe metres long room to shift),
        # and every stretch an earlier round has moved (so that a later round re-optimises the
        # whole bend, not only what is still too tight: the costs are on the total offset).
        mask = np.abs(total) > 1e-6
        for a, b in _runs(bad, math.ceil(0.05 / ds)):
            r = math.ceil(min(max(0.5 * (b - a) * ds, REACH_MIN_M), reach_m) / ds)
            mask[max(a - r, 0) : b + r] = True
        wins = _runs(mask, 1)
        wins = [
            (a, b) for a, b in wins
            if float(np.max(over[a:b])) <= far_tighter
            or float(np.ptp(heading[a:b])) < FAR_TURN_RAD
        ]  # fmt: skip
        if not wins:
            break
        # A grown window stops at its neighbours (a pinned edge inside another's offset would
        # be a kink); one that cannot be solved so is merged with them and the round restarts.
        n_w = 0
        done = 0
        while n_w < len(wins):
            a, b = wins[n_w]
            nxt = wins[n_w + 1][0] if n_w + 1 < len(wins) else s.shape[0]
            # the rate bound, three times it, then none (with none a hook's bend swung by
            # 1.6 1/m within 8 cm), before a wider window (a wider window with the bound,
            # tried first, gave the real walk's lobe a 48 cm bend, not 17 cm)
            rates = (None,) if kappa_rate is None else (kappa_rate, 3 * kappa_rate, None)
            for grow, rate in ((g_, r_) for g_ in (0, 1, 3) for r_ in rates):
                r = math.ceil(reach_m * grow / ds)
                a2, b2 = max(a - r, done), min(b + r, nxt)
                if b2 - a2 < 8:
                    continue
                part = _offset_qp(
                    s[a2:b2], kappa[a2:b2], (lo + narrow)[a2:b2], (hi - narrow)[a2:b2],
                    a2 > 0, b2 < s.shape[0], knot_m=0.01, rate_m=RATE_M, end_weight=10.0,
                    end_m=0.05, kappa_rate=rate, prior=total[a2:b2], minimax=minimax,
                    max_knots=knots,
                )  # fmt: skip
                if part is not None:
                    e[a2:b2] = part
                    done = b2
                    n_w += 1
                    break
            else:
                i0, i1 = max(n_w - 1, 0), min(n_w + 1, len(wins) - 1)
                if i0 == i1 or (wins[i1][1] - wins[i0][0]) * ds > MERGE_MAX_M:
                    failed = True
                    break
                wins[i0 : i1 + 1] = [(wins[i0][0], wins[i1][1])]
                e[:] = 0.0
                n_w, done = 0, 0
        if failed:
            break
        ek = float(np.max(np.abs(e * kappa)))
        if ek > EK_CAP:
            e *= EK_CAP / ek
        moved = float(np.max(np.abs(total + e)))
        if moved > max_offset_m:
            break
        # the normal from a smoothed heading: a 0.5 m offset along a normal with 1 mrad of
        # sample-to-sample jitter is 0.5 mm of jitter, ±2 1/m of curvature at 2 mm spacing
        hs = gaussian_filter1d(heading, max(curvature_smooth_m, 0.02) / ds, mode="nearest")
        normal = np.column_stack([-np.sin(hs), np.cos(hs)])
        moved_xy = xy + e[:, None] * normal
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(moved_xy, axis=0).T))])
        xy, s_new = resample_path(moved_xy, ds)
        total = np.interp(s_new, arc, total + e)
        s = s_new
        heading, kappa = _heading_curvature(xy, s, ds, curvature_smooth_m)
        bent = True
    if not bent or abs(float(heading[-1] - heading[0]) - turn0) > math.pi / 2:
        return None  # nothing found, or the bends added a loop
    # Not converged (or stopped at max_offset_m): the partly bent path is still nearer to
    # drivable than the input; the caller clips the rest and reports it as not drivable.
    return xy, s, heading, kappa


def make_reference(
    path_xy: np.ndarray,
    *,
    dt: float = 0.01,
    speed: float = 0.4,
    accel_max: float = 0.5,
    lat_accel_max: float = 1.0,
    curvature_max: float | None = None,
    curvature_min: float | None = None,
    curvature_policy: str = "raise",
    max_smooth_m: float = 0.2,
    start_at_rest: bool = False,
    stop_at_end: bool = True,
    duration_s: float | None = None,
    ds: float = 0.002,
    smooth_m: float = 0.01,
    curvature_smooth_m: float = 0.02,
    disturbance_rad_s: tuple[float, float] = (0.0, 0.0),
    speed_gain: float = 1.0,
    disturbance_full_speed_mps: float = 0.0,
    max_offset_m: float | None = 1.0,
    departure_tol_m: float = 0.005,
    curvature_reserve: float = 0.0,
    turn_speed: float | None = None,
    widen: bool = False,
) -> Reference:
    """Time-parameterise a floor path.

    Parameters
    ----------
    path_xy
        Shape (N, 2), floor points [m] in travel order.
    dt
        Sampling period T [s].
    speed
        Cruise speed [m/s].
    accel_max
        Longitudinal acceleration limit [m/s²].
    lat_accel_max
        Lateral acceleration limit v²κ [m/s²].
    curvature_max
        If given, the largest κ of the smoothed path [1/m] (the robot's tightest left turn).
    curvature_min
        The smallest (most negative) κ [1/m], the tightest right turn; default
        ``−curvature_max``. The BIT-6NAZA's steering box is asymmetric (−25…32°), so a left
        turn may be tighter than a right one.
    curvature_policy
        What a tighter stretch does: ``"raise"`` a :class:`ControlError` saying where, or
        ``"clip"`` the reference curvature there (the path geometry stays as it is, so the
        metrics show the corner being cut; a learned path's wiggle should not stop a run), or
        ``"smooth"``: bend only the too-tight stretches (and up to 0.4–1.6 m around them), by
        the least lateral offset that brings the curvature within the limits (a small QP,
        linearised and repeated until it fits; the rest of the path is left as it is). Where
        that cannot work (a corner or U-turn far tighter than the robot, an offset beyond
        ``max_smooth_m``), the whole path's smoothing is widened (×1.5 at a time, up to
        ``max_smooth_m``) instead. Whatever is left is clipped.
    max_smooth_m
        For ``"smooth"``: the largest local offset [m], and the upper bound of the widened
        smoothing width [m].
    start_at_rest, stop_at_end
        Start from / stop at speed 0 (else start / end at cruise speed).
    duration_s
        Length of the reference [s]; default: the time to the path's end plus 1 s. Past the end
        the reference holds the last point (speed 0) or, with ``stop_at_end=False``, carries on
        straight along the last tangent.
    ds
        Resampling step [m].
    smooth_m, curvature_smooth_m
        Gaussian widths (1 σ, in metres of arc) for the positions and for the curvature.
    disturbance_rad_s, speed_gain, disturbance_full_speed_mps
        The heading-rate disturbance the robot must still be able to reject, as its range
        (lo, hi) [rad/s], the lowest real/commanded speed ratio, and the speed [m/s] below which
        the disturbance fades (0: never). They narrow the curvature band the reference may use
        (:func:`curvature_limits`): a right turn must leave ``hi / v`` of steering for a
        disturbance turning the robot left, a left turn ``−lo / v`` (v the reference's speed,
        which the controller drives: the speed gain caps ``turn_speed``, the caller's choice).
    max_offset_m
        For ``"smooth"``: the largest local offset [m] (``None``: ``max_smooth_m``).
    curvature_reserve
        Share of ``curvature_max``/``curvature_min`` kept for the feedback (where the
        disturbance's share is smaller; see :func:`curvature_limits`).
    turn_speed
        A faster cruise [m/s] for the stretches too tight at ``speed`` (and ``ramp`` around
        them): against a heading-rate disturbance the steering's authority ``v κ`` grows
        with the speed, so speeding up lets a turn stay tighter (and nearer the path) where
        slowing down would need it wider. ``None``: the one cruise speed.
    widen
        For ``"smooth"``: bend even a stretch more than :data:`FAR_TIGHTER` times tighter
        than allowed (a corner, a U-turn far tighter than the robot) into a drivable one,
        however far that takes the reference (else such a stretch is smoothed and clipped, and
        the robot cuts it). A bend that would add a loop is still refused.
    departure_tol_m
        Stretches where the reference geometry departs from the path by more than this [m]
        are reported in :attr:`Reference.departures`.

    Returns
    -------
    Reference
        ``heading = atan2(y', x')`` of the smoothed path and ``κ = dφ/ds`` smoothed again.
    """
    if not (dt > 0 and speed > 0 and accel_max > 0 and lat_accel_max > 0):
        raise ControlError("dt, speed and acceleration limits must be > 0")
    if not 0 < speed_gain <= 2:
        raise ControlError(f"speed_gain must be in (0, 2], got {speed_gain}")
    resample_path(path_xy, ds)  # the input's own checks (shape, finite, length)
    raw_xy, s = resample_path(_densify(path_xy, ds), ds)
    if curvature_policy not in ("raise", "clip", "smooth"):
        raise ControlError(
            f"curvature_policy must be raise, clip or smooth, not {curvature_policy!r}"
        )
    xy, heading, kappa = _geometry(raw_xy, s, ds, smooth_m, curvature_smooth_m)
    s_in, kappa_in = s, kappa  # the input's own curvature, for the departure report
    k_lo = (
        None
        if curvature_max is None
        else (-curvature_max if curvature_min is None else curvature_min)
    )
    profile = {
        "speed": speed, "accel_max": accel_max, "lat_accel_max": lat_accel_max,
        "v_start": 0.0 if start_at_rest else speed, "v_end": 0.0 if stop_at_end else speed,
    }  # fmt: skip

    def limits_at(v_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return curvature_limits(
            v_, float(k_lo), float(curvature_max),  # type: ignore[arg-type]
            disturbance_rad_s=disturbance_rad_s, speed_gain=speed_gain,
            full_speed_mps=disturbance_full_speed_mps, cruise_mps=speed,
            reserve=curvature_reserve,
        )  # fmt: skip

    fast = speed if turn_speed is None else max(float(turn_speed), speed)
    # the speed-up reaches full speed this far before the stretch and leaves it as far after
    ramp = math.ceil(((fast**2 - speed**2) / (2 * accel_max) + RAMP_M) / ds)

    def cruise(kap: np.ndarray) -> np.ndarray:
        """The cruise speed per sample: ``fast`` on and around the stretches that need it."""
        if fast <= speed:
            return np.full(kap.shape, speed)
        lo, hi = limits_at(speed_profile(kap, ds, **profile))
        need = (kap > hi) | (kap < lo)
        if not np.any(need):
            return np.full(kap.shape, speed)
        # within ``ramp`` samples of a stretch that needs it (a window sum by cumulative sums:
        # np.convolve's "same" returns the kernel's length when the path is the shorter)
        c = np.concatenate([[0], np.cumsum(need)])
        i = np.arange(len(kap))
        near = c[np.minimum(i + ramp + 1, len(kap))] - c[np.maximum(i - ramp, 0)] > 0
        return np.where(near, fast, speed)

    def speeds(kap: np.ndarray) -> np.ndarray:
        return speed_profile(kap, ds, **{**profile, "speed": cruise(kap)})

    def band(s_: np.ndarray, kap: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return limits_at(speeds(kap))

    def too_tight(kap: np.ndarray) -> np.ndarray:
        lo, hi = band(s, kap)
        return (kap > hi) | (kap < lo)

    if curvature_max is not None and curvature_policy == "smooth" and np.any(too_tight(kappa)):
        # A learned path's start-up hook or wiggle, or a lobe tighter than the robot can hold
        # against the disturbance: bend only the stretches that are too tight, by the least
        # offset that makes them drivable (a clean path is left alone; before, the whole path
        # was smoothed wider, which moved a learned C up to 2.1 cm inwards where it needed no
        # change).
        def bend(minimax: float) -> tuple[np.ndarray, ...] | None:
            return _bend_to_limits(
                xy, s, heading, kappa, ds, band, curvature_smooth_m,
                max_offset_m=(max_smooth_m if max_offset_m is None else max_offset_m)
                * (3.0 if widen else 1.0),
                kappa_rate=KAPPA_RATE, far_tighter=math.inf if widen else FAR_TIGHTER,
                minimax=minimax,
            )  # fmt: skip

        def left_over(b: tuple[np.ndarray, ...] | None) -> float:
            """What is still too tight after a bend, as a share of the band (inf: no bend)."""
            if b is None:
                return math.inf
            lo_b, hi_b = band(b[1], b[3])
            return float(np.max(np.maximum(b[3] - hi_b, lo_b - b[3]) / (hi_b - lo_b)))

        # The least largest departure; where its rounds do not converge (a sequential QP on a
        # non-convex problem), least squares as before, whichever leaves less too tight.
        bent = bend(MINIMAX)
        if left_over(bent) >= 0.01:
            alt = bend(0.0)
            if left_over(alt) < left_over(bent):
                bent = alt
        if bent is not None:
            xy, s, heading, kappa = bent
        else:
            # Far tighter than the robot (a corner, a U-turn): widen the smoothing of the whole
            # path (×1.5 at a time, up to max_smooth_m) until it fits; the rest is clipped.
            sm = smooth_m
            while np.any(too_tight(kappa)) and sm < max_smooth_m:
                sm = min(sm * 1.5, max_smooth_m)
                xy, heading, kappa = _geometry(raw_xy, s, ds, sm, max(curvature_smooth_m, sm))
    if curvature_max is not None and curvature_policy == "smooth":
        curvature_policy = "clip"
    geometry_kappa = kappa
    if curvature_max is not None and curvature_policy == "clip":
        lo, hi = band(s, kappa)
        kappa = np.clip(kappa, lo, np.maximum(hi, lo))
    elif curvature_max is not None:
        lo, hi = band(s, kappa)
        bad = np.flatnonzero((kappa > hi) | (kappa < lo))
        if bad.size:
            i = int(bad[0])
            need = hi[i] if kappa[i] > 0 else -lo[i]
            raise ControlError(
                f"the path turns on a radius of {1 / abs(kappa[i]):.2f} m at s = {s[i]:.2f} m; "
                f"the robot needs at least {1 / need:.2f} m"
            )
    departures: tuple[Departure, ...] = ()
    if curvature_max is not None:
        departures = _departures(
            raw_xy, s_in, kappa_in, xy, s, geometry_kappa, kappa, band(s, kappa),
            (float(k_lo), float(curvature_max)), disturbance_rad_s, tol_m=departure_tol_m,  # type: ignore[arg-type]
        )  # fmt: skip
    v = speeds(kappa) if curvature_max is not None else speed_profile(kappa, ds, **profile)
    # t(s) = ∫ ds / v, with the trapezoid on 1/v; at v = 0 (start from rest) use the
    # constant-acceleration time ds / (mean v) which stays finite.
    vm = 0.5 * (v[1:] + v[:-1])
    dts = np.diff(s) / np.maximum(vm, 1e-9)
    t_s = np.concatenate([[0.0], np.cumsum(dts)])
    t_end = float(t_s[-1])
    dur = t_end + 1.0 if duration_s is None else float(duration_s)
    if dur <= 0:
        raise ControlError("duration_s must be > 0")
    k = round(dur / dt) + 1
    t = np.arange(k) * dt
    inside = t <= t_end
    sr = np.interp(t, t_s, s)
    vr = np.interp(t, t_s, v)
    x = np.interp(sr, s, xy[:, 0])
    y = np.interp(sr, s, xy[:, 1])
    ph = np.interp(sr, s, heading)
    kr = np.interp(sr, s, kappa)
    if not stop_at_end:
        # Carry on along the last tangent at the end speed.
        extra = np.where(inside, 0.0, (t - t_end) * v[-1])
        x = x + extra * math.cos(heading[-1])
        y = y + extra * math.sin(heading[-1])
        sr = sr + extra
        kr = np.where(inside, kr, 0.0)
    else:
        vr = np.where(inside, vr, 0.0)
    return Reference(
        t=t,
        x=x,
        y=y,
        heading=ph,
        speed=vr,
        curvature=kr,
        yaw_rate=vr * kr,
        s=sr,
        path_xy=xy,
        path_s=s,
        dt=float(dt),
        departures=departures,
    )


def find_cusps(
    path_xy: np.ndarray, *, turn_deg: float = 150.0, within_m: float = 0.05
) -> list[tuple[float, float, float]]:
    """Where a path reverses on itself (an out-and-back walk's turning point).

    A cusp is a turn of more than ``turn_deg`` within ``within_m`` of arc: no robot that rolls
    forward can follow it, however it is widened locally; the way back is a reverse drive.

    Returns
    -------
    list of (s, x, y)
        Arc length [m] and position [m] of each cusp, in order (none: an empty list).
    """
    step = min(0.005, within_m / 4)
    try:
        xy, s = resample_path(path_xy, step)
    except ControlError:
        return []
    d = np.diff(xy, axis=0)
    h = np.arctan2(d[:, 1], d[:, 0])
    k = max(round(within_m / step), 1)
    if h.shape[0] <= k:
        return []
    turn = np.abs((h[k:] - h[:-k] + np.pi) % (2 * np.pi) - np.pi)
    out: list[tuple[float, float, float]] = []
    for a, b in _runs(turn > math.radians(turn_deg), math.ceil(0.2 / step)):
        i = min((a + b) // 2 + k // 2, xy.shape[0] - 1)
        out.append((float(s[i]), float(xy[i, 0]), float(xy[i, 1])))
    return out


def c_shape_path(
    *,
    radius: float = 1.5,
    speed: float = 0.4,
    duration_s: float = 20.0,
    direction: str = "left",
    ds: float = 0.001,
) -> np.ndarray:
    """The benchmark C-shape: a semicircle of ``radius`` then a straight, as points.

    Starts at the origin heading +x; ``direction="left"`` turns counter-clockwise (the sense of
    the ``drift`` disturbance), ``"right"`` clockwise (against it: the harder case). The straight
    is long enough for ``duration_s`` at ``speed`` plus 0.5 m.

    Returns
    -------
    np.ndarray
        Shape (N, 2) [m], spacing about ``ds``.
    """
    if direction not in ("left", "right"):
        raise ControlError(f"direction must be 'left' or 'right', got {direction!r}")
    sgn = 1.0 if direction == "left" else -1.0
    arc = math.pi * radius
    n_arc = math.ceil(arc / ds)
    a = np.linspace(0.0, math.pi, n_arc + 1)
    arc_xy = np.column_stack([radius * np.sin(a), sgn * radius * (1 - np.cos(a))])
    straight = max(speed * duration_s - arc + 0.5, 0.5)
    n_st = math.ceil(straight / ds)
    xs = np.linspace(0.0, straight, n_st + 1)[1:]
    st_xy = np.column_stack([-xs, np.full_like(xs, sgn * 2 * radius)])
    return np.vstack([arc_xy, st_xy])
