"""BIT-6NAZA: six independently steered wheels, kinematics from first principles.

The robot of the mobile-robot paper: J. Li, J. Wang, S. Wang and C. Yang, "Human–robot skill
transmission for mobile robot via learning by demonstration", Neural Computing and Applications
(2021), doi:10.1007/s00521-021-06449-x ("Li et al. 2021"; equation numbers are its own).

Body frame: origin at the centroid (middle axle, half-way between the sides), x forward, y to the
left, z up. The wheels sit at ``x ∈ {+L/2, 0, −L/2}`` (front, middle, rear) and ``y = ±W/2``.
Numbering (the studio's own, *not* the paper's): 1 front-left, 2 middle-left, 3 rear-left,
4 front-right, 5 middle-right, 6 rear-right; ``WHEEL_NAMES`` and the mesh nodes carry it. The
paper's steering relation θ₁ = θ₅ (the two inner steering wheels of a turn) puts its wheels 1 and
5 at the front and rear of one side, so its 1 and 5 are this module's 1 and 3 (front-left and
rear-left, for a left turn; the right side's 4 and 6 mirror them). The paper's numbers for the
other wheels are not fixed by the equations the studio uses, so the studio keeps its numbering.

Turning model
-------------
The front and rear wheels steer symmetrically, so the instantaneous centre of rotation (ICR) lies
on the line of the middle axle, at ``(0, R)`` in the body frame, ``R = v/ω`` (signed: R > 0 is a
left turn). A rigid body moving with forward speed ``v`` and yaw rate ``ω`` gives the point
``p_i = (x_i, y_i)`` the velocity

    V_i = (v − ω y_i,  ω x_i) = ω · (R − y_i, x_i),

which is perpendicular to ``p_i − ICR = (x_i, y_i − R)``: tangent to the circle about the ICR
(the no-side-slip condition). Each wheel is steered along ``V_i`` and spun at ``|V_i|``:

    δ_i = atan2(ω x_i, v − ω y_i)   (folded into (−π/2, π/2], the speed taking the sign),
    s_i = |ω| · |p_i − ICR|.

The steering input ``δ`` of the paper is the angle of the *inner* front wheel. For a left turn
the inner front wheel is at ``(L/2, W/2)``: ``tan δ = (L/2)/(R − W/2)``, so

    R = W/2 + L/(2 tan δ)                    (Li et al. 2021, eq. 23)
    κ = 1/R = 2 tan δ / (W tan δ + L)          (curvature of the centroid's path)
    ω = v κ = 2 v tan δ / (W tan δ + L)        (Li et al. 2021, eq. 28)

and for a right turn the same with ``|δ|`` and the sign flipped. The outer front wheel steers
``atan((L/2)/(R + W/2))``, the middle wheels stay straight, the rear wheels mirror the front.
The centroid moves on ``ẋ = v cos φ, ẏ = v sin φ, φ̇ = ω`` (Li et al. 2021, eq. 35).

The paper's eq. 31 and 34 print the inner and outer wheels' radii about the ICR as R ∓ W; with W
the track (wheels at ±W/2) its own eq. 32–33 need R ∓ W/2, so eq. 31/34 are read as a typo and
this module uses R ∓ W/2 (``wheel_states`` takes each wheel's angle from its position
``y_i = ±W/2``; ``tests/robot/test_bit6naza.py`` checks the inner front wheel against δ and
the outer one against ``atan((L/2)/(R + W/2))``).

The paper's "400 r/min" (its wheel motors) is not a figure of this model: with the 0.09 m wheel
radius (an estimate) it would be 3.8 m/s, against the 0.4 m/s cruise speed and the paper's
0.6 m/s speed limit (42 and 64 r/min at the wheel). It is read as the motor speed before a
reduction gear the paper does not give, and recorded as such in
``robots/bit6naza/bit6naza.json`` (``paper_not_used``); the speed limits bound the model.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from studio.errors import ConfigError

#: The shipped description, ``robots/bit6naza/bit6naza.json`` at the repository root.
DEFAULT_DESCRIPTION = Path(__file__).resolve().parents[2] / "robots" / "bit6naza" / "bit6naza.json"

WHEEL_NAMES: tuple[str, ...] = (
    "wheel_1_front_left",
    "wheel_2_middle_left",
    "wheel_3_rear_left",
    "wheel_4_front_right",
    "wheel_5_middle_right",
    "wheel_6_rear_right",
)


@dataclass(frozen=True)
class Bit6NazaParams:
    """Dimensions and limits of the BIT-6NAZA (see ``robots/bit6naza/bit6naza.json``).

    Every figure is a parameter; the shipped values are estimates (dimensions) or the paper's
    limits under the unit interpretation of ``docs/control.md``.

    Attributes
    ----------
    wheelbase_m
        L, front axle to rear axle [m].
    track_m
        W, left to right wheel centres [m].
    wheel_radius_m, wheel_width_m
        Wheel size [m].
    body_length_m, body_width_m, body_height_m, ground_clearance_m
        Body box [m] (for the mesh only).
    speed_min_mps, speed_max_mps
        Box on the speed command u1 [m/s].
    steer_min_rad, steer_max_rad
        Box on the steering command u2, the inner front wheel's signed angle [rad].
    dspeed_max_mps
        |Δu1| per control step [m/s per step].
    dsteer_max_rad
        |Δu2| per control step [rad per step].
    control_period_s
        T [s].
    description
        The description file it was read from (None when built in code); not compared.

    It satisfies :class:`studio.robot.contract.MobileRobot` (name ``"bit6naza"``).
    """

    wheelbase_m: float = 0.50
    track_m: float = 0.48
    wheel_radius_m: float = 0.09
    wheel_width_m: float = 0.06
    body_length_m: float = 0.70
    body_width_m: float = 0.38
    body_height_m: float = 0.18
    ground_clearance_m: float = 0.08
    speed_min_mps: float = -0.4
    speed_max_mps: float = 0.6
    steer_min_rad: float = math.radians(-25.0)
    steer_max_rad: float = math.radians(32.0)
    dspeed_max_mps: float = 0.03
    dsteer_max_rad: float = 0.07
    control_period_s: float = 0.01
    description: Path | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("wheelbase_m", "track_m", "wheel_radius_m", "control_period_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"BIT-6NAZA {name} must be > 0, got {getattr(self, name)}")
        if not self.speed_min_mps < 0 < self.speed_max_mps:
            raise ConfigError("BIT-6NAZA speed limits must bracket 0")
        if not -math.pi / 2 < self.steer_min_rad < 0 < self.steer_max_rad < math.pi / 2:
            raise ConfigError("BIT-6NAZA steering limits must bracket 0 and stay within ±90°")
        if not (self.dspeed_max_mps > 0 and self.dsteer_max_rad > 0):
            raise ConfigError("BIT-6NAZA increment limits must be > 0")

    # ------------------------------------------------------------------ the robot contract
    @property
    def name(self) -> str:
        """Registry name (:func:`studio.robot.contract.load_robot`)."""
        return "bit6naza"

    @property
    def kind(self) -> Literal["mobile"]:
        """A mobile robot (:class:`studio.robot.contract.MobileRobot`)."""
        return "mobile"

    @property
    def motion(self) -> Literal["floor_path"]:
        """A learned skill becomes a floor path that ``control.track`` follows."""
        return "floor_path"

    def limits(self) -> dict[str, Any]:
        """The command box, the per-step increments and the period, SI units in the keys."""
        return {
            "speed_min_mps": self.speed_min_mps,
            "speed_max_mps": self.speed_max_mps,
            "steer_min_rad": self.steer_min_rad,
            "steer_max_rad": self.steer_max_rad,
            "dspeed_max_mps": self.dspeed_max_mps,
            "dsteer_max_rad": self.dsteer_max_rad,
            "control_period_s": self.control_period_s,
        }

    def glb(self) -> bytes:
        """The mesh of :func:`studio.robot.mesh.build_scene` (body box, six wheel nodes) as GLB."""
        from studio.robot.mesh import build_scene  # trimesh is only needed for the mesh

        return bytes(build_scene(self).export(file_type="glb"))

    # ------------------------------------------------------------------ wheel positions
    def wheel_positions(self) -> np.ndarray:
        """Wheel contact points in the body frame, shape (6, 2) [m], in ``WHEEL_NAMES`` order.

        The studio's numbering, not the paper's (module docstring: the paper's 1 and 5 are rows
        0 and 2 here).
        """
        a, b = self.wheelbase_m / 2, self.track_m / 2
        return np.array([[a, b], [0.0, b], [-a, b], [a, -b], [0.0, -b], [-a, -b]])

    # ------------------------------------------------------------------ turning model
    def curvature_from_steer(self, delta: float) -> float:
        """Centroid path curvature κ [1/m] of inner-front-wheel angle ``delta`` [rad].

        κ = sign(δ) · 2 tan|δ| / (W tan|δ| + L). Monotone, odd, κ(0) = 0.
        """
        t = math.tan(abs(delta))
        return math.copysign(2.0 * t / (self.track_m * t + self.wheelbase_m), delta)

    def steer_from_curvature(self, kappa: float) -> float:
        """Inverse of :meth:`curvature_from_steer`: δ [rad] for curvature ``kappa`` [1/m].

        From κ (W t + L) = 2 t: t = κ L / (2 − κ W) with κ ≥ 0, t = tan|δ|. Valid for |κ| < 2/W
        (beyond that the ICR would lie inside the wheel track).
        """
        k = abs(kappa)
        if k * self.track_m >= 2.0:
            raise ConfigError(f"curvature {kappa} 1/m needs the ICR inside the track")
        return math.copysign(math.atan(k * self.wheelbase_m / (2.0 - k * self.track_m)), kappa)

    def dsteer_dcurvature_max(self) -> float:
        """max |dδ/dκ| over the steering box [rad·m].

        With t = tan|δ|: dκ/dδ = 2 L (1 + t²) / (W t + L)², whose derivative in t has the sign of
        L t − W. So dκ/dδ falls from 2/L at δ = 0 to a minimum at t = W/L and rises after; the
        largest dδ/dκ on the box is at t* = min(tan δ_max, W/L). Used to turn the paper's |Δδ|
        limit into a conservative, constant |Δκ| limit for the MPC.
        """
        t_box = math.tan(max(abs(self.steer_min_rad), abs(self.steer_max_rad)))
        t = min(t_box, self.track_m / self.wheelbase_m)
        dk = 2.0 * self.wheelbase_m * (1.0 + t * t) / (self.track_m * t + self.wheelbase_m) ** 2
        return 1.0 / dk

    @property
    def curvature_min(self) -> float:
        """κ at the steering lower bound [1/m] (tightest right turn, negative)."""
        return self.curvature_from_steer(self.steer_min_rad)

    @property
    def curvature_max(self) -> float:
        """κ at the steering upper bound [1/m] (tightest left turn)."""
        return self.curvature_from_steer(self.steer_max_rad)

    def min_turn_radius(self) -> tuple[float, float]:
        """Smallest centroid turning radius (left, right) [m]."""
        return 1.0 / self.curvature_max, -1.0 / self.curvature_min

    def yaw_rate(self, v: float, delta: float) -> float:
        """ω = v κ(δ) [rad/s] (Li et al. 2021, eq. 28); speed ``v`` [m/s], steer ``delta`` [rad]."""
        return v * self.curvature_from_steer(delta)

    def wheel_states(self, v: float, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """Each wheel's steering angle and rolling speed for the body command (v, ω).

        Parameters
        ----------
        v
            Centroid forward speed [m/s].
        omega
            Yaw rate [rad/s].

        Returns
        -------
        angles
            Shape (6,), steering angles [rad] in (−π/2, π/2] (0 = straight ahead).
        speeds
            Shape (6,), signed rolling speeds [m/s] (negative = rolling backwards).

        Notes
        -----
        ``V_i = (v − ω y_i, ω x_i)``, tangent to the wheel's circle about the ICR ``(0, v/ω)``;
        the angle is folded into (−π/2, π/2] so that a wheel never turns round, the speed taking
        the sign instead.
        """
        p = self.wheel_positions()
        vx = v - omega * p[:, 1]
        vy = omega * p[:, 0]
        angles = np.arctan2(vy, vx)
        speeds = np.hypot(vx, vy)
        back = angles > np.pi / 2
        back |= angles <= -np.pi / 2
        angles = np.where(angles > np.pi / 2, angles - np.pi, angles)
        angles = np.where(angles <= -np.pi / 2, angles + np.pi, angles)
        speeds = np.where(back, -speeds, speeds)
        return angles, speeds

    def wheel_spin_rates(self, v: float, omega: float) -> np.ndarray:
        """Wheel spin rates [rad/s], shape (6,): rolling speed / wheel radius."""
        return self.wheel_states(v, omega)[1] / self.wheel_radius_m


def _value(section: dict[str, object], key: str, path: str) -> float:
    try:
        entry = section[key]
        value = entry["value"] if isinstance(entry, dict) else entry
        return float(value)  # type: ignore[arg-type]
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: missing or non-numeric '{key}'") from exc


def load_bit6naza(path: str | Path | None = None) -> Bit6NazaParams:
    """Read a BIT-6NAZA description (JSON, see ``robots/bit6naza/bit6naza.json``).

    Reads ``geometry`` and ``limits`` (each entry ``{"value", "source", "doc"}``, ``source``
    ``"paper"`` or ``"estimate"``); other top-level keys (``note``, ``wheel_numbering``,
    ``paper_not_used``: the paper's 400 r/min motor speed, which no figure here derives from)
    are documentation and are not read.

    Parameters
    ----------
    path
        The JSON file; the shipped description when None.

    Raises
    ------
    ConfigError
        Unreadable file, missing field or a value out of range (one line naming the field).
    """
    p = Path(path) if path is not None else DEFAULT_DESCRIPTION
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read robot description ({exc})") from exc
    if not isinstance(doc, dict) or "geometry" not in doc or "limits" not in doc:
        raise ConfigError(f"{p}: expected an object with 'geometry' and 'limits'")
    g, lim = doc["geometry"], doc["limits"]
    return Bit6NazaParams(
        wheelbase_m=_value(g, "wheelbase_m", str(p)),
        track_m=_value(g, "track_m", str(p)),
        wheel_radius_m=_value(g, "wheel_radius_m", str(p)),
        wheel_width_m=_value(g, "wheel_width_m", str(p)),
        body_length_m=_value(g, "body_length_m", str(p)),
        body_width_m=_value(g, "body_width_m", str(p)),
        body_height_m=_value(g, "body_height_m", str(p)),
        ground_clearance_m=_value(g, "ground_clearance_m", str(p)),
        speed_min_mps=_value(lim, "speed_min_mps", str(p)),
        speed_max_mps=_value(lim, "speed_max_mps", str(p)),
        steer_min_rad=math.radians(_value(lim, "steer_min_deg", str(p))),
        steer_max_rad=math.radians(_value(lim, "steer_max_deg", str(p))),
        dspeed_max_mps=_value(lim, "dspeed_max_mps_per_step", str(p)),
        dsteer_max_rad=_value(lim, "dsteer_max_rad_per_step", str(p)),
        control_period_s=_value(lim, "control_period_s", str(p)),
        description=p,
    )
