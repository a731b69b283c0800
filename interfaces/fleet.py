"""Message types of the fleet (seed 004): what the shared world shows, what a robot's range
sensor sees, and what the robots of a virtual structure tell their neighbours."""

from __future__ import annotations

from zccm import Message


class Scene(Message):
    """The shared world at an instant: the obstacles (square boxes) and where each robot is."""

    __type_name__ = "fleet.Scene"

    stamp: float
    boxes: list[tuple[float, float, float]]  # centre x, y and side (m)
    robots: dict[str, tuple[float, float, float]]  # name -> x, y, theta
    robot_radius: float  # m


class Detections(Message):
    """What one robot's range sensor sees: the nearest point of each obstacle and of each other
    robot within its range, in the world frame, with the robot's own pose of that instant."""

    __type_name__ = "fleet.Detections"

    stamp: float
    robot: str
    pose: tuple[float, float, float]
    points: list[tuple[float, float]]
    range: float  # m


class FormationError(Message):
    """Robot ``index``'s tracking error in a virtual structure (seed 004, (52)): the desired
    pose's offset in the robot's frame and the heading error; its neighbours couple to it."""

    __type_name__ = "fleet.FormationError"

    stamp: float
    index: int
    error: tuple[float, float, float]  # x^e, y^e (m), theta^e (rad)
    desired: tuple[float, float, float]  # where the robot should be: x, y, theta
