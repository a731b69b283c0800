"""FormationController: a follower of seed 004's potential-field formations, drawn to its
slot by another robot (the robot in front, or the leader) and pushed from what it senses
(zccm/algorithms/formation.py). The reference robot's pose comes over a connection: what
the plan's communication does to it is what the follower lives with."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource
from zccm.algorithms.formation import follower_command
from zccm.components.potential_field_controller import FieldAttributes
from zccm.interfaces.fleet import Detections
from zccm.interfaces.thesis import Pose2D, VelocityCommand


class FormationController(Component):
    attributes: Attributes
    class Attributes(FieldAttributes):
        offset: tuple[float, float] = (-0.2, 0.0)  # m, in the reference robot's frame
        pull: float = Field(3.0, gt=0)  # the moving goal's attraction, times xi (seed: 1.5-6)

    detections = EventSink(Detections)
    reference = EventSink(Pose2D, latest_only=True)
    command = EventSource(VelocityCommand)

    def configure(self) -> None:
        self.leader: np.ndarray | None = None

    def on_reference(self, pose: Pose2D) -> None:
        self.leader = np.array([pose.x, pose.y, pose.theta])

    def on_detections(self, seen: Detections) -> None:
        if self.leader is None:
            return  # nobody to follow yet: the robot waits where it is
        u1, u2 = follower_command(np.array(seen.pose), self.leader, self.attributes.offset,
                                  np.array(seen.points).reshape(-1, 2),
                                  self.attributes.gains(), self.attributes.pull)
        self.command.push(VelocityCommand(stamp=seen.stamp, u1=u1, u2=u2, sender=self.name))
