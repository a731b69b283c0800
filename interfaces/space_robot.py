"""Message types of seed 003's free-flying space robot: its angles, and its arm's torques."""

from __future__ import annotations

from pydantic import ConfigDict

from zccm import Message


class ArmState(Message):
    """The platform's angle and the arm's joint angles (rad): what its encoders and a
    star tracker would read."""

    __type_name__ = "space_robot.ArmState"

    stamp: float
    platform: float  # phi
    shoulder: float  # theta1, from the platform
    elbow: float  # theta2, from the first link


class JointTorques(Message):
    """The arm's joint torques (N m), held until the next."""

    __type_name__ = "space_robot.JointTorques"
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    stamp: float
    shoulder: float
    elbow: float
