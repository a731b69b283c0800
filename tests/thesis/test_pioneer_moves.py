"""The Pioneer driver's moves against the simulated firmware at the timings robots and
simulators have: a 10 ms cycle, the 100 ms of Stage, MobileSim and AMRISim, ramps capped as a
P3-DX's or taken as AMRISim takes them, and packets that come late. In process: the driver's
own code over a link into the firmware, on the link's clock."""

from __future__ import annotations

import math
import random
import threading

import numpy as np
import pytest

from zccm.components.pioneer_driver import Pioneer
from zccm.components.pioneer_moves import MoveSchedule, Ramps, cycles_for
from zccm.interfaces.thesis import MotionDone, VelocityCommand
from zccm.model.clock import Clock
from zccm.model.component import Context
from zccm.sim.arcos import (
    SIP_MOVING,
    SIP_STOPPED,
    Command,
    Packet,
    PacketReader,
    RobotConfig,
    command,
)
from zccm.sim.arcos_robot import Firmware, Limits
from zccm.sim.kinematics import PIONEER_AXLE, Robot, arc

P3DX = Limits()  # 300 mm/s^2 and 100 deg/s^2 up and down, capped at 2000 and 500
UNCAPPED = Limits(acceleration_top=math.inf, rotational_acceleration_top=math.inf)


class LinkClock(Clock):
    """The bench's time: the driver's now is the link's. It cannot move while the driver
    waits inside a SIP's handling, so a wait defers what the driver writes next."""

    def __init__(self) -> None:
        self.at, self.defer = 0.0, 0.0

    def now(self) -> float:
        return self.at

    def wait_until(self, deadline: float, stop: threading.Event) -> bool:
        self.defer = max(0.0, deadline - self.at)
        return stop.is_set()


class Bench:
    """A link straight into a Firmware, 1 ms a read: what the driver writes reaches the
    firmware ``latency()`` s later, what the firmware sends is read at once."""

    def __init__(self, robot: Firmware, latency: float | tuple[float, float] = 0.002,
                 seed: int = 0, **attributes: object) -> None:
        self.robot, self.clock = robot, LinkClock()
        self.reader, self.pending = PacketReader(), b""
        self.queue: list[tuple[float, Packet]] = []
        self.latency, self.random = latency, random.Random(seed)
        self.driver = Pioneer({"sync_timeout": 0.5, **attributes},
                              Context(name="pioneer", clock=self.clock))
        self.driver.configure()
        self.done: list[MotionDone] = []
        self.driver.motion_done.push = self.done.append  # type: ignore[method-assign]
        self.driver._handshake(self)  # type: ignore[arg-type]
        self.driver._linked(self)  # type: ignore[arg-type]

    def write(self, data: bytes) -> None:
        late = (self.latency if isinstance(self.latency, float)
                else self.random.uniform(*self.latency))
        at = max(self.clock.at + self.clock.defer + late,
                 self.queue[-1][0] if self.queue else 0.0)  # in order
        self.queue += [(at, p) for p in self.reader.feed(data)]

    def read(self, timeout: float) -> bytes:
        self.clock.at = round(self.clock.at + 0.001, 9)
        self.clock.defer = 0.0
        now = self.clock.at
        due = [(at, p) for at, p in self.queue if at <= now]
        self.queue = self.queue[len(due):]
        for at, packet in due:
            self.pending += b"".join(self.robot.receive(packet, at))
        sip = self.robot.sip_due(now)
        out = self.pending + b"".join(self.robot.replies()) + (sip or b"")
        self.pending = b""
        return out

    def close(self) -> None:
        pass

    def run(self, seconds: float) -> None:
        """The driver's reading loop, for ``seconds`` of link time."""
        end = self.clock.at + seconds
        while self.clock.at < end:
            for packet in self.driver.reader.feed(self.read(0.0)):
                if packet.number in (SIP_STOPPED, SIP_MOVING):
                    self.driver._on_sip(packet)

    def move(self, u1: float, u2: float, duration: float, seq: int = 1) -> float:
        """A timed move, run until it is reported done; the link time it took."""
        start = self.clock.at
        self.driver.on_command(VelocityCommand(stamp=start, u1=u1, u2=u2, duration=duration,
                                               seq=seq))
        while not any(d.seq == seq for d in self.done):
            assert self.clock.at - start < duration + 10, f"move {seq} never reported done"
            self.run(0.001)
        return self.clock.at - start

    def drive(self, moves: list[tuple[float, float, float]]) -> np.ndarray:
        """Each of ``moves`` in turn; the pose they should take the robot to."""
        pose = np.zeros(3)
        for seq, (u1, u2, duration) in enumerate(moves, 1):
            self.move(u1, u2, duration, seq)
            pose = arc(pose, u1, u2, duration)
        return pose


