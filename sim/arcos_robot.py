"""The robot's side of ARCOS over a simulated Pioneer 3-DX: what its firmware does with the
packets of one client, in the deployment's time, without any socket.

Like the firmware (and MobileSim): the handshake SYNC0, SYNC1, SYNC2 (each echoed, the last
with the robot's name, class and subclass), then OPEN starts a SIP every ``sip_period``; the
motors move only once ENABLEd; VEL/RVEL or VEL2 set velocities reached at the accelerations
(speeding up) and decelerations (slowing down) that SETA and SETRA set, positive and negative,
up to the tops that CONFIG reports with them; HEAD and DHEAD turn to a heading, MOVE drives a
distance; no packet for ``watchdog``
seconds stops the robot until the next command; CLOSE stops it and ends the session. The pose
in a SIP is the firmware's dead reckoning from the wheels (it drifts from the true pose when
the wheels are not what the firmware assumes); the true pose stays with the simulator.

Time goes in cycles, as a robot's controller and a simulator's loop do (``cycle``: 10 ms,
or 100 ms as Stage, MobileSim and AMRISim step): the commands of an open session are read at
the start of the cycle after they arrive and hold for whole cycles, so two that arrive within
one cycle leave only the second in force; an answer (CONFIG) goes out then too; the robot
moves a cycle at a time, and a SIP shows where the last cycle ended. With ``read_at`` the
loop reads its client's packets at that instant of each cycle instead, as AMRISim does just
after its SIP: what it reads then drives the cycle after the next, and a client that answers
a SIP around that instant has its pulses taken in one cycle, in none or in two.
``whole_degrees`` rounds the SIP's heading to a degree, as AMRISim does. Positions and
headings are in the units of the subclass (``Units``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .arcos import (
    SYNC0,
    SYNC1,
    SYNC2,
    UNITS,
    Command,
    Packet,
    RobotConfig,
    Sip,
    Units,
    frame,
    wheel_bytes,
)
from .kinematics import Robot, wrap_angle


@dataclass
class Limits:
    """The firmware's motion limits, in its units (ARIA's p3dx-sh defaults). SETA and SETRA
    change the accelerations (positive) and decelerations (negative) up to the tops."""

    max_velocity: float = 1500.0  # mm/s
    max_rotational_velocity: float = 300.0  # deg/s
    acceleration: float = 300.0  # mm/s^2
    deceleration: float = 300.0
    rotational_acceleration: float = 100.0  # deg/s^2
    rotational_deceleration: float = 100.0
    acceleration_top: float = 2000.0  # mm/s^2: what SETA may ask for
    rotational_acceleration_top: float = 500.0  # deg/s^2
    heading_gain: float = 3.0  # 1/s: how hard HEAD turns toward its setpoint


@dataclass
class Firmware:
    """One ARCOS session over ``robot``. Feed it packets and time; it answers with bytes."""

    robot: Robot
    name: str = "zccm"
    robot_class: str = "Pioneer"
    subclass: str = "p3dx-sh"
    watchdog: float = 2.0  # s without a packet before the robot stops
    sip_period: float = 0.1
    limits: Limits = field(default_factory=Limits)
    odometry_noise: float = 0.0
    seed: int = 0
    home: np.ndarray = field(default_factory=lambda: np.zeros(3))  # where SIM_RESET puts it
    units: Units | None = None  # None: those of the subclass (UNITS)
    cycle: float = 0.01  # s: how often commands are read and the robot moved
    # s after a cycle's start at which the loop reads what came (AMRISim: just after its
    # SIP), for the cycle after the next; None: at each cycle's start, for that cycle
    read_at: float | None = None
    whole_degrees: bool = False  # SIP headings rounded to whole degrees

    def __post_init__(self) -> None:
        units = self.units or UNITS.get(self.subclass.lower())
        if units is None:
            raise ValueError(f"subclass '{self.subclass}': no known units (known: "
                             f"{', '.join(UNITS)}); give them")
        self.robot_units: Units = units
        if self.read_at is not None and not 0 <= self.read_at < self.cycle:
            raise ValueError(f"read_at {self.read_at:g} s is not within the cycle "
                             f"({self.cycle:g} s)")
        self.state = "sync0"  # sync0, sync1, sync2, connected, open
        self.motors = False
        self.mode = "vel"  # vel, vel2, head, move
        self.target = (0.0, 0.0)  # mm/s and deg/s, or left and right mm/s
        self.heading_target = 0.0  # rad, odometry heading
        self.move_left = 0.0  # mm still to go of a MOVE
        self.velocity = (0.0, 0.0)  # what the wheels do now: mm/s, deg/s
        self.odometry = np.zeros(3)  # x mm, y mm, heading rad: the firmware's own pose
        self.last_packet = 0.0
        self.next_sip = 0.0
        self.now = 0.0
        self.origin, self.cycles = 0.0, 0  # now = origin + cycles * cycle
        self.inbox: list[tuple[float, Packet]] = []  # commands read at the next cycle
        self.outbox: list[bytes] = []  # answers to go out
        self.watchdog_stops = 0
        self.ignored = 0  # packets that mean nothing in the session's state
        self.rng = np.random.default_rng(self.seed)

    def start(self, now: float) -> None:
        """Take ``now`` as the firmware's time (the deployment's clock may be anywhere)."""
        self.now = self.last_packet = self.next_sip = self.origin = now
        self.cycles = 0

    @property
    def is_open(self) -> bool:
        return self.state == "open"

    # -- packets -----------------------------------------------------------------------
    def receive(self, packet: Packet, now: float) -> list[bytes]:
        """Handle one packet from the client; the packets to send back."""
        self.advance(now)
        self.last_packet = now
        if self.state != "open":
            return self._handshake(packet.number, now)
        self.inbox.append((now, packet))
        return []

    def _read_commands(self, by: float) -> None:
        """What arrived by ``by``, in order."""
        due = [packet for arrived, packet in self.inbox if arrived <= by + 1e-9]
        del self.inbox[:len(due)]
        for packet in due:
            handler = _COMMANDS.get(packet.number)
            if handler is None:
                self.ignored += 1
            else:
                self.outbox += handler(self, packet) or []
            if not self.is_open:  # CLOSE: what came after it belongs to no session
                self.inbox.clear()
                break

    def replies(self) -> list[bytes]:
        """The answers of the cycles run so far, to send."""
        out, self.outbox = self.outbox, []
        return out

    def _handshake(self, number: int, now: float) -> list[bytes]:
        """SYNC0, SYNC1, SYNC2 in order (a SYNC0 starts again at any point), then OPEN."""
        if number == SYNC0:
            self.state = "sync1"
            return [frame(bytes([SYNC0]))]
        if self.state == "sync1" and number == SYNC1:
            self.state = "sync2"
            return [frame(bytes([SYNC1]))]
        if self.state == "sync2" and number == SYNC2:
            self.state = "connected"
            names = b"".join(s.encode() + b"\0" for s in (self.name, self.robot_class,
                                                          self.subclass))
            return [frame(bytes([SYNC2]) + names)]
        if self.state == "connected" and number == Command.OPEN:
            # SIPs at cycle ends, as a loop sends them after a step
            ends = math.ceil((now - self.origin) / self.cycle - 1e-9)
            self.state, self.next_sip = "open", round(self.origin + ends * self.cycle, 9)
        elif self.state == "connected" and number == Command.CLOSE:
            self.state = "sync0"
        else:
            self.ignored += 1
            if self.state in ("sync1", "sync2"):  # out of order: from the start
                self.state = "sync0"
        return []

    def close(self) -> None:
        """CLOSE, or the link went away: stop, and wait for a new handshake."""
        self._stop()
        self.motors = False
        self.state = "sync0"

    def _stop(self) -> None:
        self.mode, self.target, self.move_left = "vel", (0.0, 0.0), 0.0

    def _enable(self, packet: Packet) -> None:
        self.motors = bool(packet.integer())
        if not self.motors:
            self._at_rest()

    def _vel(self, packet: Packet) -> None:
        rotation = self.target[1] if self.mode == "vel" else 0.0
        self.mode, self.target = "vel", (float(packet.integer() or 0), rotation)

    def _rvel(self, packet: Packet) -> None:
        speed = self.target[0] if self.mode == "vel" else 0.0
        self.mode, self.target = "vel", (speed, float(packet.integer() or 0))

    def _vel2(self, packet: Packet) -> None:
        left, right = wheel_bytes(packet.raw_integer() or 0)
        divisor = self.robot_units.vel2_divisor
        self.mode, self.target = "vel2", (left * divisor, right * divisor)

    def _head(self, packet: Packet) -> None:
        self.mode = "head"
        self.heading_target = math.radians(packet.integer() or 0)

    def _dhead(self, packet: Packet) -> None:
        self.mode = "head"
        self.heading_target = self.odometry[2] + math.radians(packet.integer() or 0)

    def _move(self, packet: Packet) -> None:
        self.mode, self.move_left = "move", float(packet.integer() or 0)

    def _seto(self, packet: Packet) -> None:
        self.odometry = np.zeros(3)

    def _setv(self, packet: Packet) -> None:
        self.limits.max_velocity = float(abs(packet.integer() or 0))

    def _setrv(self, packet: Packet) -> None:
        self.limits.max_rotational_velocity = float(abs(packet.integer() or 0))

    def _seta(self, packet: Packet) -> None:
        self._set_ramp(packet, "acceleration", "deceleration", self.limits.acceleration_top)

    def _setra(self, packet: Packet) -> None:
        self._set_ramp(packet, "rotational_acceleration", "rotational_deceleration",
                       self.limits.rotational_acceleration_top)

    def _set_ramp(self, packet: Packet, up: str, down: str, top: float) -> None:
        """Positive: the acceleration; negative: the deceleration; either up to ``top``."""
        if value := packet.integer() or 0:
            setattr(self.limits, up if value > 0 else down, min(float(abs(value)), top))

    def _halt(self, packet: Packet) -> None:
        self._stop()

    def _estop(self, packet: Packet) -> None:
        self._at_rest()

    def _close(self, packet: Packet) -> None:
        self.close()

    def _config(self, packet: Packet) -> list[bytes]:
        return [self.config_packet()]

    def _set_pose(self, packet: Packet) -> None:
        """SIM_SET_POSE moves the robot in the world; its odometry does not notice."""
        pose = packet.pose()
        if pose is None:
            self.ignored += 1
            return
        self.relocate(np.array([pose[0] / 1000, pose[1] / 1000, math.radians(pose[2])]))

    def relocate(self, pose: np.ndarray) -> None:
        """The robot picked up and put down at ``pose`` (m, rad), at rest; its odometry,
        like a real robot's, does not notice."""
        self.robot.teleport(pose)
        self._at_rest()

    def _reset(self, packet: Packet) -> None:
        """SIM_RESET: back to where the robot started, odometry at zero."""
        self.robot.teleport(self.home)
        self.odometry = np.zeros(3)
        self._at_rest()

    def place(self, pose: np.ndarray) -> None:
        """Put the robot at ``pose`` (m, rad) at rest, its odometry starting there: the
        robot as it is switched on where it stands."""
        self.robot.teleport(pose)
        self.odometry = np.array([pose[0] * 1000, pose[1] * 1000, pose[2]])
        self._at_rest()

    def _at_rest(self) -> None:
        self._stop()
        self.velocity = (0.0, 0.0)

    def _nothing(self, packet: Packet) -> None:
        """Understood and not simulated (sonar power, bumper stall, baud rate, encoder
        packets): no answer is the firmware's answer."""

    # -- time ---------------------------------------------------------------------------
    def advance(self, now: float) -> None:
        """Run the cycles that end by ``now``."""
        while self.now + self.cycle <= now + 1e-9:
            driving = self.mode != "vel" or self.target != (0.0, 0.0)
            if self.is_open and driving and self.now - self.last_packet > self.watchdog:
                self._stop()
                self.watchdog_stops += 1
            self._step(self.cycle)
            self.cycles += 1
            self.now = self.origin + self.cycles * self.cycle
            # what the loop read at the cycle's start, or a read_at into the one before
            self._read_commands(self.now if self.read_at is None
                                else self.now - self.cycle + self.read_at)

    def _step(self, dt: float) -> None:
        speed, turn = self._wanted() if self.motors else (0.0, 0.0)
        lim = self.limits
        v0, w0 = self.velocity
        v = _ramp(v0, speed, lim.acceleration, lim.deceleration, dt)
        w = _ramp(w0, turn, lim.rotational_acceleration, lim.rotational_deceleration, dt)
        self.velocity = (v, w)
        before = self.robot.wheel_travel.copy()
        self.robot.step(v / 1000, math.radians(w), dt)
        left, right = (self.robot.wheel_travel - before) * 1000  # mm the encoders count
        if self.odometry_noise:
            left, right = np.array([left, right]) * (1 + self.rng.normal(
                0, self.odometry_noise, 2))
        axle = self.robot.model.axle * 1000
        distance, turned = (left + right) / 2, (right - left) / axle
        heading = self.odometry[2] + turned / 2
        self.odometry += [distance * math.cos(heading), distance * math.sin(heading), turned]
        if self.mode == "move":
            self.move_left -= distance

    def _wanted(self) -> tuple[float, float]:
        """(mm/s, deg/s) the wheels are driven toward, within the limits."""
        lim = self.limits
        if self.mode == "vel2":
            left, right = self.target
            speed = (left + right) / 2
            turn = math.degrees((right - left) / (self.robot.model.axle * 1000))
        elif self.mode == "head":
            error = wrap_angle(self.heading_target - self.odometry[2])
            speed, turn = 0.0, math.degrees(lim.heading_gain * error)
        elif self.mode == "move":
            done = abs(self.move_left) < 1.0
            speed = 0.0 if done else math.copysign(
                min(lim.max_velocity, math.sqrt(2 * lim.deceleration * abs(self.move_left))),
                self.move_left)
            turn = 0.0
        else:
            speed, turn = self.target
        return (float(np.clip(speed, -lim.max_velocity, lim.max_velocity)),
                float(np.clip(turn, -lim.max_rotational_velocity,
                              lim.max_rotational_velocity)))

    # -- what the robot sends ------------------------------------------------------------
    def sip_due(self, now: float) -> bytes | None:
        """The next SIP if its time has come (while the session is open)."""
        if not self.is_open or now < self.next_sip:
            return None
        self.advance(now)
        self.next_sip = round(max(self.next_sip + self.sip_period, now - self.sip_period), 9)
        return self.sip().encode()

    def sip(self) -> Sip:
        x, y, heading = self.odometry
        v, w = self.velocity
        half = w * math.pi / 180 * self.robot.model.axle * 1000 / 2
        control = self.heading_target if self.mode == "head" else heading
        units = self.robot_units
        shown = wrap_angle(heading)
        if self.whole_degrees:
            shown = math.radians(round(math.degrees(shown)))
        return Sip(x=round(x / units.distance), y=round(y / units.distance),
                   heading=round(shown / units.angle),
                   left_velocity=round((v - half) / units.velocity),
                   right_velocity=round((v + half) / units.velocity),
                   control=round(wrap_angle(control) / units.angle),
                   flags=1 if self.motors else 0, rotational_velocity=round(w * 10),
                   moving=abs(v) > 0.5 or abs(w) > 0.05)

    def config_packet(self) -> bytes:
        lim = self.limits
        return RobotConfig(
            robot_class=self.robot_class, subclass=self.subclass, name=self.name,
            rotational_velocity_top=round(lim.max_rotational_velocity),
            # an uncapped top is said as the largest number the packet holds
            rotational_acceleration_top=round(min(lim.rotational_acceleration_top, 32767)),
            acceleration_top=round(min(lim.acceleration_top, 32767)),
            sip_cycle_ms=round(self.sip_period * 1000), watchdog_ms=round(self.watchdog * 1000),
            rotational_velocity_max=round(lim.max_rotational_velocity),
            velocity_max=round(lim.max_velocity),
            rotational_acceleration=round(lim.rotational_acceleration),
            rotational_deceleration=round(lim.rotational_deceleration),
            acceleration=round(lim.acceleration), deceleration=round(lim.deceleration),
        ).encode()


