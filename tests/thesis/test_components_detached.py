"""The thesis components' own logic, run detached: no Zenoh, plain calls."""

from __future__ import annotations

import numpy as np
import pytest

from zccm.components.experiment import Experiment
from zccm.components.explorer import Explorer
from zccm.components.odometry import Odometry, dead_reckon
from zccm.components.pioneer import PioneerSim, TimedDrive
from zccm.components.sensor_map import SensorMap
from zccm.errors import DeviceError
from zccm.interfaces.thesis import (
    MotionDone,
    Pose2D,
    RunResult,
    SensorObservation,
    TorqueCommand,
    VelocityCommand,
    WheelTicks,
)
from zccm.sim.kinematics import Robot


def test_timed_moves_end_exactly_inside_a_step() -> None:
    drive = TimedDrive(Robot())
    drive.command(1.0, 0.0, 0.025, seq=7)
    drive.command(0.0, 1.0, 0.01, seq=8)
    done = drive.advance(0.01) + drive.advance(0.01) + drive.advance(0.01)
    assert [seq for seq, _ in done] == [7] and done[0][1] == pytest.approx(0.005)
    assert drive.robot.pose[0] == pytest.approx(0.025)
    done = drive.advance(0.01)
    assert [seq for seq, _ in done] == [8]
    assert drive.robot.pose[2] == pytest.approx(0.01)  # 0.005 s in the step before, 0.005 now
    drive.advance(0.05)
    assert drive.robot.pose[2] == pytest.approx(0.01)  # stopped after the timed moves


def test_a_held_command_runs_out_after_the_watchdog() -> None:
    drive = TimedDrive(Robot(), watchdog=1.0)
    drive.command(0.5, 0.0, 0.0, seq=0)  # held until the next command...
    drive.advance(0.4)
    drive.command(0.5, 0.0, 0.0, seq=0)  # ...which restarts the watchdog
    for _ in range(30):
        drive.advance(0.1)
    assert drive.robot.pose[0] == pytest.approx(0.5 * (0.4 + 1.0))  # then it stopped
    assert drive.hold == (0.0, 0.0) and drive.tripped == 1
    drive.command(0.2, 0.0, 3.0, seq=1)  # a timed move is a command until it ends
    drive.advance(3.5)
    assert drive.robot.pose[0] == pytest.approx(0.7 + 0.6) and drive.tripped == 1


def test_a_scheduled_stop_can_be_corrected_until_it_has_happened() -> None:
    pioneer = PioneerSim({})
    pioneer.configure()
    pioneer.last = 0.0  # sim time 0
    pioneer.on_command(VelocityCommand(stamp=0.0, u1=1.0, u2=0.0, until=0.5, seq=9))
    pioneer.on_command(VelocityCommand(stamp=0.0, u1=1.0, u2=0.0, until=0.3, seq=9))
    done = pioneer.drive.advance(1.0)
    assert [seq for seq, _ in done] == [9] and pioneer.robot.pose[0] == pytest.approx(0.3)
    pioneer.ended.add(9)
    pioneer.on_command(VelocityCommand(stamp=1.0, u1=1.0, u2=0.0, until=2.0, seq=9))  # late
    assert not pioneer.drive.queue


def test_a_motion_done_counts_only_for_the_move_its_receiver_sent() -> None:
    """A stray MotionDone (a hand-made pub with no sender, a repeat, an old seq) once ended
    the explorer's move early and so its whole exploration; another commander's passes by."""
    explorer = Explorer({})
    explorer.configure()
    me = explorer.name
    explorer.seq = 4  # move 4 sent and awaited
    explorer.done_seq = 3
    for stray in (MotionDone(seq=4, stamp=1.0), MotionDone(seq=99, stamp=1.0, sender=me),
                  MotionDone(seq=3, stamp=1.0, sender=me)):
        explorer.on_motion_done(stray)
    explorer.on_motion_done(MotionDone(seq=4, stamp=1.0, sender="controller"))  # not its own
    assert explorer.done_seq == 3
    rejected = explorer.context.rejected
    assert [port for port, _ in rejected] == ["motion_done"] * 3
    assert f"seq 4 from sender '(none)' answers no move of {me} (awaiting: 4)" in rejected[0][1]
    explorer.on_motion_done(MotionDone(seq=4, stamp=2.0, sender=me))
    assert (explorer.done_seq, explorer.done_stamp) == (4, 2.0)
    explorer.on_motion_done(MotionDone(seq=4, stamp=3.0, sender=me))  # a repeat
    assert explorer.done_stamp == 2.0 and len(rejected) == 4


