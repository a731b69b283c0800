"""ARCOS, the protocol of Pioneer robots (and of MobileSim and AMRISim): packets, arguments,
the standard information packet (SIP), and a stream reader that survives a noisy line.

A packet is ``FA FB N BODY CHECKSUM``: N counts the body and the two checksum bytes, the body
starts with the command number (client to robot) or the packet type (robot to client), and
the checksum is sent high byte first. Integers in a SIP are little-endian. The field order of
a SIP is the one ARIA's ``ArRobot::processMotorPacket`` and p2os's ``SIP::ParseStandard`` read;
a reader takes what it knows and ignores what a newer firmware adds after it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from enum import IntEnum

HEADER = b"\xfa\xfb"
MAX_PACKET = 200  # bytes in all, header and checksum included
MAX_BODY = MAX_PACKET - 5

ARG_POSITIVE, ARG_NEGATIVE, ARG_STRING = 0x3B, 0x1B, 0x2B

ANGLE_UNIT = 0.001534  # rad per heading unit (2 pi / 4096)
VEL2_DIVISOR = 20  # mm/s per unit of a VEL2 wheel byte
POSITION_WRAP = 0x8000  # x and y are 15 bits


@dataclass(frozen=True)
class Units:
    """What a robot's numbers are in: the factors of ARIA's params file for its subclass,
    which the robot names in its SYNC2 answer."""

    distance: float  # mm per unit of a SIP's x and y (DistConvFactor)
    angle: float = ANGLE_UNIT  # rad per heading unit (AngleConvFactor)
    velocity: float = 1.0  # mm/s per unit of a SIP's wheel velocity (VelConvFactor)
    vel2_divisor: float = VEL2_DIVISOR  # mm/s per unit of a VEL2 wheel byte (Vel2Divisor)


UNITS = {  # ARIA's params/<subclass>.p: the older boards count in 0.485 mm (P3-DX) and
    # 0.465 mm (P3-AT) units, the -sh ("SH" microcontroller) ones in mm
    "p3dx": Units(distance=0.485),
    "p3dx-sh": Units(distance=1.0),
    "p3at": Units(distance=0.465),
    "p3at-sh": Units(distance=1.0),
    "peoplebot-sh": Units(distance=1.0),
}


class Command(IntEnum):
    PULSE = 0  # also SYNC0
    OPEN = 1  # also SYNC1
    CLOSE = 2  # also SYNC2
    POLLING = 3
    ENABLE = 4
    SETA = 5
    SETV = 6
    SETO = 7
    MOVE = 8
    ROTATE = 9
    SETRV = 10
    VEL = 11
    HEAD = 12
    DHEAD = 13
    CONFIG = 18
    ENCODER = 19
    RVEL = 21
    SETRA = 23
    SONAR = 28
    STOP = 29
    VEL2 = 32
    BUMPSTALL = 44
    HOSTBAUD = 50
    ESTOP = 55
    SIM_SET_POSE = 224
    SIM_RESET = 225


SYNC0, SYNC1, SYNC2 = 0, 1, 2
SIP_STOPPED, SIP_MOVING = 0x32, 0x33
CONFIG_PACKET = 0x20


class ArcosError(ValueError):
    """A packet or argument that cannot be built or read."""


def checksum(body: bytes) -> int:
    """Big-endian 16-bit words added modulo 2^16; an odd last byte is XORed in."""
    total = 0
    for i in range(0, len(body) - 1, 2):
        total = (total + (body[i] << 8 | body[i + 1])) & 0xFFFF
    if len(body) % 2:
        total ^= body[-1]
    return total


def frame(body: bytes) -> bytes:
    """``body`` (command or type first) as a packet on the wire."""
    if not 1 <= len(body) <= MAX_BODY:
        raise ArcosError(f"a packet body has 1 to {MAX_BODY} bytes, not {len(body)}")
    return HEADER + bytes([len(body) + 2]) + body + checksum(body).to_bytes(2, "big")


def argument(value: int | str | bytes | None) -> bytes:
    """A command's argument: a signed integer (magnitude, low byte first) or a string."""
    if value is None:
        return b""
    if isinstance(value, str | bytes):
        data = value.encode() if isinstance(value, str) else value
        if len(data) > MAX_BODY - 3:
            raise ArcosError(f"a string argument has at most {MAX_BODY - 3} bytes")
        return bytes([ARG_STRING, len(data)]) + data
    magnitude = abs(int(value))
    if magnitude > 0xFFFF:
        raise ArcosError(f"an integer argument is at most 65535 in magnitude, not {value}")
    return bytes([ARG_NEGATIVE if value < 0 else ARG_POSITIVE]) + magnitude.to_bytes(2, "little")


