"""Adaptive tracking through an uncalibrated overhead camera: unknown scale, known rotation.

The setting of seed 002 and the unicycle case it cites (Dixon et al. 2001): a camera looking
straight down sees the floor as p = alpha R(theta0) (x, y) + c and the robot's heading as
theta + theta0, the scale alpha (pixels per metre) unknown, theta0 known. In the image the
robot is a unicycle whose forward speed is alpha v: the commanded v reaches the image through
an unknown gain, and only that.

The law tracks a reference in the image. Lengths are measured in units of L, the image
distance from the start to the goal (known from two observations), so the unknown gain
a = alpha / L is of order 1 per metre and the gains do not depend on the camera. With the
tracking error in the robot's image frame, e = R(theta_m)^T (p_r - p) / L and e_theta =
theta_r - theta_m, and the reference's image speed v_r and turn rate omega_r:

    v = b_hat (v_r cos e_theta + k_x e_x),   omega = omega_r + v_r (k_y e_y + k_theta sin e_theta)
    b_hat' = gamma (v_r cos e_theta + k_x e_x) e_x            (b_hat estimates 1 / a)

With V = (e_x^2 + e_y^2) / 2 + (1 - cos e_theta) / k_y + a (b_hat - 1/a)^2 / (2 gamma), the
update cancels the term of the estimate's error, and V' = -k_x e_x^2 - k_theta v_r sin^2
e_theta / k_y <= 0: the errors converge while the reference moves (Barbalat), the estimate
stays bounded. This is Kanayama's tracking law made adaptive in the image, a Lyapunov design
in the manner of seed 002 for the unicycle rather than its type (1, 2) robot.

The reference is a Hermite curve in the image from the start (its heading) to the goal with
the goal's heading, timed by a smoothstep, so that it starts and ends at rest. theta0 needs
no setting: the goal is an image observation, and the law never leaves the image.

The gains were chosen driving it directly from the thesis's start with first guesses from 40
times too low to 5 times too high (docs/baselines.md): an estimate that starts low makes the
robot start slowly and rises; one that starts high overshoots the reference, and there is
too little excitation left to bring it down before the reference stops, so guess low.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zccm.sim.kinematics import wrap_angle


@dataclass(frozen=True)
class ImageFrame:
    """How image observations s = (u, v, heading) are read: v down in a camera image."""

    v_down: bool = False

    def point(self, s: np.ndarray) -> np.ndarray:
        return np.array([s[0], -s[1] if self.v_down else s[1]])

    @staticmethod
    def heading(s: np.ndarray) -> float:
        return float(s[2])


@dataclass(frozen=True)
class ImagePath:
    """A Hermite curve from ``start`` (heading ``start_heading``) to ``goal`` (``goal_heading``),
    traversed in ``duration`` s along a smoothstep; positions in image units."""

    start: np.ndarray
    start_heading: float
    goal: np.ndarray
    goal_heading: float
    duration: float
    bend: float = 1.0  # tangent length in units of the start-goal distance

    @property
    def length(self) -> float:
        return max(float(np.linalg.norm(self.goal - self.start)), 1e-9)

    def _point(self, s: float) -> np.ndarray:
        tangent = self.bend * self.length
        t0 = tangent * np.array([np.cos(self.start_heading), np.sin(self.start_heading)])
        t1 = tangent * np.array([np.cos(self.goal_heading), np.sin(self.goal_heading)])
        return ((2 * s**3 - 3 * s**2 + 1) * self.start + (s**3 - 2 * s**2 + s) * t0
                + (-2 * s**3 + 3 * s**2) * self.goal + (s**3 - s**2) * t1)

    def progress(self, t: float) -> float:
        r = min(max(t / self.duration, 0.0), 1.0)
        return r * r * (3 - 2 * r)

    def __call__(self, t: float, dt: float = 1e-3) -> tuple[np.ndarray, float, float, float]:
        """(position, heading, speed, turn rate) of the reference at t; at rest at both ends,
        where the heading is the end's own."""
        here = self._point(self.progress(t))
        ahead, behind = self._point(self.progress(t + dt)), self._point(self.progress(t - dt))
        velocity = (ahead - behind) / (2 * dt)
        speed = float(np.linalg.norm(velocity))
        if speed < 1e-9:
            return here, self.start_heading if t <= 0 else self.goal_heading, 0.0, 0.0
        acceleration = (ahead - 2 * here + behind) / dt**2
        turn = float(velocity[0] * acceleration[1] - velocity[1] * acceleration[0]) / speed**2
        return here, float(np.arctan2(velocity[1], velocity[0])), speed, turn


@dataclass
class AdaptiveTracker:
    path: ImagePath
    inverse_gain: float = 0.1  # b_hat, m per image length L: the guess, then the estimate
    k_x: float = 5.0
    k_y: float = 40.0
    k_theta: float = 10.0
    gamma: float = 100.0
    floor: float = 1e-3  # b_hat is kept above this: the sign of alpha is known

    def errors(self, point: np.ndarray, heading: float, t: float) -> np.ndarray:
        """(e_x, e_y, e_theta): the reference's offset in the robot's image frame, in L."""
        reference, reference_heading, _, _ = self.path(t)
        c, s = np.cos(heading), np.sin(heading)
        d = (reference - point) / self.path.length
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1],
                         wrap_angle(reference_heading - heading)])

    def __call__(self, point: np.ndarray, heading: float, t: float,
                 dt: float) -> tuple[float, float]:
        """(v, omega) to apply for dt from the image point and heading at time t."""
        _, _, speed, turn = self.path(t)
        e_x, e_y, e_theta = self.errors(point, heading, t)
        speed /= self.path.length
        w = speed * np.cos(e_theta) + self.k_x * e_x
        v = self.inverse_gain * w
        omega = turn + speed * (self.k_y * e_y + self.k_theta * np.sin(e_theta))
        self.inverse_gain = max(self.inverse_gain + self.gamma * w * e_x * dt, self.floor)
        return float(v), float(omega)
