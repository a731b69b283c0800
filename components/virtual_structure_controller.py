"""VirtualStructureController: robot ``index`` of seed 004's virtual structure: it tracks
its place by the virtual centre and couples to the errors its neighbours report
(zccm/algorithms/virtual_structure.py). The communication graph is the plan's connections to
``neighbour``; ``graph: disconnected`` has the robot ignore them all, the seed's second case,
so one plan runs both."""

from __future__ import annotations

from dataclasses import fields
from typing import Literal

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource
from zccm.algorithms import virtual_structure as vs
from zccm.interfaces.fleet import FormationError
from zccm.interfaces.thesis import Pose2D, VelocityCommand


def offsets(shape: str, robots: int, spacing: float) -> list[tuple[float, float]]:
    """The places about the centre: the seed's triangle (three robots, side ``spacing``),
    or a line abreast, ``spacing`` apart, for any number."""
    if shape == "triangle":
        if robots != 3:
            raise ValueError(f"shape triangle is three robots, not {robots}")
        return vs.triangle(spacing)
    return [(0.0, (i - (robots - 1) / 2) * spacing) for i in range(robots)]


class VirtualStructureController(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        index: int = Field(0, ge=0)
        robots: int = Field(3, ge=1)
        shape: Literal["triangle", "line"] = "triangle"
        spacing: float = Field(0.3, gt=0)  # m
        graph: Literal["connected", "disconnected"] = "connected"
        centre_start: tuple[float, float] = (-1.2, -0.7)  # m, the seed's x_vs(0)
        centre_velocity: tuple[float, float] = (0.05, 0.0)  # m/s, the seed's x_vs slope
        # the law's gains, the seed's table I by default
        cx: float = vs.StructureGains.cx
        cy: float = vs.StructureGains.cy
        ctheta: float = vs.StructureGains.ctheta
        coupling_x: float = vs.StructureGains.coupling_x
        coupling_y: float = vs.StructureGains.coupling_y
        coupling_theta: float = vs.StructureGains.coupling_theta
        # s of simulated time after which a neighbour's last error is no longer used: a
        # neighbour gone (its host cut off) must not hold the robot to where it was; longer
        # than the slowest sampling of the neighbours' link the experiments try (1 s)
        stale_after: float = Field(2.0, gt=0)

    pose = EventSink(Pose2D)  # its own robot's
    neighbour = EventSink(FormationError)  # its neighbours' errors, as the plan connects them
    command = EventSource(VelocityCommand)
    error = EventSource(FormationError)

    def configure(self) -> None:
        a = self.attributes
        if a.index >= a.robots:
            raise ValueError(f"index {a.index} of a structure of {a.robots} robots")
        self.place = offsets(a.shape, a.robots, a.spacing)[a.index]
        self.gains = vs.StructureGains(**{f.name: getattr(a, f.name)
                                          for f in fields(vs.StructureGains)})
        self.heard: dict[int, tuple[float, np.ndarray]] = {}  # index -> (stamp, error)

    def attributes_changed(self, names: set[str]) -> None:
        self.configure()

    def trajectory(self, t: float) -> tuple[float, float]:
        a = self.attributes
        return (a.centre_start[0] + a.centre_velocity[0] * t,
                a.centre_start[1] + a.centre_velocity[1] * t)

    def on_neighbour(self, message: FormationError) -> None:
        if self.attributes.graph == "connected" and message.index != self.attributes.index:
            self.heard[message.index] = (message.stamp, np.array(message.error))

    def on_pose(self, pose: Pose2D) -> None:
        target, v_d, omega_d = vs.desired(self.trajectory, self.place, pose.stamp)
        own = vs.errors(np.array([pose.x, pose.y, pose.theta]), target)
        fresh = [error for stamp, error in self.heard.values()
                 if pose.stamp - stamp <= self.attributes.stale_after]
        v, omega = vs.structure_command(own, v_d, omega_d, fresh, self.gains)
        self.command.push(VelocityCommand(stamp=pose.stamp, u1=v, u2=omega, sender=self.name))
        self.error.push(FormationError(stamp=pose.stamp, index=self.attributes.index,
                                       error=tuple(own), desired=tuple(target)))
