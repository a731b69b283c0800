"""Pioneer: the driver of a real Pioneer (P3-DX, P3-AT, PeopleBot) or of a simulator that speaks
its protocol (MobileSim, AMRISim, ArcosSim), over TCP or the robot's serial port.

It has PioneerSim's ports, so the thesis components work unchanged: commands in, the robot's
odometry out as ``pose`` and ``ticks``, ``motion_done`` when a timed move ends. As ARIA's
ArRobot, it works in the robot's cycles: each SIP opens one, and the speeds sent just after it
hold until the next (zccm/components/pioneer_moves.py). A timed move is made of whole cycles
at the speeds that keep its arc and travel (``motion: shaped``, the default; ``direct``: the
speeds as they are, for the cycles nearest the duration), ends on odometry and is reported
done with the SIP that shows it settled. The ``moves`` facet tells the smallest move the
robot makes exactly (a unit for a cycle), so that the explorer scales its probes to it.

The robot's firmware stops the robot when no packet came for its watchdog time; this driver
sends a PULSE when it has nothing else to say, and stops a held command after ``watchdog`` s
without a newer one (the multi-host rule: a robot whose commander went away stops). A lost
link is reopened every ``reconnect_delay`` s; the robot stops on its own meanwhile, and a
move cut short by the loss is not reported done.

``teleport`` (the Simulator facet the experiment uses) re-bases the odometry at the given
pose: on a simulator (``teleport: simulator``) after moving its robot there with SIM_SET_POSE
and waiting for the cycle that takes it; on a real robot (``teleport: odometry``) after
asking, in the log, for the robot to be put there by hand and waiting ``place_wait`` s.
``truth`` is the odometry: all a driver knows.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from zccm import Component, DeviceError, EventSink, EventSource, Facet
from zccm.interfaces.thesis import (
    Motion,
    MotionDone,
    MoveResolution,
    Pose2D,
    RobotStatus,
    Simulator,
    VelocityCommand,
    WheelTicks,
)
from zccm.model.clock import SimClock
from zccm.sim.arcos import (
    ANGLE_UNIT,
    CONFIG_PACKET,
    SIP_MOVING,
    SIP_STOPPED,
    SYNC0,
    SYNC1,
    SYNC2,
    UNITS,
    VEL2_DIVISOR,
    Command,
    Packet,
    PacketReader,
    RobotConfig,
    Sip,
    Units,
    command,
    frame,
    position_change,
    sim_set_pose,
    vel2,
)
from zccm.sim.kinematics import PIONEER_AXLE

from .links import BAUDS, Link, LinkError, open_link, parse_address
from .pioneer_moves import Cycle, MoveSchedule, Ramps

CYCLE = 0.1  # s: ARCOS's SIP cycle, for a robot that does not say its own
PHASE_STEP, PHASE_LAST = 0.2, 0.6  # of a cycle: where speeds go out after a SIP, in turn
SIM_POLL = 0.001  # s of wall time between looks at a simulated clock
REST_SPEED = 2  # mm/s a wheel of a robot at rest may read
HOSTBAUD_CODES = {9600: 0, 19200: 1, 38400: 2, 57600: 3, 115200: 4}


class HandshakeError(RuntimeError):
    """The robot did not answer the handshake as a Pioneer does; ``final`` when trying
    again cannot help (it is another kind of robot)."""

    def __init__(self, message: str, final: bool = False) -> None:
        super().__init__(message)
        self.final = final


@dataclass
class OdometryTrack:
    """The robot's pose from its SIPs: positions wrap at 15 bits, so changes are summed, each
    in the robot's own units (``units``, from its subclass)."""

    axle_mm: float
    units: Units = field(default_factory=lambda: UNITS["p3dx-sh"])
    x: float = 0.0  # mm, in the frame the driver reports
    y: float = 0.0
    theta: float = 0.0  # rad
    left: float = 0.0  # mm each wheel has travelled, from the pose changes
    right: float = 0.0
    raw: tuple[int, int, int] | None = None  # the last SIP's x, y, heading
    _robot: tuple[float, float, float] = (0.0, 0.0, 0.0)  # summed: mm, mm, rad
    _offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the robot's frame in ours

    def update(self, sip: Sip) -> None:
        raw, mm, angle = (sip.x, sip.y, sip.heading), self.units.distance, self.units.angle
        if self.raw is None:
            self.raw = raw
            self._robot = (sip.x * mm, sip.y * mm, sip.heading * angle)
            self._place()
            return
        dx = position_change(self.raw[0], sip.x) * mm
        dy = position_change(self.raw[1], sip.y) * mm
        turned = math.remainder((sip.heading - self.raw[2]) * angle, 2 * math.pi)
        self.raw = raw
        heading = self._robot[2] + turned / 2
        distance = dx * math.cos(heading) + dy * math.sin(heading)
        self._robot = (self._robot[0] + dx, self._robot[1] + dy, self._robot[2] + turned)
        self.left += distance - turned * self.axle_mm / 2
        self.right += distance + turned * self.axle_mm / 2
        self._place()

    def rebase(self, x_mm: float, y_mm: float, theta: float) -> None:
        """From now on, the robot's present pose is (x, y, theta)."""
        if self.raw is None:
            self._offset = (x_mm, y_mm, theta)
            return
        rx, ry, rt = self._robot
        turn = theta - rt
        ox = x_mm - (rx * math.cos(turn) - ry * math.sin(turn))
        oy = y_mm - (rx * math.sin(turn) + ry * math.cos(turn))
        self._offset = (ox, oy, turn)
        self._place()

    def _place(self) -> None:
        ox, oy, turn = self._offset
        rx, ry, rt = self._robot
        self.x = ox + rx * math.cos(turn) - ry * math.sin(turn)
        self.y = oy + rx * math.sin(turn) + ry * math.cos(turn)
        self.theta = rt + turn


