"""PioneerSim: the simulated Pioneer 3-DX, and the deployment's clock source.

``dynamics: velocity`` (the default) moves it as its commands say, exactly; ``dynamics:
torque`` gives it mass and inertia (seed 003's two wheel robot, sim/dynamics.py): velocity
commands then go through a servo, as the firmware's, and ``torque`` commands drive the
wheels directly, so the same plans run either way."""

from __future__ import annotations

from collections import deque
from typing import Literal

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource, Facet, periodic
from zccm.interfaces.thesis import (
    MotionDone,
    Pose2D,
    Simulator,
    TorqueCommand,
    VelocityCommand,
    WheelTicks,
)
from zccm.sim.dynamics import TorqueDrivenRobot
from zccm.sim.kinematics import PIONEER_AXLE, DriveModel, Robot

REST_SPEED = 1e-3  # m/s: below it, and REST_TURN, a torque-driven robot counts as at rest
REST_TURN = 1e-3  # rad/s


class TimedDrive:
    """Executes timed moves exactly, and continuous commands in between, over any step.

    A continuous command is held for at most ``watchdog`` seconds without a newer one, as
    the Pioneer's firmware does: a robot whose commander went away stops. A timed move
    counts as a command until it ends.
    """

    def __init__(self, robot: Robot | TorqueDrivenRobot, watchdog: float = float("inf")
                 ) -> None:
        self.robot = robot
        self.watchdog = watchdog
        self.queue: deque[list[float]] = deque()  # [u1, u2, remaining, seq]
        self.hold = (0.0, 0.0)
        self.held_for = 0.0  # s the current hold has run without a newer command
        self.tripped = 0  # how many times the watchdog stopped the robot

    def command(self, u1: float, u2: float, duration: float, seq: int) -> None:
        self.held_for = 0.0
        if duration > 0:
            self.queue.append([u1, u2, duration, seq])
        else:
            self.queue.clear()
            self.hold = (u1, u2)

    def advance(self, dt: float) -> list[tuple[int, float]]:
        """Move for dt; returns (seq, time into the step) of every timed move that ended."""
        done, elapsed = [], 0.0
        while self.queue and elapsed < dt:
            move = self.queue[0]
            span = min(move[2], dt - elapsed)
            self.robot.step(move[0], move[1], span)
            move[2] -= span
            elapsed += span
            if move[2] <= 1e-12:
                self.queue.popleft()
                done.append((int(move[3]), elapsed))
                self.hold = (0.0, 0.0)
        if elapsed < dt:
            self._hold(dt - elapsed)
        return done

    def _hold(self, span: float) -> None:
        moving = self.hold != (0.0, 0.0)
        allowed = min(span, max(0.0, self.watchdog - self.held_for)) if moving else span
        self.robot.step(*self.hold, allowed)
        self.held_for += allowed
        if moving and allowed < span:
            self.hold = (0.0, 0.0)
            self.tripped += 1
            self.robot.step(0.0, 0.0, span - allowed)


