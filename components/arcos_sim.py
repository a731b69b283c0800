"""ArcosSim: the simulated Pioneer 3-DX behind the ARCOS protocol, as MobileSim serves it.

ARIA programs, p2os and our own `Pioneer` driver connect to it on TCP (127.0.0.1:8101 by
default, MobileSim's port) or on a pseudo-terminal that stands in for the robot's serial port
(``serial``: a path where the terminal's name is linked, e.g. /tmp/pioneer). One session at a
time: a client that starts a handshake takes the robot over, as a new cable would. Time is the
deployment's clock, so a SIP comes every 100 ms of simulated time; at `rate: 1` that is the
real robot's wall-clock pace, which is what ARIA clients expect.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from pydantic import Field, field_validator, model_validator

from zccm import Component, EventSource, Facet, periodic
from zccm.interfaces.thesis import Pose2D, Simulator
from zccm.sim.arcos import SYNC0, UNITS, Packet, PacketReader
from zccm.sim.arcos_robot import Firmware, Limits
from zccm.sim.kinematics import PIONEER_AXLE, DriveModel, Robot

from .links import Link, LinkError, PseudoTerminal, TcpServer, parse_address

POLL = 0.005  # s of wall time between looks at the links


class ArcosSim(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        listen: str = "tcp/127.0.0.1:8101"
        serial: str | None = None  # also serve a pseudo-terminal, linked at this path
        start: tuple[float, float, float] = (0.0, 0.0, 0.0)
        rate: float = Field(100.0, gt=0)  # Hz of simulated time: physics and true pose
        axle: float = Field(PIONEER_AXLE, gt=0)
        wheel_radius_ratio: float = Field(1.0, gt=0)
        odometry_noise: float = Field(0.0, ge=0, le=0.5)  # per-step multiplicative error
        watchdog: float = Field(2.0, gt=0)  # s without a packet before the robot stops
        sip_period: float = Field(0.1, gt=0, le=1.0)
        # the firmware's cycle: commands read, and the robot moved, once per cycle (Stage,
        # MobileSim and AMRISim: 0.1 s). SIP headings in whole degrees, as AMRISim's
        cycle: float = Field(0.01, gt=0, le=0.5)
        # s into each cycle at which the loop reads its client's packets, for the cycle after
        # the next (AMRISim: just after its SIP, 0.001); None: at each cycle's start
        read_at: float | None = Field(None, ge=0, le=0.5)
        whole_degrees: bool = False
        cap_ramps: bool = True  # SETA/SETRA capped at the tops (AMRISim takes any)
        max_velocity: float = Field(1500.0, gt=0)  # mm/s
        max_rotational_velocity: float = Field(300.0, gt=0)  # deg/s
        acceleration: float = Field(300.0, gt=0)  # mm/s^2, up and down, at power-on
        rotational_acceleration: float = Field(100.0, gt=0)  # deg/s^2
        acceleration_top: float = Field(2000.0, gt=0)  # the most SETA may set
        rotational_acceleration_top: float = Field(500.0, gt=0)  # the most SETRA may set
        name: str = Field("zccm", min_length=1, max_length=40)
        subclass: str = Field("p3dx-sh", min_length=1, max_length=40)
        seed: int = 0

        @field_validator("subclass")
        @classmethod
        def known_units(cls, text: str) -> str:
            if text.lower() not in UNITS:
                raise ValueError(f"'{text}': the simulated subclasses are {', '.join(UNITS)}"
                                 " (ARIA's params give their units)")
            return text

        @field_validator("listen")
        @classmethod
        def tcp_address(cls, text: str) -> str:
            if parse_address(text).kind != "tcp":
                raise ValueError(f"'{text}': ArcosSim listens on tcp/HOST:PORT")
            return text

        @model_validator(mode="after")
        def read_within_the_cycle(self) -> ArcosSim.Attributes:
            if self.read_at is not None and self.read_at >= self.cycle:
                raise ValueError(f"read_at ({self.read_at:g} s) must be less than cycle "
                                 f"({self.cycle:g} s)")
            return self

    pose = EventSource(Pose2D)  # the true pose, as PioneerSim's
    simulator = Facet(Simulator)

    def configure(self) -> None:
        a = self.attributes
        self.robot = Robot(DriveModel(a.axle, a.wheel_radius_ratio))
        tops = ((max(a.acceleration_top, a.acceleration),
                 max(a.rotational_acceleration_top, a.rotational_acceleration))
                if a.cap_ramps else (math.inf, math.inf))
        limits = Limits(a.max_velocity, a.max_rotational_velocity, a.acceleration,
                        a.acceleration, a.rotational_acceleration, a.rotational_acceleration,
                        *tops)
        self.firmware = Firmware(self.robot, name=a.name, subclass=a.subclass,
                                 watchdog=a.watchdog, sip_period=a.sip_period, limits=limits,
                                 odometry_noise=a.odometry_noise, seed=a.seed,
                                 cycle=a.cycle, read_at=a.read_at,
                                 whole_degrees=a.whole_degrees,
                                 home=np.array(a.start, dtype=float))
        self.firmware.place(self.firmware.home)
        address = parse_address(a.listen)
        self.server = TcpServer(address.target, address.port)
        try:
            self.terminal = PseudoTerminal(a.serial) if a.serial else None
        except LinkError:  # remove() does not run for a configure() that failed
            self.server.close()
            raise
        self.log.info("serving ARCOS on tcp/%s:%d%s", address.target, self.server.port,
                      f" and {self.terminal.path} ({a.serial})" if self.terminal else "")
        self._lock = threading.Lock()

    def activate(self) -> None:
        with self._lock:
            self.firmware.start(self.now())

    def run(self) -> None:
        readers: dict[Link, PacketReader] = {}
        if self.terminal is not None:
            readers[self.terminal.link] = PacketReader()
        active: Link | None = None
        client: Link | None = None
        try:
            while not self.stopping:
                accepted = self.server.accept(0.0 if readers else POLL)
                if accepted is not None:
                    if client is not None:  # the newest client has the port, as on a robot
                        self._drop(client, readers, active is client)
                    client, readers[accepted] = accepted, PacketReader()
                    self.log.info("%s connected", accepted.what)
                for link in list(readers):
                    try:
                        for packet in readers[link].feed(link.read(POLL / len(readers))):
                            if packet.number == SYNC0 and active is not link:
                                active = link  # a handshake here takes the robot over
                                with self._lock:
                                    self.firmware.close()
                            if active is link:
                                self._answer(link, packet)
                    except LinkError as exc:  # gone while read or answered: its session ends
                        self.log.info("%s", exc)
                        self._drop(link, readers, active is link)
                        if active is link:
                            active = None
                        if client is link:
                            client = None
                if active is not None:
                    self._send_due(active)
        finally:
            for link in list(readers):
                if link is not (self.terminal.link if self.terminal else None):
                    link.close()

    def _answer(self, link: Link, packet: Packet) -> None:
        with self._lock:
            replies = self.firmware.receive(packet, self.now())
        for reply in replies:
            link.write(reply)

    def _send_due(self, link: Link) -> None:
        """The answers of the cycles gone by, then the SIP if one is due."""
        with self._lock:
            now = self.now()
            sip = self.firmware.sip_due(now)  # runs the cycles up to now
            due = self.firmware.replies()
        try:
            for packet in [*due, *([sip] if sip is not None else [])]:
                link.write(packet)
        except LinkError as exc:
            self.log.info("%s", exc)

    def _drop(self, link: Link, readers: dict[Link, PacketReader], was_active: bool) -> None:
        readers.pop(link, None)
        if self.terminal is None or link is not self.terminal.link:
            link.close()
        if was_active:
            with self._lock:
                self.firmware.close()  # the session ends with its link: the robot stops
            self.log.info("session of %s over: stopped", link.what)

    @periodic("rate")
    def step(self) -> None:
        with self._lock:
            stops = self.firmware.watchdog_stops
            self.firmware.advance(self.now())
            tripped = self.firmware.watchdog_stops > stops
        if tripped:
            self.log.warning("no packet for %g s: stopped (watchdog)", self.attributes.watchdog)
        self.pose.push(self.truth())

    def remove(self) -> None:
        self.server.close()
        if self.terminal is not None:
            self.terminal.close()

    # -- the Simulator facet -----------------------------------------------------------
    def teleport(self, x: float, y: float, theta: float) -> Pose2D:
        """As SIM_SET_POSE: the robot moves, its odometry does not notice."""
        with self._lock:
            self.firmware.relocate(np.array([x, y, theta]))
        return self.truth()

    def reset(self) -> Pose2D:
        return self.teleport(*self.attributes.start)

    def truth(self) -> Pose2D:
        x, y, theta = self.robot.pose
        return Pose2D(stamp=self.now(), x=x, y=y, theta=theta)
