"""SpaceRobotSim: seed 003's free-flying space robot (sim/space_robot.py), and the plan's
clock source: it integrates its dynamics under the torques last received and publishes
its angles at ``rate``."""

from __future__ import annotations

from pydantic import Field

from zccm import Component, EventSink, EventSource, periodic
from zccm.interfaces.space_robot import ArmState, JointTorques
from zccm.sim.space_robot import SpaceRobot


class SpaceRobotSim(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        rate: float = Field(500.0, gt=0)  # Hz of simulated time
        platform: float = 0.0  # rad, at rest at the start, the arm at 0
        J: float = Field(20.0, gt=0)  # the seed's simulation's values
        l1: float = Field(1.0, gt=0)
        l2: float = Field(1.0, gt=0)
        m1: float = Field(10.0, gt=0)
        m2: float = Field(10.0, gt=0)

    torques = EventSink(JointTorques)
    state = EventSource(ArmState)

    def configure(self) -> None:
        a = self.attributes
        self.robot = SpaceRobot(J=a.J, l1=a.l1, l2=a.l2, m1=a.m1, m2=a.m2)
        self.robot.place(a.platform)
        self.held = (0.0, 0.0)
        self.last = self.now()

    def on_torques(self, command: JointTorques) -> None:
        self.held = (command.shoulder, command.elbow)

    @periodic("rate")
    def step(self) -> None:
        now = self.now()
        if now > self.last:
            self.robot.step(self.held, now - self.last)
        self.last = now
        platform, shoulder, elbow = (float(v) for v in self.robot.state[:3])
        self.state.push(ArmState(stamp=now, platform=platform, shoulder=shoulder, elbow=elbow))
