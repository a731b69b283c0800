"""AdaptiveCameraController: adaptive tracking through an uncalibrated overhead camera.

Seed 002's setting (algorithms/adaptive_camera.py): the camera is taken to look straight down,
its image rotated against the floor by a known angle and scaled by an unknown one. The goal is
the first observation it receives (the plans start the robot at the origin, where the method's
exploration starts): its image point and heading. Each run tracks a reference in the image from
where the robot is to the goal over ``duration`` s, adapting the estimate of the scale, which
is carried from run to run (as pixels per metre: each run's start is at its own distance);
the run ends ``settle`` s after the reference has stopped.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from zccm import EventSink
from zccm.algorithms.adaptive_camera import AdaptiveTracker, ImageFrame, ImagePath
from zccm.interfaces.thesis import SensorObservation, VelocityCommand

from .run_control import RunControl


class AdaptiveCameraController(RunControl):
    attributes: Attributes
    class Attributes(RunControl.Attributes):
        v_down: bool = False  # true for a camera image's pixels (the BeaconDetector's s)
        duration: float = Field(6.0, gt=0)  # s of sim time for the reference to the goal
        settle: float = Field(0.5, ge=0)  # s of tracking the resting reference after it
        # the first run's guess of the metres from start to goal: guess low (the robot then
        # starts slowly, and the estimate rises)
        first_guess: float = Field(0.1, gt=0)

    observation = EventSink(SensorObservation, latest_only=True)

    def configure(self) -> None:
        super().configure()
        self.frame = ImageFrame(self.attributes.v_down)
        self.goal: np.ndarray | None = None
        self.scale: float | None = None  # image units per metre, once a run has estimated it
        self.tracker: AdaptiveTracker | None = None
        self.previous = 0.0
        self.last_errors: list[float] = []

    def begin(self) -> None:
        self.tracker = None

    def on_observation(self, observation: SensorObservation) -> None:
        s = np.array(observation.s)
        if self.goal is None:
            self.goal = s.copy()
            return
        if self.run_id is None or observation.stamp < self.started:
            return
        a, point, heading = self.attributes, self.frame.point(s), self.frame.heading(s)
        if self.tracker is None:  # the run's first sight of the robot: the reference starts here
            path = ImagePath(point, heading, self.frame.point(self.goal),
                             self.frame.heading(self.goal), a.duration)
            guess = a.first_guess if self.scale is None else path.length / self.scale
            self.tracker = AdaptiveTracker(path, guess)
            self.previous = observation.stamp
        t = observation.stamp - self.started
        dt = max(observation.stamp - self.previous, 0.0)
        self.previous = observation.stamp
        self.last_errors = self.tracker.errors(point, heading, t).tolist()
        if t > a.duration + a.settle:
            self.finish_run(True, "reference ended")
            return
        if self.now() > self.deadline:
            self.finish_run(False, "timeout")
            return
        v, omega = self.tracker(point, heading, t, dt)
        self.command.push(VelocityCommand(stamp=self.now(), u1=v, u2=omega))

    def finish_run(self, converged: bool, reason: str) -> None:
        if self.tracker is not None:  # the scale learned, for the next run
            self.scale = self.tracker.path.length / self.tracker.inverse_gain
        super().finish_run(converged, reason)

    def final_state(self) -> tuple[list[float], float]:
        return self.last_errors, 0.0
