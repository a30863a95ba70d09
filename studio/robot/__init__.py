"""Robot models behind one contract: the BIT-6NAZA six-wheel kinematics and the Sawyer arm.

:mod:`studio.robot.contract` says what a robot model provides (:class:`RobotModel`, with the
kinds :class:`MobileRobot` and :class:`ArmRobot`) and holds the registry (:func:`robots`,
:func:`load_robot`). Descriptions are data in the top-level ``robots/`` folder; this package
reads them.
"""

from studio.robot.bit6naza import WHEEL_NAMES, Bit6NazaParams, load_bit6naza
from studio.robot.contract import (
    ArmRobot,
    IKSolution,
    MobileRobot,
    MotionKind,
    RobotKind,
    RobotModel,
    load_robot,
    missing_members,
    protocol_members,
    robots,
)
from studio.robot.sawyer import JOINT_NAMES as SAWYER_JOINT_NAMES
from studio.robot.sawyer import IKResult, SawyerModel, load_sawyer

__all__ = [
    "SAWYER_JOINT_NAMES",
    "WHEEL_NAMES",
    "ArmRobot",
    "Bit6NazaParams",
    "IKResult",
    "IKSolution",
    "MobileRobot",
    "MotionKind",
    "RobotKind",
    "RobotModel",
    "SawyerModel",
    "load_bit6naza",
    "load_robot",
    "load_sawyer",
    "missing_members",
    "protocol_members",
    "robots",
]
