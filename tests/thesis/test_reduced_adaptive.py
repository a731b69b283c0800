"""Seed 003: its robots' dynamics, and its Algorithms 1 and 3 on them, without Zenoh."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zccm.algorithms.reduced_adaptive import (
    AdaptiveTracker,
    FlatPath,
    Gains,
    ParameterEstimate,
    derivatives,
    two_wheel_run,
    vehicle_run,
)
from zccm.sim.dynamics import ThreeWheelVehicle, TorqueDrivenRobot, TwoWheelRobot

# four starts of the kind of the seed's figure 2 (its text gives none): ahead of, beside and
# behind the goal, and the thesis's own
STARTS = [(-4.0, 2.0, 0.0), (-3.0, -2.0, 0.6), (3.0, 1.5, 0.0), (-2.0, 0.5, math.pi / 4)]


def test_the_two_wheel_robot_rolls_along_its_heading_as_its_torques_say() -> None:
    robot = TwoWheelRobot(m=10.0, J=10.0)
    robot.place(np.array([0.0, 0.0, 0.3]))
    for _ in range(500):
        robot.step((2.0, 1.0), 0.002)  # 1 s: v' = 3/10, omega' = 1/10
    v, omega = robot.velocity
    assert (v, omega) == (pytest.approx(0.3), pytest.approx(0.1))
    x, y, theta = robot.pose
    assert theta == pytest.approx(0.3 + 0.05)
    heading = math.atan2(y, x)  # no slip: it went (nearly) along its heading
    assert 0.3 < heading < 0.35


def test_the_vehicle_keeps_its_energy_and_its_rolling_constraints_without_inputs() -> None:
    vehicle = ThreeWheelVehicle(length=1.0)
    vehicle.place(np.array([0.0, 0.0, 0.2, 0.3]))
    vehicle.state[5:] = (1.5, 0.4)  # moving and steering
    before = vehicle.energy()
    for _ in range(1000):
        vehicle.step((0.0, 0.0), 0.002)
    assert vehicle.energy() == pytest.approx(before, rel=1e-6)
    x_rate, y_rate, theta_rate = vehicle.derivative(vehicle.state, (0.0, 0.0))[:3]
    theta, phi, v = vehicle.state[2], vehicle.state[3], vehicle.state[5]
    assert x_rate * math.sin(theta) - y_rate * math.cos(theta) == pytest.approx(0.0, abs=1e-12)
    assert theta_rate == pytest.approx(v * math.tan(phi) / vehicle.length)


def test_a_flat_path_meets_its_end_conditions_and_refuses_what_it_cannot_be() -> None:
    path = FlatPath(np.array([-2.0, 0.5, math.pi / 4]), np.zeros(3), 10.0)
    assert path.configuration(0.0)[:3] == pytest.approx((-2.0, 0.5, math.pi / 4))
    assert path.configuration(10.0)[:3] == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert path.configuration(20.0) == path.configuration(10.0)  # at rest after its end
    with pytest.raises(ValueError, match="within 90 degrees"):
        FlatPath(np.array([-2.0, 0.5, math.pi]), np.zeros(3), 10.0)
    with pytest.raises(ValueError, match="turn"):
        FlatPath(np.array([-0.05, 1.0, 0.0]), np.zeros(3), 10.0)


def worst_gap_to_the_law_with_its_rate(dt: float, span: float = 2.0) -> float:
    """The largest gap, relative, between the tracker and eqs. (9)-(10) integrated with e'
    known, along an error e = 0.1 sin 3t against a plan x2d = sin t."""
    g = Gains()
    tracker = AdaptiveTracker(1, dt, g)
    w = f = A = B = worst = 0.0
    for k in range(round(span / dt)):
        t = k * dt
        e, e_rate = 0.1 * math.sin(3 * t), 0.3 * math.cos(3 * t)
        d1, d2, d3 = math.cos(t), -math.sin(t), -math.cos(t)
        force = tracker.force(np.array([e]), (np.zeros(1), np.array([d1]), np.array([d2]),
                                              np.array([d3])))[0]
        direct = A * d2 + B * d1 + f + g.k1 * g.gamma ** 2 * w + g.k2 * g.gamma ** 2 * e
        worst = max(worst, abs(force - direct) / (1 + abs(direct)))
        q = e_rate + g.k2 / g.k1 * e
        w += dt * (-2 * g.gamma * w + g.gamma ** 2 * e_rate)
        f += dt * (-g.sigma * f + g.beta * q)
        A += dt * (-g.sigma * A + g.beta * q * d2)
        B += dt * (-g.sigma * B + g.beta * q * d1)
    return worst


def test_the_tracker_integrated_by_parts_is_the_seeds_law_with_the_error_rate() -> None:
    """The rewriting that spares the rate is the same law: the two differ by their
    discretisation only, a gap that falls tenfold with the step."""
    coarse, fine = (worst_gap_to_the_law_with_its_rate(dt) for dt in (1e-3, 1e-4))
    assert fine < 0.04 and coarse / fine > 8


@pytest.mark.parametrize("start", STARTS)
def test_algorithm_1_takes_the_two_wheel_robot_to_the_origin(start: tuple[float, ...]) -> None:
    """The seed's figure 2: no model information or rate measurement, its gains, 2 ms."""
    run = two_wheel_run(np.array(start))
    final = run["pose"][-1]
    assert math.hypot(*final[:2]) < 0.015 and abs(final[2]) < 0.005
    tracking = np.hypot(*(run["pose"][:, :2] - run["plan"][:, :2]).T)
    assert tracking.max() < 0.02


