"""Pioneer: the driver of a real Pioneer (P3-DX, P3-AT, PeopleBot) or of a simulator that speaks
its protocol (MobileSim, AMRISim, ArcosSim), over TCP or the robot's serial port.

It has PioneerSim's ports, so the thesis components work unchanged: commands in, the robot's
odometry out as ``pose`` and ``ticks``, ``motion_done`` when a timed move ends. Timed moves run
on the deployment's clock: the driver sends the speeds when a move starts and the next speeds
(or zero) when it ends. With ``motion: shaped`` (the default) a move is shaped for the robot's
acceleration ramps, read from its CONFIG packet, so that it travels the arc it asks for
(zccm/components/pioneer_moves.py). A move after which the robot is to stand still is reported
done with the first SIP that shows it at rest, stamped with that SIP: what is sensed from
then on is where it stopped, not a pose up to one SIP period old. The robot's firmware stops the
robot when no packet came for its watchdog time; this driver sends a PULSE when it has nothing
else to say, and stops a held command after ``watchdog`` s without a newer one (the multi-host
rule: a robot whose commander went away stops). A lost link is reopened every
``reconnect_delay`` s; the robot stops on its own meanwhile, and a move cut short by the loss
is not reported done.

``teleport`` (the Simulator facet the experiment uses) re-bases the odometry at the given
pose: on a simulator (``teleport: simulator``) after moving its robot there with SIM_SET_POSE;
on a real robot (``teleport: odometry``) after asking, in the log, for the robot to be put
there by hand and waiting ``place_wait`` s. ``truth`` is the odometry: all a driver knows.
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
    MotionDone,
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
from .pioneer_moves import Dither, MoveSchedule, Ramps

TICK = 0.002  # s between looks at the schedule on a wall clock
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
    _raw: tuple[int, int, int] | None = None  # the last SIP's x, y, heading
    _robot: tuple[float, float, float] = (0.0, 0.0, 0.0)  # summed: mm, mm, rad
    _offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the robot's frame in ours

    def update(self, sip: Sip) -> None:
        raw, mm, angle = (sip.x, sip.y, sip.heading), self.units.distance, self.units.angle
        if self._raw is None:
            self._raw = raw
            self._robot = (sip.x * mm, sip.y * mm, sip.heading * angle)
            self._place()
            return
        dx = position_change(self._raw[0], sip.x) * mm
        dy = position_change(self._raw[1], sip.y) * mm
        turned = math.remainder((sip.heading - self._raw[2]) * angle, 2 * math.pi)
        self._raw = raw
        heading = self._robot[2] + turned / 2
        distance = dx * math.cos(heading) + dy * math.sin(heading)
        self._robot = (self._robot[0] + dx, self._robot[1] + dy, self._robot[2] + turned)
        self.left += distance - turned * self.axle_mm / 2
        self.right += distance + turned * self.axle_mm / 2
        self._place()

    def rebase(self, x_mm: float, y_mm: float, theta: float) -> None:
        """From now on, the robot's present pose is (x, y, theta)."""
        if self._raw is None:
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
        # shaped: timed moves travel what they say through the robot's acceleration ramps
        # (zccm/components/pioneer_moves.py); direct: their speeds are sent as they are
        motion: Literal["shaped", "direct"] = "shaped"
        # sent at connect (SETA, SETRA, up and down) when given; the firmware caps them at
        # its own tops
        acceleration: int | None = Field(None, gt=0, le=32767)  # mm/s^2
        rotational_acceleration: int | None = Field(None, gt=0, le=32767)  # deg/s^2
        settle_timeout: float = Field(1.0, gt=0, le=30)  # s a stopped move waits for a SIP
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

    def configure(self) -> None:
        a = self.attributes
        self.address = parse_address(a.address)
        self.schedule = MoveSchedule(a.watchdog)
        self.track = OdometryTrack(a.axle * 1000)
        self._lock = threading.Lock()  # schedule, track and link
        self.link: Link | None = None
        self.held: list[tuple[float, VelocityCommand]] = []  # came while there was no link
        self.reader = PacketReader()
        self.sent_units: tuple[int, int] | None = None
        self.config: RobotConfig | None = None  # what the robot said of itself at connect
        self.sent_ramps: tuple[int, int, int, int] | None = None  # SETA +/-, SETRA +/-
        self.settling: list[MotionDone] = []  # moves ended, waiting for a SIP at rest
        self.unsettled = 0  # moves reported done without one
        self.dither = Dither()
        self.last_sent = 0.0
        self.reconnects = 0
        self.last_sip = 0.0
        self.simulated = isinstance(self.context.clock, SimClock)
        self.step = TICK  # s between ticks of the clock, as last seen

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
        """The robot's accelerations, from its CONFIG packet: what shaped moves are shaped
        for. A robot that sends none gets its moves as they are, and the log says so."""
        answer = self._await(link, lambda p: p.number == CONFIG_PACKET, 1.0)
        try:
            self.config = RobotConfig.decode(answer) if answer is not None else None
        except ValueError as exc:
            self.log.warning("the robot's CONFIG packet does not decode: %s", exc)
            self.config = None
        shaped = self.attributes.motion == "shaped"
        if self.config is None:
            if shaped:
                self.log.warning("the robot did not send its CONFIG: timed moves go out as "
                                 "they are, and its acceleration ramps shorten them")
            ramps = None
        else:
            c = self.config
            ramps = Ramps(min(c.acceleration, c.deceleration),
                          min(c.rotational_acceleration, c.rotational_deceleration))
            self.log.info("the robot ramps at %d/%d mm/s^2 and %d/%d deg/s^2 (up/down)",
                          c.acceleration, c.deceleration, c.rotational_acceleration,
                          c.rotational_deceleration)
        with self._lock:
            self.schedule.ramps = ramps if shaped else None
            # on a simulated clock the dither makes the travel exact; VEL2 has 20 mm/s units
            self.schedule.whole_units = not (self.simulated or self.attributes.per_wheel)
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
        """A command that comes while there is no link to the robot (before the handshake
        and CONFIG are done, or while reconnecting) is held, and scheduled once there is:
        a move is never reported done without having been sent. One held longer than the
        watchdog is dropped then, as the watchdog would have stopped it: a robot back after
        an outage does not replay what its commander said meanwhile."""
        with self._lock:
            if self.link is None:
                if not self.held:
                    self.log.info("command %d held until the robot is connected", message.seq)
                self.held.append((self.now(), message))
                return
            self.schedule.command(message, self.now())
        self._apply()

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
            self.log.info("sent the %d command(s) held while connecting", len(fresh))
            self._apply()

    def run(self) -> None:
        """Connect (a robot that never answers is this instance's error), then read SIPs
        while a second thread ends the timed moves on the clock's tick."""
        self._linked(self._connect())
        scheduler = threading.Thread(target=self._schedule, daemon=True,
                                     name=f"{self.name}-moves")
        scheduler.start()
        try:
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
        finally:
            scheduler.join(2.0)

    def _schedule(self) -> None:
        """Look at the schedule on every tick of a simulated clock, so a move ends on the tick
        it is due, not one later; on a wall clock, at the instant it is due (and every TICK
        s for new commands)."""
        clock = self.context.clock
        before = self.now()
        while not self.stopping:
            with self._lock:
                ends = self.schedule.next_change()
            wake = before + TICK if ends is None else min(before + TICK, max(ends, before))
            clock.wait_until(wake, self.context.stop)
            now = self.now()
            if self.simulated and now > before:
                self.step = now - before
            before = now
            self._apply()

    def _apply(self) -> None:
        """Send the speeds the schedule wants now, in the robot's whole units: rounded on a
        wall clock (where a shaped move's speeds are whole already), dithered (``Dither``)
        on a simulated one; with the accelerations of a shaped move before them."""
        with self._lock:
            now = self.now()
            speeds, done = self.schedule.due(now)
            wanted = self._units(speeds)
            if self.simulated:
                units = self.dither.speeds(self.schedule.current(), wanted, now,
                                           self.schedule.next_change(), self.step)
            else:
                units = (round(wanted[0]), round(wanted[1]))
            try:
                if self.link is not None:
                    self._send_ramps(self.schedule.accelerations())
                    if units != self.sent_units:
                        self._send_units(units)
            except LinkError as exc:  # the reader finds the link gone and reconnects
                self.log.debug("send: %s", exc)
            ready = self._settle(done, now)
        for message in ready:
            self.motion_done.push(message)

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

    def _settle(self, done: list[MotionDone], now: float) -> list[MotionDone]:
        """The moves to report now. One that leaves the robot at rest waits for a SIP that
        shows it at rest (the pose the sensors see then is where it stopped), for at most
        ``settle_timeout`` s; one followed at once by another is reported at its end."""
        if done and self.schedule.at_rest_next():
            self.settling.extend(done)
            done = []
        late = [m for m in self.settling if now - m.stamp > self.attributes.settle_timeout]
        if late:
            self.settling = [m for m in self.settling if m not in late]
            self.unsettled += len(late)
            self.log.warning("no SIP showed the robot at rest within %g s of the end of move "
                             "%s: reported done anyway (%d so far)",
                             self.attributes.settle_timeout,
                             ", ".join(str(m.seq) for m in late), self.unsettled)
        return done + [MotionDone(seq=m.seq, stamp=now) for m in late]

    def _units(self, speeds: tuple[float, float]) -> tuple[float, float]:
        """(u1, u2) in what the robot takes: mm/s and deg/s, or VEL2's wheel units."""
        u1, u2 = speeds
        if self.attributes.per_wheel:
            half = u2 * self.attributes.axle / 2
            divisor = self.track.units.vel2_divisor
            return (u1 - half) * 1000 / divisor, (u1 + half) * 1000 / divisor
        return u1 * 1000, math.degrees(u2)

    def _send_units(self, units: tuple[int, int]) -> None:
        first, second = units
        if self.attributes.per_wheel:
            self._send(vel2(_clamp(first, 127), _clamp(second, 127)))
        else:
            self._send(command(Command.VEL, _clamp(first, 32767))
                       + command(Command.RVEL, _clamp(second, 32767)))
        self.sent_units = units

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

    def _on_sip(self, packet: Packet) -> None:
        try:
            sip = Sip.decode(packet)
        except ValueError as exc:
            self.reader.bad += 1
            self.log.warning("dropped a SIP that does not decode: %s", exc)
            return
        self.last_sip = self.now()
        with self._lock:
            self.track.update(sip)
            x, y, theta = self.track.x, self.track.y, self.track.theta
            left, right = self.track.left, self.track.right
            if self.link is None:  # still connecting: no pose yet, or a commander would act
                return  # on a robot that cannot take its commands
        now = self.now()
        self.pose.push(Pose2D(stamp=now, x=x / 1000, y=y / 1000, theta=theta))
        scale = self.attributes.ticks_per_mm
        self.ticks.push(WheelTicks(stamp=now, left=round(left * scale),
                                   right=round(right * scale)))
        self.status.push(RobotStatus(stamp=now, battery=sip.battery / 10,
                                     left_stalled=sip.left_stalled,
                                     right_stalled=sip.right_stalled,
                                     motors_enabled=sip.motors_enabled))
        if self.settling and at_rest(sip, self.track.units):
            with self._lock:
                ready = [m for m in self.settling if m.stamp <= now]
                self.settling = [m for m in self.settling if m.stamp > now]
            for message in ready:  # after the pose: what is sensed from it is at rest
                self.motion_done.push(MotionDone(seq=message.seq, stamp=now))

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
                self.link.write(command(Command.STOP) + sim_set_pose(
                    round(x * 1000), round(y * 1000), round(math.degrees(theta))))
            self.track.rebase(x * 1000, y * 1000, theta)
        return self.truth()

    def reset(self) -> Pose2D:
        return self.teleport(0.0, 0.0, 0.0)

    def truth(self) -> Pose2D:
        """The robot's odometry: all a driver knows of where it is."""
        with self._lock:
            return Pose2D(stamp=self.now(), x=self.track.x / 1000, y=self.track.y / 1000,
                          theta=self.track.theta)


def at_rest(sip: Sip, units: Units) -> bool:
    """Both wheels still, to the robot's own reading (a couple of mm/s of jitter)."""
    return (abs(sip.left_velocity * units.velocity) <= REST_SPEED
            and abs(sip.right_velocity * units.velocity) <= REST_SPEED)


def _clamp(value: int, limit: int) -> int:
    return max(-limit, min(limit, value))


def _numbered(number: int, packet: Packet) -> bool:
    return packet.number == number
