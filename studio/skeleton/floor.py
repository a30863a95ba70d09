"""The floor plane, the sensor's height and tilt, and the camera → floor frame transform.

Order of preference (``mode="auto"``):

1. ``"fit"`` — a RANSAC plane through the stance samples of the foot joints, refitted by least
   squares on its inliers, accepted when the feet spread over at least ``min_spread_m`` (0.5 m:
   a person standing still puts both feet within about 0.3 m, and a plane through two foot
   clusters is not determined), enough samples are inliers and the residual is small. When the
   feet lie along a strip (a straight walk, two planted feet) the roll about the strip is taken
   from a rough "up" (:func:`up_hint`) instead of the few centimetres of lateral spread.
2. ``"given"`` — the sensor height and tilt the operator typed in.
3. ``"default"`` — up from the CoG over the feet (or the trunk axis) and the floor through the
   planted foot samples
   (or, with no trunk or feet, a 1.0 m high sensor with no tilt); ``ok`` is False.

Floor frame: z up (the plane normal), origin on the floor under the sensor, x forward = the
optical axis (camera +z) projected on the floor, y = z × x (to the left), right-handed, metres.
A point maps as ``p_floor = R @ p_camera + t`` with ``t = (0, 0, height)``.

Plane convention: ``n · p + d = 0`` on the floor with the unit normal ``n`` pointing up, so the
sensor (the camera origin) is ``d`` metres above the floor.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from studio.errors import ConfigError, DataError
from studio.skeleton.clean import Skeleton
from studio.skeleton.cog import centre_of_gravity
from studio.skeleton.model import JOINT_INDEX

FloorMethod = Literal["fit", "given", "default"]

_FEET = (JOINT_INDEX["FootLeft"], JOINT_INDEX["FootRight"])
_ANKLES = (JOINT_INDEX["AnkleLeft"], JOINT_INDEX["AnkleRight"])

#: Height of the Kinect v2 Foot joint above the floor when the foot is planted (m). An assumption,
#: not a measured constant: the SDK puts the joint on the forefoot near the sole. The synthetic
#: demonstrator uses the same figure.
FOOT_JOINT_HEIGHT_M = 0.02
#: Ankle joint centre above the floor, as a fraction of body height (lateral malleolus height
#: 0.039 H, Drillis & Contini 1966 via Winter 2009, Fig. 4.1); used only when no foot joint exists.
ANKLE_HEIGHT_FRACTION = 0.039
DEFAULT_HEIGHT_M = 1.0


@dataclass(frozen=True)
class FloorOptions:
    """Parameters of :func:`fit_floor`.

    Attributes
    ----------
    min_spread_m
        Smallest extent of the foot inliers along their major axis for a fit.
    min_minor_spread_m
        Below this lateral extent the roll about the major axis comes from the trunk axis.
    inlier_threshold_m
        RANSAC inlier distance; Kinect foot joints jitter by 5 to 10 mm.
    min_inlier_fraction, max_residual_m
        Quality gates of an accepted fit (fraction of foot samples, RMS distance of inliers).
    stance_speed_m_s
        Foot samples faster than this are swing phase and not used.
    foot_joint_height_m
        Planted foot joint height above the floor (see :data:`FOOT_JOINT_HEIGHT_M`).
    iterations, max_points, seed
        RANSAC hypotheses, subsample size and the seed of its ``numpy.random.Generator``.
    """

    min_spread_m: float = 0.5
    min_minor_spread_m: float = 0.3
    inlier_threshold_m: float = 0.02
    min_inlier_fraction: float = 0.4
    max_residual_m: float = 0.02
    stance_speed_m_s: float = 0.3
    foot_joint_height_m: float = FOOT_JOINT_HEIGHT_M
    iterations: int = 256
    max_points: int = 3000
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("min_spread_m", "inlier_threshold_m", "max_residual_m", "stance_speed_m_s"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ConfigError(f"floor option {name} must be > 0, got {value}")
        if not 0 < self.min_inlier_fraction <= 1:
            raise ConfigError(
                "floor option min_inlier_fraction must be in (0, 1], "
                f"got {self.min_inlier_fraction}"
            )
        if self.iterations < 1 or self.max_points < 3:
            raise ConfigError("floor options iterations must be >= 1 and max_points >= 3")


@dataclass(frozen=True)
class FloorFit:
    """The floor and the rigid transform from the sensor frame into the floor frame.

    Attributes
    ----------
    normal
        ``(3,)`` unit floor normal in the sensor frame, pointing up.
    offset
        ``d`` in ``n · p + d = 0`` (m); equals ``height_m``.
    height_m
        Sensor height above the floor (m).
    tilt_deg
        Pitch of the optical axis below the horizontal (degrees, positive = looking down).
    roll_deg
        Rotation of the sensor about its optical axis (degrees, positive when the floor normal
        leans towards camera +x).
    ok
        True for an accepted fit or operator-given values; False for the default estimate.
    method
        ``"fit"``, ``"given"`` or ``"default"``.
    rotation
        ``(3, 3)`` ``R`` with rows the floor axes x, y, z in sensor coordinates.
    translation
        ``(3,)`` ``t`` so that ``p_floor = R p + t``.
    inlier_fraction, residual_m, spread_m, n_points
        Fit diagnostics (NaN / 0 when no fit ran): fraction of foot samples within the inlier
        threshold, RMS inlier distance, extent along the major and minor in-plane axes, samples.
    note
        One line on how the result was obtained.
    """

    normal: np.ndarray
    offset: float
    height_m: float
    tilt_deg: float
    roll_deg: float
    ok: bool
    method: FloorMethod
    rotation: np.ndarray
    translation: np.ndarray
    inlier_fraction: float = float("nan")
    residual_m: float = float("nan")
    spread_m: tuple[float, float] = (float("nan"), float("nan"))
    n_points: int = 0
    note: str = ""
    attempts: tuple[str, ...] = field(default_factory=tuple)

    def to_floor(self, points: np.ndarray) -> np.ndarray:
        """Map sensor-frame points ``(..., 3)`` into the floor frame: ``R p + t``."""
        return points @ self.rotation.T + self.translation

    def to_sensor(self, points: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_floor`: ``R^T (p - t)``."""
        return (points - self.translation) @ self.rotation

    def as_dict(self) -> dict[str, object]:
        return {
            "method": self.method,
            "ok": self.ok,
            "height_m": self.height_m,
            "tilt_deg": self.tilt_deg,
            "roll_deg": self.roll_deg,
            "normal": self.normal.tolist(),
            "offset": self.offset,
            "inlier_fraction": self.inlier_fraction,
            "residual_m": self.residual_m,
            "spread_m": list(self.spread_m),
            "n_points": self.n_points,
            "note": self.note,
        }


