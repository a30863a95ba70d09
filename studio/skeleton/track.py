"""The ground track (the CoG projected on the floor) and the floor → workspace transform."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from studio.errors import ConfigError, DataError
from studio.skeleton.clean import Skeleton
from studio.skeleton.cog import CogResult, Sex, centre_of_gravity
from studio.skeleton.floor import FloorFit


@dataclass(frozen=True)
class GroundTrack:
    """The demonstrator's centre of gravity on the floor.

    Attributes
    ----------
    times
        ``(T,)`` seconds (the skeleton's uniform clock).
    xy
        ``(T, 2)`` metres in the floor frame (x forward from the sensor, y left); NaN where the
        CoG is unknown.
    height
        ``(T,)`` CoG height above the floor (m).
    method
        ``(T,)`` int8 CoG method codes (see :class:`~studio.skeleton.cog.CogResult`).
    """

    times: np.ndarray
    xy: np.ndarray
    height: np.ndarray
    method: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """``(T,)`` bool: frames with a position."""
        return np.isfinite(self.xy).all(axis=1)

    @property
    def length_m(self) -> float:
        """Path length: ``Σ |xy_{k+1} - xy_k|`` over consecutive valid frames (m)."""
        return polyline_length(self.xy)

    @property
    def bbox_m(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of the valid frames (m); NaNs if none."""
        ok = self.valid
        if not ok.any():
            return (math.nan,) * 4  # type: ignore[return-value]
        lo, hi = self.xy[ok].min(axis=0), self.xy[ok].max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def between(self, start_s: float, end_s: float) -> tuple[np.ndarray, np.ndarray]:
        """``(times (n,), xy (n, 2))`` of the valid frames with ``start_s <= t <= end_s``."""
        sel = (self.times >= start_s - 1e-9) & (self.times <= end_s + 1e-9) & self.valid
        return self.times[sel].copy(), self.xy[sel].copy()


def polyline_length(xy: np.ndarray) -> float:
    """``Σ |p_{k+1} - p_k|`` of points ``(N, D)`` (m); steps touching a NaN point count 0."""
    return float(np.nansum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))


def ground_track(
    skeleton: Skeleton, floor: FloorFit, *, sex: Sex = "male", cog: CogResult | None = None
) -> GroundTrack:
    """Project the centre of gravity onto the floor, in the floor frame.

    ``p_floor = R p + t`` (:meth:`FloorFit.to_floor`); the ground point is its (x, y), which is
    the orthogonal projection ``p - (n · p + d) n`` written in floor coordinates, and z is the
    CoG height.

    Parameters
    ----------
    skeleton
        Cleaned body in the sensor frame.
    floor
        The floor fit of the same recording.
    sex
        de Leva table column.
    cog
        A precomputed :func:`~studio.skeleton.cog.centre_of_gravity` result, if any.
    """
    res = cog or centre_of_gravity(skeleton.positions, sex=sex)
    pf = floor.to_floor(res.points)
    return GroundTrack(
        times=skeleton.times, xy=pf[:, :2].copy(), height=pf[:, 2].copy(), method=res.method
    )


