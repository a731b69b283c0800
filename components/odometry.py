"""Odometry: dead reckoning from wheel encoder ticks, with covariance growing per distance."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource
from zccm.interfaces.thesis import OdometryEstimate, WheelTicks
from zccm.sim.kinematics import PIONEER_AXLE


def dead_reckon(pose: np.ndarray, left: float, right: float, axle: float) -> np.ndarray:
    """Pose after the wheels travelled (left, right) metres: midpoint integration."""
    distance, turn = (left + right) / 2, (right - left) / axle
    heading = pose[2] + turn / 2
    return pose + np.array([distance * np.cos(heading), distance * np.sin(heading), turn])


def grow_covariance(covariance: np.ndarray, pose: np.ndarray, left: float, right: float,
                    per_metre: float, axle: float) -> np.ndarray:
    """Wheel errors proportional to travel, propagated through the motion's Jacobian."""
    distance, turn = (left + right) / 2, (right - left) / axle
    heading = pose[2] + turn / 2
    motion = np.array([[np.cos(heading) / 2, np.cos(heading) / 2],
                       [np.sin(heading) / 2, np.sin(heading) / 2],
                       [-1 / axle, 1 / axle]])
    motion[0] += np.array([1, -1]) * distance * np.sin(heading) / (2 * axle)
    motion[1] -= np.array([1, -1]) * distance * np.cos(heading) / (2 * axle)
    wheels = np.diag([per_metre**2 * abs(left), per_metre**2 * abs(right)])
    state = np.eye(3)
    state[0, 2] = -distance * np.sin(heading)
    state[1, 2] = distance * np.cos(heading)
    return state @ covariance @ state.T + motion @ wheels @ motion.T


class Odometry(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        ticks_per_mm: float = Field(128.0, gt=0)
        axle: float = Field(PIONEER_AXLE, gt=0)
        error_per_metre: float = Field(0.0075, ge=0)  # std. dev. of wheel travel per metre

    ticks = EventSink(WheelTicks)
    estimate = EventSource(OdometryEstimate)

    def configure(self) -> None:
        self.pose = np.zeros(3)
        self.covariance = np.zeros((3, 3))
        self.previous: WheelTicks | None = None

    def on_ticks(self, ticks: WheelTicks) -> None:
        if self.previous is None:
            self.previous = ticks
            return
        scale = 1000 * self.attributes.ticks_per_mm
        left = (ticks.left - self.previous.left) / scale
        right = (ticks.right - self.previous.right) / scale
        self.previous = ticks
        a = self.attributes
        self.covariance = grow_covariance(self.covariance, self.pose, left, right,
                                          a.error_per_metre, a.axle)
        self.pose = dead_reckon(self.pose, left, right, a.axle)
        self.estimate.push(OdometryEstimate(stamp=ticks.stamp, x=self.pose[0], y=self.pose[1],
                                            theta=self.pose[2],
                                            covariance=self.covariance.ravel().tolist()))
