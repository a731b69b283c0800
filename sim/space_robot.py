"""Seed 003's free-flying space robot (section 3.3): a platform of inertia J free to turn
about its centre of mass, pinned there, with a two-link arm whose masses m1, m2 sit at the
links' ends (lengths l1, l2); joint torques at the shoulder and the elbow, the platform
unactuated. phi is the platform's angle, theta1 the first link's from the platform,
theta2 the second's from the first.

Started at rest, its angular momentum stays zero, and that is its nonholonomic constraint:
the platform turns as the arm moves, phi' = -(K1 w1 + K2 (w1 + w2) + C (2 w1 + w2)) / D, with
K1 = (m1 + m2) l1^2, K2 = m2 l2^2, C = m2 l1 l2 cos theta2, D = J + K1 + K2 + 2 C and
w the joint rates. A closed loop of the arm leaves the platform turned (a geometric phase).
The arm's own dynamics is the Lagrangian with phi' taken out (Routh's reduction at zero
momentum): H(theta2) w' + the velocity products = the torques.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .dynamics import Vector, rk4


@dataclass
class SpaceRobot:
    """State (phi, theta1, theta2, w1, w2); the seed's simulation's parameters."""

    J: float = 20.0
    l1: float = 1.0
    l2: float = 1.0
    m1: float = 10.0
    m2: float = 10.0
    state: Vector = field(default_factory=lambda: np.zeros(5))

    @property
    def parameters(self) -> Vector:
        """(p1, p2, p3) = ((m1 + m2) l1^2, m2 l2^2, m2 l1 l2) / J: the seed's uncertain ones."""
        return np.array([(self.m1 + self.m2) * self.l1 ** 2, self.m2 * self.l2 ** 2,
                         self.m2 * self.l1 * self.l2]) / self.J

    def _terms(self, theta2: float) -> tuple[float, float, float, float]:
        """K1, K2, C and C's derivative in theta2."""
        k1, k2 = (self.m1 + self.m2) * self.l1 ** 2, self.m2 * self.l2 ** 2
        coupling = self.m2 * self.l1 * self.l2
        return k1, k2, coupling * math.cos(theta2), -coupling * math.sin(theta2)

    def inertia(self, theta2: float) -> Vector:
        """The full inertia in (phi, theta1, theta2)."""
        k1, k2, c, _ = self._terms(theta2)
        arm, elbow = k1 + k2 + 2 * c, k2 + c
        return np.array([[self.J + arm, arm, elbow], [arm, arm, elbow], [elbow, elbow, k2]])

    def _arm(self, theta2: float) -> tuple[Vector, Vector]:
        """H and dH/dtheta2, in closed form: the arm's inertia with the platform's turning
        taken out, H = M_ss - m m^T / M_00, m = M_s0."""
        k1, k2, c, dc = self._terms(theta2)
        whole = self.J + k1 + k2 + 2 * c
        m = np.array([k1 + k2 + 2 * c, k2 + c])
        dm = np.array([2 * dc, dc])
        shape = np.array([[m[0], m[1]], [m[1], k2]])
        dshape = np.array([[dm[0], dm[1]], [dm[1], 0.0]])
        mm = np.array([[m[0] * m[0], m[0] * m[1]], [m[0] * m[1], m[1] * m[1]]])
        dmm = np.array([[2 * m[0] * dm[0], m[0] * dm[1] + dm[0] * m[1]],
                        [m[0] * dm[1] + dm[0] * m[1], 2 * m[1] * dm[1]]])
        h = shape - mm / whole
        dh = dshape - dmm / whole + mm * (2 * dc) / whole ** 2
        return h, dh

    def arm_inertia(self, theta2: float) -> Vector:
        """H: the arm's inertia with the platform's turning taken out."""
        return self._arm(theta2)[0]

    def platform_rate(self, theta2: float, joint_rates: Vector) -> float:
        k1, k2, c, _ = self._terms(theta2)
        arm, elbow = k1 + k2 + 2 * c, k2 + c
        return float(-(arm * joint_rates[0] + elbow * joint_rates[1]) / (self.J + arm))

    def derivative(self, state: Vector, torques: tuple[float, float]) -> Vector:
        theta2, rates = state[2], state[3:]
        h, dh = self._arm(theta2)
        products = dh @ rates * rates[1] - np.array([0.0, rates @ dh @ rates / 2])
        accelerations = np.linalg.solve(h, np.asarray(torques) - products)
        return np.array([self.platform_rate(theta2, rates), rates[0], rates[1],
                         accelerations[0], accelerations[1]])

    def step(self, torques: tuple[float, float], dt: float) -> None:
        self.state = rk4(lambda s: self.derivative(s, torques), self.state, dt)

    def place(self, phi: float, theta1: float = 0.0, theta2: float = 0.0) -> None:
        """At rest."""
        self.state = np.array([phi, theta1, theta2, 0.0, 0.0])

    def momentum(self) -> float:
        """The angular momentum about the pin: zero from rest, whatever the torques."""
        full_rates = np.array([self.platform_rate(self.state[2], self.state[3:]),
                               *self.state[3:]])
        return float(self.inertia(self.state[2])[0] @ full_rates)

    def energy(self) -> float:
        rates = self.state[3:]
        return float(rates @ self.arm_inertia(self.state[2]) @ rates / 2)
