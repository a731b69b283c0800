"""RangeSensor: a robot's proximity sensor over the shared world: the nearest point of every
obstacle and every other robot within its range, at each pose of its robot."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource
from zccm.algorithms.potential_field import nearest_on_box, nearest_on_disc
from zccm.interfaces.fleet import Detections, Scene
from zccm.interfaces.thesis import Pose2D


def sensed(pose: np.ndarray, scene: Scene, robot: str, reach: float) -> list[tuple[float, float]]:
    """The points the sensor sees from ``pose``: boxes' and other robots' nearest points."""
    points = [nearest_on_box(pose, np.array(box[:2]), box[2]) for box in scene.boxes]
    points += [nearest_on_disc(pose, np.array(at[:2]), scene.robot_radius)
               for name, at in scene.robots.items() if name != robot]
    return [(float(p[0]), float(p[1])) for p in points
            if np.hypot(*(p - pose[:2])) <= reach]


class RangeSensor(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        range: float = Field(3.0, gt=0)  # m: the seed's rho0

    pose = EventSink(Pose2D)  # its own robot's
    scene = EventSink(Scene, latest_only=True)
    detections = EventSource(Detections)

    def configure(self) -> None:
        self.world: Scene | None = None

    def on_scene(self, scene: Scene) -> None:
        self.world = scene

    def on_pose(self, pose: Pose2D) -> None:
        here = np.array([pose.x, pose.y, pose.theta])
        points = [] if self.world is None else sensed(here, self.world, pose.robot,
                                                      self.attributes.range)
        self.detections.push(Detections(stamp=pose.stamp, robot=pose.robot,
                                        pose=(pose.x, pose.y, pose.theta), points=points,
                                        range=self.attributes.range))
