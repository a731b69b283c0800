"""Formation control by a virtual structure (seed 004, section VII-B): a virtual centre
follows the desired trajectory, robot i's desired pose is the centre's plus its offset p_i
(48), and each robot tracks it with the kinematic law (54), coupled to its neighbours in the
communication graph, so that one pushed out of place is pulled back by the others too.

The seed's gains (table I): c^x = 1, c^y = 30, c^theta = 0.5, and for the coupling
c~^x = 5, c~^y = 30, c~^theta = 0.1 (positive: the printed "< 0" would push neighbours
apart, against the table and the seed's figures).

Two readings where the seed's text is damaged. The y terms of (54) lost their letters in
the text; as they read there (-c^y omega^d y^e in v) a sideways error is never corrected on a
straight path, and with the table's c^y = 30 the robots swing by up to a metre. Read as the
law's source family has them (Kanayama's tracking law, on which the coupled law builds), the
sideways error turns the robot: omega gains v^d (c^y y^e + sum c~^y (y^e_i - y^e_j)). With it
the seed's figures come out: in formation by t = 4 s, robot 3 back by t = 30 s, and the
connected graph keeping the shape closer than the disconnected one. And y_vs(t) did not
survive: the plans use the seed's x_vs = 0.05 t - 1.2 with y_vs = -0.7, a straight line from
the robots' centroid.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zccm.algorithms.potential_field import wrap

Trajectory = Callable[[float], tuple[float, float]]


@dataclass(frozen=True)
class StructureGains:
    cx: float = 1.0
    cy: float = 30.0
    ctheta: float = 0.5
    coupling_x: float = 5.0
    coupling_y: float = 30.0
    coupling_theta: float = 0.1


def seed_trajectory(t: float) -> tuple[float, float]:
    return 0.05 * t - 1.2, -0.7


def triangle(side: float = 0.3) -> list[tuple[float, float]]:
    """The seed's equilateral triangle of side 0.3 m about the centre (p1, p2, p3)."""
    h = side / np.sqrt(3)
    return [(-side / 2, -h / 2), (side / 2, -h / 2), (0.0, h)]


def desired(trajectory: Trajectory, offset: tuple[float, float], t: float,
            h: float = 1e-3) -> tuple[np.ndarray, float, float]:
    """Robot i's desired pose (x, y, theta) at t and its desired (v, omega), (48) and (51):
    the centre's heading from its velocity, derivatives by central differences."""

    def point(s: float) -> np.ndarray:
        cx, cy = trajectory(s)
        dx, dy = (np.array(trajectory(s + h)) - np.array(trajectory(s - h))) / (2 * h)
        heading = np.arctan2(dy, dx)
        px, py = offset
        return np.array([cx + px * np.cos(heading) - py * np.sin(heading),
                         cy + px * np.sin(heading) + py * np.cos(heading)])

    here = point(t)
    velocity = (point(t + h) - point(t - h)) / (2 * h)
    acceleration = (point(t + h) - 2 * here + point(t - h)) / h**2
    speed2 = float(velocity @ velocity)
    v = float(np.sqrt(speed2))
    omega = float((acceleration[1] * velocity[0] - acceleration[0] * velocity[1]) / speed2) \
        if speed2 > 1e-12 else 0.0
    return np.array([*here, np.arctan2(velocity[1], velocity[0])]), v, omega


def errors(q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(52): the desired pose's offset in the robot's frame, and the heading error."""
    x, y, theta = (float(v) for v in q)
    dx, dy = target[0] - x, target[1] - y
    return np.array([np.cos(theta) * dx + np.sin(theta) * dy,
                     -np.sin(theta) * dx + np.cos(theta) * dy, wrap(target[2] - theta)])


def structure_command(own: np.ndarray, v_d: float, omega_d: float,
                      neighbours: list[np.ndarray], gains: StructureGains
                      ) -> tuple[float, float]:
    """(54): robot i's (v, omega) from its errors ``own`` = (x^e, y^e, theta^e), its desired
    velocities and the errors its neighbours in the graph report."""
    ex, ey, et = (float(v) for v in own)
    v = v_d + gains.cx * ex
    omega = omega_d + gains.ctheta * et + v_d * gains.cy * ey
    for other in neighbours:
        ox, oy, ot = (float(w) for w in other)
        v += gains.coupling_x * (ex - ox)
        omega += v_d * gains.coupling_y * (ey - oy) + gains.coupling_theta * wrap(et - ot)
    return v, omega


def adjacency(kind: str, robots: int) -> list[list[int]]:
    """The communication graph's neighbours of each robot: ``connected``, the seed's fig. 4
    for three (robot 0 talks with 1 and 2) and a chain beyond; ``disconnected``, none."""
    if kind == "disconnected":
        return [[] for _ in range(robots)]
    if kind != "connected":
        raise ValueError(f"graph '{kind}': expected connected or disconnected")
    neighbours: list[list[int]] = [[] for _ in range(robots)]
    for i in range(1, robots):
        j = 0 if robots == 3 else i - 1
        neighbours[i].append(j)
        neighbours[j].append(i)
    return neighbours


def formation_error(poses: list[np.ndarray], targets: list[np.ndarray]) -> float:
    """The mean distance of the robots from their desired positions (m)."""
    return float(np.mean([np.hypot(*(p[:2] - t[:2])) for p, t in zip(poses, targets,
                                                                      strict=True)]))


def shape_error(poses: list[np.ndarray], targets: list[np.ndarray]) -> float:
    """How far the formation's shape is from the desired one, wherever it is (m): the mean
    over pairs of robots of their offset's distance from the desired offset."""
    pairs = [(i, j) for i in range(len(poses)) for j in range(i + 1, len(poses))]
    return float(np.mean([np.hypot(*((poses[i][:2] - poses[j][:2])
                                     - (targets[i][:2] - targets[j][:2]))) for i, j in pairs]))
