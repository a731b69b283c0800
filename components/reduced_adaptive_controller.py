"""ReducedAdaptiveController: seed 003's Algorithm 1 on the Pioneer driven by its torques.

Each run plans from where the robot is, on its first pose, to the goal: a flat path in
(x, y), fifth-order in x and in t, over ``duration`` s of sim time, and the reducing
outputs (x, theta) along it; then it tracks them with the seed's model-free adaptive law,
sampled at every pose (``PioneerSim`` with ``dynamics: torque`` at 500 Hz: the seed's 2 ms),
and ends ``settle`` s after the plan has stopped. What it needs to know is the robot's
structure (which torques drive what, the rolling constraint) and its pose; not its mass, its
inertia or any rate (algorithms/reduced_adaptive.py).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from zccm import EventSink, EventSource
from zccm.algorithms.reduced_adaptive import AdaptiveTracker, Gains, TwoWheelPlan, derivatives
from zccm.interfaces.thesis import Pose2D, TorqueCommand

from .run_control import RunControl

SEED = Gains()


class ReducedAdaptiveController(RunControl):
    attributes: Attributes
    class Attributes(RunControl.Attributes):
        goal: tuple[float, float, float] = (0.0, 0.0, 0.0)
        duration: float = Field(10.0, gt=0)  # s of sim time along the plan
        settle: float = Field(2.0, ge=0)  # s of tracking its end after it
        k1: float = Field(SEED.k1, gt=0)
        k2: float = Field(SEED.k2, gt=0)
        gamma: float = Field(SEED.gamma, gt=0)
        sigma: float = Field(SEED.sigma, ge=0)
        beta: float = Field(SEED.beta, ge=0)

    pose = EventSink(Pose2D)
    torque = EventSource(TorqueCommand)

    def configure(self) -> None:
        super().configure()
        self.plan: TwoWheelPlan | None = None
        self.tracker: AdaptiveTracker | None = None
        self.begun = self.previous = 0.0
        self.last_pose = np.zeros(3)

    def begin(self) -> None:
        self.plan = self.tracker = None

    def on_pose(self, pose: Pose2D) -> None:
        if self.run_id is None or pose.stamp < self.started:
            return
        a = self.attributes
        self.last_pose = measured = np.array([pose.x, pose.y, pose.theta])
        if self.plan is None:
            try:
                self.plan = TwoWheelPlan(measured, np.array(a.goal), a.duration)
            except ValueError as exc:
                self.finish_run(False, str(exc))
                return
            self.begun = self.previous = pose.stamp
        t = pose.stamp - self.begun
        if t > a.duration + a.settle:
            self.finish_run(True, "plan ended")
            return
        if self.now() > self.deadline:
            self.finish_run(False, "timeout")
            return
        dt = pose.stamp - self.previous
        self.previous = pose.stamp
        if dt <= 0:  # the run's first pose: the plan starts here
            return
        if self.tracker is None:  # sampled as the poses come (the robot's rate)
            self.tracker = AdaptiveTracker(2, dt, Gains(a.k1, a.k2, a.gamma, a.sigma, a.beta))
        desired = derivatives(self.plan.reducing, t)
        force = self.tracker.force(desired[0] - self.plan.measured(measured), desired)
        right, left = self.plan.torques(force, measured)
        self.torque.push(TorqueCommand(stamp=self.now(), right=right, left=left))

    def final_state(self) -> tuple[list[float], float]:
        return (self.last_pose - np.array(self.attributes.goal)).tolist(), 0.0