def _ramp(now: float, wanted: float, acceleration: float, deceleration: float,
          dt: float) -> float:
    """One step toward ``wanted``: at the acceleration away from rest, the deceleration
    toward it (a reversal slows down first)."""
    slowing = now != 0.0 and (wanted == 0.0 or (wanted > 0) != (now > 0) or
                              abs(wanted) < abs(now))
    rate = deceleration if slowing else acceleration
    return now + float(np.clip(wanted - now, -rate * dt, rate * dt))


_COMMANDS: dict[int, Callable[[Firmware, Packet], list[bytes] | None]] = {
    Command.PULSE: Firmware._nothing,
    Command.OPEN: Firmware._nothing,
    Command.CLOSE: Firmware._close,
    Command.ENABLE: Firmware._enable,
    Command.SETA: Firmware._seta,
    Command.SETV: Firmware._setv,
    Command.SETO: Firmware._seto,
    Command.MOVE: Firmware._move,
    Command.ROTATE: Firmware._rvel,
    Command.SETRV: Firmware._setrv,
    Command.VEL: Firmware._vel,
    Command.HEAD: Firmware._head,
    Command.DHEAD: Firmware._dhead,
    Command.CONFIG: Firmware._config,
    Command.RVEL: Firmware._rvel,
    Command.SETRA: Firmware._setra,
    Command.STOP: Firmware._halt,
    Command.VEL2: Firmware._vel2,
    Command.ESTOP: Firmware._estop,
    Command.SIM_SET_POSE: Firmware._set_pose,
    Command.SIM_RESET: Firmware._reset,
    **{number: Firmware._nothing for number in (Command.POLLING, Command.ENCODER,
                                                Command.SONAR, Command.BUMPSTALL,
                                                Command.HOSTBAUD)},
}