def command(number: int, value: int | str | bytes | None = None) -> bytes:
    """A client command as a packet: ``command(Command.VEL, -200)``."""
    return frame(bytes([number]) + argument(value))


def vel2(left: int, right: int) -> bytes:
    """VEL2: the two wheel speeds in units of VEL2_DIVISOR mm/s, signed bytes, left high."""
    for wheel in (left, right):
        if not -128 <= wheel <= 127:
            raise ArcosError(f"a VEL2 wheel speed is -128 to 127 units, not {wheel}")
    return command(Command.VEL2, (left & 0xFF) << 8 | (right & 0xFF))


def sim_set_pose(x_mm: int, y_mm: int, heading_deg: int) -> bytes:
    """MobileSim's SIM_SET_POSE: a zero byte, then x, y and heading as 4-byte integers,
    low byte first (not the typed argument of other commands)."""
    return frame(bytes([Command.SIM_SET_POSE, 0]) + struct.pack("<iii", x_mm, y_mm,
                                                                 heading_deg))


@dataclass(frozen=True)
class Packet:
    number: int  # command number or packet type
    data: bytes  # what follows it, checksum excluded

    def integer(self) -> int | None:
        """The integer argument of a command; None if it has none."""
        if len(self.data) < 3 or self.data[0] not in (ARG_POSITIVE, ARG_NEGATIVE):
            return None
        magnitude = int.from_bytes(self.data[1:3], "little")
        return -magnitude if self.data[0] == ARG_NEGATIVE else magnitude

    def raw_integer(self) -> int | None:
        """The two argument bytes as sent, unsigned (VEL2 packs two bytes in them)."""
        if len(self.data) < 3 or self.data[0] not in (ARG_POSITIVE, ARG_NEGATIVE):
            return None
        return int.from_bytes(self.data[1:3], "little")

    def string(self) -> bytes | None:
        if len(self.data) < 2 or self.data[0] != ARG_STRING:
            return None
        return self.data[2:2 + self.data[1]]

    def pose(self) -> tuple[int, int, int] | None:
        """The (x mm, y mm, heading degrees) of a SIM_SET_POSE."""
        if len(self.data) < 13:
            return None
        return struct.unpack_from("<iii", self.data, 1)

    def strings(self) -> list[str]:
        """The NUL-terminated strings of a SYNC2 answer."""
        return [part.decode(errors="replace") for part in self.data.split(b"\0")[:-1]]


def wheel_bytes(raw: int) -> tuple[int, int]:
    """The signed (left, right) of a VEL2 argument."""
    left, right = raw >> 8 & 0xFF, raw & 0xFF
    return left - 256 if left > 127 else left, right - 256 if right > 127 else right


