"""Robots driven by torques, not velocities: seed 003's two wheeled cases (its section 3).

Both are nonholonomic mechanical systems, simulated exactly in the velocities their rolling
constraints leave free (the constraint forces never need computing):

- ``TwoWheelRobot`` (section 3.1, eq. 13): mass m and inertia J about the axle's centre,
  wheel torques T1 (right) and T2 (left) as forces at the rim. The constraint keeps the
  velocity along the heading, so with v the forward speed and omega the turn rate,
  m v' = T1 + T2 and J omega' = T1 - T2. Headings are from the x axis, as everywhere in
  sim/; the seed measures them from the y axis, which only rotates the plane.
- ``ThreeWheelVehicle`` (section 3.2, eq. 14): a rear-drive, front-steered vehicle, (x, y)
  the rear axle's centre, theta the body's heading, phi the steering angle, wheelbase l;
  inertia m (body), I_r and I_f (body and steering about the vertical); T = (drive force
  along the heading at the rear axle, steering torque). The constraints leave the rear
  wheel's travel s (s' = v) and phi free: x' = v cos theta, y' = v sin theta,
  theta' = v tan(phi) / l, and eq. 14 reduced onto (s, phi) is
  H(phi) (v, phi'')' + c = T, with H = [[m + (I_r + I_f) tan^2 phi / l^2, I_f tan phi / l],
  [I_f tan phi / l, I_f]] and c the velocity products of the steering.

Steps are fourth-order Runge-Kutta under torques held over the step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .kinematics import DriveModel, wrap_angle

Vector = np.ndarray


def rk4(derivative: Callable[[Vector], Vector], state: Vector, dt: float) -> Vector:
    k1 = derivative(state)
    k2 = derivative(state + dt / 2 * k1)
    k3 = derivative(state + dt / 2 * k2)
    k4 = derivative(state + dt * k3)
    return state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@dataclass
class TwoWheelRobot:
    """Seed 003's two wheel robot: state (x, y, theta, v, omega), torques (T1, T2)."""

    m: float = 10.0
    J: float = 10.0
    state: Vector = field(default_factory=lambda: np.zeros(5))

    def derivative(self, state: Vector, torques: tuple[float, float]) -> Vector:
        _, _, theta, v, omega = state
        right, left = torques
        return np.array([v * np.cos(theta), v * np.sin(theta), omega,
                         (right + left) / self.m, (right - left) / self.J])

    def step(self, torques: tuple[float, float], dt: float) -> None:
        self.state = rk4(lambda s: self.derivative(s, torques), self.state, dt)

    @property
    def pose(self) -> Vector:
        x, y, theta = self.state[:3]
        return np.array([x, y, wrap_angle(theta)])

    @property
    def velocity(self) -> tuple[float, float]:
        return float(self.state[3]), float(self.state[4])

    def place(self, pose: Vector) -> None:
        """At rest at ``pose``."""
        self.state = np.array([*np.asarray(pose, dtype=float), 0.0, 0.0])


@dataclass
class ThreeWheelVehicle:
    """Seed 003's three wheel vehicle: state (x, y, theta, phi, s, v, phi'), inputs (drive
    force, steering torque). ``s``, the rear wheel's travel, is what its encoder reads."""

    length: float = 1.0  # l, the wheelbase: what Algorithm 3 estimates
    m: float = 10.0
    I_r: float = 10.0
    I_f: float = 10.0
    state: Vector = field(default_factory=lambda: np.zeros(7))

    def inertia(self, phi: float) -> Vector:
        k = np.tan(phi) / self.length  # the heading's turn per unit of travel
        return np.array([[self.m + (self.I_r + self.I_f) * k * k, self.I_f * k],
                         [self.I_f * k, self.I_f]])

    def derivative(self, state: Vector, inputs: tuple[float, float]) -> Vector:
        _, _, theta, phi, _, v, phi_rate = state
        k = np.tan(phi) / self.length
        # the velocity products: d/dt of the heading rate's tan(phi) / l, times the inertias
        steer = v * phi_rate / (self.length * np.cos(phi) ** 2)
        c = np.array([(self.I_r + self.I_f) * k * steer, self.I_f * steer])
        accelerations = np.linalg.solve(self.inertia(phi), np.asarray(inputs) - c)
        return np.array([v * np.cos(theta), v * np.sin(theta), v * k, phi_rate, v,
                         accelerations[0], accelerations[1]])

    def step(self, inputs: tuple[float, float], dt: float) -> None:
        self.state = rk4(lambda s: self.derivative(s, inputs), self.state, dt)

    @property
    def configuration(self) -> Vector:
        """(x, y, theta, phi)."""
        x, y, theta, phi = self.state[:4]
        return np.array([x, y, wrap_angle(theta), phi])

    def place(self, configuration: Vector) -> None:
        """At rest at (x, y, theta, phi), its wheel's travel counted from there."""
        self.state = np.array([*np.asarray(configuration, dtype=float), 0.0, 0.0, 0.0])

    def energy(self) -> float:
        """Kinetic energy: what no input means is kept (a check on the reduction)."""
        _, _, _, phi, _, v, phi_rate = self.state
        velocities = np.array([v, phi_rate])
        return float(velocities @ self.inertia(phi) @ velocities / 2)


@dataclass
class TorqueDrivenRobot:
    """A ``TwoWheelRobot`` with the interface of ``kinematics.Robot``: velocity commands go
    through a servo, as a real Pioneer's firmware turns them into motor torques, so plans
    written for velocities run on it unchanged; ``apply`` gives it torques directly."""

    model: DriveModel = field(default_factory=DriveModel)
    m: float = 10.0
    J: float = 10.0
    servo_time: float = 0.05  # s: the velocity servo's time constant
    substep: float = 0.002  # s: the longest step integrated at once
    wheel_travel: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        self.body = TwoWheelRobot(m=self.m, J=self.J)

    @property
    def pose(self) -> Vector:
        return self.body.pose

    @property
    def speed(self) -> float:
        return self.body.velocity[0]

    def teleport(self, pose: Vector) -> None:
        self.body.place(pose)

    def step(self, u1: float, u2: float, dt: float) -> None:
        """Servo the body to the velocity the nominal inputs (u1, u2) ask for, for dt."""
        target_v, target_omega = self.model.body_velocity(u1, u2)
        for span in self._spans(dt):
            v, omega = self.body.velocity
            total = self.m * (target_v - v) / self.servo_time
            difference = self.J * (target_omega - omega) / self.servo_time
            self._advance(((total + difference) / 2, (total - difference) / 2), span)

    def apply(self, torques: tuple[float, float], dt: float) -> None:
        for span in self._spans(dt):
            self._advance(torques, span)

    def _spans(self, dt: float) -> list[float]:
        count = max(1, int(np.ceil(dt / self.substep - 1e-9)))
        return [dt / count] * count

    def _advance(self, torques: tuple[float, float], dt: float) -> None:
        before = self.body.velocity
        self.body.step(torques, dt)
        after = self.body.velocity
        v, omega = (before[0] + after[0]) / 2, (before[1] + after[1]) / 2
        self.wheel_travel += np.array(self.model.wheel_speeds(v, omega)) * dt
