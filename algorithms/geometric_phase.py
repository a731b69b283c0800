"""Seed 003's space robot turned by its arm: loops of the joints that leave the platform
turned (a geometric phase), tracked by the seed's model-free adaptive law, with the
kinematic map's parameters estimated by Lemma 3 and the loops planned again (its
Algorithms 2 and 4: sim/space_robot.py is the robot).

The map, linear in the seed's uncertain P = (p1, p2, p3) = ((m1 + m2) l1^2, m2 l2^2,
m2 l1 l2) / J, is phi' = P g with g = -(phi' + w1, phi' + w1 + w2, cos theta2 (2 phi' + 2 w1
+ w2)), w the joint rates. Solved for phi', it predicts how far a loop of the arm turns the
platform, and that depends on the loop's shape only, not on how fast it is run.

A loop, from the arm at rest at 0: the shoulder swings to -A1 (the seed's limits are -35 to
0 degrees), the elbow rises to E, the shoulder swings back, the elbow comes down; each move
from rest to rest along a fifth-order polynomial in t. phi' depends on theta2 only through
the inertias, so the two elbow moves cancel and the loop turns the platform by
A1 (a/D at 0 - a/D at E), a/D = (p1 + p2 + 2 p3 cos theta2) / (1 + p1 + p2 + 2 p3 cos theta2):
the planner takes the fewest loops that reach the goal with E up to 150 degrees, and E for
that many. The seed plans this case in its flat outputs instead (its figure 6a); the loops
are its Algorithms 2 and 4, for the same robot and goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from zccm.algorithms.reduced_adaptive import (
    AdaptiveTracker,
    Gains,
    ParameterEstimate,
    derivatives,
    quintic,
)
from zccm.sim.space_robot import SpaceRobot

Vector = np.ndarray
SHOULDER = math.radians(34)  # A1: theta1 swings over -34 to 0 degrees, inside the seed's -35
ELBOW_MAX = math.radians(150)  # E at the most
ASTRAY = math.radians(45)  # a joint this far from its plan: the tracking has failed
CORNERS = ((0.0, 0.0), (-1.0, 0.0), (-1.0, 1.0), (0.0, 1.0), (0.0, 0.0))  # of A1 and E


def platform_rate(p: Vector, theta2: float, rates: Vector) -> float:
    """phi' = P g solved for phi', for joint rates ``rates`` at elbow angle theta2."""
    c = math.cos(theta2)
    w1, w2 = rates
    return -(p[0] * w1 + p[1] * (w1 + w2) + p[2] * c * (2 * w1 + w2)) / (
        1 + p[0] + p[1] + 2 * p[2] * c)


def regressor(theta2: float, platform: float, rates: Vector) -> Vector:
    """g of phi' = P g, from the measured rates."""
    w1, w2 = rates
    return -np.array([platform + w1, platform + w1 + w2,
                      math.cos(theta2) * (2 * platform + 2 * w1 + w2)])


def share(p: Vector, theta2: float) -> float:
    """a/D: how much of a shoulder swing the platform gives back at elbow angle theta2."""
    arm = p[0] + p[1] + 2 * p[2] * math.cos(theta2)
    return arm / (1 + arm)


def loop_turn(p: Vector, elbow: float, shoulder: float = SHOULDER) -> float:
    """How far one loop turns the platform, by the map with parameters P."""
    return shoulder * (share(p, 0.0) - share(p, elbow))