@dataclass
class Sip:
    """A standard information packet, in robot units."""

    x: int = 0  # mm, 15 bits, wrapping
    y: int = 0
    heading: int = 0  # ANGLE_UNIT
    left_velocity: int = 0  # mm/s
    right_velocity: int = 0
    battery: int = 130  # 0.1 V
    stall: int = 0  # bit 0 left wheel stalled, bit 8 right; bumpers in the bits above each
    control: int = 0  # heading setpoint, ANGLE_UNIT
    flags: int = 0  # bit 0: motors enabled
    compass: int = 0  # 2 degree units
    sonars: list[tuple[int, int]] = field(default_factory=list)  # (number, range mm)
    rotational_velocity: int | None = None  # 0.1 deg/s; newer firmware only
    moving: bool = False

    @property
    def motors_enabled(self) -> bool:
        return bool(self.flags & 1)

    @property
    def left_stalled(self) -> bool:
        return bool(self.stall & 0x0001)

    @property
    def right_stalled(self) -> bool:
        return bool(self.stall & 0x0100)

    def encode(self) -> bytes:
        body = bytes([SIP_MOVING if self.moving else SIP_STOPPED])
        body += struct.pack("<HHhhhBHhHB", self.x % POSITION_WRAP, self.y % POSITION_WRAP,
                            _int16(self.heading), _int16(self.left_velocity),
                            _int16(self.right_velocity), self.battery & 0xFF,
                            self.stall & 0xFFFF, _int16(self.control), self.flags & 0xFFFF,
                            self.compass & 0xFF)
        body += bytes([len(self.sonars)])
        for number, distance in self.sonars:
            body += struct.pack("<BH", number, min(distance, 0xFFFF))
        # analog port, analog, digital in and out; battery x10; charge state; rotational
        # velocity; fault flags: what ARIA reads on when the packet goes on
        body += struct.pack("<HBBBHBhH", 0, 0, 0, 0, self.battery & 0xFFFF, 0,
                            _int16(self.rotational_velocity or 0), 0)
        return frame(body)

    @classmethod
    def decode(cls, packet: Packet) -> Sip:
        if packet.number not in (SIP_STOPPED, SIP_MOVING):
            raise ArcosError(f"packet type 0x{packet.number:02x} is not a SIP")
        data = packet.data
        head = struct.calcsize("<HHhhhBHhHB")
        if len(data) < head + 1:
            raise ArcosError(f"a SIP has at least {head + 1} bytes after its type, "
                             f"this one {len(data)}")
        (x, y, heading, left, right, battery, stall, control, flags,
         compass) = struct.unpack_from("<HHhhhBHhHB", data)
        count = data[head]
        sonars_end = head + 1 + 3 * count
        if len(data) < sonars_end:
            raise ArcosError(f"a SIP announces {count} sonar readings and ends before them")
        sonars = [struct.unpack_from("<BH", data, head + 1 + 3 * i) for i in range(count)]
        rotational = None
        extras = sonars_end + 5 + 2 + 1  # I/O, battery x10, charge state
        if len(data) >= extras + 2:
            rotational = struct.unpack_from("<h", data, extras)[0]
        return cls(x=x & 0x7FFF, y=y & 0x7FFF, heading=heading, left_velocity=left,
                   right_velocity=right, battery=battery, stall=stall, control=control,
                   flags=flags, compass=compass, sonars=[(n, r) for n, r in sonars],
                   rotational_velocity=rotational, moving=packet.number == SIP_MOVING)