def firmware(cycle: float, limits: Limits, read_at: float | None = None) -> Firmware:
    robot = Firmware(Robot(), limits=Limits(**vars(limits)), cycle=cycle, watchdog=1e6,
                     read_at=read_at)
    robot.start(0.0)
    return robot


TIMINGS = [  # firmware cycle, its ramps, what the driver raises them to at connect
    pytest.param(0.01, P3DX, {}, id="10ms-p3dx"),
    pytest.param(0.01, P3DX, {"acceleration": 2000, "rotational_acceleration": 500},
                 id="10ms-raised"),
    pytest.param(0.1, UNCAPPED, {"acceleration": 20000, "rotational_acceleration": 20000},
                 id="100ms-amrisim"),
    pytest.param(0.1, P3DX, {}, id="100ms-p3dx"),
]
MOVES = [
    (1.0, 0.0, 0.02),   # a Jacobian excursion of the exploration: 20 mm
    (0.0, 1.0, 0.0192),  # and its turn, scaled to the 0.1 degree steps: 1.1 degrees
    (1.0, 0.0, 0.5),    # a Stage 2 drive
    (0.3, 0.5, 4.0),    # long enough to reach full speed: an arc
    (-0.5, 0.8, 0.3),   # a short arc backwards
]


@pytest.mark.parametrize(("cycle", "limits", "raised"), TIMINGS)
def test_every_move_travels_its_arc_in_whole_cycles(cycle: float, limits: Limits,
                                                    raised: dict[str, int]) -> None:
    bench = Bench(firmware(cycle, limits), **raised)
    pose, path = np.zeros(3), 0.0
    for seq, (u1, u2, duration) in enumerate(MOVES, 1):
        bench.move(u1, u2, duration, seq)
        pose = arc(pose, u1, u2, duration)
        path += abs(u1) * duration
        # a unit-cycle (0.1 mm, 0.1 degree) on each axis; along an arc, ramps in whole
        # mm/s^2 and deg/s^2 that follow one profile to 1 %: 0.3 % of the path
        assert bench.robot.robot.pose[:2] == pytest.approx(pose[:2], abs=1e-3 + 3e-3 * path)
        assert bench.robot.robot.pose[2] == pytest.approx(pose[2], abs=2e-3)
        assert bench.robot.velocity == pytest.approx((0.0, 0.0), abs=1e-9)  # done: at rest
    schedule = bench.driver.schedule
    assert (schedule.unsettled, schedule.short) == (0, 0)


@pytest.mark.parametrize("cycle", [0.01, 0.1])
def test_no_hold_is_shorter_than_a_cycle_and_speeds_change_just_after_sips(
        cycle: float) -> None:
    bench = Bench(firmware(cycle, UNCAPPED), acceleration=20000,
                  rotational_acceleration=20000)
    sent: list[float] = []
    write = bench.write

    def timed(data: bytes) -> None:
        if any(p.number in (Command.VEL, Command.RVEL) for p in PacketReader().feed(data)):
            sent.append(bench.clock.at)
        write(data)

    bench.write = timed  # type: ignore[method-assign]
    bench.move(0.632, 0.0, 0.0316)  # the probe AMRISim lost: VEL 632 for 31.6 ms
    gaps = np.diff(sent)
    assert len(sent) >= 2 and all(gap >= 0.1 - 1e-9 for gap in gaps)
    assert all(abs(g / 0.1 - round(g / 0.1)) < 0.02 for g in gaps)  # on SIPs, 0.1 s apart
    assert bench.robot.robot.pose[0] == pytest.approx(0.0200, abs=1e-4)


