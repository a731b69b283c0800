"""Shaped timed moves through a firmware with a P3-DX's acceleration ramps: the robot travels
the arc a move asks for, where the speeds sent as they are fall short; and CONFIG, through
which the driver learns the ramps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zccm.components.pioneer_moves import MoveSchedule, Ramps, shape, stop_lead
from zccm.interfaces.thesis import VelocityCommand
from zccm.sim.arcos import Command, Packet, PacketReader, RobotConfig, command
from zccm.sim.arcos_robot import Firmware, Limits
from zccm.sim.kinematics import Robot, arc

STEP = 0.002  # s between the driver's looks at its schedule (its wall-clock TICK)


def robot(limits: Limits) -> Firmware:
    """A P3-DX's firmware whose watchdog the tests need not feed."""
    firmware = Firmware(Robot(), limits=limits, watchdog=1e6)
    firmware.start(0.0)
    for number in (0, 1, 2, Command.OPEN):
        firmware.receive(Packet(number, b""), 0.0)
    firmware.receive(Packet(Command.ENABLE, command(Command.ENABLE, 1)[4:-2]), 0.0)
    return firmware


def deliver(firmware: Firmware, data: bytes, now: float) -> None:
    for packet in PacketReader().feed(data):
        firmware.receive(packet, now)


def drive(firmware: Firmware, schedule: MoveSchedule, moves: list[VelocityCommand],
          ramps: tuple[int, int]) -> tuple[float, list[float]]:
    """What the driver does on a wall clock: every STEP and at each instant the schedule
    changes, the accelerations and the whole units it wants. Returns the moves' ends."""
    now, sent, sent_ramps, ends = 0.0, (0, 0), (ramps[0], ramps[0], ramps[1], ramps[1]), []
    for move in moves:
        schedule.command(move, now)
    while schedule.moves or now < 0.05:
        speeds, done = schedule.due(now)
        ends += [d.stamp for d in done]
        accelerations = schedule.accelerations() or ramps
        wanted = (accelerations[0], accelerations[0], accelerations[1], accelerations[1])
        for number, sign, value, old in zip((Command.SETA, Command.SETA, Command.SETRA,
                                             Command.SETRA), (1, -1, 1, -1), wanted, sent_ramps,
                                            strict=True):
            if value != old:
                deliver(firmware, command(number, sign * value), now)
        sent_ramps = wanted
        units = (round(speeds[0] * 1000), round(math.degrees(speeds[1])))
        if units != sent:
            deliver(firmware, command(Command.VEL, units[0]) + command(Command.RVEL, units[1]),
                    now)
            sent = units
        change = schedule.next_change()
        now = now + STEP if change is None or change <= now + 1e-12 else min(now + STEP, change)
        firmware.advance(now)
    firmware.advance(now + 2.0)  # whatever is left of the ramps
    return now, ends


P3DX = Limits()  # 300 mm/s^2, 100 deg/s^2, up and down
P3DX_RAMPS = Ramps(300, 100)


@pytest.mark.parametrize("u1, u2, duration", [
    (1.0, 0.0, 0.02),   # a Jacobian excursion of the exploration: 20 mm
    (0.0, 1.0, 0.02),   # and its turn: 1.1 degrees
    (1.0, 0.0, 0.5),    # a Stage 2 drive
    (0.3, 0.5, 4.0),    # long enough to reach full speed: an arc
    (-0.5, 0.8, 0.3),   # a short arc backwards
])
def test_a_shaped_move_travels_its_arc_through_the_ramps(u1: float, u2: float,
                                                         duration: float) -> None:
    firmware = robot(Limits())
    schedule = MoveSchedule(ramps=P3DX_RAMPS, whole_units=True)
    drive(firmware, schedule, [VelocityCommand(stamp=0, u1=u1, u2=u2, duration=duration,
                                               seq=1)], (300, 100))
    want = arc(np.zeros(3), u1, u2, duration)
    # the leading axis exact, the other in whole units near the move's ratio, ramps in
    # whole mm/s^2 and deg/s^2: within a millimetre and 0.3 % of the path, and 2 mrad
    path = abs(u1) * duration
    assert firmware.robot.pose[:2] == pytest.approx(want[:2], abs=1e-3 + 3e-3 * path)
    assert firmware.robot.pose[2] == pytest.approx(want[2], abs=2e-3)
    assert firmware.velocity == (0.0, 0.0)


