"""The robot contract: what a robot model gives the rest of the studio, and the robot registry.

A robot is one module in ``studio/robot/`` and one folder of data in ``robots/``. Its model
satisfies :class:`RobotModel` and one of the two kinds below; the code that uses a robot names
the protocol, never the model's class, so a second robot of a kind plugs in without edits:

- :class:`MobileRobot` (``kind == "mobile"``): a steered ground robot whose motion is a floor
  path. A learned skill becomes its motion as ``control.track(path_xy, robot=model)``: the
  reference bends the path to the steering box, the MPC tracks it within the speed and
  steering limits and their per-step increments. The protocol holds exactly what ``control/``
  reads of a robot (plus the wheel geometry the faces draw); the BIT-6NAZA
  (:class:`~studio.robot.bit6naza.Bit6NazaParams`) is the one shipped.
- :class:`ArmRobot` (``kind == "arm"``): a serial arm whose motion is a joint trajectory. A
  learned skill becomes its motion as ``model.limit_trajectory(q, t)``: the trajectory clipped
  into the joint limits and rate-limited into the velocity limits. The Sawyer right arm
  (:class:`~studio.robot.sawyer.SawyerModel`) is the one shipped.

The protocols are structural (:class:`typing.Protocol`, ``runtime_checkable``): a model need
not inherit from them, and ``isinstance(model, MobileRobot)`` checks that every member is
there (not its types or meaning: ``tests/robot/test_contract.py`` checks those, member by
member, on both shipped models and on a fake mobile robot driven through ``control.track``).

The registry maps a robot's name to its loader: :func:`robots` lists the names,
:func:`load_robot` reads a description (the shipped one by default).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

from studio.errors import ConfigError

#: What a robot is: a steered ground robot or a serial arm.
RobotKind = Literal["mobile", "arm"]
#: What a learned skill becomes on the robot: a floor path (tracked by ``control/``) or a joint
#: trajectory (made feasible by :meth:`ArmRobot.limit_trajectory`).
MotionKind = Literal["floor_path", "joint_trajectory"]


@runtime_checkable
class RobotModel(Protocol):
    """What every robot model provides."""

    @property
    def name(self) -> str:
        """Registry name (``"bit6naza"``, ``"sawyer"``)."""
        ...

    @property
    def kind(self) -> RobotKind:
        """``"mobile"`` (a :class:`MobileRobot`) or ``"arm"`` (an :class:`ArmRobot`)."""
        ...

    @property
    def motion(self) -> MotionKind:
        """How a learned skill becomes its motion: ``"floor_path"`` for a mobile robot (an
        (N, 2) floor path [m] for ``control.track``), ``"joint_trajectory"`` for an arm (a
        (T, n_joints) trajectory [rad] at times (T,) [s] for :meth:`ArmRobot.limit_trajectory`).
        """
        ...

    @property
    def description(self) -> Path | None:
        """The description file it was read from (``robots/<name>/<name>.json``); None when
        the model was built in code."""
        ...

    def limits(self) -> dict[str, Any]:
        """Its limits, JSON-ready (SI units, named in the keys), for reports and the faces."""
        ...

    def glb(self) -> bytes:
        """Its mesh as GLB bytes (binary glTF, metres, z up), built from the model."""
        ...


@runtime_checkable
class MobileRobot(RobotModel, Protocol):
    """A steered mobile robot, as ``control/`` (reference, MPC, plant, baselines) sees it.

    Commands are the forward speed u1 = v [m/s] and the steering u2 = δ [rad]; the body moves
    on ``ẋ = v cos φ, ẏ = v sin φ, φ̇ = v κ(δ)`` (Li et al. 2021 eq. 35 and 28), so the
    steering enters only through the curvature map κ(δ), which must be odd and increasing with
    κ(0) = 0 on the steering box.
    """

    @property
    def speed_min_mps(self) -> float:
        """Lower bound of u1 [m/s] (< 0: reversing)."""
        ...

    @property
    def speed_max_mps(self) -> float:
        """Upper bound of u1 [m/s] (> 0)."""
        ...

    @property
    def steer_min_rad(self) -> float:
        """Lower bound of u2 [rad] (< 0: the tightest right turn)."""
        ...

    @property
    def steer_max_rad(self) -> float:
        """Upper bound of u2 [rad] (> 0: the tightest left turn)."""
        ...

    @property
    def dspeed_max_mps(self) -> float:
        """|Δu1| per control step [m/s per step]."""
        ...

    @property
    def dsteer_max_rad(self) -> float:
        """|Δu2| per control step [rad per step]."""
        ...

    @property
    def control_period_s(self) -> float:
        """T [s]: the increment limits are per step of this period."""
        ...

    @property
    def curvature_min(self) -> float:
        """κ(steer_min_rad) [1/m] (negative)."""
        ...

    @property
    def curvature_max(self) -> float:
        """κ(steer_max_rad) [1/m] (positive)."""
        ...

    def curvature_from_steer(self, delta: float) -> float:
        """κ [1/m] of the steering ``delta`` [rad]: odd, increasing, κ(0) = 0."""
        ...

    def steer_from_curvature(self, kappa: float) -> float:
        """δ [rad] of the curvature ``kappa`` [1/m]: the inverse of :meth:`curvature_from_steer`."""
        ...

    def dsteer_dcurvature_max(self) -> float:
        """max |dδ/dκ| over the steering box [rad·m]: turns the |Δδ| limit into a conservative
        constant |Δκ| limit for the MPC (|Δκ| ≤ dsteer_max_rad / this)."""
        ...

    def min_turn_radius(self) -> tuple[float, float]:
        """Smallest centroid turning radius (left, right) [m], both positive."""
        ...

    def wheel_positions(self) -> np.ndarray:
        """Wheel contact points in the body frame (x forward, y left), shape (n_wheels, 2) [m]."""
        ...

    def wheel_states(self, v: float, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """Each wheel's steering angle [rad] and signed rolling speed [m/s], shapes
        (n_wheels,), for the body command: speed ``v`` [m/s], yaw rate ``omega`` [rad/s]."""
        ...


@runtime_checkable
class IKSolution(Protocol):
    """What an :meth:`ArmRobot.ik` answer carries (at least)."""

    @property
    def q(self) -> np.ndarray:
        """Shape (n_joints,), joint angles [rad], within the joint limits."""
        ...

    @property
    def converged(self) -> bool:
        """The task error is within the tolerances."""
        ...

    @property
    def position_error_m(self) -> float:
        """|p* − p| of the end effector [m]."""
        ...


@runtime_checkable
class ArmRobot(RobotModel, Protocol):
    """A serial arm: joint space, limits, forward and inverse kinematics, feasible trajectories."""

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints, base to wrist (n_joints of them)."""
        ...

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits, shape (n_joints,) [rad]."""
        ...

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits, shape (n_joints,) [rad]."""
        ...

    @property
    def velocity_limits(self) -> np.ndarray:
        """|q̇| limits, shape (n_joints,) [rad/s]."""
        ...

    @property
    def neutral(self) -> tuple[float, ...]:
        """The neutral pose (n_joints angles [rad]), within the limits: the IK's default start."""
        ...

    def forward(self, q: np.ndarray) -> np.ndarray:
        """Link frames for q (..., n_joints) [rad]: (..., n_frames, 4, 4) homogeneous
        transforms in the world frame, the end effector (flange) last."""
        ...

    def ik(self, target: np.ndarray, q0: np.ndarray | None = None) -> IKSolution:
        """Joint angles within the limits that put the end effector at ``target``: a pose
        (4, 4) or a position (3,) [m], from ``q0`` (default: :attr:`neutral`)."""
        ...

    def limit_trajectory(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """q (T, n_joints) [rad] at times t (T,) [s] made feasible: within the joint limits,
        every step within the velocity limits; shape (T, n_joints)."""
        ...


def protocol_members(protocol: type) -> tuple[str, ...]:
    """The public members ``protocol`` declares, its protocol bases' included, sorted."""
    names = {
        n
        for base in protocol.__mro__
        if getattr(base, "_is_protocol", False) and base is not Protocol
        for n in vars(base)
        if not n.startswith("_")
    }
    return tuple(sorted(names))


def missing_members(model: object, protocol: type) -> tuple[str, ...]:
    """The members of ``protocol`` that ``model`` lacks (empty: ``isinstance`` holds)."""
    return tuple(n for n in protocol_members(protocol) if not hasattr(model, n))


def _loaders() -> dict[str, Callable[[Path | None], RobotModel]]:
    # Imported here, not at the top: the models' modules need nothing of this one, and this
    # keeps ``import studio.robot.contract`` free of trimesh, numpy work and file reads.
    from studio.robot.bit6naza import load_bit6naza
    from studio.robot.sawyer import load_sawyer

    return {"bit6naza": load_bit6naza, "sawyer": load_sawyer}


def robots() -> tuple[str, ...]:
    """The registered robots' names, in registration order: ``("bit6naza", "sawyer")``."""
    return tuple(_loaders())


def load_robot(name: str, path: str | Path | None = None) -> RobotModel:
    """The model of robot ``name`` from its description ``path`` (default: the shipped one).

    Raises
    ------
    ConfigError
        An unknown name (``field="robot"``, the known names in the message), or the loader's
        own error on a bad description.
    """
    loaders = _loaders()
    if name not in loaders:
        raise ConfigError(
            f"unknown robot {name!r}; expected one of {', '.join(loaders)}", field="robot"
        )
    return loaders[name](Path(path) if path is not None else None)
