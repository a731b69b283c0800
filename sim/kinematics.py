"""Differential-drive kinematics of a Pioneer 3-DX, with the thesis's wheel-radius extension.

Inputs are the nominal forward speed u1 (m/s) and rotation speed u2 (rad/s). With a wheel
radius ratio R = r_l / r_r != 1 both inputs leak into every axis (thesis slide 39):

    v     = (R + 1)/2 * u1 + (R - 1)/2 * (L/2) * u2
    omega = (R - 1)/2 * (2/L) * u1 + (R + 1)/2 * u2

which is the slide's matrix for an axle length L = 2, scaled to a real axle. Integration is
exact for piecewise-constant inputs (arcs), so a move of a given duration lands where it
should whatever the step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PIONEER_AXLE = 0.33  # m, between the wheel contact points
PIONEER_LIMITS = (1.2, np.radians(300.0))  # real robot: m/s, rad/s
MOBILESIM_LIMITS = (1.0, 1.74)


@dataclass
class DriveModel:
    axle: float = PIONEER_AXLE
    wheel_radius_ratio: float = 1.0
    max_speed: float | None = None  # m/s; None: unlimited (the thesis's Matlab model)
    max_turn_rate: float | None = None  # rad/s
    max_acceleration: float | None = None  # m/s^2 on v; None: instantaneous

    def body_velocity(self, u1: float, u2: float) -> tuple[float, float]:
        """(v, omega) the body actually gets for nominal inputs (u1, u2)."""
        r = self.wheel_radius_ratio
        v = (r + 1) / 2 * u1 + (r - 1) / 2 * (self.axle / 2) * u2
        omega = (r - 1) / 2 * (2 / self.axle) * u1 + (r + 1) / 2 * u2
        if self.max_speed is not None:
            v = float(np.clip(v, -self.max_speed, self.max_speed))
        if self.max_turn_rate is not None:
            omega = float(np.clip(omega, -self.max_turn_rate, self.max_turn_rate))
        return v, omega

    def wheel_speeds(self, v: float, omega: float) -> tuple[float, float]:
        """Left and right wheel rim speeds (m/s) of a body velocity."""
        return v - omega * self.axle / 2, v + omega * self.axle / 2


def wrap_angle(angle: float) -> float:
    """The same angle in (-pi, pi]."""
    return float(np.angle(np.exp(1j * angle)))


def arc(pose: np.ndarray, v: float, omega: float, dt: float) -> np.ndarray:
    """Exact pose after moving at constant (v, omega) for dt."""
    x, y, theta = pose
    if abs(omega) < 1e-12:
        return np.array([x + v * dt * np.cos(theta), y + v * dt * np.sin(theta), theta])
    turned = theta + omega * dt
    radius = v / omega
    return np.array([x + radius * (np.sin(turned) - np.sin(theta)),
                     y - radius * (np.cos(turned) - np.cos(theta)), turned])


@dataclass
class Robot:
    """A simulated robot: its true pose, its speed, the wheel travel it has made."""

    model: DriveModel = field(default_factory=DriveModel)
    pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    speed: float = 0.0
    wheel_travel: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def step(self, u1: float, u2: float, dt: float) -> None:
        v, omega = self.model.body_velocity(u1, u2)
        if self.model.max_acceleration is not None:
            limit = self.model.max_acceleration * dt
            v = self.speed + float(np.clip(v - self.speed, -limit, limit))
        self.pose = arc(self.pose, v, omega, dt)
        left, right = self.model.wheel_speeds(v, omega)
        self.wheel_travel += np.array([left, right]) * dt
        self.speed = v

    def teleport(self, pose: np.ndarray) -> None:
        self.pose = np.asarray(pose, dtype=float).copy()
        self.speed = 0.0
