"""ARCOS without sockets: the codec against the protocol's golden vectors, the stream reader on
a noisy line, the simulated firmware, and the driver's move schedule."""

from __future__ import annotations

import math
import struct

import pytest

from zccm.components.pioneer_driver import OdometryTrack
from zccm.sim.arcos import (
    ANGLE_UNIT,
    UNITS,
    ArcosError,
    Command,
    Packet,
    PacketReader,
    Sip,
    Units,
    checksum,
    command,
    frame,
    position_change,
    sim_set_pose,
    vel2,
)
from zccm.sim.arcos_robot import Firmware, Limits
from zccm.sim.kinematics import Robot

GOLDEN = {
    "SYNC0/PULSE": (command(0), "FA FB 03 00 00 00"),
    "SYNC1/OPEN": (command(1), "FA FB 03 01 00 01"),
    "SYNC2/CLOSE": (command(2), "FA FB 03 02 00 02"),
    "ENABLE 1": (command(Command.ENABLE, 1), "FA FB 06 04 3B 01 00 05 3B"),
    "VEL +200": (command(Command.VEL, 200), "FA FB 06 0B 3B C8 00 D3 3B"),
    "VEL -200": (command(Command.VEL, -200), "FA FB 06 0B 1B C8 00 D3 1B"),
    "RVEL +30": (command(Command.RVEL, 30), "FA FB 06 15 3B 1E 00 33 3B"),
    "VEL2 5 5": (vel2(5, 5), "FA FB 06 20 3B 05 05 25 40"),
}


@pytest.mark.parametrize("name", GOLDEN)
def test_commands_match_the_protocols_golden_vectors(name: str) -> None:
    built, expected = GOLDEN[name]
    assert built == bytes.fromhex(expected), name
    packets = PacketReader().feed(built)
    assert len(packets) == 1 and frame(bytes([packets[0].number]) + packets[0].data) == built


def test_checksum_adds_big_endian_words_and_xors_an_odd_byte() -> None:
    assert checksum(bytes([0x0B, 0x3B, 0xC8, 0x00])) == 0xD33B
    assert checksum(bytes([0x01, 0x02, 0x03])) == (0x0102 ^ 0x03)
    assert checksum(bytes([0xFF, 0xFF, 0x00, 0x02])) == 0x0001  # masked to 16 bits


def test_arguments_are_checked() -> None:
    assert Packet(Command.VEL, command(Command.VEL, -200)[4:-2]).integer() == -200
    assert Packet(Command.VEL2, vel2(-3, 7)[4:-2]).raw_integer() == (0xFD << 8 | 7)
    with pytest.raises(ArcosError, match="65535"):
        command(Command.VEL, 70000)
    with pytest.raises(ArcosError, match="VEL2"):
        vel2(200, 0)
    with pytest.raises(ArcosError, match="1 to"):
        frame(b"")


def test_a_sip_round_trips_and_longer_firmware_sips_are_read() -> None:
    sip = Sip(x=0x7FFF + 6, y=1234, heading=-2000, left_velocity=-150, right_velocity=300,
              battery=125, stall=0x0101, control=17, flags=1, compass=90,
              sonars=[(0, 500), (7, 4000)], rotational_velocity=-455, moving=True)
    packet = PacketReader().feed(sip.encode())[0]
    back = Sip.decode(packet)
    assert (back.x, back.y, back.heading) == (5, 1234, -2000)
    assert back.left_stalled and back.right_stalled and back.motors_enabled and back.moving
    assert back.sonars == [(0, 500), (7, 4000)] and back.rotational_velocity == -455
    longer = Packet(packet.number, packet.data + bytes(20))  # fields of a newer firmware
    assert Sip.decode(longer).x == 5
    with pytest.raises(ArcosError, match="at least"):
        Sip.decode(Packet(0x32, packet.data[:10]))


def test_positions_wrap_at_15_bits() -> None:
    assert position_change(0x7FF0, 0x0010) == 0x20
    assert position_change(0x0010, 0x7FF0) == -0x20
    assert position_change(100, 160) == 60


