"""SensorMap: s = H(true pose) + noise, the observation the method learns from."""

from __future__ import annotations

import numpy as np
from pydantic import Field, field_validator

from zccm import Component, EventSink, EventSource
from zccm.interfaces.thesis import Pose2D, SensorObservation
from zccm.sim.sensors import SensorMapError, SensorModel, add_noise


class SensorMap(Component):
    attributes: Attributes
    class Attributes(Component.Attributes):
        map: str = "H1"  # H1, H2, H3 or "[expr, expr, expr]" in x, y, theta
        noise: float = Field(0.0, ge=0)  # std. dev., relative to max(|s_i|, noise_floor)
        noise_floor: float = Field(1.0, gt=0)
        seed: int = 0

        @field_validator("map", mode="before")
        @classmethod
        def parses(cls, value: object) -> str:
            if isinstance(value, list):  # `--set sensor.map="[a, b, c]"` reads as YAML list
                value = "[" + ", ".join(str(item) for item in value) + "]"
            if not isinstance(value, str):
                raise ValueError("expected H1, H2, H3 or a list of three expressions")
            try:
                SensorModel(value)
            except SensorMapError as exc:
                raise ValueError(str(exc)) from None
            return value

    pose = EventSink(Pose2D)
    observation = EventSource(SensorObservation)

    def configure(self) -> None:
        self.sensor = SensorModel(self.attributes.map)
        self.rng = np.random.default_rng(self.attributes.seed)

    def attributes_changed(self, names: set[str]) -> None:
        self.configure()

    def on_pose(self, pose: Pose2D) -> None:
        a = self.attributes
        s = add_noise(self.sensor(np.array([pose.x, pose.y, pose.theta])), a.noise, self.rng,
                      a.noise_floor)
        self.observation.push(SensorObservation(stamp=pose.stamp, s=s.tolist(),
                                                source=self.attributes.map))
