"""Controllers that know the model: the reference the learned method is measured against.

Two from seed 004 (differential-drive tracking), for the unicycle x' = v cos theta,
y' = v sin theta, theta' = omega:

- ``KnownChart``: the exact chained form with x as the time axis, z = (x, tan theta, y), u1 =
  v cos theta, u2 = omega / cos^2 theta. The method's own time-axis law and ``Approach`` run on
  it unchanged: what the method would do if phi were exact, with poles of one's choosing
  (seed 004 places them at (-3, -3); the method at (-5, -5)).
- ``SampledPoseLaw``: seed 004's sampled-data pose controller with theta as the time axis,
  z = (theta, x sin theta - y cos theta, x cos theta + y sin theta), inputs held over each
  period T: u1(kT) = -k1 theta(kT), u2(kT) = -k2 H(k)^-1 (z2, z3)(kT), H(k) = diag(u1(kT), 1);
  omega = u1, v = u2 + z2 u1 (the chained inputs are what is held, so v follows z2). It
  converges if |1 - k1 T| < 1 and the eigenvalues of (A_bar - b_bar k2) lie inside the unit
  circle (``sampled_loop``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zccm.sim.kinematics import DriveModel

FACING_AWAY = 10.0  # the chart's zeta2 where cos theta is near 0 or negative: turn first


@dataclass(frozen=True)
class KnownChart:
    """The unicycle's chained coordinates and inputs, exact for |theta| < pi/2."""

    def __call__(self, pose: np.ndarray) -> np.ndarray:
        x, y, theta = pose
        if np.cos(theta) < 0.1:  # beyond the chart: a large zeta2 whose sign turns the short way
            return np.array([x, FACING_AWAY * np.sign(np.sin(theta)), y])
        return np.array([x, np.tan(theta), y])

    def body_velocity(self, pose: np.ndarray, u1: float, u2: float) -> tuple[float, float]:
        """(v, omega) of chained inputs; a turn in place (u1 = 0) turns at u2 rad/s, as
        ``Approach`` asks, wherever the heading is."""
        if u1 == 0.0:
            return 0.0, u2
        c = max(np.cos(pose[2]), 0.1)
        return u1 / c, u2 * c * c


def nominal_inputs(model: DriveModel, v: float, omega: float) -> tuple[float, float]:
    """The (u1, u2) that give the body (v, omega) on a robot with this drive: the known model
    includes the wheel radius ratio."""
    forward = model.body_velocity(1.0, 0.0)
    turning = model.body_velocity(0.0, 1.0)
    mixing = np.array([[forward[0], turning[0]], [forward[1], turning[1]]])
    u1, u2 = np.linalg.solve(mixing, np.array([v, omega]))
    return float(u1), float(u2)


def sampled_loop(k1: float, k2: tuple[float, float], period: float) -> np.ndarray:
    """A_bar - b_bar k2 of seed 004's (33)-(38): the state part's map from one sample to the
    next, in the coordinates x_bar = H(k)^-1 (z2, z3)."""
    ratio = 1.0 / (1.0 - k1 * period)  # u1(kT) / u1((k+1)T), constant under u1 = -k1 theta
    a_bar = np.array([[ratio, ratio * period], [0.0, 1.0]])
    b_bar = np.array([[ratio * period**2 / 2], [period]])
    return a_bar - b_bar @ np.array([k2])


def sampled_stable(k1: float, k2: tuple[float, float], period: float) -> bool:
    return abs(1 - k1 * period) < 1 and bool(
        np.all(np.abs(np.linalg.eigvals(sampled_loop(k1, k2, period))) < 1))


def seed_chained(pose: np.ndarray) -> np.ndarray:
    """Seed 004's chained coordinates (5): z = (theta, x sin theta - y cos theta,
    x cos theta + y sin theta)."""
    x, y, theta = pose
    return np.array([theta, x * np.sin(theta) - y * np.cos(theta),
                     x * np.cos(theta) + y * np.sin(theta)])


@dataclass(frozen=True)
class SampledPoseLaw:
    k1: float = 1.0
    k2: tuple[float, float] = (3.0, 2.0)

    def __call__(self, pose: np.ndarray) -> tuple[float, float]:
        """The chained inputs (u1, u2) to hold until the next sample."""
        theta, z2, z3 = seed_chained(pose)
        u1 = -self.k1 * theta
        if u1 == 0.0:  # theta exactly 0: the law has no time axis left, hold still
            return 0.0, 0.0
        return float(u1), float(-(self.k2[0] * z2 / u1 + self.k2[1] * z3))

    @staticmethod
    def body_velocity(pose: np.ndarray, u1: float, u2: float) -> tuple[float, float]:
        """(v, omega) now of held chained inputs: omega = u1, v = u2 + z2 u1."""
        return u2 + float(seed_chained(pose)[1]) * u1, u1


def pose_of_seed_chained(z: np.ndarray) -> np.ndarray:
    theta, z2, z3 = z
    return np.array([z2 * np.sin(theta) + z3 * np.cos(theta),
                     -z2 * np.cos(theta) + z3 * np.sin(theta), theta])


def simulate_sampled(law: SampledPoseLaw, start: tuple[float, float, float], period: float,
                     duration: float, dt: float = 0.01) -> np.ndarray:
    """Poses every dt under the law sampled at ``period`` (dt: the continuous law).

    Integrated exactly in the chained coordinates (the inputs are constant over a period), as
    seed 004's analysis is: near theta = 0 the law divides z2 by u1, and the rounding of an
    integration in x, y, theta would be amplified by that division."""
    z = seed_chained(np.array(start, dtype=float))
    poses = [pose_of_seed_chained(z)]
    steps_per_sample = max(1, round(period / dt))
    held = z.copy()
    u1 = u2 = 0.0
    for k in range(round(duration / dt)):
        if k % steps_per_sample == 0:
            held, (u1, u2) = z.copy(), law(pose_of_seed_chained(z))
        t = (k % steps_per_sample + 1) * dt
        z = np.array([held[0] + u1 * t, held[1] + u1 * (held[2] * t + u2 * t**2 / 2),
                      held[2] + u2 * t])
        poses.append(pose_of_seed_chained(z))
    return np.array(poses)
