"""The known-model references of seed 004, without Zenoh."""

from __future__ import annotations

import numpy as np
import pytest

from zccm.algorithms.adaptive_camera import AdaptiveTracker, ImageFrame, ImagePath
from zccm.algorithms.known_model import (
    KnownChart,
    SampledPoseLaw,
    nominal_inputs,
    sampled_loop,
    sampled_stable,
    seed_chained,
    simulate_sampled,
)
from zccm.algorithms.time_axis import Approach, TimeAxisLaw
from zccm.components.known_model_controller import compose
from zccm.sim.kinematics import DriveModel, Robot
from zccm.sim.sensors import SensorModel

SEED_START = (10.0, 1.0, np.pi / 2)  # seed 004's figures 7 and 8


def test_the_seeds_stability_conditions() -> None:
    assert sampled_stable(1.0, (3.0, 2.0), 0.5)
    assert not sampled_stable(1.0, (5.0, 2.0), 0.5)
    assert not sampled_stable(5.0, (3.0, 2.0), 0.5)  # |1 - k1 T| = 1.5
    radius = np.abs(np.linalg.eigvals(sampled_loop(1.0, (3.0, 2.0), 0.5))).max()
    assert radius == pytest.approx(np.sqrt(0.75))  # det of [[1.25, 0.5], [-1.5, 0]]


def test_figure_7_converges_and_figure_8_oscillates_in_x() -> None:
    stable = simulate_sampled(SampledPoseLaw(1.0, (3.0, 2.0)), SEED_START, 0.5, 30.0)
    assert np.abs(stable[-1]).max() < 0.01
    unstable = simulate_sampled(SampledPoseLaw(1.0, (5.0, 2.0)), SEED_START, 0.5, 30.0)
    x = unstable[:, 0]
    assert abs(x[-1]) > 100  # x grows without bound
    late = x[len(x) // 2:]
    assert np.sum(np.diff(np.sign(late)) != 0) >= 3  # while changing sign: an oscillation
    assert abs(unstable[-1, 2]) < 1e-6  # theta alone converges (|1 - k1 T| < 1)


def test_the_continuous_law_converges_too() -> None:
    poses = simulate_sampled(SampledPoseLaw(1.0, (3.0, 2.0)), SEED_START, 0.001, 30.0, 0.001)
    assert np.abs(poses[-1]).max() < 0.01


def test_seed_coordinates_follow_the_chained_form() -> None:
    pose, v, omega, dt = np.array([1.0, -0.5, 0.3]), 0.7, 0.4, 1e-6
    robot = Robot(DriveModel(), pose.copy())
    robot.step(v, omega, dt)
    rate = (seed_chained(robot.pose) - seed_chained(pose)) / dt
    z = seed_chained(pose)
    assert rate == pytest.approx([omega, z[2] * omega, v - z[1] * omega], abs=1e-4)


@pytest.mark.parametrize("ratio", [1.0, 1.5])
def test_nominal_inputs_invert_the_drive(ratio: float) -> None:
    model = DriveModel(wheel_radius_ratio=ratio)
    u1, u2 = nominal_inputs(model, 0.4, -0.9)
    assert model.body_velocity(u1, u2) == pytest.approx((0.4, -0.9))


@pytest.mark.parametrize("start", [(-2.0, 0.5, np.pi / 4), (1.5, -1.0, 2.8), (0.0, 1.5, -0.3)])
def test_the_known_chart_brings_the_robot_to_the_origin(start: tuple[float, float, float]) -> None:
    chart, robot = KnownChart(), Robot(DriveModel(), np.array(start))
    approach = Approach(TimeAxisLaw(heading_limit=3.0), align_above=3.0, tau_limit=np.inf)
    for _ in range(5000):
        z = chart(robot.pose)
        drive, turn = approach(z)
        v, omega = chart.body_velocity(robot.pose, drive, turn)
        if approach.phase == "converge" and abs(z[0]) < 0.01:
            robot.step(v, omega, abs(z[0]))
            break
        robot.step(v, omega, 0.01)
    assert np.hypot(*robot.pose[:2]) < 0.005


def test_compose_carries_a_start_mark_along_odometry() -> None:
    start = np.array([-2.0, 0.5, np.pi / 4])
    origin, now = np.array([3.0, 1.0, 1.0]), np.array([3.0 + np.cos(1.0), 1.0 + np.sin(1.0), 1.5])
    moved = compose(start, origin, now)  # one metre forward, then a turn of 0.5
    assert moved == pytest.approx([-2 + np.cos(np.pi / 4), 0.5 + np.sin(np.pi / 4),
                                   np.pi / 4 + 0.5])


OVERHEAD = "[120*(0.87758*x - 0.47943*y) + 320, 120*(0.47943*x + 0.87758*y) + 240, theta + 0.5]"


def track_overhead(spec: str, start: tuple[float, float, float],
                   inverse_gain: float) -> tuple[float, AdaptiveTracker]:
    """The adaptive tracker on a sensor map, without Zenoh: (final distance, tracker)."""
    frame = ImageFrame()
    sensors, robot = SensorModel(spec), Robot(DriveModel(), np.array(start))
    goal, here = sensors(np.zeros(3)), sensors(robot.pose)
    path = ImagePath(frame.point(here), frame.heading(here), frame.point(goal),
                     frame.heading(goal), duration=6.0)
    tracker = AdaptiveTracker(path, inverse_gain)
    for k in range(650):
        s = sensors(robot.pose)
        robot.step(*tracker(frame.point(s), frame.heading(s), k * 0.01, 0.01), 0.01)
    return float(np.hypot(*robot.pose[:2])), tracker


def test_the_adaptive_tracker_learns_the_scale_and_reaches_the_origin() -> None:
    scale = None  # image units per metre, as the controller carries it from run to run
    for start in [(-2.0, 0.5, np.pi / 4), (1.5, 1.0, -0.4), (1.8, -0.8, 0.2)]:
        length = 120 * np.hypot(*start[:2])  # the start-goal image distance
        guess = 0.05 if scale is None else length / scale  # at first 40 times too low
        distance, tracker = track_overhead(OVERHEAD, start, guess)
        assert distance < 0.005, start
        scale = tracker.path.length / tracker.inverse_gain
        assert scale == pytest.approx(120.0, rel=0.1)


def test_the_tracker_errors_decrease_along_the_lyapunov_function() -> None:
    spec = OVERHEAD
    sensors, robot = SensorModel(spec), Robot(DriveModel(), np.array([-2.0, 0.5, 0.3]))
    goal, here = sensors(np.zeros(3)), sensors(robot.pose)
    frame = ImageFrame()
    path = ImagePath(frame.point(here), frame.heading(here) + 0.4, frame.point(goal),
                     frame.heading(goal), duration=6.0)  # a reference that starts askew
    tracker = AdaptiveTracker(path, 0.2)
    gain = 120 / path.length
    values = []
    for k in range(500):
        s = sensors(robot.pose)
        e_x, e_y, e_theta = tracker.errors(frame.point(s), frame.heading(s), k * 0.01)
        estimate = (tracker.inverse_gain - 1 / gain) ** 2 * gain / (2 * tracker.gamma)
        values.append((e_x**2 + e_y**2) / 2 + (1 - np.cos(e_theta)) / tracker.k_y + estimate)
        robot.step(*tracker(frame.point(s), frame.heading(s), k * 0.01, 0.01), 0.01)
    assert max(np.diff(values)) < 1e-3 * values[0]  # V never rises (but for the steps)
    assert values[-1] < 0.05 * values[0]