class UnitsEntry(BaseModel):
    """A robot's units, for a subclass ARIA's table here lacks: its params file's
    DistConvFactor, AngleConvFactor, VelConvFactor and Vel2Divisor."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    distance: float = Field(gt=0)  # mm per position unit
    angle: float = Field(ANGLE_UNIT, gt=0)  # rad per heading unit
    velocity: float = Field(1.0, gt=0)  # mm/s per wheel-velocity unit
    vel2_divisor: float = Field(VEL2_DIVISOR, gt=0)  # mm/s per VEL2 wheel unit


class Pioneer(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        address: str = "tcp/127.0.0.1:8101"
        robot_class: str = "Pioneer"  # what SYNC2 must name (P3-DX, P3-AT, PeopleBot)
        subclass: str | None = None  # e.g. p3dx-sh; None: any
        baud_after_connect: int | None = None  # serial: switch to this (38400) after connect
        connect_attempts: int = Field(3, ge=1, le=100)
        sync_timeout: float = Field(1.0, gt=0, le=30)  # s to wait for each SYNC's echo
        pulse: float = Field(0.5, gt=0, le=1.5)  # s of silence after which a PULSE is sent
        watchdog: float = Field(1.0, gt=0)  # s a held command lasts without a newer one
        reconnect_delay: float = Field(1.0, gt=0, le=60)
        sip_timeout: float = Field(1.0, gt=0, le=60)  # s without a SIP: the link is gone
        per_wheel: bool = False  # drive with VEL2 instead of VEL and RVEL
        # shaped: timed moves travel what they say, in whole cycles within the robot's ramps
        # and tops, and end on odometry (zccm/components/pioneer_moves.py); direct: their
        # speeds are sent as they are, for the cycles nearest their duration
        motion: Literal["shaped", "direct"] = "shaped"
        # sent at connect (SETA, SETRA, up and down) when given; the firmware caps them at
        # its own tops
        acceleration: int | None = Field(None, gt=0, le=32767)  # mm/s^2
        rotational_acceleration: int | None = Field(None, gt=0, le=32767)  # deg/s^2
        settle_timeout: float = Field(1.0, gt=0, le=30)  # s a stopped move waits for a SIP
        corrections: int = Field(2, ge=0, le=10)  # of a move the odometry shows short
        # of a cycle after each SIP: when its speeds go out (0.2, 0.4, 0.6 in turn after a
        # move the robot never took)
        send_phase: float = Field(0.2, ge=0, le=PHASE_LAST)
        # (mm, deg) a move's travel may be off on odometry before it is corrected; None: two
        # of the SIP's units (1 for a simulator that reports whole degrees, as AMRISim)
        odometry_tolerance: tuple[float, float] | None = None
        # the robot's units; None: those ARIA's params give its SYNC2 subclass (sim/arcos.py)
        units: UnitsEntry | None = None
        teleport: Literal["odometry", "simulator"] = "odometry"
        place_wait: float = Field(0.0, ge=0, le=600)  # real robot: s to put it at a start
        axle: float = Field(PIONEER_AXLE, gt=0)
        ticks_per_mm: float = Field(128.0, gt=0)

        @field_validator("address")
        @classmethod
        def known_address(cls, text: str) -> str:
            parse_address(text)
            return text

        @field_validator("baud_after_connect")
        @classmethod
        def known_baud(cls, baud: int | None) -> int | None:
            if baud is not None and baud not in BAUDS:
                raise ValueError(f"baud must be one of {', '.join(map(str, BAUDS))}")
            return baud

    command = EventSink(VelocityCommand)
    pose = EventSource(Pose2D)  # the robot's odometry
    ticks = EventSource(WheelTicks)
    motion_done = EventSource(MotionDone)
    status = EventSource(RobotStatus)
    simulator = Facet(Simulator)
    moves = Facet(Motion)

    def configure(self) -> None:
        a = self.attributes
        self.address = parse_address(a.address)
        self.schedule = MoveSchedule(watchdog=a.watchdog, shaped=a.motion == "shaped",
                                     corrections=a.corrections,
                                     settle_timeout=a.settle_timeout)
        self.track = OdometryTrack(a.axle * 1000)
        self._lock = threading.Lock()  # schedule, track and link
        self._sipped = threading.Condition(self._lock)  # a SIP came: ``sips`` counts them
        self.sips = 0
        self.link: Link | None = None
        self.held: list[tuple[float, VelocityCommand]] = []  # came while there was no link
        self.reader = PacketReader()
        self.sent_units: tuple[int, int] | None = None
        self.config: RobotConfig | None = None  # what the robot said of itself at connect
        self.sent_ramps: tuple[int, int, int, int] | None = None  # SETA +/-, SETRA +/-
        self.last_sent = 0.0
        self.reconnects = 0
        self.last_sip = 0.0
        self.reported = (0, 0, 0)  # unsettled, short and lost moves, as last logged
        self.phase = a.send_phase
        self.wheels = (0.0, 0.0)  # mm/s, as the last SIP said

    # -- connecting ----------------------------------------------------------------------
    def _connect(self) -> Link:
        """The link, handshaken; a DeviceError naming what is wrong if it cannot be had."""
        a = self.attributes
        last: Exception | None = None
        for attempt in range(a.connect_attempts):
            link = open_link(self.address)  # a LinkError is a DeviceError: said as it is
            try:
                self._handshake(link)
                return link
            except (HandshakeError, LinkError) as exc:
                link.close()
                last = exc
                if isinstance(exc, HandshakeError) and exc.final:
                    break
                self.log.info("handshake %d of %d failed: %s", attempt + 1,
                              a.connect_attempts, exc)
        raise DeviceError(f"{self.address}: {last}")

    def _handshake(self, link: Link) -> None:
        """SYNC0, SYNC1, SYNC2, then OPEN, PULSE and ENABLE 1 (the motors)."""
        a = self.attributes
        self.reader = PacketReader()
        answer: Packet | None = None
        for sync in (SYNC0, SYNC1, SYNC2):
            link.write(frame(bytes([sync])))
            answer = self._await(link, partial(_numbered, sync), a.sync_timeout)
            if answer is None:
                if sync == SYNC0:  # maybe still open from an earlier client: close it
                    link.write(command(Command.CLOSE))
                raise HandshakeError(f"no answer to SYNC{sync} within {a.sync_timeout:g} s "
                                     "(is it a Pioneer, powered on, at this baud rate?)")
        assert answer is not None  # SYNC2's
        name, robot_class, subclass = ([*answer.strings(), "", "", ""])[:3]
        if robot_class.lower() != a.robot_class.lower() or (
                a.subclass is not None and subclass.lower() != a.subclass.lower()):
            link.write(command(Command.CLOSE))
            expected = a.robot_class + (f" {a.subclass}" if a.subclass else "")
            raise HandshakeError(f"the robot is a {robot_class} {subclass} ('{name}'), not the "
                                 f"class {expected} the plan expects", final=True)
        units = Units(**a.units.model_dump()) if a.units else UNITS.get(subclass.lower())
        if units is None:
            link.write(command(Command.CLOSE))
            raise HandshakeError(
                f"the robot is a {robot_class} {subclass} ('{name}'), whose units are not"
                f" known here (known: {', '.join(UNITS)}): give them in the attribute"
                " 'units' (distance, angle, velocity, vel2_divisor: DistConvFactor,"
                f" AngleConvFactor, VelConvFactor and Vel2Divisor of ARIA's"
                f" params/{subclass}.p)", final=True)
        with self._lock:
            self.track.units = units
        link.write(command(Command.OPEN))
        link.write(command(Command.PULSE))
        if a.baud_after_connect and self.address.kind == "serial":
            link.write(command(Command.HOSTBAUD, HOSTBAUD_CODES[a.baud_after_connect]))
            time.sleep(0.05)
            link.set_baud(a.baud_after_connect)
        for number, value in ((Command.SETA, a.acceleration),
                              (Command.SETRA, a.rotational_acceleration)):
            if value is not None:
                link.write(command(number, value) + command(number, -value))
        link.write(command(Command.ENABLE, 1))
        if self._await(link, lambda p: p.number in (SIP_STOPPED, SIP_MOVING), 2.0) is None:
            raise HandshakeError("connected, but no SIP came within 2 s of OPEN")
        link.write(command(Command.CONFIG))
        self._read_config(link)
        self.last_sent = self.last_sip = self.now()
        self.sent_units = None
        self.log.info("connected to %s: %s %s ('%s')", self.address, robot_class, subclass,
                      name)

    def _read_config(self, link: Link) -> None:
        """The robot's cycle, tops and ramps, from its CONFIG packet: what moves are planned
        in. A robot that sends none is taken to cycle as ARCOS does by default (100 ms), its
        ramps unknown: moves are planned as if it had none, and the log says so."""
        answer = self._await(link, lambda p: p.number == CONFIG_PACKET, 1.0)
        try:
            self.config = RobotConfig.decode(answer) if answer is not None else None
        except ValueError as exc:
            self.log.warning("the robot's CONFIG packet does not decode: %s", exc)
            self.config = None
        c, a = self.config, self.attributes
        if c is None:
            self.log.warning("the robot did not send its CONFIG: moves are planned for a"
                             " %g s cycle and no ramps; its ramps may shorten them", CYCLE)
        else:
            self.log.info("the robot cycles every %d ms and ramps at %d/%d mm/s^2 and %d/%d"
                          " deg/s^2 (up/down)", c.sip_cycle_ms, c.acceleration,
                          c.deceleration, c.rotational_acceleration, c.rotational_deceleration)
        units = self.track.units
        mm, degrees = a.odometry_tolerance or (2 * units.distance,
                                               2 * math.degrees(units.angle))
        with self._lock:
            schedule = self.schedule
            schedule.cycle = c.sip_cycle_ms / 1000 if c is not None and c.sip_cycle_ms else CYCLE
            if a.per_wheel:  # VEL2's wheel units; SETA and SETRA do not shape a wheel
                divisor, half = units.vel2_divisor, a.axle * 1000 / 2
                schedule.to_units = ((1000 / divisor, -half / divisor),
                                     (1000 / divisor, half / divisor))
                schedule.tops, schedule.ramps = (127.0, 127.0), None
                schedule.tolerance = (mm / divisor, mm / divisor)
            else:
                schedule.to_units = ((1000.0, 0.0), (0.0, math.degrees(1.0)))
                if c is not None:
                    schedule.tops = (float(c.velocity_max or 1500),
                                     float(c.rotational_velocity_max or 300))
                    schedule.ramps = Ramps(
                        min(c.acceleration, c.deceleration),
                        min(c.rotational_acceleration, c.rotational_deceleration))
                schedule.tolerance = (mm, degrees)
            self.sent_ramps = self._full_ramps()

    def _full_ramps(self) -> tuple[int, int, int, int] | None:
        c = self.config
        return None if c is None else (c.acceleration, c.deceleration,
                                       c.rotational_acceleration, c.rotational_deceleration)

    def _await(self, link: Link, wanted: Callable[[Packet], bool],
               timeout: float) -> Packet | None:
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            for packet in self.reader.feed(link.read(min(left, 0.05))):
                if packet.number in (SIP_STOPPED, SIP_MOVING):
                    self._on_sip(packet)
                if wanted(packet):
                    return packet
        return None

    # -- running -------------------------------------------------------------------------
    def on_command(self, message: VelocityCommand) -> None:
        """Scheduled for the next cycle. One that comes while there is no link to the robot
        (before the handshake and CONFIG are done, or while reconnecting) is held, and
        scheduled once there is: a move is never reported done without having been sent.
        One held longer than the watchdog is dropped then, as the watchdog would have
        stopped it: a robot back after an outage does not replay what its commander said
        meanwhile."""
        with self._lock:
            if self.link is None:
                if not self.held:
                    self.log.info("command %d held until the robot is connected", message.seq)
                self.held.append((self.now(), message))
                return
            self.schedule.command(message, self.now())

    def _linked(self, link: Link) -> None:
        """The robot is ready: the held commands are scheduled from now, in order."""
        with self._lock:
            self.link, held, self.held = link, self.held, []
            now = self.now()
            fresh = [m for came, m in held if now - came <= self.attributes.watchdog]
            for message in fresh:
                self.schedule.command(message, now)
        if len(fresh) < len(held):
            self.log.warning("dropped %d command(s) held more than the watchdog (%g s) while"
                             " there was no link", len(held) - len(fresh),
                             self.attributes.watchdog)
        if fresh:
            self.log.info("scheduled the %d command(s) held while connecting", len(fresh))

    def run(self) -> None:
        """Connect (a robot that never answers is this instance's error), then read SIPs,
        each of which opens a cycle."""
        self._linked(self._connect())
        while not self.stopping:
            if self.link is None:
                self._reconnect()
                continue
            try:
                for packet in self.reader.feed(self.link.read(0.05)):
                    if packet.number in (SIP_STOPPED, SIP_MOVING):
                        self._on_sip(packet)
                if self.now() - self.last_sip > self.attributes.sip_timeout:
                    raise LinkError(f"no SIP for {self.attributes.sip_timeout:g} s")
                self._pulse()
            except LinkError as exc:
                self._lost(exc)

    def _on_sip(self, packet: Packet) -> None:
        """The cycle this SIP opens: the robot's odometry out, the moves it shows done (after
        the pose: what is sensed from it is where they ended), then, ``send_phase`` of a
        cycle after the SIP, the cycle's speeds. A simulator reads its client's packets at
        an instant of its loop (AMRISim: just after a SIP, or after a step of its world at
        another phase); a send that wanders across that instant makes a pulse of no cycle or
        two. So speeds go out at a steady phase away from the SIP, moved on when a move no SIP
        showed had to be made again."""
        try:
            sip = Sip.decode(packet)
        except ValueError as exc:
            self.reader.bad += 1
            self.log.warning("dropped a SIP that does not decode: %s", exc)
            return
        self.last_sip = now = self.now()
        with self._lock:
            still = (at_rest(sip, self.track.units)
                     and self.track.raw == (sip.x, sip.y, sip.heading))
            velocity = self.track.units.velocity
            self.wheels = (sip.left_velocity * velocity, sip.right_velocity * velocity)
            self.track.update(sip)
            self.sips += 1
            self._sipped.notify_all()
            x, y, theta = self.track.x, self.track.y, self.track.theta
            left, right = self.track.left, self.track.right
            if self.link is None:  # still connecting: no pose yet, or a commander would act
                return  # on a robot that cannot take its commands
            cycle = self.schedule.cycle_at(now, self._odometry(), still)
        self.pose.push(Pose2D(stamp=now, x=x / 1000, y=y / 1000, theta=theta))
        scale = self.attributes.ticks_per_mm
        self.ticks.push(WheelTicks(stamp=now, left=round(left * scale),
                                   right=round(right * scale)))
        self.status.push(RobotStatus(stamp=now, battery=sip.battery / 10,
                                     left_stalled=sip.left_stalled,
                                     right_stalled=sip.right_stalled,
                                     motors_enabled=sip.motors_enabled))
        self._report_counts()
        for message in cycle.done:
            self.motion_done.push(message)
        due = now + self.phase * self.schedule.cycle
        if isinstance(self.context.clock, SimClock):  # looked at, not slept on: a lockstep
            # clock must not count this thread, which its own SIPs drive, among its sleepers
            while self.now() < due and not self.context.stop.wait(SIM_POLL):
                pass
        else:
            self.context.clock.wait_until(due, self.context.stop)
        with self._lock:
            if self.link is not None:
                self._send_cycle(cycle)

    def _odometry(self) -> tuple[float, float]:
        """The travel so far on the axes the driver sends: mm and degrees, or VEL2's wheel
        units times s."""
        track = self.track
        if self.attributes.per_wheel:
            divisor = track.units.vel2_divisor
            return track.left / divisor, track.right / divisor
        turn = (track.right - track.left) / track.axle_mm
        return (track.left + track.right) / 2, math.degrees(turn)

    def _send_cycle(self, cycle: Cycle) -> None:
        """The accelerations, then the speeds, where they differ from what the robot has."""
        try:
            self._send_ramps(cycle.accelerations)
            if cycle.speeds != self.sent_units:
                first, second = cycle.speeds
                if self.attributes.per_wheel:
                    self._send(vel2(_clamp(first, 127), _clamp(second, 127)))
                else:
                    self._send(command(Command.VEL, _clamp(first, 32767))
                               + command(Command.RVEL, _clamp(second, 32767)))
                self.sent_units = cycle.speeds
        except LinkError as exc:  # the reader finds the link gone and reconnects
            self.log.debug("send: %s", exc)

    def _send_ramps(self, accelerations: tuple[int, int] | None) -> None:
        """SETA and SETRA, up and down, where they differ from what the robot has."""
        wanted = self._full_ramps() if accelerations is None else (
            accelerations[0], accelerations[0], accelerations[1], accelerations[1])
        if wanted is None or wanted == self.sent_ramps:
            return
        before = self.sent_ramps or (0, 0, 0, 0)
        data = b"".join(command(number, sign * value) for number, sign, value, old in zip(
            (Command.SETA, Command.SETA, Command.SETRA, Command.SETRA), (1, -1, 1, -1), wanted,
            before, strict=True) if value != old)
        self._send(data)
        self.sent_ramps = wanted

    def _report_counts(self) -> None:
        """A warning each time a move is reported without a SIP that showed it settled, or
        is left off its travel after its corrections."""
        schedule = self.schedule
        counts = (schedule.unsettled, schedule.short, schedule.lost)
        if counts == self.reported:
            return
        if counts[2] > self.reported[2]:
            later = round(self.phase + PHASE_STEP, 6)
            self.phase = later if later <= PHASE_LAST else PHASE_STEP
            self.log.warning("no SIP showed a move happen within %g s: made again (%d so far);"
                             " speeds go out %.0f ms after each SIP from now",
                             self.attributes.settle_timeout, counts[2],
                             self.phase * self.schedule.cycle * 1000)
        if counts[0] > self.reported[0]:
            self.log.warning("no SIP showed the robot settled within %g s of a move's end (%s;"
                             " the last SIP: wheels at %s mm/s): reported done anyway (%d so"
                             " far)", self.attributes.settle_timeout, schedule.why_unsettled,
                             self.wheels, counts[0])
        if counts[1] > self.reported[1]:
            self.log.warning("a move ended off its travel by more than the odometry's "
                             "tolerance %s after %d correction(s) (%d so far)",
                             schedule.tolerance, self.attributes.corrections, counts[1])
        self.reported = counts

    def _pulse(self) -> None:
        """A PULSE when nothing was sent for a while: the firmware's watchdog is fed."""
        with self._lock:
            if self.link is not None and self.now() - self.last_sent > self.attributes.pulse:
                with contextlib.suppress(LinkError):
                    self._send(command(Command.PULSE))

    def _send(self, data: bytes) -> None:
        assert self.link is not None
        self.link.write(data)
        self.last_sent = self.now()

    def _lost(self, exc: Exception) -> None:
        with self._lock:
            cut = self.schedule.stop()
        if self.link is not None:
            self.link.close()
        self.link = None
        self.log.warning("link to the robot lost (%s); it stops by its own watchdog; "
                         "reconnecting every %g s%s", exc, self.attributes.reconnect_delay,
                         f"; move {', '.join(map(str, cut))} cut short" if cut else "")

    def _reconnect(self) -> None:
        try:
            link = open_link(self.address, timeout=self.attributes.reconnect_delay)
            self._handshake(link)
        except (LinkError, HandshakeError) as exc:
            self.log.debug("reconnect: %s", exc)
            self.context.stop.wait(self.attributes.reconnect_delay)
            return
        self._linked(link)
        self.reconnects += 1
        self.log.info("link to the robot back (reconnect %d)", self.reconnects)

    def passivate(self) -> None:
        """STOP and CLOSE: the robot is left at rest, ready for the next client."""
        with self._lock:
            if self.link is not None:
                with contextlib.suppress(LinkError):
                    self.link.write(command(Command.STOP) + command(Command.CLOSE))
                self.link.close()
                self.link = None

    # -- the Simulator facet ---------------------------------------------------------------
    def teleport(self, x: float, y: float, theta: float) -> Pose2D:
        with self._lock:
            self.schedule.stop()
        if self.attributes.teleport == "odometry" and self.attributes.place_wait:
            self.log.warning("put the robot at x=%.3f m, y=%.3f m, heading %.1f deg (from "
                             "where the exploration began); going on in %g s", x, y,
                             math.degrees(theta), self.attributes.place_wait)
            self.sleep(self.attributes.place_wait)
        with self._lock:
            if self.attributes.teleport == "simulator" and self.link is not None:
                self._send(command(Command.STOP) + sim_set_pose(
                    round(x * 1000), round(y * 1000), round(math.degrees(theta))))
                self.sent_units = (0, 0)
                # the cycle that reads it, then a SIP from after it: the robot is there
                wanted = self.sips + 2
                if not self._sipped.wait_for(lambda: self.sips >= wanted,
                                             timeout=2 * self.attributes.sip_timeout):
                    self.log.warning("no SIP came after SIM_SET_POSE within %g s",
                                     2 * self.attributes.sip_timeout)
            self.track.rebase(x * 1000, y * 1000, theta)
        return self.truth()

    def reset(self) -> Pose2D:
        return self.teleport(0.0, 0.0, 0.0)

    def truth(self) -> Pose2D:
        """The robot's odometry: all a driver knows of where it is."""
        with self._lock:
            return Pose2D(stamp=self.now(), x=self.track.x / 1000, y=self.track.y / 1000,
                          theta=self.track.theta)

    # -- the Motion facet ------------------------------------------------------------------
    def resolution(self) -> MoveResolution:
        """A unit for a cycle: with VEL and RVEL 1 mm/s and 1 deg/s, with VEL2 a wheel unit
        on both wheels (a drive) or one each way (a turn)."""
        with self._lock:
            cycle, units = self.schedule.cycle, self.track.units
        if self.attributes.per_wheel:
            wheel = units.vel2_divisor / 1000 * cycle  # m
            return MoveResolution(drive=wheel, turn=2 * wheel / self.attributes.axle,
                                  cycle=cycle)
        return MoveResolution(drive=cycle / 1000, turn=math.radians(cycle), cycle=cycle)


def at_rest(sip: Sip, units: Units) -> bool:
    """Both wheels still, to the robot's own reading (a couple of mm/s of jitter)."""
    return (abs(sip.left_velocity * units.velocity) <= REST_SPEED
            and abs(sip.right_velocity * units.velocity) <= REST_SPEED)


def _clamp(value: int, limit: int) -> int:
    return max(-limit, min(limit, value))


def _numbered(number: int, packet: Packet) -> bool:
    return packet.number == number