# ---------------------------------------------------------------------------------------------
# Pure geometry
# ---------------------------------------------------------------------------------------------


def normal_from_tilt(tilt_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    """Up direction in Kinect camera coordinates for a sensor pitched down by ``tilt_deg``.

    With camera axes x left, y up, z forward, a pitch θ down and a roll φ::

        n = (sin φ cos θ, cos φ cos θ, -sin θ)

    (θ = φ = 0 gives ``(0, 1, 0)``.)
    """
    th, ph = np.radians(tilt_deg), np.radians(roll_deg)
    return np.array([np.sin(ph) * np.cos(th), np.cos(ph) * np.cos(th), -np.sin(th)])


def tilt_roll_deg(normal: np.ndarray) -> tuple[float, float]:
    """Inverse of :func:`normal_from_tilt`: ``θ = asin(-n_z)``, ``φ = atan2(n_x, n_y)`` (deg)."""
    n = normal / np.linalg.norm(normal)
    return float(np.degrees(np.arcsin(np.clip(-n[2], -1, 1)))), float(
        np.degrees(np.arctan2(n[0], n[1]))
    )


def floor_frame(normal: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``R`` and translation ``t`` from the sensor frame into the floor frame.

    ``z = n``; ``x = (e_z - (e_z · n) n) / |…|`` the optical axis projected on the floor;
    ``y = z × x``; ``R = [x; y; z]`` (rows). The origin is the foot of the perpendicular from the
    sensor, ``o = -d n``, so ``t = -R o = (0, 0, d)``.

    Raises
    ------
    DataError
        When the optical axis is (nearly) perpendicular to the floor.
    """
    n = normal / np.linalg.norm(normal)
    ez = np.array([0.0, 0.0, 1.0])
    x = ez - (ez @ n) * n
    norm = np.linalg.norm(x)
    if norm < 1e-3:
        raise DataError("the sensor looks straight at the floor: no forward direction")
    x /= norm
    y = np.cross(n, x)
    rot = np.vstack([x, y, n])
    return rot, np.array([0.0, 0.0, float(offset)])


def fit_plane_lsq(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Total-least-squares plane through ``(N, 3)`` points.

    Minimises ``Σ (n · p_i + d)²`` with ``|n| = 1``: ``n`` is the right singular vector of the
    centred points with the smallest singular value, ``d = -n · mean(p)``.
    """
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    n = vt[-1]
    return n, float(-n @ centre)


def fit_plane_ransac(
    points: np.ndarray,
    *,
    threshold_m: float = 0.02,
    iterations: int = 256,
    rng: np.random.Generator,
    refits: int = 3,
) -> tuple[np.ndarray, float, np.ndarray]:
    """RANSAC plane (Fischler & Bolles 1981) refined by least squares on its inliers.

    Each hypothesis is the plane through three random points,
    ``n = (p_2 - p_1) × (p_3 - p_1) / |…|``; the one with most points within ``threshold_m``
    wins, then :func:`fit_plane_lsq` is refitted on the inliers ``refits`` times.
    All hypotheses are scored at once (``(iterations, N)`` distances).

    Returns
    -------
    (normal (3,), d, inliers (N,) bool)
    """
    n_pts = points.shape[0]
    if n_pts < 3:
        raise DataError(f"a plane needs 3 points, got {n_pts}")
    idx = rng.integers(0, n_pts, size=(iterations, 3))
    p1, p2, p3 = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    normals = np.cross(p2 - p1, p3 - p1)
    norms = np.linalg.norm(normals, axis=1)
    good = norms > 1e-9
    if not good.any():
        raise DataError("foot points are all collinear: no plane")
    normals = normals[good] / norms[good, None]
    ds = -np.einsum("ij,ij->i", normals, p1[good])
    dist = np.abs(points @ normals.T + ds)  # (N, H)
    counts = (dist < threshold_m).sum(axis=0)
    best = int(np.argmax(counts))
    inliers = dist[:, best] < threshold_m
    n, d = normals[best], float(ds[best])
    for _ in range(refits):
        if inliers.sum() < 3:
            break
        n, d = fit_plane_lsq(points[inliers])
        inliers = np.abs(points @ n + d) < threshold_m
    return n, d, inliers


def in_plane_spread(points: np.ndarray, normal: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Extent (5th to 95th percentile) along the major and minor in-plane axes, and the major axis.

    Returns
    -------
    (major_m, minor_m, axis (3,))
    """
    flat = points - np.outer(points @ normal, normal)
    centred = flat - flat.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    major, minor = vt[0], vt[1]
    ext = [float(np.subtract(*np.percentile(centred @ ax, [95, 5]))) for ax in (major, minor)]
    return ext[0], ext[1], major


# ---------------------------------------------------------------------------------------------
# From a skeleton
# ---------------------------------------------------------------------------------------------


def trunk_up(skeleton: Skeleton) -> np.ndarray | None:
    """Median trunk axis ``SpineShoulder - SpineBase`` (unit, ``(3,)``), or None if never seen.

    Standing and walking people hold the trunk within a few degrees of vertical; the median over
    frames removes bending and arm movements. (SpineShoulder falls back to the mid-shoulder
    point.)
    """
    top = skeleton.joint("SpineShoulder").copy()
    mid = 0.5 * (skeleton.joint("ShoulderLeft") + skeleton.joint("ShoulderRight"))
    bad = ~np.isfinite(top).all(axis=1)
    top[bad] = mid[bad]
    axis = top - skeleton.joint("SpineBase")
    norms = np.linalg.norm(axis, axis=1)
    ok = np.isfinite(norms) & (norms > 0.1)
    if ok.sum() < 3:
        return None
    m = np.median(axis[ok] / norms[ok, None], axis=0)
    return m / np.linalg.norm(m)


def balance_up(skeleton: Skeleton) -> np.ndarray | None:
    """Unit ``(3,)`` from the base of support to the centre of gravity, medians over frames.

    In quasi-static balance (standing, squatting, and on average over a walk) the CoG lies over
    the base of support; the base is taken as the mean of the ankle and Foot joints (the midfoot,
    under which the CoG projects within about ±3 cm, i.e. ±2° at a CoG height of 0.9 m). Unlike
    the trunk axis this is not biased by a forward lean (squats lean the trunk by 30 to 45°).
    """
    cog = centre_of_gravity(skeleton.positions).points
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames without any foot joint
        base = np.nanmean(skeleton.positions[:, [*_FEET, *_ANKLES]], axis=1)
    ok = np.isfinite(cog).all(axis=1) & np.isfinite(base).all(axis=1)
    if ok.sum() < 3:
        return None
    v = np.median(cog[ok], axis=0) - np.median(base[ok], axis=0)
    norm = np.linalg.norm(v)
    return v / norm if norm > 0.2 else None


def up_hint(skeleton: Skeleton, *, agree_deg: float = 5.0) -> tuple[np.ndarray | None, str]:
    """A rough "up" ``(3,)`` for the sign and the degenerate directions of the floor, and its name.

    The trunk axis (:func:`trunk_up`) is the more precise of the two when the person is upright,
    because it does not depend on where the SDK puts the foot joints; a forward lean (squats,
    bending) biases it by tens of degrees, while the CoG-over-feet vector (:func:`balance_up`) is
    unbiased by a lean but uncertain by 2 to 3° fore and aft. So: the trunk axis when the two agree
    within ``agree_deg``, else the balance vector, else whichever exists.
    """
    b, t = balance_up(skeleton), trunk_up(skeleton)
    if b is not None and t is not None:
        if np.degrees(np.arccos(np.clip(b @ t, -1.0, 1.0))) <= agree_deg:
            return t, "trunk axis"
        return b, "CoG over the feet (the trunk leans)"
    if b is not None:
        return b, "CoG over the feet"
    return (t, "trunk axis") if t is not None else (None, "")


def stance_points(skeleton: Skeleton, *, stance_speed_m_s: float) -> tuple[np.ndarray, bool]:
    """Planted foot samples ``(N, 3)``, and whether they are foot joints (else ankles).

    Foot joints are used when they have data, else the ankles (lifted by the ankle height of a
    1.7 m person). Filled, flagged and fast (swing-phase) samples are left out.
    """
    for joints, feet in ((_FEET, True), (_ANKLES, False)):
        pts = []
        for j in joints:
            p = skeleton.positions[:, j]
            v = np.full(p.shape[0], np.inf)
            if p.shape[0] > 1:
                v = np.linalg.norm(np.gradient(p, skeleton.times, axis=0), axis=1)
            keep = ~skeleton.gap_mask[:, j] & np.isfinite(p).all(axis=1) & (v < stance_speed_m_s)
            pts.append(p[keep])
        allp = np.concatenate(pts)
        if allp.shape[0] >= 10:
            return allp, feet
    return np.empty((0, 3)), True


def _orient(n: np.ndarray, d: float, skeleton: Skeleton) -> tuple[np.ndarray, float]:
    """Make the normal point up: the body's joints lie above the floor (median signed distance
    of all joint samples positive)."""
    p = skeleton.positions.reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    side = float(np.median(p @ n + d)) if p.size else d
    return (-n, -d) if side < 0 else (n, d)


def _result(
    n: np.ndarray, d: float, *, method: FloorMethod, ok: bool, note: str, **diag: object
) -> FloorFit:
    n = n / np.linalg.norm(n)
    rot, trans = floor_frame(n, d)
    tilt, roll = tilt_roll_deg(n)
    return FloorFit(
        normal=n,
        offset=float(d),
        height_m=float(d),
        tilt_deg=tilt,
        roll_deg=roll,
        ok=ok,
        method=method,
        rotation=rot,
        translation=trans,
        note=note,
        **diag,  # type: ignore[arg-type]
    )


def fit_floor(
    skeleton: Skeleton,
    *,
    sensor_height_m: float | None = None,
    tilt_deg: float | None = None,
    mode: Literal["auto", "fit", "given"] = "auto",
    options: FloorOptions | None = None,
) -> FloorFit:
    """Find the floor under a cleaned skeleton (see the module docstring for the order).

    Parameters
    ----------
    skeleton
        A cleaned body (sensor frame).
    sensor_height_m, tilt_deg
        Operator-given sensor height (m) and pitch (degrees, positive looking down); used when
        the fit is refused, or always with ``mode="given"``. If only one is given, the other
        comes from the data (feet along the given normal, or the trunk axis) or the defaults.
    mode
        ``"auto"``: fit, else given, else default. ``"fit"``: fit or raise. ``"given"``: use the
        operator's values.
    options
        :class:`FloorOptions`.

    Raises
    ------
    ConfigError
        ``mode="given"`` without values, or values out of range.
    DataError
        ``mode="fit"`` and the fit was refused.
    """
    opts = options or FloorOptions()
    if sensor_height_m is not None and not (
        np.isfinite(sensor_height_m) and 0 < sensor_height_m < 10
    ):
        raise ConfigError(f"sensor height must be in (0, 10) m, got {sensor_height_m}")
    if tilt_deg is not None and not (np.isfinite(tilt_deg) and -80 < tilt_deg < 80):
        raise ConfigError(f"tilt must be in (-80, 80) degrees, got {tilt_deg}")
    if mode not in ("auto", "fit", "given"):
        raise ConfigError(f"floor mode must be 'auto', 'fit' or 'given', got {mode!r}")
    given = sensor_height_m is not None or tilt_deg is not None
    if mode == "given" and not given:
        raise ConfigError("floor mode 'given' needs sensor_height_m or tilt_deg")

    hint, hint_name = up_hint(skeleton)
    pts, feet = stance_points(skeleton, stance_speed_m_s=opts.stance_speed_m_s)
    lift = opts.foot_joint_height_m if feet else ANKLE_HEIGHT_FRACTION * 1.7
    attempts: list[str] = []

    if mode != "given":
        refused = ""
        if pts.shape[0] < 10:
            refused = f"only {pts.shape[0]} planted foot samples"
        else:
            rng = np.random.default_rng(opts.seed)
            sub = pts
            if pts.shape[0] > opts.max_points:
                sub = pts[np.linspace(0, pts.shape[0] - 1, opts.max_points).astype(int)]
            try:
                n, d, inl = fit_plane_ransac(
                    sub, threshold_m=opts.inlier_threshold_m, iterations=opts.iterations, rng=rng
                )
            except DataError as exc:
                refused = str(exc)
            else:
                n, d = _orient(n, d, skeleton)
                major, minor, axis = in_plane_spread(sub[inl], n)
                note = "RANSAC + least-squares plane through the planted feet"
                if (
                    major >= opts.min_spread_m
                    and minor < opts.min_minor_spread_m
                    and hint is not None
                ):
                    # A strip of footprints fixes the floor's slope along it but hardly its roll
                    # about it; the rough up, free of its component along the strip, fixes that.
                    constrained = hint - (hint @ axis) * axis
                    n = constrained / np.linalg.norm(constrained)
                    d = float(-np.median(sub[inl] @ n))
                    inl = np.abs(sub @ n + d) < opts.inlier_threshold_m
                    note += f"; roll about the {minor:.2f} m wide strip from the {hint_name}"
                frac = float(inl.mean())
                resid = float(np.sqrt(np.mean((sub[inl] @ n + d) ** 2))) if inl.any() else np.inf
                diag = {
                    "inlier_fraction": frac,
                    "residual_m": resid,
                    "spread_m": (major, minor),
                    "n_points": int(sub.shape[0]),
                }
                if major < opts.min_spread_m:
                    refused = f"feet spread only {major:.2f} m (< {opts.min_spread_m:g} m)"
                elif frac < opts.min_inlier_fraction:
                    refused = f"inlier fraction {frac:.2f} < {opts.min_inlier_fraction:g}"
                elif resid > opts.max_residual_m:
                    refused = (
                        f"residual {resid * 1000:.0f} mm > {opts.max_residual_m * 1000:.0f} mm"
                    )
                else:
                    return _result(n, d + lift, method="fit", ok=True, note=note, **diag)
        attempts.append(f"fit refused: {refused}")
        if mode == "fit":
            raise DataError(f"floor fit refused: {refused}")

    if given:
        if tilt_deg is not None:
            n = normal_from_tilt(tilt_deg)
            tilt_src = "given tilt"
        elif hint is not None:
            n, tilt_src = hint, f"tilt from the {hint_name}"
        else:
            n, tilt_src = normal_from_tilt(0.0), "tilt 0°"
        if sensor_height_m is not None:
            d, h_src = float(sensor_height_m), "given height"
        elif pts.shape[0]:
            d, h_src = float(-np.median(pts @ n)) + lift, "height from the feet"
        else:
            d, h_src = DEFAULT_HEIGHT_M, f"default height {DEFAULT_HEIGHT_M:g} m"
        note = f"operator values ({tilt_src}, {h_src})"
        if attempts:
            note += f"; {attempts[-1]}"
        return _result(n, d, method="given", ok=True, note=note, attempts=tuple(attempts))

    if hint is not None:
        n, src = hint, f"up from the {hint_name}"
    else:
        n, src = normal_from_tilt(0.0), "no trunk: sensor assumed level"
    if pts.shape[0]:
        d = float(-np.median(pts @ n)) + lift
        src += ", floor through the planted feet"
    else:
        d = DEFAULT_HEIGHT_M
        src += f", no feet: height {DEFAULT_HEIGHT_M:g} m assumed"
    note = f"default estimate ({src}); {attempts[-1] if attempts else ''}".rstrip("; ")
    return _result(n, d, method="default", ok=False, note=note, attempts=tuple(attempts))
