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

from zccm import Component, EventSink, EventSource, Facet
from zccm.algorithms.adaptive_camera import AdaptiveTracker, ImageFrame, ImagePath
from zccm.interfaces.thesis import Control, RunResult, SensorObservation, VelocityCommand


class AdaptiveCameraController(Component):
    class Attributes(Component.Attributes):
        v_down: bool = False  # true for a camera image's pixels (the BeaconDetector's s)
        duration: float = Field(6.0, gt=0)  # s of sim time for the reference to the goal
        settle: float = Field(0.5, ge=0)  # s of tracking the resting reference after it
        # the first run's guess of the metres from start to goal: guess low (the robot then
        # starts slowly, and the estimate rises)
        first_guess: float = Field(0.1, gt=0)
        timeout: float = Field(30.0, gt=0)  # s of sim time, when start() gives none

    observation = EventSink(SensorObservation, latest_only=True)
    command = EventSource(VelocityCommand)
    result = EventSource(RunResult)
    control = Facet(Control)

    def configure(self) -> None:
        self.frame = ImageFrame(self.attributes.v_down)
        self.goal: np.ndarray | None = None
        self.scale: float | None = None  # image units per metre, once a run has estimated it
        self.tracker: AdaptiveTracker | None = None
        self.run_id: int | None = None
        self.started = self.deadline = self.previous = 0.0
        self.last_errors: list[float] = []

    def start(self, run: int, timeout: float) -> bool:
        self.run_id, self.tracker = run, None
        self.started = self.now()
        self.deadline = self.started + (timeout or self.attributes.timeout)
        return True

    def end(self, run: int) -> bool:
        if run != self.run_id:
            return False
        self._report(False, "ended by the caller")
        return True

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
            self._report(True, "reference ended")
            return
        if self.now() > self.deadline:
            self._report(False, "timeout")
            return
        v, omega = self.tracker(point, heading, t, dt)
        self.command.push(VelocityCommand(stamp=self.now(), u1=v, u2=omega))

    def _report(self, converged: bool, reason: str) -> None:
        assert self.run_id is not None
        self.command.push(VelocityCommand(stamp=self.now(), u1=0.0, u2=0.0))
        if self.tracker is not None:
            self.scale = self.tracker.path.length / self.tracker.inverse_gain
        self.result.push(RunResult(run=self.run_id, converged=converged, reason=reason,
                                   sim_time_s=self.now() - self.started,
                                   final_chained=self.last_errors))
        self.run_id = None