def test_the_same_gains_hold_for_another_robot_they_were_not_tuned_for() -> None:
    """Model-free: the seed's gains on a robot five times lighter and three times heavier."""
    for m, J in ((2.0, 2.0), (30.0, 30.0)):
        final = two_wheel_run(np.array(STARTS[3]), m=m, J=J)["pose"][-1]
        assert math.hypot(*final[:2]) < 0.03, (m, J, final)


def test_algorithm_3_brings_the_vehicle_home_in_two_trajectories_with_its_wheelbase_wrong() -> None:
    """The seed's figure 4b: from (10, 10, 0, 0), l = 1 guessed 1.2 and 0.8. A guess too long
    turns the vehicle more than its plan, and it stops short; too short, less, and it
    overshoots and comes back in the second trajectory."""
    outcomes = {}
    for guess in (1.2, 0.8):
        run = vehicle_run(np.array([10.0, 10.0, 0.0, 0.0]), length_guess=guess)
        legs = run["legs"]
        assert len(legs) == 2 and run["ended"] == "within 0.1 m of the goal", run["ended"]
        first, second = (np.asarray(leg["end"]) for leg in legs)
        assert math.hypot(*second[:2]) < 0.1
        assert abs(run["length_estimate"] - 1.0) < abs(guess - 1.0) / 5
        outcomes[guess] = first
    assert outcomes[1.2][0] > 1.0  # stopped short of the goal (it reverses towards -x)
    assert outcomes[0.8][0] < -1.0  # past it


def test_lemma_3_moves_the_estimate_by_the_rate_it_is_given() -> None:
    estimate = ParameterEstimate(value=np.array([2.0]), rate=1.0)
    for _ in range(100):
        estimate.observe(g=1.0, x1_rate=1.0, dt=0.01)  # the true P is 1
    assert estimate.update() == pytest.approx([2.0 - 1.0 * 0.5])  # E g / (1 + g^2) = 1/2


def test_velocity_commands_reach_a_torque_driven_robot_through_its_servo() -> None:
    robot = TorqueDrivenRobot(m=10.0, J=10.0)
    robot.teleport(np.zeros(3))
    robot.step(0.5, 0.2, 1.0)  # twenty servo time constants
    assert robot.speed == pytest.approx(0.5, rel=1e-6)
    assert robot.body.velocity[1] == pytest.approx(0.2, rel=1e-6)
    assert robot.wheel_travel.mean() == pytest.approx(0.5 - 0.5 * 0.05, rel=0.01)


def test_the_plans_derivatives_are_the_curves() -> None:
    value, first, second, third = derivatives(lambda t: np.array([t ** 3]), 1.0)
    assert (value[0], first[0], second[0], third[0]) == (
        pytest.approx(1.0), pytest.approx(3.0), pytest.approx(6.0), pytest.approx(6.0))