def test_a_command_before_the_link_is_ready_waits_and_goes_out() -> None:
    """AMRISim answers CONFIG at its next input slot: the explorer's first command comes
    before; it is sent once the link is ready, and reported only once made."""
    driver = Pioneer({"sync_timeout": 0.5})
    driver.configure()
    driver.on_command(VelocityCommand(stamp=0, u1=0.2, u2=0.0, duration=0.5, seq=7))
    assert [m.seq for _, m in driver.held] == [7] and not driver.schedule.moves
    bench = Bench(firmware(0.1, UNCAPPED))
    bench.driver.held = driver.held
    bench.driver._linked(bench)  # type: ignore[arg-type]
    assert [m.seq for m in bench.driver.schedule.moves] == [7]
    bench.run(1.5)
    assert [d.seq for d in bench.done] == [7]
    assert bench.robot.robot.pose[0] == pytest.approx(0.1, abs=2e-4)


def test_a_stale_sip_does_not_end_a_move() -> None:
    """A simulator whose SIPs show motion two cycles late (AMRISim: 200-270 ms after VEL):
    "done" waits for a SIP that shows the move happened and then stopped."""
    robot = firmware(0.1, UNCAPPED)
    sip_due = robot.sip_due
    late: list[bytes] = []

    def delayed(now: float) -> bytes | None:  # every SIP goes out a cycle after it is made
        sip = sip_due(now)
        if sip is None:
            return None
        late.append(sip)
        return late.pop(0) if len(late) > 1 else None

    robot.sip_due = delayed  # type: ignore[method-assign]
    bench = Bench(robot, acceleration=20000, rotational_acceleration=20000)
    bench.move(0.2, 0.0, 0.1)
    assert bench.robot.robot.pose[0] == pytest.approx(0.02, abs=2e-4)
    assert bench.robot.velocity == (0.0, 0.0)
    assert bench.driver.schedule.unsettled == 0


def test_a_move_the_firmware_never_took_is_made_again() -> None:
    """Its speeds, sent late, reach a 100 ms firmware in the same input slot as the stop
    after them: no SIP shows it move; it is driven again, not reported done unmade."""
    bench = Bench(firmware(0.1, UNCAPPED), acceleration=20000, rotational_acceleration=20000)
    write, delayed = bench.write, []

    def late_once(data: bytes) -> None:
        if not delayed and any(p.number == Command.RVEL and p.integer()
                               for p in PacketReader().feed(data)):
            delayed.append(data)
            bench.clock.at += 0.099  # the first pulse goes out a cycle late
            write(data)
            bench.clock.at -= 0.099
            return
        write(data)

    bench.write = late_once  # type: ignore[method-assign]
    bench.move(0.0, 1.0, 0.0192)
    assert bench.driver.schedule.lost == 1 and bench.driver.schedule.unsettled == 0
    assert bench.robot.robot.pose[2] == pytest.approx(math.radians(1.1), abs=1e-4)


@pytest.mark.parametrize(("phase", "clean"), [(0.0, False), (0.2, True)])
def test_speeds_sent_away_from_where_the_simulator_reads_hold_whole_cycles(
        phase: float, clean: bool) -> None:
    """AMRISim reads its client's packets just after it sends a SIP (here 1 ms after): an
    answer at once, 0.5 to 1.5 ms later, is read in that cycle or the next by chance, and a
    pulse is taken in none or in two; sent a fifth of a cycle after the SIP, every pulse
    holds one cycle."""
    bench = Bench(firmware(0.1, UNCAPPED, read_at=0.001), latency=(0.0005, 0.0015), seed=1,
                  acceleration=20000, rotational_acceleration=20000, send_phase=phase)
    for seq in range(1, 41):
        bench.move(1.0 if seq % 2 else -1.0, 0.0, 0.02, seq)
    schedule = bench.driver.schedule
    # each made, at last: exact where nothing was corrected, else to the tolerance (2 mm)
    assert bench.robot.robot.pose[0] == pytest.approx(0.0, abs=2e-4 if clean else 2.1e-3)
    if clean:
        assert (schedule.lost, schedule.corrected) == (0, 0)
    else:
        assert schedule.lost + schedule.corrected > 0