def test_the_reader_skips_garbage_bad_checksums_and_cut_packets_and_counts_them() -> None:
    good = [command(Command.VEL, 200), command(Command.RVEL, -30), command(0)]
    bad_checksum = bytearray(command(Command.ENABLE, 1))
    bad_checksum[-1] ^= 0xFF
    stream = (b"\x00\x13garbage\xfa" + good[0] + bytes(bad_checksum) + good[1]
              + command(Command.VEL, 100)[:5] + good[2])
    reader = PacketReader()
    packets = []
    for i in range(0, len(stream), 3):  # as a slow line delivers it
        packets += reader.feed(stream[i:i + 3])
    assert [(p.number, p.integer()) for p in packets] == [(11, 200), (21, -30), (0, None)]
    assert reader.bad == 2 and reader.garbage > 0


def test_sim_set_pose_has_four_byte_arguments() -> None:
    packet = PacketReader().feed(sim_set_pose(-1500, 250, 90))[0]
    assert packet.number == Command.SIM_SET_POSE and packet.pose() == (-1500, 250, 90)
    assert packet.data[0] == 0 and struct.unpack("<i", packet.data[1:5])[0] == -1500


def firmware(**settings: object) -> Firmware:
    robot = Firmware(Robot(), **settings)  # type: ignore[arg-type]
    robot.start(0.0)
    return robot


def connect(robot: Firmware, at: float = 0.0) -> list[Packet]:
    answers: list[Packet] = []
    for number in (0, 1, 2):
        for reply in robot.receive(Packet(number, b""), at):
            answers += PacketReader().feed(reply)
    robot.receive(Packet(Command.OPEN, b""), at)
    return answers


def test_the_firmware_answers_the_handshake_as_a_p3dx() -> None:
    robot = firmware(name="lab-robot")
    assert robot.receive(Packet(1, b""), 0.0) == [] and robot.state == "sync0"  # out of order
    answers = connect(robot)
    assert [a.number for a in answers] == [0, 1, 2]
    assert answers[2].strings() == ["lab-robot", "Pioneer", "p3dx-sh"]
    assert robot.is_open and robot.sip_due(0.0) is not None and robot.sip_due(0.05) is None
    assert robot.sip_due(0.1) is not None
    assert robot.receive(Packet(Command.CONFIG, b""), 0.1) == []  # read at the next cycle
    robot.advance(0.11)
    config = PacketReader().feed(robot.replies()[0])[0]
    assert config.number == 0x20 and config.strings()[:2] == ["Pioneer", "p3dx-sh"]


def test_the_motors_move_only_once_enabled_and_reach_their_speeds_at_the_limits() -> None:
    robot = firmware()
    connect(robot)
    robot.receive(Packet(Command.VEL, command(Command.VEL, 300)[4:-2]), 0.0)
    robot.advance(1.0)
    assert robot.robot.pose[0] == 0.0  # not enabled
    robot.receive(Packet(Command.ENABLE, command(Command.ENABLE, 1)[4:-2]), 1.0)
    robot.receive(Packet(Command.VEL, command(Command.VEL, 300)[4:-2]), 1.0)
    robot.receive(Packet(Command.PULSE, b""), 1.9)
    robot.advance(2.01)  # read at 1.01; 300 mm/s^2: up to speed in 1 s, 150 mm on the way
    assert robot.velocity[0] == pytest.approx(300.0)
    assert robot.robot.pose[0] == pytest.approx(0.150, abs=0.002)
    sip = robot.sip()
    assert sip.x == pytest.approx(150, abs=2) and sip.motors_enabled and sip.moving


@pytest.mark.parametrize(("subclass", "mm_per_unit"), [("p3dx-sh", 1.0), ("p3dx", 0.485),
                                                       ("p3at", 0.465), ("peoplebot-sh", 1.0)])
