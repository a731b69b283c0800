"""Stage 1 (Jacobians, the virtual input) and Stage 2 (the fixed exploration pattern).

Plain code over a ``Probe``: something that can apply an input for a duration and observe
the sensors. The Explorer component is such a probe over Zenoh; tests use a simulated robot
directly. The same inputs are applied to the equivalent chained-form system

    z' = g1(z) u1 + g2 u2,   g1 = [1, 0, z2],  g2 = [0, 1, 0],

whose state is recorded beside every observation. The virtual input u(3) (rotate by psi*,
drive, rotate back) acts in the equivalent system along dz3 at unit rate: that is what its
normalisation means (see docs/method.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class Probe(Protocol):
    def move(self, u1: float, u2: float, duration: float) -> None: ...

    def observe(self) -> np.ndarray: ...


@dataclass
class ExplorationConfig:
    speed: float = 1.0  # |u1| while exploring
    turn: float = 1.0  # |u2| while exploring
    jacobian_samples: int = 9  # per axis, Stage 1
    jacobian_step: float = 0.02  # s of input between Jacobian samples
    search_step: float = np.pi / 9  # s of rotation between candidate directions
    search_drive: float = 0.1  # s of driving to measure each candidate
    samples_per_axis: int = 5  # Stage 2
    ranges: tuple[float, float, float] = (3.0, 1.2, 2.5)  # z1 (drive), z2 (turn), z3 (virtual)
    order: tuple[int, int, int] = (2, 0, 1)  # outermost first: virtual, drive, turn


@dataclass
class VirtualInput:
    rotation: float  # s of rotation at +turn to reach the direction psi*
    drive_per_unit: float  # s of driving per unit of z3
    jacobians: np.ndarray  # columns j1, j2, j3 in sensor space


@dataclass
class Dataset:
    observations: list[np.ndarray] = field(default_factory=list)
    chained: list[np.ndarray] = field(default_factory=list)
    stage: list[int] = field(default_factory=list)

    def add(self, s: np.ndarray, z: np.ndarray, stage: int) -> None:
        self.observations.append(np.asarray(s, dtype=float).copy())
        self.chained.append(np.asarray(z, dtype=float).copy())
        self.stage.append(stage)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.observations), np.array(self.chained)

    def count(self, stage: int) -> int:
        return sum(1 for s in self.stage if s == stage)


class Explorer:
    """Runs both stages on a probe, keeping the equivalent system's state in step."""

    def __init__(self, probe: Probe, config: ExplorationConfig | None = None,
                 report: Callable[[str, int, int], None] | None = None) -> None:
        self.probe = probe
        self.config = config or ExplorationConfig()
        self.z = np.zeros(3)
        self.data = Dataset()
        self.report = report or (lambda stage, done, total: None)

    # -- inputs, applied to both systems -------------------------------------------------
    def apply(self, u1: float, u2: float, duration: float) -> None:
        if duration <= 0:
            return
        self.probe.move(u1, u2, duration)
        z1, z2, z3 = self.z
        self.z = np.array([z1 + u1 * duration, z2 + u2 * duration,
                           z3 + u1 * (z2 * duration + u2 * duration**2 / 2)])

    def virtual(self, virtual: VirtualInput, amount: float) -> None:
        """u(3) for ``amount`` units of z3: rotate to psi*, drive, rotate back."""
        if amount == 0:
            return
        c = self.config
        self.probe.move(0.0, c.turn, virtual.rotation)
        self.probe.move(np.sign(amount) * c.speed, 0.0, abs(amount) * virtual.drive_per_unit)
        self.probe.move(0.0, -c.turn, virtual.rotation)
        self.z = self.z + np.array([0.0, 0.0, amount])

    def record(self, stage: int) -> np.ndarray:
        s = self.probe.observe()
        self.data.add(s, self.z, stage)
        return s

    # -- Stage 1 -------------------------------------------------------------------------
    def stage1(self) -> VirtualInput:
        c = self.config
        total = 2 * c.jacobian_samples + 2 * c.jacobian_samples
        s0 = self.record(1)
        j1 = self._slope(c.speed, 0.0, s0) / c.speed
        self.report("stage 1: jacobians", len(self.data.stage), total)
        j2 = self._slope(0.0, c.turn, s0) / c.turn
        self.report("stage 1: jacobians", len(self.data.stage), total)
        forbidden = np.cross(_unit(j1), _unit(j2))
        if np.linalg.norm(forbidden) < 1e-6:
            raise ValueError("the two inputs move the sensors along one direction:"
                             " no forbidden direction to find")
        forbidden = _unit(forbidden)
        effects, scores = [], []
        for _ in range(c.jacobian_samples):
            self.apply(0.0, c.turn, c.search_step)
            before = self.record(1)
            self.apply(c.speed, 0.0, c.search_drive)
            after = self.record(1)
            self.apply(-c.speed, 0.0, c.search_drive)
            effect = (after - before) / (c.speed * c.search_drive)
            effects.append(effect)
            scores.append(abs(float(effect @ forbidden)))
            self.report("stage 1: forbidden direction", len(self.data.stage), total)
        self.apply(0.0, -c.turn, c.search_step * c.jacobian_samples)
        best = _refine_peak(np.array(scores))
        rotation = (best + 1) * c.search_step
        j_psi = _interpolate(np.array(effects), best)
        sideways = abs(float(j_psi @ forbidden))
        if sideways < 1e-9:
            raise ValueError("no rotation gives the drive an effect in the forbidden direction")
        # det[j1/|j1|, j2/|j2|, j3/|j1|] = +-1 with j3 = drive_per_unit * j_psi
        drive_per_unit = np.linalg.norm(j1) / sideways / c.speed
        j3 = j_psi * drive_per_unit * c.speed
        return VirtualInput(rotation, drive_per_unit, np.column_stack([j1, j2, j3]))

    def _slope(self, u1: float, u2: float, s0: np.ndarray) -> np.ndarray:
        c = self.config
        samples = [s0]
        for _ in range(c.jacobian_samples):
            self.apply(u1, u2, c.jacobian_step)
            samples.append(self.record(1))
        self.apply(-u1, -u2, c.jacobian_step * c.jacobian_samples)
        times = np.arange(len(samples)) * c.jacobian_step
        values = np.array(samples)
        centred = times - times.mean()
        return centred @ (values - values.mean(axis=0)) / (centred @ centred)

    # -- Stage 2 -------------------------------------------------------------------------
    def stage2(self, virtual: VirtualInput) -> None:
        """Nested sweeps with backtracking; ``order`` says which axis is outermost."""
        c = self.config
        n = c.samples_per_axis
        grid = [np.linspace(-r, r, n) for r in c.ranges]
        total = n**3
        done = 0

        def go(axis: int, delta: float) -> None:
            if axis == 0:
                self.apply(np.sign(delta) * c.speed, 0.0, abs(delta) / c.speed)
            elif axis == 1:
                self.apply(0.0, np.sign(delta) * c.turn, abs(delta) / c.turn)
            else:
                self.virtual(virtual, delta)

        def sweep(level: int) -> None:
            nonlocal done
            if level == 3:
                self.record(2)
                done += 1
                self.report("stage 2: exploring", done, total)
                return
            axis = c.order[level]
            here = 0.0
            for target in grid[axis]:
                go(axis, target - here)
                here = target
                sweep(level + 1)
            go(axis, -here)  # backtrack

        sweep(0)

    def run(self) -> tuple[VirtualInput, Dataset]:
        virtual = self.stage1()
        self.stage2(virtual)
        return virtual, self.data


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v)
    return v / norm if norm > 0 else v


def _refine_peak(scores: np.ndarray) -> float:
    """Index of the maximum, refined by a parabola through its neighbours."""
    k = int(np.argmax(scores))
    if 0 < k < len(scores) - 1:
        left, mid, right = scores[k - 1 : k + 2]
        curvature = left - 2 * mid + right
        if curvature < 0:
            return k + 0.5 * (left - right) / curvature
    return float(k)


def _interpolate(rows: np.ndarray, index: float) -> np.ndarray:
    low = int(np.floor(index))
    high = min(low + 1, len(rows) - 1)
    weight = index - low
    return (1 - weight) * rows[low] + weight * rows[high]
