"""The Sawyer right arm: kinematic chain from its URDF figures, FK, geometric Jacobian, DLS IK.

Chain (``robots/sawyer/sawyer.json``, figures of RethinkRobotics/sawyer_robot's
``sawyer_description``, Apache-2.0): ``base → right_arm_base_link → right_l0 … right_l6 →
right_hand`` (the flange). Joint ``i`` places its frame in the parent link by the fixed
transform ``O_i = [Rz(yaw) Ry(pitch) Rx(roll) | xyz]`` and turns the child about that frame's
local z (every Sawyer joint has ``axis = 0 0 1``):

    T_{−1} = B,    T_i = T_{i−1} · O_i · Rz(q_i)   (i = 0…6, right_j{i}),    T_hand = T_6 · O_hand,

so ``T_i``'s origin ``o_i`` lies on joint i's axis and its z column ``z_i`` is that axis. The
geometric Jacobian at the flange origin ``p`` (base frame, linear rows first) is

    J = [[z_0 × (p − o_0), …, z_6 × (p − o_6)], [z_0, …, z_6]]      (6 × 7).

IK is damped least squares (Wampler 1986, "Manipulator inverse kinematic solutions based on
vector formulations and damped least-squares methods"; Nakamura & Hanafusa 1986, "Inverse
kinematic solutions with singularity robustness for robot manipulator control") with an
adaptive Levenberg–Marquardt damping, joint limits held by clamping (joints at a limit that the
step pushes outwards are frozen and the step re-solved) plus, in the task's null space, a push
off the limits (Liégeois 1977, "Automatic supervisory control of the configuration and behavior
of multibody mechanisms"). An optional elbow-swivel target resolves the redundancy (Kreutz-
Delgado, Long & Seraji 1992, "Kinematic analysis of 7-DOF manipulators") as one more task row,
the flange task being polished alone afterwards when the swivel cannot be met.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from studio.errors import ConfigError, DataError

#: The shipped description, ``robots/sawyer/sawyer.json`` at the repository root.
DEFAULT_DESCRIPTION = Path(__file__).resolve().parents[2] / "robots" / "sawyer" / "sawyer.json"

# DLS settings: initial damping [m], largest step [rad], gain of the push off the limits [rad]
_LAM0, _STEP_CAP, _LIMIT_GAIN = 0.01, 0.5, 0.05
# weight of the swivel error [m/rad] against the flange error in the augmented task
_SWIVEL_WEIGHT_M = 0.1
# a swivel this close counts as met (no further restarts for it) [rad]
_SWIVEL_TOL_RAD = 0.01

JOINT_NAMES: tuple[str, ...] = tuple(f"right_j{i}" for i in range(7))
LINK_NAMES: tuple[str, ...] = tuple(f"right_l{i}" for i in range(7))
#: The 8 frames :meth:`SawyerModel.forward` returns, in order.
FRAME_NAMES: tuple[str, ...] = (*LINK_NAMES, "right_hand")


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF rotation ``R = Rz(yaw) · Ry(pitch) · Rx(roll)``, shape (3, 3)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def _origin(xyz: tuple[float, float, float], rpy: tuple[float, float, float]) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rpy_matrix(*rpy)
    m[:3, 3] = xyz
    return m


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b on the last axis (np.cross is slow on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector ``θ·u`` (the log map) of rotation matrices ``R`` (..., 3, 3) → (..., 3).

    ``θ = arccos((tr R − 1)/2)``, ``u`` from the skew part ``(R − Rᵀ)/(2 sin θ)``; near θ = π
    the axis comes from the symmetric part ``(R + I)/2 = u uᵀ`` instead.
    """
    R = np.asarray(R, dtype=float)
    skew = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos)
    sin = np.sin(theta)
    small = sin < 1e-6
    scale = np.where(small, 0.5, theta / (2.0 * np.where(small, 1.0, sin)))
    out = skew * scale[..., None]
    near_pi = small & (cos < 0.0)
    if np.any(near_pi):
        sym = (R[near_pi] + np.eye(3)) / 2.0
        k = np.argmax(np.diagonal(sym, axis1=-2, axis2=-1), axis=-1)
        u = sym[np.arange(len(k)), :, k]
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        # keep the sign the skew part suggests (it is ~0 here, so either is a valid log)
        out[near_pi] = u * theta[near_pi][..., None]
    return out