def test_the_robot_answers_a_timed_move_to_its_sender() -> None:
    pioneer = PioneerSim({})
    pioneer.configure()
    pioneer.last = pioneer.now() - 1.0
    pioneer.on_command(VelocityCommand(stamp=0.0, u1=0.1, u2=0.0, duration=0.2, seq=5,
                                       sender="explorer"))
    pioneer.step()
    [done] = pioneer.context.outputs["motion_done"]
    assert isinstance(done, MotionDone) and (done.seq, done.sender) == (5, "explorer")


def test_a_move_never_answered_is_named_as_the_robots_silence_not_a_crash() -> None:
    explorer = Explorer({"move_timeout": 0.05})
    explorer.configure()
    with pytest.raises(DeviceError, match=r"move 1 \(0\.020 s\) was never reported done: no "
                                          r"MotionDone from the robot within 0\.070 s of "
                                          "simulated time"):
        explorer.move(1.0, 0.0, 0.02)


def test_the_explorer_averages_observations_sensed_after_the_stop() -> None:
    explorer = Explorer({"average": 3})
    explorer.configure()
    explorer.done_stamp = 1.0  # the robot stopped at 1.0 s
    for stamp, value in [(0.9, 100.0), (1.0, 1.0), (1.1, 2.0), (1.2, 6.0)]:
        explorer.on_observation(SensorObservation(stamp=stamp, s=[value, 0.0, -value]))
    assert explorer.observe().tolist() == [3.0, 0.0, -3.0]  # never the one sensed moving


def test_pioneer_facet_teleports_and_reads_truth() -> None:
    pioneer = PioneerSim({"start": [1.0, 2.0, 0.5]})
    pioneer.configure()
    assert pioneer.truth().x == 1.0
    moved = pioneer.teleport(-2.0, 0.5, 0.785398)
    assert (moved.x, moved.y, moved.theta) == (-2.0, 0.5, 0.785398)
    assert pioneer.reset().theta == 0.5


