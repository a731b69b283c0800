"""AdaptiveCameraController: control through an uncalibrated overhead camera (seed 002).

Sees only the observation s = (u, v, heading) of a camera it takes to look straight down,
rotated by a known ``rotation`` (theta0), at an unknown scale it estimates as the robot moves
(algorithms/adaptive_camera.py). The goal's image point is ``goal``, or the first observation
it receives: the plans start the robot at the origin, where the method's exploration starts.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from zccm import EventSink
from zccm.algorithms.adaptive_camera import OverheadChart, ScaleEstimate
from zccm.interfaces.thesis import SensorObservation

from .chart_controller import ChartController


class AdaptiveCameraController(ChartController):
    class Attributes(ChartController.Attributes):
        rotation: float = 0.0  # rad, theta0: the image's axes against the floor's, known
        goal: tuple[float, float] | None = None  # image point; None: the first observation
        scale_guess: float = Field(1.0, gt=0)  # image units per metre until the robot moved
        v_down: bool = False  # true for a camera image's pixels (the BeaconDetector's s)

    observation = EventSink(SensorObservation, latest_only=True)

    def configure(self) -> None:
        super().configure()
        a = self.attributes
        self.overhead = None if a.goal is None else self._chart(np.array(a.goal))
        self.previous: tuple[np.ndarray, float, tuple[float, float]] | None = None

    def _chart(self, goal: np.ndarray) -> OverheadChart:
        a = self.attributes
        return OverheadChart(a.rotation, goal, ScaleEstimate(a.scale_guess), v_down=a.v_down)

    def start(self, run: int, timeout: float) -> bool:
        self.previous = None
        return super().start(run, timeout)

    def on_observation(self, observation: SensorObservation) -> None:
        s = np.array(observation.s)
        if self.overhead is None:
            self.overhead = self._chart(s[:2].copy())
            return
        if self.run_id is None or observation.stamp < self.started:
            return
        if self.previous is not None:  # what the last command did, seen in the image
            before, stamp, (u1, u2) = self.previous
            v, _ = self.drive.body_velocity(u1, u2)
            moved = np.linalg.norm(self.overhead.position(s) - self.overhead.position(before))
            self.overhead.scale.update(float(moved), abs(v) * (observation.stamp - stamp))
        inputs = self.drive_from(self.overhead.pose(s), observation.stamp)
        self.previous = (s, observation.stamp, inputs)