@dataclass(frozen=True)
class SawyerJoint:
    """One revolute joint: frame ``xyz`` [m], ``rpy`` [rad] in the parent, limits [rad], [rad/s]."""

    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float
    effort: float = 0.0


@dataclass(frozen=True)
class IKResult:
    """An IK solution.

    Attributes
    ----------
    q
        Shape (7,), joint angles [rad], always within the joint limits.
    converged
        The task error is within the tolerances (position, and orientation unless position-only).
    position_error_m, rotation_error_rad
        Residual |p* − p| [m] and the angle of R* Rᵀ [rad] (0 when position-only).
    residual
        Shape (6,) or (3,): [p* − p, rotvec(R* Rᵀ)] in the base frame [m, rad].
    swivel_error_rad
        ψ* − ψ wrapped to (−π, π] when a swivel was asked for, else None.
    iterations
        Iterations used, all restarts together.
    """

    q: np.ndarray
    converged: bool
    position_error_m: float
    rotation_error_rad: float
    residual: np.ndarray
    swivel_error_rad: float | None
    iterations: int


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class SawyerModel:
    """The Sawyer right arm (see ``robots/sawyer/sawyer.json``); all angles in rad, lengths in m.

    Attributes
    ----------
    joints
        The 7 revolute joints right_j0…right_j6, base to wrist.
    flange_xyz, flange_rpy
        ``right_hand`` in ``right_l6`` (the fixed joint ``right_hand``).
    base_xyz, base_rpy
        ``right_arm_base_link`` in the world/``base`` frame (``right_arm_mount``, zero on Sawyer).
    neutral
        The named neutral pose, shape (7,).
    mesh_radius_m
        Primitive radius per link for the browser mesh (link name → m).
    description
        The description file it was read from (None when built in code); not compared.

    It satisfies :class:`studio.robot.contract.ArmRobot` (name ``"sawyer"``).
    """

    joints: tuple[SawyerJoint, ...]
    flange_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0245)
    flange_rpy: tuple[float, float, float] = (0.0, 0.0, 1.570796)
    base_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    neutral: tuple[float, ...] = (0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161)
    mesh_radius_m: dict[str, float] = field(default_factory=dict, compare=False)
    base_height_m: float = 0.24
    description: Path | None = field(default=None, compare=False, repr=False)
    # derived arrays (set in __post_init__)
    _origins: np.ndarray = field(init=False, repr=False, compare=False)
    _lower: np.ndarray = field(init=False, repr=False, compare=False)
    _upper: np.ndarray = field(init=False, repr=False, compare=False)
    _vmax: np.ndarray = field(init=False, repr=False, compare=False)
    _flange: np.ndarray = field(init=False, repr=False, compare=False)
    _base: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.joints) != 7:
            raise ConfigError(f"Sawyer needs 7 joints, got {len(self.joints)}")
        for j in self.joints:
            if not j.lower < j.upper:
                raise ConfigError(f"Sawyer {j.name}: lower limit must be below upper")
            if not j.velocity > 0:
                raise ConfigError(f"Sawyer {j.name}: velocity limit must be > 0")
        if len(self.neutral) != 7:
            raise ConfigError("Sawyer neutral pose must have 7 angles")
        arrays = {
            "_origins": np.stack([_origin(j.xyz, j.rpy) for j in self.joints]),
            "_lower": np.array([j.lower for j in self.joints]),
            "_upper": np.array([j.upper for j in self.joints]),
            "_vmax": np.array([j.velocity for j in self.joints]),
        }
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "_flange", _origin(self.flange_xyz, self.flange_rpy))
        object.__setattr__(self, "_base", _origin(self.base_xyz, self.base_rpy))
        if not self.within_limits(np.asarray(self.neutral)):
            raise ConfigError("Sawyer neutral pose lies outside the joint limits")

    # ------------------------------------------------------------------ the robot contract
    @property
    def name(self) -> str:
        """Registry name (:func:`studio.robot.contract.load_robot`)."""
        return "sawyer"

    @property
    def kind(self) -> Literal["arm"]:
        """An arm (:class:`studio.robot.contract.ArmRobot`)."""
        return "arm"

    @property
    def motion(self) -> Literal["joint_trajectory"]:
        """A learned skill becomes a joint trajectory made feasible by :meth:`limit_trajectory`."""
        return "joint_trajectory"

    def limits(self) -> dict[str, Any]:
        """Joint and velocity limits per joint, JSON-ready: ``joint_names``, ``lower_rad``,
        ``upper_rad``, ``velocity_rad_s`` (lists in joint order)."""
        return {
            "joint_names": list(self.joint_names),
            "lower_rad": [float(x) for x in self.lower],
            "upper_rad": [float(x) for x in self.upper],
            "velocity_rad_s": [float(x) for x in self.velocity_limits],
        }

    def glb(self) -> bytes:
        """The primitive mesh of :func:`studio.robot.sawyer_mesh.glb_bytes` in the neutral pose."""
        from studio.robot.sawyer_mesh import glb_bytes  # trimesh is only needed for the mesh

        return bytes(glb_bytes(self))

    # ------------------------------------------------------------------ limits
    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits, shape (7,) [rad] (read-only)."""
        return self._lower

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits, shape (7,) [rad] (read-only)."""
        return self._upper

    @property
    def velocity_limits(self) -> np.ndarray:
        """|q̇| limits, shape (7,) [rad/s] (read-only)."""
        return self._vmax

    @property
    def base_transform(self) -> np.ndarray:
        """right_arm_base_link in the world frame, (4, 4)."""
        return self._base.copy()

    @property
    def joint_names(self) -> tuple[str, ...]:
        """right_j0 … right_j6."""
        return tuple(j.name for j in self.joints)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray | bool:
        """``lower − tol ≤ q ≤ upper + tol`` on every joint; q (..., 7) → bool (...)."""
        q = self._check_q(q)
        ok = np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=-1)
        return bool(ok) if ok.ndim == 0 else ok

    def clip(self, q: np.ndarray) -> np.ndarray:
        """q clamped into the joint limits, shape kept (..., 7)."""
        return np.clip(self._check_q(q), self.lower, self.upper)

    def within_velocity_limits(
        self, q_prev: np.ndarray, q_next: np.ndarray, dt: float, tol: float = 1e-9
    ) -> np.ndarray | bool:
        """``|q_next − q_prev| ≤ v_max · dt`` on every joint; (..., 7) → bool (...)."""
        if not dt > 0:
            raise ConfigError(f"dt must be > 0, got {dt}")
        step = np.abs(self._check_q(q_next) - self._check_q(q_prev))
        ok = np.all(step <= self.velocity_limits * dt + tol, axis=-1)
        return bool(ok) if ok.ndim == 0 else ok

    def rate_limit(
        self,
        q_prev: np.ndarray,
        q_next: np.ndarray,
        dt: float,
        *,
        preserve_direction: bool = True,
    ) -> np.ndarray:
        """The step from ``q_prev`` toward ``q_next`` shortened to the velocity limits.

        With ``Δ = q_next − q_prev`` and ``r = max_i |Δ_i| / (v_i dt)``: returns
        ``q_prev + Δ / max(1, r)`` (the whole step scaled, so the joint-space direction is kept:
        the default), or with ``preserve_direction=False`` each joint clamped on its own,
        ``q_prev + clip(Δ, −v dt, v dt)``. Shapes (..., 7); ``dt`` [s].
        """
        if not dt > 0:
            raise ConfigError(f"dt must be > 0, got {dt}")
        q_prev = self._check_q(q_prev)
        delta = self._check_q(q_next) - q_prev
        vmax = self.velocity_limits * dt
        if preserve_direction:
            r = np.max(np.abs(delta) / vmax, axis=-1, keepdims=True)
            return q_prev + delta / np.maximum(r, 1.0)
        return q_prev + np.clip(delta, -vmax, vmax)

    def limit_trajectory(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """A joint path (T, 7) at times ``t`` (T,) [s] made feasible: clipped, then rate-limited
        sample by sample from the first (which is only clipped). The result lags where the input
        is too fast; it never leaves the limits."""
        q = self.clip(np.asarray(q, dtype=float))
        t = np.asarray(t, dtype=float)
        if q.ndim != 2 or t.shape != (q.shape[0],):
            raise DataError(f"limit_trajectory needs q (T, 7) and t (T,), got {q.shape}, {t.shape}")
        if np.any(np.diff(t) <= 0):
            raise DataError("limit_trajectory needs strictly increasing times")
        out = q.copy()
        for k in range(1, len(q)):
            out[k] = self.rate_limit(out[k - 1], q[k], float(t[k] - t[k - 1]))
        return out

    # ------------------------------------------------------------------ kinematics
    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.ndim == 0 or q.shape[-1] != 7:
            raise DataError(
                f"Sawyer joint vector must have 7 angles on its last axis, got {q.shape}"
            )
        return q

    def forward(self, q: np.ndarray) -> np.ndarray:
        """Frames of right_l0…right_l6 and right_hand in the world frame.

        Parameters
        ----------
        q
            Joint angles [rad], shape (7,) or a batch (..., 7) (e.g. (T, 7)).

        Returns
        -------
        Shape (..., 8, 4, 4) homogeneous transforms, ``FRAME_NAMES`` order:
        ``T_i = T_{i−1} · O_i · Rz(q_i)`` (i = 0…6), ``T_{−1} = B`` (the base), and last
        ``T_6 · O_hand``.
        Vectorised over the batch (one matrix product per joint).
        """
        q = self._check_q(q)
        batch = q.shape[:-1]
        c, s = np.cos(q), np.sin(q)
        # O_i · Rz(q_i) for all joints at once: only the first two columns of O_i change
        rz = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -1)  # (..., 7, 2, 2)
        M = np.broadcast_to(self._origins, (*batch, 7, 4, 4)).copy()
        M[..., :2] = self._origins[:, :, :2] @ rz
        out = np.empty((*batch, 8, 4, 4))
        T = self._base @ M[..., 0, :, :]
        out[..., 0, :, :] = T
        for i in range(1, 7):
            T = T @ M[..., i, :, :]
            out[..., i, :, :] = T
        out[..., 7, :, :] = T @ self._flange
        return out

    def flange_pose(self, q: np.ndarray) -> np.ndarray:
        """The right_hand (flange) pose, shape (..., 4, 4), for q (..., 7)."""
        return self.forward(q)[..., 7, :, :]

    @staticmethod
    def _jacobian_from_frames(F: np.ndarray, point: np.ndarray | None = None) -> np.ndarray:
        z = F[..., :7, :3, 2]
        o = F[..., :7, :3, 3]
        p = F[..., 7, :3, 3] if point is None else point
        lin = _cross(z, p[..., None, :] - o)
        return np.concatenate([np.swapaxes(lin, -1, -2), np.swapaxes(z, -1, -2)], axis=-2)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian at the flange origin in the world frame, (..., 6, 7).

        Rows 0–2: ∂p/∂q_i = z_i × (p − o_i) [m/rad]; rows 3–5: angular velocity per q̇_i, z_i.
        """
        return self._jacobian_from_frames(self.forward(q))

    def swivel_angle(self, q: np.ndarray) -> np.ndarray | float:
        """Elbow swivel ψ [rad] of q (..., 7) (Kreutz-Delgado et al. 1992's arm angle).

        Shoulder S, elbow E, wrist W = the origins of right_l1, right_l3, right_l5 (on the j1,
        j3, j5 axes). With the axis ``a = (W − S)/|W − S|``, the elbow offset ``e = (E − S)``
        projected off ``a`` and the reference ``r`` = the world's −z projected off ``a``:

            ψ = atan2(a · (r × e), r · e),

        so ψ = 0 with the elbow straight below the shoulder–wrist line, positive turning it
        about ``a`` by the right-hand rule. (World x replaces −z when ``a`` is nearly vertical.)
        The same definition on a human arm (S, E, W = ShoulderRight, ElbowRight, WristRight in
        a z-up frame) gives the target for :meth:`ik`'s ``swivel``.
        """
        F = self.forward(q)
        psi = swivel_from_points(F[..., 1, :3, 3], F[..., 3, :3, 3], F[..., 5, :3, 3])
        return float(psi) if np.ndim(psi) == 0 else psi

    def ik(
        self,
        target: np.ndarray,
        q0: np.ndarray | None = None,
        *,
        position_only: bool = False,
        swivel: float | None = None,
        max_iter: int = 200,
        tol_m: float = 1e-4,
        tol_rad: float = 1e-3,
        rot_weight_m: float = 0.2,
        restarts: int = 8,
        seed: int = 0,
    ) -> IKResult:
        """Joint angles that put the flange at ``target``, within the joint limits.

        Parameters
        ----------
        target
            A pose (4, 4) of right_hand in the world frame, or a position (3,) [m] (then
            position-only).
        q0
            Start [rad], shape (7,); the neutral pose when None. Tracking a path: the last
            solution.
        position_only
            Solve for the position alone (3 equations; 4-D redundancy).
        swivel
            Elbow swivel ψ* [rad] (see :meth:`swivel_angle`): one more task row
            ``w_s (ψ* − ψ)``, w_s = 0.1 m/rad; when that augmented task cannot be met (the
            swivel out of reach within the limits) the flange task is polished alone from
            there, so the swivel never costs flange accuracy. With a swivel, restarts also run
            until it is met within 0.01 rad (or they run out).
        max_iter
            Iterations per attempt.
        tol_m, tol_rad
            Convergence tolerances on |p* − p| [m] and the rotation angle of R* Rᵀ [rad].
        rot_weight_m
            L [m]: the orientation error (rad) is weighed as L·θ against metres.
        restarts
            Further attempts from joint vectors drawn uniformly within the limits
            (``numpy.random.default_rng(seed)``) if the first does not converge; the best is
            returned (converged first, then the smallest swivel error, then flange error).

        Notes
        -----
        Each iteration, with the weighted task ``e = [p* − p; L·rotvec(R* Rᵀ)]`` and
        ``J_w = [J_v; L·J_ω]``::

            J⁺ = J_wᵀ (J_w J_wᵀ + λ² I)⁻¹,   Δq = J⁺ e + (I − J⁺ J_w) z,   q ← clip(q + s Δq),

        ``z`` = a push off the limits on joints within 10 % of their range of a limit, with
        ``z_i = 0.05 rad × (depth into the 10 % band) / band``; the swivel row's gradient ∇ψ
        is taken by central differences (h = 1e-5 rad). Steps are capped at 0.5 rad. Joints at
        a limit that Δq pushes outwards are frozen (their column of J_w zeroed) and Δq
        re-solved. A step that lowers |e| is taken and λ halved (down to 1e-4 m); one that does
        not is refused, λ ×4 and the step scale s halved (Levenberg–Marquardt).
        """
        tgt = np.asarray(target, dtype=float)
        if tgt.shape == (3,):
            p_t, R_t, position_only = tgt, None, True
        elif tgt.shape == (4, 4):
            p_t, R_t = tgt[:3, 3], (None if position_only else tgt[:3, :3])
        else:
            raise DataError(f"IK target must be a (4, 4) pose or a (3,) position, got {tgt.shape}")
        if not np.all(np.isfinite(tgt)):
            raise DataError("IK target is not finite")
        start = np.asarray(self.neutral if q0 is None else q0, dtype=float)
        self._check_q(start)
        rng = np.random.default_rng(seed)
        best: IKResult | None = None
        best_key: tuple[bool, float, float] = (True, np.inf, np.inf)
        used = 0
        for attempt in range(restarts + 1):
            if attempt > 0:
                start = rng.uniform(self.lower, self.upper)
            res, cost = self._dls(p_t, R_t, start, swivel, max_iter, tol_m, tol_rad, rot_weight_m)
            used += res.iterations
            if swivel is not None and not res.converged:
                # the swivel could not be met exactly (limits): polish the flange task alone
                pol, cost = self._dls(p_t, R_t, res.q, None, max_iter, tol_m, tol_rad, rot_weight_m)
                used += pol.iterations
                sw = float(_wrap(swivel - self.swivel_angle(pol.q)))
                res = IKResult(
                    pol.q,
                    pol.converged,
                    pol.position_error_m,
                    pol.rotation_error_rad,
                    pol.residual,
                    sw,
                    pol.iterations,
                )
            sw_abs = 0.0 if res.swivel_error_rad is None else abs(res.swivel_error_rad)
            # converged first, then the swivel met best, then the smallest flange error
            key = (not res.converged, sw_abs if res.converged else np.inf, cost)
            if key < best_key:
                best, best_key = res, key
            if res.converged and sw_abs <= _SWIVEL_TOL_RAD:
                break
        assert best is not None
        return IKResult(
            q=best.q,
            converged=best.converged,
            position_error_m=best.position_error_m,
            rotation_error_rad=best.rotation_error_rad,
            residual=best.residual,
            swivel_error_rad=best.swivel_error_rad,
            iterations=used,
        )

    def _task(
        self, q: np.ndarray, p_t: np.ndarray, R_t: np.ndarray | None, L: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frames, raw residual [e_p, e_r] and weighted residual at q."""
        F = self.forward(q)
        e_p = p_t - F[7, :3, 3]
        if R_t is None:
            return F, e_p, e_p
        e_r = rotvec(R_t @ F[7, :3, :3].T)
        return F, np.concatenate([e_p, e_r]), np.concatenate([e_p, L * e_r])

    def _swivel_grad(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        h = 1e-5
        Q = np.concatenate([q + h * np.eye(7), q - h * np.eye(7), q[None]])
        psi = np.asarray(self.swivel_angle(Q))
        grad = _wrap(psi[:7] - psi[7:14]) / (2 * h)
        return float(psi[14]), np.asarray(grad)

    def _dls(
        self,
        p_t: np.ndarray,
        R_t: np.ndarray | None,
        q0: np.ndarray,
        swivel: float | None,
        max_iter: int,
        tol_m: float,
        tol_rad: float,
        L: float,
    ) -> tuple[IKResult, float]:
        """One DLS attempt from q0; with a swivel, the augmented task [e_w; w_s (ψ* − ψ)]."""
        lo, hi = self.lower, self.upper
        margin = 0.1 * (hi - lo)
        q = self.clip(q0)

        def task(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
            F, raw, ew = self._task(q, p_t, R_t, L)
            if swivel is None:
                return F, raw, ew, float(ew @ ew), np.zeros(7)
            psi, g = self._swivel_grad(q)
            es = _SWIVEL_WEIGHT_M * float(_wrap(swivel - psi))
            return F, raw, np.append(ew, es), float(ew @ ew) + es * es, g

        def done(raw: np.ndarray, ew: np.ndarray) -> bool:
            ok = float(np.linalg.norm(raw[:3])) <= tol_m
            ok = ok and (R_t is None or float(np.linalg.norm(raw[3:])) <= tol_rad)
            return ok and (swivel is None or abs(ew[-1]) <= _SWIVEL_WEIGHT_M * 1e-3)

        F, raw, ew, cost, g = task(q)
        lam, scale = _LAM0, 1.0
        it = 0
        for it in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
            if done(raw, ew):
                break
            J = self._jacobian_from_frames(F)
            Jw = J[:3] if R_t is None else np.concatenate([J[:3], L * J[3:]])
            if swivel is not None:
                Jw = np.vstack([Jw, _SWIVEL_WEIGHT_M * g])
            # secondary task in the null space: a push off the joint limits (Liégeois 1977)
            z = np.zeros(7)
            near_lo = q < lo + margin
            near_hi = q > hi - margin
            z[near_lo] = _LIMIT_GAIN * (lo + margin - q)[near_lo] / margin[near_lo]
            z[near_hi] = -_LIMIT_GAIN * (q - (hi - margin))[near_hi] / margin[near_hi]
            free = np.ones(7, dtype=bool)
            for _ in range(2):
                Jf = Jw * free
                A = Jf @ Jf.T + lam**2 * np.eye(len(Jf))
                Jp = np.linalg.solve(A, Jf).T  # (7, m) = Jfᵀ A⁻¹ (A is symmetric)
                dq = (Jp @ ew + (z - Jp @ (Jf @ z)) * free) * free
                push_out = ((q <= lo + 1e-9) & (dq < 0)) | ((q >= hi - 1e-9) & (dq > 0))
                if not np.any(push_out & free):
                    break
                free &= ~push_out
            big = float(np.max(np.abs(dq)))
            if big > _STEP_CAP:  # keep a step inside the region where the linearisation holds
                dq *= _STEP_CAP / big
            q_try = self.clip(q + scale * dq)
            F_try, raw_try, ew_try, cost_try, g_try = task(q_try)
            if cost_try < cost:
                q, F, raw, ew, cost, g = q_try, F_try, raw_try, ew_try, cost_try, g_try
                lam = max(lam * 0.5, 1e-4)
                scale = min(1.0, scale * 2.0)
            else:
                lam = min(lam * 4.0, 10.0)
                scale = max(scale * 0.5, 1e-3)
                if scale <= 1e-3 and lam >= 10.0:
                    break  # stuck: a local minimum or an unreachable target
        pos = float(np.linalg.norm(raw[:3]))
        rot = 0.0 if R_t is None else float(np.linalg.norm(raw[3:]))
        ok = pos <= tol_m and (R_t is None or rot <= tol_rad)
        sw = None if swivel is None else float(_wrap(swivel - self.swivel_angle(q)))
        return IKResult(q, ok, pos, rot, raw, sw, it), float(raw[:3] @ raw[:3]) + (
            0.0 if R_t is None else L * L * float(raw[3:] @ raw[3:])
        )


def swivel_from_points(S: np.ndarray, E: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Elbow swivel ψ [rad] from shoulder, elbow, wrist points (..., 3) in a z-up frame.

    ``ψ = atan2(a · (r × e), r · e)`` with ``a = (W − S)/|W − S|``, ``e`` = (E − S) off ``a``,
    ``r`` = −z off ``a`` (x when ``a`` is within ~0.6° of vertical): 0 = elbow down.
    """
    S, E, W = (np.asarray(x, dtype=float) for x in (S, E, W))
    a = W - S
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
    down = np.array([0.0, 0.0, -1.0])
    r = down - (a @ down)[..., None] * a
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    alt = np.array([1.0, 0.0, 0.0])
    r_alt = alt - (a @ alt)[..., None] * a
    r = np.where(rn > 1e-2, r, r_alt)
    r = r / np.maximum(np.linalg.norm(r, axis=-1, keepdims=True), 1e-12)
    e = E - S
    e = e - np.sum(e * a, axis=-1, keepdims=True) * a
    return np.arctan2(np.sum(a * np.cross(r, e), axis=-1), np.sum(r * e, axis=-1))


def _value(entry: object) -> object:
    """A figure's value: ``{"value": v, "source": ...}`` or the bare ``v``."""
    return entry["value"] if isinstance(entry, dict) and "value" in entry else entry


def _vec3(entry: object, what: str, path: str) -> tuple[float, float, float]:
    v = _value(entry)
    try:
        out = tuple(float(x) for x in v)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: '{what}' must be 3 numbers", field=what) from exc
    if len(out) != 3 or not all(math.isfinite(x) for x in out):
        raise ConfigError(f"{path}: '{what}' must be 3 finite numbers", field=what)
    return out  # type: ignore[return-value]


def load_sawyer(path: str | Path | None = None) -> SawyerModel:
    """Read a Sawyer description (JSON, see ``robots/sawyer/sawyer.json``).

    Raises
    ------
    ConfigError
        Unreadable file, a missing or malformed field, an axis other than local z, bad limits
        (one line naming the file and the field).
    """
    p = Path(path) if path is not None else DEFAULT_DESCRIPTION
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read robot description ({exc})") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("joints"), list):
        raise ConfigError(f"{p}: expected an object with a 'joints' list")
    joints = []
    for k, j in enumerate(doc["joints"]):
        where = f"joints[{k}]"
        try:
            name = str(j["name"])
            if [int(a) for a in j["axis"]] != [0, 0, 1]:
                raise ConfigError(f"{p}: {where}.axis must be [0, 0, 1] (local z)", field=where)
            joints.append(
                SawyerJoint(
                    name=name,
                    parent=str(j["parent"]),
                    child=str(j["child"]),
                    xyz=_vec3(j["xyz"], f"{where}.xyz", str(p)),
                    rpy=_vec3(j["rpy"], f"{where}.rpy", str(p)),
                    lower=float(j["lower"]),
                    upper=float(j["upper"]),
                    velocity=float(j["velocity"]),
                    effort=float(j.get("effort", 0.0)),
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{p}: {where} is missing or has a bad field ({exc})") from exc
    names = tuple(j.name for j in joints)
    if names != JOINT_NAMES:
        raise ConfigError(f"{p}: joints must be {', '.join(JOINT_NAMES)} in order, got {names}")
    try:
        flange, base = doc["flange"], doc["base"]
        neutral = tuple(float(x) for x in _value(doc["named_poses"]["neutral"]))
        mesh = doc.get("mesh", {})
        radii = {str(k): float(v) for k, v in mesh.get("radius_m", {}).items()}
        base_h = float(_value(mesh.get("base_height_m", 0.24)))  # type: ignore[arg-type]
        return SawyerModel(
            joints=tuple(joints),
            flange_xyz=_vec3(flange["xyz"], "flange.xyz", str(p)),
            flange_rpy=_vec3(flange["rpy"], "flange.rpy", str(p)),
            base_xyz=_vec3(base["xyz"], "base.xyz", str(p)),
            base_rpy=_vec3(base["rpy"], "base.rpy", str(p)),
            neutral=neutral,
            mesh_radius_m=radii,
            base_height_m=base_h,
            description=p,
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(
            f"{p}: missing or bad 'flange', 'base', 'named_poses' or 'mesh' ({exc})"
        ) from exc