def test_sips_count_in_the_subclass_units_and_the_track_reads_them_back(
        subclass: str, mm_per_unit: float) -> None:
    robot = firmware(subclass=subclass, limits=instant_limits())
    connect(robot)
    robot.receive(Packet(Command.ENABLE, command(Command.ENABLE, 1)[4:-2]), 0.0)
    robot.receive(Packet(Command.VEL, command(Command.VEL, 200)[4:-2]), 0.0)
    robot.advance(0.51)  # read at 0.01: 100 mm
    sip = robot.sip()
    assert sip.x == pytest.approx(100 / mm_per_unit, abs=1)
    assert sip.left_velocity == pytest.approx(200, abs=1)  # mm/s on all of them
    track = OdometryTrack(axle_mm=330.0, units=UNITS[subclass])
    track.update(Sip())
    track.update(sip)
    assert track.x == pytest.approx(100.0, abs=1.0)


def test_a_subclass_without_known_units_is_refused() -> None:
    with pytest.raises(ValueError, match="subclass 'p9xx': no known units"):
        firmware(subclass="p9xx")


def instant_limits() -> Limits:
    """A robot that reaches any speed at once (tops raised with the accelerations)."""
    return Limits(acceleration=1e6, deceleration=1e6, rotational_acceleration=1e6,
                  rotational_deceleration=1e6, acceleration_top=1e6,
                  rotational_acceleration_top=1e6)


def test_the_firmware_watchdog_stops_a_robot_that_hears_nothing() -> None:
    robot = firmware(limits=instant_limits())
    connect(robot)
    robot.receive(Packet(Command.ENABLE, command(Command.ENABLE, 1)[4:-2]), 0.0)
    robot.receive(Packet(Command.RVEL, command(Command.RVEL, 30)[4:-2]), 0.0)
    robot.advance(1.9)
    assert robot.velocity[1] == pytest.approx(30.0)
    robot.advance(2.5)
    assert robot.velocity == (0.0, 0.0) and robot.watchdog_stops == 1
    assert robot.robot.pose[2] == pytest.approx(math.radians(30 * 2.0), abs=0.01)


def test_vel2_seto_sim_set_pose_and_close() -> None:
    robot = firmware(limits=instant_limits())
    connect(robot)
    robot.receive(Packet(Command.ENABLE, command(Command.ENABLE, 1)[4:-2]), 0.0)
    robot.receive(Packet(Command.VEL2, vel2(5, 5)[4:-2]), 0.0)  # 100 mm/s each wheel
    robot.advance(1.0)
    assert robot.odometry[0] == pytest.approx(100.0, abs=1.0) and robot.velocity[1] == 0
    robot.receive(Packet(Command.VEL2, vel2(0, 0)[4:-2]), 1.0)
    robot.receive(Packet(Command.SETO, b""), 1.0)
    robot.advance(1.02)  # both read at 1.01
    assert robot.sip().x == 0
    robot.receive(PacketReader().feed(sim_set_pose(2000, -1000, 90))[0], 1.02)
    robot.advance(1.03)
    assert robot.robot.pose == pytest.approx([2.0, -1.0, math.pi / 2])
    assert robot.sip().x == 0  # SIM_SET_POSE does not change the odometry
    robot.receive(Packet(Command.CLOSE, b""), 1.03)
    robot.advance(1.04)
    assert robot.state == "sync0" and not robot.motors and robot.sip_due(2.0) is None


def test_the_odometry_track_integrates_wrapping_sips_and_rebases() -> None:
    track = OdometryTrack(axle_mm=330.0)
    track.update(Sip(x=0x7F00, y=0, heading=0))
    track.rebase(-2000.0, 500.0, math.pi / 4)
    track.update(Sip(x=(0x7F00 + 256) % 0x8000, y=0, heading=0))  # +256 mm, wrapped
    assert (track.x, track.y) == pytest.approx((-2000 + 256 / math.sqrt(2),
                                                500 + 256 / math.sqrt(2)))
    assert track.left == pytest.approx(256.0) and track.right == pytest.approx(256.0)
    track.update(Sip(x=0x0100, y=0, heading=round(0.5 / ANGLE_UNIT)))
    assert track.theta == pytest.approx(math.pi / 4 + 0.5, abs=1e-3)
    assert track.right - track.left == pytest.approx(0.5 * 330.0, rel=1e-3)


