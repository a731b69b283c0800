"""Seed 003's free-flying space robot: its zero-momentum dynamics, the geometric phase of
its arm's loops, and Algorithm 4 with the map's parameters guessed at half."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from zccm.algorithms.geometric_phase import (
    ArmLeg,
    ArmPlan,
    loop_turn,
    platform_rate,
    regressor,
    space_robot_run,
)
from zccm.algorithms.reduced_adaptive import ParameterEstimate
from zccm.sim.space_robot import SpaceRobot


def test_the_arm_turns_the_platform_with_no_momentum_and_no_energy_lost() -> None:
    robot = SpaceRobot()
    robot.place(0.0)
    for k in range(1000):
        robot.step((3.0 * math.sin(k * 0.01), -2.0), 0.002)
    assert robot.momentum() == pytest.approx(0.0, abs=1e-9)
    assert robot.state[0] != 0.0  # the platform turned, untouched
    energy = robot.energy()
    for _ in range(1000):
        robot.step((0.0, 0.0), 0.002)
    assert robot.energy() == pytest.approx(energy, rel=1e-6)


def test_the_map_linear_in_p_is_the_robots_own() -> None:
    """phi' = P g with the true P, for the rates the simulation gives."""
    robot = SpaceRobot()
    robot.place(0.1, -0.2, 0.7)
    robot.state[3:] = (0.4, -0.9)
    phi_rate = robot.platform_rate(robot.state[2], robot.state[3:])
    p = robot.parameters
    assert platform_rate(p, robot.state[2], robot.state[3:]) == pytest.approx(phi_rate)
    assert p @ regressor(robot.state[2], phi_rate, robot.state[3:]) == pytest.approx(phi_rate)


def test_a_loop_turns_the_platform_as_its_shape_says_whatever_its_pace() -> None:
    p = SpaceRobot().parameters
    plan = ArmPlan(p, math.radians(8))
    assert plan.loops == 1
    times = np.linspace(0.0, plan.duration, 20001)
    shapes = np.array([plan.shape(t) for t in times])
    turned = sum(platform_rate(p, (a[1] + b[1]) / 2, b - a)
                 for a, b in itertools.pairwise(shapes))
    assert turned == pytest.approx(math.radians(8), rel=1e-3)
    assert loop_turn(p, plan.elbow) == pytest.approx(math.radians(8))
    assert shapes[-1] == pytest.approx([0.0, 0.0], abs=1e-12)  # the arm back at rest at 0
    assert shapes[:, 0].min() >= -math.radians(35) and shapes[:, 0].max() <= 0.0


def test_algorithm_4_turns_the_platform_to_20_degrees_with_its_parameters_guessed_at_half(
        ) -> None:
    """The seed's figure 6c: within a quarter degree of 20 in two trajectories."""
    run = space_robot_run(guess=0.5)
    ends = [math.degrees(leg["end"][0]) for leg in run["legs"]]
    assert len(ends) == 2 and abs(ends[-1] - 20.0) < 0.25, ends
    assert abs(ends[0] - 20.0) < 1.0  # the first, planned with P at half, is near already
    assert abs(run["momentum"]) < 1e-9


def test_a_plan_too_fast_for_the_tracker_is_refused_aloud() -> None:
    robot = SpaceRobot()
    robot.place(0.0)
    leg = ArmLeg(ParameterEstimate(robot.parameters * 0.5), math.radians(20), 0.0,
                 loop_time=1.0)
    with pytest.raises(ValueError, match="too fast for the tracker"):
        for k in range(round(leg.end / 0.002)):
            robot.step(tuple(leg.torques(k * 0.002, robot.state[:3])), 0.002)