def test_odometry_dead_reckons_and_grows_its_covariance() -> None:
    pose = np.zeros(3)
    for _ in range(100):  # a quarter circle of radius 1 on a 0.33 m axle
        arc_length = np.pi / 2 / 100
        pose = dead_reckon(pose, arc_length * (1 - 0.165), arc_length * (1 + 0.165), 0.33)
    assert np.allclose(pose, [1.0, 1.0, np.pi / 2], atol=1e-3)
    odometry = Odometry()
    odometry.configure()
    ticks_per_metre = 128_000
    for k in range(11):
        odometry.on_ticks(WheelTicks(stamp=k * 0.1, left=k * ticks_per_metre // 10,
                                     right=k * ticks_per_metre // 10))
    [*_, last] = odometry.context.outputs["estimate"]
    assert last.x == pytest.approx(1.0) and last.y == pytest.approx(0.0)
    covariance = np.array(last.covariance).reshape(3, 3)
    assert covariance[0, 0] > 0 and covariance[1, 1] > 0
    first = np.array(odometry.context.outputs["estimate"][0].covariance).reshape(3, 3)
    assert np.trace(covariance) > np.trace(first)


def test_sensor_map_applies_the_map_and_relative_noise() -> None:
    sensor = SensorMap({"map": "H2"})
    sensor.configure()
    sensor.on_pose(Pose2D(stamp=1.5, x=0.1, y=0.2, theta=0.3))
    [observation] = sensor.context.outputs["observation"]
    assert observation.stamp == 1.5 and observation.source == "H2"
    assert np.allclose(observation.s, [np.sinh(0.2), np.exp(0.1), np.arctan(0.3)])
    noisy = SensorMap({"map": "H1", "noise": 0.01, "seed": 3})
    noisy.configure()
    for _ in range(2000):
        noisy.on_pose(Pose2D(stamp=0.0, x=5.0, y=0.0, theta=0.0))
    values = np.array([o.s for o in noisy.context.outputs["observation"]])
    assert values[:, 0].std() == pytest.approx(0.05, rel=0.1)  # 1 % of 5
    assert values[:, 1].std() == pytest.approx(0.01, rel=0.1)  # 1 % of the floor, 1 unit


def test_a_list_of_expressions_is_a_map() -> None:
    sensor = SensorMap({"map": ["x + exp(y)", "exp(x) - y", "theta**3"]})
    assert sensor.attributes.map == "[x + exp(y), exp(x) - y, theta**3]"
    with pytest.raises(ValueError, match="unknown name 'z'"):
        SensorMap({"map": "[x, y, z]"})


def test_the_experiment_takes_only_the_result_of_the_run_under_way() -> None:
    experiment = Experiment({})
    experiment.configure()
    experiment.awaited = 1

    def result(run: int) -> RunResult:
        return RunResult(run=run, converged=True, reason="tau reached 0", sim_time_s=1.0,
                         final_chained=[0.0, 0.0, 0.0])

    experiment.on_result(result(0))  # an earlier run's, or a forged one
    assert experiment.results == {}
    experiment.on_result(result(1))
    experiment.on_result(result(1))  # a repeat
    assert list(experiment.results) == [1]
    assert [port for port, _ in experiment.context.rejected] == ["result", "result"]


def test_a_torque_driven_pioneer_rolls_on_its_torques_until_its_watchdog() -> None:
    pioneer = PioneerSim({"dynamics": "torque", "mass": 10.0, "inertia": 10.0,
                          "watchdog": 0.5})
    pioneer.configure()
    pioneer.torques, pioneer.last = (1.0, 1.0), pioneer.now() - 0.2  # as on_torque holds them
    pioneer.torques_at = pioneer.last
    pioneer.step()  # 0.2 s at 2 N: v = 0.04 m/s
    assert pioneer.robot.speed == pytest.approx(0.04, rel=1e-3)  # the wall clock ran on a little
    pioneer.last -= 1.0  # a step of 1 s, which begins 0.3 s after they came: 0.2 s are left
    pioneer.torques_at = pioneer.last - 0.3
    pioneer.step()  # then the watchdog: the servo stops it
    assert pioneer.torques is None and pioneer.drive.tripped == 1
    assert abs(pioneer.robot.speed) < 1e-3


def test_a_pioneer_on_velocities_refuses_torques_once_aloud_and_counts_them() -> None:
    pioneer = PioneerSim({})
    pioneer.configure()
    for _ in range(3):
        pioneer.on_torque(TorqueCommand(stamp=0.0, right=1.0, left=1.0))
    assert pioneer.refused_torques == 3 and pioneer.torques is None


def test_a_torque_driven_pioneer_says_a_timed_move_is_done_once_it_has_stopped() -> None:
    """As a real Pioneer's firmware: with mass, the robot still rolls when the move's time
    is up, and a move reported done then would have the explorer sense it moving."""
    pioneer = PioneerSim({"dynamics": "torque"})
    pioneer.configure()
    pioneer.last = pioneer.now() - 0.01
    pioneer.on_command(VelocityCommand(stamp=0.0, u1=0.3, u2=0.0, duration=0.2, seq=4))
    pioneer.last = pioneer.now() - 0.25
    pioneer.step()  # past the move's end: the servo is still bringing it to rest
    assert not pioneer.context.outputs.get("motion_done") and pioneer.settling
    pioneer.last = pioneer.now() - 1.0
    pioneer.step()
    [done] = pioneer.context.outputs["motion_done"]
    assert isinstance(done, MotionDone) and done.seq == 4 and abs(pioneer.robot.speed) < 1e-3


def test_torques_that_run_out_within_a_step_leave_the_servo_only_the_rest_of_it() -> None:
    pioneer = PioneerSim({"dynamics": "torque", "mass": 10.0, "inertia": 10.0,
                          "watchdog": 0.5, "servo_time": 0.05})
    pioneer.configure()
    pioneer.torques, pioneer.last = (1.0, 1.0), pioneer.now() - 1.0  # a step of 1 s
    pioneer.torques_at = pioneer.last + 0.49  # they run out 0.99 s into it
    pioneer.step()
    # 0.99 s at 2 N, then 0.01 s of the servo: v = 0.198 exp(-0.2), not a second more
    assert pioneer.robot.speed == pytest.approx(0.198 * np.exp(-0.2), rel=0.01)