def test_packets_that_come_up_to_a_cycle_late_are_corrected_on_odometry() -> None:
    """A 10 ms firmware behind a link whose latency wanders over 0-15 ms: holds come out a
    cycle long or short; the odometry shows it and the driver drives what is left."""
    bench = Bench(firmware(0.01, P3DX), latency=(0.0, 0.015), seed=3, acceleration=2000,
                  rotational_acceleration=500)
    pose = bench.drive(MOVES * 2)
    # each move within the odometry's tolerance (2 mm, 0.176 degree = 3 mrad) of its own,
    # ten of them adding up as a random walk
    assert bench.robot.robot.pose[:2] == pytest.approx(pose[:2], abs=6e-3)
    assert bench.robot.robot.pose[2] == pytest.approx(pose[2], abs=1e-2)
    assert bench.driver.schedule.corrected > 0 and bench.driver.schedule.short == 0


@pytest.mark.parametrize("seed", range(4))
def test_a_correction_is_driven_slowly_enough_that_a_late_packet_costs_little(
        seed: int) -> None:
    """A 100 ms simulator behind a link (or a loaded machine) whose latency wanders over
    0-150 ms: the stop after a one-cycle correction pulse, a cycle late, would double the
    pulse and miss the other way each time. Corrections go at most the tolerance a cycle."""
    bench = Bench(firmware(0.1, UNCAPPED), latency=(0.0, 0.15), seed=seed,
                  acceleration=20000, rotational_acceleration=20000)
    pose = bench.drive(MOVES * 2)
    # ten moves, each within a few tolerances of its own (2 mm, 0.176 degree)
    assert bench.robot.robot.pose[:2] == pytest.approx(pose[:2], abs=1.5e-2)
    assert bench.robot.robot.pose[2] == pytest.approx(pose[2], abs=1e-2)
    assert bench.driver.schedule.corrected > 0


def test_sent_as_they_are_the_speeds_of_a_short_move_fall_short() -> None:
    bench = Bench(firmware(0.01, P3DX), motion="direct")
    bench.move(1.0, 0.0, 0.02)
    assert bench.robot.robot.pose[0] < 0.0035  # a cycle at 1 m/s through 300 mm/s^2: 3 mm


def test_cycles_keep_the_arc_and_travel_within_the_tops_and_ramps() -> None:
    ramps = Ramps(300, 100)
    # 20 mm in one 100 ms cycle needs 200 mm/s, reached in 0.67 s at 300 mm/s^2: longer,
    # and one speed all along (the ramp would leave a step up or down short)
    speeds = cycles_for((20.0, 0.0), 0.02, 0.1, (1500, 300), ramps)
    assert speeds == [(50, 0)] * 4
    assert max(s for s, _ in speeds) / 300 <= len(speeds) * 0.1
    # an arc: each cycle's speeds in the arc's ratio, the sums exact to a unit-cycle
    speeds = cycles_for((150.0, 85.94), 0.3, 0.1, (1500, 300), Ramps(20000, 20000))
    assert [s for s, _ in speeds] == [500, 500, 500]
    assert sum(t for _, t in speeds) * 0.1 == pytest.approx(85.9, abs=0.05)
    assert cycles_for((0.04, 0.0), 0.1, 0.1, (1500, 300), ramps) == []  # less than a step
    assert len(cycles_for((3000.0, 0.0), 1.0, 0.1, (1500, 300), None)) == 20  # the top