def test_sent_as_they_are_the_speeds_of_a_short_move_fall_short() -> None:
    firmware = robot(Limits())
    drive(firmware, MoveSchedule(), [VelocityCommand(stamp=0, u1=1.0, u2=0.0, duration=0.02,
                                                     seq=1)], (300, 100))
    assert firmware.robot.pose[0] < 0.001  # 0.12 mm of the 20 asked for


def test_shapes_hold_for_as_long_as_the_travel_needs() -> None:
    # 1 m/s against 300 mm/s^2: 0.3 of the speeds per s^2
    short = shape((1000.0, 0.0), 0.02, P3DX_RAMPS)
    assert short.scale == pytest.approx(math.sqrt(0.3 * 0.02))
    assert short.drive == pytest.approx(short.coast) == pytest.approx(math.sqrt(0.02 / 0.3))
    assert short.accelerations == (300, 100)
    long = shape((100.0, 0.0), 2.0, P3DX_RAMPS)  # full speed after a third of a second
    assert (long.scale, long.drive, long.coast) == pytest.approx((1.0, 2.0, 1 / 3))
    # an arc: the turn is the tighter ramp, the drive follows it in proportion
    mixed = shape((200.0, 50.0), 1.0, P3DX_RAMPS)  # 1.5 for the drive, 2 for the turn
    assert mixed.accelerations == (300, 75) and mixed.scale == pytest.approx(1.0)
    lead, decelerations = stop_lead((1000.0, 0.0), P3DX_RAMPS)
    assert lead == pytest.approx(0.5 / 0.3) and decelerations == (300, 100)


def test_a_move_that_ends_at_an_instant_stops_early_by_what_slowing_travels() -> None:
    firmware = robot(Limits())
    schedule = MoveSchedule(ramps=P3DX_RAMPS, whole_units=True)
    deliver(firmware, command(Command.VEL, 300), 0.0)  # already at 0.3 m/s
    firmware.advance(2.0)
    start = firmware.robot.pose.copy()
    schedule.command(VelocityCommand(stamp=2.0, u1=0.3, u2=0.0, until=3.0, seq=9), 2.0)
    sent, now = 300, 2.0
    while schedule.moves:
        speeds, _ = schedule.due(now)
        units = round(speeds[0] * 1000)
        if units != sent:
            deliver(firmware, command(Command.VEL, units), now)
            sent = units
        now += STEP
        firmware.advance(now)
    firmware.advance(now + 2.0)
    assert firmware.robot.pose[0] - start[0] == pytest.approx(0.3, abs=2e-3)


def test_config_carries_the_ramps_that_seta_and_setra_set() -> None:
    firmware = robot(Limits())
    for number, value in ((Command.SETA, 20000), (Command.SETA, -800), (Command.SETRA, 50),
                          (Command.SETRA, -900)):
        deliver(firmware, command(number, value), 0.1)
    [reply] = firmware.receive(Packet(Command.CONFIG, b""), 0.2)
    config = RobotConfig.decode(PacketReader().feed(reply)[0])
    # up to the tops (2000 mm/s^2, 500 deg/s^2), each sign its own
    assert (config.acceleration, config.deceleration) == (2000, 800)
    assert (config.rotational_acceleration, config.rotational_deceleration) == (50, 500)
    assert (config.robot_class, config.subclass, config.sip_cycle_ms) == ("Pioneer", "p3dx-sh",
                                                                         100)
    assert RobotConfig.decode(PacketReader().feed(config.encode())[0]) == config
