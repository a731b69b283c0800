"""Formation control by potential fields (seed 004, section VII-A): a follower's goal is
placed relative to another robot and moves with it; robots repel each other as obstacles do.

Offsets are in the reference robot's frame (x ahead, y to its left): the platoon puts each
goal ``spacing`` behind the robot in front (the seed: two decimetres behind), the triangle
puts the two followers' goals diagonally behind the leader, one on each side. The seed
amplified the moving goal's attraction by 1.5 to 6 to tighten the formation: ``pull``.
"""

from __future__ import annotations

import numpy as np

from zccm.algorithms.potential_field import FieldGains, field_command


def slot(reference: np.ndarray, offset: tuple[float, float]) -> np.ndarray:
    """Where ``offset`` (in the reference robot's frame) is in the world."""
    x, y, theta = (float(v) for v in reference)
    dx, dy = offset
    return np.array([x + dx * np.cos(theta) - dy * np.sin(theta),
                     y + dx * np.sin(theta) + dy * np.cos(theta)])


def platoon_offset(spacing: float) -> tuple[float, float]:
    return (-spacing, 0.0)


def triangle_offset(spacing: float, side: int) -> tuple[float, float]:
    """``side`` +1: behind and to the left, -1: behind and to the right."""
    return (-spacing, side * spacing)


def follower_command(q: np.ndarray, reference: np.ndarray, offset: tuple[float, float],
                     sensed: np.ndarray, gains: FieldGains, pull: float = 1.0
                     ) -> tuple[float, float]:
    """A follower's (v, omega): attracted, ``pull`` times harder than to a fixed goal, to its
    slot by the reference robot; repelled by what it senses (obstacles and robots alike)."""
    return field_command(q, slot(reference, offset), sensed, gains, pull)
