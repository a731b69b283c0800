"""PotentialFieldController: seed 004's navigation, drawn to a goal (or along a path) and
pushed from what the robot's range sensor sees (zccm/algorithms/potential_field.py)."""

from __future__ import annotations

from dataclasses import fields
from typing import Literal

import numpy as np
from pydantic import Field

from zccm import Component, EventSink, EventSource
from zccm.algorithms.potential_field import FieldGains, PathGoal, field_command, sinusoid
from zccm.interfaces.fleet import Detections
from zccm.interfaces.thesis import VelocityCommand


class FieldAttributes(Component.Attributes):
    """The seed's gains (55) and detection range, and what a robot may do."""

    xi: float = Field(FieldGains.xi, gt=0)
    eta: float = Field(FieldGains.eta, ge=0)
    k1: float = Field(FieldGains.k1, gt=0)
    k2: float = Field(FieldGains.k2, gt=0)
    rho0: float = Field(FieldGains.rho0, gt=0)
    v_max: float | None = Field(FieldGains.v_max, gt=0)
    arrive: float = Field(FieldGains.arrive, gt=0)

    def gains(self) -> FieldGains:
        return FieldGains(**{f.name: getattr(self, f.name) for f in fields(FieldGains)})


class PotentialFieldController(Component):
    attributes: Attributes
    class Attributes(FieldAttributes):
        goal: tuple[float, float] = (10.0, 0.0)  # m, with path: goal
        path: Literal["goal", "sinusoid"] = "goal"  # sinusoid: y = 2 sin x, fig. 5
        path_length: float = Field(10.0, gt=0)  # m of x the sinusoid runs
        reach: float = Field(1.0, gt=0)  # m: the next waypoint when within this

    detections = EventSink(Detections)
    command = EventSource(VelocityCommand)

    def configure(self) -> None:
        a = self.attributes
        waypoints = sinusoid(a.path_length) if a.path == "sinusoid" else np.array([a.goal])
        self.route = PathGoal(waypoints, a.reach)

    def attributes_changed(self, names: set[str]) -> None:
        self.configure()

    def on_detections(self, seen: Detections) -> None:
        q = np.array(seen.pose)
        u1, u2 = field_command(q, self.route.goal(q), np.array(seen.points).reshape(-1, 2),
                               self.attributes.gains())
        self.command.push(VelocityCommand(stamp=seen.stamp, u1=u1, u2=u2, sender=self.name))
