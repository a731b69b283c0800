"""Navigation by potential fields (seed 004, section IV-B): the goal attracts, each obstacle
within the detection range repels, and the virtual force is turned into the differential
drive's (v, omega).

Two signs of the seed's printed equations are taken as the standard method has them: the
repulsive force (15) pushes away from the obstacle, (q - q_obs), and the heading law (20)
turns the robot towards the force, omega = k2 (atan2(Fy, Fx) - theta), wrapped to (-pi, pi];
as printed both would drive the robot into what it avoids. The forces of all obstacles are
summed before the law is applied (the seed sums the inputs, which for u1 is the same).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FieldGains:
    """The seed's values (55): xi = 1, eta = 8, k1 = 1, k2 = 4, and rho0 = 3 m."""

    xi: float = 1.0  # attraction
    eta: float = 8.0  # repulsion
    k1: float = 1.0  # forward speed per unit of force along the heading
    k2: float = 4.0  # turn rate per radian of heading error
    rho0: float = 3.0  # m: an obstacle farther than this is not felt
    v_max: float | None = None  # m/s; None: as the seed, no limit
    # m: within this of its goal the robot holds still: the heading of a vanishing force is
    # noise, and a leader turning on the spot turns its followers' slots round it
    arrive: float = 0.02


def wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def attraction(q: np.ndarray, goal: np.ndarray, xi: float) -> np.ndarray:
    """(13): xi (q_goal - q)."""
    return xi * (np.asarray(goal, float) - np.asarray(q, float)[:2])


def repulsion(q: np.ndarray, points: np.ndarray, eta: float, rho0: float) -> np.ndarray:
    """The gradient of (14) summed over the sensed points (each obstacle's nearest point):
    eta (1/d - 1/rho0) / d^2 along (q - p) / d, for each point nearer than rho0."""
    total = np.zeros(2)
    here = np.asarray(q, float)[:2]
    for point in np.asarray(points, float).reshape(-1, 2):
        away = here - point
        d = float(np.hypot(*away))
        if 1e-9 < d <= rho0:
            total += eta * (1.0 / d - 1.0 / rho0) / d**2 * away / d
    return total


def command(q: np.ndarray, force: np.ndarray, gains: FieldGains) -> tuple[float, float]:
    """(21): v = k1 (Fx cos theta + Fy sin theta), omega = k2 (atan2(Fy, Fx) - theta)."""
    theta = float(q[2])
    fx, fy = (float(v) for v in force)
    v = gains.k1 * (fx * np.cos(theta) + fy * np.sin(theta))
    if gains.v_max is not None:
        v = float(np.clip(v, -gains.v_max, gains.v_max))
    omega = gains.k2 * wrap(np.arctan2(fy, fx) - theta) if fx or fy else 0.0
    return float(v), float(omega)


def field_command(q: np.ndarray, goal: np.ndarray, sensed: np.ndarray,
                  gains: FieldGains, pull: float = 1.0) -> tuple[float, float]:
    """The robot's (v, omega) from its pose, its goal and the obstacle points it senses;
    ``pull`` scales the attraction (a moving goal's, in a formation)."""
    push = repulsion(q, sensed, gains.eta, gains.rho0)
    toward = np.asarray(goal, float) - np.asarray(q, float)[:2]
    if np.hypot(*toward) < gains.arrive:
        return 0.0, 0.0
    return command(q, pull * attraction(q, goal, gains.xi) + push, gains)


class PathGoal:
    """A goal that walks along a path: the next waypoint once the robot is within ``reach``
    of the current one (the seed's sinusoid: waypoints of y = 2 sin x, reach 1 m)."""

    def __init__(self, waypoints: np.ndarray, reach: float = 1.0) -> None:
        self.waypoints = np.asarray(waypoints, float).reshape(-1, 2)
        self.reach = reach
        self.index = 0

    def goal(self, q: np.ndarray) -> np.ndarray:
        here = np.asarray(q, float)[:2]
        while self.index < len(self.waypoints) - 1 and \
                np.hypot(*(self.waypoints[self.index] - here)) < self.reach:
            self.index += 1
        return self.waypoints[self.index]

    @property
    def last(self) -> bool:
        return self.index == len(self.waypoints) - 1


def sinusoid(length: float = 10.0, spacing: float = 0.5, amplitude: float = 2.0) -> np.ndarray:
    """Waypoints of y = amplitude sin x from x = spacing to ``length`` (fig. 5)."""
    x = np.arange(spacing, length + 1e-9, spacing)
    return np.column_stack([x, amplitude * np.sin(x)])


def nearest_on_box(point: np.ndarray, centre: np.ndarray, side: float) -> np.ndarray:
    """The point of a square box (an obstacle of the seed's courses) nearest to ``point``."""
    half = side / 2
    return np.clip(np.asarray(point, float)[:2], np.asarray(centre) - half,
                   np.asarray(centre) + half)


def nearest_on_disc(point: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """The point of a disc (another robot) nearest to ``point``."""
    here, centre = np.asarray(point, float)[:2], np.asarray(centre, float)
    away = here - centre
    d = float(np.hypot(*away))
    return centre if d <= radius or d == 0 else centre + away / d * radius