class PioneerSim(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        start: tuple[float, float, float] = (0.0, 0.0, 0.0)
        rate: float = 100.0  # Hz of simulated time: physics step and pose publication
        axle: float = Field(PIONEER_AXLE, gt=0)
        wheel_radius_ratio: float = Field(1.0, gt=0)
        max_speed: float | None = Field(None, gt=0)
        max_turn_rate: float | None = Field(None, gt=0)
        max_acceleration: float | None = Field(None, gt=0)
        odometry_noise: float = Field(0.0, ge=0)  # per-step multiplicative error; MobileSim: 0.0075
        # s without a command after which a held command is dropped and the robot stops
        watchdog: float = Field(1.0, gt=0)
        ticks_per_mm: float = Field(128.0, gt=0)
        seed: int = 0
        dynamics: Literal["velocity", "torque"] = "velocity"
        mass: float = Field(10.0, gt=0)  # kg, torque dynamics only (seed 003's m)
        inertia: float = Field(10.0, gt=0)  # kg m^2 about the axle's centre (seed 003's J)
        servo_time: float = Field(0.05, gt=0)  # s: the velocity servo's, torque dynamics

    command = EventSink(VelocityCommand)
    torque = EventSink(TorqueCommand)
    pose = EventSource(Pose2D)
    ticks = EventSource(WheelTicks)
    motion_done = EventSource(MotionDone)
    simulator = Facet(Simulator)

    def configure(self) -> None:
        a = self.attributes
        model = DriveModel(a.axle, a.wheel_radius_ratio, a.max_speed, a.max_turn_rate,
                           a.max_acceleration)
        self.robot: Robot | TorqueDrivenRobot = (
            Robot(model) if a.dynamics == "velocity"
            else TorqueDrivenRobot(model, a.mass, a.inertia, a.servo_time))
        self.robot.teleport(np.array(a.start))
        self.torques: tuple[float, float] | None = None  # held since torques_at
        self.torques_at = 0.0
        self.refused_torques = 0
        # timed moves ended but the robot, with mass, still moving: a real Pioneer's
        # firmware says a move is done when the wheels have stopped, not when it ends
        self.settling: list[MotionDone] = []
        self.drive = TimedDrive(self.robot, a.watchdog)
        self.rng = np.random.default_rng(a.seed)
        self.measured_travel = np.zeros(2)
        self.last = self.now()
        self.ended: set[int] = set()  # seqs of timed moves done
        self.senders: dict[int, str] = {}  # the sender of each timed move not yet done

    def on_torque(self, command: TorqueCommand) -> None:
        if not isinstance(self.robot, TorqueDrivenRobot):
            self.refused_torques += 1
            if self.refused_torques == 1:
                self.log.warning("torque commands need `dynamics: torque`: this robot takes"
                                 " velocities; dropping them (counted in refused_torques)")
            return
        self.torques, self.torques_at = (command.right, command.left), self.now()

    def on_command(self, command: VelocityCommand) -> None:
        self.torques = None
        duration = command.duration
        if command.until is not None:  # simulated time already done counts against it
            if command.seq in self.ended:
                return
            duration = command.until - self.last
            if duration <= 0:
                self.log.warning("timed move %d arrived %.3f s of sim time after its end",
                                 command.seq, -duration)
            duration = max(duration, 1e-9)
            self.drive.queue.clear()
        if duration > 0:
            self.senders[command.seq] = command.sender
        self.drive.command(command.u1, command.u2, duration, command.seq)

    @periodic("rate")
    def step(self) -> None:
        now = self.now()
        dt, started = now - self.last, self.last
        self.last = now
        if dt <= 0:
            return
        before, tripped = self.robot.wheel_travel.copy(), self.drive.tripped
        on_torques = self.torques is not None
        if on_torques:
            self._apply_torques(dt)
        for seq, into in () if on_torques else self.drive.advance(dt):
            self.ended.add(seq)
            done = MotionDone(seq=seq, stamp=started + into, sender=self.senders.pop(seq, ""))
            if isinstance(self.robot, TorqueDrivenRobot):
                self.settling.append(done)  # said once the robot has come to rest
            else:
                self.motion_done.push(done)
        if self.settling and self._at_rest():
            for done in self.settling:
                self.motion_done.push(done.model_copy(update={"stamp": now}))
            self.settling.clear()
        increment = self.robot.wheel_travel - before
        if self.attributes.odometry_noise:
            increment *= 1 + self.rng.normal(0, self.attributes.odometry_noise, 2)
        self.measured_travel += increment
        counts = np.round(self.measured_travel * 1000 * self.attributes.ticks_per_mm)
        self.ticks.push(WheelTicks(stamp=now, left=int(counts[0]), right=int(counts[1])))
        self.pose.push(self._truth())
        if self.drive.tripped > tripped:
            self.log.warning("no command for %g s: stopped (watchdog)", self.attributes.watchdog)

    def _at_rest(self) -> bool:
        assert isinstance(self.robot, TorqueDrivenRobot)
        v, omega = self.robot.body.velocity
        return abs(v) < REST_SPEED and abs(omega) < REST_TURN

    def _apply_torques(self, dt: float) -> None:
        """The torques held, for dt, or until the watchdog's time since they came."""
        assert isinstance(self.robot, TorqueDrivenRobot) and self.torques is not None
        allowed = min(dt, max(0.0, self.torques_at + self.attributes.watchdog - self.last + dt))
        self.robot.apply(self.torques, allowed)
        if allowed < dt:
            self.torques = None
            self.drive.hold, self.drive.held_for = (0.0, 0.0), 0.0
            self.drive.tripped += 1
            self.robot.step(0.0, 0.0, dt - allowed)  # the servo brings it to rest

    def _truth(self) -> Pose2D:
        x, y, theta = self.robot.pose
        return Pose2D(stamp=self.last, x=x, y=y, theta=theta, robot=self.name)

    def teleport(self, x: float, y: float, theta: float) -> Pose2D:
        self.robot.teleport(np.array([x, y, theta]))
        self.torques = None
        self.drive.queue.clear()
        self.drive.hold = (0.0, 0.0)
        return self._truth()

    def reset(self) -> Pose2D:
        return self.teleport(*self.attributes.start)

    def truth(self) -> Pose2D:
        return self._truth()