@dataclass
class RobotConfig:
    """The CONFIG packet (type 0x20), in the order ARIA's ArRobotConfigPacketReader reads
    it: what the robot is, its tops, and the velocities and accelerations now in force.
    Fields beyond the translational deceleration are written with neutral values and not
    read back."""

    robot_class: str = "Pioneer"
    subclass: str = "p3dx-sh"
    serial: str = "SIM"
    name: str = "zccm"
    rotational_velocity_top: int = 300  # deg/s
    velocity_top: int = 2200  # mm/s
    rotational_acceleration_top: int = 500  # deg/s^2
    acceleration_top: int = 2000  # mm/s^2
    sip_cycle_ms: int = 100
    watchdog_ms: int = 2000
    rotational_velocity_max: int = 300  # deg/s, in force
    velocity_max: int = 1500  # mm/s
    rotational_acceleration: int = 100  # deg/s^2
    rotational_deceleration: int = 100
    acceleration: int = 300  # mm/s^2
    deceleration: int = 300
    ticks_per_mm: int = 128

    _HEAD = "<B5H"  # four motors, tops (rot vel, vel, rot acc, acc), pwm max
    _MIDDLE = "<3B2HB3HB"  # sip cycle .. p2mpacs
    _MOTION = "<16H"  # stall value .. translational ki

    def encode(self) -> bytes:
        """Values beyond a field's 16 bits are sent as its largest (a simulator may be set
        to accelerate without bound)."""
        def text(value: str) -> bytes:
            return value.encode() + b"\0"

        def pack(layout: str, *values: int) -> bytes:
            return struct.pack(layout, *(max(0, min(v, 0xFFFF)) for v in values))

        body = bytes([CONFIG_PACKET]) + text(self.robot_class) + text(self.subclass)
        body += text(self.serial) + pack(
            self._HEAD, 4, self.rotational_velocity_top, self.velocity_top,
            self.rotational_acceleration_top, self.acceleration_top, 1000)
        body += text(self.name) + pack(
            self._MIDDLE, min(self.sip_cycle_ms, 255), 0, 0, 0, 1, 0, 0, 16384,
            min(self.watchdog_ms, 0xFFFF), 0)
        body += pack(
            self._MOTION, 0, 0, 0, 0, self.rotational_velocity_max, self.velocity_max,
            self.rotational_acceleration, self.rotational_deceleration, 40, 40, 0,
            self.acceleration, self.deceleration, 40, 30, 0)
        # bumpers, charger, sonar cycle, baud reset, gyro, drift factor, aux ports, ticks/mm
        body += bytes([5, 5, 0, 40, 0, 0]) + struct.pack("<h", 0) + bytes([0, 0])
        body += struct.pack("<2H", self.ticks_per_mm, 0)
        return frame(body)

    @classmethod
    def decode(cls, packet: Packet) -> RobotConfig:
        if packet.number != CONFIG_PACKET:
            raise ArcosError(f"packet type 0x{packet.number:02x} is not a CONFIG packet")
        data, at = packet.data, 0

        def text() -> str:
            nonlocal at
            end = data.find(b"\0", at)
            if end < 0:
                raise ArcosError("a CONFIG packet ends inside a name")
            value, at = data[at:end].decode("latin-1"), end + 1
            return value

        def fields(layout: str) -> tuple[int, ...]:
            nonlocal at
            if len(data) < at + struct.calcsize(layout):
                raise ArcosError(f"a CONFIG packet of {len(data) + 1} bytes ends before its "
                                 "motion settings")
            values = struct.unpack_from(layout, data, at)
            at += struct.calcsize(layout)
            return values

        robot_class, subclass, serial = text(), text(), text()
        _, rot_vel_top, vel_top, rot_acc_top, acc_top, _ = fields(cls._HEAD)
        name = text()
        middle = fields(cls._MIDDLE)
        motion = fields(cls._MOTION)
        return cls(robot_class=robot_class, subclass=subclass, serial=serial, name=name,
                   rotational_velocity_top=rot_vel_top, velocity_top=vel_top,
                   rotational_acceleration_top=rot_acc_top, acceleration_top=acc_top,
                   sip_cycle_ms=middle[0], watchdog_ms=middle[8],
                   rotational_velocity_max=motion[4], velocity_max=motion[5],
                   rotational_acceleration=motion[6], rotational_deceleration=motion[7],
                   acceleration=motion[11], deceleration=motion[12])


def _int16(value: int) -> int:
    return max(-0x8000, min(0x7FFF, int(value)))


def position_change(before: int, after: int) -> int:
    """The change of a 15-bit wrapping position between two SIPs, in mm."""
    change = (after - before) % POSITION_WRAP
    return change - POSITION_WRAP if change >= POSITION_WRAP // 2 else change


@dataclass
class PacketReader:
    """Packets from a byte stream, in order. Garbage between packets, a packet whose checksum
    does not match and one cut short are skipped and counted; the reader finds the next
    ``FA FB`` and goes on."""

    buffer: bytearray = field(default_factory=bytearray)
    garbage: int = 0  # bytes skipped outside any packet
    bad: int = 0  # packets dropped: wrong checksum, impossible length, or cut short

    def feed(self, data: bytes) -> list[Packet]:
        self.buffer += data
        packets: list[Packet] = []
        while True:
            start = self.buffer.find(HEADER)
            if start < 0:
                keep = 1 if self.buffer.endswith(HEADER[:1]) else 0
                self.garbage += len(self.buffer) - keep
                del self.buffer[:len(self.buffer) - keep]
                return packets
            if start:
                self.garbage += start
                del self.buffer[:start]
            if len(self.buffer) < 3:
                return packets
            length = self.buffer[2]
            if not 3 <= length <= MAX_PACKET - 3:
                self._drop()
                continue
            if len(self.buffer) < 3 + length:
                return packets
            body = bytes(self.buffer[3:1 + length])
            sent = int.from_bytes(self.buffer[1 + length:3 + length], "big")
            if checksum(body) != sent:
                # a packet cut short runs into the next one: look for it inside this one
                self._drop()
                continue
            del self.buffer[:3 + length]
            packets.append(Packet(body[0], body[1:]))

    def _drop(self) -> None:
        self.bad += 1
        del self.buffer[:2]
