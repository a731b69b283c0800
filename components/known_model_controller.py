"""KnownModelController: the method's control with the true model instead of phi.

The reference the learned method is measured against: the unicycle's exact chained chart and
the robot's drive as it is (wheel radius ratio included), on the pose that odometry tracks
from the run's start. The start pose is given, as when a robot is placed on a known mark: it
is read from the pose port when the run starts, and odometry carries it on.
"""

from __future__ import annotations

import numpy as np

from zccm import EventSink
from zccm.interfaces.thesis import OdometryEstimate, Pose2D
from zccm.sim.kinematics import wrap_angle

from .chart_controller import ChartController


def compose(start: np.ndarray, origin: np.ndarray, now: np.ndarray) -> np.ndarray:
    """``start`` moved by the odometry motion from ``origin`` to ``now`` (in origin's frame)."""
    c, s = np.cos(origin[2]), np.sin(origin[2])
    dx, dy = now[0] - origin[0], now[1] - origin[1]
    forward, left = c * dx + s * dy, -s * dx + c * dy
    c, s = np.cos(start[2]), np.sin(start[2])
    return np.array([start[0] + c * forward - s * left, start[1] + s * forward + c * left,
                     wrap_angle(start[2] + now[2] - origin[2])])


class KnownModelController(ChartController):
    pose = EventSink(Pose2D, latest_only=True)  # the start mark, read when a run starts
    odometry = EventSink(OdometryEstimate)

    def configure(self) -> None:
        super().configure()
        self.mark: np.ndarray | None = None
        self.start_mark = np.zeros(3)
        self.origin: np.ndarray | None = None  # odometry at the run's start

    def start(self, run: int, timeout: float) -> bool:
        self.origin = None
        return super().start(run, timeout)

    def on_pose(self, pose: Pose2D) -> None:
        self.mark = np.array([pose.x, pose.y, pose.theta])

    def on_odometry(self, estimate: OdometryEstimate) -> None:
        if self.run_id is None or estimate.stamp < self.started or self.mark is None:
            return
        latest = np.array([estimate.x, estimate.y, estimate.theta])
        if self.origin is None:
            self.origin, self.start_mark = latest, self.mark
        self.drive_from(compose(self.start_mark, self.origin, latest), estimate.stamp)
