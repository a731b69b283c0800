"""Time-axis control of the chained form: u1 = +-1 towards tau = 0, u2 by pole placement.

With tau = z1 and the state part (zeta3, zeta2) = (z3, z2), tau-time runs at |u1|, and the
law below makes zeta3'' + 2a zeta3' + b zeta3 = 0 in that time, a double integrator with
poles p1, p2 (default -5, -5): u2 = -k1 u1 zeta3 - k2 |u1| zeta2, k1 = p1 p2, k2 = -(p1 + p2).

The law needs tau-time to converge in: from tau = 0 it has none, and a large zeta3 asks for
headings the learned chart never saw. ``Approach`` wraps it for any start (docs/method.md):
turn in place while zeta2 is far outside the explored headings, then keep the direction of u1
fixed, through tau = 0 if need be, with zeta2 held within a limit, until the state part has
converged; only then steer for tau = 0. Settling turns back at the edge of the explored drive,
where the chart is extrapolated, and a run that finds on its way that it will reach tau = 0
unsettled (a chart that read tau too large) goes back to settle once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise
from typing import Protocol

import numpy as np

from zccm.sim.kinematics import wrap_angle


@dataclass(frozen=True)
class TimeAxisLaw:
    poles: tuple[float, float] = (-5.0, -5.0)
    speed: float = 1.0
    heading_limit: float | None = None  # bound on zeta2 the law may ask for; None: none

    @property
    def gains(self) -> tuple[float, float]:
        return self.poles[0] * self.poles[1], -(self.poles[0] + self.poles[1])

    def __call__(self, z: np.ndarray, direction: float | None = None) -> tuple[float, float]:
        """(u1, u2); ``direction`` fixes the sign of u1, else it points towards tau = 0."""
        tau, zeta2, zeta3 = z
        if direction is None:
            direction = 1.0 if tau < 0 else -1.0
        k1, k2 = self.gains
        # in |tau|-time zeta3' = w = direction * zeta2, and the law sets w' = v
        wanted = -k1 / k2 * zeta3
        if self.heading_limit is not None:
            wanted = float(np.clip(wanted, -self.heading_limit, self.heading_limit))
        v = -k2 * (direction * zeta2 - wanted)  # = -k1 zeta3 - k2 w while unbounded
        return direction * self.speed, direction * self.speed * v

    def distance_needed(self, z: np.ndarray, tolerance: float, longest: float = 6.0) -> float:
        """The tau-distance after which zeta3 stays within ``tolerance`` on the way to 0."""
        tau, zeta2, zeta3 = (float(v) for v in z)
        k1, k2 = self.gains
        limit = self.heading_limit if self.heading_limit is not None else float("inf")
        w = (1.0 if tau < 0 else -1.0) * zeta2  # zeta3' in |tau|-time
        step, last_outside = 0.005, 0.0
        for k in range(1, int(longest / step) + 1):  # the law above, in plain floats
            wanted = min(max(-k1 / k2 * zeta3, -limit), limit)
            zeta3 += w * step
            w += -k2 * (w - wanted) * step
            if abs(zeta3) > tolerance:
                last_outside = k * step
        return last_outside


class Probe(Protocol):
    """What the method drives: an input applied for a duration, and the sensor read."""

    def move(self, u1: float, u2: float, duration: float) -> None: ...

    def observe(self) -> np.ndarray: ...


def drive_to_origin(probe: Probe, chart: Callable[[np.ndarray], np.ndarray],
                    law: TimeAxisLaw, mixing: np.ndarray, moves: int = 500,
                    period: float = 0.02, within: float = 0.03) -> bool:
    """The law in closed loop straight on a probe, a move of ``period`` per observation and
    the last one the |tau| left; whether it got within ``within`` of tau = 0 in ``moves``.
    The method without the framework: what the tests and the speed bench compare against."""
    for _ in range(moves):
        chained = chart(probe.observe())
        drive, turn = law(chained)
        u1, u2 = mixing @ np.array([drive, turn])
        if abs(chained[0]) < within:
            probe.move(u1, u2, abs(chained[0]))
            return True
        probe.move(u1, u2, period)
    return False


@dataclass
class Approach:
    """Align, converge the state part with u1 held, then the time-axis law to tau = 0."""

    law: TimeAxisLaw = TimeAxisLaw(heading_limit=1.2)
    align_above: float = 1.2  # |zeta2| that starts a turn in place
    aligned_below: float = 0.05  # |zeta2| that ends it
    turn: float = 1.0  # |u2| while turning in place
    settled: float = 0.002  # |zeta3| and |zeta2| at which the state part has converged
    tau_limit: float = 2.0  # |tau| at which settling turns back: inside the explored drive
    retry_above: float = 0.05  # |zeta3| left at tau = 0 that sends a run back to settle
    retries: int = 1  # how often it may; 0 once the run's last move is under way
    phase: str = "align"
    direction: float = 0.0  # sign of u1 while converging the state part
    turning: bool = False

    def __call__(self, z: np.ndarray) -> tuple[float, float]:
        tau, zeta2, zeta3 = z
        if self.phase == "align":
            self.turning = abs(zeta2) > (self.aligned_below if self.turning else self.align_above)
            if self.turning:
                return 0.0, -float(np.sign(zeta2)) * self.turn
            self.phase, self.direction = "settle", 1.0 if tau <= 0 else -1.0
        if self.phase == "settle":
            if self.direction * tau > self.tau_limit:
                self.direction = -self.direction
            towards = self.direction * tau < 0
            room = towards and abs(tau) >= self.law.distance_needed(z, self.settled)
            if max(abs(zeta2), abs(zeta3)) > self.settled and not room:
                return self.law(z, self.direction)
            self.phase = "converge"
        elif self.retries and abs(tau) < self.law.distance_needed(z, self.retry_above):
            self.retries -= 1
            self.phase, self.direction = "settle", 1.0 if tau <= 0 else -1.0
            return self.law(z, self.direction)
        return self.law(z)


def chained_step(z: np.ndarray, u1: float, u2: float, dt: float) -> np.ndarray:
    """Exact step of z' = g1(z) u1 + g2 u2 for constant inputs."""
    z1, z2, z3 = z
    return np.array([z1 + u1 * dt, z2 + u2 * dt, z3 + u1 * (z2 * dt + u2 * dt**2 / 2)])


def advance_along(z: np.ndarray, poses: np.ndarray, mixing: np.ndarray) -> np.ndarray:
    """z carried along the robot's own motion between odometry poses (N, 3), oldest first.

    Each step's forward travel and turn are the inputs it applied (in the mixed inputs the
    chart was learned in), so the equivalent system moves as the robot did meanwhile: how an
    observation sensed in the past is brought to the present.
    """
    inverse = np.linalg.inv(mixing)
    for before, after in pairwise(poses):
        heading = (before[2] + after[2]) / 2
        dx, dy = after[0] - before[0], after[1] - before[1]
        forward = dx * np.cos(heading) + dy * np.sin(heading)
        turn = wrap_angle(after[2] - before[2])
        drive, rotate = inverse @ np.array([forward, turn])
        z = chained_step(z, float(drive), float(rotate), 1.0)
    return z