def test_timed_moves_chain_until_holds_to_its_instant_and_holds_time_out() -> None:
    schedule = MoveSchedule(cycle=0.1, watchdog=1.0, ramps=Ramps(1e5, 1e5))
    odometry = (0.0, 0.0)
    schedule.command(VelocityCommand(stamp=0, u1=1.0, u2=0.0, duration=0.2, seq=1), 0.0)
    schedule.command(VelocityCommand(stamp=0, u1=0.0, u2=1.0, duration=0.1, seq=2), 0.0)
    assert schedule.cycle_at(0.0, odometry, True).speeds == (1000, 0)
    assert schedule.cycle_at(0.1, (100, 0), False).speeds == (1000, 0)
    chained = schedule.cycle_at(0.2, (200, 0), False)  # the next begins: the first is done
    assert chained.speeds == (0, 57) and [d.seq for d in chained.done] == [1]
    assert schedule.cycle_at(0.3, (200, 0), True).speeds == (0, 0)  # the SIP lags
    assert schedule.cycle_at(0.4, (200, 5.7), False).done == []  # moved, not yet still
    assert [d.seq for d in schedule.cycle_at(0.5, (200, 5.7), True).done] == [2]
    schedule.command(VelocityCommand(stamp=0, u1=0.5, u2=0.0, until=2.0, seq=9), 1.0)
    schedule.command(VelocityCommand(stamp=0, u1=0.4, u2=0.0, until=1.25, seq=9), 1.0)
    assert schedule.cycle_at(1.1, odometry, True).speeds == (400, 0)
    assert schedule.cycle_at(1.2, odometry, False).speeds == (0, 0)  # the cycle nearest 1.25
    schedule.command(VelocityCommand(stamp=0, u1=0.4, u2=0.0, until=1.3, seq=9), 1.25)
    assert [d.seq for d in schedule.cycle_at(1.3, odometry, True).done] == [9]  # settled
    schedule.command(VelocityCommand(stamp=0, u1=0.3, u2=0.0, until=3.0, seq=9), 1.4)
    assert schedule.cycle_at(1.4, odometry, True).speeds == (0, 0)  # ended: not again
    schedule.command(VelocityCommand(stamp=0, u1=0.2, u2=0.1), 2.0)
    assert schedule.cycle_at(2.9, odometry, True).speeds == (200, 6)
    assert schedule.cycle_at(3.1, odometry, True).speeds == (0, 0)
    assert schedule.watchdog_stops == 1


def test_config_carries_the_ramps_that_seta_and_setra_set() -> None:
    robot = firmware(0.01, P3DX)
    for number in (0, 1, 2, Command.OPEN):
        robot.receive(Packet(number, b""), 0.0)
    for number, value in ((Command.SETA, 20000), (Command.SETA, -800), (Command.SETRA, 50),
                          (Command.SETRA, -900)):
        robot.receive(PacketReader().feed(command(number, value))[0], 0.1)
    robot.receive(Packet(Command.CONFIG, b""), 0.2)
    robot.advance(0.21)
    [reply] = robot.replies()
    config = RobotConfig.decode(PacketReader().feed(reply)[0])
    # up to the tops (2000 mm/s^2, 500 deg/s^2), each sign its own
    assert (config.acceleration, config.deceleration) == (2000, 800)
    assert (config.rotational_acceleration, config.rotational_deceleration) == (50, 500)
    assert (config.robot_class, config.subclass, config.sip_cycle_ms) == ("Pioneer", "p3dx-sh",
                                                                         100)
    assert RobotConfig.decode(PacketReader().feed(config.encode())[0]) == config


def test_the_driver_says_the_smallest_move_it_makes_exactly() -> None:
    steps = Bench(firmware(0.1, UNCAPPED)).driver.resolution()  # a unit for a cycle
    assert (steps.drive, steps.turn, steps.cycle) == pytest.approx((1e-4, math.radians(0.1),
                                                                    0.1))
    wheels = Bench(firmware(0.01, P3DX), per_wheel=True).driver.resolution()  # VEL2: 20 mm/s
    assert (wheels.drive, wheels.turn) == pytest.approx((0.002, 2 * 0.002 / PIONEER_AXLE))
