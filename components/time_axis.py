"""Time-axis control of the chained form: u1 = +-1 towards tau = 0, u2 by pole placement.

With tau = z1 and the state part (zeta3, zeta2) = (z3, z2), tau-time runs at |u1|, and the
law below makes zeta3'' + 2a zeta3' + b zeta3 = 0 in that time, a double integrator with
poles p1, p2 (default -5, -5): u2 = -k1 u1 zeta3 - k2 |u1| zeta2, k1 = p1 p2, k2 = -(p1 + p2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TimeAxisLaw:
    poles: tuple[float, float] = (-5.0, -5.0)
    speed: float = 1.0

    def __call__(self, z: np.ndarray) -> tuple[float, float]:
        tau, zeta2, zeta3 = z
        u1 = self.speed if tau < 0 else -self.speed
        k1 = self.poles[0] * self.poles[1]
        k2 = -(self.poles[0] + self.poles[1])
        u2 = -k1 * u1 * zeta3 - k2 * abs(u1) * zeta2
        return u1, u2


def chained_step(z: np.ndarray, u1: float, u2: float, dt: float) -> np.ndarray:
    """Exact step of z' = g1(z) u1 + g2 u2 for constant inputs."""
    z1, z2, z3 = z
    return np.array([z1 + u1 * dt, z2 + u2 * dt, z3 + u1 * (z2 * dt + u2 * dt**2 / 2)])