@dataclass(frozen=True)
class WorkspaceTransform:
    """Similarity transform from the floor frame into the robot's workspace (2-D).

    .. math:: q = s\\, R(θ)\\, p + o, \\qquad p = R(θ)^T (q - o) / s

    Attributes
    ----------
    scale
        ``s`` > 0 (workspace metres per floor metre).
    rotation_rad
        ``θ`` counter-clockwise (rad).
    offset_xy
        ``o`` (m, workspace frame).
    """

    scale: float = 1.0
    rotation_rad: float = 0.0
    offset_xy: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ConfigError(f"workspace scale must be a finite number > 0, got {self.scale}")
        if not math.isfinite(self.rotation_rad):
            raise ConfigError(f"workspace rotation must be finite, got {self.rotation_rad}")
        off = tuple(float(v) for v in self.offset_xy)
        if len(off) != 2 or not all(math.isfinite(v) for v in off):
            raise ConfigError(f"workspace offset must be two finite numbers, got {self.offset_xy}")
        object.__setattr__(self, "offset_xy", off)
        object.__setattr__(self, "scale", float(self.scale))
        object.__setattr__(self, "rotation_rad", float(self.rotation_rad))

    @property
    def matrix(self) -> np.ndarray:
        """``(2, 2)`` ``s R(θ)``."""
        c, s = math.cos(self.rotation_rad), math.sin(self.rotation_rad)
        return self.scale * np.array([[c, -s], [s, c]])

    def apply(self, xy: np.ndarray) -> np.ndarray:
        """Floor → workspace for ``(..., 2)`` points."""
        xy = np.asarray(xy, dtype=float)
        if xy.shape[-1] != 2:
            raise DataError(f"points must be (..., 2), got {xy.shape}")
        return xy @ self.matrix.T + np.asarray(self.offset_xy)

    def inverse(self, xy: np.ndarray) -> np.ndarray:
        """Workspace → floor for ``(..., 2)`` points."""
        xy = np.asarray(xy, dtype=float)
        if xy.shape[-1] != 2:
            raise DataError(f"points must be (..., 2), got {xy.shape}")
        return (xy - np.asarray(self.offset_xy)) @ np.linalg.inv(self.matrix).T

    def inverted(self) -> WorkspaceTransform:
        """The transform that undoes this one."""
        inv_s = 1.0 / self.scale
        c, s = math.cos(-self.rotation_rad), math.sin(-self.rotation_rad)
        ox, oy = self.offset_xy
        return WorkspaceTransform(
            inv_s, -self.rotation_rad, (-inv_s * (c * ox - s * oy), -inv_s * (s * ox + c * oy))
        )

    def to_dict(self) -> dict[str, object]:
        return {
            "scale": self.scale,
            "rotation_rad": self.rotation_rad,
            "offset_xy": list(self.offset_xy),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> WorkspaceTransform:
        """Inverse of :meth:`to_dict`; unknown or badly typed keys raise :class:`ConfigError`."""
        allowed = {"scale", "rotation_rad", "offset_xy"}
        extra = set(data) - allowed
        if extra:
            raise ConfigError(f"workspace transform: unknown key(s) {sorted(extra)}")
        try:
            scale = float(data.get("scale", 1.0))  # type: ignore[arg-type]
            rot = float(data.get("rotation_rad", 0.0))  # type: ignore[arg-type]
            off = data.get("offset_xy", (0.0, 0.0))
            ox, oy = (float(v) for v in off)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            raise ConfigError(f"workspace transform: bad values in {dict(data)}") from None
        return cls(scale, rot, (ox, oy))

    @classmethod
    def fit_box(
        cls,
        xy: np.ndarray,
        box: tuple[float, float, float, float],
        *,
        rotation_rad: float = 0.0,
        margin: float = 0.0,
        allow_upscale: bool = False,
    ) -> WorkspaceTransform:
        """The transform that centres the points ``(N, 2)`` in ``box = (x0, y0, x1, y1)``.

        The scale is the largest that fits the rotated points inside the box less ``margin`` on
        each side, capped at 1 unless ``allow_upscale``.
        """
        pts = np.asarray(xy, dtype=float)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if pts.shape[0] == 0:
            raise DataError("no finite points to fit into the workspace")
        x0, y0, x1, y1 = box
        w, h = x1 - x0 - 2 * margin, y1 - y0 - 2 * margin
        if w <= 0 or h <= 0:
            raise ConfigError(f"workspace box {box} with margin {margin} is empty")
        rot = cls(1.0, rotation_rad).apply(pts)
        lo, hi = rot.min(axis=0), rot.max(axis=0)
        ext = np.maximum(hi - lo, 1e-9)
        s = float(min(w / ext[0], h / ext[1]))
        if not allow_upscale:
            s = min(s, 1.0)
        centre = 0.5 * (lo + hi) * s
        target = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        off = target - centre
        return cls(s, rotation_rad, (float(off[0]), float(off[1])))
