"""SpaceRobotController: seed 003's Algorithm 4 turning the space robot's platform by loops
of its arm (algorithms/geometric_phase.py). Given a guess of the kinematic map's parameters
P, it plans, tracks every state it is sent (the robot's rate: the seed's 2 ms), updates P
by Lemma 3 after each trajectory and plans again, until the platform is within
``tolerance`` of ``goal``; its result is each trajectory's end and the estimate."""

from __future__ import annotations

import math
import threading

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource
from zccm.algorithms.geometric_phase import ArmLeg
from zccm.algorithms.reduced_adaptive import ParameterEstimate
from zccm.errors import DeviceError
from zccm.interfaces.space_robot import ArmState, JointTorques


class SpaceRobotController(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        goal: float = math.radians(20)  # rad of the platform, the arm back at 0
        parameters: tuple[float, float, float] = (0.5, 0.25, 0.25)  # P's guess: the seed's half
        rate: float = Field(10.0, gt=0)  # Lemma 3's a
        trajectories: int = Field(3, ge=1)
        tolerance: float = Field(math.radians(0.25), gt=0)
        loop_time: float = Field(8.0, gt=0)  # s of sim time per loop of the arm
        settle: float = Field(1.0, ge=0)

    state = EventSink(ArmState)
    torques = EventSource(JointTorques)
    finite = True

    def configure(self) -> None:
        self.leg: ArmLeg | None = None
        self.leg_started: float | None = None
        self.latest: np.ndarray | None = None
        self.stamp: float | None = None
        self.period = 0.0  # s between states: the tracker's sampling
        self.done = threading.Event()
        self.failure = ""  # why a trajectory could not be tracked

    def on_state(self, state: ArmState) -> None:
        measured = np.array([state.platform, state.shoulder, state.elbow])
        if self.stamp is not None and state.stamp > self.stamp:
            self.period = state.stamp - self.stamp
        self.latest, self.stamp, leg = measured, state.stamp, self.leg
        if leg is None:
            return
        if self.leg_started is None:
            self.leg_started = state.stamp
        t = state.stamp - self.leg_started
        torques = np.zeros(2)
        if t > leg.end:
            self.leg = None
            self.done.set()
        else:
            try:
                torques = leg.torques(t, measured)
            except ValueError as exc:
                self.failure, self.leg = str(exc), None
                self.done.set()
        self.torques.push(JointTorques(stamp=self.now(), shoulder=float(torques[0]),
                                       elbow=float(torques[1])))

    def run(self) -> None:
        a = self.attributes
        if not self.wait_for(lambda: self.period > 0, timeout=30):
            raise DeviceError("no state from the robot within 30 s of simulated time")
        estimate = ParameterEstimate(np.array(a.parameters), a.rate)
        ends: list[dict[str, object]] = []
        for _ in range(a.trajectories):
            platform = self._platform()
            if abs(a.goal - platform) <= a.tolerance:
                break
            leg = ArmLeg(estimate, a.goal, platform, a.loop_time, a.settle, self.period)
            with self.exclusive():
                self.done.clear()
                self.leg_started, self.leg = None, leg
            self.wait_for(self.done.is_set)
            if self.failure:
                raise DeviceError(self.failure)
            estimate.update()
            with self.exclusive():
                end = self.latest
            assert end is not None
            ends.append({"loops": leg.plan.loops,
                         "elbow_deg": round(math.degrees(leg.plan.elbow), 3),
                         "platform_deg": round(math.degrees(end[0]), 4),
                         "arm_deg": np.degrees(end[1:]).round(4).tolist()})
            self.log.info("trajectory %d: %d loops, the platform at %.3f degrees", len(ends),
                          leg.plan.loops, math.degrees(end[0]))
        self.finish({"trajectories": ends, "platform_deg": round(math.degrees(
            self._platform()), 4), "goal_deg": round(math.degrees(a.goal), 4),
            "parameters": np.round(estimate.value, 4).tolist()})

    def _platform(self) -> float:
        with self.exclusive():
            assert self.latest is not None
            return float(self.latest[0])
