"""Control through an uncalibrated overhead camera: unknown scale, known rotation.

The setting of seed 002 and the unicycle case it cites (Dixon et al. 2001): a camera looking
straight down sees the floor as p = alpha R(theta0) (x, y) + c and the robot's heading as
theta + theta0, with the scale alpha (pixels per metre) unknown and theta0 known. Derotated
and measured from the goal's image point, p / alpha is the position in metres, so the
unicycle's exact chained chart (x, tan theta, y) holds up to the one unknown alpha.

What is adapted is alpha, by certainty equivalence: each observation's image displacement
against the travel commanded since the last one gives a least-squares estimate, and the
time-axis law runs on the chart scaled by it. This is not seed 002's Lyapunov design (a
dynamic feedback for a type (1, 2) robot); it needs the same knowledge (theta0, the model's
form) and is what the comparison asks of it: how far a calibrated model's form carries when
the camera is overhead, and when it is not (the thesis's PTZ view).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from zccm.sim.kinematics import wrap_angle

from .known_model import KnownChart


@dataclass
class ScaleEstimate:
    """alpha from |image displacement| ~ alpha x |commanded travel|, least squares."""

    guess: float = 1.0  # used until the robot has moved
    travel: float = 0.0  # sum of squared commanded travel
    product: float = 0.0  # sum of travel x image displacement

    def update(self, displacement: float, travel: float) -> None:
        self.travel += travel * travel
        self.product += travel * displacement

    @property
    def value(self) -> float:
        return self.product / self.travel if self.travel > 1e-6 else self.guess


@dataclass
class OverheadChart:
    """z of an image observation s = (u, v, heading), in metres by the estimate of alpha."""

    rotation: float  # theta0, known
    goal: np.ndarray  # the goal's image point (u, v)
    scale: ScaleEstimate = field(default_factory=ScaleEstimate)
    v_down: bool = False  # an image's v axis points down: (u, -v) is the right-handed frame
    chart: KnownChart = field(default_factory=KnownChart)

    def position(self, s: np.ndarray) -> np.ndarray:
        """alpha (x, y): the image point derotated, from the goal."""
        c, n = np.cos(self.rotation), np.sin(self.rotation)
        du, dv = s[0] - self.goal[0], s[1] - self.goal[1]
        if self.v_down:
            dv = -dv
        return np.array([c * du + n * dv, -n * du + c * dv])

    def pose(self, s: np.ndarray) -> np.ndarray:
        x, y = self.position(s) / self.scale.value
        return np.array([x, y, wrap_angle(s[2] - self.rotation)])

    def __call__(self, s: np.ndarray) -> np.ndarray:
        return self.chart(self.pose(s))
