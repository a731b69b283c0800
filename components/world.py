"""World: the ground a fleet shares, its obstacles and where every robot is, for the robots'
range sensors to look at; no controller reads it (seed 004: obstacles are sensed)."""

from __future__ import annotations

from pydantic import Field

from zccm import Component, EventSink, EventSource, periodic
from zccm.interfaces.fleet import Scene
from zccm.interfaces.thesis import Pose2D


class World(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        boxes: list[tuple[float, float, float]] = []  # centre x, y and side (m)
        robot_radius: float = Field(0.5, gt=0)  # m: the disc a robot occupies
        rate: float = Field(20.0, gt=0)  # Hz of simulated time: how often the scene goes out

    pose = EventSink(Pose2D)  # every robot's, told apart by its ``robot``
    scene = EventSource(Scene)

    def configure(self) -> None:
        self.robots: dict[str, tuple[float, float, float]] = {}

    def on_pose(self, pose: Pose2D) -> None:
        if not pose.robot:
            self.reject(self.pose, "a pose that names no robot (Pose2D.robot)")
            return
        self.robots[pose.robot] = (pose.x, pose.y, pose.theta)

    @periodic("rate")
    def publish(self) -> None:
        self.scene.push(Scene(stamp=self.now(), boxes=self.attributes.boxes,
                              robots=dict(self.robots),
                              robot_radius=self.attributes.robot_radius))