class FirmwareLink:
    """A link straight into a Firmware: what the driver writes is its packets, what it
    reads their answers and SIPs, on a clock that moves 10 ms per read."""

    def __init__(self, robot: Firmware) -> None:
        self.robot, self.reader, self.pending, self.now = robot, PacketReader(), b"", 0.0

    def write(self, data: bytes) -> None:
        for packet in self.reader.feed(data):
            self.pending += b"".join(self.robot.receive(packet, self.now))

    def read(self, timeout: float) -> bytes:
        self.now += 0.01
        sip = self.robot.sip_due(self.now) or b""
        out, self.pending = self.pending + b"".join(self.robot.replies()) + sip, b""
        return out


def test_the_driver_takes_its_units_from_the_subclass_or_refuses_an_unknown_one() -> None:
    from zccm.components.pioneer_driver import HandshakeError, Pioneer

    driver = Pioneer({"sync_timeout": 0.5})
    driver.configure()
    driver._handshake(FirmwareLink(firmware(subclass="p3dx")))  # type: ignore[arg-type]
    assert driver.track.units == UNITS["p3dx"]
    stranger = firmware(subclass="p9xx", units=Units(distance=0.5))
    with pytest.raises(HandshakeError, match=r"p9xx \('zccm'\), whose units are not known"
                                             r" here .*attribute 'units'"):
        driver._handshake(FirmwareLink(stranger))  # type: ignore[arg-type]
    given = Pioneer({"sync_timeout": 0.5, "units": {"distance": 0.5}})
    given.configure()
    given._handshake(FirmwareLink(stranger))  # type: ignore[arg-type]
    assert given.track.units == Units(distance=0.5)


def vel(speed: int) -> Packet:
    return Packet(Command.VEL, command(Command.VEL, speed)[4:-2])


def cycled(**settings: object) -> Firmware:
    """A firmware stepping every 100 ms, as Stage, MobileSim and AMRISim do, whose ramps
    take whatever SETA asks (AMRISim's)."""
    tops = {"acceleration_top": math.inf, "rotational_acceleration_top": math.inf}
    robot = firmware(cycle=0.1, limits=Limits(acceleration=1e6, deceleration=1e6,
                                              rotational_acceleration=1e6,
                                              rotational_deceleration=1e6, **tops),
                     **settings)
    connect(robot)
    robot.receive(Packet(Command.ENABLE, command(Command.ENABLE, 1)[4:-2]), 0.0)
    return robot


def test_a_pulse_within_one_cycle_is_lost_and_one_across_a_cycle_start_lasts_it() -> None:
    robot = cycled()
    robot.receive(vel(632), 0.02)
    robot.receive(vel(0), 0.0516)  # 31.6 ms later, still before the cycle at 0.1 reads them
    robot.advance(0.5)
    assert robot.odometry[0] == 0.0
    robot.receive(vel(632), 0.58)
    robot.receive(vel(0), 0.6116)  # across the cycle that starts at 0.6: it holds a cycle
    robot.advance(1.0)
    assert robot.odometry[0] == pytest.approx(63.2)
    robot.receive(vel(200), 1.05)
    robot.advance(1.35)  # read at 1.1; two cycles ended since, the last at 1.3
    assert robot.sip().x == round(63.2 + 40)  # what the last cycle's end shows


def test_a_cycled_firmware_answers_config_at_its_next_cycle_and_takes_any_ramp() -> None:
    robot = cycled(whole_degrees=True)
    robot.receive(Packet(Command.SETA, command(Command.SETA, 20000)[4:-2]), 0.01)
    assert robot.receive(Packet(Command.CONFIG, b""), 0.03) == []
    robot.advance(0.09)
    assert robot.replies() == []
    robot.advance(0.1)
    [config] = PacketReader().feed(robot.replies()[0])
    assert config.number == 0x20 and robot.limits.acceleration == 20000.0
    robot.receive(Packet(Command.RVEL, command(Command.RVEL, 17)[4:-2]), 0.1)
    robot.advance(0.45)  # read at 0.2: 3.4 degrees turned by 0.4, the SIP says 3
    assert robot.sip().heading == round(math.radians(3) / ANGLE_UNIT)