@dataclass
class ArmPlan:
    """n loops of elbow height E, each over ``loop_time`` s, to turn the platform by ``turn``
    as P predicts (a negative turn runs the loops the other way round)."""

    p: Vector
    turn: float
    loop_time: float = 8.0

    def __post_init__(self) -> None:
        most = loop_turn(self.p, ELBOW_MAX)
        if not most > 0:  # an estimate gone astray: its map turns nothing, or backwards
            raise ValueError(f"the map's parameters {np.round(self.p, 4).tolist()} predict no"
                             " turn of the platform from a loop of the arm")
        self.loops = max(1, math.ceil(abs(self.turn) / most - 1e-9))
        # solve share(E) = share(0) - |turn| / (n A1) for cos E
        target = share(self.p, 0.0) - abs(self.turn) / self.loops / SHOULDER
        rest = self.p[0] + self.p[1]
        cosine = (target * (1 + rest) - rest) / (2 * self.p[2] * (1 - target))
        self.elbow = math.acos(min(1.0, max(-1.0, cosine)))
        self.corners = CORNERS if self.turn >= 0 else CORNERS[::-1]
        self.move = quintic((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), self.loop_time / 4)
        self.duration = self.loops * self.loop_time

    def shape(self, t: float) -> Vector:
        quarter = self.loop_time / 4
        t = min(max(t, 0.0), self.duration)
        index = min(int(t // quarter), 4 * self.loops - 1)
        (a1, e1), (a2, e2) = self.corners[index % 4], self.corners[index % 4 + 1]
        along = float(self.move(t - index * quarter))
        scale = np.array([SHOULDER, self.elbow])
        return scale * (np.array([a1, e1]) + along * np.array([a2 - a1, e2 - e1]))


class ArmLeg:
    """One trajectory of Algorithm 4: planned with P's estimate from where the platform is,
    tracked sample by sample, and watched for Lemma 3 (the estimate is updated after it)."""

    def __init__(self, estimate: ParameterEstimate, goal: float, platform: float,
                 loop_time: float = 8.0, settle: float = 1.0, dt: float = 0.002,
                 gains: Gains | None = None) -> None:
        self.estimate = estimate
        self.plan = ArmPlan(estimate.value.copy(), goal - platform, loop_time)
        self.tracker = AdaptiveTracker(2, dt, gains or Gains())
        self.end = self.plan.duration + settle
        self.previous: tuple[float, Vector] | None = None

    def torques(self, t: float, measured: Vector) -> Vector:
        """The joint torques at t, ``measured`` = (phi, theta1, theta2) then."""
        if self.previous is not None and t > self.previous[0]:
            # the rates by differences over the sample, as Lemma 3 needs them
            rates = (measured - self.previous[1]) / (t - self.previous[0])
            self.estimate.observe(regressor(measured[2], rates[0], rates[1:]), rates[0],
                                  t - self.previous[0])
        self.previous = (t, measured.copy())
        desired = derivatives(self.plan.shape, t)
        error = desired[0] - measured[1:]
        if not np.all(np.abs(error) < ASTRAY):
            raise ValueError(
                f"the arm is {np.degrees(error).round(1).tolist()} degrees off its plan at"
                f" {t:.2f} s into a trajectory: loops of {self.plan.loop_time:g} s are too"
                " fast for the tracker")
        return self.tracker.force(error, desired)


def space_robot_run(goal: float = math.radians(20), guess: float = 0.5,
                    trajectories: int = 3, tolerance: float = math.radians(0.25),
                    loop_time: float = 8.0, settle: float = 1.0, dt: float = 0.002,
                    rate: float = 10.0) -> dict[str, Any]:
    """Algorithm 4 on the seed's space robot (J = 20, l1 = l2 = 1, m1 = m2 = 10), from rest
    at phi = 0 to phi = ``goal``, the arm back at rest at 0, with P estimated from
    ``guess`` times its value (the seed's 0.5)."""
    robot = SpaceRobot()
    robot.place(0.0)
    estimate = ParameterEstimate(guess * robot.parameters, rate)
    legs: list[dict[str, Any]] = []
    for _ in range(trajectories):
        if abs(goal - robot.state[0]) <= tolerance:
            break
        leg = ArmLeg(estimate, goal, robot.state[0], loop_time, settle, dt)
        steps = round(leg.end / dt)
        path = np.zeros((steps + 1, 3))
        path[0] = robot.state[:3]
        for k in range(steps):
            robot.step(tuple(leg.torques(k * dt, robot.state[:3])), dt)
            path[k + 1] = robot.state[:3]
        legs.append({"path": path, "loops": leg.plan.loops, "elbow": leg.plan.elbow,
                     "asked_turn": leg.plan.turn, "parameters_used": leg.plan.p.tolist(),
                     "end": robot.state[:3].copy()})
        estimate.update()
    return {"legs": legs, "parameters": estimate.value.tolist(),
            "true_parameters": robot.parameters.tolist(), "momentum": robot.momentum()}
